"""Teach and repeat in simulation: the scripted driver, and goto runs evaluated on ground truth.

The scripted driver stands in for a person with a joystick: it sees the true pose (as a person
sees the room) and follows the waypoints with pure pursuit. The :class:`topo_nav.nav.teach.Teacher`
it feeds gets only panoramas and wheel odometry; ground truth is stored in the map for
evaluation only.

A goto run gives the navigator a :class:`sim.robot.SimRobot` wrapped so that it exposes no pose
at all (:class:`sim.blind.BlindRobot`); the trajectory and the success figures are computed
here, from the simulator's ground truth, after the navigator has decided on its own that it
arrived.
"""

from __future__ import annotations

import csv
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np

from sim.blind import blind
from sim.conditions import Conditions, Stage, check_kidnap_poses, repeat_spec
from sim.people import random_people
from sim.robot import RobotParams, SimRobot, read_geometry
from sim.world import World, resolve_spec
from topo_nav.checks import POSITIVE, POSITIVE_ANGLE, checked
from topo_nav.errors import InputError
from topo_nav.homing.drive import Pose, turn_and_drive
from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav.map import TopoMap
from topo_nav.nav.navigate import Cycle, Navigator, NavParams
from topo_nav.nav.teach import Teacher, TeachParams

Progress = Callable[[int, int, str], None]


# --------------------------------------------------------------------------- the driver


@dataclass(frozen=True)
@checked
class DriverParams:
    """Pure pursuit of the scripted teach driver.

    Attributes:
        speed: cruise speed [m/s].
        lookahead: pursuit distance along the route [m].
        k_omega: turn rate per radian of heading error [1/s].
        turn_in_place: above this heading error it only turns [rad].
        goal_tolerance: the route is done within this distance of its last waypoint [m].
        dt: control period [s].
    """

    speed: Annotated[float, POSITIVE, "m/s"] = 0.25
    lookahead: Annotated[float, POSITIVE, "m"] = 0.35
    k_omega: Annotated[float, POSITIVE, "1/s"] = 2.0
    turn_in_place: Annotated[float, POSITIVE_ANGLE, "rad"] = math.radians(50.0)
    goal_tolerance: Annotated[float, POSITIVE, "m"] = 0.08
    dt: Annotated[float, POSITIVE, "s"] = 0.2


def parse_route(text: str) -> list[tuple[float, float]]:
    """Parse ``"x,y;x,y;..."`` [m] into waypoints.

    Raises:
        InputError: not at least two ``x,y`` pairs of numbers.
    """
    points = []
    for k, part in enumerate(p for p in text.split(";") if p.strip()):
        xy = part.split(",")
        try:
            if len(xy) != 2:
                raise ValueError
            points.append((float(xy[0]), float(xy[1])))
        except ValueError:
            raise InputError(f"route point {k + 1}: expected 'x,y' numbers, got {part!r}") from None
    if len(points) < 2:
        raise InputError(f"expected a route of at least 2 points 'x,y;x,y', got {text!r}")
    return points


def _lookahead_point(route: np.ndarray, pos: np.ndarray, seg: int, lookahead: float):
    """Advance along the polyline: the segment index and the pursuit point."""
    while seg < len(route) - 2 and np.hypot(*(route[seg + 1] - pos)) < lookahead:
        seg += 1
    a, b = route[seg], route[seg + 1]
    ab = b - a
    t = np.clip(np.dot(pos - a, ab) / max(np.dot(ab, ab), 1e-12), 0.0, 1.0)
    foot = a + t * ab
    remaining = np.hypot(*(b - foot))
    if remaining >= lookahead or seg == len(route) - 2:
        return seg, foot + ab / max(np.hypot(*ab), 1e-12) * min(lookahead, remaining)
    return seg, b


def drive_route(
    robot: SimRobot,
    route: Sequence[tuple[float, float]],
    params: DriverParams | None = None,
    on_cycle: Callable[[], None] | None = None,
    max_time: float = 1800.0,
) -> float:
    """Drive the robot along ``route`` with pure pursuit on the true pose; returns the time [s].

    ``on_cycle`` is called after every control cycle (the teacher looks then).
    """
    p = params or DriverParams()
    pts = np.asarray(route, dtype=np.float64)
    seg, t = 0, 0.0
    while t < max_time:
        x, y, th = robot.ground_truth_pose()
        pos = np.array([x, y])
        if seg >= len(pts) - 2 and np.hypot(*(pts[-1] - pos)) < p.goal_tolerance:
            break
        seg, target = _lookahead_point(pts, pos, seg, p.lookahead)
        alpha = float(wrap_angle(math.atan2(target[1] - y, target[0] - x) - th))
        v, omega = turn_and_drive(alpha, p.speed, p.k_omega, p.turn_in_place)
        dist = np.hypot(*(pts[-1] - pos)) if seg >= len(pts) - 2 else math.inf
        v = min(v, 1.5 * dist) if dist < math.inf else v
        robot.set_velocity(v, omega)
        robot.step(p.dt)
        t += p.dt
        if on_cycle is not None:
            on_cycle()
    robot.set_velocity(0.0, 0.0)
    return t


