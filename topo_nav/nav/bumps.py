"""The bump phases of the navigator's state machine: back off, pause (a person or a static
obstacle?), and the detour round a static one.

Pure step functions over :class:`~topo_nav.nav.phases.NavState` values, as in
:mod:`topo_nav.nav.steps`, which dispatches to them.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from topo_nav.errors import DegenerateInputError
from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav import phases as ph
from topo_nav.nav.floor import FreeFloor, room
from topo_nav.nav.phases import DetourPlan, NavContext, NavState, Observation, Phase, Seen
from topo_nav.nav.plan import plan_path
from topo_nav.nav.stepkit import Step, act, budget, chord, fail, path_cost, replan, route_offsets
from topo_nav.nav.trail import seen as trail_seen

__all__ = ["CORNER_REACH", "CORNER_STEP", "DETOUR_TURN", "NARROW_ANGLE", "SIDE_MARGIN",
           "SIDE_MIN", "back_off", "corner_beyond", "detour", "detour_ending",
           "detour_reached", "detour_side", "detour_window", "first_side", "first_sides",
           "other_side", "pause", "pause_cycles", "recheck", "recheck_cycles", "room_points",
           "side_room"]

def back_off(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """Move ``back_off`` metres away from the bump slowly (backward, unless the bump was
    behind); still touching after that, the other way once; then pause."""
    p = ctx.params
    n = max(1, round(p.recovery.back_off / (ph.BACK_OFF_SPEED * p.dt)))
    if s.count < n:
        v = s.sign * ph.BACK_OFF_SPEED
        return act(s, ctx, "back_off", None, None, v, 0.0, count=s.count + 1,
                   detour_pose=_moved(s.detour_pose, v, 0.0, p.dt))  # fmt: skip
    if s.leg == 0 and obs.collided:
        return replace(s, leg=1, sign=-s.sign, count=0), None
    return replace(s, phase=Phase.PAUSE, bumps=s.bumps + 1, count=0), None


def pause_cycles(s: NavState, ctx: NavContext) -> int:
    p = ctx.params
    return round(min(max(s.bumps, 1), 3) * p.recovery.bump_wait / p.dt)


def pause(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """Wait ``bump_wait`` per bump in a row (up to 3): a person walking into the robot or
    standing in the way moves on. Then re-plan; after a bump ahead on an edge, by the
    snapshots 2 s apart early in the pause and the one at its end (the largest change
    between two in a row counts: a person who stood still for the first two seconds, in
    two_rooms_corner with people, had been held as a static obstacle and the run ended
    "blocked"): a static obstacle holds the edge, and one detour round it is tried first,
    unless a taught way round is about as short, or the obstacle stands on a corner of the
    route (:func:`corner_beyond`: the nodes on the corner are passed); after that detour
    bumps, one more round the other side (:func:`other_side`). A side without room in the
    free floor seen in the pause's last cycle (:func:`side_room`), or in the floor seen on the
    way within the camera's blind zone (:mod:`topo_nav.nav.trail`), is not tried: the first
    detour goes round the other side, then either at :data:`NARROW_ANGLE`
    (:func:`first_sides`: random:18's doorway), or, with no room on any, the robot re-plans
    with the edge held (office's blocked corridor: one bump, not three)."""
    r = ctx.params.recovery
    if obs.change is not None and s.count > ph.SNAPSHOT_CYCLES[0]:
        s = replace(s, pause_change=max(obs.change, s.pause_change or 0.0))
    if obs.floor is not None:
        s = replace(s, pause_floor=obs.floor)
    if s.count >= pause_cycles(s, ctx):
        edge, change, pose, seen = s.bump_edge, s.pause_change, s.detour_pose, s.pause_floor
        s = replace(s, count=0, bump_edge=None, pause_change=None, detour_pose=None,
                    pause_floor=None)  # fmt: skip
        if edge is None or change is None or change >= r.static_change:
            return replan(s, ctx), None
        way = (s.trail, obs.odometry)  # the floor seen on the way, and where the robot is
        s = replace(s, held=s.held | {edge}, just_held=edge)
        if not r.detour or not s.path:
            return replan(s, ctx), None
        if edge in s.detoured:
            # the detour round this obstacle bumped (a wall on that side): once, the other side
            if pose is None or edge in s.detoured_twice:
                return replan(s, ctx), None
            legs = other_side(pose, -s.detour_plan.side, ctx, s.detour_plan)
            if not side_room(seen, legs, ctx, *way):
                return replan(s, ctx), None
            return replace(s, phase=Phase.DETOUR, leg=0, detour_plan=legs, bump_edge=edge,
                           detoured_twice=s.detoured_twice | {edge},
                           detour_pose=pose), None  # fmt: skip
        if _round_about(s, edge, ctx):
            return replan(s, ctx), None
        beyond = corner_beyond(s, ctx)
        if beyond is not None:
            return _past_corner(s, edge, beyond, ctx), None
        # away from the bump: an obstacle on the left (bearing > 0) is passed on the right
        side = -1.0 if s.bump_at is not None and s.bump_at > 0 else 1.0
        length = detour_side(r.detour_side, s.bump_at)
        # the free floor says: this side, the other, either at a narrower angle, or none
        for legs in first_sides(side, length, ctx):
            if side_room(seen, legs, ctx, *way):
                return replace(s, phase=Phase.DETOUR, leg=0, detour_plan=legs, bump_edge=edge,
                               detoured=s.detoured | {edge},
                               detour_pose=(0.0, 0.0, 0.0)), None  # fmt: skip
        return replan(s, ctx), None
    return act(s, ctx, "back_off", None, None, 0.0, 0.0, count=s.count + 1)


def recheck_cycles(ctx: NavContext) -> int:
    """Cycles of ``RECHECK``: ``blocked_wait`` (at least 3: a look, a wait, a look)."""
    p = ctx.params
    return max(3, round(p.recovery.blocked_wait / p.dt))


def recheck(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """No route left round a held edge: stand still and look all round in the first cycle
    after stopping and in the last (``steps.needs``); if more than ``static_change`` of the
    view changed between the two, what held the edge may have been a person who stood still
    through the pause (two_rooms_corner with people: held, no room either side, "blocked"
    with the person about to walk on): let every held edge go and re-plan. Else "blocked"
    (the reason :func:`~topo_nav.nav.stepkit.planned` gave)."""
    n = recheck_cycles(ctx)
    if s.count >= n - 1 and obs.change is not None:
        if obs.change >= ctx.params.recovery.static_change:
            s = replace(s, held=frozenset(), blocked=s.blocked - s.held, count=0,
                        reason=f"{s.reason}; something moved: the held edges let go")  # fmt: skip
            return replan(s, ctx), None
        return replace(s, phase=Phase.FAILED, count=0), ph.STOP
    if s.count >= n:  # no look came (a robot without a camera frame): as before
        return replace(s, phase=Phase.FAILED, count=0), ph.STOP
    return act(s, ctx, "recheck", None, None, 0.0, 0.0, count=s.count + 1)


def _round_about(s: NavState, edge: tuple[int, int], ctx: NavContext) -> bool:
    """Whether a taught way round the held ``edge`` costs at most ``detour_max_extra`` more
    than the planned path from the edge's first node: then re-plan (a taught route is sure,
    a detour blind) rather than detour."""
    start = edge[0]
    if start not in s.path:
        return False
    rest = s.path[s.path.index(start):]
    try:
        other = plan_path(ctx.graph, start, ctx.goal, blocked=s.blocked | s.held)
    except DegenerateInputError:
        return False
    return path_cost(ctx, other) <= path_cost(ctx, rest) + ctx.params.recovery.detour_max_extra


#: An obstacle met this near [m] a node where the route turns stands on the corner: the nodes
#: this near the corner node are taken as passed.
CORNER_REACH = 0.6
#: The route's first step out of a corner node is its first node this far from it [m].
CORNER_STEP = 0.1


def corner_beyond(s: NavState, ctx: NavContext) -> int | None:
    """The path index to home on past a corner a static obstacle stands on, or None.

    A detour comes back to the line it started on past the obstacle: it takes the route to go
    on straight. Where the robot met the obstacle within :data:`CORNER_REACH` of the node it
    homed on, ``path[k]`` (by dead reckoning from the pass of ``path[k - 1]``: the edge's
    straight length and the lag, less the distance driven), and the route turns there by
    more than ``corner_angle`` (from the edge in to the first step out, the two views of a
    loop closure one place), the obstacle stands on the corner and the robot is as near the
    node as it lets it be: the nodes within the reach of ``path[k]`` are passed, and the
    robot homes on the first beyond from where it backed off (the goal, if that is within).
    Positions are the nodes' taught odometry (:func:`~topo_nav.nav.stepkit.route_offsets`).

    random:5's obstacle stands 0.18 m from the corner node of its spur, where the path to E0
    turns 90 deg over a loop closure, in a door; the detour came back to the line in through
    the door, into the room beyond, and the run ended "blocked" after 6 bumps. random:11's
    stands beside its corner of 130 deg: met at the corner node, the detour's sides met a
    pillar and the obstacle again (3 bumps)."""
    path, k, track = s.path, s.k, s.track
    span = chord(ctx, path, k)
    if span is None or not track.from_pass or k + 1 >= len(path):
        return None
    if track.lag + span - track.driven > CORNER_REACH:
        return None
    offsets = route_offsets(ctx, path, k - 1)
    if offsets is None:
        return None
    (x0, y0), (xk, yk) = offsets[0], offsets[1]
    heading_in = math.atan2(yk - y0, xk - x0)
    out, beyond = None, len(path) - 1
    for j, (x, y) in enumerate(offsets[2:], start=k + 1):
        d = math.hypot(x - xk, y - yk)
        if out is None and d >= CORNER_STEP:
            out = math.atan2(y - yk, x - xk)
        if d >= CORNER_REACH:
            beyond = j
            break
    if out is None or abs(wrap_angle(out - heading_in)) <= ctx.params.follow.corner_angle:
        return None
    return beyond


def _past_corner(s: NavState, edge: tuple[int, int], beyond: int, ctx: NavContext) -> NavState:
    """Home on ``path[beyond]`` from here, the nodes before it passed (:func:`corner_beyond`);
    the edge is no longer held (the robot goes round it), and counts as detoured."""
    done = frozenset({edge})
    s = replace(s, blocked=s.blocked - done, held=s.held - done, detoured=s.detoured | done,
                visited=(*s.visited, *s.path[s.k : beyond]), k=beyond, bump_edge=None,
                detour_pose=None)  # fmt: skip
    return replace(s, phase=Phase.FOLLOW, track=ph.Track(), lost=0, edge_start=s.t,
                   edge_budget=budget(ctx, s.path, beyond), follow_v=0.0)


#: Turn rate of a detour's turns [rad/s].
DETOUR_TURN = 0.8


#: The detour's sideways leg is at least this fraction of ``detour_side`` ...
SIDE_MIN = 0.35
#: ... and this fraction more than the obstacle's offset from the heading line asks.
SIDE_MARGIN = 0.2


def detour_side(full: float, bearing: float | None) -> float:
    """The detour's sideways leg [m]: ``full`` for an obstacle met dead ahead, shorter the
    more it was met from the side, since the robot is that much beside it already.

    A bump at bearing ``b`` puts the obstacle's centre ``(R + r) |sin b|`` beside the robot's
    heading line (robot radius R, obstacle radius r; backing off straight keeps it); passing
    it needs ``R + r`` and a margin. So the leg is ``full * (1 - |sin b| + SIDE_MARGIN)``,
    at least ``SIDE_MIN * full``, at most ``full``. random3 met an obstacle 50 deg to its
    right beside a wall and the full 0.6 m leg (0.56 m sideways) took it into the wall."""
    if bearing is None:
        return full
    return full * min(1.0, max(SIDE_MIN, 1.0 - abs(math.sin(bearing)) + SIDE_MARGIN))


def first_side(side: float, length: float, ctx: NavContext,
               angle: float | None = None) -> DetourPlan:  # fmt: skip
    """The detour from where the robot backed off the bump: turn ``angle`` (default
    ``detour_angle``) to ``side`` (+1 left), drive aside as far as ``length`` along
    ``detour_angle`` would take it sideways, turn back, drive ``detour_pass``, and come back
    to the line it started on (:func:`_rejoin`)."""
    r, dt = ctx.params.recovery, ctx.params.dt
    a = r.detour_angle if angle is None else angle
    aside = length if angle is None else length * math.sin(r.detour_angle) / math.sin(a)
    turn = _turn(side * a, dt)
    back = _turn(-side * a, dt)
    return DetourPlan(side, (turn, _drive(aside, r.detour_speed, dt), back,
                             _drive(r.detour_pass, r.detour_speed, dt),
                             *_rejoin(side, aside, ctx, a)))  # fmt: skip


#: The narrower angle of a first detour where neither side has room at ``detour_angle`` [rad].
NARROW_ANGLE = math.radians(45.0)


def first_sides(side: float, length: float, ctx: NavContext) -> tuple[DetourPlan, ...]:
    """The first detours the pause asks the free floor about, in order: to ``side`` and to
    the other at ``detour_angle``, then both at :data:`NARROW_ANGLE` (when narrower)."""
    a = ctx.params.recovery.detour_angle
    angles = (a, NARROW_ANGLE) if a - 1e-9 > NARROW_ANGLE else (a,)
    return tuple(first_side(sd, length, ctx, angle) for angle in angles for sd in (side, -side))


#: The legs of a detour whose room the free floor is asked about: the turn, the leg aside,
#: the turn back ...
ROOM_LEGS = 3
#: ... and this much of the pass beyond [m]: farther on it runs behind the obstacle.
ROOM_PASS = 0.0
#: Spacing of the points of those legs checked for room [m].
ROOM_STEP = 0.1


def room_points(plan: DetourPlan, dt: float) -> list[tuple[float, float]]:
    """The points of ``plan`` (robot frame at its start, x ahead, y left [m]) whose room the
    free floor is asked about: along its first :data:`ROOM_LEGS` legs and :data:`ROOM_PASS`
    of the next, one every :data:`ROOM_STEP` driven, and the last."""
    pose, points, run, legs = (0.0, 0.0, 0.0), [], 0.0, plan.legs
    for j, (v, omega, n) in enumerate(legs[: ROOM_LEGS + 1]):
        for _ in range(n if j < ROOM_LEGS else round(ROOM_PASS / max(abs(v) * dt, 1e-9))):
            pose = _moved(pose, v, omega, dt)
            run += abs(v) * dt
            if run >= ROOM_STEP:
                points.append(pose[:2])
                run = 0.0
    points.append(pose[:2])
    return points


def side_room(seen: FreeFloor | None, plan: DetourPlan, ctx: NavContext,
              trail: tuple[Seen, ...] = (), odometry: tuple[float, float, float] | None = None,
              ) -> bool:  # fmt: skip
    """Whether the free floor ``seen`` leaves ``detour_clearance`` round the points of
    ``plan`` (:func:`room_points`, driven from the robot's pose in the pause); True without a
    view of the floor or with no clearance asked (a blind detour).

    With the floor seen on the way (``trail``, the robot at ``odometry``): no point within
    the camera's blind zone (nearer than ``seen.near``, where ``seen`` cannot tell) may have
    been seen with something in its disc, unless another view saw that disc free
    (:func:`~topo_nav.nav.trail.seen`)."""
    clearance = ctx.params.recovery.detour_clearance
    if seen is None or clearance <= 0.0:
        return True
    pts = np.asarray(room_points(plan, ctx.params.dt), dtype=np.float64)
    if not room(seen, pts, clearance):
        return False
    if not trail or odometry is None:
        return True
    blind = np.hypot(pts[:, 0], pts[:, 1]) < seen.near
    occupied, free = trail_seen(trail, odometry, pts[blind], clearance)
    return not np.any(occupied & ~free)


def _rejoin(side: float, length: float, ctx: NavContext,
            angle: float | None = None) -> tuple[tuple[float, float, int], ...]:  # fmt: skip
    """The legs back to the start line from ``length`` along ``angle`` (default
    ``detour_angle``) to ``side`` of it: turn ``angle`` back toward it, drive ``length``, turn
    to the start heading. Homing on the node from beside the line cut the corner: plain:3's
    obstacle stands in a corridor between two doors 1.2 m wide; the detour passed it 0.65 m
    east of the route, then homed straight at the node beyond the south door and met the
    door's jamb, and the other side's detour the wall: "blocked", 4 bumps."""
    r, dt = ctx.params.recovery, ctx.params.dt
    a = r.detour_angle if angle is None else angle
    return (_turn(-side * a, dt), _drive(length, r.detour_speed, dt),
            _turn(side * a, dt))  # fmt: skip


def other_side(pose: tuple[float, float, float], side: float, ctx: NavContext,
               first: DetourPlan | None = None) -> DetourPlan:  # fmt: skip
    """The second detour, to ``side``, from ``pose`` (where the first one's bump and the
    back-off left the robot, by the commands since the first began, in the frame the robot
    had there: x ahead, y left): turn to ``detour_angle`` on ``side``, drive until as far
    beside the start line as the first would have gone (``detour_side``) on this side, turn
    back to the start heading, drive on to where a full first detour would have ended (or
    ``first``, the one driven, if that goes farther: one at :data:`NARROW_ANGLE`), and come
    back to the start line (:func:`_rejoin`).

    plain:4's obstacle, met head-on in a corridor 1.2 m wide, was detoured to the north, where
    0.3 m was left to the wall; 0.75 m were free to the south. The run ended "blocked"."""
    r, dt = ctx.params.recovery, ctx.params.dt
    x, y, h = pose
    a = r.detour_angle
    aside = side * r.detour_side * math.sin(a) - y  # still to go sideways (sign: side)
    length = max(0.0, aside * side) / math.sin(a)
    end = r.detour_side * math.cos(a) + r.detour_pass  # the first plan's end, ahead
    if first is not None:  # the pass's end of the plan driven, by its commands
        pose_end = (0.0, 0.0, 0.0)
        for v, omega, n in first.legs[: ROOM_LEGS + 1]:
            for _ in range(n):
                pose_end = _moved(pose_end, v, omega, dt)
        end = max(end, pose_end[0])
    ahead = x + length * math.cos(a)
    turn = _turn(float(wrap_angle(side * a - h)), dt)
    back = _turn(-side * a, dt)
    return DetourPlan(side, (turn, _drive(length, r.detour_speed, dt), back,
                             _drive(max(end - ahead, 0.5 * r.detour_pass), r.detour_speed, dt),
                             *_rejoin(side, r.detour_side, ctx)))  # fmt: skip


#: How far short of where dead reckoning puts it a detour's end is taken to be [m]: where on
#: its edge the robot met the obstacle is known no better (passes come early or late).
DETOUR_MARGIN = 0.3


def detour_reached(s: NavState, ctx: NavContext) -> int:
    """The index in the path of the last node a finished detour took the robot past, by dead
    reckoning less :data:`DETOUR_MARGIN`; ``s.k`` (the node homed on before) if none, or
    without the nodes' taught positions. The views of the nodes round it decide which the
    robot homes on next (:func:`detour_window`); this one if none is usable.

    The robot is taken to have been ``track.driven`` less ``back_off`` past ``path[k - 1]``
    when the detour began (0 unless homing on ``path[k]`` began at that node's pass), and
    the detour's commands (``detour_pose``) to have taken it as far again along the route;
    the nodes' spacing (:func:`~topo_nav.nav.stepkit.chord`) says which node lies there.
    A detour drives about 1.4 m ahead: plain:4's nodes, 0.3-0.4 m apart in its corridor,
    were four behind it, homing on the first of them left it 1.3-1.5 m ahead of every node
    it homed on after, and it turned for a door 1.2 m too late, into the wall. The margin:
    random:3 had passed the node before its obstacle 0.5 m early; the node nearest by dead
    reckoning was 0.7 m ahead of it, too far for its view (9 inliers), and it ended "not
    localized"."""
    path, k = s.path, s.k
    if not path or s.detour_pose is None:
        return k
    track = s.track
    along = s.detour_pose[0]
    if track.from_pass:
        along += max(0.0, track.driven - ctx.params.recovery.back_off)
    best, run = k, 0.0
    for j in range(k, len(path)):
        span = chord(ctx, path, j)
        if span is None:
            break
        run += span
        if run > along - DETOUR_MARGIN:
            break
        best = j
    return best


def detour_ending(s: NavState) -> bool:
    """Whether the next step of a detour finishes it (the last leg's cycles are done)."""
    legs = s.detour_plan.legs
    return bool(legs) and s.leg == len(legs) - 1 and s.count >= legs[-1][2]


def detour_window(s: NavState, ctx: NavContext, reached: int | None = None) -> tuple[int, ...]:
    """The path nodes a finished detour may have left the robot at: from the node homed on
    before to two past the one dead reckoning gives (``reached``, by default
    :func:`detour_reached`)."""
    end = detour_reached(s, ctx) if reached is None else reached
    return s.path[s.k : end + 3]


def _best_seen(s: NavState, obs: Observation, ctx: NavContext) -> int:
    """The path index to home on after a detour: the node of :func:`detour_window` whose
    view has the most inliers (usable), else the one dead reckoning gives. Dead reckoning
    from the pass before is off by as much as passes come early or late (0.5 m either way:
    random:3 early, the office late), a node or two where they lie 0.3-0.5 m apart."""
    best, most = detour_reached(s, ctx), -1
    for j, node in enumerate(detour_window(s, ctx, best), start=s.k):
        view = obs.views.get(node)
        if view is not None and view.usable and view.inliers > most:
            best, most = j, view.inliers
    return best


def _turn(angle: float, dt: float) -> tuple[float, float, int]:
    return 0.0, math.copysign(DETOUR_TURN, angle), max(1, round(abs(angle) / (DETOUR_TURN * dt)))


def _drive(length: float, speed: float, dt: float) -> tuple[float, float, int]:
    return speed, 0.0, max(1, round(length / (speed * dt)))


def _moved(pose: tuple[float, float, float] | None, v: float, omega: float,
           dt: float) -> tuple[float, float, float] | None:
    """``pose`` after one command (None stays None)."""
    if pose is None:
        return None
    x, y, h = pose
    return x + v * dt * math.cos(h), y + v * dt * math.sin(h), h + omega * dt


def detour(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """Round a static obstacle by the legs of ``s.detour_plan`` (:func:`first_side`, or
    :func:`other_side` after that one bumped); then home on the same node again (the edge is
    no longer blocked: the robot is past it). A bump on the way ends the detour (the edge
    stays held; the pose the commands put the robot at is kept for the other side)."""
    edge = s.bump_edge
    if obs.collided:
        s = replace(s, bump_edge=edge, bump_at=obs.bump_bearing)
        return fail(s, obs, ctx, f"the detour round the obstacle on edge {edge} bumped")
    legs = s.detour_plan.legs
    if s.count >= legs[s.leg][2]:
        if s.leg + 1 < len(legs):
            return replace(s, leg=s.leg + 1, count=0), None
        done = frozenset({edge}) if edge is not None else frozenset()
        k = _best_seen(s, obs, ctx)
        s = replace(s, blocked=s.blocked - done, held=s.held - done, bump_edge=None, count=0,
                    leg=0, detour_pose=None, k=k)  # fmt: skip
        return replace(s, phase=Phase.FOLLOW, track=ph.Track(), lost=0, edge_start=s.t,
                       edge_budget=budget(ctx, s.path, k), follow_v=0.0), None  # fmt: skip
    v, omega, _ = legs[s.leg]
    return act(s, ctx, "detour", None, None, v, omega, count=s.count + 1,
               detour_pose=_moved(s.detour_pose, v, omega, ctx.params.dt))
