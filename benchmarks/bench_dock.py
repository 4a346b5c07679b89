"""Benchmark: where along the route line through the goal does the docking stop rule end?

Past the end of a route the bearing-parallax offset from the goal keyframe can stop growing
with the distance (random:11, the holdout case random11: near features on an obstacle to the
right drop out of the inliers 0.2-0.5 m beyond goal E0), and the stop rule of docking
(``topo_nav.nav.arrival.dock``) can then end there: align, "reached", 0.34 m off.

Teaches the holdout case's route as the sweep does (``sim.sweep.tasks.teach_case`` with the case of
``sim.sweep.suites.holdout()``, into a temporary map, or ``--map-out PATH``), or takes a map
(``--map MAP``: the world from its meta). Then, in a teleported SimRobot in the map's world
(teach light, no people, no camera effects), at spots on the route line through the goal
(its ground-truth pose and taught heading; ``--along`` offsets, ``--across`` to the left):

With ``--lighting PRESET`` the world is under other light than the teach run's (as
``topo-nav goto --lighting``); the goal's keyframe is the teach run's.

(a) the view at the spot with the taught heading, as ``Navigator.observe`` compares it with
    the goal keyframe (exposure matched as a whole to the goal, the navigator's view features):
    inliers, |offset| and its along-route component (the keyframe frame's x), the scale
    error, against the limit (``dock_offset`` x the scene's offset factor, ``STALL_OFFSET``
    times it for a stall) and the error threshold (``goal_near_error`` x the error factor),
    from ``scene_scale`` as ``Navigator.goto`` computes them;
(b) the stop rule held in place: ``--views`` views per spot (+-3 cm, the heading +-0.4 rad,
    drawn with a seeded generator) and ``--trials`` dockings from a fresh start, each cycle a
    view drawn from them and stepped through ``arrival.dock`` (the robot does not move: it
    creeps but makes no net progress). Per spot, the share of dockings that ended (handed
    over to align) and by which branch: the offset below the limit (limit), a stall below
    ``STALL_OFFSET`` x the limit (stall), out of time below it (time), views too weak to steer
    by (lost); and the share that failed (out of time above it: not at the goal). A fix of
    the stop rule should drive "ended" to 0 beyond 0.2 m and keep it near 1 at the goal.
    With them the scale error the stop rule weighs, the larger of two views in a row
    (median and 90th percentile over pairs of the spot's usable views).

Run: ``python benchmarks/bench_dock.py [--map MAP | --map-out PATH] [--case random11]
[--goal E0] [--along -0.4:0.5:0.1] [--across 0] [--lighting PRESET] [--views 20]
[--trials 300] [--seed 17] [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _timing  # noqa: F401  (thread settings before numpy)

#: The dithering of the robot held at a spot: position [m] and heading [rad], uniform +-.
JITTER_XY = 0.03
JITTER_TH = 0.4
#: The outcomes of a docking: handed over to align by one of four branches, or failed.
BRANCHES = ("limit", "stall", "time", "lost")


class PoseRobot:
    """The Robot protocol over a teleported SimRobot: panoramas at poses the benchmark sets;
    the commands do nothing. Counts the panoramas rendered."""

    def __init__(self, sim) -> None:
        self.sim = sim
        self.renders = 0

    def at(self, x: float, y: float, th: float) -> None:
        self.sim.teleport((x, y, th))

    def panorama(self):
        self.renders += 1
        return self.sim.panorama()

    def set_velocity(self, v: float, omega: float) -> None:
        pass

    def step(self, dt: float) -> None:
        pass


@dataclass(frozen=True)
class Spot:
    """One spot on the route line: the view there with the taught heading, the jittered
    views, and the dockings' outcomes (counts by branch, and "fail")."""

    along: float
    across: float
    free: bool
    view: object  # the ViewComparison with the goal at the spot
    views: tuple  # the jittered views
    outcomes: dict[str, int]


def teach_case(case_id: str, map_path: Path) -> tuple[int, float]:
    """Teach the holdout case ``case_id`` as the sweep does (``sim.sweep.tasks.teach_case``)
    and write the map to ``map_path``. Returns (nodes, wall time [s])."""
    from sim.sweep.suites import holdout
    from sim.sweep.tasks import teach_case as sweep_teach
    from topo_nav.errors import InputError

    cases = {c.id: c for c in holdout()}
    if case_id not in cases:
        raise InputError(f"expected a holdout case ({', '.join(cases)}), got {case_id!r}")
    taught = sweep_teach(cases[case_id])
    map_path.write_bytes(taught.map_bytes)
    return taught.nodes, taught.teach_wall_time


