"""Teacher: keyframes when the view changes, odometry-cost edges, loop closure, kill safety."""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from topo_nav.errors import MapFileError
from topo_nav.homing.features import extract_features
from topo_nav.homing.synthetic import synthetic_panorama
from topo_nav.nav.map import TopoMap, keep_strongest
from topo_nav.nav.teach import Teacher, TeachParams

ROOT = Path(__file__).resolve().parents[1]


def test_still_or_turning_views_add_no_keyframe(tmp_path):
    pano = synthetic_panorama(360, 64, seed=5)
    with TopoMap.create(tmp_path / "m.db") as m:
        t = Teacher(m)
        first = t.observe(pano, (0.0, 0.0, 0.0), force=True, label="start")
        assert first.node is not None
        for k in (0, 7, -40, 90):  # the same place, turned by k columns
            ev = t.observe(np.roll(pano, k, axis=1), (0.0, 0.0, 0.0))
            assert ev.node is None
            assert ev.comparison.usable and ev.comparison.error < 0.02
            assert ev.comparison.rotation == pytest.approx(2 * math.pi * k / 360, abs=0.02)
        # an unrelated view: too few inliers, a keyframe
        ev = t.observe(synthetic_panorama(360, 64, seed=6), (0.5, 0.0, 0.0))
        assert ev.node is not None
        assert len(m) == 2
        assert m.node(first.node).info.label == "start"


def test_threshold_validation():
    with pytest.raises(ValueError, match="keyframe_inliers"):
        TeachParams(keyframe_inliers=5)
    with pytest.raises(ValueError, match="keyframe_error"):
        TeachParams(keyframe_error=0.0)


@pytest.fixture(scope="module")
def office():
    from sim.world import World

    with World.from_spec("office") as w:
        yield w


def _drive(teacher, world, points, step=0.1):
    """Observe renders every ``step`` metres along a polyline (odometry = true pose)."""
    nodes, closures = [], []
    pts = np.asarray(points, float)
    for a, b in itertools.pairwise(pts):
        heading = math.atan2(b[1] - a[1], b[0] - a[0])
        n = max(1, round(np.hypot(*(b - a)) / step))
        for s in np.linspace(0, 1, n + 1)[(0 if not nodes else 1) :]:
            x, y = a + s * (b - a)
            pose = (float(x), float(y), heading)
            ev = teacher.observe(world.render_panorama(*pose), pose, pose, force=not nodes)
            if ev.node is not None:
                nodes.append(ev.node)
                closures.extend((ev.node, c) for c in ev.closures)
    return nodes, closures


def test_keyframes_along_a_route_and_odometry_edges(tmp_path, office):
    with TopoMap.create(tmp_path / "r.db", {"world": "office"}) as m:
        t = Teacher(m)
        nodes, _ = _drive(t, office, [(1.5, 1.5), (3.5, 1.5)])
        # the view changes as the robot drives: several keyframes, not one per frame
        assert 3 <= len(nodes) <= 20
        infos = {n.id: n for n in m.nodes()}
        edges = [e for e in m.edges() if e.kind == "route"]
        assert len(edges) == len(nodes) - 1
        for e in edges:
            # cost = odometry distance driven between the two keyframes (a straight line here)
            pa, pb = infos[e.a].odom_pose, infos[e.b].odom_pose
            assert e.cost == pytest.approx(math.dist(pa[:2], pb[:2]), abs=1e-6)
        assert {infos[n].route for n in nodes} == {0}


def test_loop_closure_joins_two_routes_through_one_place(tmp_path, office):
    with TopoMap.create(tmp_path / "c.db", {"world": "office"}) as m:
        t = Teacher(m)
        first, _ = _drive(t, office, [(1.5, 1.5), (3.0, 1.5)])
        t.start_route()
        # the second route crosses the first at (2.2, 1.5), heading north
        second, closures = _drive(t, office, [(2.2, 0.7), (2.2, 2.3)])
        assert closures, "no loop closure where the routes cross"
        gt = {n.id: n.gt_pose for n in m.nodes()}
        for new, old in closures:
            assert new in second and old in first
            # "one place" to the localizer: the confirmed node is the nearest of the first
            # route, within a metre (the first view of route 2 is 0.8 m from route 1)
            assert math.dist(gt[new][:2], gt[old][:2]) < 1.0
            nearest = min(first, key=lambda n: math.dist(gt[n][:2], gt[new][:2]))
            assert math.dist(gt[old][:2], gt[nearest][:2]) < 0.5
        assert any(e.kind == "loop_closure" for e in m.edges())
        assert nx.has_path(m.graph(), first[0], second[-1])


