"""The navigator's state machine, step by step, when things go wrong: a kidnapping, a new
obstacle, localization that fails and approaches its best candidate, and a sequence of weak
looks. Made-up views, no images, no simulator; the map and the helpers are those of
``tests/test_steps.py`` (its module docstring), the expected numbers derived in the comments
from the default parameters.
"""

from __future__ import annotations

import math
from dataclasses import replace

import networkx as nx
import numpy as np
import pytest
from test_steps import P, _ctx, _following, _graph, _obs, _run, _view
from test_steps_passing import _placed_ctx

from topo_nav.nav.keyframe import ViewComparison
from topo_nav.nav.phases import Look, NavContext, NavState, Observation, Phase, Track
from topo_nav.nav.steps import needs, step

# --------------------------------------------------------------------------- a kidnapping


def _tracked(compass: float = 0.0, level: float = 60.0) -> NavState:
    """Homing on node 2 for a while: 60 inliers on average, the compass expected at
    ``compass``."""
    return _following(k=1, track=Track(along=1.0, cycles=5, driven=0.1, compass=compass,
                                       level=level))  # fmt: skip


def test_a_view_that_jumps_stops_and_localizes_globally():
    # 30 inliers < 0.7 * 60 = 42, and the compass moved 1.2 rad with nothing commanded
    # (> jump_angle 0.7): carried away. No bump, so re-plan at once: globally (LOCALIZE, not
    # RELOCALIZE near node 2, which the robot is no longer near)
    ctx = _ctx()
    s, cmd = step(_tracked(), _obs((2, _view(30, rotation=1.2)), (3, _view(10, usable=False))),
                  ctx)  # fmt: skip
    assert s.phase is Phase.LOCALIZE and s.replans == 1, s
    assert "jumped" in s.reason and s.last_target is None
    assert cmd.v == 0.0 and cmd.omega == 0.0


def test_a_commanded_turn_or_a_strong_view_is_no_jump():
    ctx = _ctx()
    nxt = (3, _view(10, usable=False))
    # the robot was turned: 1.1 rad expected, 1.2 seen (0.1 rad apart): follows on
    s, _ = step(_tracked(compass=1.1), _obs((2, _view(30, rotation=1.2)), nxt), ctx)
    assert s.phase is Phase.FOLLOW
    # a compass off by 1.2 rad on a view as strong as ever (60 >= 42): a glitch, follows on
    s, _ = step(_tracked(), _obs((2, _view(60, rotation=1.2)), nxt), ctx)
    assert s.phase is Phase.FOLLOW
    # the same jump on a stale frame (the same image again) is not judged
    stale = Observation({2: _view(30, rotation=1.2), 3: _view(10, usable=False)}, stale=True)
    s, _ = step(_tracked(), stale, ctx)
    assert s.phase is Phase.FOLLOW


def test_a_jump_on_a_strong_view_counts_when_the_next_view_agrees():
    ctx = _ctx()
    nxt = (3, _view(10, usable=False))
    # 1.2 rad off on a strong view: a suspect, followed on (and the robot turns towards it)
    s, _ = step(_tracked(), _obs((2, _view(60, rotation=1.2)), nxt), ctx)
    assert s.phase is Phase.FOLLOW and s.track.suspect is not None
    # the next view agrees with the jump (the compass expected after the turn): carried away
    s2, _ = step(s, _obs((2, _view(60, rotation=s.track.compass)), nxt), ctx)
    assert s2.phase is Phase.LOCALIZE and "jumped" in s2.reason
    # the next view is back at the compass expected before: a glitch of the vote, forgotten
    # (the views after it, at that compass, confirm nothing)
    back = _obs((2, _view(60, rotation=s.track.suspect)), nxt)
    s3, _ = step(s, back, ctx)
    assert s3.phase is Phase.FOLLOW and s3.track.suspect is None
    s4, _ = step(s3, _obs((2, _view(60, rotation=s3.track.compass)), nxt), ctx)
    assert s4.phase is Phase.FOLLOW


