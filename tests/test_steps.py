"""The navigator's state machine, step by step, with made-up views: no images, no simulator.

Each test builds a :class:`NavState`, feeds :func:`step` :class:`Observation`s holding
hand-made :class:`ViewComparison`s, and checks the transition a route run relies on. The
expected numbers are derived in the comments from the default parameters (NavParams()).

The map: route 0 is nodes 1 - 2 - 3 - 4 (taught in that order, 0.5 m edges); route 1 is
10 - 11 (0.5 m), and a loop closure joins 3 and 10 (two views of one place, 0.3 m).
"""

from __future__ import annotations

import math
from dataclasses import replace

import networkx as nx
import numpy as np
import pytest

from topo_nav.nav.keyframe import ViewComparison
from topo_nav.nav.params import NavParams
from topo_nav.nav.phases import Command, Look, NavContext, NavState, Observation, Phase, Track
from topo_nav.nav.scene import SceneScale
from topo_nav.nav.steps import needs, step

P = NavParams()
DT = P.dt  # 0.2 s


def _graph() -> nx.Graph:
    g = nx.Graph()
    for a, b in ((1, 2), (2, 3), (3, 4), (10, 11)):
        g.add_edge(a, b, cost=0.5, kind="route")
    g.add_edge(3, 10, cost=0.3, kind="loop_closure")
    return g


def _ctx(goal: int = 4, **params) -> NavContext:
    return NavContext(_graph(), goal, replace(P, **params) if params else P)


def _view(inliers: int = 60, usable: bool = True, along: float = 1.0, lateral: float = 0.0,
          error: float = 0.5, rotation: float = 0.0, offset=(0.0, 0.0)) -> ViewComparison:
    rd = np.array([along, lateral]) / max(math.hypot(along, lateral), 1e-12)
    return ViewComparison(inliers, inliers, 0.5, rotation, np.zeros(2), error, usable,
                          offset=np.asarray(offset, dtype=float), route_direction=rd)


def _obs(*pairs, collided: bool = False, bearing: float | None = None, localized=None):
    return Observation(dict(pairs), localized, collided, bearing, 0.0)


def _following(path=(1, 2, 3, 4), k=1, **changes) -> NavState:
    """Homing on path[k], on its edge since t = 0 (budget 30 + 20 * 0.5 = 40 s)."""
    s = NavState(phase=Phase.FOLLOW, path=path, k=k, edge_start=0.0, edge_budget=40.0,
                 last_target=path[k])  # fmt: skip
    return replace(s, **changes)


def _run(s, obs, ctx, n):
    """``n`` steps with the same observation; the commands."""
    cmds = []
    for _ in range(n):
        s, cmd = step(s, obs, ctx)
        cmds.append(cmd)
    return s, cmds


# --------------------------------------------------------------------------- looking


def test_following_looks_at_the_node_and_the_next():
    ctx = _ctx()
    # and, once a second, the floor (the trail: tests/test_trail.py)
    assert needs(_following(k=1, trail_t=0.0), ctx) == Look((2, 3))
    assert needs(_following(k=3, trail_t=0.0), ctx) == Look((4,))  # the goal: no next node
    assert needs(_following(k=1), ctx) == Look((2, 3), floor=True)
    assert needs(_following(k=1, t=P.max_time), ctx) is None  # out of time: no look


# --------------------------------------------------------------------------- localization


def test_localized_plans_and_follows():
    ctx = _ctx(goal=4)
    s, cmd = step(NavState(), _obs(localized=2), ctx)
    # stands still one cycle, then plans 2 -> 3 -> 4 and homes on node 2 (index 0)
    assert cmd == Command(0.0, 0.0, label="localize", target=2)
    assert s.phase is Phase.FOLLOW and s.path == (2, 3, 4) and s.k == 0 and s.start_node == 2
    assert s.t == pytest.approx(DT) and s.edge_budget == P.recovery.edge_time_min


def test_not_localized_turns_waits_retries_then_fails():
    ctx = _ctx()
    s = NavState()
    # 12 looks, each followed by a little turn (0.5 rad/s) ...
    s, cmds = _run(s, _obs(), ctx, 12)
    assert all(c.omega == 0.5 and c.wait for c in cmds) and s.attempt == 12
    # ... then a stop (no time passes) and a wait of round(3.0 / 0.2) = 15 still cycles
    assert needs(s, ctx) is None
    s, cmd = step(s, Observation(), ctx)
    assert cmd.wait is False and s.phase is Phase.WAIT and s.retries == 1
    s, cmds = _run(s, Observation(), ctx, 15)
    assert all(c.label == "localize" and (c.v, c.omega) == (0.0, 0.0) for c in cmds)
    s, cmd = step(s, Observation(), ctx)
    assert cmd is None and s.phase is Phase.LOCALIZE and s.attempt == 0
    # 3 rounds of retries (relocalize_attempts) after the first; the 4th failure ends it
    for _ in range(P.recovery.relocalize_attempts):
        s, _ = _run(s, _obs(), ctx, 13)  # 12 looks and the stop
        if s.phase is Phase.WAIT:
            s, _ = _run(s, Observation(), ctx, 16)
    assert s.phase is Phase.FAILED and s.reason == "not localized"


