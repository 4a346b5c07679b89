"""The simulation study's figures (Figs. 4-7) as PNG files.

Matplotlib is used through :class:`matplotlib.figure.Figure` only (no pyplot, no global backend,
nothing shown). Each function draws one file from what :func:`topo_nav.paper.study.run_study`
computed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from topo_nav.paper.pointworld import PointWorld

if TYPE_CHECKING:
    from topo_nav.paper.study.run import StudyParams

__all__ = ["plot_convergence", "plot_fields", "plot_fig6", "plot_fig7", "plot_trajectories"]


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


def plot_trajectories(path: Path, world: PointWorld, runs: dict, p: StudyParams) -> None:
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


def plot_fields(path, world, xs, ys, f_scale, f_bearing, p: StudyParams) -> None:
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


def plot_convergence(path: Path, runs: dict) -> None:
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


def plot_fig6(path: Path, worlds: list, env_runs: dict, tuned: dict, p: StudyParams) -> None:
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


def plot_fig7(path, world, xs, ys, maps, home, titles, cbar_label, vmax=None) -> None:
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