def test_a_view_turned_beyond_the_wheels_against_the_last_frame_is_a_carrying():
    # the view of node 2 as strong as ever, its compass 0.4 rad from the one expected (under
    # jump_angle 0.7: no jump by the map alone). The robot's own last frame tells: 0.5 rad of
    # view against 0.05 of wheels is 0.45 > scene_jump_angle 0.35: carried, localize globally
    from topo_nav.nav.phases import Succession

    ctx = _ctx()

    def seen(rotation, usable=True, age=P.dt, node=0.4):
        views = {2: _view(60, rotation=node), 3: _view(10, usable=False)}
        return Observation(views, succession=Succession(rotation, 40, usable, 0.05, age))

    s, cmd = step(_tracked(), seen(0.5), ctx)
    assert s.phase is Phase.LOCALIZE and s.replans == 1 and s.last_target is None, s
    assert "jumped" in s.reason and "turned 26 deg beyond the wheels" in s.reason
    assert cmd.v == 0.0 and cmd.omega == 0.0
    # 0.35 rad of view (0.30 beyond the wheels), unusable or 1.2 s-old frames, a wrap of 2 pi:
    # follows on; and so does a jump between frames while the node's compass holds (0.2 rad
    # from the one expected: people walking past the camera turn the frames' vote, not the map's)
    for calm in (seen(0.35), seen(0.5, usable=False), seen(0.5, age=1.2), seen(0.05 - math.tau),
                 seen(0.5, node=0.2)):  # fmt: skip
        assert step(_tracked(), calm, ctx)[0].phase is Phase.FOLLOW
    # the node's view lost as well: carried
    lost = Observation({2: _view(5, usable=False), 3: _view(10, usable=False)},
                       succession=Succession(0.5, 40, True, 0.05, P.dt))  # fmt: skip
    assert step(_tracked(), lost, ctx)[0].phase is Phase.LOCALIZE


def test_inliers_that_collapse_for_five_views_stop():
    # 15 inliers (usable: >= 12) < 0.3 * 60 = 18, compass steady: the 5th such view in a row
    # (collapse_cycles) fails and localizes globally; the level stays 60 meanwhile
    ctx = _ctx()
    obs = _obs((2, _view(15, rotation=0.0)), (3, _view(10, usable=False)))
    s, _ = _run(_tracked(), obs, ctx, 4)
    assert s.phase is Phase.FOLLOW and s.track.collapsed == 4 and s.track.level == 60.0
    s, _ = step(s, obs, ctx)
    assert s.phase is Phase.LOCALIZE and "jumped" in s.reason


def test_a_failure_homing_on_node_0_relocalizes_near_it():
    # node 0 is a node like any other (it used to count as no last target): the 8th lost view
    # in a row (lost_cycles) homing on it re-localizes near it, not globally
    g = nx.Graph()
    g.add_edge(0, 1, cost=0.5, kind="route")
    ctx = NavContext(g, 1, P)
    s = NavState(phase=Phase.FOLLOW, path=(0, 1), k=0, lost=7, edge_budget=40.0)
    lost = _view(3, usable=False)
    s, _ = step(s, _obs((0, lost), (1, lost)), ctx)
    assert s.phase is Phase.RELOCALIZE and s.last_target == 0, s


# --------------------------------------------------------------------------- a new obstacle


def _bumped_ahead(bearing: float = 0.3, change: float = 0.0, late: float = 0.0) -> NavState:
    """Homing on node 2 (edge (1, 2)), a bump ahead, slightly to the left: backed off and
    paused, the pause's three snapshots taken (``change`` between the first two, ``late``
    between the second and the last), its last cycle next."""
    ctx = _ctx()
    s, _ = step(_following(k=1), _obs((2, _view()), (3, _view(10, usable=False)),
                                      collided=True, bearing=bearing), ctx)  # fmt: skip
    assert s.phase is Phase.BACK_OFF and s.bump_edge == (1, 2) and (1, 2) in s.blocked
    # back off 0.3 m at 0.15 m/s: 10 cycles, no longer touching; then the pause
    s, _ = _run(s, _obs(), ctx, 11)
    assert s.phase is Phase.PAUSE and s.bumps == 1 and s.count == 0
    # the pause: 1 bump x 4 s = 20 cycles; a snapshot after the first (the robot has stopped
    # rolling) and 10 later (2 s), nothing looked at in between
    assert needs(s, ctx) is None
    s, _ = step(s, Observation(), ctx)
    assert needs(s, ctx) == Look(snapshot=True, sector=bearing)
    s, _ = step(s, Observation(change=None), ctx)  # the first: nothing to compare
    s, _ = _run(s, _obs(), ctx, 9)
    assert needs(s, ctx) == Look(snapshot=True, sector=bearing)
    s, _ = step(s, Observation(change=change), ctx)
    assert s.pause_change == change
    # and one more in the pause's last cycle (count 19 of 20), against the second, with a
    # look at the free floor (tests/test_steps_detour_room.py)
    s, _ = _run(s, _obs(), ctx, 7)
    assert s.count == 19 and needs(s, ctx) == Look(snapshot=True, sector=bearing, floor=True)
    s, _ = step(s, Observation(change=late), ctx)
    assert s.pause_change == max(change, late)
    assert s.phase is Phase.PAUSE and s.count == 20
    return s


