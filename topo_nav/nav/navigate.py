"""Repeat: go to a node of the map, following the taught route from keyframe to keyframe.

The navigator sees only what a real robot has: the panorama (``Robot.panorama``), and the
bumper if the robot has one (:class:`~topo_nav.nav.robot.Bumper`); nothing of the simulator.
:class:`Navigator` is the loop of a state machine (:mod:`topo_nav.nav.phases`, the pure steps
in :mod:`topo_nav.nav.steps`); each control cycle:

    state --needs--> Look (nodes to compare with, or localize)
          panorama -> extract_features -> compare_views / Localizer  -> Observation
          step(state, observation, context) -> (state, Command)
          robot.set_velocity(v, omega); robot.step(dt); on_cycle(Cycle)

Steering is classic teach and repeat: a keyframe was taken with the robot heading along the
route, so the visual compass (the rotation vote's heading change against the keyframe, accurate
to a few degrees) says how far the robot is turned off the route; the robot holds the taught
heading, turned toward the route by the smoothed lateral component of the direction to the
keyframe (:attr:`~topo_nav.nav.keyframe.ViewComparison.route_direction`,
:func:`~topo_nav.nav.steering.follow_command`). A single-view homing vector is too noisy to steer
by (~25-35 deg per view at 0.15-0.45 m, ``docs/teach.md``); its running mean only corrects the
lateral drift.

The phases, from localization through following, docking, alignment and the arrival check to
recovery from lost views and bumps, are listed with their transitions in
:mod:`topo_nav.nav.phases`; the parameters and why they have their values in
:mod:`topo_nav.nav.params` and ``docs/teach.md``.
"""

from __future__ import annotations

import math
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from topo_nav.homing.features import (
    Features,
    exposure_matched,
    exposure_matched_to,
    extract_features,
)
from topo_nav.homing.panorama import bearing_of_column, wrap_angle
from topo_nav.homing.viewfeatures import dim_view_features, view_params
from topo_nav.nav import phases
from topo_nav.nav.arrival import arrival_rival, check_nodes
from topo_nav.nav.floor import free_floor
from topo_nav.nav.keyframe import ViewComparison, compare_views, map_features
from topo_nav.nav.localize import Localizer, global_descriptor
from topo_nav.nav.map import TopoMap
from topo_nav.nav.params import FollowParams, GoalParams, NavParams, RecoveryParams
from topo_nav.nav.phases import NavContext, NavState, Observation
from topo_nav.nav.robot import BumpBearing, Bumper, FloorView, FrameLatency, Odometry, Robot
from topo_nav.nav.scene import parallax_strength, scene_scale
from topo_nav.nav.steering import follow_command, node_passed
from topo_nav.nav.steps import needs, step

__all__ = [
    "Cycle",
    "FollowParams",
    "GoalParams",
    "NavParams",
    "NavResult",
    "Navigator",
    "RecoveryParams",
    "follow_command",
    "node_passed",
]


