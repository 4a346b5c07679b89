"""The odometry anchor of the arrival check (topo_nav.nav.anchor), with made-up states.

The map: one route 1 - 2 - 3 - 4 along x, its odometry poses at x = 0, 1, 2, 3 (y = 0), and a
node 10 of another route at x = 3 (another odometry frame). The expected distances are read off
those poses; the tolerance is SLACK + DRIFT * path (2.5 m + 10 % of the odometry path).
"""

from __future__ import annotations

from dataclasses import replace

import networkx as nx
import numpy as np
import pytest

from topo_nav.nav import anchor
from topo_nav.nav.keyframe import ViewComparison
from topo_nav.nav.params import NavParams
from topo_nav.nav.phases import Anchor, NavContext, NavState, Observation, Phase, Track
from topo_nav.nav.steps import step

P = NavParams()


def _ctx(goal: int = 4) -> NavContext:
    g = nx.Graph()
    for n in (1, 2, 3, 4):
        g.add_node(n, route=0, x=float(n - 1), y=0.0, theta=0.0)
    g.add_node(10, route=1, x=3.0, y=0.0, theta=0.0)
    for a, b in ((1, 2), (2, 3), (3, 4)):
        g.add_edge(a, b, cost=1.0, kind="route")
    g.add_edge(4, 10, cost=0.0, kind="loop_closure")
    return NavContext(g, goal, P)


def _view(inliers: int, usable: bool | None = None) -> ViewComparison:
    ok = inliers >= P.compare.min_inliers if usable is None else usable
    return ViewComparison(inliers, inliers, 0.5, 0.0, np.zeros(2), 0.1, ok)


def _at(x: float, y: float = 0.0, **views) -> Observation:
    return Observation({int(k[1:]): v for k, v in views.items()}, odometry=(x, y, 0.0))


def test_arrival_agrees_with_the_map_within_slack_and_drift():
    ctx = _ctx()
    a = Anchor(node=1, x=5.0, y=5.0, path=4.0)  # odometry (5, 5) at node 1 (map x = 0)
    s = NavState(phase=Phase.DONE, reason="reached", anchor=a)
    # the goal is 3.0 m from node 1 by the map; the odometry went 3.0 (along y): agrees
    assert anchor.arrival_doubt(s, _at(5.0, 8.0), ctx) is None
    # 6.0 m: off by 3.0 > 2.5 + 0.1 * 4.0 = 2.9
    why = anchor.arrival_doubt(s, _at(5.0, 11.0), ctx)
    assert why == "not at the goal: 6.0 m from node 1 by odometry, 3.0 m by the map"
    # 5.8 m after a path of 4 m: off by 2.8 < 2.9, agrees; so does 0.2 m (off by 2.8)
    assert anchor.arrival_doubt(s, _at(5.0, 10.8), ctx) is None
    assert anchor.arrival_doubt(s, _at(5.0, 5.2), ctx) is None
    # no odometry, no anchor, or a goal on another route: not checked
    assert anchor.arrival_doubt(s, Observation(), ctx) is None
    assert anchor.arrival_doubt(replace(s, anchor=Anchor()), _at(5.0, 11.0), ctx) is None
    assert anchor.arrival_doubt(s, _at(5.0, 11.0), _ctx(goal=10)) is None


def test_a_localization_takes_an_anchor_and_the_path_grows():
    ctx = _ctx()
    before = NavState(phase=Phase.LOCALIZE)
    after = NavState(phase=Phase.FOLLOW, path=(2, 3, 4), k=0)
    s = anchor.follow_up(before, after, _at(1.0, 2.0), ctx)
    assert (s.anchor.node, s.anchor.x, s.anchor.y, s.anchor.path) == (2, 1.0, 2.0, 0.0)
    # following on: 0.3 + 0.4 (a 3-4-5 triangle of steps) of odometry path
    s2 = anchor.follow_up(s, replace(s, t=0.2), _at(1.3, 2.0), ctx)
    s3 = anchor.follow_up(s2, replace(s2, t=0.4), _at(1.3, 2.4), ctx)
    assert s3.anchor.node == 2 and s3.anchor.path == pytest.approx(0.7)
    # a later localization keeps the anchor it has
    s4 = anchor.follow_up(replace(s3, phase=Phase.LOCALIZE), replace(s3, path=(3, 4)),
                          _at(2.0, 2.4), ctx)  # fmt: skip
    assert s4.anchor.node == 2


