"""Repeat: go to a node of the map, following the taught route from keyframe to keyframe.

The navigator sees only what a real robot has: the panorama (``Robot.panorama``) and nothing of
the simulator. Each control cycle:

    panorama -> extract_features -> compare_views(current, keyframes k and k + 1 of the path)
             -> compass rotation + direction to k -> follow_command -> robot.set_velocity
             -> robot.step(dt)

Steering is classic teach and repeat: a keyframe was taken with the robot heading along the
route, so the visual compass (the rotation vote's heading change against the keyframe, accurate
to a few degrees) says how far the robot is turned off the route; the robot holds the taught
heading, turned toward the route by the smoothed lateral component of the direction to the
keyframe (:attr:`~topo_nav.nav.keyframe.ViewComparison.route_direction`, :func:`follow_command`).
A single-view homing vector is too noisy to steer by (~25-35 deg per view at 0.15-0.45 m,
``docs/teach.md``); its running mean only corrects the lateral drift.

States and switches:

- **localize**: appearance-only localization (:class:`~topo_nav.nav.localize.Localizer`) gives the
  start node; :func:`~topo_nav.nav.plan.plan_path` plans to the goal, leaving out blocked edges.
- **follow**: along the path's nodes in turn; :func:`node_passed` is the arrival criterion of an
  intermediate node (the next node matches better, or the along-route direction to the current
  one has turned backward, once half the edge has been driven). An edge is driven backward
  (against its taught direction) with the keyframe heading turned by pi; across a loop-closure
  edge the robot moves to the other route's node at once (the two views are of one place).
- **converge** (the goal node): slow down with the scale-error measure, stop when the smoothed
  along-route direction to the goal turns backward (the goal is abeam) while ``error`` is or
  has been below ``goal_near_error``, when ``error < goal_error``, or when ``error`` has not
  improved for ``settle_cycles`` cycles while below ``settle_error``.
- **dock**: close the remaining offset to the goal (bearing parallax, :meth:`Navigator._dock`),
  turning toward it or backing up to it, at ``dock_speed``.
- **align**: turn on the spot by the visual compass until ``|rotation| < heading_tolerance``.
- **check** (:meth:`Navigator._rival`): a node more than ``check_min_distance`` from the goal
  along the map that matches the view clearly better than the goal means the robot stopped at
  the wrong place (a node passed early, a look-alike view); it re-plans from that node.

Recovery: fewer than ``min_inliers`` -> creep on for ``coast_cycles`` cycles, then stop; after
``lost_cycles`` cycles re-localize and re-plan. An edge that takes longer than its budget
(``edge_time_per_m`` x cost + ``edge_time_min``) or on which the robot bumps into something
(when the robot reports ``collided()`` ahead; it then backs off ``back_off`` metres, away
from the bump if the robot reports its side with ``bump_bearing()``) is blocked for
this run, then re-localize and re-plan; when every way is blocked the blocks are cleared (the
obstacle may have moved). A bump from the side or behind (someone walked into the robot) only
makes it stand still for a moment. At most ``max_replans`` re-plans; a failed localization is
retried after a wait.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from topo_nav.errors import DegenerateInputError, InputError
from topo_nav.homing.drive import DriveParams
from topo_nav.homing.features import Features, extract_features
from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav.keyframe import (
    BEARINGS,
    CompareParams,
    ViewComparison,
    compare_views,
    toward_keyframe,
)
from topo_nav.nav.localize import LocalizeParams, Localizer, global_descriptor
from topo_nav.nav.map import TopoMap
from topo_nav.nav.plan import plan_path
from topo_nav.nav.robot import Robot


@dataclass(frozen=True)
class NavParams:
    """Control period, arrival criteria, recovery budgets.

    Attributes:
        dt: control period [s].
        cruise: forward speed between nodes [m/s].
        approach_gain: at the goal, speed per unit of the along-route error [m/s].
        min_speed: least forward speed of the goal approach [m/s].
        k_heading: turn rate per radian of heading error against the desired heading [1/s].
        k_lateral: desired heading off the taught heading per unit of lateral error [rad].
        max_approach: largest angle to the taught heading the lateral correction asks [rad].
        turn_in_place: above this heading error the robot only turns [rad].
        smoothing: weight of the newest (along, lateral) in their running mean (1 = none).
        lateral_clip: one cycle's lateral error is clipped to +-this before the running mean
            (a single bad homing vector must not steer).
        corner_angle: where the route turns by more than this at a node [rad] (the compass
            against it and against the next node differ by as much), the robot slows into
            the node as into the goal, ...
        corner_speed: ... down to this speed [m/s].
        pass_along: an intermediate node is passed when the along-route error is below this.
        pass_cycles: ... or when the next node has had more inliers for this many cycles.
        min_node_cycles: cycles on a node before its along-route error can pass it.
        pass_fraction: no node is passed (but for a lost view) before the robot has been
            commanded forward this fraction of the edge into it.
        goal_along: the goal is reached when the along-route error is below this ...
        goal_near_error: ... and the scale-error measure is, or was earlier on this approach,
            below this (within ~0.3 m).
        coast_cycles: cycles a lost robot keeps creeping on its last heading before stopping.
        goal_error: goal reached below this.
        settle_error: at the goal, a stalled error below this counts as reached.
        settle_cycles: cycles without improvement before the goal counts as settled.
        dock_offset: docking at the goal ends when the smoothed bearing-parallax offset
            (:attr:`~topo_nav.nav.keyframe.ViewComparison.offset`) is below this (~5 cm).
        dock_time: time budget of docking [s].
        dock_speed: forward or backward speed while docking [m/s].
        heading_tolerance: final heading alignment tolerance [rad].
        check_radius: after aligning at the goal, the view is compared with every node up to
            this far from the goal along the map's edges [m] (loop closures count 0) ...
        check_margin: ... and a node more than ``check_min_distance`` [m] from the goal that
            has more than ``check_margin`` times the goal's inliers means the robot stopped
            at the wrong place (a look-alike view, a node passed early): re-plan from there,
            at most ``max_checks`` times per run.
        align_gain: turn rate per radian of compass error [1/s].
        lost_cycles: cycles with too few inliers before re-localizing.
        edge_time_per_m: time budget of an edge per metre of its cost [s/m].
        edge_time_min: least time budget of an edge [s].
        max_replans: re-plans before giving up (each bump by a walking person is one, so
            generous; ``max_time`` bounds the run).
        relocalize_attempts: a failed localization is retried this many more times after
            waiting ``relocalize_wait`` [s] (a person in front of the camera moves on).
        back_off: distance reversed after a collision, before re-localizing [m].
        yield_bearing: a bump reported farther than this from straight ahead (side or back:
            somebody walked into the robot) only makes it stand still for ``yield_wait`` [s]
            and go on; only a bump ahead fails the edge [rad] -- or the ``max_yields + 1``-th
            such bump on one edge (a contact that stays: the robot rubs along furniture).
        bump_wait: time waited after backing off [s]; it grows by this much with every bump
            in a row without reaching a new node (a person pacing across the route), up to 3x.
        max_time: total time budget [s] (robot time: sum of dt).
        compare: how views are compared with keyframes (law, vote threshold, min inliers).
        localize: localization thresholds.
        drive: homing vector to (v, omega).
    """

    dt: float = 0.2
    cruise: float = 0.25
    approach_gain: float = 2.5
    min_speed: float = 0.05
    k_heading: float = 1.5
    k_lateral: float = 0.6
    max_approach: float = math.radians(25.0)
    turn_in_place: float = math.radians(60.0)
    smoothing: float = 0.3
    lateral_clip: float = 1.0
    corner_angle: float = math.radians(60.0)
    corner_speed: float = 0.1
    pass_along: float = 0.0
    pass_cycles: int = 2
    min_node_cycles: int = 3
    pass_fraction: float = 0.5
    goal_along: float = 0.0
    goal_near_error: float = 0.07
    coast_cycles: int = 3
    goal_error: float = 0.012
    settle_error: float = 0.03
    settle_cycles: int = 15
    dock_offset: float = 0.025
    dock_time: float = 15.0
    dock_speed: float = 0.05
    heading_tolerance: float = math.radians(3.0)
    check_radius: float = 2.0
    check_min_distance: float = 0.4
    check_margin: float = 1.25
    max_checks: int = 2
    align_gain: float = 1.5
    lost_cycles: int = 8
    edge_time_per_m: float = 20.0
    edge_time_min: float = 30.0
    max_replans: int = 30
    relocalize_attempts: int = 3
    relocalize_wait: float = 3.0
    back_off: float = 0.3
    yield_bearing: float = math.radians(60.0)
    yield_wait: float = 1.0
    max_yields: int = 3
    bump_wait: float = 4.0
    max_time: float = 900.0
    compare: CompareParams = field(default_factory=CompareParams)
    localize: LocalizeParams = field(default_factory=LocalizeParams)
    drive: DriveParams = field(default_factory=lambda: DriveParams(k_v=6.0, v_max=0.35))

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.goal_error > 0):
            raise InputError(
                f"expected dt > 0 and goal_error > 0, got dt={self.dt}, "
                f"goal_error={self.goal_error}"
            )


def follow_command(
    heading: float, lateral: float, speed: float, params: NavParams
) -> tuple[float, float]:
    """Teach-and-repeat steering: hold the taught heading, correct the lateral error.

    The desired heading is the travel direction turned toward the route by
    ``clip(k_lateral * lateral, +-max_approach)``; the turn rate is ``k_heading`` times the
    heading error to it; the robot drives at ``speed * cos(error)`` and turns on the spot while
    the error exceeds ``turn_in_place``.

    Args:
        heading: robot heading relative to the travel direction [rad] (compass).
        lateral: lateral error in the travel frame
            (:attr:`~topo_nav.nav.keyframe.ViewComparison.route_direction`), > 0 = move left.
        speed: forward speed wanted [m/s].
        params: gains and limits.

    Returns:
        ``(v [m/s], omega [rad/s])``.
    """
    p = params
    desired = float(np.clip(p.k_lateral * lateral, -p.max_approach, p.max_approach))
    err = float(wrap_angle(desired - heading))
    omega = float(np.clip(p.k_heading * err, -p.drive.omega_max, p.drive.omega_max))
    if abs(err) > p.turn_in_place:
        return 0.0, omega
    return max(0.0, speed * math.cos(err)), omega


@dataclass(frozen=True)
class Cycle:
    """One control cycle, as the navigator saw it (for logs and trajectory files).

    Attributes:
        t: robot time since the start [s].
        phase: 'localize' | 'follow' | 'converge' | 'dock' | 'align' | 'lost' | 'back_off' |
            'yield'.
        target: node homed on.
        matches, inliers: of the current view against the target's keyframe.
        error: scale-error measure against the target.
        rotation: visual-compass heading change to the target's keyframe [rad].
        v, omega: command sent [m/s, rad/s].
    """

    t: float
    phase: str
    target: int | None
    matches: int
    inliers: int
    error: float
    rotation: float
    v: float
    omega: float


@dataclass(frozen=True)
class NavResult:
    """Outcome of :meth:`Navigator.goto`.

    Attributes:
        reached: the navigator believes it is at the goal, aligned.
        reason: why it stopped ('reached', or what went wrong).
        goal: goal node id.
        start_node: node it localized at first (None if never localized).
        visited: nodes reached in order (intermediate and goal).
        replans: how many times it re-planned.
        blocked: edges it blocked during this run.
        time: robot time used [s].
        cycles: control cycles run.
        wall_time: wall-clock time [s].
        frames: panoramas processed (the cycles that looked; backing off and waiting do not).
    """

    reached: bool
    reason: str
    goal: int
    start_node: int | None
    visited: tuple[int, ...]
    replans: int
    blocked: tuple[tuple[int, int], ...]
    time: float
    cycles: int
    wall_time: float
    frames: int = 0


class _Lost(Exception):
    """Internal: too few inliers for too long."""


class _EdgeFailed(Exception):
    """Internal: an edge exceeded its budget or the robot collided on it."""


def node_passed(
    current: ViewComparison,
    nxt: ViewComparison,
    along: float,
    cycles: int,
    ahead: int,
    params: NavParams,
    driven: float = math.inf,
    min_driven: float = 0.0,
) -> tuple[bool, int]:
    """The arrival criterion of an intermediate node: is node ``k`` behind, home on ``k + 1``?

    Node ``k`` is passed when the next node's view is usable and

    - the view against ``k`` is no longer usable (too few inliers), or
    - the next node has had more inliers than ``k`` for ``pass_cycles`` cycles in a row (the
      robot is nearer to it: inliers fall off with the distance to a keyframe), or
    - after ``min_node_cycles`` cycles on ``k``, the smoothed along-route component of the
      direction to ``k`` is below ``pass_along`` (``k`` is abeam or behind);

    the last two only once the robot has been commanded ``min_driven`` metres forward while
    homing on ``k`` (the navigator asks for half the edge into ``k``: with poor views both
    rules can fire on noise, and passing nodes faster than the robot moves runs it off the
    route; counting distance, not time, a turn on the spot at a corner does not count).

    Args:
        current: the view against node ``k``.
        nxt: the view against node ``k + 1``.
        along: smoothed along-route component toward ``k`` (:attr:`ViewComparison.route_direction`).
        cycles: control cycles spent homing on ``k``.
        ahead: consecutive earlier cycles in which ``k + 1`` had more inliers.
        params: thresholds.
        driven: distance commanded forward while homing on ``k`` [m] (the sum of ``v * dt``).
        min_driven: distance before the inlier and along rules may pass ``k`` [m].

    Returns:
        ``(passed, ahead)`` with the updated count.
    """
    if not nxt.usable:
        return False, 0
    if not current.usable:
        return True, 0
    ahead = ahead + 1 if nxt.inliers > current.inliers else 0
    if driven < min_driven:
        return False, ahead
    if ahead >= params.pass_cycles:
        return True, ahead
    return cycles >= params.min_node_cycles and along < params.pass_along, ahead


class _Track:
    """Running means of the along-route and lateral errors against the node homed on."""

    def __init__(self) -> None:
        self.along = math.inf
        self.lateral = 0.0
        self.cycles = 0
        self.ahead = 0  # consecutive cycles the next node matched better
        self.driven = 0.0  # distance commanded forward while homing on this node [m]

    def next_node(self) -> _Track:
        """The track of the next node: the lateral error carries over (same route)."""
        t = _Track()
        t.lateral = self.lateral
        return t

    def update(
        self, cmp: ViewComparison, backward: bool, weight: float, clip: float
    ) -> tuple[float, float]:
        along, lateral = (float(v) for v in cmp.route_direction * (-1.0 if backward else 1.0))
        lateral = float(np.clip(lateral, -clip, clip))
        if self.cycles == 0:
            self.along = along
        else:
            self.along += weight * (along - self.along)
        self.lateral += weight * (lateral - self.lateral)
        self.cycles += 1
        return self.along, self.lateral


class Navigator:
    """Goes to map nodes with a robot that gives panoramas and takes velocities.

    Args:
        topomap: the taught map (read only).
        robot: any :class:`topo_nav.nav.robot.Robot`.
        params: navigation parameters.
        on_cycle: called after every control cycle with a :class:`Cycle`.
    """

    def __init__(
        self,
        topomap: TopoMap,
        robot: Robot,
        params: NavParams | None = None,
        on_cycle: Callable[[Cycle], None] | None = None,
    ) -> None:
        self.map = topomap
        self.robot = robot
        self.params = params or NavParams()
        self.on_cycle = on_cycle
        self.localizer = Localizer.from_map(topomap, self.params.localize, preload=True)
        self.graph = topomap.graph()
        self._keyframes: dict[int, Features] = {}
        self.t = 0.0
        self.cycles = 0
        self.frames = 0  # panoramas processed
        self._bumps = 0  # bumps in a row without reaching a new node
        self._omega = 0.0  # the turn rate last commanded [rad/s]

    # ------------------------------------------------------------------ helpers

    def keyframe(self, node: int) -> Features:
        """The stored features of ``node`` (cached)."""
        if node not in self._keyframes:
            self._keyframes[node] = self.localizer.features(node)
        return self._keyframes[node]

    def _look(self) -> tuple[np.ndarray, Features]:
        self.frames += 1
        pano = self.robot.panorama()
        return pano, extract_features(pano, self.params.compare.features)

    def _heading_now(self, rotation: float) -> float:
        """The compass ``rotation`` of a frame taken ``robot.latency`` seconds ago, carried to
        now with the turn rate commanded since (a camera thread hands over frames one control
        period old; without this the heading loop lags and overshoots in turns)."""
        latency = float(getattr(self.robot, "latency", 0.0))
        return float(wrap_angle(rotation + self._omega * latency))

    def _act(self, phase, target, cmp: ViewComparison | None, v: float, omega: float) -> None:
        self._omega = omega
        self.robot.set_velocity(v, omega)
        self.robot.step(self.params.dt)
        self.t += self.params.dt
        self.cycles += 1
        if self.on_cycle is not None:
            self.on_cycle(
                Cycle(
                    t=self.t,
                    phase=phase,
                    target=target,
                    matches=cmp.matches if cmp else 0,
                    inliers=cmp.inliers if cmp else 0,
                    error=cmp.error if cmp else float("nan"),
                    rotation=cmp.rotation if cmp else float("nan"),
                    v=v,
                    omega=omega,
                )
            )

    def _out_of_time(self) -> bool:
        return self.t >= self.params.max_time

    def localize(self, attempts: int = 12) -> int | None:
        """Appearance-only localization; turns on the spot between failed attempts."""
        for _ in range(attempts):
            pano, feats = self._look()
            loc = self.localizer.localize(features=feats, descriptor=global_descriptor(pano))
            if loc.localized:
                self._act("localize", loc.node, None, 0.0, 0.0)
                return loc.node
            # a little turn shows the localizer a different part of the scene... and costs time
            self._act("localize", None, None, 0.0, 0.5)
            if self._out_of_time():
                break
        self.robot.set_velocity(0.0, 0.0)
        return None

    # ------------------------------------------------------------------ homing

    def _home(self, path: list[int], k: int, blocked: set) -> int:
        """Follow ``path`` from index ``k`` to its last node; returns the index reached."""
        p = self.params
        lost = yields = 0
        edge_start, edge_budget = self.t, self._budget(path, k)
        track = _Track()
        last_cmd = (0.0, 0.0)
        while True:
            if self._out_of_time():
                raise _EdgeFailed("out of time")
            _, feats = self._look()
            cmp = compare_views(feats, self.keyframe(path[k]), p.compare)
            if k < len(path) - 1:
                nxt = compare_views(feats, self.keyframe(path[k + 1]), p.compare)
                passed, track.ahead = node_passed(cmp, nxt, track.along, track.cycles,
                                                  track.ahead, p, track.driven,
                                                  self._min_driven(path, k))
                # a loop closure joins two views of one place: on to the other route at once
                closure = self.graph.edges[path[k], path[k + 1]].get("kind") == "loop_closure"
                if passed or (closure and nxt.usable):
                    # node k is behind: home on k + 1 from this very view
                    self.visited.append(path[k])
                    self._bumps = 0
                    k, cmp, track = k + 1, nxt, track.next_node()
                    edge_start, edge_budget = self.t, self._budget(path, k)
                    yields = 0
            target, last = path[k], k == len(path) - 1
            self._last_target = target
            if not cmp.usable:
                lost += 1
                if lost >= p.lost_cycles:
                    raise _Lost(f"{cmp.inliers} inliers to node {target}")
                # keep the last heading briefly, slowly: a person or a blur passes
                v = 0.5 * last_cmd[0] if lost <= p.coast_cycles else 0.0
                track.driven += max(v, 0.0) * p.dt
                self._act("lost", target, cmp, v, 0.0)
                continue
            lost = 0
            backward = self._backward(path, k)
            along, lateral = track.update(cmp, backward, p.smoothing, p.lateral_clip)
            # the goal is abeam or behind, and the robot is or has been near it (the error grows
            # again once it has driven past: the frame it stopped on may already be beyond)
            if last and track.cycles >= p.min_node_cycles and (
                (along < p.goal_along and min(cmp.error, self._best) < p.goal_near_error)
                or cmp.error < p.goal_error
            ):
                return k
            bearing = self._bump_bearing() if self._collided() else None
            if (bearing is not None and abs(bearing) > p.yield_bearing
                    and yields < p.max_yields and self.t - edge_start <= edge_budget):
                # hit from the side or behind (someone walked into the robot): the way ahead is
                # not blocked; stand still a moment and go on homing. A contact that stays
                # (the robot rubs along furniture) fails the edge after max_yields of these.
                yields += 1
                for _ in range(round(p.yield_wait / p.dt)):
                    self._act("yield", target, cmp, 0.0, 0.0)
                continue
            if self.t - edge_start > edge_budget or self._collided():
                # on the way from path[k - 1] to path[k]; before the first node is passed, the
                # robot is already heading out along the first edge
                edge = None
                if k > 0:
                    edge = (path[k - 1], path[k])
                elif len(path) > 1:
                    edge = (path[0], path[1])
                if edge is not None:
                    blocked.add(edge)
                raise _EdgeFailed(
                    f"edge {edge} " + ("collided" if self._collided() else "over its time budget")
                )
            heading = float(wrap_angle(self._heading_now(cmp.rotation)
                                       - (math.pi if backward else 0.0)))
            speed = p.cruise
            if last:
                speed = float(np.clip(p.approach_gain * cmp.error, p.min_speed, p.cruise))
            elif (nxt is not cmp and nxt.usable  # (nxt is cmp on the cycle a node is passed)
                  and abs(wrap_angle(cmp.rotation - nxt.rotation)) > p.corner_angle):
                # the route turns sharply at this node (the two keyframes' headings differ by
                # the difference of the compasses): slow into it as into a goal, or the robot
                # overshoots the corner before the next node takes over
                speed = float(np.clip(p.approach_gain * cmp.error, p.corner_speed, p.cruise))
            v, omega = follow_command(heading, lateral, speed, p)
            last_cmd = (v, omega)
            track.driven += v * p.dt
            self._act("follow" if not last else "converge", target, cmp, v, omega)
            if last and self._settled(cmp.error):
                return k

    def _min_driven(self, path: list[int], k: int) -> float:
        """Distance [m] to drive on node ``path[k]`` before it can be passed: half its edge."""
        if k == 0:
            return 0.0
        edge = self.graph.edges[path[k - 1], path[k]]
        if edge.get("kind") == "loop_closure":
            return 0.0
        return self.params.pass_fraction * float(edge.get("cost", 0.0))

    def _backward(self, path: list[int], k: int) -> bool:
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
            if self.graph.edges[a, b].get("kind") == "route":
                return b < a
        return False

    def _settled(self, error: float) -> bool:
        p = self.params
        if error < self._best - 1e-3:
            self._best, self._since = error, 0
        else:
            self._since += 1
        return self._best < p.settle_error and self._since >= p.settle_cycles

    def _budget(self, path: list[int], k: int) -> float:
        p = self.params
        if k == 0:
            return p.edge_time_min
        cost = self.graph.edges[path[k - 1], path[k]].get("cost", 1.0)
        return p.edge_time_min + p.edge_time_per_m * float(cost)

    def _collided(self) -> bool:
        check = getattr(self.robot, "collided", None)
        return bool(check()) if callable(check) else False

    def _relocalize_near(self, last: int, hops: int = 3) -> int | None:
        """After a failure, the robot is still near the node it was homing on: the node within
        ``hops`` of it whose keyframe matches best (at least ``localize.min_inliers``), or None.
        In a repetitive place (a corridor) this succeeds where global localization cannot
        tell the look-alikes apart."""
        near = nx.single_source_shortest_path_length(self.graph, last, cutoff=hops)
        _, feats = self._look()
        best, best_inliers = None, self.params.localize.min_inliers - 1
        for node in near:
            cmp = compare_views(feats, self.keyframe(node), self.params.compare)
            if cmp.inliers > best_inliers:
                best, best_inliers = node, cmp.inliers
        self._act("localize", best, None, 0.0, 0.0)
        return best

    def _back_off(self) -> None:
        """After a bump: move ``back_off`` metres away from it slowly, then wait ``bump_wait``
        seconds (a person walking into the robot or standing in the way moves on).

        Away is backward, unless the robot reports the bump behind it (``bump_bearing()``, a
        bumper ring; e.g. it reversed into something or a person walked into its back): then
        forward. Still touching after that, it tries the other way once.
        """
        p = self.params
        speed = 0.15
        bearing = self._bump_bearing()
        sign = 1.0 if bearing is not None and math.cos(bearing) < 0 else -1.0
        for _attempt in range(2):
            for _ in range(max(1, round(p.back_off / (speed * p.dt)))):
                self._act("back_off", None, None, sign * speed, 0.0)
            if not self._collided():
                break
            sign = -sign
        self._bumps += 1
        for _ in range(round(min(self._bumps, 3) * p.bump_wait / p.dt)):
            self._act("back_off", None, None, 0.0, 0.0)

    def _bump_bearing(self) -> float | None:
        check = getattr(self.robot, "bump_bearing", None)
        return check() if callable(check) else None

    def _dock(self, goal: int) -> None:
        """Close the last few centimetres to the goal: the converge phase stops on the
        along-route criterion, often 0.1-0.3 m off (ahead, behind or beside). The robot's
        offset from the goal keyframe by bearing parallax (keyframe frame, so turning does not
        disturb its running mean) says which way the goal lies; the robot turns toward it, or
        away when backing is the shorter turn, and creeps at ``dock_speed`` until the smoothed
        offset is below ``dock_offset``, stops improving over ``settle_cycles`` cycles of
        creeping, or ``dock_time`` is spent."""
        p = self.params
        mean: np.ndarray | None = None
        best, since, v = math.inf, 0, 0.0
        for _ in range(round(p.dock_time / p.dt)):
            _, feats = self._look()
            cmp = compare_views(feats, self.keyframe(goal), p.compare)
            if not cmp.usable or not cmp.offset.any():
                break
            mean = cmp.offset.copy() if mean is None else mean + p.smoothing * (cmp.offset - mean)
            size = float(np.hypot(*mean))
            if v != 0.0:  # progress counts while creeping: the turn toward the goal is noise
                if size < best - 1e-3:
                    best, since = size, 0
                else:
                    since += 1
            if size < p.dock_offset or since >= p.settle_cycles:
                break
            # toward -mean (keyframe frame) in the robot frame (its heading: the compass)
            ux, uy = toward_keyframe(mean, self._heading_now(cmp.rotation))
            angle = math.atan2(uy, ux)
            sign = 1.0
            if abs(angle) > math.pi / 2:  # the goal is behind: back up to it
                angle, sign = float(wrap_angle(angle - math.pi)), -1.0
            omega = float(np.clip(p.k_heading * angle, -p.drive.omega_max, p.drive.omega_max))
            v = sign * p.dock_speed if abs(angle) < math.radians(20.0) else 0.0
            self._act("dock", goal, cmp, v, omega)

    def _rival(self, goal: int) -> int | None:
        """The arrival check: a node that matches the view at the goal clearly better than the
        goal does while lying more than ``check_min_distance`` from it along the map (inliers
        fall with the distance to a keyframe), or None. Nodes up to ``check_radius`` away are
        compared; a loop closure joins two views of one place, so it counts no distance."""
        p = self.params
        near = nx.single_source_dijkstra_path_length(
            self.graph, goal, cutoff=p.check_radius,
            weight=lambda _a, _b, e: 0.0 if e.get("kind") == "loop_closure" else e["cost"],
        )  # fmt: skip
        far = [n for n, d in near.items() if d > p.check_min_distance]
        if not far:
            return None
        _, feats = self._look()
        at_goal = compare_views(feats, self.keyframe(goal), p.compare).inliers
        best, best_inliers = None, p.check_margin * at_goal
        for node in far:
            inliers = compare_views(feats, self.keyframe(node), p.compare).inliers
            if inliers > best_inliers:
                best, best_inliers = node, inliers
        return best

    def _align(self, goal: int) -> bool:
        """Turn on the spot until the compass against the goal is within ``heading_tolerance``.

        A view with too few inliers (a person in front of the camera) stops the turn; after
        ``lost_cycles`` of them in a row the goal's view counts as lost (False)."""
        p = self.params
        lost = 0
        for _ in range(int(4 * math.pi / (p.align_gain * p.heading_tolerance * p.dt)) + 20):
            _, feats = self._look()
            cmp = compare_views(feats, self.keyframe(goal), p.compare)
            if not cmp.usable:
                lost += 1
                if lost >= p.lost_cycles:
                    return False
                self._act("align", goal, cmp, 0.0, 0.0)
                continue
            lost = 0
            rotation = self._heading_now(cmp.rotation)
            if abs(rotation) < p.heading_tolerance:
                self._act("align", goal, cmp, 0.0, 0.0)
                return True
            omega = float(np.clip(-p.align_gain * rotation, -p.drive.omega_max,
                                  p.drive.omega_max))
            self._act("align", goal, cmp, 0.0, omega)
        return False

    # ------------------------------------------------------------------ the run

    def goto(self, goal: int | str) -> NavResult:
        """Go to ``goal`` (node id or label): localize, plan, follow, converge, align."""
        wall0 = time.perf_counter()
        goal_id = self.map.resolve(goal)
        p = self.params
        self.visited: list[int] = []
        blocked: set[tuple[int, int]] = set()
        replans = checks = 0
        start_node = None
        reason = ""
        reached = False
        self._last_target: int | None = None
        while True:
            node = self._relocalize_near(self._last_target) if self._last_target else None
            node = node if node is not None else self.localize()
            for _ in range(p.relocalize_attempts if node is None else 0):
                if self._out_of_time():
                    break
                for _ in range(round(p.relocalize_wait / p.dt)):  # let people walk on
                    self._act("localize", None, None, 0.0, 0.0)
                node = self.localize()
                if node is not None:
                    break
            if node is None:
                reason = "not localized"
                break
            start_node = node if start_node is None else start_node
            try:
                path = plan_path(self.graph, node, goal_id, blocked=blocked)
            except DegenerateInputError as exc:
                if not blocked:
                    reason = f"no path: {exc}"
                    break
                # every way round is blocked: the blockage may have moved (a person); try again
                blocked.clear()
                path = plan_path(self.graph, node, goal_id)
            self._best, self._since = math.inf, 0
            try:
                self._home(path, 0, blocked)
                self.visited.append(goal_id)
                if p.compare.steer_method == BEARINGS:
                    self._dock(goal_id)
                reached = self._align(goal_id)
                if not reached:  # the goal's view was lost while turning: not there after all
                    raise _Lost(f"heading alignment at node {goal_id} failed")
                rival = self._rival(goal_id) if checks < p.max_checks else None
                if rival is not None:
                    checks += 1
                    reached = False
                    self.visited.pop()
                    self._last_target = rival
                    raise _Lost(f"not at the goal: node {rival} matches the view better")
                reason = "reached"
                break
            except (_Lost, _EdgeFailed) as exc:
                self.robot.set_velocity(0.0, 0.0)
                if self._collided():
                    self._back_off()
                replans += 1
                reason = str(exc)
                if replans > p.max_replans or self._out_of_time():
                    reason = f"gave up after {replans - 1} re-plans: {exc}"
                    break
        self.robot.set_velocity(0.0, 0.0)
        return NavResult(
            reached=reached,
            reason=reason,
            goal=goal_id,
            start_node=start_node,
            visited=tuple(self.visited),
            replans=replans,
            blocked=tuple(sorted(blocked)),
            time=self.t,
            cycles=self.cycles,
            wall_time=time.perf_counter() - wall0,
            frames=self.frames,
        )
