"""The goal's last decimetres by odometry (topo_nav/nav/carry.py), with made-up views.

The map, by its odometry: route 0 is nodes 1 (0, 0, 0), 2 (1, 0, 0), 3 (1.5, 0, 0) and the goal
4 (1.5, 0.4, pi/2), 0.4 m left of node 3 and turned a quarter left; node 10 (1.5, 0.3, 0) is
on route 1. The robot's odometry frame differs from the map's by an unknown rigid motion; the
tests put node 3's keyframe heading at pi/2 in it, so the map turns by phi = pi/2 into the
robot's frame: the goal's offset (0, 0.4) becomes (-0.4, 0), its heading pi/2 + pi/2 = pi.
"""

from __future__ import annotations

import math
from dataclasses import replace

import networkx as nx
import numpy as np
import pytest

from topo_nav.nav import carry
from topo_nav.nav import phases as ph
from topo_nav.nav.keyframe import ViewComparison
from topo_nav.nav.params import NavParams
from topo_nav.nav.phases import NavContext, NavState, Observation, Phase
from topo_nav.nav.stepkit import replan
from topo_nav.nav.steps import step

P = NavParams()
#: where the robot saw node 3 nearest: odometry (10, 5), node 3's keyframe heading pi/2, its
#: scale error 0.02 (below settle_error, 0.03: near the node)
FIX = (3, 10.0, 5.0, math.pi / 2, 0.02)
#: so the goal lies at (10 - 0.4, 5), heading pi, in the robot's odometry frame
GOAL = (9.6, 5.0, math.pi)


def _ctx(poses: dict | None = None, cost34: float | None = None) -> NavContext:
    g = nx.Graph()
    poses = poses or {1: (0.0, 0.0, 0.0), 2: (1.0, 0.0, 0.0), 3: (1.5, 0.0, 0.0),
                      4: (1.5, 0.4, math.pi / 2), 10: (1.5, 0.3, 0.0)}  # fmt: skip
    for n, (x, y, th) in poses.items():
        g.add_node(n, x=x, y=y, theta=th, route=1 if n == 10 else 0)
    for a, b in ((1, 2), (2, 3), (3, 4)):
        g.add_edge(a, b, cost=math.dist(poses[a][:2], poses[b][:2]), kind="route")
    if cost34 is not None:
        g.edges[3, 4]["cost"] = cost34
    g.add_edge(3, 10, cost=0.0, kind="loop_closure")
    return NavContext(g, 4, P)


def _view(inliers: int = 40, usable: bool = True, error: float = 0.3,
          rotation: float = 0.0) -> ViewComparison:  # fmt: skip
    return ViewComparison(inliers, inliers, 0.5, rotation, np.zeros(2), error, usable,
                          offset=np.zeros(2), route_direction=np.array([1.0, 0.0]))  # fmt: skip


def _lost(inliers: int = 5) -> ViewComparison:
    return _view(inliers, usable=False, error=0.0)


def _obs(views: dict, odometry=(10.1, 5.0, math.pi), collided: bool = False) -> Observation:
    return Observation(views, collided=collided, odometry=odometry)


def _following(k: int = 2, fix=FIX, **changes) -> NavState:
    """Homing on path[k] of 1-2-3-4 with the fix given."""
    s = NavState(phase=Phase.FOLLOW, path=(1, 2, 3, 4), k=k, edge_start=0.0,
                 edge_budget=40.0, last_target=(1, 2, 3, 4)[k], fix=fix)  # fmt: skip
    return replace(s, **changes)


def _same_pose(a, b) -> None:
    assert a is not None and a[:2] == pytest.approx(b[:2])
    assert math.cos(a[2] - b[2]) == pytest.approx(1.0)


# --------------------------------------------------------------------------- the fix


def test_the_fix_is_where_the_node_was_seen_nearest():
    ctx, before = _ctx(), _following(fix=None)

    def kept(s, obs):
        return carry.keep_fix(s, s, obs, ctx).fix

    s = replace(before, fix=kept(before, _obs({3: _view(error=0.2, rotation=0.1), 4: _lost()},
                                              odometry=(10.0, 5.2, math.pi / 2))))  # fmt: skip
    # the keyframe's heading in the odometry frame: the odometry's less the compass
    assert s.fix == pytest.approx((3, 10.0, 5.2, math.pi / 2 - 0.1, 0.2))
    assert kept(s, _obs({3: _view(error=0.3), 4: _lost()}, (10.0, 5.1, 0.0))) == s.fix
    nearer = kept(s, _obs({3: _view(error=0.1), 4: _lost()}, (10.0, 5.1, 0.0)))
    assert nearer == pytest.approx((3, 10.0, 5.1, 0.0, 0.1))
    # a lost view, no odometry, or another phase keep none
    assert kept(before, _obs({3: _lost(), 4: _lost()})) is None
    assert kept(before, _obs({3: _view(), 4: _lost()}, None)) is None
    assert kept(replace(before, phase=Phase.DOCK), _obs({3: _view(), 4: _lost()})) is None
    # nor the goal's own view, however small its error: homing on node 4 the fix stays 3's
    on_goal = _following(k=3)
    assert kept(on_goal, _obs({4: _view(error=0.001)})) == FIX


