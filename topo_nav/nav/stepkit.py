"""What every step function of :mod:`topo_nav.nav.steps` shares: robot time, acting, failing,
re-planning, and the costs and directions along the planned path.

Pure functions over :class:`~topo_nav.nav.phases.NavState` values, like the steps themselves.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from typing import Any

import networkx as nx

from topo_nav.errors import DegenerateInputError
from topo_nav.homing.drive import turn_and_drive
from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav import phases as ph
from topo_nav.nav.keyframe import BEARINGS, ViewComparison
from topo_nav.nav.phases import Command, NavContext, NavState, Observation, Phase
from topo_nav.nav.plan import plan_path
from topo_nav.nav.sequence import Belief, place_cost, within

__all__ = [
    "Step",
    "act",
    "at_goal",
    "backward",
    "behind_hold",
    "budget",
    "carried_lag",
    "carried_off",
    "chord",
    "compass_agrees",
    "drive_cycles",
    "drive_to",
    "fail",
    "lag_wait",
    "left",
    "min_along",
    "min_driven",
    "out_of_time",
    "path_cost",
    "planned",
    "replan",
    "route_offsets",
]

Step = tuple[NavState, Command | None]


def out_of_time(s: NavState, ctx: NavContext) -> bool:
    return s.t >= ctx.params.max_time


def drive_to(ctx: NavContext, odometry: tuple[float, float, float],
             x: float, y: float) -> tuple[float, float]:  # fmt: skip
    """``(v, omega)`` toward the odometry position ``(x, y)`` at the approach speed, turning on
    the spot first when it lies far off the heading (``turn_and_drive``)."""
    f = ctx.params.follow
    angle = float(wrap_angle(math.atan2(y - odometry[1], x - odometry[0]) - float(odometry[2])))
    return turn_and_drive(angle, ph.APPROACH_SPEED, f.k_heading, f.turn_in_place,
                          ctx.params.drive.omega_max)  # fmt: skip


def drive_cycles(ctx: NavContext, distance: float) -> int:
    """Cycles a drive by odometry of ``distance`` may take: twice that at the approach speed,
    and a half turn on the spot."""
    p = ctx.params
    return round((2.0 * distance / ph.APPROACH_SPEED + math.pi / p.drive.omega_max) / p.dt)


def act(
    s: NavState, ctx: NavContext, label: str, target: int | None, view: ViewComparison | None,
    v: float, omega: float, **changes: Any,
) -> Step:  # fmt: skip
    """Command ``(v [m/s], omega [rad/s])`` for one control period: time passes in the state,
    ``changes`` are made to it; ``label``, ``target`` and ``view`` go to the cycle record."""
    s = replace(s, t=s.t + ctx.params.dt, cycles=s.cycles + 1, omega=omega, **changes)
    return s, Command(v, omega, label=label, target=target, view=view)


def fail(s: NavState, obs: Observation, ctx: NavContext, reason: str, near: bool = True) -> Step:
    """An ordinary failure: stop; back off if the last step bumped; else re-plan (``near``:
    re-localize near the last target first; False: the robot is elsewhere, globally)."""
    s = replace(s, reason=reason, last_target=s.last_target if near else None)
    if obs.collided:
        bearing = obs.bump_bearing
        sign = 1.0 if bearing is not None and math.cos(bearing) < 0 else -1.0  # away from it
        return replace(s, phase=Phase.BACK_OFF, count=0, leg=0, sign=sign), ph.STOP
    return replan(s, ctx), ph.STOP


def carried_off(s: NavState, obs: Observation, ctx: NavContext, target: int) -> Step | None:
    """Fail as on a jumped view when the robot's own last view says it was carried
    (:meth:`~topo_nav.nav.phases.Succession.jumped`) and the view of ``target``, the node
    homed on, agrees: lost, or its compass ``scene_jump_angle`` from the one expected. People
    walking close past the camera turned the vote between two frames by up to 0.36 rad
    (standard random1_people), not the vote against the keyframe: there something moved in
    the view, not the robot."""
    seq, cmp, expected = obs.succession, obs.views.get(target), s.track.compass
    if seq is None or not seq.jumped(ctx.params):
        return None
    if cmp is not None and cmp.usable and expected is not None and abs(
            wrap_angle(cmp.rotation - expected)) <= ctx.params.recovery.scene_jump_angle:
        return None
    return fail(s, obs, ctx, f"{ph.JUMPED} against node {target}: the view turned "
                             f"{math.degrees(seq.gap):.0f} deg beyond the wheels since the "
                             "last frame (moved?)", near=False)  # fmt: skip


def replan(s: NavState, ctx: NavContext) -> NavState:
    """Count a re-plan; give up beyond ``max_replans`` or out of time, else re-localize
    (first near the last target, if there is one)."""
    replans = s.replans + 1
    if replans > ctx.params.recovery.max_replans or out_of_time(s, ctx):
        return replace(s, phase=Phase.FAILED, replans=replans,
                       reason=f"gave up after {replans - 1} re-plans: {s.reason}")  # fmt: skip
    phase = Phase.RELOCALIZE if s.last_target is not None else Phase.LOCALIZE
    return replace(s, phase=phase, replans=replans, attempt=0, retries=0, sequence=Belief(),
                   fix=None)


#: A static obstacle holds its edge while the robot localizes within this [m] of it along the
#: graph: the back-off and a detour (0.3 + 0.6 + 1.0 m) stay within it.
HELD_NEAR = 2.0


def behind_hold(graph: nx.Graph, node: int, edge: tuple[int, int] | None) -> int:
    """The node to plan from when localized at ``node`` right after ``edge`` was held: its
    first node ``a`` (the robot met the obstacle driving from ``a`` to ``b`` and backed off,
    towards ``a``) when ``node`` lies on ``b``'s side (nearer ``b`` than ``a`` without the
    edge) within ``HELD_NEAR`` of ``b``; else ``node``.

    A view there matches ``b`` as well as ``a``: in the corridor loop's east corridor, an
    obstacle from 0.23 m past node 18 over node 19, the robot backed off from each bump and
    was localized at node 19, and the path from 19 went on north through the obstacle, held
    edge by held edge, until the run ended "blocked" with the west corridor open. Only the
    plan right after the hold: a robot that went round by another route is on ``b``'s side."""
    if edge is None:
        return node
    a, b = edge
    if a not in graph or b not in graph or node not in within(graph, b, HELD_NEAR):
        return node
    view = nx.restricted_view(graph, [], [(a, b)])
    dist = nx.single_source_dijkstra_path_length(view, node, weight=place_cost)
    return a if dist.get(b, math.inf) < dist.get(a, math.inf) else node


