"""Localization over a sequence of looks (topo_nav/nav/sequence.py) on hand-made graphs: the
answers follow from the recursion S_t(m) = e_t(m) + max S_{t-1}(n) over n within the distance
driven, worked out by hand below."""

from __future__ import annotations

import networkx as nx
import pytest

from topo_nav.nav.sequence import Belief, SequenceRule, decide, update, within


def chain(n: int, step: float = 0.3) -> nx.Graph:
    """Nodes 0..n-1 along one route, ``step`` m apart."""
    g = nx.Graph()
    for a in range(n - 1):
        g.add_edge(a, a + 1, cost=step, kind="route")
    return g


def looks(g, evidence, moved=0.3, rule=None):
    """Belief after looks with ``moved`` m driven before each but the first, 1 s apart."""
    b = Belief()
    for i, e in enumerate(evidence):
        b = update(b.drove(moved if i else 0.0), e, g, float(i), rule)
    return b


def test_within_follows_costs_and_loop_closures_cost_nothing():
    g = chain(6)
    g.add_edge(5, 0, cost=0.0, kind="loop_closure")  # one place seen twice
    assert within(g, 2, 0.35) == {1, 2, 3}
    assert within(g, 0, 0.35) == {0, 1, 5, 4}  # across the closure at no cost
    assert within(g, 99, 1.0) == {99}  # not in the graph: itself


def test_a_moving_sequence_tells_look_alikes_apart():
    # places 2 and 12 look alike at the first look; driving 0.3 m a look, the views keep
    # matching 3 then 4 (the robot moves along the route), while 12 matches less and less
    g = chain(20)
    b = looks(g, [{2: 20, 12: 20}.items(), {3: 18, 12: 8}.items(), {4: 19, 13: 6}.items()])
    # S(4) = 20 + 18 + 19 = 57; the best away from it: S(13) = 20 + 8 + 6 = 34 -> 0.40 < 0.5
    assert dict(b.scores)[4] == pytest.approx(57)
    assert dict(b.scores)[13] == pytest.approx(34)
    assert decide(b, g) is None
    b = update(b.drove(0.3), {5: 20, 13: 4}.items(), g, 3.0)
    # S(5) = 77, S(13) = 34 + 4 = 38 (13 stays within reach of itself): 0.51 -> localized
    assert decide(b, g) == 5


def test_look_alikes_that_stay_alike_do_not_localize():
    g = chain(20)
    b = looks(g, [{2 + i: 25, 12 + i: 25}.items() for i in range(5)])
    assert b.looks == 5
    assert decide(b, g) is None


def test_weak_looks_add_up_only_while_the_robot_moves():
    g = chain(20)
    weak = [{6: 14, 15: 3}.items(), {6: 13, 15: 2}.items(), {7: 15}.items()]
    moving = looks(g, weak, moved=0.15)
    assert decide(moving, g) == 7  # 42 > 40, no rival within reach, last look saw it
    still = looks(g, weak, moved=0.0)  # turning on the spot: the same view again
    assert still.looks == 1 and decide(still, g) is None


def test_the_last_look_must_see_the_place():
    g = chain(20)
    b = looks(g, [{6: 20}.items(), {6: 20}.items(), {6: 20}.items(), {15: 5}.items()])
    assert dict(b.scores)[6] == pytest.approx(60)
    assert decide(b, g) is None  # the robot is no longer where the sequence says


def test_a_long_gap_starts_a_new_sequence():
    g = chain(20)
    b = looks(g, [{6: 20}.items(), {6: 20}.items()])
    rule = SequenceRule()
    later = update(b.drove(0.3), {6: 20}.items(), g, 1.0 + rule.max_gap + 1.0)
    assert later.looks == 1 and dict(later.scores) == {6: 20.0}
