"""Planning on the topological map: the cheapest unblocked path between two nodes.

The map's graph (:meth:`topo_nav.nav.map.TopoMap.graph`) is undirected; every edge has a ``cost``
(>= 0) and a ``blocked`` flag. A path leaves out the edges the map marks blocked and the edges a
run blocks on the fly (``blocked=``, e.g. an edge the robot just failed to traverse), and
minimises the sum of costs with Dijkstra's algorithm searching from both ends
(:func:`networkx.bidirectional_dijkstra`).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable
from itertools import pairwise
from typing import Any

import networkx as nx

from topo_nav.errors import DegenerateInputError, InputError

__all__ = ["path_cost", "plan_path"]


def _edge_key(a: Hashable, b: Hashable) -> frozenset[Hashable]:
    return frozenset((a, b))


def _blocked_set(blocked: Iterable[tuple[Hashable, Hashable]]) -> set[frozenset[Hashable]]:
    out = set()
    for e in blocked:
        try:
            a, b = e
        except (TypeError, ValueError):
            raise InputError(f"expected blocked edges as (a, b) pairs, got {e!r}") from None
        out.add(_edge_key(a, b))
    return out


def _cost(attrs: dict[str, Any], a: Hashable, b: Hashable, weight: str) -> float:
    c = attrs.get(weight)
    if c is None:
        raise InputError(f"expected every edge to have a {weight!r}, edge {a} -- {b} has none")
    c = float(c)
    if not (math.isfinite(c) and c >= 0.0):
        raise InputError(f"expected edge {weight!r} finite and >= 0, edge {a} -- {b} has {c}")
    return c


def plan_path(
    graph: nx.Graph,
    start: Hashable,
    goal: Hashable,
    *,
    blocked: Iterable[tuple[Hashable, Hashable]] = (),
    weight: str = "cost",
) -> list[Hashable]:
    """The cheapest path from ``start`` to ``goal`` that uses no blocked edge.

    Args:
        graph: undirected graph; edge attribute ``weight`` (>= 0) is the cost, a truthy
            ``blocked`` attribute leaves the edge out.
        start: start node id.
        goal: goal node id.
        blocked: further edges to leave out, as ``(a, b)`` pairs in either order.
        weight: the edge attribute holding the cost.

    Returns:
        Node ids from ``start`` to ``goal`` inclusive (``[start]`` when they are equal).

    Raises:
        InputError: ``start`` or ``goal`` not in the graph, a malformed blocked pair, or an edge
            on the search frontier without a finite non-negative cost.
        DegenerateInputError: no unblocked path joins them.
    """
    if not isinstance(graph, nx.Graph) or graph.is_directed():
        raise InputError(f"expected an undirected networkx.Graph, got {type(graph).__name__}")
    for name, n in (("start", start), ("goal", goal)):
        if n not in graph:
            raise InputError(f"expected {name} to be a node of the map graph, got {n!r}")
    if start == goal:
        return [start]
    extra = _blocked_set(blocked)

    def edge_cost(a: Hashable, b: Hashable, attrs: dict[str, Any]) -> float | None:
        if attrs.get("blocked") or (extra and _edge_key(a, b) in extra):
            return None  # networkx: a None weight hides the edge
        return _cost(attrs, a, b, weight)

    try:
        _, path = nx.bidirectional_dijkstra(graph, start, goal, weight=edge_cost)
    except nx.NetworkXNoPath:
        n_map = sum(1 for *_, d in graph.edges(data="blocked") if d)
        raise DegenerateInputError(
            f"no unblocked path from {start!r} to {goal!r} "
            f"({n_map} edges blocked in the map, {len(extra)} blocked for this run)"
        ) from None
    return list(path)


def path_cost(graph: nx.Graph, path: list[Hashable], weight: str = "cost") -> float:
    """Sum of the edge costs along ``path``.

    Raises:
        InputError: consecutive nodes not joined by an edge, or a bad cost.
    """
    total = 0.0
    for a, b in pairwise(path):
        attrs = graph.get_edge_data(a, b)
        if attrs is None:
            raise InputError(
                f"expected consecutive path nodes joined by an edge, {a} -- {b} is not"
            )
        total += _cost(attrs, a, b, weight)
    return total
