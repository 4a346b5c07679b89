"""Path metrics of a repeat run against its taught path: lateral RMSE and nDTW (pure numpy).

Both compare two ground-truth polylines in the world frame, (N, 2) arrays of x, y [m]: the
**taught path** R (the true positions of the taught nodes along the map's shortest path from
the run's start node to its goal, as :func:`sim.sweep.tasks.run_repeat` takes them) and the
**driven path** Q (the robot's true positions, one per control cycle). Each is first resampled
evenly by arc length (:func:`resample`, default every 0.05 m), so neither the keyframe spacing
nor the control period weighs in.
"""

from __future__ import annotations

import math

import numpy as np

from topo_nav.errors import InputError

STEP = 0.05  #: resampling step [m]
D_TH = 0.25  #: nDTW's distance threshold: the success radius of a run [m]


def _path(points, name: str) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0 or not np.isfinite(p).all():
        raise InputError(f"expected {name} as a finite (N >= 1, 2) array of x, y, got shape "
                         f"{p.shape}")  # fmt: skip
    return p


def resample(points, step: float = STEP) -> np.ndarray:
    """Points every ``step`` [m] of arc length along a polyline, both ends included.

    Args:
        points: (N, 2) [m].
        step: spacing [m] (> 0).

    Returns:
        (M, 2) [m], M = ceil(length / step) + 1 (the last gap may be shorter); one point for a
        path of zero length.
    """
    p = _path(points, "a path")
    if not step > 0:
        raise InputError(f"expected a step > 0, got {step!r}")
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    length = float(s[-1])
    if length <= 0.0:
        return p[:1].copy()
    n = math.ceil(length / step - 1e-9)
    at = np.minimum(np.arange(n + 1) * step, length)
    keep = np.concatenate(([True], seg > 0))  # np.interp needs increasing s
    return np.column_stack([np.interp(at, s[keep], p[keep, 0]), np.interp(at, s[keep], p[keep, 1])])


def distance_to_polyline(points, polyline) -> np.ndarray:
    """(M,) distance [m] of each of ``points`` (M, 2) to the polyline (K, 2) (a point if K=1)."""
    q = _path(points, "points")
    r = _path(polyline, "a polyline")
    if len(r) == 1:
        return np.hypot(*(q - r[0]).T)
    a, b = r[:-1], r[1:]  # (K-1, 2)
    ab = b - a
    den = np.maximum((ab**2).sum(1), 1e-18)
    t = np.clip(((q[:, None, :] - a[None]) * ab[None]).sum(2) / den, 0.0, 1.0)  # (M, K-1)
    foot = a[None] + t[..., None] * ab[None]
    return np.sqrt(((q[:, None, :] - foot) ** 2).sum(2)).min(1)


def lateral_rmse(driven, taught, step: float = STEP) -> float:
    """Root mean square distance [m] of the driven path to the taught path.

    The driven path is resampled every ``step`` [m] of arc length and each sample's distance to
    the taught polyline (nearest point of any segment) is taken; a parallel path offset by d
    has RMSE d.
    """
    return legs_lateral_rmse([(driven, taught)], step)


def legs_lateral_rmse(legs, step: float = STEP) -> float:
    """Root mean square distance [m] of driven legs to their taught paths, over the samples of
    all legs together: ``legs`` is a sequence of ``(driven, taught)`` pairs, each resampled as
    in :func:`lateral_rmse`. A kidnapped robot drives one leg to the moment it is carried and
    another from where it is set down, against the taught path from there (the carrying is no
    driving: joined, the jump would count as a path metres off every route)."""
    d = np.concatenate([distance_to_polyline(resample(q, step), r) for q, r in legs])
    return float(np.sqrt(np.mean(d**2)))


#: A step between two consecutive true positions longer than this [m] is a carrying, not
#: driving (a cycle drives at most 0.05 m; a kidnapping sets the robot 2 m or more away).
CARRY_STEP = 0.5