def test_relocalize_takes_the_best_near_node_with_enough_inliers():
    ctx = _ctx()
    s = NavState(phase=Phase.RELOCALIZE, last_target=2)
    # within 3 hops of node 2: 2, then 1 and 3, then 4 and 10, then 11 (nearest first)
    assert needs(s, ctx) == Look((2, 1, 3, 4, 10, 11), localize=True)
    # localize.min_inliers = 20: 19 is not enough; 25 twice -> the first of them (node 3)
    obs = _obs((2, _view(19)), (1, _view(5)), (3, _view(25)), (4, _view(25)), (10, _view(0)),
               (11, _view(0)))  # fmt: skip
    s, cmd = step(s, obs, ctx)
    assert cmd.target == 3 and s.phase is Phase.FOLLOW and s.path == (3, 4)
    none = _obs((2, _view(19)), (1, _view(19)))
    s, cmd = step(NavState(phase=Phase.RELOCALIZE, last_target=2), none, ctx)
    assert cmd.target is None and s.phase is Phase.LOCALIZE


def test_a_stale_frame_s_shortlist_is_no_new_evidence_for_the_sequence():
    # two weak looks agreeing at node 3 would localize together (topo_nav/nav/sequence.py);
    # the second one the same image again says nothing new
    ctx = _ctx()
    look = ((3, 15), (10, 14), (1, 5))
    s = NavState(phase=Phase.LOCALIZE)
    s1, _ = step(s, Observation(candidates=look), ctx)
    assert s1.phase is Phase.LOCALIZE and s1.sequence.looks == 1
    s1 = replace(s1, sequence=s1.sequence.drove(0.5))  # it homed on a candidate since
    fresh, _ = step(s1, Observation(candidates=look), ctx)
    stale, _ = step(s1, Observation(candidates=look, stale=True), ctx)
    assert stale.sequence == s1.sequence
    assert fresh.phase is Phase.LOCALIZE and fresh.sequence.looks == 2


def test_relocalize_takes_a_far_node_global_localization_finds_clearly_better():
    # a chain on from node 4 to node 8, 6 hops from node 2: beyond the near nodes
    g = _graph()
    for a in range(4, 8):
        g.add_edge(a, a + 1, cost=0.5, kind="route")
    ctx = NavContext(g, 4, P)
    s = NavState(phase=Phase.RELOCALIZE, last_target=2)
    assert needs(s, ctx).localize and 8 not in needs(s, ctx).nodes
    near = ((2, _view(10)), (1, _view(5)), (3, _view(22)))

    def seen(inliers_at_8: int, localized=8):
        obs = Observation(dict(near), localized, candidates=((8, inliers_at_8), (3, 22)))
        return step(NavState(phase=Phase.RELOCALIZE, last_target=2), obs, ctx)

    # 86 against 22: the robot is at node 8 (confidence 0.74 >= 0.3); 30 against 22 (0.27)
    # is not clear, and the near node stands
    s, cmd = seen(86)
    assert cmd.target == 8 and s.phase is Phase.FOLLOW and s.path[0] == 8
    assert seen(30)[1].target == 3
    assert seen(86, localized=None)[1].target == 3  # no global fix: the near node
    # a failed global look's candidate (its view among the near ones) is not a near node
    obs = Observation({**dict(near), 8: _view(40)}, None, candidate=8, candidates=((8, 40),))
    assert step(NavState(phase=Phase.RELOCALIZE, last_target=2), obs, ctx)[1].target == 3
    # a global fix in another part of the map (no path to the goal): the near node
    g2 = g.copy()
    g2.add_edge(20, 21, cost=0.5, kind="route")
    obs = Observation(dict(near), 20, candidates=((20, 86),))
    _, cmd2 = step(NavState(phase=Phase.RELOCALIZE, last_target=2), obs, NavContext(g2, 4, P))
    assert cmd2.target == 3
    # no near node with enough inliers: the global fix, whatever its count
    obs = Observation({2: _view(10)}, 8, candidates=((8, 25),))
    assert step(NavState(phase=Phase.RELOCALIZE, last_target=2), obs, ctx)[1].target == 8


# --------------------------------------------------------------------------- passing nodes