def _path_from(ctx: NavContext, starts: tuple[int, ...],
               blocked: frozenset[tuple[int, int]]) -> list[int]:  # fmt: skip
    """The planned path from the first of ``starts`` that has one.

    Raises:
        DegenerateInputError: none has (the last one's).
    """
    for start in starts[:-1]:
        try:
            return plan_path(ctx.graph, start, ctx.goal, blocked=blocked)
        except DegenerateInputError:
            pass
    return plan_path(ctx.graph, starts[-1], ctx.goal, blocked=blocked)


def planned(s: NavState, node: int, ctx: NavContext) -> NavState:
    """Localized at ``node``: plan to the goal leaving out blocked edges (all of them again
    if every way is blocked: the blockage may have moved), and follow; from the near side of
    a held edge when ``node`` is just past it (:func:`behind_hold`). No route left round a
    held edge: ``RECHECK`` first (once a run), then "blocked"."""
    near = behind_hold(ctx.graph, node, s.just_held) if s.just_held in s.held else node
    s = replace(s, start_node=near if s.start_node is None else s.start_node, just_held=None)
    blocked = s.blocked
    # no way on from the near side: from where the robot localized after all (plain3 with an
    # obstacle: past it by the detour, a wall met beside the route held the edge behind the
    # robot, and planning from its near side ended "blocked")
    starts = (near, node) if near != node else (node,)
    try:
        path = _path_from(ctx, starts, blocked)
    except DegenerateInputError as exc:
        if not blocked:
            return replace(s, phase=Phase.FAILED, reason=f"no path: {exc}")
        # every way is blocked: unblock what people blocked (they move on), never what a
        # static obstacle holds -- unless the robot is localized far from it: then it was not
        # where it believed when it bumped (a kidnapping not yet noticed, weak views in low
        # sun: random3 and random5 ended "blocked" by walls so taken for obstacles on edges
        # metres away), and the bump said nothing about that edge
        held = frozenset(e for e in s.held
                         if node in within(ctx.graph, e[0], HELD_NEAR)
                         or node in within(ctx.graph, e[1], HELD_NEAR))  # fmt: skip
        s = replace(s, held=held)
        blocked = held
        try:
            path = plan_path(ctx.graph, node, ctx.goal, blocked=blocked)
        except DegenerateInputError:
            edges = ", ".join(str(e) for e in sorted(s.held))
            why = f"blocked: no route left round the obstacle on edge {edges}"
            if not s.rechecked and ctx.params.recovery.blocked_wait > 0:
                return replace(s, phase=Phase.RECHECK, count=0, rechecked=True, reason=why)
            return replace(s, phase=Phase.FAILED, reason=why)
    path = tuple(path)
    return replace(
        s, phase=Phase.FOLLOW, blocked=blocked, path=path, k=0, track=ph.Track(), lost=0,
        yields=0, edge_start=s.t, edge_budget=budget(ctx, path, 0), follow_v=0.0,
        best=math.inf, since=0,
    )  # fmt: skip


