"""Sweep pictures (matplotlib, Agg): the success rate by world family x condition, and the
taught and driven paths of every failed run."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sim.sweep.report import ERROR, FAILED, verdict

#: At most this many panels in failures.png (the rest are listed in report.md).
MAX_PANELS = 48


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_success(summary: Sequence[dict[str, Any]], path: Path) -> Path:
    """A heat map of the success rate (runs not expected to fail), families in rows, conditions
    in columns, each cell reading ``rate`` and ``successes/runs``; grey where no run counts.

    Args:
        summary: :func:`sim.sweep.report.summarize` rows.
        path: the PNG to write.
    """
    import numpy as np

    plt = _pyplot()
    families = sorted({g["family"] for g in summary}) or ["-"]
    conditions = sorted({g["condition"] for g in summary}) or ["-"]
    rates = np.full((len(families), len(conditions)), np.nan)
    text = {}
    for g in summary:
        i, j = families.index(g["family"]), conditions.index(g["condition"])
        if g["success_rate"] is not None:
            rates[i, j] = g["success_rate"]
            text[i, j] = f"{g['success_rate']:.0%}\n{g['successes']}/{g['runs']}"
        else:
            text[i, j] = f"expected\nfailures {g['expected_failures']}"
    width = max(4.2, 1.6 + 1.5 * len(conditions))  # the title's width at least
    fig, ax = plt.subplots(figsize=(width, 1.2 + 0.8 * len(families)), layout="constrained")
    cmap = plt.get_cmap("RdYlGn").with_extremes(bad="lightgrey")
    im = ax.imshow(np.ma.masked_invalid(rates), cmap=cmap, vmin=0.0, vmax=1.0, aspect="auto")
    for (i, j), t in text.items():
        ax.text(j, i, t, ha="center", va="center", fontsize=9)
    ax.set_xticks(range(len(conditions)), conditions, rotation=30, ha="right")
    ax.set_yticks(range(len(families)), families)
    ax.set_xlabel("condition")
    ax.set_ylabel("world family")
    ax.set_title("success rate (runs not expected to fail)")
    fig.colorbar(im, ax=ax, label="success rate")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _xy(points: Any) -> tuple[list[float], list[float]]:
    pts = [p for p in points or [] if p is not None and len(p) >= 2]
    return [float(p[0]) for p in pts], [float(p[1]) for p in pts]


def save_failures(records: Sequence[dict[str, Any]], path: Path) -> Path | None:
    """Small multiples of the failed and errored runs (not those expected to fail): the taught
    path, the driven path (ground truth [m]), start and target; title the run's id and reason.
    At most :data:`MAX_PANELS` panels; None (nothing written) when no run failed."""
    failed = sorted((r for r in records if verdict(r) in (FAILED, ERROR)),
                    key=lambda r: str(r["id"]))
    if not failed:
        return None
    shown = failed[:MAX_PANELS]
    plt = _pyplot()
    cols = min(4, len(shown))
    rows = math.ceil(len(shown) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.4 * rows), squeeze=False,
                             layout="constrained")
    for ax, r in zip(axes.flat, shown, strict=False):
        tx, ty = _xy(r.get("taught_path"))
        dx, dy = _xy(r.get("driven_path"))
        if tx:
            ax.plot(tx, ty, "-", color="tab:blue", lw=1.5, label="taught")
            ax.plot(tx[-1], ty[-1], "*", color="tab:blue", ms=10)
        if dx:
            ax.plot(dx, dy, "-", color="tab:red", lw=1.0, label="driven")
            ax.plot(dx[0], dy[0], "o", color="tab:red", ms=4)
        if not (tx or dx):
            ax.text(0.5, 0.5, "no path recorded", ha="center", va="center",
                    transform=ax.transAxes)
        ax.set_aspect("equal", adjustable="datalim")
        reason = textwrap.shorten(str(r.get("reason") or verdict(r)), 60, placeholder="...")
        title = "\n".join(textwrap.wrap(str(r["id"]), 40)[:2] + textwrap.wrap(reason, 40)[:2])
        ax.set_title(title, fontsize=7)
        ax.tick_params(labelsize=6)
    for ax in list(axes.flat)[len(shown):]:
        ax.axis("off")
    if axes.flat[0].get_legend_handles_labels()[0]:
        axes.flat[0].legend(fontsize=6, loc="best")
    more = f" (first {len(shown)} of {len(failed)})" if len(failed) > len(shown) else ""
    fig.suptitle(f"failed runs{more}: taught (blue) and driven (red) paths [m]", fontsize=9)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