def test_node_passed_after_pass_cycles_once_half_the_edge_is_driven():
    ctx = _ctx()
    # homing on node 2 (edge 1-2 of 0.5 m: half of it is 0.25 m), node 3 has more inliers
    obs = _obs((2, _view(50)), (3, _view(60)))
    s = _following(k=1, track=Track(along=1.0, cycles=5, driven=0.25))
    s, cmd = step(s, obs, ctx)
    assert s.k == 1 and s.track.ahead == 1 and cmd.label == "follow"  # 1 of pass_cycles = 2
    s, cmd = step(s, obs, ctx)
    # second cycle: passed; node 2 visited; homing on node 3 from this very view, its edge
    # started when the cycle began (t = 0.2 s, after one cycle)
    assert s.k == 2 and s.visited == (2,) and cmd.target == 3 and s.edge_start == DT
    assert s.track.cycles == 1 and s.edge_budget == pytest.approx(30.0 + 20.0 * 0.5)
    # from standing (0 m commanded): each cycle commands cruise 0.25 m/s for 0.2 s = 0.05 m, and
    # the rule looks at the distance commanded before the cycle: 0, 0.05, ..., 0.2 m in
    # cycles 1-5 (< 0.25 m: not passed, although node 3 has had more inliers since cycle 2),
    # 0.25 m in cycle 6: passed
    s2 = _following(k=1, track=Track(along=1.0, cycles=5, driven=0.0))
    for cycle in range(1, 7):
        s2, cmd = step(s2, obs, ctx)
        assert s2.k == (2 if cycle == 6 else 1), cycle
        if cycle < 6:
            assert cmd.v == pytest.approx(P.follow.cruise)


def test_a_loop_closure_edge_is_crossed_once_the_robot_is_at_its_node():
    ctx = _ctx(goal=11)
    path = (2, 3, 10, 11)
    # homing on node 3, the next is node 10 across a loop closure (one place seen from two
    # routes): while node 3 is ahead (smoothed along 0.5) it is homed on, and node 10 seen
    # better for cycle after cycle does not pass it (the inlier rule says nothing there:
    # moving on from before node 3 cuts the corner the two routes make) ...
    s = _following(path=path, k=1, track=Track(along=0.5, cycles=10, driven=1.0))
    s1, cmds = _run(s, _obs((3, _view(60)), (10, _view(80))), ctx, 5)
    assert s1.k == 1 and all(c.target == 3 for c in cmds) and s1.visited == ()
    # ... once it is abeam or behind (along below pass_along 0) past half the edge into it
    # (0.25 m of 0.5), on to node 10 ...
    s = _following(path=path, k=1,
                   track=Track(along=-0.1, cycles=P.follow.min_node_cycles, driven=0.3))
    s2, cmd = step(s, _obs((3, _view(60)), (10, _view(30))), ctx)
    assert s2.k == 2 and s2.visited == (3,) and cmd.target == 10
    # ... not before that distance (the along sign of the first views on a node is noise:
    # random:5 under side light turned toward node 3 and read it behind 0.6 m before it) ...
    s = _following(path=path, k=1,
                   track=Track(along=-0.1, cycles=P.follow.min_node_cycles, driven=0.05))
    s3, cmd = step(s, _obs((3, _view(60)), (10, _view(30))), ctx)
    assert s3.k == 1 and cmd.target == 3
    # ... at once where node 3's view is lost and node 10's usable, where node 3 is the
    # path's first (the robot localized there: it is there), or where node 10 is the goal
    # (one place: docking closes the gap)
    s = _following(path=path, k=1, track=Track(along=0.5, cycles=0, driven=0.0))
    s4, cmd = step(s, _obs((3, _view(5, usable=False)), (10, _view(30))), ctx)
    assert s4.k == 2 and cmd.target == 10
    s = _following(path=path[1:], k=0, track=Track(along=0.5, cycles=0, driven=0.0))
    s5, cmd = step(s, _obs((3, _view(60)), (10, _view(30))), ctx)
    assert s5.k == 1 and cmd.target == 10
    s = _following(path=path[:3], k=1, track=Track(along=0.5, cycles=10, driven=1.0))
    s7, cmd = step(s, _obs((3, _view(60)), (10, _view(30))), _ctx(goal=10))
    assert s7.k == 2 and cmd.target == 10
    # on a route edge the inlier rule does pass (node 4 seen better twice, half the edge
    # driven): the closure's exception is the closure's
    s = _following(path=(2, 3, 4), k=1, track=Track(along=0.5, cycles=10, driven=1.0))
    s6, _ = _run(s, _obs((3, _view(60)), (4, _view(80))), _ctx(), 2)
    assert s6.k == 2