@dataclass(frozen=True)
class Cycle:
    """One control cycle, as the navigator saw it (for logs, trajectory files, progress).

    Attributes:
        t: robot time since the start [s].
        phase: 'localize' | 'follow' | 'converge' | 'dock' | 'align' | 'lost' | 'back_off' |
            'yield' | 'detour' | 'retrace' | 'recheck' | 'carry'.
        target: node homed on.
        matches, inliers: of the current view against the target's keyframe.
        error: scale-error measure against the target.
        rotation: visual-compass heading change to the target's keyframe [rad].
        v, omega: command sent [m/s, rad/s].
        path_done: nodes of the current path reached (the goal counts once stopped at).
        path_length: nodes in the current path (0 before the first plan).
        view: the view against the target (None without one), for recordings.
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
    path_done: int = 0
    path_length: int = 0
    view: ViewComparison | None = None


@dataclass(frozen=True)
class NavResult:
    """Outcome of :meth:`Navigator.goto`.

    Attributes:
        reached: the navigator believes it is at the goal, aligned.
        reason: why it stopped ('reached', or what went wrong).
        goal: goal node id.
        start_node: node it localized at first (None if never localized).
        visited: nodes reached in order (intermediate and goal).
        blocked: edges it blocked during this run.
        replans: how many times it re-planned.
        cycles: control cycles run.
        time: robot time used [s].
        wall_time: wall-clock time [s].
        frames: panoramas processed (the cycles that looked; backing off and waiting do not).
    """

    reached: bool
    reason: str
    goal: int
    start_node: int | None
    visited: tuple[int, ...]
    blocked: tuple[tuple[int, int], ...]
    replans: int
    cycles: int
    time: float
    wall_time: float
    frames: int = 0


#: Half width of the sector a snapshot compares round a bump [rad], and the grey-level
#: difference that counts a pixel as changed (sensor noise stays below it).
SECTOR_HALF_WIDTH = math.pi / 4
CHANGED_LEVEL = 12


def sector_change(before: np.ndarray, after: np.ndarray, bearing: float | None) -> float:
    """Fraction of the pixels within :data:`SECTOR_HALF_WIDTH` of ``bearing`` (robot frame;
    None: all round) whose grey level changed by more than :data:`CHANGED_LEVEL` between two
    grey panoramas of one pose."""
    diff = np.abs(before.astype(np.int16) - after.astype(np.int16)) > CHANGED_LEVEL
    if bearing is None:
        return float(diff.mean())
    w = diff.shape[1]
    cols = np.arange(w)
    off = np.abs(wrap_angle(bearing_of_column(cols, w) - bearing))
    return float(diff[:, off <= SECTOR_HALF_WIDTH].mean())


#: A node's visual compass turns its thumbnail for the exposure control of this many frames.
COMPASS_FRAMES = 5


class Navigator:
    """Goes to map nodes with a robot that gives panoramas and takes velocities.

    Args:
        topomap: the taught map (read only).
        robot: any :class:`topo_nav.nav.robot.Robot`; a :class:`~topo_nav.nav.robot.Bumper`
            (and :class:`~topo_nav.nav.robot.BumpBearing`) bumps are handled,
            a :class:`~topo_nav.nav.robot.FrameLatency` late frame's compass is carried to now.
        params: navigation parameters.
        on_cycle: called after every control cycle with a :class:`Cycle`.
        on_view: called with every panorama looked at and its features (a recording).
    """

    def __init__(
        self,
        topomap: TopoMap,
        robot: Robot,
        params: NavParams | None = None,
        on_cycle: Callable[[Cycle], None] | None = None,
        on_view: Callable[[np.ndarray, Features], None] | None = None,
    ) -> None:
        self.map = topomap
        self.robot = robot
        params = params or NavParams()
        # views are extracted as the map's keyframes were (equalized or not)
        features = map_features(params.compare.features, topomap.meta)
        if features is not params.compare.features:
            params = replace(params, compare=replace(params.compare, features=features),
                             localize=replace(params.localize, feature_params=features))
        self.params = params
        # fainter key points than the keyframes' too: kept in a dim view, where they are the
        # keyframes' own dimmed below the threshold (homing.viewfeatures.dim_view_features)
        self._view_features = view_params(features, params.view_contrast)
        self._map_features: float | None = None  # median features a keyframe of the map
        self.on_cycle = on_cycle
        self.on_view = on_view
        self.localizer = Localizer.from_map(topomap, self.params.localize, preload=True)
        self.graph = topomap.graph()
        self._keyframes: dict[int, Features] = {}
        self._exposures: dict[int, float] = {}  # mean grey of a node's thumbnail
        self._map_exposure: float | None = None
        self._parallax: dict[tuple[int, int], float | None] = {}
        self._thumbnails: dict[int, np.ndarray] = {}
        # a node's last visual compass: (frame, rotation), to turn its thumbnail by
        self._compass: dict[int, tuple[int, float]] = {}
        self._goal: int | None = None  # of the run going on
        self._bumper = robot if isinstance(robot, Bumper) else None
        self._bearing = robot if isinstance(robot, BumpBearing) else None
        self._latency = robot if isinstance(robot, FrameLatency) else None
        self._odometry = robot if isinstance(robot, Odometry) else None
        self._floor_camera = robot.floor_camera() if isinstance(robot, FloorView) else None
        self.frames = 0  # panoramas processed
        self._last_crc: int | None = None  # of the last panorama: a stale frame repeats it
        self._turned = 0.0  # turns commanded since the last fresh panorama [rad]
        # the last fresh panorama's features, odometry and time (Observation.succession)
        self._fresh: tuple[Features, tuple[float, float, float] | None, float] | None = None
        self._snapshot: np.ndarray | None = None  # grey panorama of the last snapshot look
        # what carries over from one goto to the next: time, cycles, bumps in a row, last turn
        self.state = NavState()

    @property
    def t(self) -> float:
        """Robot time since the navigator was made [s]."""
        return self.state.t

    @property
    def cycles(self) -> int:
        """Control cycles run."""
        return self.state.cycles

    # ------------------------------------------------------------------ looking

    def keyframe(self, node: int) -> Features:
        """The stored features of ``node`` (cached)."""
        if node not in self._keyframes:
            self._keyframes[node] = self.localizer.features(node)
        return self._keyframes[node]

    def parallax(self, a: int, b: int) -> float | None:
        """How well the bearing parallax tells where the robot is along the route edge
        (a, b) (:func:`~topo_nav.nav.scene.parallax_strength`, cached); None off a route
        edge or without odometry poses (then the cost is not in metres)."""
        key = (min(a, b), max(a, b))
        if key not in self._parallax:
            edge, na, nb = self.graph.edges[key], self.graph.nodes[key[0]], self.graph.nodes[key[1]]
            metric = all(c in n for n in (na, nb) for c in ("x", "y"))
            self._parallax[key] = None if edge.get("kind") != "route" or not metric else (
                parallax_strength(self.keyframe(key[0]), self.keyframe(key[1]),
                                  float(edge.get("cost", 0.0)), self.params.compare))  # fmt: skip
        return self._parallax[key]

    def exposure(self, node: int | None) -> float:
        """The mean grey level of ``node``'s keyframe (its thumbnail's), or for None the median
        over the map's nodes: what a view is scaled to before it is compared with them."""
        if node is None:
            if self._map_exposure is None:
                self._map_exposure = float(np.median([self.exposure(n) for n in self.graph]))
            return self._map_exposure
        if node not in self._exposures:
            self._exposures[node] = float(self.thumbnail(node).mean())
        return self._exposures[node]

    def feature_count(self, node: int | None) -> float:
        """Features stored for ``node``'s keyframe, or for None the median over the map's
        nodes: what a view's strong key points are counted against (dim or not)."""
        if node is not None:
            return float(len(self.keyframe(node)))
        if self._map_features is None:
            self._map_features = float(np.median([n.n_features for n in self.map.nodes()]))
        return self._map_features

    def thumbnail(self, node: int) -> np.ndarray:
        """The grey thumbnail of ``node``'s keyframe (cached)."""
        if node not in self._thumbnails:
            self._thumbnails[node] = self.map.thumbnail(node)
        return self._thumbnails[node]

    def _exposed(self, pano: np.ndarray, node: int | None) -> np.ndarray:
        """The view as exposed for comparing with ``node`` (None: the map, localizing): scaled
        per sector to its thumbnail when its compass is fresh (seen in the last
        :data:`COMPASS_FRAMES` frames), else as a whole to its mean. The goal is always
        scaled as a whole: its stop and docking weigh small scale and bearing differences,
        which the sectors' smooth gain tilts (field3 in low sun: "reached" 0.50 m off with
        it, 0.10 m without)."""
        compass = self._compass.get(node) if node is not None and node != self._goal else None
        if compass is not None and self.frames - compass[0] <= COMPASS_FRAMES:
            return exposure_matched_to(pano, self.thumbnail(node), compass[1])
        return exposure_matched(pano, self.exposure(node))

    def observe(self, look: phases.Look | None) -> Observation:
        """Take what ``look`` asks for (a panorama, its features, the comparisons, the
        localization) and read the bumper."""
        collided = bool(self._bumper.collided()) if self._bumper is not None else False
        bearing = self._bearing.bump_bearing() if collided and self._bearing is not None \
            else None
        odometry = tuple(self._odometry.odometry()) if self._odometry is not None else None
        if look is None:
            return Observation(collided=collided, bump_bearing=bearing, odometry=odometry)
        self.frames += 1
        pano = self.robot.panorama()
        change = None
        floor = None  # the free floor round the robot, from a colour panorama
        if look.floor and self._floor_camera is not None and pano.ndim == 3:
            floor = free_floor(pano, self._floor_camera)
        if look.snapshot:
            grey = pano if pano.ndim == 2 else pano.mean(axis=2).astype(np.uint8)
            if self._snapshot is not None and self._snapshot.shape == grey.shape:
                change = sector_change(self._snapshot, grey, look.sector)
            self._snapshot = grey
            if not look.nodes and not look.localize:
                return Observation(collided=collided, bump_bearing=bearing, change=change,
                                   odometry=odometry, floor=floor)
        # a dropped or frozen frame: the very same image again (zlib.crc32 of 300 KB: ~0.1 ms)
        crc = zlib.crc32(np.ascontiguousarray(pano).data)
        stale, self._last_crc = crc == self._last_crc, crc
        commanded = self._turned  # since the last fresh frame
        if not stale:
            self._turned = 0.0
        latency = float(self._latency.latency) if self._latency is not None else 0.0
        image = pano
        if self.params.match_exposure:  # to the node homed on, else the map's (localizing)
            image = self._exposed(pano, look.nodes[0] if look.nodes else None)
        # the faint key points only in a dim view: in others they add little but noise (the
        # office with camera noise stopped 0.29 m off its goal, "reached", with them)
        reference = self.feature_count(look.nodes[0] if look.nodes else None)
        feats = dim_view_features(extract_features(image, self._view_features),
                                  self.params.compare.features, reference)  # fmt: skip
        if self.on_view is not None:
            self.on_view(pano, feats)
        succession = None
        if not stale:
            succession = self._succession(feats, odometry, commanded)
            self._fresh = (feats, odometry, self.state.t)
        views = {n: compare_views(feats, self.keyframe(n), self.params.compare)
                 for n in look.nodes}  # fmt: skip
        for n, v in views.items():
            if v.usable and not stale:
                self._compass[n] = (self.frames, v.rotation)
        localized = candidate = None
        candidates: tuple[tuple[int, int], ...] = ()
        if look.localize:
            loc = self.localizer.localize(features=feats, descriptor=global_descriptor(pano))
            localized = loc.node if loc.localized else None
            candidates = tuple((c.node, c.inliers) for c in loc.shortlist)
            if not loc.localized and loc.node is not None:
                candidate = loc.node
                views[candidate] = compare_views(feats, self.keyframe(candidate),
                                                 self.params.compare)  # fmt: skip
        return Observation(views, localized, collided, bearing, latency, stale, self._turned,
                           change, candidate, candidates, odometry, floor, succession)  # fmt: skip

    def _succession(self, feats: Features, odometry: tuple[float, float, float] | None,
                    commanded: float) -> phases.Succession | None:  # fmt: skip
        """This fresh frame's features against the last fresh frame's, and the turn since: by
        odometry, or ``commanded`` [rad] without it (None for the first frame)."""
        if self._fresh is None:
            return None
        last, odo, t = self._fresh
        turn = commanded if odometry is None or odo is None else \
            float(wrap_angle(odometry[2] - odo[2]))
        cmp = compare_views(feats, last, self.params.compare)
        return phases.Succession(cmp.rotation, cmp.inliers, cmp.usable, turn, self.state.t - t)

    def arrival_rival(self, goal: int) -> int | None:
        """The arrival check at ``goal`` from the current view: a node that matches clearly
        better while lying more than ``check_min_distance`` from it, or None (no step)."""
        ctx = NavContext(self.graph, goal, self.params)
        nodes = check_nodes(NavState(), ctx)
        if not nodes:
            return None
        obs = self.observe(phases.Look((goal, *nodes)))
        return arrival_rival(obs.views, goal, nodes, self.params.goal.check_margin)

    # ------------------------------------------------------------------ acting

    def _command(self, cmd: phases.Command, s: NavState) -> None:
        self.robot.set_velocity(cmd.v, cmd.omega)
        if not cmd.wait:
            return
        self.robot.step(self.params.dt)
        self._turned += cmd.omega * self.params.dt
        if self.on_cycle is not None:
            view: ViewComparison | None = cmd.view
            done, length = s.progress()
            self.on_cycle(
                Cycle(
                    t=s.t,
                    phase=cmd.label,
                    target=cmd.target,
                    matches=view.matches if view else 0,
                    inliers=view.inliers if view else 0,
                    error=view.error if view else float("nan"),
                    rotation=view.rotation if view else float("nan"),
                    v=cmd.v,
                    omega=cmd.omega,
                    path_done=done,
                    path_length=length,
                    view=view,
                )
            )

    # ------------------------------------------------------------------ the run

    def goto(self, goal: int | str) -> NavResult:
        """Go to ``goal`` (node id or label): localize, plan, follow, dock, align, check."""
        wall0 = time.perf_counter()
        goal_id = self.map.resolve(goal)
        self._goal = goal_id
        scale = scene_scale(self.graph, goal_id, self.keyframe, self.params.compare)
        ctx = NavContext(self.graph, goal_id, self.params, scale, self.parallax)
        prev = self.state
        s = NavState(t=prev.t, cycles=prev.cycles, omega=prev.omega, bumps=prev.bumps)
        while not s.phase.terminal:
            obs = self.observe(needs(s, ctx))
            s, cmd = step(s, obs, ctx)
            self.state = s
            if cmd is not None:
                self._command(cmd, s)
        self.robot.set_velocity(0.0, 0.0)
        return NavResult(
            reached=s.reached,
            reason=s.reason,
            goal=goal_id,
            start_node=s.start_node,
            visited=s.visited,
            replans=s.replans,
            blocked=tuple(sorted(s.blocked)),
            time=s.t,
            cycles=s.cycles,
            wall_time=time.perf_counter() - wall0,
            frames=self.frames,
        )
