"""The paper's simulation study (its Figs. 4-7) in the point-landmark world, as files.

:func:`run_study` writes PNG figures, ``study.json`` (every figure, the seed and the parameters)
and ``study.md`` (tables, the paper's values next to ours where the paper gives them):

1. Fig. 4 -- trajectories of every law from one start to home, gains tuned programmatically
   (:func:`tune_gain`, a bracket-and-bisect search on the gain) so that every law takes about
   ``target_iters`` iterations in the noise-free world; the scale, bearing and combined error
   fields around home.
2. Fig. 5 -- normalised errors (scale, bearing, distance to home, each divided by its start
   value) against iteration, one panel per law, with the slope and R^2 of a straight-line fit of
   ``log(distance)`` (R^2 near 1: exponential convergence).
3. Fig. 6 -- SSVS with unit distances assumed against true distances over ``n_envs`` seeded
   random worlds, same start and home; each gain tuned once, on the Fig. 4 world, to the same
   iteration count; mean travelled distance and mean absolute curvature.
4. Fig. 7 -- home at the room centre, heading unchanged, over a grid of cell size
   ``room width / grid_cells``: the smallest bearing threshold for which 100 %, 70 %, 50 % of the
   landmarks are inliers of the pure-rotation hypothesis, and the outlier ratio at fixed
   thresholds (0.5, 1.0, 1.5 rad). ``rho`` is the vote peak of
   :func:`topo_nav.homing.outliers.reject_outliers` (its peak does not depend on the threshold); the
   outlier ratios are those of ``reject_outliers`` at each threshold.

Geometry: that of :mod:`topo_nav.paper.pointworld` (80 m x 60 m room, home (20, 0), start (-18, 12),
39.85 m apart). Errors: relative scale error norm ``|(s - s*)/s*|`` [-], bearing error norm
``|wrap(beta - beta*)|`` [rad], combined ``sqrt(scale^2 + bearing^2)``.

Matplotlib is used through :class:`matplotlib.figure.Figure` only (no pyplot, no global backend,
nothing shown). The library prints nothing; pass ``progress(done, total, label)`` to follow it.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from topo_nav.errors import InputError
from topo_nav.homing.laws import METHODS, homing_vector
from topo_nav.homing.outliers import reject_outliers
from topo_nav.homing.panorama import wrap_angle as wrap
from topo_nav.paper.pointworld import (
    DEFAULT_HOME,
    DEFAULT_ROOM,
    DEFAULT_SIZE_RANGE,
    DEFAULT_START,
    HomingRun,
    Noise,
    PointWorld,
    make_world,
    observe,
    simulate_homing,
)

Progress = Callable[[int, int, str], None]

PAPER = {
    "fig6_travelled": {"unit": 42.1, "true": 41.3},
    "fig6_curvature": {"unit": 0.036, "true": 0.030},
    "fig4_note": "SSVS straightest trajectory, HSVS the biggest detour (qualitative)",
    "fig7_note": "tau = 1.0 rad keeps > 80 % inliers on the paper's image data (not simulated)",
}
"""The paper's figures for the simulation study (Liu et al., T-RO 2013, section VIII)."""

FIGURES = (
    "fig4_trajectories.png",
    "fig4_error_fields.png",
    "fig5_convergence.png",
    "fig6_distances.png",
    "fig7_thresholds.png",
    "fig7_outliers.png",
)


