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

Besides the laws, ``parallax`` (the navigator's bearing-parallax direction),
``<scale law>+oracle`` (the law with each scale ratio replaced by the true distance ratio) and
``<method>+verified`` (only the truly correct matches), the last two from a database recorded
with distance panoramas (:mod:`~topo_nav.paper.evaluate.oracle`), are evaluated the same way;
:func:`by_distance` bins AE and the return walks by the start's distance from home.

The metric functions (:func:`angular_errors`, :func:`returns_home`, :func:`aae_stats`) are pure
and work on any vector field; :func:`evaluate_homing` only orchestrates.

The modules: :mod:`~topo_nav.paper.evaluate.metrics` (the pure metrics),
:mod:`~topo_nav.paper.evaluate.vectors` (matching, the vote, the laws over every pair),
:mod:`~topo_nav.paper.evaluate.results` (the result values, Table I),
:mod:`~topo_nav.paper.evaluate.table` (:func:`evaluate_homing`) and
:mod:`~topo_nav.paper.evaluate.dynamic` (:func:`dynamic_study`).
"""

from topo_nav.paper.evaluate.dynamic import DynamicResult, dynamic_study
from topo_nav.paper.evaluate.metrics import (
    DISTANCE_BINS,
    AAEStats,
    DistanceBins,
    FieldMetrics,
    aae_stats,
    angular_errors,
    by_distance,
    field_metrics,
    home_directions,
    returns_home,
)
from topo_nav.paper.evaluate.oracle import (
    EVAL_METHODS,
    ORACLE,
    PARALLAX,
    SCALE_LAWS,
    VERIFIED,
    with_variants,
)
from topo_nav.paper.evaluate.results import EvalResult, EvalTiming, FieldResult
from topo_nav.paper.evaluate.table import OUTLIER_SETTINGS, evaluate_homing

__all__ = [
    "DISTANCE_BINS",
    "EVAL_METHODS",
    "ORACLE",
    "OUTLIER_SETTINGS",
    "PARALLAX",
    "SCALE_LAWS",
    "VERIFIED",
    "AAEStats",
    "DistanceBins",
    "DynamicResult",
    "EvalResult",
    "EvalTiming",
    "FieldMetrics",
    "FieldResult",
    "aae_stats",
    "angular_errors",
    "by_distance",
    "dynamic_study",
    "evaluate_homing",
    "field_metrics",
    "home_directions",
    "returns_home",
    "with_variants",
]
