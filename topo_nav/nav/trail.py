"""The floor seen on the way: the free floor of the panoramas of the last few metres, kept by
wheel odometry, so that a detour after a bump knows what stands in the camera's blind zone.

The camera sees the floor from ``near`` out (0.87 m with the default one: its bottom row looks
30 deg down from 0.5 m). In the pause after a bump, :func:`~topo_nav.nav.floor.free_floor`
tells which detour side has room beyond that, and a sector that sees no floor at its bottom row
is taken free out to :data:`~topo_nav.nav.floor.BLIND` (0.7 m): what stands nearer is unseen.
In random:18 the robot met an obstacle just past a door and backed off into the door; the
detour's first leg turned 70 deg and its side met the door's jamb 0.24 m from the leg, and the
run ended "blocked" after 2 bumps. The jamb had been in view, 0.9-2.5 m ahead, for the 8 s
before.

So while following, once every :data:`TRAIL_PERIOD` of robot time, the navigator also looks
at the floor (:func:`wants`). The view joins the trail with the odometry pose it was taken
at once the robot drove forward since the last look (:func:`drove`), and views farther than
:data:`TRAIL_DISTANCE` go (:func:`remember`). In the pause, :func:`seen` says for the
detour's points what the trail's views saw of the disc round each (``floor.seen_discs``): a
point within ``near`` that one view saw something stand in and none saw free takes the side's
room (``bumps.side_room``).

A robot without odometry keeps no trail. A global localization starts a new one: a kidnapping
moves the robot without the wheels, and the trail then lies where the robot is not.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav.floor import seen_discs
from topo_nav.nav.phases import NavContext, NavState, Observation, Phase, Seen

__all__ = ["TRAIL_DISTANCE", "TRAIL_MOVE", "TRAIL_PERIOD", "TRAIL_TURN", "drove", "remember",
           "seen", "to_frame", "wants"]

#: One floor look per this much robot time while following [s] (0.25 m at cruise speed).
TRAIL_PERIOD = 1.0
#: A floor look joins the trail when the robot drove at least this far forward since the last
#: one [m] ...
TRAIL_MOVE = 0.1
#: ... turning at most this much [rad].
TRAIL_TURN = math.radians(30.0)
#: Views taken farther than this (odometry, straight line) from where a new one is taken are
#: dropped [m]: the back-off and a detour (0.3 + 0.6 + 1.0 m) stay within it.
TRAIL_DISTANCE = 3.0


def to_frame(pts: NDArray, pose: tuple[float, float, float], inverse: bool) -> NDArray:
    """(m, 2) points of the robot frame at ``pose`` in the odometry frame, or with
    ``inverse`` the odometry frame's in the robot frame at ``pose`` (x ahead, y left [m])."""
    x, y, h = (float(v) for v in pose)
    c, s = math.cos(h), math.sin(h)
    if inverse:  # odometry frame -> robot frame at pose
        dx, dy = pts[:, 0] - x, pts[:, 1] - y
        return np.c_[c * dx + s * dy, -s * dx + c * dy]
    return np.c_[x + c * pts[:, 0] - s * pts[:, 1], y + s * pts[:, 0] + c * pts[:, 1]]


def wants(s: NavState, ctx: NavContext) -> bool:
    """Whether this cycle's look while following should see the floor too: a detour would
    ask the trail (``detour`` on, ``detour_clearance`` > 0), and :data:`TRAIL_PERIOD` has
    passed since the last trail view."""
    r = ctx.params.recovery
    return r.detour and r.detour_clearance > 0 and s.t - s.trail_t >= TRAIL_PERIOD - 1e-9


def remember(before: NavState, after: NavState, obs: Observation) -> NavState:
    """The trail after one step from ``before`` to ``after``: a floor seen while following
    is added and views beyond :data:`TRAIL_DISTANCE` are dropped; a step into global
    localization (the robot may be elsewhere: a kidnapping) starts an empty trail."""
    if after.phase is Phase.LOCALIZE and before.phase is not Phase.LOCALIZE:
        return replace(after, trail=(), trail_mark=None)
    if before.phase is not Phase.FOLLOW or obs.floor is None:
        return after
    if obs.odometry is None:  # a floor look, but nowhere to keep it
        return replace(after, trail_t=before.t)
    pose = (float(obs.odometry[0]), float(obs.odometry[1]), float(obs.odometry[2]))
    after = replace(after, trail_t=before.t, trail_mark=pose)
    if not drove(before.trail_mark, pose):
        return after
    kept = tuple(v for v in after.trail
                 if math.hypot(v.pose[0] - pose[0], v.pose[1] - pose[1]) <= TRAIL_DISTANCE)
    return replace(after, trail=(*kept, Seen(pose, obs.floor)))


def drove(mark: tuple[float, float, float] | None, pose: tuple[float, float, float]) -> bool:
    """Whether the robot drove forward from ``mark`` (the last floor look) to ``pose``, at
    least :data:`TRAIL_MOVE`, turning at most :data:`TRAIL_TURN`: then the floor behind it,
    which :func:`~topo_nav.nav.floor.free_floor` learns the floor from, is the floor it drove
    over. random:12's first look, at its start after a turn in place, learned the floor from
    what stood behind the start, and took the floor beside where it met its obstacle later
    for an obstacle."""
    if mark is None:
        return False
    dx, dy = pose[0] - mark[0], pose[1] - mark[1]
    ahead = dx * math.cos(pose[2]) + dy * math.sin(pose[2])
    return ahead >= TRAIL_MOVE and abs(float(wrap_angle(pose[2] - mark[2]))) <= TRAIL_TURN


def seen(trail: tuple[Seen, ...], odometry: tuple[float, float, float] | None,
         points: NDArray, clearance: float) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """``(occupied, free)``, (m,) each, for the points (m, 2) [robot frame at ``odometry``]:
    whether one of the trail's views saw something stand in the disc of radius ``clearance``
    round the point, and whether one saw it free (:func:`~topo_nav.nav.floor.seen_discs` in
    that view's frame: only views that had the whole disc beyond their blind zone tell).
    All False without odometry or a trail.

    random:18's door: from 0.4 m north of it the bottom row sees the floor beyond, 0.87 m
    away, and the jamb beside the robot, nearer, not at all; the views 1.2-2.5 m back saw the
    jamb's wall end the floor within the disc of the detour leg that met it."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    occupied = np.zeros(len(pts), dtype=bool)
    free = np.zeros(len(pts), dtype=bool)
    if odometry is None or not trail or len(pts) == 0:
        return occupied, free
    world = to_frame(pts, odometry, inverse=False)
    for v in trail:
        o, f = seen_discs(v.floor, to_frame(world, v.pose, inverse=True), clearance)
        occupied |= o
        free |= f
    return occupied, free
