"""The navigator's pure step functions: ``(state, observation, context) -> (state, command)``.

:func:`needs` says what the state wants to see next (a :class:`~topo_nav.nav.phases.Look`, or
None: nothing, only the bumper); :func:`step` dispatches to the phase's step function. They
touch no robot, no image and no map file: the graph, the goal and the parameters come in the
:class:`~topo_nav.nav.phases.NavContext`, the views as
:class:`~topo_nav.nav.keyframe.ViewComparison` values, so every transition can be driven by a
test with made-up views. The phases and transitions are listed in :mod:`topo_nav.nav.phases`.

Steps that end a timed phase check at their start (``count >= n``) and return no command; the
loop then takes the next step without looking, so the sequence of looks and commands is the
one of a plain loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import networkx as nx
import numpy as np

from topo_nav.homing.drive import turn_and_drive
from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav import anchor, arrival, bumps, carry, retrace, sequence, steering, trail
from topo_nav.nav import phases as ph
from topo_nav.nav.arrival import (
    align_cycles,
    check_nodes,
    not_arrived,
)
from topo_nav.nav.keyframe import ViewComparison
from topo_nav.nav.phases import Look, NavContext, NavState, Observation, Phase
from topo_nav.nav.stepkit import (
    Step,
    act,
    at_goal,
    backward,
    budget,
    carried_lag,
    carried_off,
    compass_agrees,
    fail,
    lag_wait,
    left,
    min_along,
    min_driven,
    out_of_time,
    planned,
)

__all__ = [
    "backward",
    "fail",
    "needs",
    "relocalize_nodes",
    "step",
]



# --------------------------------------------------------------------------- what to look at


def needs(s: NavState, ctx: NavContext) -> Look | None:
    """What the next :func:`step` of ``s`` needs to see (None: no view, only the bumper)."""
    p = ctx.params
    if s.phase is Phase.LOCALIZE:
        return None if _localize_over(s, ctx) else Look(localize=True)
    if s.phase is Phase.RELOCALIZE:
        return Look(relocalize_nodes(s, ctx), localize=True)
    if s.phase is Phase.FOLLOW:
        if out_of_time(s, ctx):
            return None
        return Look(s.path[s.k : s.k + 2], floor=trail.wants(s, ctx))
    if s.phase is Phase.DOCK:
        return None if s.count >= round(p.goal.dock_time / p.dt) else Look((ctx.goal,))
    if s.phase is Phase.ALIGN:
        return None if s.count >= align_cycles(ctx) else Look((ctx.goal,))
    if s.phase is Phase.CHECK:
        nodes = check_nodes(s, ctx)
        return Look((ctx.goal, *nodes)) if nodes else None
    if s.phase is Phase.DETOUR and bumps.detour_ending(s):
        return Look(bumps.detour_window(s, ctx))
    if s.phase is Phase.RECHECK and s.count in (1, bumps.recheck_cycles(ctx) - 1):
        return Look(snapshot=True)  # all round
    if s.phase is Phase.PAUSE and s.bump_edge is not None:
        last = s.count == bumps.pause_cycles(s, ctx) - 1
        if last or s.count in ph.SNAPSHOT_CYCLES:
            r = ctx.params.recovery  # the free floor, where a detour would ask it
            floor = last and r.detour and r.detour_clearance > 0
            return Look(snapshot=True, sector=s.bump_at, floor=floor)
    return None


def relocalize_nodes(s: NavState, ctx: NavContext) -> tuple[int, ...]:
    """The nodes within :data:`~topo_nav.nav.phases.RELOCALIZE_HOPS` of the last target,
    nearest first."""
    hops = ph.RELOCALIZE_HOPS
    near = nx.single_source_shortest_path_length(ctx.graph, s.last_target, cutoff=hops)
    return tuple(near)


# --------------------------------------------------------------------------- localization


def _localize_over(s: NavState, ctx: NavContext) -> bool:
    return s.attempt >= ph.LOCALIZE_ATTEMPTS or (s.attempt > 0 and out_of_time(s, ctx))


def _localize(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """One global localization look; localized -> plan; else turn a little and look again.
    After the last look: stop, then wait and retry, or fail."""
    r = ctx.params.recovery
    if _localize_over(s, ctx):
        if not out_of_time(s, ctx) and (back := retrace.begin(s, obs)) is not None:
            return back, ph.STOP  # go back to where the view was good, and look there
        if s.retries < r.relocalize_attempts and not out_of_time(s, ctx):
            return replace(s, phase=Phase.WAIT, count=0, retries=s.retries + 1), ph.STOP
        return replace(s, phase=Phase.FAILED, reason="not localized"), ph.STOP
    if obs.collided:
        return fail(s, obs, ctx, "bumped while localizing", near=False)
    if obs.localized is not None:
        s, cmd = act(s, ctx, "localize", obs.localized, None, 0.0, 0.0)
        return planned(s, obs.localized, ctx), cmd
    # the looks so far, along the graph: weak or ambiguous looks that agree as the robot
    # moves localize together (topo_nav/nav/sequence.py)
    # (a stale frame's shortlist is no new evidence)
    belief = sequence.update(s.sequence, obs.candidates, ctx.graph, s.t) \
        if obs.candidates and not obs.stale else s.sequence
    node = sequence.decide(belief, ctx.graph)
    if node is not None:
        s, cmd = act(s, ctx, "localize", node, None, 0.0, 0.0)
        return planned(s, node, ctx), cmd
    s = replace(s, sequence=belief)
    cand = obs.views.get(obs.candidate) if obs.candidate is not None else None
    if cand is not None and cand.usable and cand.direction.any():
        # home slowly on the best candidate by the steering direction: nearer a node the view
        # matches it better, and the next look may localize. 0.5-2 m from a keyframe the
        # bearing parallax (the default) returns home more often than SSVS in 4 of 5 world
        # families (docs/homing-families.md, "Off the route")
        f = ctx.params.follow
        angle = math.atan2(float(cand.direction[1]), float(cand.direction[0]))
        v, omega = turn_and_drive(angle, ph.APPROACH_SPEED, f.k_heading, f.turn_in_place,
                                  ctx.params.drive.omega_max)  # fmt: skip
        return act(s, ctx, "localize", obs.candidate, cand, v, omega, attempt=s.attempt + 1,
                   sequence=belief.drove(v * ctx.params.dt))  # fmt: skip
    # a little turn shows the localizer a different part of the scene... and costs time
    return act(s, ctx, "localize", None, None, 0.0, ph.LOCALIZE_TURN, attempt=s.attempt + 1)


def _wait(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """Stand still ``relocalize_wait`` (let people walk on), then localize again."""
    p = ctx.params
    if s.count >= round(p.recovery.relocalize_wait / p.dt):
        return replace(s, phase=Phase.LOCALIZE, attempt=0, count=0), None
    return act(s, ctx, "localize", None, None, 0.0, 0.0, count=s.count + 1)


def _relocalize(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """After a failure the robot is still near the node it homed on: the node within a few
    hops whose keyframe matches best (at least ``localize.min_inliers``). In a repetitive
    place (a corridor) this succeeds where global localization cannot tell look-alikes apart.

    Unless the robot is not near it: a global localization at a node beyond those hops that
    beats the best of them as clearly as the localizer asks of a rival (``min_confidence``)
    wins. random:5, kidnapped 8 m away, to beside node 29 (86 inliers): the view faded, the
    failure was a lost one, and node 14 (22 inliers, a look-alike within 3 hops of the node
    followed) was taken; the robot bumped its way to "blocked"."""
    loc, near = ctx.params.localize, relocalize_nodes(s, ctx)
    best, best_inliers = None, loc.min_inliers - 1
    for node in near:  # not the failed global look's candidate, which views has too
        if node in obs.views and obs.views[node].inliers > best_inliers:
            best, best_inliers = node, obs.views[node].inliers
    if (obs.localized is not None and obs.localized not in near
            and nx.has_path(ctx.graph, obs.localized, ctx.goal)):  # (a map of two parts)
        far = dict(obs.candidates).get(obs.localized, 0)
        if best is None or far - best_inliers >= loc.min_confidence * far:
            best = obs.localized
    s, cmd = act(s, ctx, "localize", best, None, 0.0, 0.0)
    if best is None:
        return replace(s, phase=Phase.LOCALIZE, attempt=0), cmd
    return planned(s, best, ctx), cmd


# --------------------------------------------------------------------------- following


def _follow(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """One cycle homing on ``path[k]``: pass nodes, coast through lost views, stop at the goal,
    yield to side bumps, fail an edge (bump ahead, over budget), or steer."""
    p, f, g, r = ctx.params, ctx.params.follow, ctx.params.goal, ctx.params.recovery
    if out_of_time(s, ctx):
        return fail(s, obs, ctx, "out of time")
    path, k, track = s.path, s.k, s.track
    moved = carried_off(s, obs, ctx, path[k])
    if moved is not None:
        return moved
    fe = ctx.scale.error_factor  # the goal thresholds, relative to how fast the view changes
    cmp = nxt = obs.views[path[k]]
    if k < len(path) - 1:
        nxt = obs.views[path[k + 1]]
        if nxt.usable and not compass_agrees(ctx, path, k, track.compass, nxt):
            nxt = replace(nxt, usable=False)  # its vote is off the route's: not passed onto
        # the pass rules wait for part of the edge, counted from where the robot is estimated
        # to have been when the node before was passed (track.lag short of it)
        wait = lag_wait(ctx, path, k, min_driven(ctx, path, k), track.lag)
        wait_along = lag_wait(ctx, path, k, min_along(ctx, path, k, track.from_pass), track.lag)
        # a loop closure joins two views of one place: on to the other route at once from
        # the node the robot localized at (the path's first) or onto the goal (docking closes
        # the gap), elsewhere once the node is passed by its along-route sign or a lost view
        # (from before it, homing on the other route's node cuts the corner the two make:
        # random:5's spur, 0.5 m inside it)
        closure = ctx.edge(path[k], path[k + 1]).get("kind") == "loop_closure"
        vanished = s.lost == 0 and track.level >= steering.VANISH_LEVEL * p.compare.min_inliers
        passed, ahead = steering.node_passed(cmp, nxt, track.along, track.cycles, track.ahead, p,
                                    track.driven, wait, track.lost_pass, wait_along,
                                    by_inliers=not closure, vanished=vanished)  # fmt: skip
        track = replace(track, ahead=ahead)
        if passed or (closure and (k == 0 or k + 1 == len(path) - 1) and nxt.usable):
            # node k is behind: home on k + 1 from this very view
            s = replace(s, visited=(*s.visited, path[k]), bumps=0, edge_start=s.t,
                        edge_budget=budget(ctx, path, k + 1), yields=0)  # fmt: skip
            lag = 0.0 if closure else carried_lag(ctx, path, k, track)
            k, cmp, track = k + 1, nxt, track.next_node(passed and not cmp.usable, lag)
        else:
            track = replace(track, next_error=nxt.error if nxt.usable else math.inf)
    # a node less than goal_merge before the goal is the goal's own place (a route's end is
    # written as a keyframe of its own, often a few centimetres past the last one): homed on
    # as the goal, slowing into it, not driven through at cruise speed
    target = path[k]
    last = k == len(path) - 1 or left(ctx, path, k) < g.goal_merge
    s = replace(s, k=k, track=track, last_target=target)
    if not cmp.usable:
        lost = s.lost + 1
        carried = carry.toward_goal(replace(s, lost=lost), obs, ctx, cmp)
        if carried is not None:  # the goal a few decimetres on: by the wheels
            return carried
        if lost >= r.lost_cycles:
            return fail(replace(s, lost=lost), obs, ctx, f"{cmp.inliers} inliers to node {target}")
        # keep the last heading briefly, slowly: a person or a blur passes
        v = 0.5 * s.follow_v if lost <= r.coast_cycles else 0.0
        track = replace(track, driven=track.driven + max(v, 0.0) * p.dt)
        return act(s, ctx, "lost", target, cmp, v, 0.0, lost=lost, track=track)
    # a stale frame (the same image again: dropped, frozen) is steered by as before, but its
    # compass is old: it says nothing about a jump
    track, jumped = (track, False) if obs.stale else track.jumped(cmp, p)
    if jumped:
        return fail(replace(s, track=track), obs, ctx,
                    f"{ph.JUMPED} against node {target} (moved?)", near=False)
    back = backward(ctx, path, k)
    track = track.update(cmp, back, f.smoothing, f.lateral_clip)
    s = replace(s, lost=0, track=track)
    # the goal is abeam or behind, and the robot is or has been near it (the error grows
    # again once it has driven past: the frame it stopped on may already be beyond). Reached
    # over a loop closure, the node just passed is the goal's own place seen from another
    # route, perhaps the other way round: following the goal's heading from there drives away
    # from it (random1 in warm light: 1.9 m), docking closes the few decimetres either way
    closure = last and k > 0 and ctx.edge(path[k - 1], path[k]).get("kind") == "loop_closure"
    # "on the goal", the settling and "was near" weigh two views in a row (ph.GOAL_VIEWS);
    # "behind it" the view it is on: 0.3 m past a goal the error swings 0.05-0.2 view to view
    error = max(cmp.error, track.last_error)
    track = replace(track, last_error=cmp.error)
    s = replace(s, track=track)
    if last and track.cycles >= f.min_node_cycles and (
        closure
        or (track.along < g.goal_along
            and min(cmp.error, s.best) < ctx.scale.near_error(g.goal_near_error)
            and _near_by_offset(cmp, ctx))
        or error < g.goal_error * fe
    ):
        return at_goal(s, ctx), None
    bearing = obs.bump_bearing if obs.collided else None
    in_budget = s.t - s.edge_start <= s.edge_budget
    if (bearing is not None and abs(bearing) > r.yield_bearing and s.yields < r.max_yields
            and in_budget):
        # hit from the side or behind (someone walked into the robot): the way ahead is not
        # blocked; stand still a moment and go on homing. A contact that stays (the robot rubs
        # along furniture) fails the edge after max_yields of these.
        return replace(s, phase=Phase.YIELD, yields=s.yields + 1, count=0, view=cmp), None
    if s.t - s.edge_start > s.edge_budget or obs.collided:
        return _edge_failed(s, obs, ctx, strong=cmp.inliers >= 0.25 * track.level)
    heading = steering.heading_now(cmp.rotation, s.omega, obs.latency, obs.turned)
    heading = float(wrap_angle(heading - (math.pi if back else 0.0)))
    speed = f.cruise
    if last:
        near = ctx.scale.approach(cmp.error, cmp.offset, g.goal_near_error)
        speed = float(np.clip(f.approach_gain * near, f.min_speed, f.cruise))
    elif (nxt is not cmp and nxt.usable  # (nxt is cmp on the cycle a node is passed)
          and abs(wrap_angle(cmp.rotation - nxt.rotation)) > f.corner_angle):
        # the route turns sharply at this node (the two keyframes' headings differ by the
        # difference of the compasses): slow into it as into a goal, or the robot overshoots
        # the corner before the next node takes over
        speed = float(np.clip(f.approach_gain * cmp.error, f.corner_speed, f.cruise))
    v, omega = steering.follow_command(heading, track.lateral, speed, p)
    track = replace(track.turned(omega, p.dt), driven=track.driven + v * p.dt)
    s, cmd = act(s, ctx, "converge" if last else "follow", target, cmp, v, omega,
                  follow_v=v, track=track)  # fmt: skip
    if last:
        s = _settle(s, error, ctx)
        if s.best < g.settle_error * fe and s.since >= g.settle_cycles:
            s = at_goal(s, ctx)
    return s, cmd


def _near_by_offset(cmp: ViewComparison, ctx: NavContext) -> bool:
    """Where the scale error cannot tell the last decimetres (its threshold held up at
    :data:`~topo_nav.nav.scene.ERROR_FLOOR`), the goal behind is near only if the parallax
    offset says so too: within :data:`~topo_nav.nav.arrival.STALL_OFFSET` times docking's
    limit. field:10 kidnapped was set down 0.5 m past its goal, its error 0.017 (under the
    floor of 0.02), its offset 0.027 (0.0071 the limit): it docked from there and stopped 0.27 m
    off, "reached"."""
    if not ctx.scale.floored(ctx.params.goal.goal_near_error):
        return True
    return float(np.hypot(*cmp.offset)) < arrival.STALL_OFFSET * arrival.dock_limit(ctx)


def _settle(s: NavState, error: float, ctx: NavContext) -> NavState:
    """Track the goal's best error and the cycles since it last improved (by 1e-3)."""
    if error < s.best - 1e-3:
        return replace(s, best=error, since=0)
    return replace(s, since=s.since + 1)