def path_cost(ctx: NavContext, path: list[int] | tuple[int, ...]) -> float:
    """The sum of the edge costs along ``path`` [m]."""
    return sum(float(ctx.edge(a, b).get("cost", 1.0)) for a, b in itertools.pairwise(path))


def left(ctx: NavContext, path: tuple[int, ...], k: int) -> float:
    """Path cost from ``path[k]`` to the goal [m]."""
    return path_cost(ctx, path[k:])


def budget(ctx: NavContext, path: tuple[int, ...], k: int) -> float:
    """Time the edge into ``path[k]`` may take [s]."""
    r = ctx.params.recovery
    if k == 0:
        return r.edge_time_min
    cost = ctx.edge(path[k - 1], path[k]).get("cost", 1.0)
    return r.edge_time_min + r.edge_time_per_m * float(cost)


def min_driven(ctx: NavContext, path: tuple[int, ...], k: int) -> float:
    """Distance [m] to drive on node ``path[k]`` before it can be passed: half its edge."""
    if k == 0:
        return 0.0
    edge = ctx.edge(path[k - 1], path[k])
    if edge.get("kind") == "loop_closure":
        return 0.0
    return ctx.params.follow.pass_fraction * float(edge.get("cost", 0.0))


def min_along(ctx: NavContext, path: tuple[int, ...], k: int, from_pass: bool) -> float:
    """Distance [m] to drive on node ``path[k]`` before its along-route sign can pass it.

    Half its edge (:func:`min_driven`) where the bearing parallax tells where the robot is;
    where it is weak (strength ``q`` < 1, :attr:`NavContext.parallax`) one view's offset is
    noise, its along-route sign too, and the smoothed sign passes the node as soon as it may:
    more of the edge then, ``cost * (f + (1 - f) * (1 - q))`` with ``f`` the
    ``pass_fraction``, all of it where there is no parallax at all. Only when homing on the
    node began where the node before was passed (``from_pass``): the edge's length says how
    far the node is then, not after a localization or a detour.

    random:11 under other light: its 1.1 m edge along one wall has strength 0.31; node 3 was
    passed 0.68 m before it, as soon as half the edge was driven, and the robot cut the
    corner after it by 0.5 m (lateral RMSE 0.23 m, 0.05 m in the taught light)."""
    base = min_driven(ctx, path, k)
    if not from_pass or k == 0:
        return base
    edge = ctx.edge(path[k - 1], path[k])
    q = ctx.parallax(path[k - 1], path[k]) if edge.get("kind") == "route" else None
    if q is None:
        return base
    f = ctx.params.follow.pass_fraction
    return max(base, float(edge.get("cost", 0.0)) * (f + (1.0 - f) * (1.0 - q)))


def chord(ctx: NavContext, path: tuple[int, ...], k: int) -> float | None:
    """The straight distance [m] between ``path[k - 1]`` and ``path[k]`` by their taught
    odometry positions, on a route edge; None at the path's first node, over any other edge,
    or without positions. Round a corner it is shorter than the edge's cost (the distance
    driven while teaching), and the robot cuts the corner: random:11's edge 3-4 turns 130 deg,
    cost 1.13 m, chord 0.50 m."""
    if k == 0:
        return None
    a, b = path[k - 1], path[k]
    if ctx.edge(a, b).get("kind") != "route":
        return None
    na, nb = ctx.graph.nodes[a], ctx.graph.nodes[b]
    if not all(c in n for n in (na, nb) for c in ("x", "y")):
        return None
    return math.hypot(float(nb["x"]) - float(na["x"]), float(nb["y"]) - float(na["y"]))


def route_offsets(ctx: NavContext, path: tuple[int, ...],
                  start: int) -> list[tuple[float, float]] | None:
    """The taught positions of ``path[start:]`` in one frame [m]: each route edge adds the
    step between its nodes' odometry positions, a loop closure none (its two nodes are one
    place seen from two routes, whose odometry frames need not agree). None where a node has
    no position or an edge is neither."""
    out: list[tuple[float, float]] = []
    for j in range(start, len(path)):
        node = ctx.graph.nodes[path[j]]
        if "x" not in node or "y" not in node:
            return None
        if j == start:
            out.append((0.0, 0.0))
            continue
        kind = ctx.edge(path[j - 1], path[j]).get("kind")
        if kind == "loop_closure":
            out.append(out[-1])
            continue
        if kind != "route":
            return None
        prev = ctx.graph.nodes[path[j - 1]]
        x, y = out[-1]
        out.append((x + float(node["x"]) - float(prev["x"]),
                    y + float(node["y"]) - float(prev["y"])))  # fmt: skip
    return out


