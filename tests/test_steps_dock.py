"""Docking, step by step (the ``DOCK`` phase of :mod:`topo_nav.nav.arrival`): creeping to the
goal by the parallax offset, the stall and out-of-time rules, weak views, the progress measure.
Made-up views on the map of :mod:`test_steps`; the numbers derived from NavParams() in the
comments."""

from __future__ import annotations

from dataclasses import replace

import pytest
from test_steps import P, _ctx, _obs, _run, _view

from topo_nav.nav.arrival import dock_progress
from topo_nav.nav.phases import NavState, Phase
from topo_nav.nav.scene import SceneScale
from topo_nav.nav.steps import step


def test_dock_backs_up_to_a_goal_behind_and_ends_below_dock_offset():
    ctx = _ctx()
    s = NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3)
    # 0.3 ahead of the goal keyframe, aligned: the goal is behind (angle pi) -> back up
    s, cmd = step(s, _obs((4, _view(60, offset=(0.3, 0.0)))), ctx)
    assert cmd.label == "dock" and cmd.v == pytest.approx(-P.goal.dock_speed)
    assert cmd.omega == pytest.approx(0.0, abs=1e-12) and s.dock_mean == pytest.approx((0.3, 0))
    # an all-zero offset means no estimate: the robot holds still, the mean kept (0.3)
    s, cmd = step(s, _obs((4, _view(60, offset=(0.0, 0.0)))), ctx)
    assert (cmd.label, cmd.v, cmd.omega) == ("dock", 0.0, 0.0) and s.phase is Phase.DOCK
    assert s.dock_mean == pytest.approx((0.3, 0))
    # below dock_offset 0.025 (0.02) on two views in a row, the scale error below
    # goal_near_error 0.07 (0.05) on both: docked. One view is not enough
    s = NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3)
    near = _obs((4, _view(60, offset=(0.02, 0.0), error=0.05)))
    s, cmd = step(s, near, ctx)
    assert cmd.label == "dock" and s.phase is Phase.DOCK
    s, cmd = step(s, near, ctx)
    assert cmd is None and s.phase is Phase.ALIGN
    # the offset as small, but the scale error of 0.5 says the goal is still some way off (the
    # offset's mean can swing through zero by noise): docking goes on
    s = NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3)
    s, _ = _run(s, _obs((4, _view(60, offset=(0.02, 0.0), error=0.5))), ctx, 5)
    assert s.phase is Phase.DOCK
    # a small error on one view of the two does not do either
    s, _ = step(replace(s, dock_error=0.5), near, ctx)
    assert s.phase is Phase.DOCK


def test_dock_that_stalls_far_from_the_goal_goes_on_until_its_time():
    ctx = _ctx()
    # an offset of 0.1 that does not shrink (4 x dock_offset 0.025), the scale error 0.05
    # below goal_near_error 0.07: stalled after settle_cycles 15 of creeping, but farther than
    # STALL_OFFSET 2 x 0.025 = 0.05: docking goes on ...
    far = _obs((4, _view(60, offset=(0.1, 0.0), error=0.05)))
    s, cmds = _docking(far, ctx, 40)
    assert s.phase is Phase.DOCK and s.dock_since >= P.goal.settle_cycles
    assert all(c.v == pytest.approx(-P.goal.dock_speed) for c in cmds)  # backing to it
    # ... until dock_time 15 s = 75 cycles are spent; still 0.1 off (> 0.05): not at the
    # goal, re-localize near it (an arrival check: the goal is no longer visited)
    s = replace(s, visited=(4,), last_target=4)
    s, _ = _run(s, far, ctx, 35)
    assert s.phase is Phase.DOCK
    s2, cmd = step(s, far, ctx)
    assert s2.phase is Phase.RELOCALIZE and s2.checks == 1 and s2.visited == ()
    assert s2.reason.startswith("not at the goal: docking at node 4")
    # after max_checks 2 of those, the time's end is a failure: docking never came near
    s3, cmd = step(replace(s, checks=P.goal.max_checks), far, ctx)
    assert s3.phase is Phase.FAILED and (cmd.v, cmd.omega) == (0.0, 0.0)
    assert s3.reason.startswith("not at the goal: docking at node 4") and not s3.reached
    assert s3.visited == ()  # the goal was not visited after all
    # stalled at 0.04 (< 0.05) with the scale error 0.03, below STALL_ERROR 0.5 x
    # goal_near_error 0.07 = 0.035: the first cycle starts the creep, the second sets the
    # best (two views in a row: 0.04), 15 more without progress end it, on the 17th
    near = _obs((4, _view(60, offset=(0.04, 0.0), error=0.03)))
    s = NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3)
    s, _ = _run(s, near, ctx, 16)
    assert s.phase is Phase.DOCK
    s, cmd = step(s, near, ctx)
    assert cmd is None and s.phase is Phase.ALIGN