def test_backward_edge_turns_the_heading_by_pi():
    ctx = _ctx(goal=1)
    # path 3 -> 2 -> 1 runs against the taught direction: the keyframe's heading is opposite
    # to travel, so a compass reading of pi means the robot heads along the travel direction
    # and drives straight on at cruise speed ...
    back = _following(path=(3, 2, 1), k=1)
    obs = _obs((2, _view(60, along=-1.0, rotation=math.pi)), (1, _view(40)))
    _, cmd = step(back, obs, ctx)
    assert cmd.omega == pytest.approx(0.0, abs=1e-9) and cmd.v == pytest.approx(P.follow.cruise)
    # ... (the along component is turned too: -1 seen along the keyframe is +1 along travel)
    s, _ = step(back, obs, ctx)
    assert s.track.along == pytest.approx(1.0)
    # while forward, pi off the route is a turn on the spot (|error| > turn_in_place = 60 deg)
    fwd = _following(path=(1, 2, 3), k=1)
    _, cmd = step(fwd, _obs((2, _view(60, rotation=math.pi)), (3, _view(40))), _ctx(goal=3))
    assert cmd.v == 0.0 and abs(cmd.omega) == pytest.approx(P.drive.omega_max)


# --------------------------------------------------------------------------- lost views


def test_lost_coasts_at_half_speed_then_stops_then_fails():
    ctx = _ctx()
    s = _following(k=1, follow_v=0.2)
    lost = _obs((2, _view(5, usable=False)), (3, _view(4, usable=False)))
    s, cmds = _run(s, lost, ctx, P.recovery.lost_cycles - 1)
    # coast_cycles = 3 cycles at 0.5 * 0.2 = 0.1 m/s, then 8 - 1 - 3 = 4 standing still
    assert [c.v for c in cmds] == [0.1] * 3 + [0.0] * 4
    assert all(c.label == "lost" and c.omega == 0.0 for c in cmds)
    # the 8th unusable view fails: stop, re-plan (replans 1), re-localize near node 2
    s, cmd = step(s, lost, ctx)
    assert cmd.wait is False and (cmd.v, cmd.omega) == (0.0, 0.0)
    assert s.phase is Phase.RELOCALIZE and s.replans == 1 and s.reason == "5 inliers to node 2"


# --------------------------------------------------------------------------- the goal


def test_goal_reached_on_along_below_zero_once_the_error_was_near():
    ctx = _ctx()
    # on the goal (node 4, last), 2 views folded in; a third with the goal behind (along -1):
    # the mean -0.5 + 0.3 * (-1 + 0.5) = -0.65 < goal_along = 0, cycles 3 >= min_node_cycles
    s = _following(k=3, track=Track(along=-0.5, cycles=2, driven=1.0))
    obs = _obs((4, _view(60, along=-1.0, error=0.1)))
    # error 0.1 > goal_near_error 0.07 and never better: not there, converge on
    s1, cmd = step(replace(s, best=math.inf), obs, ctx)
    assert s1.phase is Phase.FOLLOW and cmd.label == "converge"
    # it was 0.05 earlier on this approach: reached -> dock (bearing steering), no command
    s2, cmd = step(replace(s, best=0.05), obs, ctx)
    assert cmd is None and s2.phase is Phase.DOCK and s2.visited == (4,)


