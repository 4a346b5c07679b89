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

:func:`run_study` runs the study here; its pieces are in :mod:`~topo_nav.paper.study.tuning`
(gains), :mod:`~topo_nav.paper.study.fields` (grids, error fields, the rotation vote, the
log-linear fit), :mod:`~topo_nav.paper.study.figures` and :mod:`~topo_nav.paper.study.report`.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from topo_nav.checks import POSITIVE, POSITIVE_COUNT, Range, check_fields
from topo_nav.errors import InputError
from topo_nav.homing.laws import METHODS
from topo_nav.paper.pointworld import (
    DEFAULT_HOME,
    DEFAULT_ROOM,
    DEFAULT_SIZE_RANGE,
    DEFAULT_START,
    HomingRun,
    Noise,
    PointWorld,
    make_world,
    simulate_homing,
)
from topo_nav.paper.study.fields import error_fields, grid, log_fit, rotation_vote_maps
from topo_nav.paper.study.figures import (
    plot_convergence,
    plot_fields,
    plot_fig6,
    plot_fig7,
    plot_trajectories,
)
from topo_nav.paper.study.report import study_markdown
from topo_nav.paper.study.tuning import initial_gain, tune_gain

__all__ = ["FIGURES", "PAPER", "StudyParams", "StudyResult", "run_study"]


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
        at_least_2 = Range(2, integer=True)
        check_fields(self, n_landmarks=POSITIVE_COUNT, max_iters=POSITIVE_COUNT)
        check_fields(self, target_iters=at_least_2, grid_cells=at_least_2)
        check_fields(self, tol=POSITIVE, dt=POSITIVE)
        if self.max_iters <= self.target_iters:
            raise InputError(
                f"expected 2 <= target_iters < max_iters, got {self.target_iters}, {self.max_iters}"
            )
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
    plot_trajectories(files[0], world, runs, p)
    plot_fields(files[1], world, xs, ys, f_scale, f_bearing, p)
    plot_convergence(files[2], runs)
    plot_fig6(files[3], env_worlds[: p.n_plot_envs], env_runs, tuned6, p)
    ratio_titles = [f"{r:.0%} inliers" for r in p.inlier_ratios]
    tau_titles = [f"tau = {t:g} rad" for t in p.thresholds]
    plot_fig7(files[4], world, xs, ys, needed, centre, ratio_titles, "smallest threshold [rad]")
    plot_fig7(files[5], world, xs, ys, outl, centre, tau_titles, "outlier ratio", vmax=1.0)
    summary["elapsed_s"] = time.perf_counter() - t0
    summary["files"] = [f.name for f in files] + ["study.json", "study.md"]
    (out / "study.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "study.md").write_text(study_markdown(summary))
    files += [out / "study.json", out / "study.md"]
    step("figures and tables written")
    return StudyResult(out, tuple(files), summary)