def test_a_static_obstacle_is_held_and_a_detour_goes_round_it():
    ctx = _ctx()
    s = _bumped_ahead(bearing=0.3, change=0.0)
    # nothing changed round the bump in 2 s: static. Held, and one detour, on the right
    # (the bump was on the left)
    s, _ = step(s, _obs(), ctx)
    assert s.phase is Phase.DETOUR and s.detour_plan.side == -1.0 and (1, 2) in s.held
    assert s.just_held == (1, 2)  # the next plan starts on its near side
    # the legs, by hand: turn 70 deg at 0.8 rad/s = 7.6 -> 8 cycles; sideways, met 0.3 rad
    # off ahead, 0.6 m x (1 - sin 0.3 + 0.2) = 0.543 m at 0.15 m/s = 18.1 -> 18 cycles; turn
    # back 8; 1.0 m at 0.15 m/s = 33.3 -> 33; back to the start line: turn 70 deg toward it
    # (left) 8, the same 0.543 m 18, and turn to the start heading 8
    cmds = []
    while s.phase is Phase.DETOUR:
        s, cmd = step(s, _obs(), ctx)
        if cmd is not None:
            cmds.append((cmd.v, cmd.omega))
    legs = [(0.0, -0.8)] * 8 + [(0.15, 0.0)] * 18 + [(0.0, 0.8)] * 8 + [(0.15, 0.0)] * 33
    legs += [(0.0, 0.8)] * 8 + [(0.15, 0.0)] * 18 + [(0.0, -0.8)] * 8
    assert cmds == legs
    # then homing on node 2 again, the edge no longer blocked (the robot is past it)
    assert s.phase is Phase.FOLLOW and s.path[s.k] == 2
    assert (1, 2) not in s.blocked and (1, 2) not in s.held and (1, 2) in s.detoured


def test_a_finished_detour_homes_on_the_node_it_passed():
    # the same bump and detour on the map with taught positions (nodes 1-4 0.5 m apart on a
    # line), homing on node 2 having begun at node 1's pass and driven 0.6 m: 0.3 m past
    # node 1 after the 0.3 m back-off. The detour's legs drive the robot ahead by 18 cycles x
    # 0.03 m = 0.54 m at 70 deg (in 8 cycles at 0.8 rad/s the turns are 1.28 rad: 0.54 cos
    # 1.28 = 0.155 m), 33 x 0.03 = 0.99 m straight, and 0.155 m back to the line: 1.30 m,
    # 1.60 m past node 1 in all; less the 0.3 m margin, 1.30 m: past node 3 (1.0 m), not
    # node 4 (1.5 m). Homing on node 3 next
    ctx = _placed_ctx()
    s, _ = step(_bumped_ahead(bearing=0.3, change=0.0), _obs(), ctx)
    assert s.phase is Phase.DETOUR
    s = replace(s, track=Track(from_pass=True, driven=0.6))
    while s.phase is Phase.DETOUR:
        before = s
        s, _ = step(s, _obs(), ctx)
    assert before.detour_pose[0] == pytest.approx(2 * 0.54 * math.cos(1.28) + 0.99, abs=1e-9)
    assert s.phase is Phase.FOLLOW and s.path[s.k] == 3 and s.replans == 0


