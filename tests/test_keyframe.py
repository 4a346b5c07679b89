"""One view against a keyframe: the bearing-parallax offset and the steering direction.

The answers come from geometry set up here: landmarks at known places, bearings computed
exactly from a known robot pose, so the offset the code estimates can be compared with the
displacement that was put in.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from topo_nav.homing.features import Features
from topo_nav.homing.outliers import reject_outliers
from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav.keyframe import CompareParams, bearing_offset, compare_views, consensus_vote


def _bearings(landmarks: np.ndarray, x: float, y: float, theta: float) -> np.ndarray:
    """Bearings of world points from pose (x, y, theta), robot frame, CCW from ahead."""
    return wrap_angle(np.arctan2(landmarks[:, 1] - y, landmarks[:, 0] - x) - theta)


def _landmarks(rng, n=150, r=(2.0, 5.0)) -> np.ndarray:
    a = rng.uniform(-math.pi, math.pi, n)
    d = rng.uniform(*r, n)
    return np.column_stack((d * np.cos(a), d * np.sin(a)))


@pytest.mark.parametrize("seed", range(6))
def test_offset_points_away_from_the_keyframe_and_rotation_is_exact(seed):
    rng = np.random.default_rng(seed)
    marks = _landmarks(rng)
    kf = _bearings(marks, 0.0, 0.0, 0.0)
    a = rng.uniform(-math.pi, math.pi)
    p_true = 0.2 * np.array([math.cos(a), math.sin(a)])
    rot = rng.uniform(-1.0, 1.0)
    cur = _bearings(marks, *p_true, rot)
    p, r = bearing_offset(cur, kf)
    # the direction of the displacement is recovered; its size in units of a feature distance
    # (2-5 m here): between p/5 and p/2 up to the first-order model's error
    angle = math.atan2(p[1], p[0]) - math.atan2(p_true[1], p_true[0])
    assert abs(math.remainder(angle, 2 * math.pi)) < math.radians(8)
    assert 0.2 / 6 < np.hypot(*p) < 0.2 / 1.5
    assert abs(math.remainder(r - rot, 2 * math.pi)) < math.radians(0.5)


def test_offset_is_zero_at_the_keyframe_whatever_the_heading():
    rng = np.random.default_rng(3)
    marks = _landmarks(rng)
    kf = _bearings(marks, 0.0, 0.0, 0.0)
    p, r = bearing_offset(_bearings(marks, 0.0, 0.0, 2.5), kf)
    assert np.hypot(*p) < 1e-9 and r == pytest.approx(2.5, abs=1e-9)


def test_offset_survives_outliers():
    rng = np.random.default_rng(4)
    marks = _landmarks(rng, n=200)
    kf = _bearings(marks, 0.0, 0.0, 0.0)
    cur = _bearings(marks, -0.25, 0.0, 0.4)  # the keyframe is 0.25 m straight ahead
    bad = rng.choice(200, 25, replace=False)
    cur[bad] = wrap_angle(cur[bad] + rng.uniform(-0.8, 0.8, 25))  # wrong matches in the vote
    p, r = bearing_offset(cur, kf)
    assert p[0] < 0 and abs(p[1]) < 0.3 * abs(p[0])  # behind the keyframe, on its axis
    assert abs(r - 0.4) < math.radians(1.0)


def test_offset_degenerate_geometry_gives_zero():
    p, _ = bearing_offset(np.array([0.1, 0.2]), np.array([0.1, 0.2]))
    assert not p.any()
    same = np.full(10, 0.3)  # every feature in one direction: no parallax to solve with
    p, _ = bearing_offset(same + 0.01, same)
    assert not p.any()


def _features(bearings: np.ndarray, scales: np.ndarray, descriptors: np.ndarray) -> Features:
    n = len(bearings)
    return Features(
        bearings=bearings, scales=scales, descriptors=descriptors,
        columns=np.zeros(n), rows=np.zeros(n), responses=np.ones(n, dtype=np.float32),
        width=360, height=64,
    )  # fmt: skip


def test_compare_views_steers_toward_the_keyframe_by_parallax():
    rng = np.random.default_rng(5)
    marks = _landmarks(rng, n=120)
    desc = rng.integers(0, 256, (120, 128), dtype=np.uint8)
    dist0 = np.hypot(marks[:, 0], marks[:, 1])
    kf = _features(_bearings(marks, 0.0, 0.0, 0.0), 10.0 / dist0, desc)
    # the robot 0.3 m behind and 0.1 m right of the keyframe, turned 0.5 rad left
    x, y, th = -0.3, -0.1, 0.5
    d = np.hypot(marks[:, 0] - x, marks[:, 1] - y)
    cur = _features(_bearings(marks, x, y, th), 10.0 / d, desc)
    c = compare_views(cur, kf, CompareParams(steer_method="bearings"))
    assert c.usable and c.inliers == 120
    # the keyframe lies at atan2(0.1, 0.3) in the world, minus the heading in the robot frame
    want = math.atan2(0.1, 0.3) - th
    got = math.atan2(c.direction[1], c.direction[0])
    assert abs(math.remainder(got - want, 2 * math.pi)) < math.radians(8)
    assert c.offset[0] < 0 and c.offset[1] < 0


@pytest.mark.parametrize("heading", [-1.2, 0.0, 0.5, 2.8])
def test_route_direction_is_in_the_keyframe_frame_whatever_the_heading(heading):
    """Where the keyframe lies seen along the route does not depend on how the robot is
    turned, and needs no compass. With every feature on the right (a wall), the parallax
    pulls the voted rotation ~5 deg off: the direction turned into the robot frame by the
    fit's rotation and back by the vote's was 9 deg off here; the fit's own is 4 deg off."""
    rng = np.random.default_rng(6)
    a, r = rng.uniform(-math.pi, 0.0, 120), rng.uniform(2.0, 2.5, 120)
    marks = np.column_stack((r * np.cos(a), r * np.sin(a)))
    desc = rng.integers(0, 256, (120, 128), dtype=np.uint8)
    kf = _features(_bearings(marks, 0.0, 0.0, 0.0), 10.0 / np.hypot(*marks.T), desc)
    x, y = -0.3, -0.1  # behind the keyframe and to the right of its axis
    cur = _features(_bearings(marks, x, y, heading), 10.0 / np.hypot(*(marks - (x, y)).T), desc)
    c = compare_views(cur, kf, CompareParams(steer_method="bearings"))
    assert c.usable
    want = math.atan2(-y, -x)  # from the robot to the keyframe, keyframe (= world) frame
    got = math.atan2(c.route_direction[1], c.route_direction[0])
    assert abs(math.remainder(c.rotation - heading, 2 * math.pi)) > math.radians(3)  # the vote
    assert abs(math.remainder(got - want, 2 * math.pi)) < math.radians(6)
    assert np.hypot(*c.route_direction) == pytest.approx(1.0)
    # a homing law's route direction is its robot-frame direction turned by the compass
    h = compare_views(cur, kf, CompareParams(steer_method="hsvs"))
    turned = math.atan2(h.direction[1], h.direction[0]) + h.rotation
    assert math.atan2(h.route_direction[1], h.route_direction[0]) == pytest.approx(
        math.remainder(turned, 2 * math.pi), abs=1e-9
    )


