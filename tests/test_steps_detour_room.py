"""A detour side is tried only where the free floor seen in the pause leaves room.

The floor views are made by hand (:class:`FreeFloor`, 72 sectors of 5 deg): the numbers in the
comments follow from the default parameters (robot half width ``detour_clearance`` 0.25 m,
detour legs as in tests/test_steps_recovery.py) and the camera's blind zone (the bottom row
sees the floor 0.87 m away: nearer, a sector without floor there is taken free to
``floor.BLIND`` = 0.7 m).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_steps import _ctx, _obs, _run
from test_steps_recovery import _bumped_ahead

from topo_nav.nav import floor
from topo_nav.nav.bumps import first_side, side_room
from topo_nav.nav.floor import FreeFloor
from topo_nav.nav.phases import Look, Observation, Phase
from topo_nav.nav.steps import needs, step

BEARINGS = np.radians(np.arange(-177.5, 180.0, 5.0))


def _floor(*blocked: tuple[float, float], far: float = 3.0) -> FreeFloor:
    """Floor free out to ``far`` all round but in the ``blocked`` (from, to) bearing ranges
    [deg], where the bottom row already sees something."""
    d = np.full(len(BEARINGS), far)
    for lo, hi in blocked:
        d[(np.degrees(BEARINGS) >= lo) & (np.degrees(BEARINGS) <= hi)] = 0.0
    return FreeFloor(BEARINGS, d, 0.87, far)


def _paused(seen: FreeFloor | None):
    """The pause after a static obstacle met 0.3 rad to the left (the detour's first side is
    the right), its last cycle's floor look taken."""
    ctx = _ctx()
    s = _bumped_ahead(bearing=0.3, change=0.0)
    s = replace(s, pause_floor=seen)
    s, _ = step(s, _obs(), ctx)
    return s


def test_the_pauses_last_snapshot_also_looks_at_the_floor():
    ctx = _ctx()
    s = _bumped_ahead(bearing=0.3, change=0.0)  # asserts the look of count 19
    # the look of the last cycle (count 19 of 20) asked for the floor; the earlier ones not
    s19 = replace(s, count=19)
    assert needs(s19, ctx) == Look(snapshot=True, sector=0.3, floor=True)
    assert needs(replace(s, count=1), ctx) == Look(snapshot=True, sector=0.3)
    # no look at the floor where no detour would use it
    r = ctx.params.recovery
    for off in (replace(r, detour_clearance=0.0), replace(r, detour=False)):
        assert needs(s19, _ctx(recovery=off)) == Look(snapshot=True, sector=0.3)
    seen = _floor()
    s2, _ = step(s19, Observation(change=0.0, floor=seen), ctx)
    assert s2.pause_floor is seen
    # and the decision forgets it
    s3, _ = step(s2, _obs(), ctx)
    assert s3.phase is Phase.DETOUR and s3.pause_floor is None


def test_the_obstacle_ahead_does_not_take_the_room_of_a_side():
    # the obstacle fills the bottom row 35 deg either side of ahead; the right detour's leg
    # (turn 70 deg, 0.543 m) crosses those rays only with discs that reach no farther along
    # them than 0.41 m, nearer than 0.7 m: the side has room
    s = _paused(_floor((-35.0, 35.0)))
    assert s.phase is Phase.DETOUR and s.detour_plan.side == -1.0


def test_no_room_on_the_first_side_goes_round_the_other():
    # a wall on the right: the bottom row sees no floor from -110 to -40 deg
    s = _paused(_floor((-35.0, 35.0), (-110.0, -40.0)))
    assert s.phase is Phase.DETOUR and s.detour_plan.side == 1.0 and (1, 2) in s.held


def test_no_room_on_either_side_re_plans_at_once():
    s = _paused(_floor((-110.0, 110.0)))
    assert s.phase is Phase.RELOCALIZE and (1, 2) in s.held and (1, 2) not in s.detoured


def test_without_a_floor_view_the_detour_is_blind():
    s = _paused(None)
    assert s.phase is Phase.DETOUR and s.detour_plan.side == -1.0


def test_the_second_side_is_not_tried_without_room():
    ctx = _ctx()
    s = _paused(_floor())
    assert s.phase is Phase.DETOUR and s.detour_plan.side == -1.0
    s, _ = _run(s, _obs(), ctx, 19)
    s, _ = step(s, _obs(collided=True, bearing=0.0), ctx)
    s, _ = _run(s, _obs(), ctx, 11)
    assert s.phase is Phase.PAUSE and s.detour_pose == pytest.approx((0, 0, -1.28), abs=1e-9)
    # the robot faces -1.28 rad (73 deg right of the start heading); the other side's leg
    # turns to +70 deg of the start heading, 143 deg left of where it faces now: a wall
    # there (the bottom row sees none from 110 to 180 deg) leaves no room
    s, _ = _run(s, Observation(change=0.0), ctx, 39)
    s, _ = step(s, Observation(change=0.0, floor=_floor((110.0, 180.0))), ctx)
    s, _ = step(s, _obs(), ctx)
    assert s.phase is Phase.RELOCALIZE and (1, 2) in s.held and (1, 2) in s.detoured


def test_side_room_checks_the_legs_aside_not_the_pass_behind_the_obstacle():
    ctx = _ctx()
    plan = first_side(1.0, 0.6, ctx)
    # floor free all round: room; none anywhere: none
    assert side_room(_floor(), plan, ctx) and not side_room(_floor((-180.0, 180.0)), plan, ctx)
    # the leg ends 0.6 m out at 70 deg: its disc (0.25 m) reaches 0.85 m along 70 deg, beyond
    # the blind 0.7 m: a sector without floor at 65-75 deg takes the room
    assert not side_room(_floor((65.0, 75.0)), plan, ctx)
    # along 20-30 deg the leg's discs reach no farther than 0.35 m: not the leg's room
    assert side_room(_floor((20.0, 30.0)), plan, ctx)
    # no clearance asked: blind
    blind = _ctx(recovery=replace(ctx.params.recovery, detour_clearance=0.0))
    assert side_room(_floor((-180.0, 180.0)), plan, blind)
    assert math.isclose(floor.BLIND, 0.7)
