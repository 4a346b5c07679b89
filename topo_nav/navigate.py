"""Repeat: go to a node of the map, homing from keyframe to keyframe with SSVS.

The navigator sees only what a real robot has: the panorama (``Robot.panorama``) and nothing of
the simulator. Each control cycle:

    panorama -> extract_features -> compare_views(current, keyframe of the target node)
             -> (u, rotation) -> drive_command -> robot.set_velocity -> robot.step(dt)

States and switches:

- **localize**: appearance-only localization (:class:`~topo_nav.localize.Localizer`) gives the
  start node; :func:`~topo_nav.plan.plan_path` plans to the goal, leaving out blocked edges.
- **follow**: home on the path's nodes in turn. The robot switches from node ``k`` to ``k + 1``
  (the *arrival criterion* of an intermediate node) as soon as either
  (a) the scale-error measure ``error`` against node ``k`` falls below ``pass_error``, or
  (b) node ``k + 1`` is usable and its ``error`` is already below node ``k``'s -- the robot is
  past ``k``, so there is no need to turn back to it.
- **converge** (the goal node): home until ``error < goal_error``, or until ``error`` has not
  improved for ``settle_cycles`` cycles while below ``settle_error`` (the noise floor).
- **align**: turn on the spot by the visual compass (the rotation vote's heading change) until
  ``|rotation| < heading_tolerance``.

Recovery: fewer than ``min_inliers`` for ``lost_cycles`` cycles -> stop, re-localize, re-plan;
an edge that takes longer than its budget (``edge_time_per_m`` x cost + ``edge_time_min``) or
on which the robot bumps into something (when the robot reports ``collided()``) is marked
blocked for this run, then re-localize and re-plan. At most ``max_replans`` re-plans.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from topo_nav.drive import DriveParams, drive_command
from topo_nav.errors import DegenerateInputError, InputError
from topo_nav.features import Features, extract_features
from topo_nav.keyframe import CompareParams, ViewComparison, compare_views
from topo_nav.localize import LocalizeParams, Localizer, global_descriptor
from topo_nav.map import TopoMap
from topo_nav.plan import plan_path
from topo_nav.robot import Robot


@dataclass(frozen=True)
class NavParams:
    """Control period, arrival criteria, recovery budgets.

    Attributes:
        dt: control period [s].
        pass_error: intermediate node reached below this scale-error measure.
        goal_error: goal reached below this.
        settle_error: at the goal, a stalled error below this counts as reached.
        settle_cycles: cycles without improvement before the goal counts as settled.
        heading_tolerance: final heading alignment tolerance [rad].
        align_gain: turn rate per radian of compass error [1/s].
        lost_cycles: cycles with too few inliers before re-localizing.
        edge_time_per_m: time budget of an edge per metre of its cost [s/m].
        edge_time_min: least time budget of an edge [s].
        max_replans: re-plans before giving up.
        max_time: total time budget [s] (robot time: sum of dt).
        compare: how views are compared with keyframes (law, vote threshold, min inliers).
        localize: localization thresholds.
        drive: homing vector to (v, omega).
    """

    dt: float = 0.2
    pass_error: float = 0.05
    goal_error: float = 0.012
    settle_error: float = 0.03
    settle_cycles: int = 15
    heading_tolerance: float = math.radians(3.0)
    align_gain: float = 1.5
    lost_cycles: int = 8
    edge_time_per_m: float = 20.0
    edge_time_min: float = 30.0
    max_replans: int = 6
    max_time: float = 900.0
    compare: CompareParams = field(default_factory=CompareParams)
    localize: LocalizeParams = field(default_factory=LocalizeParams)
    drive: DriveParams = field(default_factory=lambda: DriveParams(k_v=6.0, v_max=0.35))

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.goal_error > 0 and self.pass_error > self.goal_error):
            raise InputError(
                "expected dt > 0 and pass_error > goal_error > 0, got "
                f"dt={self.dt}, pass_error={self.pass_error}, goal_error={self.goal_error}"
            )


@dataclass(frozen=True)
class Cycle:
    """One control cycle, as the navigator saw it (for logs and trajectory files).

    Attributes:
        t: robot time since the start [s].
        phase: 'localize' | 'follow' | 'converge' | 'align' | 'lost'.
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


