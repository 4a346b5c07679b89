"""Reports of the homing evaluation: Table I as Markdown and JSON, the paper's Figs. 9, 10, 13.

Matplotlib is used through :class:`matplotlib.figure.Figure` only (the Agg canvas, no pyplot, no
global backend, nothing shown).

Files written by :func:`write_report` into ``out_dir``:

- ``table1.md``, ``table1.json``: rows = law x outlier setting, columns per database: TAAE, min,
  max, std of AAE [deg], RR, failed pairs / pairs; the best TAAE of each database in bold.
- ``aae.json``: AAE [deg] and RR of every snapshot, per database, law and setting.
- ``fig9_vectors_<db>_<setting>.png``: for one home snapshot (default: the one nearest the grid
  centre), a panel per law with the unit homing vectors at every current view, in the world
  frame, coloured by the number of matches used; failed cells are crosses.
- ``fig9_aae_<db>_<setting>.png``: a panel per law, AAE(ss) [deg] as a colour map over the
  snapshot cells.
- ``by_distance.md``: mean AE [deg] and return ratio per law, binned by the start's distance
  from home (0-0.5, 0.5-1, 1-1.5, 1.5-2, 2-3 m); the same numbers are ``by_distance`` in
  ``table1.json``.
- ``catchment_<db>_<setting>.png``: return ratio and mean AE against the distance from home
  (0.5 m bins), a line per law in the law's colour, ``+oracle`` dashed; ``+verified`` methods
  are left out (a pair without a correct match fails and stops the walks through it, so their
  return ratio is not comparable; their AE is in the tables).

:func:`write_dynamic_report` writes ``fig10_histograms.png`` (AE histograms, outliers on),
``fig13_outliers.png`` (box plots of AE, on against off) and ``dynamic.md`` / ``dynamic.json``.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from topo_nav.errors import InputError
from topo_nav.paper.database import Cell, cell_name
from topo_nav.paper.evaluate import DynamicResult, EvalResult, FieldResult
from topo_nav.paper.evaluate.metrics import DISTANCE_BINS
from topo_nav.paper.evaluate.oracle import split_method

__all__ = [
    "aae_map_figure",
    "catchment_figure",
    "distance_markdown",
    "dynamic_figures",
    "table_markdown",
    "vector_field_figure",
    "write_dynamic_report",
    "write_report",
]

_DPI = 110


def _fmt(v: float | None, digits: int = 1) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def table_markdown(result: EvalResult) -> str:
    """Table I in Markdown: a row per law and outlier setting, columns per database."""
    table = result.table()
    dbs = table["databases"]
    head = ["law", "outliers"]
    for d in dbs:
        head += [f"{d} TAAE", "min", "max", "std", "RR", "failed"]
    best = {}
    for d in dbs:
        vals = [r["databases"][d]["TAAE"] for r in table["rows"]]
        fin = [v for v in vals if v is not None]
        best[d] = min(fin) if fin else None
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "|".join(["---"] * 2 + ["---:"] * (len(head) - 2)) + "|",
    ]
    for r in table["rows"]:
        cells = [r["method"], r["outliers"]]
        for d in dbs:
            e = r["databases"][d]
            taae = _fmt(e["TAAE"])
            if e["TAAE"] is not None and e["TAAE"] == best[d]:
                taae = f"**{taae}**"
            cells += [
                taae,
                _fmt(e["min"]),
                _fmt(e["max"]),
                _fmt(e["std"]),
                _fmt(e["RR"], 3),
                f"{e['failed']}/{e['pairs']}",
            ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


OFF_ROUTE = (0.5, 2.0)
"""The distance range [m] a robot is off its route after a kidnapping or a detour."""


def distance_markdown(result: EvalResult, edges: Sequence[float] = DISTANCE_BINS) -> str:
    """Mean AE [deg] and return ratio per law, binned by the start's distance from home, and
    over the whole off-route range :data:`OFF_ROUTE` (0.5-2 m) in the last column."""
    e = tuple(float(v) for v in edges)
    bins = [f"{a:g}-{b:g} m" for a, b in itertools.pairwise(e)]
    bins.append(f"{OFF_ROUTE[0]:g}-{OFF_ROUTE[1]:g} m (all)")
    parts = []
    for d in result.databases:
        for s in result.settings:
            lines = [
                f"### {d}, outliers {s}: mean AE [deg] / return ratio (pairs)\n",
                "| law | " + " | ".join(bins) + " |",
                "|---|" + "---:|" * len(bins),
            ]
            for m in result.methods:
                f = result.field_of(d, m, s)
                rows = f.by_distance(e).rows() + f.by_distance(OFF_ROUTE).rows()
                cells = [f"{_fmt(r['mean_AE'])} / {_fmt(r['RR'], 2)} ({r['pairs']})" for r in rows]
                lines.append(f"| {m} | " + " | ".join(cells) + " |")
            parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def catchment_figure(result: EvalResult, database: str, outliers: str) -> Figure:
    """Return ratio and mean AE [deg] against the start's distance from home (0.5 m bins)."""
    # +verified fails every pair without a correct match, which stops the walks through it:
    # its return ratio is not comparable, so it is left out here (its AE is in the tables)
    methods = [m for m in result.methods if not split_method(m)[2]] or list(result.methods)
    fields = [result.field_of(database, m, outliers) for m in methods]
    home, start = fields[0].snapshot_poses[:, :2], fields[0].poses[:, :2]
    reach = float(np.hypot(*(start[None, :, :] - home[:, None, :]).T).max()) if len(home) else 0
    edges = tuple(float(v) for v in np.arange(0.0, max(reach, 0.5) + 0.5, 0.5))
    centres = 0.5 * (np.array(edges[:-1]) + np.array(edges[1:]))
    fig = Figure(figsize=(8.0, 3.0), dpi=_DPI, layout="constrained")
    ax_rr, ax_ae = fig.subplots(1, 2)
    colours: dict[str, Any] = {}
    styles = {False: "-", True: "--"}
    for k, (m, f) in enumerate(zip(methods, fields, strict=True)):
        base, by_oracle, _ = split_method(m)
        colour = colours.setdefault(base, f"C{len(colours) % 10}")
        style = styles[by_oracle]
        b = f.by_distance(edges)
        ax_rr.plot(centres, b.returned, style, color=colour, marker=".", label=m, zorder=3 - k)
        ax_ae.plot(centres, np.degrees(b.mean_ae), style, color=colour, marker=".", label=m)
    ax_rr.set(xlabel="distance from home [m]", ylabel="return ratio", ylim=(-0.02, 1.02),
              title=f"{database}: catchment (outliers {outliers})")  # fmt: skip
    ax_ae.set(xlabel="distance from home [m]", ylabel="mean AE [deg]", ylim=(0, None),
              title="angular error of the homing direction")  # fmt: skip
    for ax in (ax_rr, ax_ae):
        ax.grid(True, alpha=0.3)
    ax_ae.legend(fontsize=6, ncol=2, loc="upper left")
    return fig