def carrying_cuts(driven, carryings: int) -> np.ndarray:
    """Indices of ``driven`` (N, 2) after each of its first ``carryings`` steps longer than
    :data:`CARRY_STEP`, in order: where the legs driven between kidnappings start."""
    p = _path(driven, "a driven path")
    return np.flatnonzero(np.hypot(*np.diff(p, axis=0).T) > CARRY_STEP)[:carryings] + 1


def split_at_carryings(driven, carryings: int) -> list[np.ndarray]:
    """``driven`` (N, 2) cut before each of its first ``carryings`` steps longer than
    :data:`CARRY_STEP`, in order: the legs driven between kidnappings."""
    return np.split(_path(driven, "a driven path"), carrying_cuts(driven, carryings))


#: Cycle labels (``Cycle.phase``) of the obstacle phases: backing off a bump, the detour round
#: a static obstacle, the re-check of a blocked edge and the retrace of the way come. They leave
#: the taught path by design; the rest (localize, follow, converge, lost, carry, yield, dock,
#: align) is following (the way back to the route after a detour included).
AWAY_LABELS = frozenset({"back_off", "detour", "recheck", "retrace"})


def following_pieces(driven, labels) -> list[tuple[int, int]]:
    """``(first, end)`` index ranges of ``driven`` (N, 2), in order, where the robot follows:
    the maximal runs of points whose cycle label is not in :data:`AWAY_LABELS`.

    Args:
        driven: (N, 2) positions, the start and then one per control cycle [m].
        labels: N - 1 cycle labels, the label of the cycle that ended at each point after the
            first (the first point takes the first cycle's label).
    """
    p = _path(driven, "a driven path")
    if len(labels) != len(p) - 1:
        raise InputError(f"expected {len(p) - 1} cycle labels for {len(p)} positions, "
                         f"got {len(labels)}")  # fmt: skip
    labels = list(labels)
    away = np.array([lab in AWAY_LABELS for lab in (labels[:1] or [""]) + labels])
    edges = np.flatnonzero(np.diff(np.concatenate(([True], away, [True])).astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def dtw(r: np.ndarray, q: np.ndarray) -> float:
    """Dynamic time warping distance between point sequences (N, 2) and (M, 2): the least sum
    of Euclidean point distances [m] over monotone alignments joining first to first and last
    to last."""
    r, q = _path(r, "r"), _path(q, "q")
    cost = np.sqrt(((r[:, None, :] - q[None, :, :]) ** 2).sum(2))  # (N, M)
    acc = np.full(len(q) + 1, np.inf)
    acc[0] = 0.0
    for i in range(len(r)):
        prev = acc.copy()  # row i-1, with prev[0] the corner
        acc[0] = np.inf
        diag_up = np.minimum(prev[:-1], prev[1:]) + cost[i]  # from (i-1, j-1) or (i-1, j)
        row = acc
        for j in range(len(q)):
            row[j + 1] = min(diag_up[j], row[j] + cost[i, j])
    return float(acc[-1])


def ndtw(taught, driven, d_th: float = D_TH, step: float = STEP) -> float:
    """Normalised dynamic time warping, in (0, 1], 1 for identical paths.

    nDTW = exp(-DTW(R, Q) / (|R| d_th)) (Ilharco et al. 2019, "General Evaluation for
    Instruction Conditioned Navigation using Dynamic Time Warping"), with R the taught and Q
    the driven path, both resampled every ``step`` [m] of arc length, |R| the number of R's
    samples and d_th = 0.25 m, the success radius of a run. A path parallel to R at distance d
    has nDTW = exp(-d / d_th).
    """
    r, q = resample(taught, step), resample(driven, step)
    return float(math.exp(-dtw(r, q) / (len(r) * d_th)))


def thin(points, at_most: int = 400) -> list[list[float]]:
    """At most ``at_most`` of ``points`` (N, 2), evenly by index, ends kept, as [[x, y], ...]
    rounded to mm (for records)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) > at_most:
        p = p[np.unique(np.linspace(0, len(p) - 1, at_most).round().astype(int))]
    return np.round(p, 3).tolist()