# --------------------------------------------------------------------------- teach


@dataclass(frozen=True)
class TeachResult:
    """Summary of one taught route.

    Attributes:
        map_path: the map written.
        route_id: id of the route in the map.
        nodes: ids of the nodes written, in order.
        closures: (new node, existing node) loop-closure edges added.
        length: driven length [m] (ground truth).
        sim_time: simulated time [s].
        wall_time: wall-clock time [s].
    """

    map_path: Path
    route_id: int
    nodes: tuple[int, ...]
    closures: tuple[tuple[int, int], ...]
    length: float
    sim_time: float
    wall_time: float


def teach_route(
    world_spec: str,
    route: Sequence[tuple[float, float]] | str,
    map_path: str | Path,
    *,
    append: bool = False,
    label_start: str | None = None,
    label_end: str | None = None,
    seed: int = 0,
    params: TeachParams | None = None,
    driver: DriverParams | None = None,
    robot_params: RobotParams | None = None,
    progress: Progress | None = None,
    observer: Callable | None = None,  # observer(panorama, event, odometry, gt) per look
) -> TeachResult:
    """Drive a route in a simulated world and write its keyframes into a map.

    Args:
        world_spec: bundled world name, world file, or ``random:SEED``.
        route: waypoints [(x, y)] [m], ``"x,y;x,y"``, or ``"random:N"`` (N random waypoints
            from ``seed`` through the world's free space).
        map_path: the map file; created unless ``append``.
        append: add the route to an existing map (loop closures join it to the old routes).
        label_start, label_end: labels of the route's first and last nodes.
        seed: seed of the random route and of the odometry noise.
        params: keyframe and loop-closure thresholds.
        driver: the scripted driver.
        robot_params: the simulated robot.
        progress: ``progress(done, total, label)`` with the route fraction in per mille.
    """
    wall0 = time.perf_counter()
    map_path = Path(map_path)
    rng = np.random.default_rng(seed)
    with World.from_spec(world_spec) as world:
        waypoints = _route_waypoints(world, route, rng)
        start_heading = math.atan2(waypoints[1][1] - waypoints[0][1],
                                   waypoints[1][0] - waypoints[0][0])
        if not world.is_free(*waypoints[0]):
            raise InputError(f"route start {waypoints[0]} is not free space in {world_spec}")
        if append:
            topomap = TopoMap.open(map_path)
            spec_there = topomap.meta.get("world")
            if spec_there is not None and spec_there != str(world_spec):
                topomap.close()
                raise InputError(
                    f"{map_path}: taught in world {spec_there!r}, cannot append a route in "
                    f"{world_spec!r}"
                )
        else:
            topomap = TopoMap.create(map_path, {"world": str(world_spec), "camera": {
                "model": "cylindrical", "width": world.camera.width,
                "height": world.camera.height}})
        with topomap:
            robot = SimRobot(world, (*waypoints[0], start_heading), robot_params, seed=seed)
            teacher = Teacher(topomap, params)
            route_id = teacher.start_route()
            nodes: list[int] = []
            closures: list[tuple[int, int]] = []
            total = _polyline_length(np.asarray(waypoints))
            driven = [0.0]
            last_xy = [robot.ground_truth_pose()[:2]]

            def look(force: bool = False, label: str | None = None) -> None:
                gt = robot.ground_truth_pose()
                driven[0] += math.hypot(gt[0] - last_xy[0][0], gt[1] - last_xy[0][1])
                last_xy[0] = gt[:2]
                pano, odom = robot.panorama(), robot.odometry()
                ev = teacher.observe(pano, odom, gt, force=force, label=label)
                if observer is not None:  # a recording (sim/recorded.py)
                    observer(pano, ev, odom, gt)
                if ev.node is not None and not ev.moved:
                    nodes.append(ev.node)
                    closures.extend((ev.node, c) for c in ev.closures)
                if progress is not None:
                    progress(min(1000, int(1000 * driven[0] / max(total, 1e-9))), 1000,
                             f"{len(nodes)} nodes")

            look(force=True, label=label_start)
            sim_time = drive_route(robot, waypoints, driver, on_cycle=look)
            look(force=True, label=label_end)
    return TeachResult(map_path, route_id, tuple(nodes), tuple(closures), driven[0], sim_time,
                       time.perf_counter() - wall0)