@dataclass(frozen=True)
class StudyParams:
    """Parameters of :func:`run_study` (defaults: the documented study).

    Attributes:
        n_landmarks: landmarks per world.
        room: ``(xmin, xmax, ymin, ymax)`` [m].
        start: start pose ``(x, y, theta)`` [m, m, rad].
        home: home pose of Figs. 4-6 [m, m, rad]; Fig. 7 uses the room centre, heading 0.
        target_iters: iteration count every tuned gain aims at.
        max_iters: iteration cap of every run.
        tol: success radius around home [m].
        dt: time step [s].
        max_speed: top speed [m/s] (step cap), None for none.
        grid_cells: grid cells across the room's width, for the error fields and Fig. 7.
        inlier_ratios: inlier ratios of Fig. 7(a).
        thresholds: bearing thresholds of Fig. 7(b) [rad].
        n_plot_envs: worlds whose trajectories Fig. 6 draws.
    """

    n_landmarks: int = 80
    room: tuple[float, float, float, float] = DEFAULT_ROOM
    start: tuple[float, float, float] = DEFAULT_START
    home: tuple[float, float, float] = DEFAULT_HOME
    target_iters: int = 200
    max_iters: int = 1500
    tol: float = 0.25
    dt: float = 1.0
    max_speed: float | None = None
    grid_cells: int = 60
    inlier_ratios: tuple[float, ...] = (1.0, 0.7, 0.5)
    thresholds: tuple[float, ...] = (0.5, 1.0, 1.5)
    n_plot_envs: int = 5

    def __post_init__(self) -> None:
        if self.target_iters < 2 or self.max_iters <= self.target_iters:
            raise InputError(
                f"expected 2 <= target_iters < max_iters, got {self.target_iters}, {self.max_iters}"
            )
        if self.grid_cells < 2:
            raise InputError(f"expected grid_cells >= 2, got {self.grid_cells}")
        if not all(0 < r <= 1 for r in self.inlier_ratios):
            raise InputError(f"expected inlier ratios in (0, 1], got {self.inlier_ratios}")


@dataclass(frozen=True)
class StudyResult:
    """What :func:`run_study` wrote.

    Attributes:
        out_dir: the output folder.
        files: paths of every file written (PNGs, study.json, study.md).
        summary: the content of study.json.
    """

    out_dir: Path
    files: tuple[Path, ...]
    summary: dict = field(repr=False)


# --- gain tuning ----------------------------------------------------------------------------


def tune_gain(
    simulate: Callable[[float], HomingRun],
    target_iters: int,
    gain0: float,
    *,
    max_evals: int = 40,
    rel_tol: float = 0.02,
) -> HomingRun:
    """Find the gain for which ``simulate(gain)`` converges in about ``target_iters`` iterations.

    A run is *slow* when it does not converge or takes more than ``target_iters`` iterations,
    *fast* otherwise. From ``gain0`` the gain is scaled (by the iteration ratio, at most x4, or
    x2 for a run that did not converge) until a slow and a fast gain bracket the target, then
    bisected geometrically. Stops when a converged run is within ``rel_tol * target_iters``
    (at least 1) iterations of the target.

    Returns:
        The converged run closest to the target (its ``gain`` is the tuned gain); if none
        converged, the last run.
    """
    slow: float | None = None
    fast: float | None = None
    best: HomingRun | None = None
    run: HomingRun | None = None
    gain = gain0
    tol_iters = max(1, round(rel_tol * target_iters))
    for _ in range(max_evals):
        run = simulate(gain)
        if run.converged and (
            best is None or abs(run.iterations - target_iters) < abs(best.iterations - target_iters)
        ):
            best = run
        if run.converged and abs(run.iterations - target_iters) <= tol_iters:
            break
        if run.converged and run.iterations < target_iters:
            if fast is None or gain < fast:
                fast = gain
        elif (fast is None or gain < fast) and (slow is None or gain > slow):
            slow = gain  # a slow run above a fast gain is instability: not a bracket end
        if slow is not None and fast is not None:
            gain = math.sqrt(slow * fast)
        elif fast is None:
            gain = slow * (min(4.0, run.iterations / target_iters) if run.converged else 2.0)
        else:
            gain = fast * max(0.25, run.iterations / target_iters)
    assert run is not None
    return best if best is not None else run


def initial_gain(
    world: PointWorld, start: tuple, home: tuple, method: str, distances: str, dt: float
) -> float:
    """Gain whose first step covers 1/ (2 * 40) of the start-home distance: a safe start."""
    ref, obs = observe(world, home), observe(world, start)
    kw = {}
    if distances == "true":
        kw = {"distances": obs.distances, "ref_distances": ref.distances}
    u = homing_vector(
        method, obs.bearings, obs.scales, ref.bearings, ref.scales, start[2] - home[2], **kw
    )
    dist = math.hypot(start[0] - home[0], start[1] - home[1])
    return dist / 80.0 / (dt * max(float(np.hypot(*u)), 1e-300))


