"""The floor seen on the way (topo_nav/nav/trail.py), and the pause's use of it.

Floor views are made by hand (:class:`FreeFloor`, 72 sectors of 5 deg, ``near`` 0.87 m as the
default camera's bottom row); the expected answers follow from the geometry in the comments.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_steps import _ctx, _following, _obs, _view
from test_steps_detour_room import BEARINGS, _floor
from test_steps_recovery import _bumped_ahead

from topo_nav.errors import InputError
from topo_nav.nav import bumps, floor, trail
from topo_nav.nav.floor import FreeFloor, seen_discs
from topo_nav.nav.phases import Look, Observation, Phase, Seen
from topo_nav.nav.steps import needs, step


def _wall_ahead(distance: float, half_deg: float = 30.0, far: float = 3.0) -> FreeFloor:
    """Free out to ``far`` but within ``half_deg`` of ahead, where the floor ends ``distance``
    [m] out."""
    d = np.full(len(BEARINGS), far)
    d[np.abs(np.degrees(BEARINGS)) <= half_deg] = distance
    return FreeFloor(BEARINGS, d, 0.87, far)


# --------------------------------------------------------------------------- one view


def test_seen_discs_by_hand():
    # a wall 1.6 m ahead within 30 deg of ahead, free to 3 m elsewhere; clearance 0.25
    free = _wall_ahead(1.6)
    pts = np.array([
        [1.5, 0.0],   # disc 1.25-1.75 m along 0 deg: the floor ends at 1.6 m in it: occupied
        [1.0, 0.0],   # 0.75-1.25: reaches nearer than near (0.87 m): neither
        [1.2, 0.0],   # 0.95-1.45: every crossing ray free to 1.6 m, past 1.45: free
        [0.0, 1.5],   # left, free out to 3 m: free
        [2.2, 0.0],   # 1.95-2.45 behind the wall's 1.6 m: hidden (more than END_SLACK short)
    ])  # fmt: skip
    occupied, free_ = seen_discs(free, pts, 0.25)
    assert list(occupied) == [True, False, False, False, False]
    assert list(free_) == [False, False, True, True, False]
    # 1.8 m ahead, disc from 1.55 m: the wall at 1.6 m is inside; at 1.92 m the disc begins
    # 0.07 m past the floor's end (within END_SLACK, 0.1 m): occupied too; at 2.0 m, 0.15 m
    # past it: hidden
    occ, _ = seen_discs(free, np.array([[1.8, 0.0], [1.92, 0.0], [2.0, 0.0]]), 0.25)
    assert list(occ) == [True, True, False]
    assert pytest.approx(0.1) == floor.END_SLACK
    # a sector without floor at its bottom row says nothing
    occ, fr = seen_discs(_floor((-30.0, 30.0)), np.array([[1.5, 0.0]]), 0.25)
    assert not occ[0] and not fr[0]
    with pytest.raises(InputError, match="clearance"):
        seen_discs(free, pts, -1.0)
    with pytest.raises(InputError, match=r"\(m, 2\)"):
        seen_discs(free, [1.0, 2.0], 0.25)


# --------------------------------------------------------------------------- the trail


def test_a_point_is_seen_by_a_view_that_had_it_beyond_its_blind_zone():
    # the view was taken 1.5 m behind the robot (odometry (-1.5, 0), same heading), floor
    # free all round; the robot is now at (0, 0)
    way = (Seen((-1.5, 0.0, 0.0), _floor()),)
    pts = np.array([[0.0, 0.5], [-1.0, 0.0], [0.0, -0.6]])
    occupied, free = trail.seen(way, (0.0, 0.0, 0.0), pts, 0.25)
    # 1.58 m, 0.5 m and 1.61 m from the view: the second's disc reaches within its 0.87 m
    assert not occupied.any() and list(free) == [True, False, True]


def test_a_wall_the_view_saw_takes_the_room_beside_the_robot():
    # the view 1.5 m behind saw the floor end 1.6 m ahead of it within 30 deg of ahead: 0.1 m
    # ahead of the robot now. A point 0.3 m ahead: its disc (0.25 m) spans 1.55-2.05 m along
    # the 0 deg ray of the view, the floor's end (1.6 m) is in it. 0.5 m to the left: 1.58 m
    # out at 18.4 deg; the rays of 12.5-27.5 deg crossing its disc end at 1.6 m, within it
    way = (Seen((-1.5, 0.0, 0.0), _wall_ahead(1.6)),)
    occupied, free = trail.seen(way, (0.0, 0.0, 0.0), np.array([[0.3, 0.0], [0.0, 0.5]]), 0.25)
    assert list(occupied) == [True, True] and list(free) == [False, False]
    # 1.2 m to the left: 1.92 m out at 38.7 deg; its disc spans 31-46 deg: free
    assert trail.seen(way, (0.0, 0.0, 0.0), np.array([[0.0, 1.2]]), 0.25)[1][0]
    # another view that saw that disc free outweighs it (a person who walked on)
    both = (*way, Seen((0.0, -1.5, math.pi / 2), _floor()))
    occupied, free = trail.seen(both, (0.0, 0.0, 0.0), np.array([[0.0, 0.5]]), 0.25)
    assert occupied[0] and free[0]


def test_the_trail_is_kept_in_the_odometry_frame():
    # the same view and points, everything turned by 90 deg and moved by (5, -2): the same
    turn = math.pi / 2
    view = (5.0 - 1.5 * math.cos(turn), -2.0 - 1.5 * math.sin(turn), turn)  # 1.5 m behind
    way = (Seen(view, _wall_ahead(1.6)),)
    here = (5.0, -2.0, turn)
    occupied, free = trail.seen(way, here, np.array([[0.3, 0.0], [0.0, 1.2]]), 0.25)
    assert list(occupied) == [True, False] and list(free) == [False, True]


def test_without_odometry_or_a_trail_nothing_is_seen():
    pts = np.array([[0.3, 0.0]])
    for occ, fr in (trail.seen((), (0.0, 0.0, 0.0), pts, 0.25),
                    trail.seen((Seen((-1.5, 0.0, 0.0), _floor()),), None, pts, 0.25)):
        assert not occ.any() and not fr.any()


# --------------------------------------------------------------------------- keeping it


def _look(s, ctx, odometry):
    """One following step with a floor look at ``odometry``."""
    obs = Observation({2: _view(), 3: _view()}, odometry=odometry, floor=_floor())
    return step(replace(s, trail_t=-math.inf), obs, ctx)[0]


def test_following_looks_at_the_floor_once_a_second_and_keeps_it_after_driving_forward():
    ctx = _ctx()
    s = _following()
    assert needs(s, ctx) == Look((2, 3), floor=True)  # no floor look yet
    obs = Observation({2: _view(), 3: _view()}, odometry=(0.0, 0.0, 0.0), floor=_floor())
    s, _ = step(s, obs, ctx)
    # the first look only marks where it was: what is behind the robot may not be floor yet
    assert s.trail == () and s.trail_mark == (0.0, 0.0, 0.0)
    # 0.2 s cycles: the next floor look comes 1 s after the first
    for _ in range(4):
        assert needs(s, ctx) == Look((2, 3))
        s, _ = step(s, _obs((2, _view()), (3, _view())), ctx)
    assert needs(s, ctx) == Look((2, 3), floor=True)
    # 0.25 m forward since the mark (>= TRAIL_MOVE 0.1 m), no turn: kept
    s = _look(s, ctx, (0.25, 0.0, 0.0))
    assert [v.pose for v in s.trail] == [(0.25, 0.0, 0.0)]
    # turned in place by 1 rad (> TRAIL_TURN, 30 deg), then 0.05 m on, then backward: not
    for odo in ((0.25, 0.0, 1.0), (0.25 + 0.05 * math.cos(1.0), 0.05 * math.sin(1.0), 1.0),
                (0.0, 0.0, 1.0)):
        s = _look(s, ctx, odo)
        assert len(s.trail) == 1 and s.trail_mark == odo
    assert pytest.approx(0.1) == trail.TRAIL_MOVE and pytest.approx(math.pi / 6) == trail.TRAIL_TURN
    # with detours off, or no clearance asked, never a floor look
    r = ctx.params.recovery
    for off in (replace(r, detour=False), replace(r, detour_clearance=0.0)):
        assert needs(_following(), _ctx(recovery=off)) == Look((2, 3))


def test_views_farther_than_trail_distance_are_dropped_and_a_global_localization_forgets():
    ctx = _ctx()
    s = _following()
    for x in (0.0, 0.3, 1.0, 2.5, 3.4):
        s = _look(s, ctx, (x, 0.0, 0.0))
    # at 3.4 m the view at 0.3 (3.1 m away) goes, 1.0 (2.4 m) stays; the one at 0 only marked
    assert [v.pose[0] for v in s.trail] == [1.0, 2.5, 3.4]
    assert pytest.approx(3.0) == trail.TRAIL_DISTANCE
    # without odometry nothing is added
    s2, _ = step(replace(s, trail_t=-math.inf), Observation({2: _view(), 3: _view()},
                                                            floor=_floor()), ctx)  # fmt: skip
    assert len(s2.trail) == 3
    # a step into global localization (the robot may have been carried off) empties it
    lost = trail.remember(s, replace(s, phase=Phase.LOCALIZE), _obs())
    assert lost.trail == () and lost.trail_mark is None
    # a re-localization near the last target keeps it
    near = trail.remember(s, replace(s, phase=Phase.RELOCALIZE), _obs())
    assert len(near.trail) == 3


# --------------------------------------------------------------------------- in the pause


def _paused_with(way: tuple[Seen, ...], seen: FreeFloor):
    """The pause of tests/test_steps_recovery.py (a static obstacle met 0.3 rad left: the
    right side first) decided with ``way`` and the robot at odometry (0, 0, 0)."""
    ctx = _ctx()
    s = replace(_bumped_ahead(bearing=0.3, change=0.0), pause_floor=seen, trail=way)
    s, _ = step(s, Observation(odometry=(0.0, 0.0, 0.0)), ctx)
    return s


def test_a_wall_beside_the_robot_seen_on_the_way_sends_the_detour_round_the_other_side():
    # now: the obstacle fills the bottom row 35 deg either side of ahead, free beyond (the
    # pause's own view says both sides have room, tests/test_steps_detour_room.py)
    now = _floor((-35.0, 35.0))
    assert _paused_with((), now).detour_plan.side == -1.0
    # seen 1.5 m back: the floor ended 0.55 m right of the robot's line (a jamb), in the
    # sectors from -57.5 to -12.5 deg of that view (1.5 m behind; 2.54 m out at -12.5 deg).
    # The right leg (turn 70 deg, 0.54 m, every 0.1 m) comes within
    # 0.25 m of it; the left leg does not
    d = np.full(len(BEARINGS), 3.0)
    b = np.degrees(BEARINGS)
    band = (b >= -60.0) & (b <= -10.0)
    d[band] = 0.55 / np.abs(np.sin(np.radians(b[band])))  # the line y = -0.55 of that view
    d = np.minimum(d, 3.0)
    way = (Seen((-1.5, 0.0, 0.0), FreeFloor(BEARINGS, d, 0.87, 3.0)),)
    s = _paused_with(way, now)
    assert s.phase is Phase.DETOUR and s.detour_plan.side == 1.0


def test_with_no_room_at_the_detour_angle_a_narrower_one_is_tried():
    # the bottom row sees nothing in the sectors centred 72.5-127.5 deg either side (walls
    # beside a door), free elsewhere. The leg aside is 0.543 m (detour_side for a bump at
    # 0.3 rad): at 70 deg its end's disc needs the -72.5 deg ray free to 0.79 m > 0.7
    # (BLIND): no room either side. At 45 deg the leg is 0.543 sin 70 / sin 45 = 0.72 m; its
    # end's disc spans -65.3 to -24.7 deg and crosses no ray without floor: room on the
    # right, the side away from the bump
    now = _floor((70.0, 130.0), (-130.0, -70.0))
    s = _paused_with((), now)
    assert s.phase is Phase.DETOUR and s.detour_plan.side == -1.0
    v, omega, n = s.detour_plan.legs[0]
    assert v == 0.0 and omega < 0 and n * omega * 0.2 == pytest.approx(-bumps.NARROW_ANGLE,
                                                                       abs=0.09)  # fmt: skip
    assert s.detour_plan.legs[1][2] * 0.15 * 0.2 == pytest.approx(0.72, abs=0.03)
    assert math.isclose(bumps.NARROW_ANGLE, math.radians(45.0))
    # walls from 50 deg on leave no room at 45 deg either: re-planned at once
    s = _paused_with((), _floor((50.0, 130.0), (-130.0, -50.0)))
    assert s.phase is Phase.RELOCALIZE and (1, 2) in s.held


def test_the_second_detour_after_a_narrow_first_drives_on_to_where_that_one_ended():
    ctx = _ctx()
    narrow = bumps.first_side(-1.0, 0.543, ctx, bumps.NARROW_ANGLE)
    # the narrow first: turn 5 cycles x 0.16 rad = 0.8 rad, 24 cycles x 0.03 m = 0.72 m aside
    # (0.543 sin 70 / sin 45), turn back, pass 33 x 0.03 = 0.99 m: its pass ends
    # 0.72 cos 0.8 + 0.99 = 1.49 m ahead. The other side from the start pose goes 0.6 m at 70
    # deg (0.205 m ahead), then on to 1.49 m: 1.29 m, 43 cycles; after a first at 70 deg it
    # drives on to 0.6 cos 70 + 1.0 = 1.205 m: 1.0 m, 33 cycles, as before
    assert [leg[2] for leg in narrow.legs[:4]] == [5, 24, 5, 33]
    assert bumps.other_side((0.0, 0.0, 0.0), 1.0, ctx, narrow).legs[3][2] == 43
    wide = bumps.first_side(-1.0, 0.543, ctx)
    assert bumps.other_side((0.0, 0.0, 0.0), 1.0, ctx, wide).legs[3][2] == 33
    assert bumps.other_side((0.0, 0.0, 0.0), 1.0, ctx).legs[3][2] == 33
    # and at detour_angle the first plan is the one of before (the leg aside as given)
    assert wide.legs[1][2] == round(0.543 / 0.03)


def test_a_disc_beyond_what_the_view_looked_at_is_not_free():
    # free out to far (3.0 m) all round: a disc whose far side lies beyond 3 m is not seen
    # free (2.8 + 0.25 > 3.0), one within it is
    occ, fr = seen_discs(_floor(), np.array([[2.8, 0.0], [2.7, 0.0]]), 0.25)
    assert not occ.any() and list(fr) == [False, True]


def test_a_floor_look_without_odometry_still_counts_for_the_period():
    ctx = _ctx()
    s, _ = step(_following(), Observation({2: _view(), 3: _view()}, floor=_floor()), ctx)
    assert s.trail == () and s.trail_t == 0.0 and needs(s, ctx) == Look((2, 3))


def test_a_kidnapping_noticed_by_odometry_empties_the_trail(monkeypatch):
    ctx = _ctx()
    s = _following()
    for x in (0.0, 0.3, 0.6):
        s = _look(s, ctx, (x, 0.0, 0.0))
    assert len(s.trail) == 2
    # a step that passes node 2, and the odometry doubts that pass (anchor.pass_doubt): the
    # robot was carried off. The failure goes to global localization, and the trail with it
    from topo_nav.nav import anchor, steps

    monkeypatch.setitem(steps._STEPS, Phase.FOLLOW,
                        lambda st, obs, c: (replace(st, visited=(*st.visited, 2), k=2), None))
    monkeypatch.setattr(anchor, "pass_doubt",
                        lambda after, node, obs, c: replace(after, reason="carried off"))
    after, _ = step(s, _obs((2, _view()), (3, _view())), ctx)
    assert after.phase is Phase.LOCALIZE and after.trail == () and after.trail_mark is None