def test_the_views_at_a_detours_end_choose_the_node_to_home_on():
    # as above, dead reckoning gives node 3: on the detour's last cycle the navigator looks at
    # nodes 2-4 (from the node homed on to two past node 3), and the view with the most
    # usable inliers wins: node 4 (60) over node 3 (40); an unusable node 2 counts for nothing
    ctx = _placed_ctx()
    s, _ = step(_bumped_ahead(bearing=0.3, change=0.0), _obs(), ctx)
    s = replace(s, track=Track(from_pass=True, driven=0.6))
    while needs(s, ctx) is None:
        s, _ = step(s, _obs(), ctx)
    assert s.phase is Phase.DETOUR and needs(s, ctx).nodes == (2, 3, 4)
    seen = _obs((2, _view(80, usable=False)), (3, _view(40)), (4, _view(60)))
    s, _ = step(s, seen, ctx)
    assert s.phase is Phase.FOLLOW and s.path[s.k] == 4


def test_detour_reached_counts_the_distance_driven_on_the_edge():
    from topo_nav.nav.bumps import detour_reached

    ctx = _placed_ctx()
    s = NavState(phase=Phase.DETOUR, path=(1, 2, 3, 4), k=1, detour_pose=(0.6, 0.2, 0.0))
    # 0.6 m past node 1 less the margin, 0.3 m: node 2 (0.5 m) not passed, home on it again
    assert detour_reached(s, ctx) == 1
    # homing on node 2 began at node 1's pass and drove 1.2 m: 0.9 m left after the 0.3 m
    # back-off, 1.5 m in all, 1.2 m less the margin: past node 3 (1.0 m), not node 4
    passed = replace(s, track=Track(from_pass=True, driven=1.2))
    assert detour_reached(passed, ctx) == 2
    # without taught positions, or at the path's first node: the node homed on before
    assert detour_reached(passed, _ctx()) == 1
    assert detour_reached(replace(passed, k=0), ctx) == 0


def test_a_person_in_the_way_is_not_held():
    ctx = _ctx()
    s = _bumped_ahead(change=0.3)  # 30 % of the sector changed: it moved
    s, _ = step(s, _obs(), ctx)
    assert s.phase is Phase.RELOCALIZE and not s.held


def test_a_person_who_stood_still_and_then_left_is_not_held():
    # nothing changed in the first 2 s, 30 % of the sector by the pause's end: a person
    ctx = _ctx()
    s, _ = step(_bumped_ahead(change=0.0, late=0.3), _obs(), ctx)
    assert s.phase is Phase.RELOCALIZE and not s.held


def test_no_route_left_round_a_held_edge_stops_blocked():
    ctx = _ctx()
    # route 1-2-3-4 is the only way from 1 to 4: (2, 3) held (and blocked) -> no path, and a
    # held edge is not unblocked like a person's: the run ends, "blocked", after one more look
    s = NavState(phase=Phase.RELOCALIZE, last_target=1, blocked=frozenset({(2, 3)}),
                 held=frozenset({(2, 3)}))  # fmt: skip
    s2, _ = step(s, _obs((1, _view(80))), ctx)
    assert s2.phase is Phase.RECHECK and s2.reason.startswith("blocked"), s2.reason
    # before stopping: stand blocked_wait (8 s = 40 cycles) and look all round in the first
    # cycle after the stop and in the last (count 39)
    assert needs(s2, ctx) is None
    s2, _ = step(s2, _obs(), ctx)
    assert needs(s2, ctx) == Look(snapshot=True)
    s2, cmds = _run(s2, Observation(change=None), ctx, 38)
    assert s2.count == 39 and needs(s2, ctx) == Look(snapshot=True)
    assert all(c.v == 0.0 and c.omega == 0.0 for c in cmds)
    # nothing moved: "blocked"
    s4, _ = step(s2, Observation(change=0.01), ctx)
    assert s4.phase is Phase.FAILED and s4.reason.startswith("blocked"), s4.reason
    # something moved (6 % of the view, above static_change 5 %): the held edge is let go,
    # once: re-plan, and the plan goes through it
    s5, _ = step(s2, Observation(change=0.06), ctx)
    assert s5.phase is Phase.RELOCALIZE and not s5.held and s5.rechecked
    assert (2, 3) not in s5.blocked and s5.replans == 1
    s6, _ = step(s5, _obs((1, _view(80))), ctx)
    assert s6.phase is Phase.FOLLOW and s6.path == (1, 2, 3, 4)
    # held again after that: no second look, "blocked"
    s7, _ = step(replace(s, rechecked=True), _obs((1, _view(80))), ctx)
    assert s7.phase is Phase.FAILED and s7.reason.startswith("blocked"), s7.reason
    # blocked by a person only: unblocked again, as every way is blocked (it may have moved)
    s3, _ = step(replace(s, held=frozenset()), _obs((1, _view(80))), ctx)
    assert s3.phase is Phase.FOLLOW and s3.path == (1, 2, 3, 4) and not s3.blocked