def test_teach_killed_with_sigkill_leaves_a_readable_map(tmp_path):
    path = tmp_path / "killed.db"
    script = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r})
        from topo_nav.nav.map import TopoMap
        from topo_nav.homing.synthetic import synthetic_panorama
        from topo_nav.nav.teach import Teacher
        m = TopoMap.create({str(path)!r})
        t = Teacher(m)
        k = 0
        while True:  # every view unlike the last: a keyframe per view, until killed
            t.observe(synthetic_panorama(360, 64, seed=k), (0.1 * k, 0.0, 0.0))
            k += 1
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                with TopoMap.open(path, readonly=True) as m:
                    if len(m) >= 5:
                        break
            except MapFileError:  # not there yet, or its tables are being created
                pass
            time.sleep(0.1)
        else:
            pytest.fail("the teach subprocess wrote no 5 nodes in 60 s")
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    # `topo-nav map info` opens the map the killed teach left, before anything else touches it
    cli = subprocess.run([sys.executable, str(ROOT / "cli.py"), "map", "info", str(path),
                          "--json"], capture_output=True, text=True, check=False)
    assert cli.returncode == 0, cli.stderr
    assert json.loads(cli.stdout)["nodes"] >= 5
    with TopoMap.open(path) as m:
        info = m.info()
        n = len(m)
        assert n >= 5 and info["nodes"] == n
        edges = m.edges()
        # every node written has its edge to the previous one (one transaction for both)
        assert len(edges) == n - 1
        last = m.node(m.nodes()[-1].id)  # the last node reads back whole
        assert len(last.features) > 0


def _unrelated(k: int) -> np.ndarray:
    """View k of a sequence in which every view is unrelated to the last (no inliers)."""
    return synthetic_panorama(360, 64, seed=100 + k)


def test_keyframe_spacing_is_bounded_by_odometry(tmp_path):
    # every view is unrelated to the last: fewer than 2 * 12 inliers, "about to lose the
    # keyframe", so each one is written although they are 0.05 m apart, under the 0.15 m
    # minimum: the lower bound never hides a real loss of the view
    with TopoMap.create(tmp_path / "a.db") as m:
        t = Teacher(m, TeachParams(keyframe_min_distance=0.15))
        for k in range(6):
            t.observe(_unrelated(k), (0.05 * k, 0.0, 0.0), force=k == 0)
        assert len(m) == 6
    # the same place seen again and again (one panorama, the robot "moving" by odometry
    # only): nothing changes in the view, so only the upper bound writes keyframes: 0.45 m,
    # reached at every 5th step of 0.1 m: x = 0, 0.5, 1.0, 1.5 (up to 1.9 m)
    pano = synthetic_panorama(360, 64, seed=5)
    with TopoMap.create(tmp_path / "b.db") as m:
        t = Teacher(m, TeachParams(keyframe_min_distance=0.1, keyframe_max_distance=0.45))
        for k in range(20):
            t.observe(pano, (0.1 * k, 0.0, 0.0), force=k == 0)
        xs = [n.odom_pose[0] for n in m.nodes()]
        assert xs == pytest.approx([0.0, 0.5, 1.0, 1.5], abs=1e-6)
    with pytest.raises(ValueError, match="keyframe_max_distance"):
        TeachParams(keyframe_min_distance=1.0, keyframe_max_distance=0.5)


def test_a_bend_between_keyframes_writes_one_where_the_path_leaves_their_line(tmp_path):
    # one view all along (nothing changes in it), driven 1 m east and then north in steps of
    # 0.05 m: the path strays from the straight line back to the keyframe at (0, 0) by
    # y / sqrt(1 + y^2) at (1, y), past 0.1 m first at y = 0.15 (0.148; 0.0995 at y = 0.10),
    # and a keyframe is written there; then none until the upper bound, 2 m on
    pano = synthetic_panorama(360, 64, seed=5)
    path = [(0.05 * k, 0.0) for k in range(21)] + [(1.0, 0.05 * k) for k in range(1, 21)]
    with TopoMap.create(tmp_path / "l.db") as m:
        t = Teacher(m, TeachParams(keyframe_chord_error=0.1))
        for k, (x, y) in enumerate(path):
            t.observe(pano, (x, y, 0.0), force=k == 0)
        assert [n.odom_pose[:2] for n in m.nodes()] == [
            pytest.approx((0.0, 0.0)), pytest.approx((1.0, 0.15))]
    # a straight route of the same length: only the start
    with TopoMap.create(tmp_path / "s.db") as m:
        t = Teacher(m, TeachParams(keyframe_chord_error=0.1))
        for k in range(40):
            t.observe(pano, (0.05 * k, 0.0, 0.0), force=k == 0)
        assert len(m) == 1


