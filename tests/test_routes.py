"""Route regression: teach a route in simulation, then go to its end seeing only panoramas.

Each case teaches with the scripted driver (ground truth drives, the map gets panoramas and
odometry), then runs ``sim.runs.goto``: the navigator gets a robot with no pose at all
(``BlindRobot``) and the run is judged on the simulator's ground truth against the target
node's recorded pose (success = within 0.25 m and 15 deg). The larger set with success rates
and SPL is ``topo-nav sweep standard`` (docs/sweep.md).
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("pybullet")

from sim.runs import RouteCase, run_case
from topo_nav.nav.map import TopoMap

pytestmark = pytest.mark.slow

CASES = [
    RouteCase("office", "office", ("1.5,1.5;4.5,1.6;6.5,1.5",)),
    RouteCase("corridor_loop", "corridor_loop", ("1.0,1.0;6.5,1.0",)),
    RouteCase("two_rooms", "two_rooms", ("1.5,2.5;6.0,2.6;8.5,2.5",)),
    # random worlds, a random route between two reachable places (4.0 and 3.0 m with these seeds)
    RouteCase("random2", "random:2", ("random:2",), seed=2),
    RouteCase("random4", "random:4", ("random:2",), seed=4),
    RouteCase("office_people", "office", ("1.5,1.5;4.5,1.6;6.5,1.5",), people=4, seed=7),
    RouteCase("two_rooms_people", "two_rooms", ("1.5,2.5;6.0,2.6;8.5,2.5",), people=4, seed=8),
    RouteCase("office_offset_start", "office", ("1.5,1.5;4.5,1.6;6.5,1.5",),
              start_offset=(0.5, math.pi / 2)),
    # route 1 along the south desks, route 2 crosses it at (4.5, 1.6) going north: the goal is
    # route 2's end, reachable only through the loop closure
    RouteCase("office_two_routes", "office", ("1.5,1.5;4.5,1.6;6.5,1.5", "4.5,0.8;4.4,4.3"),
              target="E1"),
]  # fmt: skip


# Known failures, kept running so a fix shows up as XPASS. two_rooms_people, which drifted into
# the door frame, passes since the lateral error is taken in the keyframe's frame;
# office_two_routes since teach's loop closures no longer take the repeat's weak rule and a
# contact from the side is no obstacle on the edge (session 6).
KNOWN_FAILURES: dict[str, str] = {}


def _param(case: RouteCase):
    reason = KNOWN_FAILURES.get(case.name)
    marks = [pytest.mark.xfail(reason=reason, strict=False)] if reason else []
    return pytest.param(case, marks=marks, id=case.name)


@pytest.mark.parametrize("case", [_param(c) for c in CASES])
def test_route(case, tmp_path):
    taught, res = run_case(case, tmp_path)
    summary = (
        f"{case.name}: {res.reason}; {res.position_error:.3f} m, "
        f"{math.degrees(res.heading_error):.1f} deg, replans {res.replans}, "
        f"visited {res.nodes_visited}"
    )
    assert all(len(t.nodes) >= 2 for t in taught)
    if len(case.routes) > 1:
        assert any(t.closures for t in taught[1:]), "the routes were not joined"
    # every loop closure joins two views of one place, judged on ground truth: those found
    # lie up to 1 m apart (keyframes 0.2-0.8 m apart on each route); the wrong ones that sent
    # office_two_routes round in circles were 1.9 and 2.5 m apart
    with TopoMap.open(tmp_path / f"{case.name}.db", readonly=True) as m:
        for e in m.edges():
            if e.kind == "loop_closure":
                a, b = m.node(e.a).info.gt_pose, m.node(e.b).info.gt_pose
                assert math.dist(a[:2], b[:2]) < 1.2, f"closure {e.a}-{e.b}: {a} {b}"
    assert res.reached, summary
    assert res.position_error <= 0.25, summary
    assert res.heading_error <= math.radians(15.0), summary
    assert res.success and 0.0 < res.spl <= 1.0