def test_a_held_edge_far_from_where_the_robot_localizes_is_let_go():
    # a chain 1-2-3-4-5-6 of 1 m edges, (4, 5) held: localized at node 3 (1 m from it, within
    # HELD_NEAR = 2 m) the run ends "blocked"; at node 1 (3 m from it) the bump that held it
    # happened elsewhere than the robot believed: let go, and the path goes through it
    g = nx.Graph()
    for a in range(1, 6):
        g.add_edge(a, a + 1, cost=1.0, kind="route")
    ctx = NavContext(g, 6, P)
    held = frozenset({(4, 5)})
    s = NavState(phase=Phase.RELOCALIZE, last_target=3, blocked=held, held=held,
                 rechecked=True)  # looked again already (test_no_route_left_...)
    near, _ = step(s, _obs((3, _view(80))), ctx)
    assert near.phase is Phase.FAILED and near.reason.startswith("blocked"), near.reason
    far, _ = step(replace(s, last_target=1), _obs((1, _view(80))), ctx)
    assert far.phase is Phase.FOLLOW and far.path == (1, 2, 3, 4, 5, 6) and not far.held


def test_just_past_a_held_edge_the_plan_starts_on_its_near_side():
    # a loop 1-2-3-4-5-6-1 of 1 m edges, goal 4; (2, 3) held: the robot drove from 2 to 3,
    # met the obstacle and backed off towards 2. Localized at 3 (the view matches 3 as well):
    # 3 is nearer 3 than 2 without the edge (0 m against 4 m round the loop) and within
    # HELD_NEAR of 3, so the plan starts at 2 and goes the other way round: 2-1-6-5-4
    g = nx.Graph()
    for a in range(1, 7):
        g.add_edge(a, a % 6 + 1, cost=1.0, kind="route")
    ctx = NavContext(g, 4, P)
    held = frozenset({(2, 3)})
    s = NavState(phase=Phase.RELOCALIZE, last_target=3, blocked=held, held=held,
                 just_held=(2, 3))  # fmt: skip
    s2, _ = step(s, _obs((3, _view(80))), ctx)
    assert s2.phase is Phase.FOLLOW and s2.path == (2, 1, 6, 5, 4), s2.path
    # the next plan (the robot went on, round the loop): from where it is localized
    assert s2.just_held is None
    s2b, _ = step(replace(s2, phase=Phase.RELOCALIZE, last_target=3), _obs((3, _view(80))), ctx)
    assert s2b.path == (3, 4)
    # localized at 2 (its own side): from 2, the same way round
    s3, _ = step(replace(s, last_target=2), _obs((2, _view(80))), ctx)
    assert s3.path == (2, 1, 6, 5, 4)
    # at 5: 2 m from 3 (within HELD_NEAR) and 3 m from 2 without the edge: the robot cannot
    # be past the obstacle it backed off from, so from 2 as well
    s4, _ = step(replace(s, last_target=5), _obs((5, _view(80))), ctx)
    assert s4.path == (2, 1, 6, 5, 4)
    # at 6, 3 m from 3 (beyond HELD_NEAR): not just past the edge, planned from 6
    s4, _ = step(replace(s, last_target=6), _obs((6, _view(80))), ctx)
    assert s4.path == (6, 5, 4)
    # the edge held the other way, (3, 2): the robot is on 3's side; from 3 on to 4
    s5, _ = step(replace(s, held=frozenset({(3, 2)}), blocked=frozenset({(3, 2)}),
                         just_held=(3, 2)), _obs((3, _view(80))), ctx)  # fmt: skip
    assert s5.path == (3, 4)
    # a chain 1-2-3-4 with (2, 3) held: no way from 2, so from 3 after all (the robot may be
    # past the obstacle, by a detour, and the bump held an edge behind it)
    chain = nx.Graph()
    for a in range(1, 4):
        chain.add_edge(a, a + 1, cost=1.0, kind="route")
    s6, _ = step(s, _obs((3, _view(80))), NavContext(chain, 4, P))
    assert s6.phase is Phase.FOLLOW and s6.path == (3, 4), s6