def test_standing_still_while_teaching_keeps_one_point_of_the_chord(tmp_path):
    # the chord test keeps the odometry positions since the last keyframe; a robot standing
    # for 500 frames (a pause while teaching, a bag recorded at rest) is one position, not 500
    # (each frame's chord test reads them all), and then the bend is found as it would be
    pano = synthetic_panorama(360, 64, seed=5)
    with TopoMap.create(tmp_path / "m.db") as m:
        t = Teacher(m, TeachParams(keyframe_chord_error=0.1))
        t.observe(pano, (0.0, 0.0, 0.0), force=True)
        for _ in range(500):
            t.observe(pano, (0.5, 0.0, 0.0))
        assert t._since == [(0.0, 0.0), (0.5, 0.0)]
        for k in range(1, 11):
            t.observe(pano, (0.5 + 0.05 * k, 0.05 * k, 0.0))  # 0.25 m off by (1.0, 0.5)
        assert len(m) == 2


def test_the_inlier_threshold_follows_what_the_keyframe_can_match(tmp_path):
    with TopoMap.create(tmp_path / "c.db") as m:
        t = Teacher(m, TeachParams(keyframe_inliers=45, keyframe_inlier_fraction=0.35))
        pano = synthetic_panorama(360, 64, seed=5)
        t.observe(pano, force=True)
        # no view against the new keyframe yet: the floor, 2 * 12
        assert t.inlier_threshold() == 24
        ev = t.observe(np.roll(pano, 3, axis=1))  # the keyframe against itself, turned
        n = ev.comparison.inliers
        assert ev.node is None and n > 45
        # a rich scene: 0.35 * n above 45, so the absolute 45 applies
        assert t.inlier_threshold() == min(45, max(24, math.ceil(0.35 * n)))


def test_a_routes_end_just_past_the_last_keyframe_moves_into_it(tmp_path):
    # one place seen again and again while odometry moves on: keyframes only by the upper
    # bound, at x = 0, 0.5, 1.0, 1.5; then the route's end, forced, 5 cm past the last one
    pano = synthetic_panorama(360, 64, seed=5)
    end_view = synthetic_panorama(360, 64, seed=9)
    params = TeachParams(keyframe_min_distance=0.1, keyframe_max_distance=0.45)
    for end_x, moved in ((1.55, True), (1.62, False)):
        with TopoMap.create(tmp_path / f"{end_x}.db") as m:
            t = Teacher(m, params)
            for k in range(16):
                t.observe(pano, (0.1 * k, 0.0, 0.0), force=k == 0,
                          label="start" if k == 0 else None)  # fmt: skip
            last = max(m.node_ids())
            end = (end_x, 0.0, 0.0)
            ev = t.observe(end_view, end, end, force=True, label="end")
            assert ev.moved is moved
            xs = [n.odom_pose[0] for n in m.nodes()]
            g = m.graph()
            if moved:  # one node at the end: the end's view, pose and label, its edge longer
                assert ev.node == last and xs == pytest.approx([0.0, 0.5, 1.0, end_x], abs=1e-6)
                node = m.node(last)
                assert node.info.label == "end" and node.info.gt_pose[0] == pytest.approx(end_x)
                # the end's view, not the one it replaced (the node before still has that)
                assert not np.array_equal(m.thumbnail(last), m.thumbnail(last - 1))
                want = keep_strongest(extract_features(end_view), m.params.max_features)
                assert node.features.bearings == pytest.approx(want.bearings, abs=1e-3)
                assert g.edges[last - 1, last]["cost"] == pytest.approx(end_x - 1.0, abs=1e-6)
                assert m.labels() == {"start": int(min(m.node_ids())), "end": last}
            else:  # 0.12 m on: over the 0.1 m least spacing, a node of its own
                assert ev.node == last + 1 and xs == pytest.approx([0.0, 0.5, 1.0, 1.5, end_x])
                assert g.edges[last, last + 1]["cost"] == pytest.approx(end_x - 1.5, abs=1e-6)
    # a route of one labelled node: its end is a node of its own, however near
    with TopoMap.create(tmp_path / "short.db") as m:
        t = Teacher(m, params)
        t.observe(pano, (0.0, 0.0, 0.0), force=True, label="start")
        ev = t.observe(end_view, (0.03, 0.0, 0.0), force=True, label="end")
        assert not ev.moved and len(m) == 2