def _edge_failed(s: NavState, obs: Observation, ctx: NavContext, strong: bool = True) -> Step:
    """Block the edge the robot is on (from ``path[k - 1]`` to ``path[k]``; before the first
    node is passed it is already heading out along the first edge) and fail. A bump with the
    view ``strong`` (its inliers at least a quarter of their level: the robot is where it
    believes; an obstacle in front of the camera hides much of the view)
    may find a static obstacle on the edge (the pause's snapshots) if it is ahead; with a weak
    view the robot may be off its route, and the wall it met says nothing about the edge."""
    path, k = s.path, s.k
    edge = None
    if k > 0:
        edge = (path[k - 1], path[k])
    elif len(path) > 1:
        edge = (path[0], path[1])
    if edge is not None:
        s = replace(s, blocked=s.blocked | {edge})
    # only a bump ahead can be an obstacle on the edge: a contact from the side that stays
    # (the max_yields + 1-th: the robot rubs along a desk beside its route) is re-planned
    # only -- held and detoured round, it sent office_two_routes a metre off its route
    bearing = obs.bump_bearing
    ahead = bearing is None or abs(bearing) <= ctx.params.recovery.yield_bearing
    if obs.collided and strong and ahead:
        s = replace(s, bump_edge=edge, bump_at=bearing)
    why = "collided" if obs.collided else "over its time budget"
    return fail(s, obs, ctx, f"edge {edge} {why}")


