"""What the homing evaluation returns: one vector field's result, the timing, the whole run.

:class:`FieldResult` is one database, law and outlier setting; :class:`EvalResult` holds them
all with :class:`EvalTiming` and builds Table I (:meth:`EvalResult.table`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import astuple, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from topo_nav.paper.database import Cell
from topo_nav.paper.evaluate.metrics import DISTANCE_BINS, DistanceBins, FieldMetrics, by_distance

__all__ = ["EvalResult", "EvalTiming", "FieldResult"]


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
        metrics: AE, AAE, return walks, RR and the AAE statistics of ``vectors``
            (:class:`~topo_nav.paper.evaluate.metrics.FieldMetrics`).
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
    metrics: FieldMetrics

    def by_distance(self, edges: tuple[float, ...] = DISTANCE_BINS) -> DistanceBins:
        """AE and return success binned by the start's distance from home (edges [m])."""
        m = self.metrics
        return by_distance(m.ae, m.returned, self.failed, self.poses, self.snapshot_poses, edges)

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
        return float(np.mean(self.metrics.rr)) if self.metrics.rr.size else float("nan")

    def row(self) -> dict[str, Any]:
        """Table I entries: TAAE, min, max, std [deg], RR [-], fails and pairs."""

        def deg(v: float) -> float | None:
            return None if not math.isfinite(v) else round(math.degrees(v), 3)

        return {
            "TAAE": deg(self.metrics.stats.taae),
            "min": deg(self.metrics.stats.aae_min),
            "max": deg(self.metrics.stats.aae_max),
            "std": deg(self.metrics.stats.aae_std),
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
        return EvalTiming(*(a + b for a, b in zip(astuple(self), astuple(other), strict=True)))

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
        binned = {
            d: {
                f"{m} (outliers {s})": self.field_of(d, m, s).by_distance().rows()
                for m in self.methods
                for s in self.settings
            }
            for d in self.databases
        }
        return {
            "units": {"TAAE": "deg", "min": "deg", "max": "deg", "std": "deg", "RR": "fraction",
                      "mean_AE": "deg", "median_AE": "deg", "from_m": "m", "to_m": "m"},
            "databases": list(self.databases),
            "rows": rows,
            "by_distance": binned,
            "timing": {**vars(self.timing), **self.timing.rates()},
            "options": dict(self.options),
        }