def test_a_closure_across_routes_is_checked_by_odometry_through_one_joining_them(tmp_path):
    # route 0: five unrelated places 2 m apart on a line; route 1 (its own odometry frame,
    # turned: it drives along y) starts at route 0's start, the closure tying the two frames
    with TopoMap.create(tmp_path / "x.db") as m:
        t = Teacher(m)
        for k in range(5):
            t.observe(_unrelated(k), (2.0 * k, 0.0, 0.0), force=k == 0)
        t.start_route()
        start = t.observe(_unrelated(0), (0.0, 0.0, 0.0), force=True)
        assert start.closures == (0 + min(m.node_ids()),)
        t.observe(_unrelated(50), (0.0, 2.0, 1.57))
        # route 0's place 6 m from the start, seen 2.5 m from route 1's start: a look-alike
        # (3.5 m off, more than 1.5 m plus 5 % drift of 8.5 m), not the place
        fake = t.observe(_unrelated(3), (0.0, 2.5, 1.57))
        assert fake.node is not None and fake.closures == ()
        t.observe(_unrelated(51), (0.0, 5.0, 1.57))
        # route 0's place 8 m from the start, seen 8.2 m from route 1's start: joined
        real = t.observe(_unrelated(4), (0.0, 8.2, 1.57))
        assert real.closures == (4 + min(m.node_ids()),)
    # without the tie (route 1 starts elsewhere), nothing bounds it: the look-alike is joined
    with TopoMap.create(tmp_path / "y.db") as m:
        t = Teacher(m)
        for k in range(5):
            t.observe(_unrelated(k), (2.0 * k, 0.0, 0.0), force=k == 0)
        t.start_route()
        t.observe(_unrelated(60), (0.0, 0.0, 0.0), force=True)
        assert t.observe(_unrelated(3), (0.0, 2.5, 1.57)).closures == (3 + min(m.node_ids()),)


def test_a_closure_within_a_route_joins_one_place_not_two_legs_of_a_u(tmp_path):
    # one route out east along y = 0 (places 0-3, 1 m apart) and back west along y = 1.0
    # (its own places): place 1's view seen again 1.0 m from where it was taught, 5.0 m of
    # route later (2 m on east, 1 m across, 2 m back), is refused: more than 0.5 m + 5 % of
    # 5.0 m = 0.75 m (closure_place_gap; the old bound, 1.5 m, joined them)
    def route_back(back_y: float):
        with TopoMap.create(tmp_path / f"u{back_y}.db") as m:
            t = Teacher(m)
            for k in range(4):
                t.observe(_unrelated(k), (1.0 * k, 0.0, 0.0), force=k == 0)
            t.observe(_unrelated(70), (3.0, back_y, 3.14))
            t.observe(_unrelated(71), (2.0, back_y, 3.14))
            return t.observe(_unrelated(1), (1.0, back_y, 3.14)), min(m.node_ids())

    u, _ = route_back(1.0)
    assert u.node is not None and u.closures == ()
    # the same 0.4 m apart (a route that comes back along its own way): joined
    near, first = route_back(0.4)
    assert near.closures == (1 + first,)


def _stretched(k: int, factor: float = 1.2) -> np.ndarray:
    """View k stretched ``factor`` times in height round its middle row: its features larger,
    as seen from nearer the things they are on (scale error 0.017, 56 of 129 inliers against
    k's keyframe for k = 1, still a closure's 40)."""
    import cv2

    view = _unrelated(k)
    h, w = view.shape[:2]
    tall = cv2.resize(view, (w, round(h * factor)), interpolation=cv2.INTER_LINEAR)
    top = (tall.shape[0] - h) // 2
    return np.ascontiguousarray(tall[top : top + h])


