"""The goal phases of the navigator's state machine: docking, the final alignment and the
arrival check.

Pure step functions over :class:`~topo_nav.nav.phases.NavState` values, as in
:mod:`topo_nav.nav.steps`, which dispatches to them. Docking closes the last centimetres by
the bearing-parallax offset from the goal keyframe; the alignment turns to the goal's
heading by the compass; the check asks whether a node farther from the goal matches the view
better (then the robot stopped at the wrong place: re-localize near it).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import Any

import networkx as nx
import numpy as np

from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav import carry, sequence, steering
from topo_nav.nav import phases as ph
from topo_nav.nav.keyframe import ViewComparison, toward_keyframe
from topo_nav.nav.phases import NavContext, NavState, Observation, Phase
from topo_nav.nav.stepkit import Step, act, fail

__all__ = [
    "DOCK_PROGRESS", "DOCK_VIEWS", "STALL_ERROR", "STALL_OFFSET", "align", "align_cycles",
    "arrival_rival", "check", "check_nodes", "dock", "dock_limit", "dock_progress", "not_arrived",
]


def check_nodes(s: NavState, ctx: NavContext) -> tuple[int, ...]:
    """The arrival check's candidates: nodes farther than ``check_min_distance`` and at most
    ``check_radius`` from the goal along the map (a loop closure joins two views of one place,
    so it counts no distance); none once ``max_checks`` rivals were found."""
    g = ctx.params.goal
    if s.checks >= g.max_checks:
        return ()
    near = nx.single_source_dijkstra_path_length(
        ctx.graph, ctx.goal, cutoff=g.check_radius,
        weight=sequence.place_cost,
    )  # fmt: skip
    return tuple(n for n, d in near.items() if d > g.check_min_distance)


def align_cycles(ctx: NavContext) -> int:
    """Cycles the final alignment may take: two full turns at the slowest rate, plus 20."""
    p = ctx.params
    return int(4 * math.pi / (p.goal.align_gain * p.goal.heading_tolerance * p.dt)) + 20



#: Docking that has stopped improving ends only below this many times its offset limit
#: (nearer, the offset's noise hides the progress; farther, the goal is not reached yet).
STALL_OFFSET = 2.0
#: ... and only with the scale error below this share of its threshold (the offset below its
#: limit keeps the whole threshold): past a route's end the offset levels off and stalls
#: while the error is still inside the threshold (random:11 0.2 m past E0).
STALL_ERROR = 0.5

#: Docking views whose offsets' median the running mean follows.
DOCK_VIEWS = 5

#: Docking's progress: the offset must fall by at least this [typical feature distances], or
#: by half what creeping one cycle at ``dock_speed`` changes it if that is less.
DOCK_PROGRESS = 1e-3


def dock(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """Close the last few centimetres to the goal. The goal stop fires on the along-route
    criterion, often 0.1-0.3 m off (ahead, behind or beside). The robot's offset from the goal
    keyframe by bearing parallax (keyframe frame, so turning does not disturb its running mean)
    says which way the goal lies; the robot turns toward it, or away when backing is the
    shorter turn, and creeps at ``dock_speed`` until the smoothed offset (a running mean
    toward the median of the last :data:`DOCK_VIEWS` views' offsets) is below
    ``dock_offset`` (times the scene's offset factor), or has stopped improving over
    ``settle_cycles`` cycles of creeping below :data:`STALL_OFFSET` times that, while the
    scale error is below ``goal_near_error`` (times the error factor; a stall asks for
    :data:`STALL_ERROR` of that: 0.2 m past random:11's goal the offset levels off while
    the error is still inside the threshold, bench_dock); or until ``dock_time`` is spent.
    Then align; but out of time with the offset still above :data:`STALL_OFFSET` times its
    limit the goal is not reached: fail, re-localize near it (counted as an arrival
    check, at most ``max_checks`` per run; with those spent, fail the run: random:5 in low
    sun, lost among look-alike views, stopped 2.8 m from its goal at a view of it with 30-45
    inliers and a small scale error, docked three times for 15 s with the offset never near
    its limit, and the third, its checks spent, aligned and reported "reached" 2.46 m off).

    Both measures weigh two views in a row (the larger of the two counts), the offset's
    progress too. 0.4 m from a goal, with 30 inliers, one view's offset swings by 0.1 about
    its mean of 0.06 (random:11, kidnapped beside its goal): one view's swing had pulled the
    running mean below 0.025 and the robot reported "reached" 0.36 m off, its scale error
    still 0.05-0.15 (at an arrival 0.01-0.08). A stall alone ended docking 0.6 m from the
    goal there (offset 0.12, progress hidden in its noise) and 0.58 m short in field:4 under
    low sun (0.057 against 0.009): both "reached", false successes. field:4 kidnapped docked
    for its 15 s from 1.4 m short of the goal and stopped 0.75 m short, "reached".

    The median: under low sun at random:3's goal 4 docking views of 19 fitted clusters of
    wrong matches and put the robot 0.5-1.3 units (1-3 m) the other side of the goal; the
    running mean followed them and backed 0.5 m away from a goal docking had begun 0.14 m
    from ("reached", 0.51 m off). Progress is counted by :func:`dock_progress`, relative to
    the scene."""
    p, f, g = ctx.params, ctx.params.follow, ctx.params.goal
    aligning = replace(s, phase=Phase.ALIGN, count=0, lost=0, turn_left=None)
    limit = dock_limit(ctx)
    e_limit = ctx.scale.near_error(g.goal_near_error)
    last = math.inf if s.dock_mean is None else float(np.hypot(*s.dock_mean))
    if s.count >= round(g.dock_time / p.dt):
        if last > STALL_OFFSET * limit or s.dock_error >= e_limit:
            # out of time still far by the offset or by the scale error: not at the goal yet
            # (an arrival check); with the checks spent, not at the goal at all
            why = (f"not at the goal: docking at node {ctx.goal} ended with the offset "
                   f"{last:.3f} (limit {limit:.3f}) and the scale error {s.dock_error:.3f} "
                   f"(limit {e_limit:.3f})")  # fmt: skip
            if s.checks < g.max_checks:
                return not_arrived(s, obs, ctx, why)
            return replace(s, phase=Phase.FAILED, reason=why, visited=s.visited[:-1]), ph.STOP
        return aligning, None
    cmp = obs.views[ctx.goal]
    if not cmp.usable or not cmp.offset.any():
        # a view too weak to steer by says nothing of where the goal is: hold still through
        # it, ``lost_cycles`` in a row at most (then align, which decides)
        lost = s.lost + 1
        if lost >= ctx.params.recovery.lost_cycles:
            return aligning, None
        return act(s, ctx, "dock", ctx.goal, cmp, 0.0, 0.0, count=s.count + 1, lost=lost,
                   dock_v=0.0)  # fmt: skip
    views = (*s.dock_views[1 - DOCK_VIEWS:], (float(cmp.offset[0]), float(cmp.offset[1])))
    median = np.median(np.array(views), axis=0)
    if s.dock_mean is None:
        mean = median
    else:
        prev = np.array(s.dock_mean)
        mean = prev + f.smoothing * (median - prev)
    size = float(np.hypot(*mean))
    pair = max(size, last)
    error = max(cmp.error, s.dock_error)
    best, since = s.dock_best, s.dock_since
    if s.dock_v != 0.0:  # progress counts while creeping: the turn toward the goal is noise
        if pair < best - dock_progress(ctx):
            best, since = pair, 0
        else:
            since += 1
    stalled = since >= g.settle_cycles and pair < STALL_OFFSET * limit
    if (pair < limit and error < e_limit) or (stalled and error < STALL_ERROR * e_limit):
        return aligning, None
    # toward -mean (keyframe frame) in the robot frame (its heading: the compass)
    ux, uy = toward_keyframe(mean, steering.heading_now(cmp.rotation, s.omega, obs.latency,
                                                           obs.turned))
    angle = math.atan2(uy, ux)
    sign = 1.0
    if abs(angle) > math.pi / 2:  # the goal is behind: back up to it
        angle, sign = float(wrap_angle(angle - math.pi)), -1.0
    omax = p.drive.omega_max
    omega = float(np.clip(f.k_heading * angle, -omax, omax))
    v = sign * g.dock_speed if abs(angle) < math.radians(20.0) else 0.0
    return act(s, ctx, "dock", ctx.goal, cmp, v, omega, count=s.count + 1,
                dock_mean=(float(mean[0]), float(mean[1])), dock_views=views, dock_best=best,
                dock_since=since,
                dock_v=v, dock_error=cmp.error, lost=0)  # fmt: skip


def dock_limit(ctx: NavContext) -> float:
    """The docking offset below which the goal is reached: ``dock_offset`` times the scene's
    offset factor [typical feature distances]."""
    return ctx.params.goal.dock_offset * ctx.scale.offset_factor


def dock_progress(ctx: NavContext) -> float:
    """The fall of the docking offset that counts as progress: :data:`DOCK_PROGRESS`, or half
    of a cycle's creep at ``dock_speed`` by the scene's offset per metre if that is less. In
    a field the skyline's offset changes by 0.06 per metre, 6e-4 a cycle (field:4 kidnapped:
    creeping straight at its goal from 0.75 m, the offset's fall never counted, and the
    stall ended docking 0.30 m short, "reached")."""
    per_m = ctx.scale.offset_per_m
    if per_m is None:
        return DOCK_PROGRESS
    return min(DOCK_PROGRESS, 0.5 * ctx.params.goal.dock_speed * ctx.params.dt * per_m)


def align(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """Turn on the spot until the compass against the goal is within ``heading_tolerance``,
    then check the arrival. Through a view with too few inliers the turn goes on by the turns
    commanded since the last usable view (``turn_left``): the camera sees all round, so a
    view that fails mid-turn (plain3 in low sun: 12 inliers, then 3 after 0.1 rad) says
    nothing of the place, and stopping there left the robot 0.08 m from the goal, 156 deg
    off. Before any usable view the turn is the odometry's, where it knows the goal's heading
    (:func:`topo_nav.nav.carry.heading_off`: docking under low sun at plain:3's goal, 0.06 m
    from it, had lost its views). Once that turn is done a weak view that agrees confirms it
    (:func:`_weakly_aligned`);
    else ``lost_cycles`` unusable views in a row (a person in front of the camera), or no
    alignment in :func:`align_cycles`, fail (not at the goal after all)."""
    g = ctx.params.goal
    goal = ctx.goal
    why = f"heading alignment at node {goal} failed"
    if s.count >= align_cycles(ctx):
        return fail(s, obs, ctx, why)
    cmp = obs.views[goal]
    omax = ctx.params.drive.omega_max
    if not cmp.usable:
        left = None if s.turn_left is None else s.turn_left + s.omega * ctx.params.dt
        if left is None:  # no usable view yet: the goal's heading by odometry, if it is known
            left = carry.heading_off(s, obs, ctx)
        if left is not None and _weakly_aligned(cmp, left, ctx):
            s, cmd = act(s, ctx, "align", goal, cmp, 0.0, 0.0, count=s.count + 1, turn_left=left)
            return replace(s, phase=Phase.CHECK), cmd
        if left is not None and abs(left) >= g.heading_tolerance:
            omega = float(np.clip(-g.align_gain * left, -omax, omax))
            return act(s, ctx, "align", goal, cmp, 0.0, omega, count=s.count + 1,
                       turn_left=left)  # fmt: skip
        lost = s.lost + 1
        if lost >= ctx.params.recovery.lost_cycles:
            return fail(replace(s, lost=lost), obs, ctx, why)
        return act(s, ctx, "align", goal, cmp, 0.0, 0.0, lost=lost, count=s.count + 1,
                   turn_left=left)  # fmt: skip
    n = s.goal_views + 1
    s = replace(s, goal_views=n, goal_level=s.goal_level + (cmp.inliers - s.goal_level) / n)
    rotation = steering.heading_now(cmp.rotation, s.omega, obs.latency, obs.turned)
    if abs(rotation) < g.heading_tolerance:
        s, cmd = act(s, ctx, "align", goal, cmp, 0.0, 0.0, lost=0, count=s.count + 1,
                     turn_left=rotation)  # fmt: skip
        return replace(s, phase=Phase.CHECK), cmd
    omega = float(np.clip(-g.align_gain * rotation, -omax, omax))
    return act(s, ctx, "align", goal, cmp, 0.0, omega, lost=0, count=s.count + 1,
               turn_left=rotation)  # fmt: skip


def _weakly_aligned(cmp: ViewComparison, left: float, ctx: NavContext) -> bool:
    """A view too weak to steer by (at least half ``min_inliers``) still confirms the
    alignment when its compass and the turns commanded since the last usable view
    (``left``) both put the heading within ``heading_tolerance``: two measures that agree
    (plain3 in low sun: 10-11 inliers at the goal, its compass 0.5 deg off)."""
    tol = ctx.params.goal.heading_tolerance
    weak = 2 * cmp.inliers >= ctx.params.compare.min_inliers
    return weak and abs(cmp.rotation) < tol and abs(left) < 2 * tol


def arrival_rival(
    views: Mapping[int, ViewComparison], goal: int, candidates: Iterable[int], margin: float,
    goal_level: float = 0.0,
) -> int | None:
    """The node among ``candidates`` the view is clearly nearer than the goal, or None: usable,
    its scale error times ``margin`` below the goal's (an unusable goal view is infinitely
    far), and more inliers than the goal (the larger of its inliers in ``views`` and
    ``goal_level``); the nearest by error of those."""
    g = views[goal]
    goal_error = g.error if g.usable else math.inf
    goal_inliers = max(float(g.inliers), goal_level)
    rival, best = None, math.inf
    for n in candidates:
        v = views[n]
        if v.usable and v.inliers > goal_inliers and v.error * margin < goal_error \
                and v.error < best:
            rival, best = n, v.error
    return rival


def not_arrived(s: NavState, obs: Observation, ctx: NavContext, why: str, near: bool = True,
                **changes: Any) -> Step:
    """An arrival found false (an arrival check): one check more, the goal no longer
    visited, fail (``near``: re-localize near the last target)."""
    s = replace(s, checks=s.checks + 1, visited=s.visited[:-1], **changes)
    return fail(s, obs, ctx, why, near=near)


def check(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """The arrival check: a node lying more than ``check_min_distance`` from the goal that the
    view is clearly nearer than the goal means the robot stopped at the wrong place: fail,
    re-localize near it.

    Nearer by the scale-error measure, which grows with the distance to a keyframe: the
    rival's error times ``check_margin`` below the goal's (an unusable goal view counts as
    infinitely far), and more inliers than the goal (the larger of this view's and their mean
    while aligning). Inliers alone do not tell: one view's inliers swing 2-3x with a degree of
    turn, and with equalized features some keyframes match from metres away (0.1 m from the
    end of the office route ``1.5,1.5;4.5,1.6;6.5,1.5``: the goal 32 inliers at error 0.01, a
    node 1.9 m back 48 at 0.18; 1.2 m back, where the goal is unusable, the node there 77 at
    0.006)."""
    nodes = check_nodes(s, ctx)
    rival = arrival_rival(obs.views, ctx.goal, nodes, ctx.params.goal.check_margin,
                          s.goal_level) if nodes else None  # fmt: skip
    if rival is None:
        return replace(s, phase=Phase.DONE, reason="reached"), None
    return not_arrived(s, obs, ctx, f"not at the goal: node {rival} matches the view better",
                       last_target=rival)