def _timing_markdown(result: EvalResult) -> str:
    t = result.timing
    r = t.rates()
    return (
        f"- images: {t.n_images}, features extracted once each in {t.extract_s:.1f} s "
        f"({t.extract_s / max(t.n_images, 1) * 1e3:.0f} ms per image)\n"
        f"- pairs matched: {t.n_pairs} in {t.match_s:.1f} s (incl. the rotation votes)\n"
        f"- homing vectors: {t.n_vectors} in {t.homing_s:.2f} s\n"
        f"- homing vectors/s: {r['vectors_per_s_laws']:.0f} (laws alone), "
        f"{r['vectors_per_s_with_matching']:.0f} (with matching), "
        f"{r['vectors_per_s_with_extraction']:.0f} (with extraction)\n"
    )


# --------------------------------------------------------------------------- grid helpers


def _grid_arrays(
    cells: Sequence[Cell], poses: NDArray[np.float64], spacing: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[Cell, tuple[int, int]]]:
    """Cell-edge coordinates [m] of the grid the cells lie on, and each cell's array index."""
    c = np.array(cells, dtype=np.int64).reshape(-1, 2)
    origin = np.median(poses[:, :2] - spacing * c, axis=0)
    lo, hi = c.min(axis=0), c.max(axis=0)
    xe = origin[0] + spacing * (np.arange(lo[0], hi[0] + 2) - 0.5)
    ye = origin[1] + spacing * (np.arange(lo[1], hi[1] + 2) - 0.5)
    index = {cell: (int(cell[0] - lo[0]), int(cell[1] - lo[1])) for cell in cells}
    return xe, ye, index


def _default_home(f: FieldResult) -> Cell:
    """The snapshot nearest the centre of the snapshot positions."""
    xy = f.snapshot_poses[:, :2]
    centre = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    return f.snapshots[int(np.argmin(np.hypot(*(xy - centre).T)))]


def _panels(n: int) -> tuple[int, int]:
    cols = min(n, 4)
    return math.ceil(n / cols), cols


# --------------------------------------------------------------------------- figures


