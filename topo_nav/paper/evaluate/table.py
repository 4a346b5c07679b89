"""Table I: :func:`evaluate_homing` over image databases, every law and outlier setting.

For every database, law and outlier setting, every snapshot cell ``ss`` is taken as home in
turn and every other cell as the current view ``cv``. The homing vectors come from
:mod:`topo_nav.paper.evaluate.vectors`, their AE, AAE, TAAE and RR from
:mod:`topo_nav.paper.evaluate.metrics`; fails are counted separately (``n_failed``) and left out
of AE/AAE, they are not NaN in the tables.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from topo_nav.errors import InputError
from topo_nav.homing.features import FeatureParams
from topo_nav.homing.laws import METHODS
from topo_nav.paper.database import Cell, ImageDatabase, cell_name, load_database
from topo_nav.paper.evaluate.metrics import field_metrics
from topo_nav.paper.evaluate.oracle import EVAL_METHODS
from topo_nav.paper.evaluate.results import EvalResult, EvalTiming, FieldResult
from topo_nav.paper.evaluate.vectors import PairVectors, Progress, pair_vectors

__all__ = ["OUTLIER_SETTINGS", "evaluate_homing"]

OUTLIER_SETTINGS = ("on", "off")
"""Outlier settings, in table order."""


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


def _field_results(
    db: ImageDatabase, snapshots: Sequence[Cell], pv: PairVectors, max_steps: int | None
) -> tuple[dict[tuple[str, str, str], FieldResult], EvalTiming]:
    """One :class:`FieldResult` per law and setting of one database, and the timing with metrics."""
    t3 = time.perf_counter()
    spacing = db.current_views().spacing
    out: dict[tuple[str, str, str], FieldResult] = {}
    for key in pv.vectors:
        method, s = key
        out[(db.name, method, s)] = FieldResult(
            database=db.name,
            method=method,
            outliers=s,
            snapshots=tuple(snapshots),
            cells=tuple(pv.cells),
            poses=pv.poses,
            snapshot_poses=pv.snapshot_poses,
            spacing=spacing,
            vectors=pv.vectors[key],
            n_matches=pv.n_matches[key],
            failed=pv.failed[key],
            metrics=field_metrics(
                pv.vectors[key],
                pv.poses,
                pv.cells,
                snapshots,
                pv.snapshot_poses,
                spacing,
                max_steps,
            ),
        )
    return out, replace(pv.timing, metrics_s=time.perf_counter() - t3)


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
        methods: homing laws, a subset of :data:`topo_nav.homing.laws.METHODS`, and
            ``parallax``, ``<scale law>+oracle``, ``<method>+verified``
            (:data:`~topo_nav.paper.evaluate.oracle.EVAL_METHODS`; the last two need databases
            recorded with distance panoramas).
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
        DatabaseError: a folder that is not a database; an oracle or verified method on a
            database without ``depth/``.
    """
    methods = tuple(methods)
    unknown = [m for m in methods if m not in EVAL_METHODS]
    if unknown or not methods:
        raise InputError(f"expected methods from {', '.join(EVAL_METHODS)}, got {list(methods)}")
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
        chosen = _pick_snapshots(db, snapshots)
        pv = pair_vectors(
            db,
            methods,
            settings,
            chosen,
            heading=heading,
            params=params,
            threshold=threshold,
            progress=progress,
        )
        out, t = _field_results(db, chosen, pv, max_steps)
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
