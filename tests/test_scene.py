"""How fast the view changes along a route edge: the parallax strength of two keyframes.

The answer comes from geometry set up here: landmarks on a circle of radius R round the first
keyframe, the second keyframe d metres away. To first order a bearing changes by
``d sin(b) / R`` (``keyframe.bearing_offset``'s model with one feature distance of 1), so the
fitted offset is ``d / R``, per metre ``1 / R``, and the strength ``min(1, 1 / (R * 0.17))``
(0.17 per metre: ``scene.REFERENCE_OFFSET_PER_M``, the office's lower decile).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from topo_nav.homing.features import Features
from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav.scene import ERROR_FLOOR, SceneScale, parallax_strength


def _view(marks: np.ndarray, x: float, y: float, desc: np.ndarray) -> Features:
    b = wrap_angle(np.arctan2(marks[:, 1] - y, marks[:, 0] - x))
    n = len(b)
    return Features(
        bearings=b, scales=10.0 / np.hypot(marks[:, 0] - x, marks[:, 1] - y), descriptors=desc,
        columns=np.zeros(n), rows=np.zeros(n), responses=np.ones(n, dtype=np.float32),
        width=360, height=64,
    )  # fmt: skip


def _edge(radius: float, d: float, seed: int = 0) -> tuple[Features, Features]:
    rng = np.random.default_rng(seed)
    a = rng.uniform(-math.pi, math.pi, 150)
    marks = radius * np.column_stack((np.cos(a), np.sin(a)))
    desc = rng.integers(0, 256, (150, 128), dtype=np.uint8)
    return _view(marks, 0.0, 0.0, desc), _view(marks, d, 0.0, desc)


@pytest.mark.parametrize("radius", [12.0, 20.0, 40.0])
def test_far_features_give_a_weak_parallax(radius):
    a, b = _edge(radius, 1.0)
    assert parallax_strength(a, b, 1.0) == pytest.approx(1.0 / (radius * 0.17), rel=0.05)


def test_the_strength_is_per_metre_of_the_edge():
    # 1 m apart, features 20 m away: 1/3.4 = 0.294; counted as an edge of 2 m, half that
    a, b = _edge(20.0, 1.0)
    assert parallax_strength(a, b, 2.0) == pytest.approx(0.5 / 3.4, rel=0.05)


def test_near_features_are_as_strong_as_the_office():
    a, b = _edge(3.0, 0.5)  # 1 / (3 * 0.17) = 1.96: capped at 1
    assert parallax_strength(a, b, 0.5) == 1.0


def test_no_distance_or_no_match_is_unknown():
    a, b = _edge(20.0, 1.0)
    assert parallax_strength(a, b, 0.0) is None
    _, other = _edge(20.0, 1.0, seed=1)  # other descriptors: nothing matches
    assert parallax_strength(a, other, 1.0) is None


# ------------------------------------------------------------------ the error's floor

#: field:6's goal: 0.0132 of scale error and 0.077 of offset per metre (factors 0.1, clamped
#: from 0.088, and 0.077 / 0.17 = 0.453).
FIELD6 = SceneScale(0.0132, 0.077)


@pytest.mark.parametrize(
    ("scale", "expected"),
    [
        (SceneScale(), 0.07),  # no odometry distances: the threshold as tuned
        (SceneScale(0.30, 0.35), 0.07),  # a room: factor 1
        (SceneScale(0.06, 0.08), 0.028),  # field:3's 0.06 / 0.15 = 0.4: tightened, 0.028
        (FIELD6, 0.02),  # 0.07 x 0.1 = 0.007, under the floor of 0.02
    ],
)
def test_a_threshold_weighed_with_the_parallax_stops_at_the_error_floor(scale, expected):
    assert scale.near_error(0.07) == pytest.approx(expected)
    assert scale.floored(0.07) is (expected == ERROR_FLOOR)


def test_the_floor_never_raises_a_threshold_above_itself():
    # 0.012 x 0.1 = 0.0012; the floor 0.02 is above 0.012 itself: 0.012, untightened
    assert FIELD6.near_error(0.012) == pytest.approx(0.012)


def test_the_approach_is_by_the_parallax_where_the_error_is_floored():
    offset = np.array([0.03, 0.04])  # length 0.05
    # a room: the error over its factor 1
    assert SceneScale(0.30, 0.35).approach(0.2, offset, 0.07) == pytest.approx(0.2)
    # field:3, not floored: 0.02 / 0.4 = 0.05
    assert SceneScale(0.06, 0.08).approach(0.02, offset, 0.07) == pytest.approx(0.05)
    # field:6: 0.05 / 0.453 x 0.15 / 0.17 = 0.0974, whatever the error says
    assert FIELD6.approach(0.02, offset, 0.07) == pytest.approx(0.05 / (0.077 / 0.17) * 0.15 / 0.17)
    assert FIELD6.approach(0.5, offset, 0.07) == FIELD6.approach(0.0, offset, 0.07)
    # no offset (another homing law steers): the error over its factor, 0.02 / 0.1
    assert FIELD6.approach(0.02, np.zeros(2), 0.07) == pytest.approx(0.2)