def _polyline_length(pts: np.ndarray) -> float:
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0


def random_route_size(text: str, what: str) -> int | None:
    """N of a ``random:N`` route spec (None for waypoints); :class:`InputError` naming ``what``
    when N is not an integer."""
    if not text.startswith("random:"):
        return None
    try:
        return int(text.split(":", 1)[1])
    except ValueError:
        raise InputError(f"{what}: expected random:N with N an integer, got {text!r}") from None


def _route_waypoints(world: World, route, rng) -> list[tuple[float, float]]:
    if isinstance(route, str):
        n = random_route_size(route, "--route")
        if n is not None:
            return world.random_route(n, rng)
        route = parse_route(route)
    pts = [(float(x), float(y)) for x, y in route]
    # join the given waypoints by collision-free paths, as a person driving would
    out = [pts[0]]
    for a, b in itertools.pairwise(pts):
        out.extend(tuple(q) for q in world.plan_path(a, b)[1:])
    return out


# --------------------------------------------------------------------------- repeat


@dataclass(frozen=True)
class GotoResult:
    """A goto run, judged on ground truth.

    Attributes:
        success: within ``pos_tol`` and ``heading_tol`` of the target node's recorded pose.
        reached: the navigator's own verdict.
        reason: the navigator's reason for stopping.
        target: target node id; target_label its label.
        final_pose: true final pose (x, y, theta).
        position_error: [m]; heading_error: [rad] against the target node's recorded pose.
        path_length: true driven length [m]; shortest: length of the shortest collision-free
            path from start to goal in the world's free space [m] (straight line if none).
        spl: success weighted by (shortest / max(shortest, driven)).
        nodes_visited, replans, sim_time [s], wall_time [s], cycles.
        trail: the true poses (x [m], y [m], theta [rad]) driven, at the start and after every
            control cycle (not in :meth:`to_json`).
        phases: each cycle's label (``Cycle.phase``: 'follow', 'dock', 'detour', ...), in
            order: ``trail[i + 1]`` is where cycle ``i`` ended (not in :meth:`to_json`).
        cycle_rate: panoramas the navigator processed per second of wall time, render and
            everything else of the run included [Hz] (cycles that only back off or wait are
            cheaper and not counted as frames, their time is).
        false_success: the navigator said it reached, but ground truth is not within the
            tolerances.
        bumps: times the robot started touching something (rising edges of ``collided()``).
        kidnaps: the kidnappings done: ``{"time": s, "from": [x, y, theta], "to": [...]}``.
        conditions: the conditions of the run (:meth:`sim.conditions.Conditions.to_json`).
    """

    success: bool
    reached: bool
    reason: str
    target: int
    target_label: str | None
    start_pose: Pose
    final_pose: Pose
    position_error: float
    heading_error: float
    path_length: float
    shortest: float
    spl: float
    nodes_visited: tuple[int, ...]
    replans: int
    blocked: tuple[tuple[int, int], ...]
    sim_time: float
    wall_time: float
    cycles: int
    cycle_rate: float
    trail: tuple[Pose, ...] = ()
    phases: tuple[str, ...] = ()
    false_success: bool = False
    bumps: int = 0
    kidnaps: tuple[dict, ...] = ()
    conditions: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = dict(vars(self))
        del d["trail"], d["phases"]
        d["heading_error_deg"] = math.degrees(self.heading_error)
        d["nodes_visited"] = list(self.nodes_visited)
        d["blocked"] = [list(e) for e in self.blocked]
        d["kidnaps"] = list(self.kidnaps)
        return d