def test_the_detour_steps_aside_less_the_more_the_obstacle_was_met_from_the_side():
    from topo_nav.nav.bumps import detour_side

    # dead ahead, or unknown: the whole 0.6 m; at 50 deg: 0.6 x (1 - 0.766 + 0.2) = 0.260;
    # at 80 deg (1 - 0.985 + 0.2 = 0.215 < SIDE_MIN 0.35): 0.6 x 0.35 = 0.21; either side
    assert detour_side(0.6, 0.0) == pytest.approx(0.6)
    assert detour_side(0.6, None) == 0.6
    assert detour_side(0.6, math.radians(50)) == pytest.approx(0.2604, abs=1e-4)
    assert detour_side(0.6, math.radians(-50)) == pytest.approx(0.2604, abs=1e-4)
    assert detour_side(0.6, math.radians(80)) == pytest.approx(0.21)


def test_a_detour_that_bumps_ends_and_keeps_the_edge_held():
    ctx = _ctx()
    s = _bumped_ahead(change=0.0)
    s, _ = step(s, _obs(), ctx)
    s, _ = _run(s, _obs(), ctx, 5)  # turning away
    s, _ = step(s, _obs(collided=True, bearing=0.0), ctx)
    assert s.phase is Phase.BACK_OFF and s.bump_edge == (1, 2) and (1, 2) in s.held
    assert "detour" in s.reason


def _detour_cmds(s: NavState, ctx: NavContext) -> tuple[NavState, list[tuple[float, float]]]:
    cmds = []
    while s.phase is Phase.DETOUR:
        s, cmd = step(s, _obs(), ctx)
        if cmd is not None:
            cmds.append((cmd.v, cmd.omega))
    return s, cmds


def test_a_detour_that_bumps_goes_round_the_other_side_once():
    ctx = _ctx()
    s, _ = step(_bumped_ahead(bearing=0.3, change=0.0), _obs(), ctx)
    assert s.phase is Phase.DETOUR and s.detour_plan.side == -1.0  # right, as above
    # turn right 8 cycles at 0.8 rad/s (heading -1.28 rad), 10 of the 18 sideways cycles
    # (0.3 m; the step between two legs commands nothing), then a wall
    s, _ = _run(s, _obs(), ctx, 19)
    s, _ = step(s, _obs(collided=True, bearing=0.0), ctx)
    assert s.phase is Phase.BACK_OFF and s.bumps == 1
    # backed off 0.3 m along the heading -1.28: back where the detour began, (0, 0), heading
    # -1.28; the pause after a second bump in a row: 2 x 4 s = 40 cycles, nothing moved
    s, _ = _run(s, _obs(), ctx, 11)
    assert s.phase is Phase.PAUSE and s.bumps == 2
    assert s.detour_pose == pytest.approx((0.0, 0.0, -1.28), abs=1e-9)
    s, _ = _run(s, Observation(change=0.0), ctx, 41)
    assert s.phase is Phase.DETOUR and s.detour_plan.side == 1.0 and (1, 2) in s.held
    # the other side, by hand: turn from -1.28 to +70 deg (1.2217 rad): 2.5017 rad at 0.8
    # rad/s = 15.6 -> 16 cycles; to 0.6 sin 70 deg = 0.564 m left of the start line from 0:
    # 0.564 / sin 70 deg = 0.6 m, 20 cycles at 0.15 m/s; turn back 70 deg, 8 cycles; pass to
    # where the first detour would have ended, 0.6 cos 70 deg + 1.0 = 1.205 m ahead, from
    # 0.6 cos 70 deg = 0.205 m: 1.0 m, 33 cycles; back to the start line, 0.564 m right:
    # turn 70 deg right 8, 0.6 m 20, turn left to the start heading 8
    s, cmds = _detour_cmds(s, ctx)
    legs = [(0.0, 0.8)] * 16 + [(0.15, 0.0)] * 20 + [(0.0, -0.8)] * 8 + [(0.15, 0.0)] * 33
    assert cmds == legs + [(0.0, -0.8)] * 8 + [(0.15, 0.0)] * 20 + [(0.0, 0.8)] * 8
    assert s.phase is Phase.FOLLOW and (1, 2) not in s.held and (1, 2) in s.detoured_twice