def test_in_a_field_the_goal_behind_stops_on_an_error_at_the_floor_not_under_it():
    # field:6's goal: 0.0132 of scale error per metre, factor 0.1 (clamped): goal_near_error
    # tightened to 0.07 x 0.1 = 0.007, which no view of the place measures (0.01-0.03 at the
    # goal itself); weighed with the along-route sign it stops at ERROR_FLOOR 0.02 instead
    ctx = replace(_ctx(), scale=SceneScale(0.0132, 0.077))
    s = _following(k=3, track=Track(along=-0.5, cycles=2, driven=1.0))
    behind = _obs((4, _view(60, along=-1.0, error=0.015)))
    s1, cmd = step(replace(s, best=0.015), behind, ctx)
    assert cmd is None and s1.phase is Phase.DOCK and s1.visited == (4,)
    # ... if the parallax offset says near too: under STALL_OFFSET 2 x dock_offset 0.025 x
    # 0.453 = 0.0226. At 0.027 (field:10 set down 0.5 m past its goal) it converges on
    far = _obs((4, _view(60, along=-1.0, error=0.015, offset=(0.027, 0.0))))
    s1b, cmd = step(replace(s, best=0.015), far, ctx)
    assert s1b.phase is Phase.FOLLOW and cmd.label == "converge"
    # in a room, where the error is not floored, the offset is not asked (field:6's numbers
    # with factor 1: 0.015 < 0.07)
    s1c, cmd = step(replace(s, best=0.015), far, _ctx())
    assert cmd is None and s1c.phase is Phase.DOCK
    # the same views with the goal still ahead: the error alone does not stop (goal_error
    # 0.012 x 0.1, and settling, stay tightened), it converges on
    ahead = _obs((4, _view(60, along=1.0, error=0.015, offset=(-0.03, -0.04))))
    s2, cmd = step(replace(s, track=Track(along=0.5, cycles=2, driven=1.0), best=0.015), ahead,
                   ctx)  # fmt: skip
    assert s2.phase is Phase.FOLLOW and cmd.label == "converge"
    # slowing in by the offset, 0.05 long: 0.05 / (0.077 / 0.17) x 0.15 / 0.17 = 0.0974 in
    # the error's units, times approach_gain 2.5 m/s: 0.244 m/s (by the error over its
    # factor, 0.15, it would be cruise, 0.25, to the last centimetre)
    assert cmd.v == pytest.approx(2.5 * 0.05 / (0.077 / 0.17) * 0.15 / 0.17, rel=1e-3)
    # in the rooms of the tuning (factor 1) the error decides the approach: 2.5 x 0.015 m/s,
    # or min_speed if that is more
    _, cmd = step(replace(s, track=Track(along=0.5, cycles=2, driven=1.0), best=0.015), ahead,
                  _ctx())  # fmt: skip
    assert cmd.v == pytest.approx(max(2.5 * 0.015, P.follow.min_speed))


def test_goal_settles_when_the_error_stalls_below_settle_error():
    ctx = _ctx()
    # error 0.02 < settle_error 0.03 but > goal_error 0.012; the goal ahead (along > 0); best
    # 0.02 for 14 cycles: the 15th without an improvement of 1e-3 settles (after its command)
    s = _following(k=3, track=Track(along=1.0, cycles=5), best=0.02, since=14)
    s, cmd = step(s, _obs((4, _view(60, error=0.02))), ctx)
    assert cmd.label == "converge" and s.since == 15 and s.phase is Phase.DOCK
    # converge speed: clip(approach_gain * error, min_speed, cruise) = clip(0.05, 0.05, 0.25)
    assert cmd.v == pytest.approx(2.5 * 0.02)


def test_align_ends_within_heading_tolerance():
    ctx = _ctx()
    s = NavState(phase=Phase.ALIGN, visited=(4,))
    # 0.5 rad off: turn back at clip(-align_gain * 0.5) = -0.75 rad/s
    s, cmd = step(s, _obs((4, _view(60, rotation=0.5))), ctx)
    assert (cmd.v, cmd.omega) == (0.0, pytest.approx(-0.75)) and s.phase is Phase.ALIGN
    # 0.02 rad < 3 deg: a last still cycle, then the arrival check
    s, cmd = step(s, _obs((4, _view(60, rotation=0.02))), ctx)
    assert (cmd.v, cmd.omega) == (0.0, 0.0) and s.phase is Phase.CHECK


def test_align_takes_a_stale_frames_compass_as_old_by_the_turns_since():
    """field:11 with camera effects: docking turned 0.22 rad, the next frame was the same image
    again, and its compass (0.043 rad) ended the alignment 16 deg off, "reached"."""
    ctx = _ctx()
    s = NavState(phase=Phase.ALIGN, visited=(4,))
    view = _view(60, rotation=0.02)
    stale = Observation({4: view}, stale=True, turned=0.22)
    # the heading is 0.02 + 0.22 = 0.24 rad off: turn back at -align_gain * 0.24 = -0.36
    s2, cmd = step(s, stale, ctx)
    assert cmd.omega == pytest.approx(-0.36) and s2.phase is Phase.ALIGN
    # a still robot's repeated frame (nothing turned since) is as good as a fresh one
    s3, cmd = step(s, Observation({4: view}, stale=True), ctx)
    assert cmd.omega == 0.0 and s3.phase is Phase.CHECK


def test_align_fails_after_lost_cycles():
    ctx = _ctx()
    s = NavState(phase=Phase.ALIGN, visited=(4,), last_target=4)
    lost = _obs((4, _view(3, usable=False)))
    s, cmds = _run(s, lost, ctx, P.recovery.lost_cycles - 1)  # 7 still cycles
    assert all(c.label == "align" and c.omega == 0.0 for c in cmds) and s.phase is Phase.ALIGN
    s, cmd = step(s, lost, ctx)  # the 8th: fails (the goal stays visited), re-localize
    assert cmd.wait is False and s.phase is Phase.RELOCALIZE
    assert s.reason == "heading alignment at node 4 failed" and s.visited == (4,)