def _start_state(ctx):
    """A docking from a fresh start, as the goal stop begins it (``stepkit.at_goal``) on the
    last edge of a path to the goal."""
    from topo_nav.nav.phases import NavState
    from topo_nav.nav.stepkit import at_goal

    before = [n for n in ctx.graph.neighbors(ctx.goal)
              if ctx.edge(n, ctx.goal).get("kind") == "route"]  # fmt: skip
    path = (min(before), ctx.goal) if before else (ctx.goal,)
    return at_goal(NavState(path=path, k=len(path) - 1), ctx)


def dock_once(views, ctx, no_stall, s0, rng) -> str:
    """One docking held in place: each cycle a view drawn from ``views``, stepped through
    ``arrival.dock`` until it leaves docking. The outcome: a branch of :data:`BRANCHES` (the
    limit and the stall told apart by the same step without stalls, ``no_stall``), or
    "fail"."""
    from topo_nav.nav.arrival import dock
    from topo_nav.nav.phases import Observation, Phase
    from topo_nav.nav.steps import needs

    n_max = round(ctx.params.goal.dock_time / ctx.params.dt)
    s = s0
    for _ in range(n_max + 2):
        look = needs(s, ctx)
        view = views[rng.integers(len(views))] if look is not None else None
        obs = Observation(views={ctx.goal: view}) if view is not None else Observation()
        prev, (s, _cmd) = s, dock(s, obs, ctx)
        if s.phase is Phase.DOCK:
            continue
        if s.phase is not Phase.ALIGN:
            return "fail"
        if prev.count >= n_max:
            return "time"
        if not view.usable or not view.offset.any():
            return "lost"
        return "limit" if dock(prev, obs, no_stall)[0].phase is Phase.ALIGN else "stall"
    raise RuntimeError(f"docking did not end in {n_max + 2} cycles")


def dock_study(map_path: str | Path, goal: str, alongs: list[float], across: float,
               n_views: int, trials: int, seed: int,
               lighting: str | None = None) -> tuple[dict, list[Spot], int]:  # fmt: skip
    """The route-line views and the held dockings at each spot (see the module docstring),
    under the light ``lighting`` (a ``--lighting`` spec; None: the teach run's).
    Returns (the map's and the thresholds' figures, the spots, panoramas rendered).

    Raises:
        MapFileError: ``map_path`` is not a map.
        InputError: the map has no node ``goal``, or no ground-truth pose for it; a bad
            lighting spec.
    """
    import numpy as np

    from sim.conditions import parse_conditions, repeat_spec
    from sim.robot import SimRobot
    from sim.world import World, resolve_spec
    from topo_nav.errors import InputError
    from topo_nav.nav import phases
    from topo_nav.nav.arrival import STALL_OFFSET
    from topo_nav.nav.map import TopoMap
    from topo_nav.nav.navigate import Navigator
    from topo_nav.nav.params import NavParams
    from topo_nav.nav.phases import NavContext
    from topo_nav.nav.scene import scene_scale

    rng_views = np.random.default_rng([seed, 0])
    rng_trials = np.random.default_rng([seed, 1])
    with TopoMap.open(map_path, readonly=True) as tm:
        goal_id = tm.resolve(goal)
        info = tm.node(goal_id).info
        if info.gt_pose is None:
            raise InputError(f"{map_path}: node {goal_id} ({goal}) has no ground-truth pose "
                             "(a map taught in the simulator has them)")  # fmt: skip
        if "world" not in tm.meta:
            raise InputError(f"{map_path}: its meta names no world (not taught in the simulator)")
        gx, gy, gth = info.gt_pose
        ex, ey = math.cos(gth), math.sin(gth)  # along the route (the taught heading)
        lx, ly = -ey, ex  # to its left
        spec = repeat_spec(resolve_spec(tm.meta["world"]), parse_conditions(lighting=lighting),
                           (gx, gy), 0.0)  # fmt: skip
        with World(spec) as world:
            sim = SimRobot(world, (gx, gy, gth), None, seed=seed)
            try:
                robot = PoseRobot(sim)
                nav = Navigator(tm, robot, NavParams())
                # the goal of a run: its views are exposure-matched as a whole, as in goto
                nav._goal = goal_id
                scale = scene_scale(nav.graph, goal_id, nav.keyframe, nav.params.compare)
                ctx = NavContext(nav.graph, goal_id, nav.params, scale, nav.parallax)
                g = nav.params.goal
                no_stall = replace(ctx, params=replace(ctx.params, goal=replace(
                    g, settle_cycles=10**9)))  # fmt: skip
                s0 = _start_state(ctx)

                def look(x: float, y: float, th: float):
                    robot.at(x, y, th)
                    return nav.observe(phases.Look((goal_id,))).views[goal_id]

                spots = []
                for al in alongs:
                    x, y = gx + al * ex + across * lx, gy + al * ey + across * ly
                    view = look(x, y, gth)
                    views = []
                    for _ in range(n_views):
                        jx, jy = rng_views.uniform(-JITTER_XY, JITTER_XY, 2)
                        dth = rng_views.uniform(-JITTER_TH, JITTER_TH)
                        views.append(look(x + jx, y + jy, gth + dth))
                    outcomes = dict.fromkeys((*BRANCHES, "fail"), 0)
                    for _ in range(trials if views else 0):
                        outcomes[dock_once(views, ctx, no_stall, s0, rng_trials)] += 1
                    spots.append(Spot(al, across, world.is_free(x, y), view, tuple(views),
                                      outcomes))  # fmt: skip
            finally:
                sim.close()
        limit = g.dock_offset * scale.offset_factor
        figures = dict(
            world=tm.meta["world"], lighting=lighting, goal=goal_id, label=info.label,
            pose=(gx, gy, gth),
            nodes=len(tm), keyframe_features=len(nav.keyframe(goal_id)), limit=limit,
            stall_limit=STALL_OFFSET * limit,
            err_thr=g.goal_near_error * scale.error_factor,
            offset_per_m=scale.offset_per_m, error_per_m=scale.error_per_m,
            cycles=round(g.dock_time / nav.params.dt))  # fmt: skip
    return figures, spots, robot.renders


