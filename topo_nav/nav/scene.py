"""How fast the view changes with distance near a node: thresholds relative to the scene.

The navigator's goal thresholds are in the units of its view measures: the scale-error
measure (:attr:`~topo_nav.nav.keyframe.ViewComparison.error`, dimensionless) and the
bearing-parallax offset (:attr:`~topo_nav.nav.keyframe.ViewComparison.offset`, in typical
feature distances). How many metres a unit of either is depends on how far away the features
are: in the rooms they were tuned in (features 1-5 m away) the error grows by about 0.30 and
the offset by about 0.35 per metre from a keyframe (medians; 0.15 and 0.17 at the low end);
in an open field, with the features on a
skyline tens of metres away, both grow by about 0.05 per metre, and a goal threshold of 0.07
stops the robot 0.7 m short (``docs/teach.md``, "Relative thresholds").

The map says how fast: two neighbouring keyframes of a route are a known odometry distance
apart (the edge's cost), and comparing one with the other gives the error and the offset over
that distance. :func:`scene_scale` takes the median over the route edges near a node, and
:class:`SceneScale` turns it into factors (at most 1) that tighten the goal thresholds where
the view changes more slowly than in the rooms of the tuning, and leave them where it does
not: today's worlds keep the behaviour they were measured with.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import networkx as nx
import numpy as np

from topo_nav.homing.features import Features
from topo_nav.nav.keyframe import CompareParams, compare_views

__all__ = [
    "ERROR_FLOOR", "REFERENCE_ERROR_PER_M", "REFERENCE_OFFSET_PER_M", "SceneScale",
    "parallax_strength", "scene_scale",
]

#: Scale error per metre between neighbouring keyframes at the low end of the bundled office,
#: where the goal thresholds were tuned: two teaches of its 9.5 m route gave medians 0.30 and
#: 0.32 and lower deciles 0.15 and 0.17. A goal whose scene changes more slowly than this
#: (features farther away than in any part of the office) gets tighter thresholds; one inside
#: the office's own spread keeps them.
REFERENCE_ERROR_PER_M = 0.15
#: Bearing-parallax offset per metre likewise (office medians 0.38 and 0.33, lower deciles
#: 0.20 and 0.17).
REFERENCE_OFFSET_PER_M = 0.17
#: The scale error a view of the goal's own place measures anyway: views 0-5 cm from a goal,
#: turned by a few degrees, measure 0.01-0.03 (medians in field:3, 4, 6 and 7, in the teach
#: run's light and in low sun; 0.004-0.02 in random:1's room). A threshold tightened below it
#: asks for a view no view gives: in field:6 the error grows by 0.013 per metre, the factor
#: is 0.1, and the robot under low sun passed its goal with the along-route sign clean and the
#: error never under 0.007 (it drove on for 13 m). A threshold that is weighed together with
#: the parallax (the along-route sign, the docking offset) is not tightened below this
#: (:meth:`SceneScale.near_error`); one the error decides alone (the goal stop, the settling)
#: is: the parallax must say where the goal is.
ERROR_FLOOR = 0.02
#: Route edges (nearest first) the median is taken over.
EDGES = 4
#: Least factor: a threshold is tightened at most this much (a degenerate comparison must not
#: make the goal unreachable).
MIN_FACTOR = 0.1


@dataclass(frozen=True)
class SceneScale:
    """How fast the view measures grow with distance near a node.

    Attributes:
        error_per_m: scale error per metre (median over nearby route edges), or None when the
            map has no odometry distances (every edge costs 1) or no usable comparison.
        offset_per_m: bearing-parallax offset per metre, or None likewise.
    """

    error_per_m: float | None = None
    offset_per_m: float | None = None

    @property
    def error_factor(self) -> float:
        """Factor on thresholds of the scale error: ``error_per_m / 0.15``, in [0.1, 1]."""
        return _factor(self.error_per_m, REFERENCE_ERROR_PER_M)

    def near_error(self, threshold: float) -> float:
        """``threshold`` (a scale error) times :attr:`error_factor`, but not below
        :data:`ERROR_FLOOR` (nor above ``threshold``): for thresholds weighed with the
        parallax."""
        return max(threshold * self.error_factor, min(threshold, ERROR_FLOOR))

    def floored(self, threshold: float) -> bool:
        """Whether :meth:`near_error` holds ``threshold`` up at :data:`ERROR_FLOOR`: the
        scale error cannot tell the last decimetres to this goal."""
        return threshold * self.error_factor < min(threshold, ERROR_FLOOR)

    def approach(self, error: float, offset: np.ndarray, threshold: float) -> float:
        """How far the goal is, to slow into it by: the scale ``error`` over
        :attr:`error_factor` (a scale error at the reference rate); where the error is
        :meth:`floored` at ``threshold``, the parallax ``offset``'s length over
        :attr:`offset_factor` in the same units (times the reference rates' ratio). In
        field:6 the error over its factor of 0.1 stayed above 0.1 at the goal: the robot came
        in at cruise speed and stopped 0.1 m past it. An all-zero offset is none (a homing law
        other than the bearings steers): the error's, as elsewhere."""
        if not self.floored(threshold) or not np.any(offset):
            return error / self.error_factor
        ratio = REFERENCE_ERROR_PER_M / REFERENCE_OFFSET_PER_M
        return float(np.hypot(*offset)) / self.offset_factor * ratio

    @property
    def offset_factor(self) -> float:
        """Factor on thresholds of the offset: ``offset_per_m / 0.17``, in [0.1, 1]."""
        return _factor(self.offset_per_m, REFERENCE_OFFSET_PER_M)


def _factor(value: float | None, reference: float) -> float:
    if value is None or not math.isfinite(value):
        return 1.0
    return float(np.clip(value / reference, MIN_FACTOR, 1.0))


def scene_scale(
    graph: nx.Graph,
    node: int,
    features: Callable[[int], Features],
    params: CompareParams | None = None,
) -> SceneScale:
    """The scene scale near ``node``: its nearest :data:`EDGES` route edges (breadth first),
    each pair of keyframes compared, error and offset divided by the edge's cost [m].

    Args:
        graph: the map's graph (edges with ``cost`` [m] and ``kind``).
        node: the node.
        features: keyframe features of a node id.
        params: how views are compared (the navigator's).
    """
    p = params or CompareParams()
    edges: list[tuple[int, int, float]] = []
    for a, b in nx.bfs_edges(graph, node):
        e = graph.edges[a, b]
        if e.get("kind") == "route":
            edges.append((a, b, float(e.get("cost", 1.0))))
        if len(edges) >= EDGES:
            break
    if not edges or all(cost == 1.0 for *_, cost in edges):  # no odometry: costs count edges
        return SceneScale()
    errors, offsets = [], []
    for a, b, cost in edges:
        rates = _edge_rates(features(a), features(b), cost, p)
        if rates is None:
            continue
        errors.append(rates[0])
        if rates[1] > 0:
            offsets.append(rates[1])
    return SceneScale(
        float(np.median(errors)) if errors else None,
        float(np.median(offsets)) if offsets else None,
    )


def _edge_rates(
    a: Features, b: Features, cost: float, params: CompareParams
) -> tuple[float, float] | None:
    """``(error, offset)`` per metre between keyframes ``a`` and ``b`` ``cost`` metres apart
    (``b``'s view against ``a``), or None: no distance, or too few inliers."""
    if cost <= 0:
        return None
    cmp = compare_views(b, a, params)
    if not cmp.usable:
        return None
    return cmp.error / cost, float(np.hypot(*cmp.offset)) / cost


def parallax_strength(
    a: Features, b: Features, cost: float, params: CompareParams | None = None
) -> float | None:
    """How well the bearing parallax tells where one is along a route edge: the offset per
    metre between its keyframes ``a`` and ``b`` (``cost`` metres apart) over
    :data:`REFERENCE_OFFSET_PER_M`, in [0, 1]; None when it cannot be measured (no
    distance, too few inliers).

    1 is the office's parallax (features a few metres away); random:11's edge along one
    wall, 1.1 m long, gives 0.31 (an offset of 0.058 over it): there one view's offset is
    noise, its direction flips from frame to frame 0.7 m before the node."""
    rates = _edge_rates(a, b, cost, params or CompareParams())
    if rates is None:
        return None
    return float(min(1.0, rates[1] / REFERENCE_OFFSET_PER_M))