def test_align_turns_on_through_lost_views():
    ctx = _ctx()
    s = NavState(phase=Phase.ALIGN, visited=(4,), last_target=4)
    # 1.0 rad off: -1.5 rad/s (clip of -align_gain * 1.0 at omega_max 1.5) ...
    s, cmd = step(s, _obs((4, _view(60, rotation=1.0))), ctx)
    assert cmd.omega == pytest.approx(-1.5)
    lost = _obs((4, _view(3, usable=False)))
    # ... then lost views: 1.0 - 1.5 * 0.2 = 0.7 left, turn at -1.05; 0.7 - 0.21 = 0.49,
    # -0.735; 0.343, -0.5145; 0.2401, ... (the rest shrinks by 0.7 a cycle: 1 - 1.5 * 0.2)
    s, cmds = _run(s, lost, ctx, 4)
    expected = [-1.5 * 0.7 ** k for k in range(1, 5)]
    assert [c.omega for c in cmds] == pytest.approx(expected)
    assert s.phase is Phase.ALIGN and s.lost == 0  # turning by dead reckoning counts no loss
    assert s.turn_left == pytest.approx(0.7**4)
    # until 0.7 ** k < 3 deg = 0.0524 rad: k = 9 (0.0404); then still, and the losses count
    s, cmds = _run(s, lost, ctx, 5)
    assert cmds[-1].omega == 0.0 and cmds[-2].omega != 0.0 and s.lost == 1
    s, _ = _run(s, lost, ctx, P.recovery.lost_cycles - 1)
    assert s.phase is Phase.RELOCALIZE and s.reason == "heading alignment at node 4 failed"


def test_align_is_confirmed_by_a_weak_view_that_agrees():
    ctx = _ctx()
    turned = NavState(phase=Phase.ALIGN, visited=(4,), last_target=4, turn_left=0.01)
    # 6 inliers (half of min_inliers 12), its compass 0.01 rad: both within 3 deg -> check
    s, cmd = step(turned, _obs((4, _view(6, usable=False, rotation=0.01))), ctx)
    assert (cmd.v, cmd.omega) == (0.0, 0.0) and s.phase is Phase.CHECK
    # 5 inliers: too weak; a compass 0.2 rad off: disagrees; no turn measured: nothing to agree
    for s0, view in ((turned, _view(5, usable=False, rotation=0.01)),
                     (turned, _view(6, usable=False, rotation=0.2)),
                     (replace(turned, turn_left=None), _view(6, usable=False, rotation=0.01))):
        s, _ = step(s0, _obs((4, view)), ctx)
        assert s.phase is Phase.ALIGN and s.lost == 1


def test_arrival_check_replans_from_a_rival():
    ctx = _ctx()
    s = NavState(phase=Phase.CHECK, visited=(1, 2, 3, 4), last_target=4)
    # nodes more than 0.4 m and at most 2 m from node 4 along the map: 3 (0.5), 2 (1.0),
    # 10 (0.8: the loop closure counts 0), 11 (1.3); 1 is 1.5 m away
    assert needs(s, ctx) == Look((4, 3, 10, 2, 11, 1))
    # the goal: 40 inliers at error 0.3. A rival needs more inliers and an error below
    # 0.3 / 2 = 0.15: node 2 (70, 0.1) is one, node 1 (65, 0.12) too but farther by error,
    # node 3 (60, 0.2) is not (0.4 > 0.3)
    views = [(4, _view(40, error=0.3)), (3, _view(60, error=0.2)), (10, _view(20, error=0.05)),
             (2, _view(70, error=0.1)), (11, _view(0, usable=False)),
             (1, _view(65, error=0.12))]  # fmt: skip
    s2, cmd = step(s, _obs(*views), ctx)
    assert cmd.wait is False and s2.phase is Phase.RELOCALIZE and s2.last_target == 2
    assert s2.checks == 1 and s2.visited == (1, 2, 3) and s2.replans == 1
    assert s2.reason == "not at the goal: node 2 matches the view better"
    # errors of exactly half the goal's are not below it: no rival, done (node 10 has the
    # least error but fewer inliers than the goal)
    views[3] = (2, _view(70, error=0.15))
    views[5] = (1, _view(65, error=0.15))
    s3, cmd = step(s, _obs(*views), ctx)
    assert cmd is None and s3.phase is Phase.DONE and s3.reached and s3.reason == "reached"
    # more inliers elsewhere but the view at the goal itself (error 0.01): no rival (a
    # keyframe that matches from afar, office)
    views = [(4, _view(32, error=0.01)), (3, _view(48, error=0.18)), (10, _view(20)),
             (2, _view(40, error=0.2)), (11, _view(0, usable=False)), (1, _view(30))]
    s4, _ = step(s, _obs(*views), ctx)
    assert s4.phase is Phase.DONE
    # the goal unusable (stopped elsewhere): any usable node with more inliers is nearer
    views[0] = (4, _view(8, usable=False))
    s5, _ = step(s, _obs(*views), ctx)
    assert s5.phase is Phase.RELOCALIZE and s5.last_target == 3
    # after max_checks rivals, no more checks: done without looking
    assert needs(replace(s, checks=P.goal.max_checks), ctx) is None


