"""The dynamic-scene study: angular errors with moving people, outliers on and off (Figs. 10, 13).

Snapshots come from a database's snapshot set, current views from its ``current/`` set, recorded
with the people elsewhere; :func:`dynamic_study` runs
:func:`~topo_nav.paper.evaluate.evaluate_homing` with both outlier settings and
:class:`DynamicResult` summarises the AE distributions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import InputError
from topo_nav.homing.features import FeatureParams
from topo_nav.paper.database import Cell, ImageDatabase, load_database
from topo_nav.paper.evaluate.results import EvalResult
from topo_nav.paper.evaluate.table import evaluate_homing
from topo_nav.paper.evaluate.vectors import Progress

__all__ = ["DynamicResult", "dynamic_study"]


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
        ae = self.result.field_of(self.database, method, outliers).metrics.ae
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