def test_a_stalled_docking_ends_only_where_the_scale_error_is_well_below_its_threshold():
    # past a route's end the offset levels off below STALL_OFFSET x its limit and stalls
    # while the scale error is still inside goal_near_error (random:11 0.2-0.3 m past E0:
    # offset 0.043-0.067, error 0.046-0.075; benchmarks/bench_dock.py): a stall at 0.04 with
    # the error 0.05 (below 0.07, above half of it, 0.035) does not end docking ...
    ctx = _ctx()
    s, _ = _docking(_obs((4, _view(60, offset=(0.04, 0.0), error=0.05))), ctx, 40)
    assert s.phase is Phase.DOCK and s.dock_since >= P.goal.settle_cycles
    # ... the offset below its limit 0.025 with that error does (the limit branch keeps the
    # whole threshold: in a field under low sun the error at the goal itself is 0.02-0.03
    # against a threshold of 0.021) ...
    s2 = _dock_until_it_ends(s, _obs((4, _view(60, offset=(0.02, 0.0), error=0.05))), ctx)
    assert s2.phase is Phase.ALIGN
    # ... and so does the stall once the error falls below 0.035
    s3 = _dock_until_it_ends(s, _obs((4, _view(60, offset=(0.04, 0.0), error=0.03))), ctx)
    assert s3.phase is Phase.ALIGN and s3.t - s.t < 1.0


def _docking(obs, ctx, n):
    """``n`` docking steps toward goal 4 with ``obs`` from the start of docking."""
    return _run(NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3), obs, ctx, n)


def _dock_until_it_ends(s, obs, ctx, n=20):
    """Docking steps with ``obs`` until the phase changes (at most ``n``)."""
    for _ in range(n):
        s, _ = step(s, obs, ctx)
        if s.phase is not Phase.DOCK:
            break
    return s


def test_dock_out_of_time_near_by_the_offset_but_not_by_the_scale_error_is_not_there():
    # past a route's end the offset can level off below STALL_OFFSET x its limit while the
    # scale error grows (random:11 0.3-0.5 m past its goal: offset 0.05-0.09, error 0.07-0.17;
    # benchmarks/bench_dock.py): an offset of 0.04 (< 0.05) and the error 0.10 (above
    # goal_near_error 0.07) never end docking by the offset rules ...
    ctx = _ctx()
    past = _obs((4, _view(60, offset=(0.04, 0.0), error=0.10)))
    s = NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3, visited=(4,), last_target=4)
    s, _ = _run(s, past, ctx, round(P.goal.dock_time / P.dt))
    assert s.phase is Phase.DOCK
    # ... and when the time is spent the scale error says it is not at the goal: an arrival
    # check, re-localize near it (not align, not "reached")
    s2, _ = step(s, past, ctx)
    assert s2.phase is Phase.RELOCALIZE and s2.checks == 1 and s2.visited == ()
    assert "scale error 0.100 (limit 0.070)" in s2.reason
    # with the checks spent: failed
    s3, _ = step(replace(s, checks=P.goal.max_checks), past, ctx)
    assert s3.phase is Phase.FAILED and not s3.reached