def _yield(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """Stand still ``yield_wait``, then go on homing."""
    p = ctx.params
    if s.count >= round(p.recovery.yield_wait / p.dt):
        return replace(s, phase=Phase.FOLLOW, count=0, view=None), None
    return act(s, ctx, "yield", s.path[s.k], s.view, 0.0, 0.0, count=s.count + 1)


def _over(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    return s, None


_STEPS: dict[Phase, Callable[[NavState, Observation, NavContext], Step]] = {
    Phase.LOCALIZE: _localize,
    Phase.WAIT: _wait,
    Phase.RETRACE: retrace.retrace,
    Phase.RELOCALIZE: _relocalize,
    Phase.FOLLOW: _follow,
    Phase.YIELD: _yield,
    Phase.BACK_OFF: bumps.back_off,
    Phase.PAUSE: bumps.pause,
    Phase.DETOUR: bumps.detour,
    Phase.RECHECK: bumps.recheck,
    Phase.DOCK: arrival.dock,
    Phase.ALIGN: arrival.align,
    Phase.CHECK: arrival.check,
    Phase.DONE: _over,
    Phase.FAILED: _over,
}


def step(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """One step of the state machine: the phase's step function.

    Args:
        s: the state.
        obs: what :func:`needs` asked for, and the bumper.
        ctx: graph, goal, parameters.

    Returns:
        ``(state, command)``; command None: nothing to do, take the next step at once.
    """
    after, cmd = _STEPS[s.phase](s, obs, ctx)
    after = retrace.keep_good(s, anchor.follow_up(s, after, obs, ctx), obs)
    after = carry.keep_fix(s, after, obs, ctx)
    if s.phase is Phase.FOLLOW and len(after.visited) > len(s.visited):
        doubted = anchor.pass_doubt(after, after.visited[-1], obs, ctx)
        if doubted is not None:  # carried off unnoticed: the wheels never went there
            after, cmd = fail(doubted, obs, ctx, doubted.reason, near=False)
    elif after.phase is Phase.DONE and s.phase is Phase.CHECK:
        why = anchor.arrival_doubt(after, obs, ctx)
        if why is not None:  # a look-alike of the goal where the wheels never went
            after, cmd = not_arrived(after, obs, ctx, why, near=False)
    return trail.remember(s, after, obs), cmd