def test_parallax_compass_is_not_biased_by_the_translation():
    """Away from the keyframe, near features' parallax pulls the voted rotation (a mean of
    bearing differences) off; the joint estimate models the parallax. Over ten random scenes
    0.3 m from the keyframe its error is smaller on the whole and never large."""
    errors = {"vote": [], "parallax": []}
    for seed in range(10, 20):
        rng = np.random.default_rng(seed)
        marks = _landmarks(rng, n=120)
        desc = rng.integers(0, 256, (120, 128), dtype=np.uint8)
        kf = _features(_bearings(marks, 0.0, 0.0, 0.0), 10.0 / np.hypot(*marks.T), desc)
        x, y, th = -0.3, -0.1, 0.5
        cur = _features(_bearings(marks, x, y, th), 10.0 / np.hypot(*(marks - (x, y)).T), desc)
        for compass in errors:
            c = compare_views(cur, kf, CompareParams(compass=compass))
            errors[compass].append(abs(math.remainder(c.rotation - th, 2 * math.pi)))
    assert np.median(errors["parallax"]) < np.median(errors["vote"])
    assert max(errors["parallax"]) < math.radians(0.5)


def test_consensus_vote_takes_the_rotation_most_matches_agree_with():
    # 25 true matches whose bearing differences spread over 0..0.4 rad (parallax of near
    # features), 15 false ones piled within 0.02 rad of pi (two walls of one texture), 10 at
    # random. The plain vote takes the sharp peak at pi; within 1 rad of it lie the 15 (and a
    # few random ones), within 1 rad of 0.2 the 25: the consensus is the true rotation, minus
    # the mean difference, -0.2 (give or take the random ones within the window)
    rng = np.random.default_rng(0)
    d = np.r_[rng.uniform(0.0, 0.4, 25), math.pi + rng.uniform(-0.02, 0.02, 15),
              rng.uniform(-math.pi, math.pi, 10)]  # fmt: skip
    ref = rng.uniform(-math.pi, math.pi, d.size)
    b = wrap_angle(ref + d)
    plain = reject_outliers(b, ref, 1.0)
    assert abs(plain.rotation) > math.pi - 0.1 and plain.inliers.sum() < 25
    vote = consensus_vote(b, ref, 1.0)
    assert vote.rotation == pytest.approx(-0.2, abs=0.1)
    assert vote.inliers[:25].all() and not vote.inliers[25:40].any()
    # one cluster (no rival more than the threshold away): the plain vote, unchanged
    one = consensus_vote(b[:25], ref[:25], 1.0)
    assert one.rotation == reject_outliers(b[:25], ref[:25], 1.0).rotation
    # the navigator's comparisons vote so, teach's keyframe criterion as before
    from topo_nav.nav.params import NavParams

    assert NavParams().compare.consensus and not CompareParams().consensus