def test_a_replan_drops_the_fix():
    assert replan(_following(), _ctx()).fix is None


def test_the_goal_by_the_fix_and_the_maps_odometry():
    ctx, obs = _ctx(), _obs({})
    _same_pose(carry.goal_place(_following(), obs, ctx), GOAL)
    # homing on the goal, node 3 just passed: the same place
    _same_pose(carry.goal_place(_following(k=3), obs, ctx), GOAL)
    # node 2 is 0.64 m from the goal (0.5 along, 0.4 across): beyond CARRY
    assert pytest.approx(0.6) == carry.CARRY
    assert carry.goal_place(_following(k=1, fix=(2, 10.0, 5.0, 0.0, 0.05)), obs, ctx) is None
    # a fix of a node neither homed on nor just passed, on another route, or no odometry
    assert carry.goal_place(_following(k=1), obs, ctx) is None
    assert carry.goal_place(_following(fix=(10, 10.0, 5.0, 0.0, 0.05)), obs, ctx) is None
    assert carry.goal_place(_following(), _obs({}, None), ctx) is None
    assert carry.goal_place(_following(fix=None), obs, ctx) is None
    # a fix never near its node (scale error 0.05, settle_error 0.03) says too little
    assert carry.goal_place(_following(fix=(*FIX[:4], 0.05)), obs, ctx) is None


# --------------------------------------------------------------------------- the drive


def test_a_lost_view_near_the_goal_drives_on_by_the_wheels():
    ctx = _ctx()
    # 0.5 m east of the goal's place, facing west (pi): straight at it
    obs = _obs({3: _lost(), 4: _lost()}, odometry=(10.1, 5.0, math.pi))
    s = _following()
    for _ in range(P.recovery.lost_cycles + 4):  # on past the lost views that fail a run
        s, cmd = step(s, obs, ctx)
        assert s.phase is Phase.FOLLOW and cmd.label == "carry" and cmd.target == 4
        assert cmd.v == pytest.approx(ph.APPROACH_SPEED) and cmd.omega == pytest.approx(0.0)
    # the place to the robot's left (north): it turns left on the spot (beyond 60 deg)
    s, cmd = step(_following(), _obs({3: _lost(), 4: _lost()}, (9.6, 4.5, 0.0)), ctx)
    assert cmd.v == 0.0 and cmd.omega == pytest.approx(P.drive.omega_max)


def test_at_the_place_it_aligns_by_the_odometry_and_a_weak_view_confirms():
    ctx = _ctx()
    # 2 cm from the place, heading 0.2 rad left of the goal's
    s, cmd = step(_following(), _obs({3: _lost(), 4: _lost()}, (9.61, 5.01, math.pi + 0.2)), ctx)
    assert cmd is None and s.phase is Phase.ALIGN and s.visited[-1] == 4
    assert s.turn_left == pytest.approx(0.2)
    # the turn goes on by the odometry through a view too weak to count
    s, cmd = step(s, _obs({4: _lost(3)}), ctx)
    assert s.phase is Phase.ALIGN and cmd.omega == pytest.approx(-P.goal.align_gain * 0.2)
    # turned (the commands say) within the tolerance; a weak view (6 inliers, half of 12)
    # with its compass 1 deg off confirms it: the arrival check next
    s = replace(s, turn_left=0.0, omega=0.0)
    weak = _view(6, usable=False, error=0.0, rotation=math.radians(1.0))
    s, _ = step(s, _obs({4: weak}), ctx)
    assert s.phase is Phase.CHECK


def test_where_the_rule_does_not_apply_a_lost_view_coasts_as_before():
    ctx = _ctx()
    lost = {3: _lost(), 4: _lost()}
    # no fix, no odometry, the wheels gone 1.5 m from the fix (more than twice CARRY)
    for s, obs in ((_following(fix=None), _obs(lost)),
                   (_following(), _obs(lost, None)),
                   (_following(), _obs(lost, (11.5, 5.0, math.pi)))):  # fmt: skip
        s, cmd = step(s, obs, ctx)
        assert cmd.label == "lost"
    # and the drive has a budget: CARRY twice at the approach speed and a half turn, in
    # cycles; past it the lost views fail as they would have (re-localize near node 3)
    # 2 x 0.6 m at 0.15 m/s is 8 s, half a turn at 1.5 rad/s 2.09 s: 10.09 s, 50 cycles of 0.2 s
    budget = 50
    s, cmd = step(_following(lost=budget - 1), _obs(lost), ctx)
    assert cmd.label == "carry"
    s, cmd = step(_following(lost=budget), _obs(lost), ctx)
    assert s.phase is Phase.RELOCALIZE and s.last_target == 3