def test_a_detour_that_bumps_on_both_sides_re_plans():
    ctx = _ctx()
    s, _ = step(_bumped_ahead(bearing=0.3, change=0.0), _obs(), ctx)
    for _ in range(2):  # the first side, then the other: each bumps at its 5th cycle
        assert s.phase is Phase.DETOUR
        s, _ = _run(s, _obs(), ctx, 5)
        s, _ = step(s, _obs(collided=True, bearing=0.0), ctx)
        assert s.phase is Phase.BACK_OFF
        s, _ = _run(s, _obs(), ctx, 11)
        s, _ = _run(s, Observation(change=0.0), ctx, 61)
    # no third detour: the edge stays held, re-plan near it
    assert s.phase is Phase.RELOCALIZE and (1, 2) in s.held and (1, 2) in s.detoured_twice


def test_a_failed_localization_homes_on_its_best_candidate():
    ctx = _ctx()
    # the steering direction says node 3 lies ahead and a little left, at atan2(0.2, 1.0) =
    # 0.197 rad: drive at 0.15 m/s x cos(0.197) = 0.147 and turn at 1.5 x 0.197 = 0.296 rad/s
    # (turn_and_drive)
    d = np.array([1.0, 0.2]) / math.hypot(1.0, 0.2)
    cand = ViewComparison(30, 20, 0.3, 0.0, np.zeros(2), 0.1, True, direction=d)
    s = NavState(phase=Phase.LOCALIZE)
    s2, cmd = step(s, Observation({3: cand}, candidate=3), ctx)
    assert s2.phase is Phase.LOCALIZE and s2.attempt == 1
    assert cmd.v == pytest.approx(0.15 * math.cos(math.atan2(0.2, 1.0)), abs=1e-6)
    assert cmd.omega == pytest.approx(1.5 * math.atan2(0.2, 1.0), abs=1e-6)
    # an unusable candidate: only the little turn of old
    weak = ViewComparison(8, 5, 0.1, 0.0, np.zeros(2), 0.0, False)
    _, cmd = step(s, Observation({3: weak}, candidate=3), ctx)
    assert cmd.v == 0.0 and cmd.omega == pytest.approx(0.5)
    # a bump while approaching: back off, and localize globally after
    s3, _ = step(s, Observation({3: cand}, candidate=3, collided=True, bump_bearing=0.0), ctx)
    assert s3.phase is Phase.BACK_OFF and s3.last_target is None


def test_a_taught_way_round_a_static_obstacle_beats_a_detour():
    # two routes from 1 to 4, 1-2-4 and 1-3-4, 1 m each: held (1, 2), the way by 3 costs 1 m,
    # no more than the planned 1 m + detour_max_extra 5 m: re-plan, no detour
    g = nx.Graph()
    for a, b in ((1, 2), (2, 4), (1, 3), (3, 4)):
        g.add_edge(a, b, cost=0.5, kind="route")
    ctx = NavContext(g, 4, P)
    s = NavState(phase=Phase.PAUSE, path=(1, 2, 4), k=1, bumps=1, count=20, last_target=2,
                 blocked=frozenset({(1, 2)}), bump_edge=(1, 2), bump_at=0.0,
                 pause_change=0.0)  # fmt: skip
    s2, _ = step(s, Observation(), ctx)
    assert s2.phase is Phase.RELOCALIZE and (1, 2) in s2.held and not s2.detoured
    # the way round 40 m longer: detour
    g.edges[1, 3]["cost"] = 40.0
    s3, _ = step(s, Observation(), ctx)
    assert s3.phase is Phase.DETOUR


def _corner(out: tuple[float, float], driven: float) -> tuple[NavState, NavContext]:
    """The last cycle of the pause after a static obstacle met homing on node 3 of the path
    1-2-3-10-11-12-13 (goal 13), ``driven`` m from node 2's pass. Taught positions: 1, 2, 3
    0.5 m apart heading east; 10-13 on another route, whose odometry frame starts elsewhere
    ((5, 5)), 10 joined to 3 by a loop closure; 11 and 12 0.3 and 0.7 m from 10 along ``out``
    (a unit vector), 13 1.2 m."""
    g = _graph()
    for a, b in ((11, 12), (12, 13)):
        g.add_edge(a, b, cost=0.5, kind="route")
    at = {1: (0.0, 0.0), 2: (0.5, 0.0), 3: (1.0, 0.0), 10: (5.0, 5.0)}
    at |= {n: (5.0 + d * out[0], 5.0 + d * out[1]) for n, d in ((11, 0.3), (12, 0.7), (13, 1.2))}
    for n, (x, y) in at.items():
        g.nodes[n].update(x=x, y=y)
    s = NavState(phase=Phase.PAUSE, path=(1, 2, 3, 10, 11, 12, 13), k=2, bumps=1, count=20,
                 last_target=3, blocked=frozenset({(2, 3)}), bump_edge=(2, 3), bump_at=0.0,
                 pause_change=0.0, visited=(1, 2),
                 track=Track(from_pass=True, driven=driven))  # fmt: skip
    return s, NavContext(g, 13, P)


