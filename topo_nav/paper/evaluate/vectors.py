"""The homing vectors of an evaluation: every snapshot against every current view, every law.

Features are extracted once per image and reused. For every snapshot/current-view pair of
distinct cells the SIFT matches are computed once; each outlier setting then picks the matches
and the heading change the laws get:

- ``"on"``: the rotation vote (:func:`topo_nav.homing.outliers.reject_outliers`) keeps its
  inliers, and its rotation is the heading change given to the laws that take one (``bovs``,
  ``alv`` need it, ``sbvs`` removes it from its bearing errors); with ``heading="truth"`` the
  vote's inliers get the true heading change instead (the paper's BOVS in Fig. 10).
- ``"off"``: all matches, and the known heading change ``theta_cv - theta_ss`` from the poses.

Besides the laws of :data:`topo_nav.homing.laws.METHODS` two kinds of method are evaluated:

- ``parallax``: the navigator's first-order bearing-parallax direction
  (:func:`topo_nav.nav.keyframe.bearing_offset` on the same matches, turned into the robot
  frame by its own fitted rotation, :func:`~topo_nav.nav.keyframe.toward_keyframe`), what
  ``CompareParams(steer_method="bearings")`` steers by. It uses no scale and no voted heading.
- ``<law>+oracle``, ``<method>+verified``, ``<law>+oracle+verified``: true distance ratios for
  the scale ratios, only the truly correct matches (:mod:`topo_nav.paper.evaluate.oracle`),
  from a database recorded with distance panoramas (``depth/``).

A pair *fails* for a law when the law cannot give a direction: fewer matches than it needs, a
rank-deficient geometry (:class:`~topo_nav.errors.DegenerateInputError`), or a zero vector.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import DatabaseError, DegenerateInputError
from topo_nav.homing.features import FeatureParams, Features, extract_features, match_features
from topo_nav.homing.laws import Matches, homing_vector_of
from topo_nav.homing.outliers import reject_outliers
from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav.keyframe import bearing_offset, toward_keyframe
from topo_nav.paper.database import Cell, ImageDatabase, cell_name
from topo_nav.paper.evaluate.oracle import (
    PARALLAX,
    keypoint_distances,
    keypoint_elevations,
    oracle_matches,
    split_method,
    verified,
)
from topo_nav.paper.evaluate.results import EvalTiming

__all__ = ["PairVectors", "law_vector", "pair_vectors"]

Progress = Callable[[int, int, str], None]
Key = tuple[str, str]
"""``(method, outlier setting)``."""

_NEEDS_HEADING = frozenset({"bovs", "alv", "sbvs"})


@dataclass(frozen=True, eq=False)
class PairVectors:
    """The homing vectors of one database, per law and outlier setting.

    Attributes:
        cells: the N current-view cells.
        poses: (N, 3) current-view poses ``(x, y, theta)`` [m, m, rad].
        snapshot_poses: (S, 3) snapshot poses [m, m, rad].
        vectors: ``{(method, setting): (S, N, 2)}`` homing vectors, current robot frame; NaN
            for the snapshot's own cell and for failed pairs.
        n_matches: ``{(method, setting): (S, N)}`` matches the law used.
        failed: ``{(method, setting): (S, N) bool}``, True where the law gave no direction.
        timing: extraction, matching and homing time (``metrics_s`` 0).
    """

    cells: list[Cell]
    poses: NDArray[np.float64]
    snapshot_poses: NDArray[np.float64]
    vectors: dict[Key, NDArray[np.float64]]
    n_matches: dict[Key, NDArray[np.int64]]
    failed: dict[Key, NDArray[np.bool_]]
    timing: EvalTiming


def law_vector(method: str, matches: Matches, rotation: float | None) -> NDArray[np.float64] | None:
    """One law's homing vector, or None where the pair fails for it.

    Args:
        method: the homing law, or :data:`PARALLAX` (the oracle is in ``matches``).
        matches: the matches it gets.
        rotation: the heading change [rad] (None: no matches, so no heading for bovs/alv).
    """
    if method == PARALLAX:
        if len(matches) < 3:
            return None
        offset, rot = bearing_offset(matches.bearings, matches.ref_bearings)
        u = toward_keyframe(offset, rot)
        return None if u[0] == 0.0 and u[1] == 0.0 else u
    try:
        if rotation is None and method in ("bovs", "alv"):
            raise DegenerateInputError("no matches, no heading")
        u = homing_vector_of(method, matches, rotation if method in _NEEDS_HEADING else None)
    except DegenerateInputError:
        return None
    return None if u[0] == 0.0 and u[1] == 0.0 else u


def _extract_all(
    db: ImageDatabase, cells: Sequence[Cell], params: FeatureParams
) -> dict[Cell, Features]:
    return {c: extract_features(db.image(*c), params) for c in cells}


def pair_vectors(
    db: ImageDatabase,
    methods: Sequence[str],
    settings: Sequence[str],
    snapshots: Sequence[Cell],
    *,
    heading: str,
    params: FeatureParams,
    threshold: float,
    progress: Progress | None,
) -> PairVectors:
    """Homing vectors of every snapshot of ``db`` against every current view (see the module).

    Args:
        db: the database; its current views are ``db.current_views()``.
        methods: homing laws.
        settings: outlier settings (``"on"``, ``"off"``).
        snapshots: the snapshot (home) cells.
        heading: with outliers on, ``"vote"`` or ``"truth"``.
        params: SIFT and matching parameters.
        threshold: rotation-vote inlier threshold [rad].
        progress: called as ``progress(done, total, label)`` after each snapshot.
    """
    label = db.name
    cur_db = db.current_views()
    cells = cur_db.cells()
    n, s_count = len(cells), len(snapshots)

    parsed = {m: split_method(m) for m in methods}
    need_depth = any(o or v for _, o, v in parsed.values())
    verify = any(v for _, _, v in parsed.values())
    for d in {db.path: db, cur_db.path: cur_db}.values():
        if need_depth and not d.has_depth:
            raise DatabaseError(
                f"{d.path}: +oracle and +verified need distance panoramas in depth/ (record the "
                "grid with --depth), got none"
            )

    t0 = time.perf_counter()
    snap_feat = _extract_all(db, snapshots, params)
    if cur_db is db:
        cur_feat = dict(snap_feat)
        cur_feat.update(_extract_all(db, [c for c in cells if c not in snap_feat], params))
        n_images = len(cur_feat)
    else:
        cur_feat = _extract_all(cur_db, cells, params)
        n_images = len(snap_feat) + len(cur_feat)
    snap_dist: dict[Cell, NDArray[np.float64]] = {}
    cur_dist: dict[Cell, NDArray[np.float64]] = {}
    if need_depth:
        snap_dist = {c: keypoint_distances(snap_feat[c], db.distance(*c)) for c in snapshots}
        cur_dist = {c: keypoint_distances(cur_feat[c], cur_db.distance(*c)) for c in cells}
    snap_elev = (
        {c: keypoint_elevations(snap_feat[c], db.metadata.get("camera", {})) for c in snapshots}
        if verify
        else {}
    )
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
            truth = float(wrap_angle(poses[b, 2] - snap_poses[a, 2]))
            picked: dict[str, tuple[NDArray[np.intp], float | None]] = {
                "off": (np.arange(len(ic)), truth)
            }
            if "on" in settings:
                if len(ic):
                    inl, vote = reject_outliers(cur.bearings[ic], ref.bearings[ir], threshold)
                    picked["on"] = (np.flatnonzero(inl), vote if heading == "vote" else truth)
                else:
                    picked["on"] = (np.arange(0), None)
            used: dict[tuple[str, bool, bool], Matches] = {}
            rots: dict[str, float | None] = {}
            for s in settings:
                k, rots[s] = picked[s]
                if verify and len(k):
                    ok = verified(
                        snap_poses[a], ref.bearings[ir[k]], snap_elev[ss][ir[k]],
                        snap_dist[ss][ir[k]], poses[b], cur.bearings[ic[k]], cur_dist[cv][ic[k]],
                    )  # fmt: skip
                for ver in (False, True) if verify else (False,):
                    kk = k[ok] if ver and len(k) else k
                    i, j = ic[kk], ir[kk]
                    m_s = Matches(cur.bearings[i], cur.scales[i], ref.bearings[j], ref.scales[j])
                    used[(s, False, ver)] = m_s
                    if need_depth:
                        o = oracle_matches(m_s, cur_dist[cv][i], snap_dist[ss][j])
                        used[(s, True, ver)] = o
            t2 = time.perf_counter()
            match_s += t2 - t1
            n_pairs += 1
            for s in settings:
                rot = rots[s]
                for method in methods:
                    key = (method, s)
                    law, by_oracle, ver = parsed[method]
                    m_used = used[(s, by_oracle, ver)]
                    nmatch[key][a, b] = len(m_used)
                    u = law_vector(law, m_used, rot)
                    if u is None:
                        failed[key][a, b] = True
                    else:
                        vec[key][a, b] = u
            n_vectors += len(settings) * len(methods)
            homing_s += time.perf_counter() - t2
        if progress is not None:
            progress(a + 1, s_count, f"{label}: snapshot {cell_name(ss)}")

    timing = EvalTiming(n_images, extract_s, n_pairs, match_s, n_vectors, homing_s, 0.0)
    return PairVectors(cells, poses, snap_poses, vec, nmatch, failed, timing)