def test_a_bump_on_the_way_backs_off_and_replans():
    s, _ = step(_following(), _obs({3: _lost(), 4: _lost()}, collided=True), _ctx())
    assert s.phase is Phase.BACK_OFF and "by odometry" in s.reason


def test_an_alignment_before_any_usable_view_turns_by_the_odometry():
    ctx = _ctx()
    # docked at the goal (the goal stop, not the drive), its views lost since: the odometry
    # says the heading is 0.3 rad right of the goal's (pi - 0.3 against pi): turn left
    s = replace(_following(k=3), phase=Phase.ALIGN, count=0, turn_left=None)
    obs = _obs({4: _lost(3)}, odometry=(9.6, 5.0, math.pi - 0.3))
    s2, cmd = step(s, obs, ctx)
    assert s2.phase is Phase.ALIGN
    assert cmd.omega == pytest.approx(min(P.goal.align_gain * 0.3, P.drive.omega_max))
    # without the fix (no odometry, or none near a node) a lost view only counts as lost
    s3, cmd = step(replace(s, fix=None), obs, ctx)
    assert cmd.omega == 0.0 and s3.lost == 1


def test_a_node_turned_in_the_map_turns_the_goal_with_it():
    # node 3 faces 0.5 rad in the map and the goal lies 0.4 m straight ahead of it, facing
    # the same way; in the robot's frame node 3's keyframe faces pi/2 (+y): so the goal lies
    # 0.4 m along +y from the fix, (10, 5.4), facing pi/2
    c, s = math.cos(0.5), math.sin(0.5)
    poses = {1: (0.0, 0.0, 0.5), 2: (0.5, 0.0, 0.5), 3: (1.0, 0.0, 0.5),
             4: (1.0 + 0.4 * c, 0.4 * s, 0.5), 10: (5.0, 5.0, 0.0)}  # fmt: skip
    _same_pose(carry.goal_place(_following(), _obs({}), _ctx(poses)), (10.0, 5.4, math.pi / 2))


def test_the_fix_is_kept_by_step_and_carries_the_robot():
    ctx = _ctx()
    # homing on node 3, a clear view of it (scale error 0.01), its compass 0.05 rad: the
    # keyframe faces pi/2 in the odometry frame where the robot faces pi/2 + 0.05
    s = _following(fix=None)
    s, _ = step(s, _obs({3: _view(error=0.01, rotation=0.05), 4: _lost()},
                        odometry=(10.0, 5.0, math.pi / 2 + 0.05)), ctx)  # fmt: skip
    assert s.fix == pytest.approx((3, 10.0, 5.0, math.pi / 2, 0.01))
    # then its views are lost 0.1 m on: the goal's place is FIX's, (9.6, 5), 0.5 m west
    s, cmd = step(s, _obs({3: _lost(), 4: _lost()}, odometry=(10.1, 5.0, math.pi)), ctx)
    assert cmd.label == "carry" and cmd.v == pytest.approx(ph.APPROACH_SPEED)


def test_a_path_longer_than_carry_or_a_usable_goal_view_leaves_it_to_the_views():
    # the edge 3-4 costs 0.8 m (the route went round something) though the goal lies 0.4 m
    # from node 3 in a straight line: too far along the path
    assert carry.goal_place(_following(), _obs({}), _ctx(cost34=0.8)) is None
    # the goal's own view usable: it steers, no carry
    _, cmd = step(_following(), _obs({3: _lost(), 4: _view(error=0.2)}), _ctx())
    assert cmd.label != "carry"


def test_after_a_view_vanished_only_weak_views_carry_on():
    ctx = _ctx()
    suspect = _following(anchor=ph.Anchor(node=1, suspect=True))
    # 3 and 5 inliers: less than half of min_inliers (12): gone, not dimmed
    _, cmd = step(suspect, _obs({3: _lost(3), 4: _lost(5)}), ctx)
    assert cmd.label == "lost"
    # 6 inliers to the goal: dimmed, the drive goes on
    _, cmd = step(suspect, _obs({3: _lost(3), 4: _lost(6)}), ctx)
    assert cmd.label == "carry"


def test_a_carried_arrival_no_view_confirms_fails_the_alignment():
    ctx = _ctx()
    s, _ = step(_following(), _obs({3: _lost(), 4: _lost()}, (9.6, 5.0, math.pi)), ctx)
    assert s.phase is Phase.ALIGN and s.turn_left == pytest.approx(0.0)
    # aligned by the odometry, but the goal's view has 3 inliers (less than half of 12)
    for _ in range(P.recovery.lost_cycles):
        s, _ = step(s, _obs({4: _lost(3)}), ctx)
    assert s.phase is Phase.RELOCALIZE and "heading alignment" in s.reason