def test_a_vanished_view_makes_the_anchor_suspect_a_fading_one_does_not():
    ctx = _ctx()
    held = Anchor(node=1, x=0.0, y=0.0, path=2.0, last=(2.0, 0.0))
    # following node 3 at a level of 60 inliers
    s = NavState(phase=Phase.FOLLOW, path=(1, 2, 3, 4), k=2, anchor=held,
                 track=Track(level=60.0, cycles=10))  # fmt: skip
    # 6 inliers: unusable and under VANISH (0.5) x 60 = 30 -> carried away? The anchor is
    # kept (the pass check still weighs it) but suspect
    lost = replace(s, lost=1)
    vanished = anchor.follow_up(s, lost, _at(2.0, v3=_view(6)), ctx).anchor
    assert vanished.node == 1 and vanished.suspect and vanished.resets == 0
    # at a level of 11 (fading already, under min_inliers 12): 5 is no vanishing
    fading = replace(s, track=Track(level=11.0, cycles=10))
    assert not anchor.follow_up(fading, lost, _at(2.0, v3=_view(5)), ctx).anchor.suspect
    # nor is 10 after a level of 18 (10 >= 0.5 x 18)
    level18 = replace(s, track=Track(level=18.0, cycles=10))
    assert not anchor.follow_up(level18, lost, _at(2.0, v3=_view(10)), ctx).anchor.suspect
    # a second lost view in a row is not a vanishing either (the first one was)
    assert not anchor.follow_up(lost, lost, _at(2.0, v3=_view(6)), ctx).anchor.suspect
    # a jump of the compass makes it suspect too (the reason the follow step fails with)
    jumped = replace(s, phase=Phase.LOCALIZE, reason="the view jumped against node 3 (moved?)")
    let_go = anchor.follow_up(s, jumped, _at(2.0, v3=_view(40)), ctx)
    assert let_go.anchor.suspect
    # and then the next localization is the new anchor; at node 3, 2.0 m from node 1 by the
    # map, with the odometry 2.0 m from the old anchor, it is where the old one puts it:
    # taken, not counted
    planned = replace(let_go, phase=Phase.FOLLOW, path=(3, 4), k=0)
    same = anchor.follow_up(let_go, planned, _at(2.0), ctx).anchor
    assert (same.node, same.x, same.resets, same.suspect) == (3, 2.0, 0, False)
    # 7.0 m by odometry (off by 5.0 > 2.5 + 0.1 x 2): carried off, counted as a reset; so is
    # a new anchor on another route (nothing to compare)
    s2 = anchor.follow_up(let_go, planned, _at(7.0), ctx)
    assert s2.anchor.node == 3 and s2.anchor.path == 0.0 and s2.anchor.resets == 1
    assert not s2.anchor.suspect
    assert anchor.follow_up(let_go, replace(planned, path=(10,)), _at(2.0), ctx).anchor.resets == 1
    # once a run: the next jump keeps the anchor (lost among look-alikes, not kidnapped again)
    again = replace(s2, phase=Phase.LOCALIZE, reason="the view jumped against node 4 (moved?)")
    assert not anchor.follow_up(s2, again, _at(2.0, v4=_view(40)), ctx).anchor.suspect


def test_a_node_passed_where_the_wheels_never_went_relocalizes_globally():
    ctx = _ctx()
    a = Anchor(node=1, x=0.0, y=0.0, path=1.0, last=(0.5, 0.0))
    # homing on node 3 (map: 2.0 m from node 1) and passing it: node 4 is the better view
    # now (steering.node_passed, its inlier rule), the odometry 0.5 m from the anchor
    s = _following_3(a)
    obs = _at(0.5, v3=_view(20), v4=_view(80))
    s2, cmd = step(s, obs, ctx)
    # 0.5 against 2.0: off by 1.5 <= 2.5 + 0.1 * 1.0: no doubt, node 3 passed
    assert s2.phase is Phase.FOLLOW and s2.k == 3, s2
    # the same views with the anchor's odometry at x = -4.5 (carried 4.5 m without the
    # wheels): went 5.0 m, the map says 2.0, off by 3.0 > 2.5 + 0.1 * 1.0 = 2.6
    far = replace(a, x=-4.5)
    s3, cmd = step(_following_3(far), obs, ctx)
    assert s3.phase is Phase.LOCALIZE and s3.last_target is None, s3
    assert s3.reason == "passed node 3 5.0 m from node 1 by odometry, 2.0 m by the map"
    assert s3.anchor.node is None and s3.anchor.resets == 1 and cmd.v == 0.0
    # the anchor taken again already (resets at MAX_RESETS): not checked, node 3 passed
    spent = replace(far, resets=anchor.MAX_RESETS)
    s4, _ = step(_following_3(spent), obs, ctx)
    assert s4.phase is Phase.FOLLOW and s4.k == 3


def _following_3(a: Anchor) -> NavState:
    """Homing on node 3 of 1-2-3-4 for a while, driven 1.0 m along it (past ``min_driven``,
    half its 1 m edge), node 4's error small already."""
    return NavState(phase=Phase.FOLLOW, path=(1, 2, 3, 4), k=2, anchor=a, visited=(1, 2),
                    track=Track(along=-0.2, cycles=20, driven=1.0, level=60.0))  # fmt: skip


def test_a_doubted_arrival_relocalizes_globally():
    ctx = _ctx()
    a = Anchor(node=1, x=0.0, y=0.0, path=1.0, last=(7.0, 0.0))
    s = NavState(phase=Phase.CHECK, path=(1, 2, 3, 4), k=3, visited=(1, 2, 3, 4),
                 last_target=4, anchor=a)  # fmt: skip
    # nodes 2 and 3 (within check_radius 2 m) match little: the views say reached, but at
    # 7.0 m from node 1 by odometry (off by 4.0 > 2.5 + 0.1 * 1.0)
    rivals = {"v2": _view(5), "v3": _view(5)}
    s2, cmd = step(s, _at(7.0, v4=_view(60), **rivals), ctx)
    assert s2.phase is Phase.LOCALIZE and s2.last_target is None and s2.replans == 1
    assert s2.reason.startswith("not at the goal: 7.0 m from node 1 by odometry, 3.0 m")
    assert s2.visited == (1, 2, 3) and s2.checks == 1 and cmd.wait is False
    # where the odometry agrees (3.0 m from node 1) it is reached
    s3, _ = step(s, _at(3.0, v4=_view(60), **rivals), ctx)
    assert s3.phase is Phase.DONE and s3.reason == "reached"