# --- fields over a grid ---------------------------------------------------------------------


def grid(room: tuple[float, float, float, float], cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres of a square grid over ``room``, ``cells`` across its width.

    Returns:
        ``(xs, ys)``: (nx,) and (ny,) coordinates [m]; the cell size is ``width / cells``.
    """
    xmin, xmax, ymin, ymax = room
    step = (xmax - xmin) / cells
    ny = max(1, round((ymax - ymin) / step))
    xs = xmin + (np.arange(cells) + 0.5) * step
    ys = ymin + (np.arange(ny) + 0.5) * (ymax - ymin) / ny
    return xs, ys


def _grid_views(world: PointWorld, xs: np.ndarray, ys: np.ndarray, theta: float):
    """Bearings (ny, nx, N) [rad] and distances (ny, nx, N) [m] from every grid point."""
    gx, gy = np.meshgrid(xs, ys)
    dx = world.positions[:, 0] - gx[..., None]
    dy = world.positions[:, 1] - gy[..., None]
    return wrap(np.arctan2(dy, dx) - theta), np.hypot(dx, dy)


def error_fields(
    world: PointWorld, home: tuple, xs: np.ndarray, ys: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Scale and bearing error norms at every grid point, heading that of home.

    Returns:
        ``(scale, bearing)``: (ny, nx) relative scale error norm [-] and bearing error norm
        [rad] (the scale ratio ``s/s* = l*/l`` does not depend on the focal length).
    """
    ref = observe(world, home)
    b, d = _grid_views(world, xs, ys, home[2])
    scale = np.linalg.norm(ref.distances / d - 1.0, axis=-1)
    bearing = np.linalg.norm(wrap(b - ref.bearings), axis=-1)
    return scale, bearing


def rotation_vote_maps(
    world: PointWorld,
    home: tuple,
    xs: np.ndarray,
    ys: np.ndarray,
    inlier_ratios: tuple[float, ...],
    thresholds: tuple[float, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 7: how well a pure rotation explains the view from each grid point, heading fixed.

    Returns:
        ``(needed, outliers)``: (len(inlier_ratios), ny, nx) smallest threshold [rad] that makes
        at least that fraction of the landmarks inliers (the ``ceil(ratio * N)``-th smallest
        ``|wrap(d_i - rho)|``, rho the vote peak); (len(thresholds), ny, nx) outlier ratio of
        ``reject_outliers`` at each threshold.
    """
    ref = observe(world, home)
    b, _ = _grid_views(world, xs, ys, home[2])
    n = len(world)
    ks = [max(1, math.ceil(r * n - 1e-9)) - 1 for r in inlier_ratios]
    needed = np.empty((len(inlier_ratios), *b.shape[:2]))
    outliers = np.empty((len(thresholds), *b.shape[:2]))
    for iy, ix in np.ndindex(*b.shape[:2]):
        bi = b[iy, ix]
        rho = -reject_outliers(bi, ref.bearings).rotation
        resid = np.sort(np.abs(wrap(wrap(bi - ref.bearings) - rho)))
        needed[:, iy, ix] = resid[ks]
        for j, tau in enumerate(thresholds):
            outliers[j, iy, ix] = 1.0 - reject_outliers(bi, ref.bearings, tau).inliers.mean()
    return needed, outliers


def log_fit(values: np.ndarray) -> tuple[float, float]:
    """Slope [1/iteration] and R^2 of a least-squares line through ``log(values)``."""
    v = np.asarray(values, dtype=np.float64)
    v = v[v > 0]
    if len(v) < 3:
        return float("nan"), float("nan")
    k = np.arange(len(v), dtype=np.float64)
    y = np.log(v)
    slope, icpt = np.polyfit(k, y, 1)
    ss_res = float(np.sum((y - (slope * k + icpt)) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return float(slope), (1.0 - ss_res / ss_tot) if ss_tot > 0 else float("nan")


# --- the study ------------------------------------------------------------------------------


def _run_summary(run: HomingRun) -> dict:
    return {
        "gain": run.gain,
        "iterations": run.iterations,
        "converged": run.converged,
        "stop_reason": run.stop_reason,
        "travelled": run.travelled,
        "curvature": run.curvature,
        "final_distance": float(run.distances[-1]),
    }


def _stats(values: list[float]) -> dict:
    a = np.asarray(values, dtype=np.float64)
    return {
        "mean": float(np.mean(a)),
        "std": float(np.std(a)),
        "min": float(a.min()),
        "max": float(a.max()),
    }


def run_study(
    out_dir: str | Path,
    *,
    seed: int = 0,
    n_envs: int = 100,
    noise: Noise | None = None,
    progress: Progress | None = None,
    params: StudyParams | None = None,
) -> StudyResult:
    """Run the simulation study and write its figures and tables into ``out_dir``.

    Args:
        out_dir: output folder, created if missing.
        seed: seeds every world and every noise draw; the same seed gives the same study.
        n_envs: random worlds of Fig. 6, >= 1.
        noise: measurement noise of every reported run (Figs. 4-6), or None for none. Gains are
            tuned noise-free (with noise, the iteration at which a run first comes within
            ``tol`` is a random event); the fields of Figs. 4 and 7 are noise-free.
        progress: called as ``progress(done, total, label)`` after each step.
        params: :class:`StudyParams`, or None for the defaults.

    Returns:
        A :class:`StudyResult`.
    """
    if isinstance(n_envs, bool) or int(n_envs) != n_envs or n_envs < 1:
        raise InputError(f"expected n_envs >= 1, got {n_envs!r}")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise InputError(f"expected a seed >= 0, got {seed!r}")
    p = params or StudyParams()
    noise = noise or Noise()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    total = len(METHODS) + 1 + 2 + n_envs + 1 + 1
    done = 0

    def step(label: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, label)

    ss_world, ss_envs, ss_noise4, ss_noise6 = np.random.SeedSequence(seed).spawn(4)
    world = make_world(np.random.default_rng(ss_world), p.n_landmarks, p.room)
    env_seeds = ss_envs.spawn(n_envs)
    noise4_seeds = ss_noise4.spawn(len(METHODS))
    noise6_seeds = ss_noise6.spawn(n_envs)
    sim_kw = dict(max_iters=p.max_iters, dt=p.dt, tol=p.tol, max_speed=p.max_speed)

    def simulator(w: PointWorld, method: str, distances: str, rng_seed=None, home=p.home):
        """``gain -> run``: noise-free without ``rng_seed`` (tuning), else with ``noise``."""

        def simulate(gain: float) -> HomingRun:
            return simulate_homing(
                w,
                p.start,
                home,
                method,
                gain,
                distances=distances,
                noise=None if rng_seed is None else noise,
                rng=None if rng_seed is None else np.random.default_rng(rng_seed),
                **sim_kw,
            )

        return simulate

    # Fig. 4 / 5: every law from one start, gains tuned (noise-free: with noise the iteration
    # count to reach tol is a random event) to similar iteration counts
    runs: dict[str, HomingRun] = {}
    for i, method in enumerate(METHODS):
        g0 = initial_gain(world, p.start, p.home, method, "unit", p.dt)
        runs[method] = tune_gain(simulator(world, method, "unit"), p.target_iters, g0)
        if noise.active:
            runs[method] = simulator(world, method, "unit", noise4_seeds[i])(runs[method].gain)
        step(f"Fig. 4: tuned {method}")
    xs, ys = grid(p.room, p.grid_cells)
    f_scale, f_bearing = error_fields(world, p.home, xs, ys)
    step("Fig. 4: error fields")

    # Fig. 6: SSVS, unit against true distances, over random worlds
    tuned6 = {}
    for dist in ("unit", "true"):
        g0 = initial_gain(world, p.start, p.home, "ssvs", dist, p.dt)
        tuned6[dist] = tune_gain(simulator(world, "ssvs", dist), p.target_iters, g0)
        step(f"Fig. 6: tuned ssvs ({dist} distances)")
    env_runs: dict[str, list[HomingRun]] = {"unit": [], "true": []}
    env_worlds = []
    for k in range(n_envs):
        w = make_world(np.random.default_rng(env_seeds[k]), p.n_landmarks, p.room)
        env_worlds.append(w)
        for dist in ("unit", "true"):
            sim = simulator(w, "ssvs", dist, noise6_seeds[k])
            env_runs[dist].append(sim(tuned6[dist].gain))
        step(f"Fig. 6: world {k + 1}/{n_envs}")

    # Fig. 7: the pure-rotation hypothesis around a home at the room centre
    centre = ((p.room[0] + p.room[1]) / 2, (p.room[2] + p.room[3]) / 2, 0.0)
    needed, outl = rotation_vote_maps(world, centre, xs, ys, p.inlier_ratios, p.thresholds)
    step("Fig. 7: rotation vote over the grid")

    straight = math.hypot(p.start[0] - p.home[0], p.start[1] - p.home[1])
    summary = {
        "seed": seed,
        "n_envs": n_envs,
        "noise": asdict(noise),
        "params": asdict(p),
        "geometry": {
            "room": list(p.room),
            "start": list(p.start),
            "home": list(p.home),
            "straight_line": straight,
            "n_landmarks": p.n_landmarks,
            "size_range": list(DEFAULT_SIZE_RANGE),
        },
        "paper": PAPER,
        "fig4": {
            "target_iterations": p.target_iters,
            "laws": {m: _run_summary(r) for m, r in runs.items()},
            "error_fields": {
                "grid_step": float(xs[1] - xs[0]),
                "shape": list(f_scale.shape),
                "scale": _stats(f_scale.ravel().tolist()),
                "bearing": _stats(f_bearing.ravel().tolist()),
            },
        },
        "fig5": {},
        "fig6": {
            "method": "ssvs",
            "straight_line": straight,
            "tuned": {d: _run_summary(r) for d, r in tuned6.items()},
        },
        "fig7": {
            "home": list(centre),
            "grid_step": float(xs[1] - xs[0]),
            "shape": list(needed.shape[1:]),
            "rho": "peak of topo_nav.homing.outliers.reject_outliers (rotation = -rho)",
            "min_threshold": {},
            "outlier_ratio": {},
        },
    }
    for m, r in runs.items():
        slope, r2 = log_fit(r.distances)
        summary["fig5"][m] = {
            "final_normalised": {
                "scale": float(r.scale_errors[-1] / r.scale_errors[0]),
                "bearing": float(r.bearing_errors[-1] / r.bearing_errors[0]),
                "distance": float(r.distances[-1] / r.distances[0]),
            },
            "log_distance_slope": slope,
            "log_distance_r2": r2,
        }
    for dist, rs in env_runs.items():
        summary["fig6"][dist] = {
            "gain": tuned6[dist].gain,
            "travelled": _stats([r.travelled for r in rs]),
            "curvature": _stats([r.curvature for r in rs]),
            "iterations": _stats([r.iterations for r in rs]),
            "converged_fraction": float(np.mean([r.converged for r in rs])),
            "per_env_travelled": [r.travelled for r in rs],
            "per_env_curvature": [r.curvature for r in rs],
            "per_env_final_distance": [float(r.distances[-1]) for r in rs],
        }
    for ratio, nd in zip(p.inlier_ratios, needed, strict=True):
        summary["fig7"]["min_threshold"][f"{ratio:g}"] = {
            "median": float(np.median(nd)),
            "max": float(nd.max()),
            "area_fraction_le_1rad": float(np.mean(nd < 1.0)),
        }
    for tau, o in zip(p.thresholds, outl, strict=True):
        summary["fig7"]["outlier_ratio"][f"{tau:g}"] = {
            "mean": float(o.mean()),
            "max": float(o.max()),
            "area_fraction_le_20pct": float(np.mean(o <= 0.2)),
        }

    files = [out / name for name in FIGURES]
    _plot_trajectories(files[0], world, runs, p)
    _plot_fields(files[1], world, xs, ys, f_scale, f_bearing, p)
    _plot_convergence(files[2], runs)
    _plot_fig6(files[3], env_worlds[: p.n_plot_envs], env_runs, tuned6, p)
    ratio_titles = [f"{r:.0%} inliers" for r in p.inlier_ratios]
    tau_titles = [f"tau = {t:g} rad" for t in p.thresholds]
    _plot_fig7(files[4], world, xs, ys, needed, centre, ratio_titles, "smallest threshold [rad]")
    _plot_fig7(files[5], world, xs, ys, outl, centre, tau_titles, "outlier ratio", vmax=1.0)
    summary["elapsed_s"] = time.perf_counter() - t0
    summary["files"] = [f.name for f in files] + ["study.json", "study.md"]
    (out / "study.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "study.md").write_text(study_markdown(summary))
    files += [out / "study.json", out / "study.md"]
    step("figures and tables written")
    return StudyResult(out, tuple(files), summary)


# --- report ---------------------------------------------------------------------------------


def study_markdown(s: dict) -> str:
    """``study.md`` from the study summary (the content of study.json)."""
    g = s["geometry"]
    lines = [
        "# Point-world homing study (Liu, Pradalier, Siegwart, T-RO 2013, section VIII)",
        "",
        f"Seed {s['seed']}, {s['n_envs']} random worlds, noise: bearing std "
        f"{s['noise']['bearing_std']:g} rad, relative scale std {s['noise']['scale_rel_std']:g}.",
        f"Room {g['room']} m, {g['n_landmarks']} landmarks on the walls (sizes uniform in "
        f"{g['size_range']} m), start {g['start']}, home {g['home']}: straight line "
        f"{g['straight_line']:.2f} m. Success within {s['params']['tol']} m of home.",
        "",
        f"## Fig. 4: trajectories, gains tuned to ~{s['fig4']['target_iterations']} iterations",
        "",
        "| law | gain | iterations | converged | travelled [m] | mean abs curvature [rad/m] |",
        "|---|---|---|---|---|---|",
    ]
    for m, r in s["fig4"]["laws"].items():
        lines.append(
            f"| {m} | {r['gain']:.4g} | {r['iterations']} | {r['converged']} | "
            f"{r['travelled']:.2f} | {r['curvature']:.4f} |"
        )
    ef = s["fig4"]["error_fields"]
    lines += [
        "",
        f"Paper: {s['paper']['fig4_note']}. Error fields on a {ef['shape'][1]} x {ef['shape'][0]} "
        f"grid ({ef['grid_step']:.2f} m cells): scale error norm up to {ef['scale']['max']:.3g}, "
        f"bearing error norm up to {ef['bearing']['max']:.3g} rad.",
        "",
        "## Fig. 5: convergence (errors divided by their start value)",
        "",
        "| law | final scale | final bearing | final distance | log-distance slope [1/it] "
        "| R^2 of log-linear fit |",
        "|---|---|---|---|---|---|",
    ]
    for m, r in s["fig5"].items():
        f = r["final_normalised"]
        lines.append(
            f"| {m} | {f['scale']:.3g} | {f['bearing']:.3g} | {f['distance']:.3g} | "
            f"{r['log_distance_slope']:.4f} | {r['log_distance_r2']:.3f} |"
        )
    f6 = s["fig6"]
    lines += [
        "",
        f"## Fig. 6: SSVS, unit against true distances ({s['n_envs']} worlds)",
        "",
        "| | paper, unit | paper, true | ours, unit | ours, true |",
        "|---|---|---|---|---|",
    ]
    for key, label, fmt in (
        ("travelled", "mean travelled distance [m]", ".2f"),
        ("curvature", "mean abs curvature [rad/m]", ".4f"),
    ):
        pk = s["paper"][f"fig6_{key}"]
        lines.append(
            f"| {label} | {pk['unit']} | {pk['true']} | "
            f"{f6['unit'][key]['mean']:{fmt}} ± {f6['unit'][key]['std']:{fmt}} | "
            f"{f6['true'][key]['mean']:{fmt}} ± {f6['true'][key]['std']:{fmt}} |"
        )
    lines += [
        f"| mean iterations | - | - | {f6['unit']['iterations']['mean']:.1f} | "
        f"{f6['true']['iterations']['mean']:.1f} |",
        f"| converged | - | - | {f6['unit']['converged_fraction']:.0%} | "
        f"{f6['true']['converged_fraction']:.0%} |",
        f"| gain | - | - | {f6['unit']['gain']:.4g} | {f6['true']['gain']:.4g} |",
        "",
        f"Straight line {f6['straight_line']:.2f} m (the paper's geometry is not published; ours "
        "is above). Gains tuned once, noise-free, on the Fig. 4 world.",
        "",
        "## Fig. 7: the pure-rotation hypothesis, home at the room centre",
        "",
        f"rho: {s['fig7']['rho']}; grid {s['fig7']['shape'][1]} x {s['fig7']['shape'][0]}, "
        f"{s['fig7']['grid_step']:.2f} m cells.",
        "",
        "| inlier ratio | median smallest threshold [rad] | max [rad] | area where < 1 rad |",
        "|---|---|---|---|",
    ]
    for r, v in s["fig7"]["min_threshold"].items():
        lines.append(
            f"| {float(r):.0%} | {v['median']:.3f} | {v['max']:.3f} | "
            f"{v['area_fraction_le_1rad']:.0%} |"
        )
    lines += [
        "",
        "| threshold [rad] | mean outlier ratio | max | area with <= 20 % outliers |",
        "|---|---|---|---|",
    ]
    for t, v in s["fig7"]["outlier_ratio"].items():
        lines.append(
            f"| {t} | {v['mean']:.1%} | {v['max']:.1%} | {v['area_fraction_le_20pct']:.0%} |"
        )
    lines += ["", f"Paper: {s['paper']['fig7_note']}.", "", "Files: " + ", ".join(s["files"]), ""]
    return "\n".join(lines)


# --- figures --------------------------------------------------------------------------------


def _draw_room(ax, world: PointWorld) -> None:
    xmin, xmax, ymin, ymax = world.room
    ax.plot([xmin, xmax, xmax, xmin, xmin], [ymin, ymin, ymax, ymax, ymin], color="0.4", lw=0.8)
    ax.scatter(
        world.positions[:, 0],
        world.positions[:, 1],
        marker="*",
        s=12 * world.sizes,
        color="tab:blue",
        label="landmarks",
        zorder=3,
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _mark_ends(ax, start, home) -> None:
    ax.plot(start[0], start[1], marker="*", ms=14, color="tab:green", ls="", label="start")
    ax.plot(home[0], home[1], marker="o", ms=9, color="tab:red", ls="", label="home")


def _plot_trajectories(path: Path, world: PointWorld, runs: dict, p: StudyParams) -> None:
    fig = Figure(figsize=(9, 6.5))
    ax = fig.add_subplot()
    _draw_room(ax, world)
    for m, r in runs.items():
        ax.plot(
            r.poses[:, 0],
            r.poses[:, 1],
            lw=1.4,
            label=f"{m} (gain {r.gain:.3g}, {r.iterations} it)",
        )
    _mark_ends(ax, p.start, p.home)
    ax.set_title("Fig. 4: trajectories, gains tuned to similar iteration counts")
    ax.legend(fontsize=7, loc="upper left", framealpha=0.9)
    fig.savefig(path, dpi=110)


def _plot_fields(path, world, xs, ys, f_scale, f_bearing, p: StudyParams) -> None:
    fig = Figure(figsize=(16, 4.4), layout="constrained")
    combined = np.hypot(f_scale, f_bearing)
    panels = (
        ("scale error |(s - s*)/s*| (log colour)", f_scale, True),
        ("bearing error |beta - beta*| [rad]", f_bearing, False),
        ("combined sqrt(scale^2 + bearing^2) (log colour)", combined, True),
    )
    for i, (title, f, log) in enumerate(panels):
        ax = fig.add_subplot(1, 3, i + 1)
        # the scale error blows up next to the walls' landmarks: a log scale keeps the well visible
        lo = max(float(np.min(f)), 1e-3 * float(np.max(f)))
        levels = np.geomspace(lo, float(np.max(f)), 21) if log else 20
        norm = LogNorm(lo, float(np.max(f))) if log else None
        cs = ax.contourf(xs, ys, np.maximum(f, lo), levels=levels, norm=norm, cmap="viridis")
        ax.contour(
            xs, ys, np.maximum(f, lo), levels=cs.levels[::2], norm=norm, colors="w", linewidths=0.4
        )
        ticks = np.geomspace(lo, float(np.max(f)), 6) if log else None
        fig.colorbar(cs, ax=ax, shrink=0.8, ticks=ticks, format="%.3g")
        _draw_room(ax, world)
        ax.plot(p.home[0], p.home[1], marker="o", ms=7, color="tab:red")
        ax.set_title(f"Fig. 4: {title}", fontsize=9)
    fig.savefig(path, dpi=100)


def _plot_convergence(path: Path, runs: dict) -> None:
    ncols = 4
    nrows = math.ceil(len(runs) / ncols)
    fig = Figure(figsize=(14, 3.25 * nrows))
    axs = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False).ravel()
    for i, (m, r) in enumerate(runs.items()):
        ax = axs[i]
        for vals, label in (
            (r.scale_errors, "scale"),
            (r.bearing_errors, "bearing"),
            (r.distances, "distance to home"),
        ):
            ax.semilogy(np.maximum(vals / vals[0], 1e-12), label=label, lw=1.2)
        ax.set_title(f"Fig. 5: {m}", fontsize=9)
        ax.grid(True, lw=0.3)
        if i % ncols == 0:
            ax.set_ylabel("error / start error")
        if i >= len(runs) - ncols:
            ax.set_xlabel("iteration")
            ax.xaxis.set_tick_params(labelbottom=True)
    axs[0].legend(fontsize=7)
    for ax in axs[len(runs) :]:
        ax.set_visible(False)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.09, top=0.94, wspace=0.08, hspace=0.25)
    fig.savefig(path, dpi=100)


def _plot_fig6(path: Path, worlds: list, env_runs: dict, tuned: dict, p: StudyParams) -> None:
    fig = Figure(figsize=(16, 4.8), layout="constrained")
    ax = fig.add_subplot(1, 3, 1)
    xmin, xmax, ymin, ymax = p.room
    ax.plot([xmin, xmax, xmax, xmin, xmin], [ymin, ymin, ymax, ymax, ymin], color="0.4", lw=0.8)
    for k in range(len(worlds)):
        for dist, ls, color in (("unit", "-", "tab:orange"), ("true", "--", "tab:purple")):
            r = env_runs[dist][k]
            ax.plot(
                r.poses[:, 0],
                r.poses[:, 1],
                ls=ls,
                color=color,
                lw=1.0,
                label=f"{dist} distances" if k == 0 else None,
            )
    _mark_ends(ax, p.start, p.home)
    pts = np.vstack([env_runs[d][k].poses[:, :2] for d in env_runs for k in range(len(worlds))])
    ax.set_xlim(pts[:, 0].min() - 3.0, pts[:, 0].max() + 3.0)
    ax.set_ylim(pts[:, 1].min() - 3.0, pts[:, 1].max() + 3.0)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Fig. 6: SSVS in {len(worlds)} random worlds (zoomed)", fontsize=9)
    ax.legend(fontsize=7)
    for j, (key, label) in enumerate(
        (("travelled", "travelled distance [m]"), ("curvature", "mean abs curvature [rad/m]"))
    ):
        ax = fig.add_subplot(1, 3, j + 2)
        data = [[getattr(r, key) for r in env_runs[d]] for d in ("unit", "true")]
        ax.boxplot(data, tick_labels=["unit distances", "true distances"])
        ax.set_ylabel(label)
        ax.set_title(f"Fig. 6: {label}, {len(data[0])} worlds", fontsize=9)
        ax.grid(True, axis="y", lw=0.3)
    fig.savefig(path, dpi=100)


def _plot_fig7(path, world, xs, ys, maps, home, titles, cbar_label, vmax=None) -> None:
    fig = Figure(figsize=(16, 4.4), layout="constrained")
    vmax = float(np.max(maps)) if vmax is None else vmax
    for i, (mp, title) in enumerate(zip(maps, titles, strict=True)):
        ax = fig.add_subplot(1, 3 if len(maps) <= 3 else len(maps), i + 1)
        im = ax.pcolormesh(xs, ys, mp, shading="nearest", cmap="magma", vmin=0.0, vmax=vmax)
        fig.colorbar(im, ax=ax, shrink=0.8, label=cbar_label)
        _draw_room(ax, world)
        ax.plot(home[0], home[1], marker="o", ms=7, color="tab:cyan")
        ax.set_title(f"Fig. 7: {title}", fontsize=9)
    fig.savefig(path, dpi=100)
