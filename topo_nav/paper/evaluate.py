"""Homing evaluation on image databases: the paper's Table I (AE, AAE, TAAE, RR) and Fig. 9 data.

For every database, law and outlier setting, every snapshot cell ``ss`` is taken as home in
turn and every other cell as the current view ``cv``. The homing vector ``u`` of the pair comes
from the matched SIFT features (features extracted once per image and reused); its angular error
is measured against the true direction home from the poses, in the current robot frame::

    AE(ss, cv) = |wrap(atan2(u_y, u_x) - (atan2(y_ss - y_cv, x_ss - x_cv) - theta_cv))|
    AAE(ss)    = mean over cv != ss of AE(ss, cv)       (pairs whose law failed left out)
    TAAE(db)   = mean over ss of AAE(ss);  min, max, std (population) of AAE(ss) as well

Outlier settings:

- ``"on"``: the rotation vote (:func:`topo_nav.homing.outliers.reject_outliers`, threshold 1 rad)
  keeps its inliers, and its rotation is the heading change given to the laws that take one
  (``bovs``, ``alv`` need it, ``sbvs`` removes it from its bearing errors). ``heading="truth"``
  keeps the vote's inliers but gives the true heading change instead (the paper's BOVS in
  Fig. 10).
- ``"off"``: all matches, and the known heading change ``theta_cv - theta_ss`` from the poses
  for ``bovs``, ``alv`` and ``sbvs`` (there is no vote to take it from).

A pair *fails* for a law when the law cannot give a direction: fewer matches than it needs, a
rank-deficient geometry (:class:`~topo_nav.errors.DegenerateInputError`), or a zero vector. Fails
are counted separately (``n_failed``) and left out of AE/AAE; they are not NaN in the tables.

Return ratio (Vardy and Möller): from every start cell a walker steps one grid spacing along the
homing vector of the cell nearest to it (rotated into the world frame by that view's heading), at
most ``max_steps`` steps (default ``2 (nx + ny)``); it succeeds once it is within one spacing of
home, and fails when it meets a failed cell or leaves the grid (by more than half a spacing).
RR(ss) is the fraction of start cells that succeed; RR(db) the mean over snapshots.

The metric functions (:func:`angular_errors`, :func:`returns_home`, :func:`aae_stats`) are pure
and work on any vector field; :func:`evaluate_homing` only orchestrates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import DegenerateInputError, InputError
from topo_nav.homing.features import FeatureParams, Features, extract_features, match_features
from topo_nav.homing.laws import METHODS, Matches, homing_vector_of
from topo_nav.homing.outliers import reject_outliers
from topo_nav.homing.panorama import wrap_angle
from topo_nav.paper.database import Cell, ImageDatabase, cell_name, load_database

__all__ = [
    "OUTLIER_SETTINGS",
    "AAEStats",
    "DynamicResult",
    "EvalResult",
    "EvalTiming",
    "FieldResult",
    "aae_stats",
    "angular_errors",
    "dynamic_study",
    "evaluate_homing",
    "home_directions",
    "returns_home",
]

Progress = Callable[[int, int, str], None]

OUTLIER_SETTINGS = ("on", "off")
"""Outlier settings, in table order."""

_NEEDS_HEADING = frozenset({"bovs", "alv", "sbvs"})


# --------------------------------------------------------------------------- metrics (pure)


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


# --------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class FieldResult:
    """One database, one law, one outlier setting: every snapshot against every current view.

    Attributes:
        database: database label (folder name).
        method: homing law.
        outliers: ``"on"`` or ``"off"``.
        snapshots: the S snapshot (home) cells.
        cells: the N current-view cells.
        poses: (N, 3) current-view poses ``(x, y, theta)`` [m, m, rad].
        snapshot_poses: (S, 3) snapshot poses [m, m, rad].
        spacing: grid spacing [m].
        vectors: (S, N, 2) homing vectors, current robot frame; NaN for the snapshot's own cell
            and for failed pairs.
        n_matches: (S, N) matches the law used (the vote's inliers when outliers are on).
        failed: (S, N) bool, True where the law gave no direction (never for the own cell).
        ae: (S, N) angular errors [rad], NaN where ``vectors`` is NaN.
        aae: (S,) AAE per snapshot [rad].
        returned: (S, N) bool, the walk from cv reached ss (see :func:`returns_home`).
        rr: (S,) return ratio per snapshot.
        stats: TAAE, min, max, std of AAE [rad].
    """

    database: str
    method: str
    outliers: str
    snapshots: tuple[Cell, ...]
    cells: tuple[Cell, ...]
    poses: NDArray[np.float64]
    snapshot_poses: NDArray[np.float64]
    spacing: float
    vectors: NDArray[np.float64]
    n_matches: NDArray[np.int64]
    failed: NDArray[np.bool_]
    ae: NDArray[np.float64]
    aae: NDArray[np.float64]
    returned: NDArray[np.bool_]
    rr: NDArray[np.float64]
    stats: AAEStats

    @property
    def n_pairs(self) -> int:
        """Snapshot/current-view pairs with distinct cells."""
        own = sum(1 for s in self.snapshots if s in self.cells)
        return len(self.snapshots) * len(self.cells) - own

    @property
    def n_failed(self) -> int:
        """Pairs where the law gave no direction."""
        return int(self.failed.sum())

    @property
    def return_ratio(self) -> float:
        """RR of the database: mean over snapshots of RR(ss)."""
        return float(np.mean(self.rr)) if self.rr.size else float("nan")

    def row(self) -> dict[str, Any]:
        """Table I entries: TAAE, min, max, std [deg], RR [-], fails and pairs."""

        def deg(v: float) -> float | None:
            return None if not math.isfinite(v) else round(math.degrees(v), 3)

        return {
            "TAAE": deg(self.stats.taae),
            "min": deg(self.stats.aae_min),
            "max": deg(self.stats.aae_max),
            "std": deg(self.stats.aae_std),
            "RR": round(self.return_ratio, 4),
            "failed": self.n_failed,
            "pairs": self.n_pairs,
        }


@dataclass(frozen=True)
class EvalTiming:
    """Where the evaluation spent its time.

    Attributes:
        n_images: images whose features were extracted.
        extract_s: feature extraction, incl. reading the images [s].
        n_pairs: image pairs matched.
        match_s: matching and the rotation votes [s].
        n_vectors: homing vectors computed (pairs x laws x settings, failed ones included).
        homing_s: the homing laws [s].
        metrics_s: AE, AAE and return-ratio walks [s].
    """

    n_images: int = 0
    extract_s: float = 0.0
    n_pairs: int = 0
    match_s: float = 0.0
    n_vectors: int = 0
    homing_s: float = 0.0
    metrics_s: float = 0.0

    def __add__(self, other: EvalTiming) -> EvalTiming:
        return EvalTiming(
            *(getattr(self, f) + getattr(other, f) for f in self.__dataclass_fields__)
        )

    def rates(self) -> dict[str, float]:
        """Homing vectors per second: laws alone, with matching, with extraction too."""

        def per(seconds: float) -> float:
            return self.n_vectors / seconds if seconds > 0 else float("nan")

        return {
            "vectors_per_s_laws": per(self.homing_s),
            "vectors_per_s_with_matching": per(self.homing_s + self.match_s),
            "vectors_per_s_with_extraction": per(self.homing_s + self.match_s + self.extract_s),
        }


@dataclass(frozen=True, eq=False)
class EvalResult:
    """Everything :func:`evaluate_homing` measured.

    Attributes:
        databases: database labels, in order.
        methods: laws, in order.
        settings: outlier settings, in order.
        fields: ``{(database, method, setting): FieldResult}``.
        timing: the cost of the run.
        options: the evaluation's options (threshold, heading source, max_steps, ...).
    """

    databases: tuple[str, ...]
    methods: tuple[str, ...]
    settings: tuple[str, ...]
    fields: Mapping[tuple[str, str, str], FieldResult]
    timing: EvalTiming
    options: Mapping[str, Any] = field(default_factory=dict)

    def field_of(self, database: str, method: str, outliers: str) -> FieldResult:
        """The result of one database, law and setting."""
        return self.fields[(database, method, outliers)]

    def table(self) -> dict[str, Any]:
        """Table I as a JSON-ready dict: rows ``"<law> (outliers on|off)"``, per database."""
        rows = []
        for m in self.methods:
            for s in self.settings:
                rows.append(
                    {
                        "method": m,
                        "outliers": s,
                        "databases": {d: self.field_of(d, m, s).row() for d in self.databases},
                    }
                )
        return {
            "units": {"TAAE": "deg", "min": "deg", "max": "deg", "std": "deg", "RR": "fraction"},
            "databases": list(self.databases),
            "rows": rows,
            "timing": {**vars(self.timing), **self.timing.rates()},
            "options": dict(self.options),
        }


# --------------------------------------------------------------------------- orchestration


def _pick_snapshots(db: ImageDatabase, snapshots: Any) -> list[Cell]:
    cells = db.cells()
    if snapshots is None:
        return cells
    if isinstance(snapshots, int | np.integer) and not isinstance(snapshots, bool):
        if snapshots < 1:
            raise InputError(f"expected a positive number of snapshots, got {snapshots}")
        if snapshots >= len(cells):
            return cells
        idx = np.unique(np.round(np.linspace(0, len(cells) - 1, int(snapshots))).astype(int))
        return [cells[k] for k in idx]
    chosen = [(int(c[0]), int(c[1])) for c in snapshots]
    missing = [c for c in chosen if c not in db]
    if missing:
        raise InputError(
            f"expected snapshot cells of {db.path}, got {len(missing)} not in it: "
            + ", ".join(cell_name(c) for c in missing[:5])
        )
    if not chosen:
        raise InputError("expected at least one snapshot cell, got none")
    return chosen


def _settings(outliers: str) -> tuple[str, ...]:
    table = {"on": ("on",), "off": ("off",), "both": OUTLIER_SETTINGS}
    if outliers not in table:
        raise InputError(f"expected outliers 'on', 'off' or 'both', got {outliers!r}")
    return table[outliers]


def _extract_all(
    db: ImageDatabase, cells: Sequence[Cell], params: FeatureParams
) -> dict[Cell, Features]:
    return {c: extract_features(db.image(*c), params) for c in cells}


def _evaluate_database(
    db: ImageDatabase,
    methods: Sequence[str],
    settings: Sequence[str],
    snapshots: Sequence[Cell],
    *,
    heading: str,
    params: FeatureParams,
    threshold: float,
    max_steps: int | None,
    progress: Progress | None,
) -> tuple[dict[tuple[str, str, str], FieldResult], EvalTiming]:
    label = db.name
    cur_db = db.current_views()
    cells = cur_db.cells()
    n, s_count = len(cells), len(snapshots)
    col = {c: k for k, c in enumerate(cells)}

    t0 = time.perf_counter()
    snap_feat = _extract_all(db, snapshots, params)
    if cur_db is db:
        cur_feat = dict(snap_feat)
        cur_feat.update(_extract_all(db, [c for c in cells if c not in snap_feat], params))
        n_images = len(cur_feat)
    else:
        cur_feat = _extract_all(cur_db, cells, params)
        n_images = len(snap_feat) + len(cur_feat)
    extract_s = time.perf_counter() - t0

    poses = np.array([cur_db.poses[c] for c in cells], dtype=np.float64).reshape(-1, 3)
    snap_poses = np.array([db.poses[c] for c in snapshots], dtype=np.float64).reshape(-1, 3)
    shape = (s_count, n)
    keys = [(m, s) for s in settings for m in methods]
    vec = {k: np.full((*shape, 2), np.nan) for k in keys}
    nmatch = {k: np.zeros(shape, dtype=np.int64) for k in keys}
    failed = {k: np.zeros(shape, dtype=bool) for k in keys}

    match_s = homing_s = 0.0
    n_pairs = n_vectors = 0
    for a, ss in enumerate(snapshots):
        ref = snap_feat[ss]
        for b, cv in enumerate(cells):
            if cv == ss:
                continue
            t1 = time.perf_counter()
            cur = cur_feat[cv]
            ic, ir = match_features(cur, ref, params)
            full = Matches(cur.bearings[ic], cur.scales[ic], ref.bearings[ir], ref.scales[ir])
            truth = float(wrap_angle(poses[b, 2] - snap_poses[a, 2]))
            used: dict[str, tuple[Matches, float | None]] = {"off": (full, truth)}
            if "on" in settings:
                if len(full):
                    inl, vote = reject_outliers(full.bearings, full.ref_bearings, threshold)
                    sub = Matches(
                        full.bearings[inl],
                        full.scales[inl],
                        full.ref_bearings[inl],
                        full.ref_scales[inl],
                    )
                    used["on"] = (sub, vote if heading == "vote" else truth)
                else:
                    used["on"] = (full, None)
            t2 = time.perf_counter()
            match_s += t2 - t1
            n_pairs += 1
            for s in settings:
                m_used, rot = used[s]
                for method in methods:
                    key = (method, s)
                    nmatch[key][a, b] = len(m_used)
                    r = rot if method in _NEEDS_HEADING else None
                    try:
                        if rot is None and method in ("bovs", "alv"):
                            raise DegenerateInputError("no matches, no heading")
                        u = homing_vector_of(method, m_used, r)
                    except DegenerateInputError:
                        failed[key][a, b] = True
                        continue
                    if u[0] == 0.0 and u[1] == 0.0:
                        failed[key][a, b] = True
                        continue
                    vec[key][a, b] = u
            n_vectors += len(settings) * len(methods)
            homing_s += time.perf_counter() - t2
        if progress is not None:
            progress(a + 1, s_count, f"{label}: snapshot {cell_name(ss)}")

    t3 = time.perf_counter()
    cell_arr = np.array(cells, dtype=np.int64).reshape(-1, 2)
    out: dict[tuple[str, str, str], FieldResult] = {}
    for method, s in keys:
        key = (method, s)
        ae = np.full(shape, np.nan)
        returned = np.zeros(shape, dtype=bool)
        rr = np.zeros(s_count)
        for a, ss in enumerate(snapshots):
            home = snap_poses[a, :2]
            ae[a] = angular_errors(vec[key][a], poses, home)
            if ss in col:
                returned[a] = returns_home(
                    vec[key][a], poses, cell_arr, col[ss], cur_db.spacing, max_steps
                )
                rr[a] = returned[a].sum() / max(n - 1, 1)
        aae, stats = aae_stats(ae)
        out[(label, method, s)] = FieldResult(
            database=label,
            method=method,
            outliers=s,
            snapshots=tuple(snapshots),
            cells=tuple(cells),
            poses=poses,
            snapshot_poses=snap_poses,
            spacing=cur_db.spacing,
            vectors=vec[key],
            n_matches=nmatch[key],
            failed=failed[key],
            ae=ae,
            aae=aae,
            returned=returned,
            rr=rr,
            stats=stats,
        )
    timing = EvalTiming(
        n_images, extract_s, n_pairs, match_s, n_vectors, homing_s, time.perf_counter() - t3
    )
    return out, timing


def evaluate_homing(
    databases: Sequence[ImageDatabase | str | Path],
    methods: Sequence[str] = METHODS,
    outliers: str = "on",
    snapshots: int | Sequence[Cell] | None = None,
    progress: Progress | None = None,
    *,
    heading: str = "vote",
    threshold: float = 1.0,
    feature_params: FeatureParams | None = None,
    max_steps: int | None = None,
) -> EvalResult:
    """Evaluate homing laws on image databases (the paper's Table I).

    The CLI calls it as ``topo-nav eval homing DB... [--methods ssvs,hsvs,...]
    [--outliers on|off|both] [--out DIR] [--json]``, then
    :func:`topo_nav.paper.evalplots.write_report`.

    Args:
        databases: :class:`ImageDatabase` objects or folders (loaded with
            :func:`~topo_nav.paper.database.load_database`). Labels are the folder names and
            must differ.
        methods: homing laws, a subset of :data:`topo_nav.homing.laws.METHODS`.
        outliers: ``"on"``, ``"off"`` or ``"both"`` (see the module docstring).
        snapshots: None for every cell as a snapshot, an int n for n cells spread evenly over
            the sorted cells (for speed), or a list of (i, j) cells.
        progress: called as ``progress(done, total, label)`` after each snapshot.
        heading: with outliers on, the heading change given to bovs/alv/sbvs: ``"vote"`` (the
            rotation vote, the default) or ``"truth"`` (from the poses).
        threshold: rotation-vote inlier threshold [rad] (the paper: 1.0).
        feature_params: SIFT and matching parameters; default ``FeatureParams()``.
        max_steps: return-ratio step budget; default ``2 (nx + ny)``.

    Returns:
        The :class:`EvalResult`.

    Raises:
        InputError: an unknown method, setting or heading source; snapshot cells not in a
            database; two databases with one label.
        DatabaseError: a folder that is not a database.
    """
    methods = tuple(methods)
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise InputError(f"expected methods from {', '.join(METHODS)}, got {list(methods)}")
    settings = _settings(outliers)
    if heading not in ("vote", "truth"):
        raise InputError(f"expected heading 'vote' or 'truth', got {heading!r}")
    if not 0.0 < threshold <= math.pi:
        raise InputError(f"expected a threshold in (0, pi] rad, got {threshold}")
    params = FeatureParams() if feature_params is None else feature_params
    dbs = [d if isinstance(d, ImageDatabase) else load_database(d) for d in databases]
    if not dbs:
        raise InputError("expected at least one database, got none")
    labels = [d.name for d in dbs]
    if len(set(labels)) != len(labels):
        raise InputError(f"expected databases with distinct folder names, got {labels}")

    fields: dict[tuple[str, str, str], FieldResult] = {}
    timing = EvalTiming()
    for db in dbs:
        out, t = _evaluate_database(
            db,
            methods,
            settings,
            _pick_snapshots(db, snapshots),
            heading=heading,
            params=params,
            threshold=threshold,
            max_steps=max_steps,
            progress=progress,
        )
        fields.update(out)
        timing = timing + t
    if snapshots is None or isinstance(snapshots, int | np.integer):
        snap_opt: Any = None if snapshots is None else int(snapshots)
    else:
        snap_opt = [[int(c[0]), int(c[1])] for c in snapshots]
    options = {
        "heading": heading,
        "threshold": threshold,
        "max_steps": max_steps,
        "snapshots": snap_opt,
    }
    return EvalResult(tuple(labels), methods, settings, fields, timing, options)


# --------------------------------------------------------------------------- dynamic scenes


def _deg_round(v: float) -> float:
    return round(float(v), 3)


@dataclass(frozen=True, eq=False)
class DynamicResult:
    """The dynamic-scene study: AE distributions with moving people (the paper's Figs. 10, 13).

    Attributes:
        database: database label.
        methods: laws studied.
        heading: heading source of bovs/alv/sbvs with outliers on (``"truth"`` as the paper's
            Fig. 10 BOVS, or ``"vote"``).
        people: number of people in the recording (from ``meta.json``; 0 if unknown).
        result: the underlying :class:`EvalResult` (both outlier settings).
    """

    database: str
    methods: tuple[str, ...]
    heading: str
    people: int
    result: EvalResult

    def errors(self, method: str, outliers: str) -> NDArray[np.float64]:
        """(K,) angular errors [rad] of every pair where the law gave a direction."""
        ae = self.result.field_of(self.database, method, outliers).ae
        return ae[np.isfinite(ae)]

    def summary(self) -> dict[str, Any]:
        """Mean, median, std, 90th percentile [deg] and fails per law and setting."""
        rows = []
        for m in self.methods:
            for s in self.result.settings:
                f = self.result.field_of(self.database, m, s)
                e = np.degrees(self.errors(m, s))

                rows.append(
                    {
                        "method": m,
                        "outliers": s,
                        "mean": _deg_round(e.mean()) if e.size else None,
                        "median": _deg_round(np.median(e)) if e.size else None,
                        "std": _deg_round(e.std()) if e.size else None,
                        "p90": _deg_round(np.percentile(e, 90)) if e.size else None,
                        "failed": f.n_failed,
                        "pairs": f.n_pairs,
                    }
                )
        return {
            "database": self.database,
            "people": self.people,
            "heading": self.heading,
            "rows": rows,
            "note": (
                "Snapshots from the snapshot set, current views from current/ (people elsewhere). "
                f"Outliers on: vote inliers, heading change from the {self.heading} "
                "(for bovs/alv/sbvs); off: all matches, true heading change."
            ),
        }


def dynamic_study(
    database: ImageDatabase | str | Path,
    methods: Sequence[str] = ("bovs", "hsvs", "ssvs"),
    snapshots: int | Sequence[Cell] | None = None,
    progress: Progress | None = None,
    *,
    heading: str = "truth",
    threshold: float = 1.0,
    feature_params: FeatureParams | None = None,
) -> DynamicResult:
    """Angular errors with moving people, outlier rejection on and off (Figs. 10 and 13).

    The database must have a ``current/`` set in which the people are elsewhere than in the
    snapshots (``record_grid(..., people=N)``). Every snapshot/current-view pair of distinct
    cells is one sample. As in the paper, BOVS gets the ground-truth heading by default
    (``heading="truth"``), so the on/off comparison isolates the outlier rejection.

    Args:
        database: an :class:`ImageDatabase` or its folder.
        methods: laws (the paper: bovs, hsvs, ssvs).
        snapshots: as in :func:`evaluate_homing`.
        progress: ``progress(done, total, label)`` after each snapshot.
        heading: ``"truth"`` or ``"vote"``, the heading change with outliers on.
        threshold: rotation-vote inlier threshold [rad].
        feature_params: SIFT and matching parameters.

    Raises:
        InputError: the database has no ``current/`` set.
    """
    db = database if isinstance(database, ImageDatabase) else load_database(database)
    if db.current is None:
        raise InputError(
            f"expected a database with a current/ set (recorded with people), got {db.path} "
            "without one"
        )
    res = evaluate_homing(
        [db],
        methods,
        "both",
        snapshots,
        progress,
        heading=heading,
        threshold=threshold,
        feature_params=feature_params,
    )
    people = db.metadata.get("options", {}).get("people", 0)
    return DynamicResult(db.name, tuple(methods), heading, int(people or 0), res)