def test_an_obstacle_on_a_corner_node_passes_the_nodes_it_stands_on():
    # the route turns 90 deg at node 3 (east, then north after the closure to 10), and the
    # obstacle was met 0.5 - 0.3 = 0.2 m short of node 3: nodes 3, 10 (the same place) and 11
    # (0.3 m) are within 0.6 m of it and passed; home on 12 (0.7 m) from here, the edge free
    s, ctx = _corner((0.0, 1.0), driven=0.3)
    s2, _ = step(s, Observation(), ctx)
    assert s2.phase is Phase.FOLLOW and s2.path[s2.k] == 12 and s2.visited == (1, 2, 3, 10, 11)
    assert (2, 3) not in s2.held | s2.blocked and (2, 3) in s2.detoured and s2.replans == 0
    # a turn of 50 deg is no corner (no more than 60): the detour, on the line
    s50, ctx50 = _corner((math.cos(0.87), math.sin(0.87)), driven=0.3)
    s3, _ = step(s50, Observation(), ctx50)
    assert s3.phase is Phase.DETOUR and s3.path[s3.k] == 3
    # met 0.7 m short of node 3 (an edge of 1.2 m, 0.5 m driven), the corner is out of reach
    far, far_ctx = _corner((0.0, 1.0), driven=0.5)
    far_ctx.graph.nodes[2].update(x=-0.2)
    assert step(far, Observation(), far_ctx)[0].phase is Phase.DETOUR
    # without the pass of node 2, nothing says how far node 3 is: the detour
    s4, _ = step(replace(s, track=Track(driven=0.3)), Observation(), ctx)
    assert s4.phase is Phase.DETOUR


def test_route_offsets_chain_route_edges_and_hold_still_over_a_closure():
    from topo_nav.nav.stepkit import route_offsets

    _, ctx = _corner((0.0, 1.0), driven=0.3)
    got = route_offsets(ctx, (1, 2, 3, 10, 11, 12, 13), 1)
    want = [(0.0, 0.0), (0.5, 0.0), (0.5, 0.0), (0.5, 0.3), (0.5, 0.7), (0.5, 1.2)]
    np.testing.assert_allclose(np.array(got), np.array(want), atol=1e-12)
    assert route_offsets(_ctx(), (1, 2, 3), 0) is None  # no taught positions


def test_weak_looks_that_agree_while_approaching_localize_as_a_sequence():
    ctx = _ctx()
    # each look alone fails (obs.localized None: 14 inliers < 20 at confidence < 0.6); the
    # candidate 2 is usable and straight ahead: the robot approaches at 0.15 m/s, 3 cm a cycle
    d = np.array([1.0, 0.0])
    cand = ViewComparison(30, 14, 0.3, 0.0, np.zeros(2), 0.1, True, direction=d)
    obs = Observation({2: cand}, candidate=2, candidates=((2, 14), (11, 3)))
    s = NavState(phase=Phase.LOCALIZE)
    counted = []
    for _ in range(30):
        s, _ = step(s, obs, ctx)
        if s.phase is not Phase.LOCALIZE:
            break
        counted.append(s.sequence.looks)
    # a look counts once 0.1 m is driven: at cycles 1, 5 and 9 (0.03 m a cycle: 0.12 m after 4);
    # the third makes 3 x 14 = 42 >= 40 with no rival (11 is 1 m away along the graph, the
    # closure costing 0) and the last look sees node 2: localized at cycle 9, on to follow
    assert counted == [1, 1, 1, 1, 2, 2, 2, 2] and s.phase is Phase.FOLLOW
    assert s.path[0] == 2 and s.start_node == 2