@dataclass(frozen=True)
class GotoOptions:
    """Options of a simulated goto run.

    Attributes:
        start: start pose (x, y, theta); default the pose of the map's first node.
        people: moving people added to the world.
        seed: seed of the people and of the odometry noise.
        pos_tol: success radius [m]; heading_tol: success heading tolerance [rad].
        trajectory: CSV file with one row per control cycle.
        odometry: let the navigator have wheel odometry (default, as a real robot's wheel
            encoders; :mod:`topo_nav.nav.anchor` and :mod:`topo_nav.nav.retrace` use it).
        pipelined: the camera renders the next frame while the navigator processes the last
            one (:class:`sim.robot.SimRobot`, one control period of latency, as a real
            camera); False (default) renders each frame on demand, at the current pose.
        conditions: what differs from the teach run (:class:`sim.conditions.Conditions`:
            lighting, kidnappings, obstacles, camera effects), in the repeat world only.
    """

    start: Pose | None = None
    people: int = 0
    seed: int = 0
    pos_tol: float = 0.25
    heading_tol: float = math.radians(15.0)
    trajectory: Path | None = None
    odometry: bool = True
    pipelined: bool = False
    nav: NavParams = field(default_factory=NavParams)
    robot: RobotParams | None = None
    conditions: Conditions = field(default_factory=Conditions)
    rerun: Any = None  # a topo_nav.viz.rerun_log.RunRecording to log to (sim/recorded.py)


def goto(
    map_path: str | Path,
    target: int | str,
    world_spec: str | None = None,
    options: GotoOptions | None = None,
    progress: Progress | None = None,
) -> GotoResult:
    """Go to ``target`` in simulation with the navigator, and judge the run on ground truth.

    Args:
        map_path: a taught map.
        target: node id or label.
        world_spec: the world; default the one the map was taught in.
        options: start pose, people, seed, tolerances, trajectory file.
        progress: ``progress(nodes reached, nodes in the path, phase)`` after every cycle
            (the current path: a re-plan starts a new one; ``(0, 0, ...)`` before the first).
    """
    o = options or GotoOptions()
    wall0 = time.perf_counter()
    with TopoMap.open(map_path, readonly=True) as topomap:
        goal = topomap.resolve(target)
        goal_info = topomap.node(goal).info
        spec_name = world_spec or topomap.meta.get("world")
        if spec_name is None:
            raise InputError(f"{map_path}: the map records no world; pass --world")
        if goal_info.gt_pose is None:
            raise InputError(f"{map_path}: node {goal} has no recorded pose to judge against")
        first = topomap.nodes()[0]
        start = o.start if o.start is not None else first.gt_pose
        cond = o.conditions
        spec = repeat_spec(resolve_spec(spec_name), cond, start, read_geometry().radius)
        if o.people:
            with World(spec) as plain:
                people = random_people(plain, o.people, np.random.default_rng(o.seed))
            spec = replace(spec, people=tuple(spec.people) + people)
        with World(spec) as world:
            if not world.is_free(start[0], start[1]):
                raise InputError(f"start {start[:2]} is not free space in {spec_name}")
            check_kidnap_poses(world, cond)
            robot = SimRobot(world, start, o.robot, seed=o.seed, pipelined=o.pipelined,
                             effects=cond.camera)
            nodes_xy = [n.gt_pose[:2] for n in topomap.nodes() if n.gt_pose is not None]
            stage = Stage(robot, cond, nodes_xy, o.seed)
            rows: list[tuple] = []
            trail = [robot.ground_truth_pose()]
            labels: list[str] = []

            def on_cycle(c: Cycle) -> None:
                gt = robot.ground_truth_pose()
                trail.append(gt)
                labels.append(c.phase)
                rows.append((round(c.t, 3), *(round(v, 4) for v in gt), c.target, c.phase,
                             c.matches, c.inliers, round(c.v, 4), round(c.omega, 4),
                             round(c.error, 4), round(c.rotation, 4)))
                if progress is not None:
                    progress(c.path_done, c.path_length, c.phase)
                if o.rerun is not None:
                    o.rerun.cycle(c, truth=gt)

            nav = Navigator(topomap, blind(robot, o.odometry, stage.after_step), o.nav,
                            on_cycle, on_view=None if o.rerun is None else o.rerun.view)
            try:
                res = nav.goto(goal)
            finally:
                robot.close()
            final = robot.ground_truth_pose()
            shortest = _shortest_path(world, start[:2], goal_info.gt_pose[:2])
    if o.trajectory is not None:
        _write_trajectory(Path(o.trajectory), rows)
    gx, gy, gth = goal_info.gt_pose
    pos_err = math.hypot(final[0] - gx, final[1] - gy)
    head_err = abs(float(wrap_angle(final[2] - gth)))
    xy = np.array([t[:2] for t in trail])
    driven = _polyline_length(xy)
    success = pos_err <= o.pos_tol and head_err <= o.heading_tol
    spl = float(success) * shortest / max(shortest, driven, 1e-9)
    return GotoResult(
        success=success, reached=res.reached, reason=res.reason, target=goal,
        target_label=goal_info.label, start_pose=tuple(start), final_pose=final,
        position_error=pos_err, heading_error=head_err, path_length=driven, shortest=shortest,
        spl=spl, nodes_visited=res.visited, replans=res.replans, blocked=res.blocked,
        sim_time=res.time, wall_time=time.perf_counter() - wall0, cycles=res.cycles,
        cycle_rate=res.frames / max(res.wall_time, 1e-9), trail=tuple(trail),
        phases=tuple(labels),
        false_success=res.reached and not success, bumps=stage.bumps,
        kidnaps=tuple(stage.kidnaps), conditions=cond.to_json(),
    )  # fmt: skip