def carried_lag(ctx: NavContext, path: tuple[int, ...], k: int, track: ph.Track) -> float:
    """How far short of node ``path[k]`` the robot is estimated to be as it passes it [m]: the
    lag it was short of the node before, plus the straight distance between the two nodes
    (:func:`chord`), less the distance driven on it (``track.driven``), never below 0 nor
    above that distance.

    The pass rules wait for half an edge counted from the node passed; where they fire as soon
    as they may (poor views) and each pass comes early, the robot falls a little farther behind
    the node it homes on with every edge. The lag counts that, from the distance driven against
    the nodes' spacing, and the next node's pass rules wait that much longer
    (:func:`lag_wait`). random:3 in low sun passed eight nodes in a row after half their
    edges: 2 m behind the node homed on, it cut for the goal and met a box.

    0 where homing on the node did not begin at the node before (a localization, a detour: the
    edge's length then says nothing of how far the robot drove on it), at the first node, and
    over an edge that is not a taught route's."""
    span = chord(ctx, path, k)
    if span is None or not track.from_pass:
        return 0.0
    return min(span, max(0.0, track.lag + span - track.driven))


def lag_wait(ctx: NavContext, path: tuple[int, ...], k: int, wait: float, lag: float) -> float:
    """A pass rule's ``wait`` [m] on node ``path[k]`` (:func:`min_driven`, :func:`min_along`),
    longer by the ``lag`` the robot passed the node before with (:func:`carried_lag`), but not
    past the straight distance between the two nodes (:func:`chord`), and never shorter than
    ``wait``. Round a corner the edge's cost is the teach run's curve: random:11 with people,
    0.28 m short of node 3, had to drive 1.0 m on node 4 (half the 1.13 m edge plus the lag),
    0.5 m away past the corner, and ran on 1 m ahead of the nodes it homed on."""
    span = chord(ctx, path, k)
    if lag <= 0.0 or span is None:
        return wait
    return max(wait, min(wait + lag, span))


def compass_agrees(ctx: NavContext, path: tuple[int, ...], k: int, compass: float | None,
                   nxt: ViewComparison) -> bool:
    """Whether the view's compass against the next node ``path[k + 1]`` agrees, within
    ``jump_angle``, with the one against ``path[k]`` (``compass``, the expected one, None before
    the first view) turned by the two keyframes' heading difference on the taught route (the
    odometry ``theta`` of each). True where that cannot be told (no compass yet, no headings,
    an edge that is not a route's).

    Each view's compass is a vote of its own: under other light one can lock onto a wrong
    peak. random:5 in low sun passed node 20 onto a view of node 21 whose compass was pi off
    (18 inliers of 48 matches; against node 20 the same view had agreed with the route),
    turned round on the spot, and drove back up the route into a wall."""
    if compass is None or k + 1 >= len(path):
        return True
    a, b = path[k], path[k + 1]
    if ctx.edge(a, b).get("kind") != "route":
        return True
    ta, tb = ctx.graph.nodes[a].get("theta"), ctx.graph.nodes[b].get("theta")
    if ta is None or tb is None:
        return True
    expected = compass + float(ta) - float(tb)
    return abs(math.remainder(nxt.rotation - expected, math.tau)) <= ctx.params.recovery.jump_angle


def backward(ctx: NavContext, path: tuple[int, ...], k: int) -> bool:
    """Whether ``path[k]`` is passed against the direction it was taught in.

    A route edge joins a node to the next one taught (higher id); going from the higher to
    the lower id is going backward, and the keyframe's heading is then opposite to the
    travel direction. Decided by the path's edge out of ``path[k]`` (into it for the last
    node); a loop-closure edge says nothing, so the other neighbour edge decides; with
    neither, forward.
    """
    pairs = []
    if k + 1 < len(path):
        pairs.append((path[k], path[k + 1]))
    if k > 0:
        pairs.append((path[k - 1], path[k]))
    for a, b in pairs:
        if ctx.edge(a, b).get("kind") == "route":
            return b < a
    return False


def at_goal(s: NavState, ctx: NavContext) -> NavState:
    """The goal stop fired: dock (bearing steering) or align."""
    dock = ctx.params.compare.steer_method == BEARINGS
    return replace(
        s, phase=Phase.DOCK if dock else Phase.ALIGN, visited=(*s.visited, ctx.goal), count=0,
        lost=0, dock_mean=None, dock_views=(), dock_best=math.inf, dock_since=0, dock_v=0.0,
        dock_error=math.inf, goal_level=0.0, goal_views=0, turn_left=None,
    )  # fmt: skip