def test_a_place_is_joined_once_from_its_nearest_node(tmp_path):
    # one route out east along y = 0 (places 0-3, 1 m apart) and back along it: place 1 seen
    # again at x = 1.2 (0.2 m off) and at x = 0.55 (0.45 m off, inside the 0.5 m place gap
    # plus drift), the two 0.65 m apart by odometry, one with place 1's view as taught (scale
    # error 0), the other stretched (0.017)
    def back(first: np.ndarray | None, second: np.ndarray, at: float = 0.55):
        with TopoMap.create(tmp_path / f"p{len(list(tmp_path.iterdir()))}.db") as m:
            t = Teacher(m)
            for k in range(4):
                t.observe(_unrelated(k), (1.0 * k, 0.0, 0.0), force=k == 0)
            t.observe(_unrelated(80), (3.0, 0.0, 3.14))
            t.observe(_unrelated(81), (2.0, 0.0, 3.14))
            one = None if first is None else t.observe(first, (1.2, 0.0, 3.14))
            t.observe(_unrelated(82), ((1.2 + at) / 2, 0.0, 3.14))
            two = t.observe(second, (at, 0.0, 3.14))
            closures = {(e.a, e.b) for e in m.edges() if e.kind == "loop_closure"}
            return one, two, min(m.node_ids()), closures

    # alone, the stretched view is joined: the place gap lets it in
    _, alone, first, closures = back(None, _stretched(1))
    assert alone.closures == (1 + first,) and closures == {(1 + first, alone.node)}
    # after the view as taught 0.65 m back, the stretched one (a larger error) is not there
    same, other, first, closures = back(_unrelated(1), _stretched(1))
    assert same.closures == (1 + first,) and other.node is not None and other.closures == ()
    assert closures == {(1 + first, same.node)}
    # the same 0.35 m after it (within the place gap of it): both may be at the place, joined
    same, other, first, closures = back(_unrelated(1), _stretched(1), at=0.85)
    assert same.closures == (1 + first,) and other.closures == (1 + first,)
    assert closures == {(1 + first, same.node), (1 + first, other.node)}
    # the other way round the nearer view comes second: joined, and the farther closure
    # made before it is taken out of the map
    other, same, first, closures = back(_stretched(1), _unrelated(1))
    assert other.closures == (1 + first,) and same.closures == (1 + first,)
    assert closures == {(1 + first, same.node)}
    # within the place gap of the farther one, the nearer leaves it in
    other, same, first, closures = back(_stretched(1), _unrelated(1), at=0.85)
    assert closures == {(1 + first, same.node), (1 + first, other.node)}


def test_a_closure_made_from_a_place_is_not_one_onto_it(tmp_path):
    # one route past one place three times: node 5 joined node 1 (its view against node 1's
    # keyframe, error 0.12); node 9, 0.6 m from node 1, now joins node 5. The closure 5-1 is
    # made *from* node 5: it says nothing of how near node 9 is to node 5, and stays
    with TopoMap.create(tmp_path / "m.db") as m:
        t = Teacher(m)
        t._route_odom = {1: (0.0, 0.0, 0.0), 5: (0.3, 0.0, 0.0), 9: (0.6, 0.0, 0.0)}
        t._closure_errors = {(5, 1): 0.12}
        assert t._farther_closures(9, 5) == []
        assert not t._joined_nearer(9, 5, 0.2)
        # a closure onto node 1 from node 5 is one: node 9 is 0.6 m from node 5 by odometry
        t._route_odom[9] = (0.9, 0.0, 0.0)
        assert t._farther_closures(9, 1) == [(5, 0.12)]


def _faint(pano: np.ndarray, gain: float) -> np.ndarray:
    """The panorama with its contrast scaled by ``gain`` round mid-grey (a plain wall)."""
    return np.clip((pano.astype(np.float64) - 128.0) * gain + 128.0, 0, 255).astype(np.uint8)


def test_a_plain_scene_lowers_the_contrast_threshold_for_the_whole_map(tmp_path):
    from topo_nav.homing.features import FeatureParams
    from topo_nav.nav.keyframe import CONTRAST_KEY, map_features

    textured = synthetic_panorama(360, 64, seed=5)
    faint = _faint(textured, 0.2)
    counts = {ct: len(extract_features(faint, FeatureParams(contrast_threshold=ct)))
              for ct in (0.04, 0.02, 0.01, 0.005)}  # fmt: skip
    assert counts[0.04] < 100 <= counts[0.005]  # the case is what it should show
    want = next(ct for ct in (0.04, 0.02, 0.01, 0.005) if counts[ct] >= 100)
    with TopoMap.create(tmp_path / "faint.db") as m:
        t = Teacher(m)
        t.observe(faint, (0.0, 0.0, 0.0), force=True)
        assert m.meta[CONTRAST_KEY] == want < 0.04
        assert t.params.compare.features.contrast_threshold == want
        # every later comparison with the map extracts alike; a second route keeps it
        assert map_features(FeatureParams(), m.meta).contrast_threshold == want
        t2 = Teacher(m)
        t2.observe(textured, (0.0, 0.0, 0.0), force=True)
        assert m.meta[CONTRAST_KEY] == want == t2.params.compare.features.contrast_threshold
    with TopoMap.create(tmp_path / "textured.db") as m:
        Teacher(m).observe(textured, force=True)
        assert m.meta[CONTRAST_KEY] == 0.04
    # a map taught before the key existed: the caller's threshold
    assert map_features(FeatureParams(contrast_threshold=0.03), {}).contrast_threshold == 0.03
