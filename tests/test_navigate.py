"""Navigator: steering and arrival functions, and whole runs through a robot that has no pose.

The runs use a *cell world* without a simulator: every place of a small map has its own seeded
synthetic panorama; the robot (exact unicycle kinematics inside) sees the panorama of the place
nearest to it, rolled by its heading (the project convention: turning counter-clockwise by d is
``np.roll(pano, d * W / 2pi, axis=1)``). So the compass is exact, other places' views do not
match at all, and a node is reached when the robot enters its cell. The navigator only gets
``panorama``, ``set_velocity``, ``step`` and ``collided``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from topo_nav.homing.features import extract_features
from topo_nav.homing.synthetic import synthetic_panorama
from topo_nav.nav.keyframe import ViewComparison, route_frame
from topo_nav.nav.localize import global_descriptor
from topo_nav.nav.map import TopoMap, keep_strongest
from topo_nav.nav.navigate import Navigator, NavParams, follow_command, node_passed
from topo_nav.nav.robot import FakeRobot

W, H = 360, 64
P = NavParams()


# --------------------------------------------------------------------------- pure functions


def _view(inliers: int, usable: bool = True) -> ViewComparison:
    return ViewComparison(inliers, inliers, 0.5, 0.0, np.zeros(2), 0.0, usable)


def test_route_frame_known_answers():
    # keyframe straight ahead, robot aligned: all along
    assert route_frame(np.array([1.0, 0.0]), 0.0) == pytest.approx((1.0, 0.0))
    # robot turned 90 deg left of the keyframe heading: the keyframe ahead along the route is to
    # its right (-y in the robot frame)
    assert route_frame(np.array([0.0, -1.0]), math.pi / 2) == pytest.approx((1.0, 0.0), abs=1e-12)
    # driving the edge backward: a keyframe "behind" the taught heading is ahead of travel
    assert route_frame(np.array([1.0, 0.0]), math.pi, backward=True) == pytest.approx(
        (1.0, 0.0), abs=1e-12
    )
    # keyframe to the left of the route: lateral > 0
    along, lateral = route_frame(np.array([1.0, 1.0]) / math.sqrt(2), 0.0)
    assert along > 0 and lateral == pytest.approx(math.sqrt(0.5))


def test_follow_command_holds_heading_and_corrects_laterally():
    v, omega = follow_command(0.0, 0.0, 0.25, P)
    assert (v, omega) == pytest.approx((0.25, 0.0))
    # turned right of the route (heading < 0): turn left
    assert follow_command(-0.3, 0.0, 0.25, P)[1] > 0
    # route to the left (lateral > 0), aligned: turn left, by at most max_approach * k_heading
    v, omega = follow_command(0.0, 1.0, 0.25, P)
    assert omega == pytest.approx(P.follow.k_heading * P.follow.max_approach) and 0 < v < 0.25
    # far off the heading: turn on the spot
    v, omega = follow_command(2.0, 0.0, 0.25, P)
    assert v == 0.0 and omega < 0


def test_node_passed_rules():
    # next node unusable: never pass
    assert node_passed(_view(80), _view(5, False), -1.0, 10, 5, P) == (False, 0)
    # current lost, next usable: pass
    assert node_passed(_view(5, False), _view(40), 1.0, 0, 0, P)[0]
    # next has more inliers: pass after pass_cycles consecutive cycles
    ahead = 0
    for k in range(P.follow.pass_cycles):
        passed, ahead = node_passed(_view(50), _view(60), 1.0, 0, ahead, P)
        assert passed == (k == P.follow.pass_cycles - 1)
    # along-route component negative: pass only after min_node_cycles
    assert not node_passed(_view(60), _view(50), -0.5, P.follow.min_node_cycles - 1, 0, P)[0]
    assert node_passed(_view(60), _view(50), -0.5, P.follow.min_node_cycles, 0, P)[0]
    # neither rule before min_driven (half the edge) has been driven, but a lost view does;
    # cycles spent turning on the spot do not count
    assert not node_passed(_view(60), _view(50), -0.5, 20, 0, P, driven=0.29, min_driven=0.3)[0]
    assert not node_passed(_view(50), _view(60), 1.0, 20, 5, P, driven=0.29, min_driven=0.3)[0]
    assert node_passed(_view(60), _view(50), -0.5, 6, 0, P, driven=0.3, min_driven=0.3)[0]
    assert node_passed(_view(5, False), _view(40), 1.0, 0, 0, P, driven=0.0, min_driven=0.3)[0]
    # ... but not twice in a row: after a node passed on a lost view, the next one needs half
    # of min_driven
    lost = {"min_driven": 0.3, "lost_pass": True}
    assert not node_passed(_view(5, False), _view(40), 1.0, 0, 0, P, driven=0.14, **lost)[0]
    assert node_passed(_view(5, False), _view(40), 1.0, 0, 0, P, driven=0.15, **lost)[0]
    # where the parallax is weak the along rule waits for min_along; the inlier rule and a
    # lost view do not
    weak = {"min_driven": 0.3, "min_along": 0.8}
    assert not node_passed(_view(60), _view(50), -0.5, 20, 0, P, driven=0.79, **weak)[0]
    assert node_passed(_view(60), _view(50), -0.5, 20, 0, P, driven=0.8, **weak)[0]
    assert node_passed(_view(50), _view(60), 1.0, 20, 5, P, driven=0.3, **weak)[0]
    assert node_passed(_view(5, False), _view(40), 1.0, 0, 0, P, driven=0.0, **weak)[0]
    # across a loop closure (by_inliers False) the inlier rule does not pass, the along rule
    # and a lost view still do
    assert not node_passed(_view(50), _view(60), 1.0, 20, 5, P, by_inliers=False)[0]
    assert node_passed(_view(60), _view(50), -0.5, 20, 0, P, by_inliers=False)[0]
    assert node_passed(_view(5, False), _view(40), 1.0, 0, 0, P, by_inliers=False)[0]


# --------------------------------------------------------------------------- the cell world

# places: (x, y); route 0 goes 1 -> 2 -> 3 east; route 1 is a detour from place 0 round to
# place 2 (north, east, south), its first and last nodes at the same places as nodes 1 and 3.
PLACES = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (0.0, 1.0), (0.0, 2.0), (1.0, 2.0), (2.0, 2.0),
          (2.0, 1.0)]  # fmt: skip
# (place, taught heading [rad]) per node, in teaching order; node ids are 1..10
E, N, S = 0.0, math.pi / 2, -math.pi / 2
NODES = [(0, E), (1, E), (2, E), (0, N), (3, N), (4, E), (5, E), (6, S), (7, S), (2, S)]
ROUTE = [0, 0, 0, 1, 1, 1, 1, 1, 1, 1]


def _base(place: int) -> np.ndarray:
    return synthetic_panorama(W, H, seed=100 + place)


def _render(x: float, y: float, theta: float) -> np.ndarray:
    return np.roll(_base(_place(x, y)), round(theta * W / (2 * math.pi)), axis=1)


@pytest.fixture(scope="module")
def cell_map(tmp_path_factory):
    path = tmp_path_factory.mktemp("nav") / "cells.db"
    with TopoMap.create(path, {"world": "cells"}) as m:
        ids = []
        for (place, heading), route in zip(NODES, ROUTE, strict=True):
            pano = _render(*PLACES[place], heading)
            ids.append(
                m.add_node(
                    keep_strongest(extract_features(pano), 200),
                    thumbnail=pano,
                    descriptor=global_descriptor(pano),
                    gt_pose=(*PLACES[place], heading),
                    route=route,
                    label={2: "G"}.get(len(ids)),
                )
            )
        for a, b in itertools.pairwise(ids):
            if ROUTE[a - 1] == ROUTE[b - 1]:
                m.add_edge(a, b, 1.0, kind="route")
        m.add_edge(1, 4, 0.3, kind="loop_closure")
        m.add_edge(3, 10, 0.3, kind="loop_closure")
    return path


class PoselessRobot:
    """Panorama, velocity, time and a bumper: nothing that tells where it is."""

    def __init__(self, pose, wall=None, blind=None):
        self._fake = FakeRobot(_render, pose, max_speed=0.5, max_turn_rate=2.0)
        self._wall = wall  # (x0, x1, half width): a box across route 0 between x0 and x1
        self._blind = blind  # (t0, t1): robot time during which the camera sees noise
        self._rng = np.random.default_rng(0)

    def panorama(self):
        t = self._fake.time
        if self._blind and self._blind[0] <= t < self._blind[1]:
            return self._rng.integers(0, 256, (H, W), dtype=np.uint8)
        return self._fake.panorama()

    def set_velocity(self, v, omega):
        self._fake.set_velocity(v, omega)

    def step(self, dt):
        self._fake.step(dt)

    def collided(self):
        if self._wall is None:
            return False
        x, y, _ = self._fake.ground_truth_pose()
        return self._wall[0] < x < self._wall[1] and abs(y) < self._wall[2]

    def where(self):  # for the test's judgement only, never given to the navigator
        return self._fake.ground_truth_pose()


def _place(x: float, y: float) -> int:
    return int(np.argmin([math.hypot(x - px, y - py) for px, py in PLACES]))


def _go(cell_map, robot, goal="G", **params):
    with TopoMap.open(cell_map, readonly=True) as m:
        nav = Navigator(m, robot, NavParams(max_time=200.0, **params))
        return nav.goto(goal)


def test_robot_exposes_no_pose():
    r = PoselessRobot((0.0, 0.0, 0.0))
    assert not any(hasattr(r, name) for name in ("odometry", "ground_truth_pose", "pose"))


def test_goto_along_a_route_without_any_pose(cell_map):
    robot = PoselessRobot((0.0, 0.05, 0.4))
    res = _go(cell_map, robot)
    x, y, th = robot.where()
    assert res.reached, res.reason
    assert res.replans == 0 and res.start_node == 1
    assert res.visited == (1, 2, 3)
    assert _place(x, y) == 2  # inside the goal's cell
    assert abs(math.remainder(th - E, 2 * math.pi)) < math.radians(3.5)  # aligned by compass


def test_blocked_edge_replans_round_the_other_route(cell_map):
    robot = PoselessRobot((0.0, 0.0, 0.0), wall=(0.4, 1.6, 0.3))
    res = _go(cell_map, robot)
    x, y, th = robot.where()
    assert res.reached, res.reason
    # the bump re-plans once; crossing a cell corner may lose the view once more on the detour
    assert 1 <= res.replans <= 2
    assert (1, 2) in res.blocked and 2 not in res.visited
    assert {4, 5, 6, 10} <= set(res.visited)  # went round by route 1
    assert _place(x, y) == 2
    assert abs(math.remainder(th - E, 2 * math.pi)) < math.radians(3.5)


def test_lost_view_relocalizes_and_arrives(cell_map):
    robot = PoselessRobot((0.0, 0.0, 0.0), blind=(1.0, 4.0))
    res = _go(cell_map, robot)
    x, y, _ = robot.where()
    assert res.reached, res.reason
    assert res.replans >= 1
    assert _place(x, y) == 2


def test_not_localized_in_an_unknown_place(cell_map):
    robot = PoselessRobot((0.0, 0.0, 0.0), blind=(0.0, 1e9))
    res = _go(cell_map, robot)
    assert not res.reached and res.reason == "not localized" and res.start_node is None


def test_arrival_check_names_the_node_the_robot_is_really_at(cell_map):
    with TopoMap.open(cell_map, readonly=True) as m:
        # stopped in place 1 believing it is at the goal (node 3, place 2): node 2 matches
        nav = Navigator(m, PoselessRobot((1.0, 0.0, 0.3)))
        assert nav.arrival_rival(3) == 2
        # at the goal: no node more than check_min_distance away matches better; node 10, the
        # same place on the other route (a loop closure), does not count as elsewhere
        nav = Navigator(m, PoselessRobot((2.0, 0.0, -0.2)))
        assert nav.arrival_rival(3) is None and nav.arrival_rival(10) is None


def test_a_view_keeps_its_faint_key_points_only_when_dim(cell_map):
    from dataclasses import replace

    from topo_nav.nav.phases import Look

    pano = _render(0.0, 0.0, 0.0)  # node 1's place
    strong = len(extract_features(pano))  # the keyframes' threshold, 0.04
    faint = len(extract_features(pano, replace(P.compare.features, contrast_threshold=0.02)))
    dark = (pano.astype(np.uint16) // 3).astype(np.uint8)  # a third of the light
    dark_faint = len(extract_features(dark, replace(P.compare.features, contrast_threshold=0.02)))
    assert faint > strong and dark_faint > len(extract_features(dark))
    seen = []
    with TopoMap.open(cell_map, readonly=True) as m:
        for view in (pano, dark):
            robot = PoselessRobot((0.0, 0.0, 0.0))
            robot.panorama = lambda v=view: v
            # no exposure matching: the dark view stays dark
            nav = Navigator(m, robot, NavParams(match_exposure=False),
                            on_view=lambda p, f: seen.append(len(f)))  # fmt: skip
            nav.observe(Look((1, 2)))
        # (node 1's keyframe is that very view: not dim; the dark one has fewer than 0.75 of
        # its strong key points)
        assert len(extract_features(dark)) < 0.75 * len(nav.keyframe(1)) <= strong
    assert seen == [strong, dark_faint]


def test_cycles_carry_the_progress_along_the_path(cell_map):
    # the plain route 1 -> 2 -> 3: every cycle after the plan says 3 nodes in the path; the
    # count of nodes reached only grows, from 0 (homing on node 1) to 3 (stopped at the goal)
    cycles = []
    with TopoMap.open(cell_map, readonly=True) as m:
        nav = Navigator(m, PoselessRobot((0.0, 0.05, 0.4)), NavParams(max_time=200.0),
                        on_cycle=cycles.append)
        assert nav.goto("G").reached
    planned = [c for c in cycles if c.path_length]
    assert {c.path_length for c in planned} == {3}
    done = [c.path_done for c in planned]
    assert done == sorted(done) and done[0] == 0 and done[-1] == 3
    assert {c.phase for c in cycles if c.path_done == 3} <= {"dock", "align"}


def test_sector_change_counts_only_the_sector_round_the_bearing():
    from topo_nav.homing.panorama import column_of_bearing
    from topo_nav.nav.navigate import sector_change

    w, h = 360, 40
    before = np.full((h, w), 100, np.uint8)
    after = before.copy()
    # 20 columns round bearing +pi/2 (the left) change by 50 grey levels; 1 level of noise
    # everywhere else does not count (below 12)
    c = round(float(column_of_bearing(math.pi / 2, w)))
    after[:, c - 10 : c + 10] = 150
    after[:, : c - 10] += 1
    # the sector is +-45 deg = 90 of the 360 columns, 20 of them changed
    assert sector_change(before, after, math.pi / 2) == pytest.approx(20 / 91, abs=0.02)
    assert sector_change(before, after, -math.pi / 2) == 0.0
    assert sector_change(before, after, None) == pytest.approx(20 / 360)


def test_a_stale_frame_carries_the_turns_commanded_since_it_was_taken(cell_map):
    """A frozen camera hands over one frame three times while the robot turns: the compass of
    the stale frames, carried by ``Observation.turned``, follows the robot's true heading
    (node 1's keyframe faces east, heading 0); the frame's own compass stays where it was."""
    from topo_nav.nav.phases import Command, Look
    from topo_nav.nav.steering import heading_now

    robot = PoselessRobot((0.0, 0.0, 0.0))
    live = robot.panorama
    frozen = live()
    with TopoMap.open(cell_map, readonly=True) as m:
        nav = Navigator(m, robot, NavParams(match_exposure=False))
        first = nav.observe(Look((1,)))
        assert not first.stale and first.turned == 0.0
        assert abs(first.views[1].rotation) < 0.02
        robot.panorama = lambda: frozen
        for omega in (0.5, 0.3):
            nav._command(Command(0.0, omega), nav.state)
            obs = nav.observe(Look((1,)))
            assert obs.stale and obs.views[1].rotation == first.views[1].rotation
        true = robot.where()[2]
        assert true == pytest.approx(0.8 * P.dt, abs=1e-6)  # turned 0.16 rad on frozen frames
        assert obs.turned == pytest.approx(0.8 * P.dt)
        assert heading_now(obs.views[1].rotation, 0.0, 0.0, obs.turned) == \
            pytest.approx(true, abs=0.02)  # within a pixel of the 360-px panorama
        robot.panorama = live
        fresh = nav.observe(Look((1,)))
        assert not fresh.stale and fresh.turned == 0.0
        assert fresh.views[1].rotation == pytest.approx(true, abs=0.02)


def test_the_robots_own_last_view_tells_a_carrying_from_a_turn(cell_map):
    """Observation.succession compares each fresh frame with the last: a commanded turn of
    0.1 rad shows as 0.1 rad of view and of turn, no jump; the robot picked up and set down
    0.3 m on and 1 rad round (no command: the wheels turned nothing) shows 1 rad of view
    against 0 of turn, a jump. The true turns are the fake robot's poses."""
    from topo_nav.nav.phases import Command, Look
    from topo_nav.nav.robot import Pose

    robot = PoselessRobot((0.0, 0.0, 0.0))
    with TopoMap.open(cell_map, readonly=True) as m:
        nav = Navigator(m, robot, NavParams(match_exposure=False))
        assert nav.observe(Look((1,))).succession is None  # the first frame has no last
        nav._command(Command(0.0, 0.5), nav.state)
        turned = nav.observe(Look((1,))).succession
        assert turned.turn == pytest.approx(0.5 * P.dt)  # as commanded (no odometry)
        assert turned.rotation == pytest.approx(robot.where()[2], abs=0.02)
        assert turned.usable and not turned.jumped(nav.params)
        x, y, th = robot.where()
        robot._fake._pose = Pose(x + 0.3, y, th + 1.0)
        carried = nav.observe(Look((1,))).succession
        assert carried.turn == 0.0 and carried.rotation == pytest.approx(1.0, abs=0.05)
        assert carried.usable and carried.jumped(nav.params)