def test_a_goal_reached_over_a_loop_closure_docks_at_once():
    # goal 10 is reached over the closure 3-10 (one place, seen from route 1): its view says
    # the goal is behind (along -1) at error 0.13 > goal_near_error 0.07 and never nearer --
    # on the route that would converge on; over the closure, after min_node_cycles, it docks
    ctx = _ctx(goal=10)
    s = _following(path=(1, 2, 3, 10), k=3, track=Track(along=-1.0, cycles=2, driven=0.0))
    s1, cmd = step(s, _obs((10, _view(60, along=-1.0, error=0.13))), ctx)
    assert cmd is None and s1.phase is Phase.DOCK and s1.visited == (10,)
    # the same view on the route edge 3-4 (goal 4): converge on
    s2, cmd = step(_following(k=3, track=Track(along=-1.0, cycles=2)),
                   _obs((4, _view(60, along=-1.0, error=0.13))), _ctx())
    assert s2.phase is Phase.FOLLOW and cmd.label == "converge"


def test_one_lucky_view_under_the_goal_error_does_not_stop():
    ctx = _ctx()
    # the goal ahead (along > 0), a view at error 0.005 < goal_error 0.012 after one at 0.1:
    # the larger of the two in a row is 0.1, converge on; a second at 0.008: stop (dock). A
    # node not passed keeps this view's error against the next node, and hands it on as that
    # node's last error when it is passed
    t = _following(k=2, track=Track(along=1.0, cycles=5, driven=0.0))
    t, _ = step(t, _obs((3, _view(60)), (4, _view(80, error=0.2))), ctx)
    assert t.k == 2 and t.track.next_error == pytest.approx(0.2)
    assert t.track.next_node().last_error == pytest.approx(0.2)
    s = _following(k=3, track=Track(along=1.0, cycles=5, last_error=0.1))
    s1, cmd = step(s, _obs((4, _view(60, error=0.005))), ctx)
    assert s1.phase is Phase.FOLLOW and cmd.label == "converge"
    assert s1.best == pytest.approx(0.1)  # the settling weighs the larger of the two too
    s2, cmd = step(s1, _obs((4, _view(60, error=0.008))), ctx)
    assert cmd is None and s2.phase is Phase.DOCK


def test_one_lucky_view_is_not_near_for_the_stop_behind_the_goal():
    # random:11 kidnapped 0.36 m past its goal: the first view's error 0.015 (the one before
    # it: none), the next 0.2, the goal behind (along < 0). The best error is the larger of two
    # in a row: inf, then 0.2, never below goal_near_error 0.07: no stop. (With the single
    # view's 0.015 as the best, the second view stopped: "reached" 0.36 m off.)
    ctx = _ctx()
    s = _following(k=3, track=Track(along=-0.5, cycles=1))
    s, cmd = step(s, _obs((4, _view(60, error=0.015, along=-1.0))), ctx)
    assert s.phase is Phase.FOLLOW and s.best == math.inf
    s, cmd = step(s, _obs((4, _view(60, error=0.2, along=-1.0))), ctx)
    assert s.track.cycles >= P.follow.min_node_cycles and s.track.along < 0
    assert s.phase is Phase.FOLLOW and cmd.label == "converge" and s.best == pytest.approx(0.2)
    # a view under 0.07 on the goal itself, though, stops behind it
    s, cmd = step(s, _obs((4, _view(60, error=0.05, along=-1.0))), ctx)
    assert cmd is None and s.phase is Phase.DOCK


# --------------------------------------------------------------------------- failures


def test_edge_over_budget_blocks_the_edge_and_replans():
    ctx = _ctx()
    # on edge 1-2 since t = 0 with a budget of 40 s; at t = 40.2 s it is over
    s = _following(k=1, t=40.2)
    s, cmd = step(s, _obs((2, _view(60)), (3, _view(40))), ctx)
    assert cmd.wait is False and s.blocked == {(1, 2)}
    assert s.reason == "edge (1, 2) over its time budget" and s.phase is Phase.RELOCALIZE


