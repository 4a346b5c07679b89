"""The bump phases of the navigator's state machine: back off, pause (a person or a static
obstacle?), and the detour round a static one.

Pure step functions over :class:`~topo_nav.nav.phases.NavState` values, as in
:mod:`topo_nav.nav.steps`, which dispatches to them.
"""

from __future__ import annotations

import math
from dataclasses import replace

from topo_nav.errors import DegenerateInputError
from topo_nav.nav import phases as ph
from topo_nav.nav.phases import NavContext, NavState, Observation, Phase
from topo_nav.nav.plan import plan_path
from topo_nav.nav.stepkit import Step, act, budget, fail, path_cost, replan

__all__ = ["DETOUR_TURN", "SIDE_MARGIN", "SIDE_MIN", "back_off", "detour", "detour_side", "pause",
           "pause_cycles"]

def back_off(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """Move ``back_off`` metres away from the bump slowly (backward, unless the bump was
    behind); still touching after that, the other way once; then pause."""
    p = ctx.params
    n = max(1, round(p.recovery.back_off / (ph.BACK_OFF_SPEED * p.dt)))
    if s.count < n:
        return act(s, ctx, "back_off", None, None, s.sign * ph.BACK_OFF_SPEED, 0.0,
                    count=s.count + 1)  # fmt: skip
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
    unless a taught way round is about as short."""
    r = ctx.params.recovery
    if obs.change is not None and s.count > ph.SNAPSHOT_CYCLES[0]:
        s = replace(s, pause_change=max(obs.change, s.pause_change or 0.0))
    if s.count >= pause_cycles(s, ctx):
        edge, change = s.bump_edge, s.pause_change
        s = replace(s, count=0, bump_edge=None, pause_change=None)
        if edge is None or change is None or change >= r.static_change:
            return replan(s, ctx), None
        s = replace(s, held=s.held | {edge}, just_held=edge)
        if not r.detour or edge in s.detoured or not s.path or _round_about(s, edge, ctx):
            return replan(s, ctx), None
        # away from the bump: an obstacle on the left (bearing > 0) is passed on the right
        side = -1.0 if s.bump_at is not None and s.bump_at > 0 else 1.0
        return replace(s, phase=Phase.DETOUR, leg=0, sign=side, detoured=s.detoured | {edge},
                       bump_edge=edge), None  # fmt: skip
    return act(s, ctx, "back_off", None, None, 0.0, 0.0, count=s.count + 1)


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


def detour(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """Round a static obstacle: turn away from it, drive aside, turn back, drive past; then
    home on the same node again (the edge is no longer blocked: the robot is past it). A bump
    on the way ends the detour (the edge stays held)."""
    p, r = ctx.params, ctx.params.recovery
    edge = s.bump_edge
    if obs.collided:
        s = replace(s, bump_edge=edge, bump_at=obs.bump_bearing)
        return fail(s, obs, ctx, f"the detour round the obstacle on edge {edge} bumped")
    turn = max(1, round(r.detour_angle / (DETOUR_TURN * p.dt)))
    side = detour_side(r.detour_side, s.bump_at)
    legs = (turn, max(1, round(side / (r.detour_speed * p.dt))), turn,
            max(1, round(r.detour_pass / (r.detour_speed * p.dt))))  # fmt: skip
    if s.count >= legs[s.leg]:
        if s.leg + 1 < len(legs):
            return replace(s, leg=s.leg + 1, count=0), None
        done = frozenset({edge}) if edge is not None else frozenset()
        s = replace(s, blocked=s.blocked - done, held=s.held - done, bump_edge=None, count=0,
                    leg=0)  # fmt: skip
        return replace(s, phase=Phase.FOLLOW, track=ph.Track(), lost=0, edge_start=s.t,
                       edge_budget=budget(ctx, s.path, s.k), follow_v=0.0), None  # fmt: skip
    v, omega = {0: (0.0, s.sign * DETOUR_TURN), 1: (r.detour_speed, 0.0),
                2: (0.0, -s.sign * DETOUR_TURN), 3: (r.detour_speed, 0.0)}[s.leg]  # fmt: skip
    return act(s, ctx, "detour", None, None, v, omega, count=s.count + 1)