def _alongs(text: str) -> list[float]:
    """``"a:b:step"`` (inclusive) or ``"a,b,c"`` [m]."""
    if ":" in text:
        a, b, step = (float(v) for v in text.split(":"))
        if step <= 0:
            raise argparse.ArgumentTypeError(f"expected a step > 0, got {text!r}")
        n = math.floor((b - a) / step + 1e-6)
        return [round(a + k * step, 3) for k in range(n + 1)]
    return [float(v) for v in text.split(",")]


def report(figures: dict, spots: list[Spot], trials: int) -> None:
    import numpy as np

    f = figures
    lim, stall, thr = f["limit"], f["stall_limit"], f["err_thr"]
    light = f" under {f['lighting']}" if f["lighting"] else ""
    print(f"world {f['world']}{light}, goal node {f['goal']} ({f['label']}) of {f['nodes']} at "
          f"({f['pose'][0]:.3f}, {f['pose'][1]:.3f}, {f['pose'][2]:.4f}), "
          f"{f['keyframe_features']} keyframe features")  # fmt: skip
    per_m = "none" if f["offset_per_m"] is None else f"{f['offset_per_m']:.3f}"
    e_per_m = "none" if f["error_per_m"] is None else f"{f['error_per_m']:.3f}"
    print(f"offset limit {lim:.3f} (stall {stall:.3f}), error threshold {thr:.4f}; "
          f"offset per m {per_m}, error per m {e_per_m}; docking {f['cycles']} cycles")
    print("\n(a) the view with the taught heading on the route line (along > 0: past the goal)")
    print("  along  across  free  inliers  |offset|  along-off  error  "
          "<limit  <stall  error<thr")
    for sp in spots:
        v = sp.view
        off = float(np.hypot(*v.offset))
        flags = [v.usable and off < lim, v.usable and off < stall, v.usable and v.error < thr]
        print(f"  {sp.along:+.2f}  {sp.across:+.3f}  {'yes' if sp.free else 'no':>4}  "
              f"{v.inliers:>7}  {off:8.3f}  {float(v.offset[0]):+9.3f}  {v.error:5.3f}  "
              + "  ".join(f"{'yes' if x else '-':>6}" for x in flags[:2])
              + f"  {'yes' if flags[2] else '-':>9}"
              + ("" if v.usable else "  (not usable)"))  # fmt: skip
    print(f"\n(b) docking held at the spot: {trials} dockings of views drawn from the jittered "
          f"ones (+-{JITTER_XY:.2f} m, heading +-{JITTER_TH} rad)")
    print("  along  views usable  med |off|  med error  2 views: med  p90  ended    by: limit"
          "  stall   time   lost   failed")
    for sp in spots:
        n = sum(sp.outcomes.values())
        use = [v for v in sp.views if v.usable]
        med_off = float(np.median([np.hypot(*v.offset) for v in use])) if use else math.nan
        errs = np.array([v.error for v in use])
        med_err = float(np.median(errs)) if use else math.nan
        pairs = np.maximum.outer(errs, errs)[~np.eye(len(errs), dtype=bool)]
        two = np.percentile(pairs, [50, 90]) if pairs.size else (math.nan, math.nan)
        frac = {k: (c / n if n else math.nan) for k, c in sp.outcomes.items()}
        ended = sum(frac[k] for k in BRANCHES)
        print(f"  {sp.along:+.2f}  {len(sp.views):>5} {len(use):>6}  {med_off:9.3f}  "
              f"{med_err:9.3f}  {two[0]:12.3f} {two[1]:5.3f}  {ended:5.2f}       "
              + "  ".join(f"{frac[k]:5.2f}" for k in BRANCHES)
              + f"  {frac['fail']:7.2f}")  # fmt: skip