def _shortest_path(world: World, start, goal) -> float:
    """Length of the free-space path from start to goal [m], the SPL's reference."""
    try:
        return _polyline_length(np.asarray(world.plan_path(start, goal, margin=0.0)))
    except InputError:  # an end inside the inflated obstacles: fall back to the straight line
        return math.hypot(goal[0] - start[0], goal[1] - start[1])


TRAJECTORY_COLUMNS = ("time", "x", "y", "theta", "target_node", "phase", "matches", "inliers",
                      "v", "omega", "error", "compass")


def _write_trajectory(path: Path, rows: list[tuple]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(TRAJECTORY_COLUMNS)
        w.writerows(rows)
    tmp.replace(path)


# --------------------------------------------------------------------------- regression cases


@dataclass(frozen=True)
class RouteCase:
    """One teach-and-repeat regression case: teach one or more routes, then go somewhere.

    Route ``i`` is taught with labels ``S{i}`` (start) and ``E{i}`` (end); routes after the
    first are appended, so loop closure must join them for a goal on a later route.

    Attributes:
        name: case name (test id).
        world: world spec.
        routes: route specs (``"x,y;x,y"`` or ``"random:N"``), taught in order.
        target: label (or node id) to go to; default the last route's end.
        start_offset: (lateral [m], turn [rad]) off the first node's recorded pose: the robot
            starts that far to the left of it (to the right if that is not free) and turned.
        people: moving people during the goto run.
        seed: seed of the random routes, the odometry noise and the people.
    """

    name: str
    world: str
    routes: tuple[str, ...]
    target: str | None = None
    start_offset: tuple[float, float] = (0.0, 0.0)
    people: int = 0
    seed: int = 0


def offset_start(map_path: str | Path, world_spec: str, lateral: float,
                 turn: float) -> Pose | None:  # fmt: skip
    """A start pose ``lateral`` [m] to the left of the map's first node (to its right if the
    left is not free space) and turned by ``turn`` [rad]; None when both are 0 (the first node's
    own pose)."""
    if not (lateral or turn):
        return None
    with TopoMap.open(map_path, readonly=True) as m:
        x, y, th = m.nodes()[0].gt_pose
    with World.from_spec(world_spec) as world:
        for side in (1.0, -1.0):
            sx, sy = x - side * lateral * math.sin(th), y + side * lateral * math.cos(th)
            if world.is_free(sx, sy):
                break
    return (sx, sy, float(wrap_angle(th + turn)))


def run_case(
    case: RouteCase,
    workdir: str | Path,
    nav: NavParams | None = None,
    teach: TeachParams | None = None,
    **goto_options,
) -> tuple[tuple[TeachResult, ...], GotoResult]:
    """Teach the case's routes into ``workdir/<name>.db`` (a fresh map) and run the goto.

    ``goto_options`` are more :class:`GotoOptions` fields (``trajectory``, ``odometry``,
    ``pipelined``, ...)."""
    map_path = Path(workdir) / f"{case.name}.db"
    for suffix in ("", "-wal", "-shm"):
        Path(str(map_path) + suffix).unlink(missing_ok=True)
    taught = tuple(
        teach_route(case.world, route, map_path, append=i > 0, label_start=f"S{i}",
                    label_end=f"E{i}", seed=case.seed + i, params=teach)
        for i, route in enumerate(case.routes)
    )  # fmt: skip
    start = offset_start(map_path, case.world, *case.start_offset)
    target = case.target or f"E{len(case.routes) - 1}"
    opts = GotoOptions(start=start, people=case.people, seed=case.seed, nav=nav or NavParams(),
                       **goto_options)
    return taught, goto(map_path, target, options=opts)
