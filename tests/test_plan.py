"""Tests of topo_nav.nav.plan: shortest paths, blocked edges, no path, against brute force."""

from __future__ import annotations

from itertools import pairwise

import networkx as nx
import numpy as np
import pytest

from topo_nav.errors import DegenerateInputError, InputError
from topo_nav.nav.map import TopoMap
from topo_nav.nav.plan import path_cost, plan_path


def diamond() -> nx.Graph:
    """0 -- 1 -- 3 costs 1 + 1; 0 -- 2 -- 3 costs 2 + 2; 3 -- 4 costs 1; 5 isolated."""
    g = nx.Graph()
    g.add_edge(0, 1, cost=1.0, blocked=False)
    g.add_edge(1, 3, cost=1.0, blocked=False)
    g.add_edge(0, 2, cost=2.0, blocked=False)
    g.add_edge(2, 3, cost=2.0, blocked=False)
    g.add_edge(3, 4, cost=1.0, blocked=False)
    g.add_node(5)
    return g


def test_shortest_path_known_answer():
    g = diamond()
    assert plan_path(g, 0, 4) == [0, 1, 3, 4]
    assert plan_path(g, 4, 0) == [4, 3, 1, 0]
    assert path_cost(g, [0, 1, 3, 4]) == 3.0
    assert plan_path(g, 2, 2) == [2]


def test_blocked_flag_in_graph_changes_the_plan():
    g = diamond()
    g.edges[1, 3]["blocked"] = True
    assert plan_path(g, 0, 4) == [0, 2, 3, 4]


@pytest.mark.parametrize("pair", [(1, 3), (3, 1)])
def test_blocked_for_this_run_in_either_order(pair):
    g = diamond()
    assert plan_path(g, 0, 4, blocked=[pair]) == [0, 2, 3, 4]
    assert not g.edges[1, 3]["blocked"]  # the graph itself is untouched


def test_no_path_is_a_degenerate_input_error():
    g = diamond()
    with pytest.raises(DegenerateInputError, match="no unblocked path from 0 to 5"):
        plan_path(g, 0, 5)
    with pytest.raises(DegenerateInputError, match="1 blocked for this run"):
        plan_path(g, 0, 4, blocked=[(3, 4)])


def test_input_errors():
    g = diamond()
    with pytest.raises(InputError, match="start"):
        plan_path(g, 99, 4)
    with pytest.raises(InputError, match="goal"):
        plan_path(g, 0, "kitchen")
    with pytest.raises(InputError, match="pairs"):
        plan_path(g, 0, 4, blocked=[1])  # type: ignore[list-item]
    with pytest.raises(InputError, match="undirected"):
        plan_path(nx.DiGraph(g), 0, 4)
    g.edges[0, 1]["cost"] = -1.0
    with pytest.raises(InputError, match=">= 0"):
        plan_path(g, 0, 4)
    with pytest.raises(InputError, match="joined by an edge"):
        path_cost(g, [0, 4])


def test_matches_brute_force_on_random_graphs():
    """Cost of the plan equals the cheapest of all simple paths (enumerated independently)."""
    rng = np.random.default_rng(11)
    for trial in range(30):
        g = nx.gnm_random_graph(9, 16, seed=trial)
        for a, b in g.edges:
            g.edges[a, b]["cost"] = float(rng.uniform(0.1, 3.0))
            g.edges[a, b]["blocked"] = bool(rng.random() < 0.2)
        s, t = (int(v) for v in rng.choice(9, 2, replace=False))
        open_g = nx.Graph([(a, b, d) for a, b, d in g.edges(data=True) if not d["blocked"]])
        open_g.add_nodes_from(g)
        costs = [
            sum(g.edges[a, b]["cost"] for a, b in pairwise(p))
            for p in nx.all_simple_paths(open_g, s, t)
        ]
        if not costs:
            with pytest.raises(DegenerateInputError):
                plan_path(g, s, t)
            continue
        p = plan_path(g, s, t)
        assert p[0] == s and p[-1] == t
        assert all(not g.edges[a, b]["blocked"] for a, b in pairwise(p))
        assert path_cost(g, p) == pytest.approx(min(costs))


def test_plan_on_a_map_graph_with_a_blocked_edge(tmp_path):
    """A loop closure is the short cut; blocking it in the map sends the plan round the route."""
    from topo_nav.homing.features import Features

    f = Features.empty(64, 16)
    with TopoMap.create(tmp_path / "p.map") as m:
        ids = [m.add_node(f, thumbnail=np.zeros((16, 64), np.uint8)) for _ in range(6)]
        for a, b in pairwise(ids):
            m.add_edge(a, b, 1.0)
        m.add_edge(ids[0], ids[5], 1.5, kind="loop_closure")
        m.set_label(ids[5], "dock")
        goal = m.resolve("dock")
        assert plan_path(m.graph(), ids[0], goal) == [ids[0], ids[5]]
        m.set_blocked(ids[0], ids[5])
        assert plan_path(m.graph(), ids[0], goal) == ids