def test_bump_ahead_backs_off_pauses_and_replans():
    ctx = _ctx()
    s = _following(k=1)
    bump = _obs((2, _view(60)), (3, _view(40)), collided=True, bearing=0.1)
    s, cmd = step(s, bump, ctx)
    # 0.1 rad is ahead (yield_bearing 60 deg): the edge fails, blocked, stop, back off
    assert cmd.wait is False and s.phase is Phase.BACK_OFF and s.blocked == {(1, 2)}
    assert s.reason == "edge (1, 2) collided" and s.sign == -1.0
    # round(0.3 m / (0.15 m/s * 0.2 s)) = 10 cycles backward at 0.15 m/s
    s, cmds = _run(s, Observation(), ctx, 10)
    assert [c.v for c in cmds] == [-0.15] * 10 and all(c.label == "back_off" for c in cmds)
    s, cmd = step(s, Observation(), ctx)  # free: pause, first bump in a row
    assert cmd is None and s.phase is Phase.PAUSE and s.bumps == 1
    # round(1 * 4.0 / 0.2) = 20 still cycles, then re-plan from near node 2
    s, cmds = _run(s, Observation(), ctx, 20)
    assert all((c.v, c.omega) == (0.0, 0.0) for c in cmds)
    s, cmd = step(s, Observation(), ctx)
    assert cmd is None and s.phase is Phase.RELOCALIZE and s.replans == 1
    assert s.t == pytest.approx(30 * DT)


def test_bump_behind_backs_off_forward_and_still_touching_reverses_once():
    ctx = _ctx()
    s = _following(k=1)
    s, _ = step(s, _obs((2, _view(60)), (3, _view(40)), collided=True, bearing=3.0), ctx)
    # bearing 3 rad (behind) is a side/back bump: it yields, not backs off
    assert s.phase is Phase.YIELD
    s = replace(_following(k=1), yields=P.recovery.max_yields)
    s, _ = step(s, _obs((2, _view(60)), (3, _view(40)), collided=True, bearing=3.0), ctx)
    assert s.phase is Phase.BACK_OFF and s.sign == 1.0  # cos(3) < 0: away is forward
    s, _ = _run(s, Observation(), ctx, 10)
    s, cmd = step(s, Observation(collided=True), ctx)  # still touching: the other way
    assert cmd is None and s.leg == 1 and s.sign == -1.0 and s.phase is Phase.BACK_OFF


def test_side_bump_yields_then_homes_on():
    ctx = _ctx()
    s = _following(k=1)
    s, cmd = step(s, _obs((2, _view(60)), (3, _view(40)), collided=True, bearing=1.5), ctx)
    # 1.5 rad > yield_bearing (60 deg = 1.047 rad): stand still round(1.0 / 0.2) = 5 cycles
    assert cmd is None and s.phase is Phase.YIELD and s.yields == 1
    s, cmds = _run(s, Observation(), ctx, 5)
    assert all(c.label == "yield" and c.target == 2 and (c.v, c.omega) == (0, 0) for c in cmds)
    s, cmd = step(s, Observation(), ctx)
    assert cmd is None and s.phase is Phase.FOLLOW and s.k == 1


def test_the_max_yields_plus_first_side_bump_fails_the_edge():
    ctx = _ctx()
    s = _following(k=1, yields=P.recovery.max_yields)  # 3 side bumps waited out already
    s, cmd = step(s, _obs((2, _view(60)), (3, _view(40)), collided=True, bearing=1.5), ctx)
    assert cmd.wait is False and s.phase is Phase.BACK_OFF and s.blocked == {(1, 2)}
    # a contact from the side (1.5 rad > yield_bearing 60 deg) is no obstacle on the edge:
    # no static check, so never held nor detoured round; a bump ahead is checked
    assert s.bump_edge is None
    s = _following(k=1)
    s, _ = step(s, _obs((2, _view(60)), (3, _view(40)), collided=True, bearing=0.2), ctx)
    assert s.bump_edge == (1, 2) and s.bump_at == pytest.approx(0.2)


def test_give_up_after_max_replans():
    ctx = _ctx()
    s = _following(k=1, follow_v=0.0, lost=P.recovery.lost_cycles - 1,
                   replans=P.recovery.max_replans)  # fmt: skip
    s, _ = step(s, _obs((2, _view(5, usable=False)), (3, _view(4, usable=False))), ctx)
    assert s.phase is Phase.FAILED and s.replans == P.recovery.max_replans + 1
    assert s.reason == "gave up after 30 re-plans: 5 inliers to node 2"


def test_out_of_time():
    ctx = _ctx()
    s = _following(k=1, t=P.max_time)
    assert needs(s, ctx) is None
    s, cmd = step(s, Observation(), ctx)
    # a failure with no time left gives up at once
    assert s.phase is Phase.FAILED and s.reason == "gave up after 0 re-plans: out of time"
    assert cmd.wait is False
