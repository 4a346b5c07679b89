"""Pictures of a topological map: nodes at their recorded poses, edges, labels, driven paths.

matplotlib through ``Figure`` only (no pyplot, no global backend), so it is safe in tests and
servers. Nodes are drawn at their ground-truth pose when the map has one (a map taught in
simulation), else at their odometry pose; a map with neither is drawn with a spring layout.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import networkx as nx
import numpy as np
from matplotlib.figure import Figure

from topo_nav.nav.map import TopoMap


def node_positions(topomap: TopoMap) -> tuple[dict[int, tuple[float, float]], str]:
    """Where to draw each node: {id: (x, y)} and which pose was used ('ground truth' | ...)."""
    infos = topomap.nodes()
    if infos and all(n.gt_pose is not None for n in infos):
        return {n.id: n.gt_pose[:2] for n in infos}, "ground-truth pose [m]"
    if infos and all(n.odom_pose is not None for n in infos):
        return {n.id: n.odom_pose[:2] for n in infos}, "odometry pose [m]"
    layout = nx.spring_layout(topomap.graph(), seed=0)
    return {int(k): (float(v[0]), float(v[1])) for k, v in layout.items()}, "layout"


def map_figure(
    topomap: TopoMap,
    *,
    paths: Sequence[tuple[str, np.ndarray]] = (),
    highlight: Sequence[int] = (),
    title: str | None = None,
) -> Figure:
    """The map as a figure.

    Args:
        topomap: an open map.
        paths: (label, (T, 2) positions [m]) drawn over the map, e.g. driven trajectories.
        highlight: node ids drawn larger (e.g. a goto's start and goal).
        title: figure title (default: the map file name and its counts).
    """
    pos, frame = node_positions(topomap)
    fig = Figure(figsize=(8, 6.5), layout="constrained")
    ax = fig.add_subplot()
    styles = {"route": ("0.35", "-"), "loop_closure": ("tab:purple", "--")}
    for e in topomap.edges():
        if e.a not in pos or e.b not in pos:
            continue
        colour, ls = ("tab:red", ":") if e.blocked else styles.get(e.kind, ("0.5", "-"))
        (xa, ya), (xb, yb) = pos[e.a], pos[e.b]
        ax.plot([xa, xb], [ya, yb], color=colour, ls=ls, lw=1.2, zorder=1)
    routes = sorted({n.route for n in topomap.nodes() if n.route is not None})
    cmap = {r: f"C{k % 10}" for k, r in enumerate(routes)}
    for n in topomap.nodes():
        x, y = pos[n.id]
        ax.scatter([x], [y], s=60 if n.id in highlight else 18, color=cmap.get(n.route, "k"),
                   zorder=3, edgecolors="k" if n.id in highlight else "none")
        if n.label:
            ax.annotate(n.label, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=9,
                        weight="bold")
    for k, (label, xy) in enumerate(paths):
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ax.plot(xy[:, 0], xy[:, 1], lw=1.5, color=f"C{(k + len(routes)) % 10}", label=label,
                zorder=2)
        if len(xy):
            ax.scatter(*xy[0], marker="o", color="g", s=30, zorder=4)
            ax.scatter(*xy[-1], marker="x", color="r", s=40, zorder=4)
    for r in routes:
        ax.scatter([], [], color=cmap[r], s=18, label=f"route {r} nodes")
    ax.plot([], [], color=styles["loop_closure"][0], ls="--", label="loop closure")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x, {frame}")
    ax.set_ylabel("y")
    info = topomap.info()
    ax.set_title(title or f"{Path(topomap.path).name}: {info['nodes']} nodes, "
                 f"{info['edges']} edges")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def save_map_figure(topomap: TopoMap, out: str | Path, **kwargs) -> Path:
    """Write :func:`map_figure` to ``out`` (PNG); returns the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    map_figure(topomap, **kwargs).savefig(out, dpi=110)
    return out
