"""The evaluation's metrics, pure functions of a vector field: AE, AAE, TAAE and the return ratio.

For a home (snapshot) cell ``ss`` and every current view ``cv`` with homing vector ``u`` in the
current robot frame::

    AE(ss, cv) = |wrap(atan2(u_y, u_x) - (atan2(y_ss - y_cv, x_ss - x_cv) - theta_cv))|
    AAE(ss)    = mean over cv != ss of AE(ss, cv)       (pairs whose law failed left out)
    TAAE(db)   = mean over ss of AAE(ss);  min, max, std (population) of AAE(ss) as well

Return ratio (Vardy and Möller): from every start cell a walker steps one grid spacing along the
homing vector of the cell nearest to it (rotated into the world frame by that view's heading), at
most ``max_steps`` steps (default ``2 (nx + ny)``); it succeeds once it is within one spacing of
home, and fails when it meets a failed cell or leaves the grid (by more than half a spacing).
RR(ss) is the fraction of start cells that succeed; RR(db) the mean over snapshots.

Every function works on any vector field (no images); :func:`field_metrics` computes them all
for one law on one database, as :func:`topo_nav.paper.evaluate.evaluate_homing` needs them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import InputError
from topo_nav.homing.panorama import wrap_angle
from topo_nav.paper.database import Cell

__all__ = [
    "DISTANCE_BINS",
    "AAEStats",
    "DistanceBins",
    "FieldMetrics",
    "aae_stats",
    "angular_errors",
    "by_distance",
    "field_metrics",
    "home_directions",
    "returns_home",
]


def home_directions(poses: NDArray[np.float64], home: Sequence[float]) -> NDArray[np.float64]:
    """True direction home of each pose, in that pose's robot frame.

    Args:
        poses: (N, 3) current poses ``(x [m], y [m], theta [rad])``.
        home: (2,) home position [m].

    Returns:
        (N,) bearing of home [rad] in ``[-pi, pi)``.
    """
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    h = np.asarray(home, dtype=np.float64)
    return wrap_angle(np.arctan2(h[1] - p[:, 1], h[0] - p[:, 0]) - p[:, 2])


def angular_errors(
    vectors: NDArray[np.float64], poses: NDArray[np.float64], home: Sequence[float]
) -> NDArray[np.float64]:
    """Angular error AE of homing vectors against the true directions home.

    Args:
        vectors: (N, 2) homing vectors, each in its own current robot frame; a NaN or zero row
            has no direction.
        poses: (N, 3) current poses ``(x, y, theta)`` [m, m, rad].
        home: (2,) home position [m].

    Returns:
        (N,) AE [rad] in ``[0, pi]``; NaN where a vector has no direction.
    """
    u = np.asarray(vectors, dtype=np.float64).reshape(-1, 2)
    if u.shape[0] != np.asarray(poses).reshape(-1, 3).shape[0]:
        raise InputError(
            f"expected one pose per vector, got {u.shape[0]} vectors and poses "
            f"of shape {np.shape(poses)}"
        )
    ae = np.abs(wrap_angle(np.arctan2(u[:, 1], u[:, 0]) - home_directions(poses, home)))
    nodir = ~np.all(np.isfinite(u), axis=1) | np.all(u == 0.0, axis=1)
    ae[nodir] = np.nan
    return ae


def _nearest_cell_lookup(
    cells: NDArray[np.int64], positions: NDArray[np.float64], spacing: float
) -> Callable[[NDArray[np.float64]], NDArray[np.int64]]:
    """A function from (K, 2) points [m] to the index of the nearest cell position.

    On a regular grid (``position = origin + spacing * (i, j)``) it rounds the point to grid
    indices and reads a table of the nearest recorded cell of each grid node (so cells skipped
    inside obstacles are stood in for by their nearest neighbour); otherwise it searches.
    """
    origin = np.median(positions - spacing * cells, axis=0)
    residual = np.abs(positions - (origin + spacing * cells)).max() if len(cells) else 0.0

    def brute(pts: NDArray[np.float64]) -> NDArray[np.int64]:
        d2 = ((pts[:, None, :] - positions[None, :, :]) ** 2).sum(axis=2)
        return np.argmin(d2, axis=1)

    if residual > 0.25 * spacing:
        return brute
    lo = cells.min(axis=0) - 1
    hi = cells.max(axis=0) + 1
    gi, gj = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    nodes = origin + spacing * np.column_stack((gi.ravel(), gj.ravel()))
    table = brute(nodes).reshape(gi.shape)

    def lookup(pts: NDArray[np.float64]) -> NDArray[np.int64]:
        ij = np.rint((pts - origin) / spacing).astype(np.int64)
        ij = np.clip(ij, lo, hi) - lo
        return table[ij[:, 0], ij[:, 1]]

    return lookup


def returns_home(
    vectors: NDArray[np.float64],
    poses: NDArray[np.float64],
    cells: NDArray[np.int64],
    home_index: int,
    spacing: float,
    max_steps: int | None = None,
) -> NDArray[np.bool_]:
    """Vardy and Möller's return test from every start cell on a grid of homing vectors.

    A walker starts at each cell's position and repeatedly steps one ``spacing`` along the
    homing vector of the cell nearest to it, rotated into the world frame by that cell's heading.
    It succeeds when, after a step, it is within one spacing of home; it fails when the nearest
    cell has no direction (NaN or zero vector), when it leaves the grid's bounding box by more
    than half a spacing, or when ``max_steps`` run out.

    Args:
        vectors: (N, 2) homing vectors, robot frame of each cell; the home row is unused.
        poses: (N, 3) ``(x, y, theta)`` [m, m, rad] of the cells.
        cells: (N, 2) integer grid indices (i, j) of the cells.
        home_index: index of the home cell in the arrays.
        spacing: grid spacing [m], > 0.
        max_steps: step budget; default ``2 (nx + ny)`` of the grid's extent.

    Returns:
        (N,) bool, True where the walk from that cell reached home; the home entry is False.
    """
    u = np.asarray(vectors, dtype=np.float64).reshape(-1, 2)
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    n = u.shape[0]
    if p.shape[0] != n or c.shape[0] != n:
        raise InputError(
            f"expected vectors (N, 2), poses (N, 3), cells (N, 2) of one N, got {u.shape}, "
            f"{p.shape}, {c.shape}"
        )
    if not 0 <= home_index < n:
        raise InputError(f"expected a home index in [0, {n}), got {home_index}")
    if not (math.isfinite(spacing) and spacing > 0):
        raise InputError(f"expected a positive spacing [m], got {spacing}")
    if max_steps is None:
        extent = c.max(axis=0) - c.min(axis=0) + 1
        max_steps = int(2 * extent.sum())
    xy = p[:, :2]
    world = p[:, 2] + np.arctan2(u[:, 1], u[:, 0])
    step = spacing * np.column_stack((np.cos(world), np.sin(world)))
    has_dir = np.all(np.isfinite(u), axis=1) & ~np.all(u == 0.0, axis=1)
    nearest = _nearest_cell_lookup(c, xy, spacing)
    box_lo = xy.min(axis=0) - 0.5 * spacing
    box_hi = xy.max(axis=0) + 0.5 * spacing
    home = xy[home_index]
    reach = spacing * (1.0 + 1e-9)

    success = np.zeros(n, dtype=bool)
    active = np.ones(n, dtype=bool)
    active[home_index] = False
    pos = xy.copy()
    for _ in range(max_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        k = nearest(pos[idx])
        ok = has_dir[k]
        active[idx[~ok]] = False
        idx, k = idx[ok], k[ok]
        pos[idx] += step[k]
        inside = np.all((pos[idx] >= box_lo) & (pos[idx] <= box_hi), axis=1)
        active[idx[~inside]] = False
        idx = idx[inside]
        home_now = np.hypot(*(pos[idx] - home).T) <= reach
        success[idx[home_now]] = True
        active[idx[home_now]] = False
    return success


@dataclass(frozen=True)
class AAEStats:
    """Statistics of AAE over snapshots [rad] (NaN when no snapshot has an AAE).

    Attributes:
        taae: mean of AAE(ss). aae_min, aae_max: extremes. aae_std: population std.
    """

    taae: float
    aae_min: float
    aae_max: float
    aae_std: float


def aae_stats(ae: NDArray[np.float64]) -> tuple[NDArray[np.float64], AAEStats]:
    """AAE per snapshot and TAAE, min, max, std over snapshots.

    Args:
        ae: (S, N) angular errors [rad]; NaN for pairs without an error (the snapshot's own
            cell, failed laws).

    Returns:
        (aae, stats): aae (S,) [rad], NaN for a snapshot without any error; stats over the
        finite AAE values.
    """
    a = np.asarray(ae, dtype=np.float64)
    if a.ndim != 2:
        raise InputError(f"expected angular errors of shape (S, N), got {a.shape}")
    counts = np.sum(np.isfinite(a), axis=1)
    sums = np.nansum(a, axis=1)
    aae = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    fin = aae[np.isfinite(aae)]
    if fin.size == 0:
        nan = float("nan")
        return aae, AAEStats(nan, nan, nan, nan)
    return aae, AAEStats(float(fin.mean()), float(fin.min()), float(fin.max()), float(fin.std()))


@dataclass(frozen=True, eq=False)
class FieldMetrics:
    """The metrics of one law's homing vectors from every current view to every snapshot.

    Attributes:
        ae: (S, N) angular errors [rad], NaN where the vector is NaN (own cell, failed pair).
        aae: (S,) AAE per snapshot [rad].
        returned: (S, N) bool, the walk from cv reached ss (see :func:`returns_home`).
        rr: (S,) return ratio per snapshot.
        stats: TAAE, min, max, std of AAE [rad].
    """

    ae: NDArray[np.float64]
    aae: NDArray[np.float64]
    returned: NDArray[np.bool_]
    rr: NDArray[np.float64]
    stats: AAEStats


def field_metrics(
    vectors: NDArray[np.float64],
    poses: NDArray[np.float64],
    cells: Sequence[Cell],
    snapshots: Sequence[Cell],
    snapshot_poses: NDArray[np.float64],
    spacing: float,
    max_steps: int | None = None,
) -> FieldMetrics:
    """AE, AAE, return walks and RR of every snapshot of one database.

    Args:
        vectors: (S, N, 2) homing vectors, current robot frame; NaN for no direction.
        poses: (N, 3) current-view poses ``(x, y, theta)`` [m, m, rad].
        cells: the N current-view cells (grid indices).
        snapshots: the S snapshot (home) cells; a snapshot that is not a current-view cell
            gets no return walks (RR 0).
        snapshot_poses: (S, 3) snapshot poses [m, m, rad].
        spacing: grid spacing [m].
        max_steps: return-walk step budget; default ``2 (nx + ny)``.
    """
    n, s_count = len(cells), len(snapshots)
    col: Mapping[Cell, int] = {c: k for k, c in enumerate(cells)}
    cell_arr = np.array(cells, dtype=np.int64).reshape(-1, 2)
    ae = np.full((s_count, n), np.nan)
    returned = np.zeros((s_count, n), dtype=bool)
    rr = np.zeros(s_count)
    for a, ss in enumerate(snapshots):
        ae[a] = angular_errors(vectors[a], poses, snapshot_poses[a, :2])
        if ss in col:
            returned[a] = returns_home(vectors[a], poses, cell_arr, col[ss], spacing, max_steps)
            rr[a] = returned[a].sum() / max(n - 1, 1)
    aae, stats = aae_stats(ae)
    return FieldMetrics(ae=ae, aae=aae, returned=returned, rr=rr, stats=stats)


DISTANCE_BINS: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)
"""Default edges [m] of the start-to-home distance bins (the off-route range is 0.5-2 m)."""


@dataclass(frozen=True)
class DistanceBins:
    """Angular error and return success of one law binned by the start's distance from home.

    Attributes:
        edges: (B + 1,) bin edges [m]; bin k holds distances in ``[edges[k], edges[k+1])``.
        pairs: (B,) snapshot/start pairs in each bin (own cells left out).
        failed: (B,) pairs whose law gave no direction.
        mean_ae: (B,) mean AE over the pairs with a direction [rad] (NaN for none).
        median_ae: (B,) median AE [rad].
        returned: (B,) fraction of the pairs whose return walk reached home (failed pairs count
            as not returned); NaN for an empty bin.
    """

    edges: tuple[float, ...]
    pairs: NDArray[np.int64]
    failed: NDArray[np.int64]
    mean_ae: NDArray[np.float64]
    median_ae: NDArray[np.float64]
    returned: NDArray[np.float64]

    def rows(self) -> list[dict[str, float | int | None]]:
        """One JSON-ready row per bin: range [m], pairs, failed, mean/median AE [deg], RR."""

        def num(v: float, scale: float = 1.0) -> float | None:
            return None if not math.isfinite(v) else round(scale * v, 4)

        deg = 180.0 / math.pi
        return [
            {
                "from_m": self.edges[k],
                "to_m": self.edges[k + 1],
                "pairs": int(self.pairs[k]),
                "failed": int(self.failed[k]),
                "mean_AE": num(float(self.mean_ae[k]), deg),
                "median_AE": num(float(self.median_ae[k]), deg),
                "RR": num(float(self.returned[k])),
            }
            for k in range(len(self.pairs))
        ]


def by_distance(
    ae: NDArray[np.float64],
    returned: NDArray[np.bool_],
    failed: NDArray[np.bool_],
    poses: NDArray[np.float64],
    snapshot_poses: NDArray[np.float64],
    edges: Sequence[float] = DISTANCE_BINS,
) -> DistanceBins:
    """Bin every snapshot/start pair by the start's distance from home.

    Args:
        ae: (S, N) angular errors [rad], NaN where no direction (and for the own cell).
        returned: (S, N) bool, the return walk from start n reached snapshot s.
        failed: (S, N) bool, the law gave no direction.
        poses: (N, 3) start poses [m, m, rad].
        snapshot_poses: (S, 3) home poses [m, m, rad].
        edges: increasing bin edges [m], at least two.

    Raises:
        InputError: edges not increasing, or arrays of different shapes.
    """
    e = np.asarray(edges, dtype=np.float64)
    if e.ndim != 1 or e.size < 2 or not np.all(np.diff(e) > 0) or not np.all(np.isfinite(e)):
        raise InputError(f"expected at least two increasing finite bin edges [m], got {edges}")
    a = np.asarray(ae, dtype=np.float64)
    r = np.asarray(returned, dtype=bool)
    f = np.asarray(failed, dtype=bool)
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    h = np.asarray(snapshot_poses, dtype=np.float64).reshape(-1, 3)
    if not (a.shape == r.shape == f.shape == (h.shape[0], p.shape[0])):
        raise InputError(
            f"expected ae, returned, failed of shape (S, N) = {(h.shape[0], p.shape[0])}, got "
            f"{a.shape}, {r.shape}, {f.shape}"
        )
    dist = np.hypot(p[None, :, 0] - h[:, None, 0], p[None, :, 1] - h[:, None, 1])
    own = dist < 1e-9
    nb = e.size - 1
    pairs, nfail = np.zeros(nb, np.int64), np.zeros(nb, np.int64)
    mean_ae, med_ae, rr = (np.full(nb, np.nan) for _ in range(3))
    for k in range(nb):
        sel = (dist >= e[k]) & (dist < e[k + 1]) & ~own
        pairs[k] = int(sel.sum())
        nfail[k] = int((sel & f).sum())
        vals = a[sel & np.isfinite(a)]
        if vals.size:
            mean_ae[k], med_ae[k] = float(vals.mean()), float(np.median(vals))
        if pairs[k]:
            rr[k] = float(r[sel].mean())
    return DistanceBins(tuple(float(v) for v in e), pairs, nfail, mean_ae, med_ae, rr)