class _Lost(Exception):
    """Internal: too few inliers for too long."""


class _EdgeFailed(Exception):
    """Internal: an edge exceeded its budget or the robot collided on it."""


class Navigator:
    """Goes to map nodes with a robot that gives panoramas and takes velocities.

    Args:
        topomap: the taught map (read only).
        robot: any :class:`topo_nav.robot.Robot`.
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

    # ------------------------------------------------------------------ helpers

    def keyframe(self, node: int) -> Features:
        """The stored features of ``node`` (cached)."""
        if node not in self._keyframes:
            self._keyframes[node] = self.localizer.features(node)
        return self._keyframes[node]

    def _look(self) -> tuple[np.ndarray, Features]:
        pano = self.robot.panorama()
        return pano, extract_features(pano, self.params.compare.features)

    def _act(self, phase, target, cmp: ViewComparison | None, v: float, omega: float) -> None:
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
        """Home along ``path`` from index ``k`` to its last node; returns the index reached."""
        p = self.params
        lost = 0
        edge_start, edge_budget = self.t, self._budget(path, k)
        while True:
            if self._out_of_time():
                raise _EdgeFailed("out of time")
            target = path[k]
            _, feats = self._look()
            cmp = compare_views(feats, self.keyframe(target), p.compare)
            if not cmp.usable:
                lost += 1
                if lost >= p.lost_cycles:
                    raise _Lost(f"{cmp.inliers} inliers to node {target}")
                self._act("lost", target, cmp, 0.0, 0.0)
                continue
            lost = 0
            last = k == len(path) - 1
            if not last:
                nxt = compare_views(feats, self.keyframe(path[k + 1]), p.compare)
                if cmp.error < p.pass_error or (nxt.usable and nxt.error < cmp.error):
                    self.visited.append(target)
                    k += 1
                    edge_start, edge_budget = self.t, self._budget(path, k)
                    if k == len(path) - 1:
                        return k
                    continue
            elif cmp.error < p.goal_error:
                return k
            if self.t - edge_start > edge_budget or self._collided():
                edge = (path[k - 1], path[k]) if k > 0 else None
                if edge is not None:
                    blocked.add(edge)
                raise _EdgeFailed(
                    f"edge {edge} " + ("collided" if self._collided() else "over its time budget")
                )
            v, omega = drive_command(cmp.u, p.drive)
            self._act("follow" if not last else "converge", target, cmp, v, omega)
            if last and self._settled(cmp.error):
                return k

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

    def _align(self, goal: int) -> bool:
        p = self.params
        for _ in range(int(4 * math.pi / (p.align_gain * p.heading_tolerance * p.dt)) + 20):
            _, feats = self._look()
            cmp = compare_views(feats, self.keyframe(goal), p.compare)
            if not cmp.usable:
                return False
            if abs(cmp.rotation) < p.heading_tolerance:
                self._act("align", goal, cmp, 0.0, 0.0)
                return True
            omega = float(np.clip(-p.align_gain * cmp.rotation, -p.drive.omega_max,
                                  p.drive.omega_max))
            # never slower than what turns the remaining angle in a few cycles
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
        replans = 0
        start_node = None
        reason = ""
        reached = False
        while True:
            node = self.localize()
            if node is None:
                reason = "not localized"
                break
            start_node = node if start_node is None else start_node
            try:
                path = plan_path(self.graph, node, goal_id, blocked=blocked)
            except DegenerateInputError as exc:
                reason = f"no path: {exc}"
                break
            self._best, self._since = math.inf, 0
            try:
                self._home(path, 0, blocked)
                self.visited.append(goal_id)
                reached = self._align(goal_id)
                reason = "reached" if reached else "heading alignment failed"
                break
            except (_Lost, _EdgeFailed) as exc:
                self.robot.set_velocity(0.0, 0.0)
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
        )