def vector_field_figure(
    result: EvalResult, database: str, outliers: str, home: Cell | None = None
) -> Figure:
    """The paper's Fig. 9(a): unit homing vectors to one home, a panel per law.

    Args:
        result: from :func:`topo_nav.paper.evaluate.evaluate_homing`.
        database: database label.
        outliers: ``"on"`` or ``"off"``.
        home: the home snapshot cell; default the snapshot nearest the grid centre.
    """
    first = result.field_of(database, result.methods[0], outliers)
    home = _default_home(first) if home is None else (int(home[0]), int(home[1]))
    if home not in first.snapshots:
        raise InputError(f"expected a home among the snapshots of {database}, got {home}")
    a = first.snapshots.index(home)
    rows, cols = _panels(len(result.methods))
    fig = Figure(figsize=(3.2 * cols + 0.6, 4.2 * rows), dpi=_DPI, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    xy = first.poses[:, :2]
    vmax = (
        max(int(result.field_of(database, m, outliers).n_matches[a].max()) for m in result.methods)
        or 1
    )
    quiv = None
    for k, method in enumerate(result.methods):
        ax = axes[k // cols][k % cols]
        f = result.field_of(database, method, outliers)
        u = f.vectors[a]
        ang = f.poses[:, 2] + np.arctan2(u[:, 1], u[:, 0])
        ok = np.all(np.isfinite(u), axis=1)
        quiv = ax.quiver(
            xy[ok, 0],
            xy[ok, 1],
            np.cos(ang[ok]),
            np.sin(ang[ok]),
            f.n_matches[a, ok],
            cmap="viridis",
            clim=(0, vmax),
            angles="xy",
            scale_units="xy",
            scale=1.0 / (0.8 * f.spacing),
            width=0.006,
        )
        bad = f.failed[a]
        if bad.any():
            ax.plot(xy[bad, 0], xy[bad, 1], "x", color="tab:red", ms=4, label="failed")
        hx, hy = f.snapshot_poses[a, :2]
        ax.plot(hx, hy, "*", color="tab:red", ms=12, label="home")
        ax.set_title(
            f"{method}: AAE {math.degrees(f.metrics.aae[a]):.1f} deg, RR {f.metrics.rr[a]:.2f}"
            if np.isfinite(f.metrics.aae[a])
            else f"{method}: no vectors",
            fontsize=9,
        )
        ax.set_xlim(xy[:, 0].min() - f.spacing, xy[:, 0].max() + f.spacing)
        ax.set_ylim(xy[:, 1].min() - f.spacing, xy[:, 1].max() + f.spacing)
        _style_panel(ax)
    _hide_unused(axes, len(result.methods))
    if quiv is not None:
        fig.colorbar(quiv, ax=axes, shrink=0.6, label="matches used")
    fig.suptitle(
        f"Homing vectors to {cell_name(home)}, {database}, outlier rejection {outliers}",
        fontsize=10,
    )
    return fig


def _style_panel(ax) -> None:
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.tick_params(labelsize=7)


def _hide_unused(axes, used: int) -> None:
    for ax in [a for row in axes for a in row][used:]:
        ax.set_axis_off()


def aae_map_figure(result: EvalResult, database: str, outliers: str) -> Figure:
    """The paper's Fig. 9(b): AAE(ss) [deg] over the snapshot cells, a panel per law."""
    first = result.field_of(database, result.methods[0], outliers)
    xe, ye, index = _grid_arrays(first.snapshots, first.snapshot_poses, first.spacing)
    rows, cols = _panels(len(result.methods))
    fig = Figure(figsize=(3.2 * cols + 0.6, 4.2 * rows), dpi=_DPI, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    allv = np.concatenate(
        [result.field_of(database, m, outliers).metrics.aae for m in result.methods]
    )
    fin = allv[np.isfinite(allv)]
    vmax = math.degrees(float(fin.max())) if fin.size else 1.0
    mesh = None
    for k, method in enumerate(result.methods):
        ax = axes[k // cols][k % cols]
        f = result.field_of(database, method, outliers)
        grid = np.full((len(xe) - 1, len(ye) - 1), np.nan)
        for s, cell in enumerate(f.snapshots):
            grid[index[cell]] = math.degrees(f.metrics.aae[s])
        mesh = ax.pcolormesh(xe, ye, grid.T, cmap="magma_r", vmin=0.0, vmax=vmax)
        ax.set_title(f"{method}: TAAE {_fmt(f.row()['TAAE'])} deg", fontsize=9)
        _style_panel(ax)
    _hide_unused(axes, len(result.methods))
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, shrink=0.6, label="AAE [deg]")
    fig.suptitle(f"AAE per snapshot, {database}, outlier rejection {outliers}", fontsize=10)
    return fig


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


def write_report(
    result: EvalResult, out_dir: str | Path, *, home: Cell | None = None, figures: bool = True
) -> list[Path]:
    """Write Table I (Markdown, JSON), per-snapshot AAE/RR and the Fig. 9 plots.

    Args:
        result: from :func:`topo_nav.paper.evaluate.evaluate_homing`.
        out_dir: folder, created if missing.
        home: home snapshot of the vector-field plots; default the one nearest the grid centre.
        figures: False writes the tables only.

    Returns:
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    table = result.table()
    p = out / "table1.json"
    p.write_text(json.dumps(table, indent=2) + "\n")
    written.append(p)
    p = out / "table1.md"
    p.write_text(
        "# Homing evaluation (the paper's Table I; angles in degrees)\n\n"
        + table_markdown(result)
        + "\nTAAE = mean over snapshots of AAE (mean AE over current views); min, max, std of "
        "AAE over snapshots; RR = return ratio; failed = pairs where the law gave no direction "
        "(too few matches), left out of the AE statistics.\n"
        "Outliers on: rotation-vote inliers, and the vote's rotation for bovs/alv/sbvs; off: all "
        "matches and the true heading change from the poses.\n\n## Cost\n\n"
        + _timing_markdown(result)
    )
    written.append(p)
    details: dict[str, Any] = {}
    for (d, m, s), f in result.fields.items():
        details.setdefault(d, {}).setdefault(m, {})[s] = {
            "snapshots": [list(c) for c in f.snapshots],
            "aae_deg": [
                None if not np.isfinite(v) else round(math.degrees(v), 3) for v in f.metrics.aae
            ],
            "rr": [round(float(v), 4) for v in f.metrics.rr],
            "failed": [int(v) for v in f.failed.sum(axis=1)],
        }
    p = out / "aae.json"
    p.write_text(json.dumps(details) + "\n")
    written.append(p)
    p = out / "by_distance.md"
    p.write_text("# Homing by distance from home\n\n" + distance_markdown(result))
    written.append(p)
    if figures:
        for d in result.databases:
            for s in result.settings:
                figs = {
                    f"fig9_vectors_{_safe(d)}_{s}.png": vector_field_figure(result, d, s, home),
                    f"fig9_aae_{_safe(d)}_{s}.png": aae_map_figure(result, d, s),
                    f"catchment_{_safe(d)}_{s}.png": catchment_figure(result, d, s),
                }
                for name, fig in figs.items():
                    fig.savefig(out / name)
                    written.append(out / name)
    return written


# --------------------------------------------------------------------------- dynamic study


def dynamic_figures(dyn: DynamicResult) -> dict[str, Figure]:
    """Fig. 10 (AE histograms per law, outliers on) and Fig. 13 (AE box plots, on vs off)."""
    methods = dyn.methods
    fig10 = Figure(figsize=(3.4 * len(methods), 3.2), dpi=_DPI, layout="constrained")
    axes = fig10.subplots(1, len(methods), squeeze=False)[0]
    bins = np.linspace(0.0, 180.0, 37)
    for ax, m in zip(axes, methods, strict=True):
        ae = np.degrees(dyn.errors(m, "on"))
        ax.hist(ae, bins=bins, color="tab:blue")
        ax.set_title(
            f"{m}: mean {np.mean(ae):.1f}, median {np.median(ae):.1f} deg"
            if ae.size
            else f"{m}: no vectors",
            fontsize=9,
        )
        ax.set_xlabel("angular error [deg]", fontsize=8)
        ax.set_ylabel("pairs", fontsize=8)
    fig10.suptitle(
        f"Angular errors with moving people, outlier rejection on ({dyn.database})", fontsize=10
    )
    fig13 = Figure(figsize=(1.6 * len(methods) * 2 + 1, 3.6), dpi=_DPI, layout="constrained")
    ax = fig13.subplots()
    data, labels = [], []
    for m in methods:
        for s in ("on", "off"):
            data.append(np.degrees(dyn.errors(m, s)))
            labels.append(f"{m}_{s}")
    ax.boxplot(data, tick_labels=labels, showfliers=False)
    ax.set_ylabel("angular error [deg]")
    ax.set_title(
        f"Outlier rejection on against off, with moving people ({dyn.database})", fontsize=10
    )
    return {"fig10_histograms.png": fig10, "fig13_outliers.png": fig13}


def write_dynamic_report(dyn: DynamicResult, out_dir: str | Path) -> list[Path]:
    """Write Figs. 10 and 13 and their numbers (``dynamic.md``, ``dynamic.json``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, fig in dynamic_figures(dyn).items():
        fig.savefig(out / name)
        written.append(out / name)
    summary = dyn.summary()
    p = out / "dynamic.json"
    p.write_text(json.dumps(summary, indent=2) + "\n")
    written.append(p)
    lines = [
        f"# Dynamic scene ({dyn.database}): angular errors [deg]\n",
        "| law | outliers | mean | median | std | p90 | failed | pairs |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in summary["rows"]:
        lines.append(
            f"| {r['method']} | {r['outliers']} | {_fmt(r['mean'])} | {_fmt(r['median'])} | "
            f"{_fmt(r['std'])} | {_fmt(r['p90'])} | {r['failed']} | {r['pairs']} |"
        )
    lines.append("\n" + summary["note"] + "\n")
    p = out / "dynamic.md"
    p.write_text("\n".join(lines))
    written.append(p)
    return written
