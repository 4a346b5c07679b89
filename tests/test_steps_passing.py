"""The navigator's node passing where views are poor, step by step with made-up views: the
weak-parallax wait, the lag carried from node to node, the next node's compass, lost views in a
row. The map and the helpers are test_steps.py's (see its docstring)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_steps import P, _ctx, _following, _graph, _obs, _view

from topo_nav.nav.phases import NavContext, Track
from topo_nav.nav.stepkit import carried_lag, compass_agrees, lag_wait, min_along
from topo_nav.nav.steps import step


def test_a_node_on_an_edge_of_weak_parallax_is_passed_by_its_sign_later():
    # path 1-2-3-4, edges 0.5 m, pass_fraction 0.5. Edge 2-3 of parallax strength 0.2: the
    # along rule waits for 0.5 * (0.5 + 0.5 * 0.8) = 0.45 m driven on node 3, not 0.25
    strength = {(2, 3): 0.2}
    ctx = replace(_ctx(), parallax=lambda a, b: strength.get((min(a, b), max(a, b))))
    behind = _obs((3, _view(60, along=-1.0)), (4, _view(50)))  # node 3 "behind", fewer ahead
    s = _following(k=2, track=Track(from_pass=True, cycles=5, along=-1.0, driven=0.44))
    s2, _ = step(s, behind, ctx)
    # the cycle's forward command is added after the rule: 0.44 < 0.45, still on node 3
    assert s2.path[s2.k] == 3
    s3, _ = step(replace(s, track=replace(s.track, driven=0.45)), behind, ctx)
    assert s3.path[s3.k] == 4
    # homing on node 3 began after a localization or a detour (not from_pass): half the edge
    s4, _ = step(replace(s, track=replace(s.track, from_pass=False, driven=0.25)), behind, ctx)
    assert s4.path[s4.k] == 4
    # edge 3-4 of unknown strength: half the edge, as where it is strong; a loop closure 0
    assert min_along(ctx, (1, 2, 3, 4), 2, True) == pytest.approx(0.45)
    assert min_along(ctx, (1, 2, 3, 4), 3, True) == pytest.approx(0.25)
    assert min_along(ctx, (1, 2, 3, 10, 11), 3, True) == 0.0


def _placed_ctx(corner: bool = False) -> NavContext:
    """The test map with taught odometry positions: nodes 1-4 0.5 m apart on a line, or with
    node 3 round a corner, 0.3 m from node 2 (its edge, the teach run's curve, still 0.5 m)."""
    g = _graph()
    at = {1: (0.0, 0.0), 2: (0.5, 0.0), 3: (0.5, 0.3) if corner else (1.0, 0.0), 4: (1.0, 0.3)
          if corner else (1.5, 0.0)}  # fmt: skip
    for n, (x, y) in at.items():
        g.nodes[n].update(x=x, y=y)
    return NavContext(g, 4, P)


def test_a_node_passed_early_makes_the_next_one_wait_as_much_longer():
    # path 1-2-3-4, edges 0.5 m, half an edge (0.25 m) before the along rule may pass a node.
    # Node 2 passed after 0.25 m: the robot is estimated 0.5 - 0.25 = 0.25 m short of it,
    # so node 3 waits for 0.25 + 0.25 = 0.5 m driven on it, not 0.25
    ctx = _placed_ctx()
    behind = {k: _obs((k, _view(60, along=-1.0)), (k + 1, _view(50))) for k in (2, 3)}
    s = _following(k=1, track=Track(from_pass=True, cycles=5, along=-1.0, driven=0.25))
    s, _ = step(s, behind[2], ctx)
    assert s.path[s.k] == 3 and s.track.lag == pytest.approx(0.25)
    on3 = replace(s.track, cycles=5, along=-1.0)
    s2, _ = step(replace(s, track=replace(on3, driven=0.49)), behind[3], ctx)
    assert s2.path[s2.k] == 3
    # passed after 0.5 m: still 0.25 + 0.5 - 0.5 = 0.25 m short, no farther behind
    s3, _ = step(replace(s, track=replace(on3, driven=0.5)), behind[3], ctx)
    assert s3.path[s3.k] == 4 and s3.track.lag == pytest.approx(0.25)


def test_carried_lag_and_the_wait_it_adds():
    ctx, path = _placed_ctx(), (1, 2, 3, 4)
    chain = Track(from_pass=True, lag=0.1, driven=0.3)
    assert carried_lag(ctx, path, 2, chain) == pytest.approx(0.1 + 0.5 - 0.3)
    # driven past the node: not below 0; a node passed at once: not more than its edge
    assert carried_lag(ctx, path, 2, replace(chain, driven=0.9)) == 0.0
    assert carried_lag(ctx, path, 2, replace(chain, lag=0.4, driven=0.0)) == pytest.approx(0.5)
    # homing on the node began at a localization or a detour, or at the path's first node,
    # or over a loop closure: the edge's length says nothing of the distance to the node
    assert carried_lag(ctx, path, 2, replace(chain, from_pass=False)) == 0.0
    assert carried_lag(ctx, path, 0, chain) == 0.0
    assert carried_lag(ctx, (1, 2, 3, 10, 11), 3, chain) == 0.0
    # without taught positions the spacing is not known: no lag
    assert carried_lag(_ctx(), path, 2, chain) == 0.0
    # the wait: half the edge (0.25) plus the lag, not past the nodes' spacing, not shorter
    assert lag_wait(ctx, path, 2, 0.25, 0.1) == pytest.approx(0.35)
    assert lag_wait(ctx, path, 2, 0.25, 0.4) == pytest.approx(0.5)
    assert lag_wait(ctx, path, 2, 0.25, 0.0) == 0.25
    # round a corner node 3 is 0.3 m from node 2 (edge 0.5 m): a lag of 0.4 adds only 0.05,
    # and passing node 3 after 0.3 m driven leaves 0.1 + 0.3 - 0.3 short
    corner = _placed_ctx(corner=True)
    assert lag_wait(corner, path, 2, 0.25, 0.4) == pytest.approx(0.3)
    assert carried_lag(corner, path, 2, replace(chain, driven=0.3)) == pytest.approx(0.1)


def test_a_node_is_not_passed_onto_a_view_whose_compass_is_off_the_route():
    # keyframe headings (teach odometry): node 2 at 0.0, node 3 at 0.5 rad. A robot 0.1 rad
    # left of node 2's heading is 0.1 - 0.5 = -0.4 rad off node 3's: a view of node 3 with a
    # compass pi from that (a vote locked onto a wrong peak) is not passed onto
    g = _graph()
    for n, theta in ((1, 0.0), (2, 0.0), (3, 0.5), (4, 0.5)):
        g.nodes[n]["theta"] = theta
    ctx, path, jump = NavContext(g, 4, P), (1, 2, 3, 4), P.recovery.jump_angle
    assert compass_agrees(ctx, path, 1, 0.1, _view(rotation=-0.4))
    assert compass_agrees(ctx, path, 1, 0.1, _view(rotation=-0.4 + jump - 0.01))
    assert not compass_agrees(ctx, path, 1, 0.1, _view(rotation=-0.4 + jump + 0.01))
    assert not compass_agrees(ctx, path, 1, 0.1, _view(rotation=-0.4 + math.pi))
    # no compass yet, no headings, a loop closure: not told, so agreed
    assert compass_agrees(ctx, path, 1, None, _view(rotation=3.0))
    assert compass_agrees(_ctx(), path, 1, 0.1, _view(rotation=3.0))
    assert compass_agrees(ctx, (1, 2, 3, 10), 2, 0.1, _view(rotation=3.0))
    # in a step: node 2 behind, 0.25 m driven (half its edge), node 3 with more inliers
    s = _following(k=1, track=Track(from_pass=True, cycles=5, along=-1.0, driven=0.3,
                                    compass=0.1))  # fmt: skip
    flipped = _obs((2, _view(40, along=-1.0, rotation=0.1)), (3, _view(60, rotation=2.7)))
    s1, _ = step(s, flipped, ctx)
    assert s1.path[s1.k] == 2
    agreeing = _obs((2, _view(40, along=-1.0, rotation=0.1)), (3, _view(60, rotation=-0.4)))
    s2, _ = step(s, agreeing, ctx)
    assert s2.path[s2.k] == 3


def test_two_lost_views_in_a_row_pass_one_node_then_wait():
    # path 1-2-3-4, edges 0.5 m: min_driven 0.25 m into node 3. Node 2's view lost, node 3's
    # usable: passed at once. Node 3's view lost the very next cycle, node 4's usable: not
    # passed before 0.125 m driven (half of it): a lost view, coasting on node 3. (Views of 20
    # inliers: a weak level, under VANISH_LEVEL x min_inliers = 30, from which a view fades.)
    ctx = _ctx()
    s, _ = step(_following(k=1), _obs((2, _view(5, usable=False)), (3, _view(20))), ctx)
    assert s.path[s.k] == 3 and s.track.lost_pass and s.track.level == 20
    s2, cmd = step(s, _obs((3, _view(5, usable=False)), (4, _view(20))), ctx)
    assert s2.path[s2.k] == 3 and s2.lost == 1 and cmd.v >= 0.0
    # once 0.125 m has been driven homing on node 3, the same views pass it
    s3, _ = step(replace(s, track=replace(s.track, driven=0.13)),
                 _obs((3, _view(5, usable=False)), (4, _view(20))), ctx)  # fmt: skip
    assert s3.path[s3.k] == 4


def test_a_view_that_vanishes_from_a_strong_level_passes_its_node_only_if_lost_again():
    # random:22 with camera effects, turning at a corner: node 7's views went 32, 5, 42, 9, 34
    # inliers (blur every other frame); passing it on the 9 cut the corner into a box
    ctx = _ctx()
    lost = _obs((2, _view(9, usable=False)), (3, _view(15)))
    for level, passes in ((34.5, False), (29.0, True)):  # 2.5 x min_inliers 12 = 30
        s = _following(k=1, track=Track(level=level, driven=0.3, cycles=5))
        s1, _ = step(s, lost, ctx)
        assert (s1.path[s1.k] == 3) is passes, level
    # not passed on the first lost view: coasting on node 2; the second in a row passes it
    s1, cmd = step(_following(k=1, track=Track(level=34.5, driven=0.3, cycles=5)), lost, ctx)
    assert s1.path[s1.k] == 2 and s1.lost == 1 and cmd.label == "lost"
    s2, _ = step(s1, lost, ctx)
    assert s2.path[s2.k] == 3