def main() -> None:
    from topo_nav.errors import InputError, TopoNavError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--map", default=None, help="a map taught in the simulator (meta: world)")
    src.add_argument("--map-out", default=None,
                     help="teach into this new map file (default: a temporary one)")
    ap.add_argument("--case", default="random11", help="the holdout case to teach")
    ap.add_argument("--goal", default="E0", help="the goal node: id or label")
    ap.add_argument("--along", type=_alongs, default=None,
                    help="spots along the route from the goal [m]: a:b:step or a,b,c "
                         "(default -0.4:0.5:0.1; --quick -0.3,0,0.2,0.4)")
    ap.add_argument("--across", type=float, default=0.0, help="the spots' offset to the left [m]")
    ap.add_argument("--lighting", default=None,
                    help="repeat under other light: a preset (low_sun, dusk, ...) or field=value")
    ap.add_argument("--views", type=int, default=None,
                    help="jittered views per spot (default 20; --quick 8)")
    ap.add_argument("--trials", type=int, default=None,
                    help="dockings per spot (default 300; --quick 100)")
    ap.add_argument("--seed", type=int, default=17, help="seed of the jitter and the draws")
    ap.add_argument("--quick", action="store_true", help="fewer spots, views and dockings")
    ap.add_argument("--threads", type=int, default=1, help="OpenCV/BLAS threads")
    a = ap.parse_args()
    alongs = a.along or ([-0.3, 0.0, 0.2, 0.4] if a.quick else _alongs("-0.4:0.5:0.1"))
    n_views = a.views if a.views is not None else (8 if a.quick else 20)
    trials = a.trials if a.trials is not None else (100 if a.quick else 300)
    if n_views < 1 or trials < 1:
        ap.error(f"expected --views and --trials >= 1, got {n_views} and {trials}")

    wall0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(prefix="bench-dock-") as tmp:
            map_path = Path(a.map) if a.map else Path(a.map_out or Path(tmp) / "map.db")
            if a.map is None:
                if map_path.exists():
                    raise InputError(f"--map-out {map_path}: the file exists (not overwritten)")
                if not map_path.parent.is_dir():
                    raise InputError(f"--map-out {map_path}: no such folder")
                nodes, teach_s = teach_case(a.case, map_path)
                print(f"taught holdout case {a.case} into {map_path}: {teach_s:.1f} s, "
                      f"{nodes} nodes")
            else:
                print(f"map {map_path}")
            figures, spots, renders = dock_study(map_path, a.goal, alongs, a.across, n_views,
                                                 trials, a.seed, a.lighting)  # fmt: skip
    except TopoNavError as exc:
        raise SystemExit(f"bench_dock.py: {type(exc).__name__}: {exc}") from None
    report(figures, spots, trials)
    wall = time.perf_counter() - wall0
    print(f"\npanoramas rendered at the spots: {renders}; wall time {wall:.1f} s")


if __name__ == "__main__":
    main()
