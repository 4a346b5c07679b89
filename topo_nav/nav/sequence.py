"""Localization over a sequence of looks: evidence summed along the map's graph.

One look alone cannot tell places that look alike apart (two aisles of identical racks, two
doors of one corridor), nor trust a view that matches weakly (at dusk, in low sun): the
localizer (:class:`~topo_nav.nav.localize.Localizer`) then says "not localized", and the
navigator approaches its best candidate and looks again. Two looks from one place say the
same (a panoramic camera turned sees the same key points rolled, and the same chance
matches), so a look counts only once the robot has moved ``min_move`` since the last one
counted; by then the node it is nearest has changed by at most that distance along the graph.
The max-sum (Viterbi) recursion over the map's nodes

    S_t(m) = e_t(m) + max { S_{t-1}(n) : n within d_t + ``slack`` of m along the graph }

with ``e_t(m)`` the inliers of look ``t`` against node ``m`` (0 outside its shortlist) and
``d_t`` the distance driven since look ``t - 1`` keeps, for each node, the evidence of the best
sequence of looks ending there that the robot could have made. Over several looks the true
place gathers evidence at every look while a look-alike gathers it only where it still looks
alike, and weak looks add up.

:func:`decide` localizes at the best node when the sequence is long enough, its evidence is
that of two clear looks, no place away from it (beyond the localizer's ``exclude_distance``)
comes close, and the last look itself saw it. Graph distances are odometry metres (a loop
closure costs 0), as everywhere in the navigator.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

import networkx as nx

__all__ = ["Belief", "SequenceRule", "decide", "place_cost", "update", "within"]


@dataclass(frozen=True)
class SequenceRule:
    """When a sequence of looks localizes.

    Attributes:
        min_move: a look counts once the robot has driven this far since the last one [m]
            (the first look always counts) ...
        slack: ... and a sequence may move on by that distance plus this [m] (about a
            keyframe spacing: the nearest node moves on by one when the robot crosses the
            midpoint between two).
        min_looks: least looks in the sequence.
        min_evidence: least summed inliers of the best sequence (two looks of the
            localizer's ``min_inliers``).
        min_confidence: least ``(S1 - S2) / S1``, S2 the best sequence ending farther than
            ``exclude`` from the best one's end.
        min_last: least inliers of the last look at a node within ``exclude`` of the best
            sequence's end (the robot is there now, not was).
        exclude: graph distance within which two ends are one place [m].
        max_gap: looks further apart than this [s] start a new sequence (the robot may have
            driven anywhere in between).
    """

    min_move: float = 0.1
    slack: float = 0.3
    min_looks: int = 3
    min_evidence: float = 40.0
    min_confidence: float = 0.5
    min_last: int = 8
    exclude: float = 1.0
    max_gap: float = 8.0


@dataclass(frozen=True)
class Belief:
    """The sequence so far: each node's best summed evidence (a value).

    Attributes:
        scores: ``(node, S)`` pairs, nodes with evidence only.
        looks: looks summed.
        t: robot time of the last look [s].
        last: the last look's inliers, ``(node, inliers)`` pairs.
        moved: distance driven since the last look counted [m].
    """

    scores: tuple[tuple[int, float], ...] = ()
    looks: int = 0
    t: float = float("-inf")
    last: tuple[tuple[int, int], ...] = ()
    moved: float = 0.0

    def drove(self, distance: float) -> Belief:
        """The belief after the robot drove ``distance`` [m] (either way)."""
        return replace(self, moved=self.moved + abs(float(distance)))


_REACH: weakref.WeakKeyDictionary[nx.Graph, dict[tuple[int, float], frozenset[int]]] = (
    weakref.WeakKeyDictionary()
)


def place_cost(_a: int, _b: int, edge: dict) -> float:
    """An edge's length between places [m], as a networkx weight: its ``cost``, 0 for a loop
    closure (two views of one place)."""
    return 0.0 if edge.get("kind") == "loop_closure" else float(edge.get("cost", 1.0))


def within(graph: nx.Graph, node: int, radius: float) -> frozenset[int]:
    """Nodes at most ``radius`` [m] from ``node`` along the graph (edge ``cost``; a loop
    closure costs 0), ``node`` included; cached per graph."""
    cache = _REACH.setdefault(graph, {})
    key = (int(node), float(radius))
    if key not in cache:
        if node not in graph:
            cache[key] = frozenset({int(node)})
        else:
            cache[key] = frozenset(nx.single_source_dijkstra_path_length(
                graph, node, cutoff=radius, weight=place_cost))
    return cache[key]


def update(
    belief: Belief,
    evidence: Iterable[tuple[int, int]],
    graph: nx.Graph,
    t: float,
    rule: SequenceRule | None = None,
) -> Belief:
    """The belief after one more look (unchanged when the robot has not moved ``min_move``
    since the last look counted; a fresh sequence after ``max_gap`` without a look).

    Args:
        belief: the sequence so far, with the distance driven since (:meth:`Belief.drove`).
        evidence: ``(node, inliers)`` of this look's shortlist.
        graph: the map's graph.
        t: robot time of the look [s].
        rule: the parameters.
    """
    r = rule or SequenceRule()
    if t - belief.t > r.max_gap:
        belief = Belief()
    elif belief.looks and belief.moved < r.min_move:
        return belief
    e: dict[int, float] = {}
    for node, inliers in evidence:
        e[int(node)] = max(e.get(int(node), 0.0), float(inliers))
    carried: dict[int, float] = {}  # each previous score spread as far as the robot drove
    reach = round((belief.moved + r.slack) / 0.05) * 0.05  # in 5 cm steps: a small cache
    for n, score in belief.scores:
        for m in within(graph, n, reach):
            if score > carried.get(m, 0.0):
                carried[m] = score
    scores = {m: carried.get(m, 0.0) + e.get(m, 0.0) for m in set(carried) | set(e)}
    last = tuple(sorted((n, int(v)) for n, v in e.items()))
    kept = tuple(sorted((m, sc) for m, sc in scores.items() if sc > 0))
    return Belief(kept, belief.looks + 1, t, last, 0.0)


def decide(belief: Belief, graph: nx.Graph, rule: SequenceRule | None = None) -> int | None:
    """The node the sequence localizes at, or None (see the module docstring)."""
    r = rule or SequenceRule()
    if belief.looks < r.min_looks or not belief.scores:
        return None
    scores: Mapping[int, float] = dict(belief.scores)
    best = max(scores, key=lambda m: (scores[m], -m))
    s1 = scores[best]
    near = within(graph, best, r.exclude)
    s2 = max((s for m, s in scores.items() if m not in near), default=0.0)
    last = max((n_in for n, n_in in belief.last if n in near), default=0)
    if s1 < r.min_evidence or (s1 - s2) / s1 < r.min_confidence or last < r.min_last:
        return None
    return best