def test_dock_holds_still_through_unusable_views():
    ctx = _ctx()
    s = NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3)
    s, cmd = step(s, _obs((4, _view(60, offset=(0.3, 0.0)))), ctx)  # backing to the goal
    assert cmd.v == pytest.approx(-P.goal.dock_speed)
    # a view with too few inliers says nothing of the goal: stand still, not "arrived";
    # lost_cycles 8 in a row at most: 7 still cycles ...
    lost = _obs((4, _view(3, usable=False)))
    s, cmds = _run(s, lost, ctx, P.recovery.lost_cycles - 1)
    assert all((c.label, c.v, c.omega) == ("dock", 0.0, 0.0) for c in cmds)
    assert s.phase is Phase.DOCK and s.count == P.recovery.lost_cycles
    # ... a usable view again: docking goes on from its mean toward the two views' median,
    # 0.3 + 0.3 * (0.275 - 0.3) = 0.2925
    s2, cmd = step(s, _obs((4, _view(60, offset=(0.25, 0.0)))), ctx)
    assert cmd.v == pytest.approx(-P.goal.dock_speed) and s2.lost == 0
    assert s2.dock_mean == pytest.approx((0.2925, 0.0))
    # ... or an 8th unusable view in a row: on to the alignment (which decides)
    s3, cmd = step(s, lost, ctx)
    assert cmd is None and s3.phase is Phase.ALIGN


def test_one_docking_view_the_wrong_side_of_the_goal_does_not_turn_the_robot_round():
    # offsets (0.3, 0) put the goal behind: backing. One view 1.0 the other side (a cluster
    # of wrong matches fitted, as at random:3 in low sun) would have pulled a running mean
    # of weight 0.3 to 0.3 - 0.3 * 1.3 = -0.09, the goal ahead; the median of the last
    # views (0.3, 0.3, 0.3, -1.0) is 0.3, and the mean stays there
    ctx = _ctx()
    s = NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3)
    s, cmds = _run(s, _obs((4, _view(60, offset=(0.3, 0.0)))), ctx, 3)
    assert all(c.v == pytest.approx(-P.goal.dock_speed) for c in cmds)
    s, cmd = step(s, _obs((4, _view(60, offset=(-1.0, 0.0)))), ctx)
    assert cmd.v == pytest.approx(-P.goal.dock_speed)
    assert s.dock_mean == pytest.approx((0.3, 0.0))
    # two such views of the last five are still a minority; a third is the majority
    s, _ = step(s, _obs((4, _view(60, offset=(-1.0, 0.0)))), ctx)
    assert s.dock_mean == pytest.approx((0.3, 0.0))
    s, _ = step(s, _obs((4, _view(60, offset=(-1.0, 0.0)))), ctx)
    assert s.dock_mean[0] < 0.0


@pytest.mark.parametrize(("per_m", "expected"), [(None, 1e-3), (0.45, 1e-3), (0.06, 3e-4)])
def test_docking_progress_is_what_a_cycle_of_creeping_can_show(per_m, expected):
    # half of dock_speed 0.05 m/s x dt 0.2 s x the offset per metre: 0.06/m gives 3e-4,
    # 0.45/m 2.25e-3, above the 1e-3 kept as the most asked
    ctx = replace(_ctx(), scale=SceneScale(0.1, per_m))
    assert dock_progress(ctx) == pytest.approx(expected)


def test_in_a_field_docking_ends_on_an_error_at_the_floor():
    # field:6's goal (factors 0.1 and 0.453): dock_offset 0.025 x 0.453 = 0.0113, and the
    # scale error's limit goal_near_error 0.07 x 0.1 = 0.007 held up at ERROR_FLOOR 0.02. An
    # offset of 0.005 and an error of 0.015 on two views in a row: docked (under 0.007 it
    # would have waited for a view no view of the place gives)
    ctx = replace(_ctx(), scale=SceneScale(0.0132, 0.077))
    near = _obs((4, _view(60, offset=(0.005, 0.0), error=0.015)))
    s = NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3)
    s, _ = step(s, near, ctx)
    assert s.phase is Phase.DOCK
    s, cmd = step(s, near, ctx)
    assert cmd is None and s.phase is Phase.ALIGN
    # an error of 0.025, above the floor, still keeps it docking
    s = NavState(phase=Phase.DOCK, path=(1, 2, 3, 4), k=3)
    s, _ = _run(s, _obs((4, _view(60, offset=(0.005, 0.0), error=0.025))), ctx, 5)
    assert s.phase is Phase.DOCK
