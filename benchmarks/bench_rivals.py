"""Benchmark: which of a map's keyframes does a view from a given pose match, and how well?

Renders the panorama at ``--pose x,y,theta`` in the map's world (optionally under other light),
prepares it as the navigator does against the goal (exposure matched as a whole to the goal's
thumbnail; extracted at half the keyframes' contrast threshold, the faint key points kept only in
a dim view, or all of them with ``--faint``) and compares it with every node's keyframe. Prints
the nodes by inliers: a look-alike of the goal shows as the goal near the top at a pose far from
it. The figures of docs/teach.md ("The arrival is checked against wheel odometry") come from it.

Run: ``python benchmarks/bench_rivals.py MAP --pose 7.5,9.79,0.49 --goal E0
[--lighting low_sun] [--faint] [--top 8] [--obstacle x,y,r ...]``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _timing  # noqa: F401  (thread settings before numpy)


def rivals(map_path: str, pose: tuple[float, float, float], goal: str, lighting: str | None,
           faint: bool, obstacles: tuple[str, ...] = ()
           ) -> tuple[int, list[tuple[int, int, float]]]:  # fmt: skip
    """``(goal id, [(node, inliers, scale error), ...])`` sorted by inliers, best first."""
    from sim.conditions import obstacle_cylinder, parse_obstacle
    from sim.spec import parse_lighting
    from sim.world import World, resolve_spec
    from topo_nav.homing.features import exposure_matched, extract_features
    from topo_nav.homing.viewfeatures import dim_view_features, view_params
    from topo_nav.nav.keyframe import CompareParams, compare_views, map_features
    from topo_nav.nav.map import TopoMap

    with TopoMap.open(map_path, readonly=True) as m:
        goal_id = m.resolve(int(goal) if goal.isdigit() else goal)
        fp = map_features(CompareParams().features, m.meta)
        cp = replace(CompareParams(), features=fp)
        spec = resolve_spec(m.meta["world"])
        if lighting:
            spec = replace(spec, light=parse_lighting(lighting, spec.light))
        if obstacles:
            added = tuple(obstacle_cylinder(parse_obstacle(o)) for o in obstacles)
            spec = replace(spec, cylinders=tuple(spec.cylinders) + added)
        with World(spec) as w:
            pano = w.render_panorama(*pose)
        view = extract_features(exposure_matched(pano, float(m.thumbnail(goal_id).mean())),
                                view_params(fp))  # fmt: skip
        if not faint:
            view = dim_view_features(view, fp, len(m.node(goal_id).features))
        rows = []
        for info in m.nodes():
            c = compare_views(view, m.node(info.id).features, cp)
            rows.append((info.id, c.inliers, float(c.error)))
    rows.sort(key=lambda r: -r[1])
    return goal_id, rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("map", help="a map file (its meta names the world)")
    ap.add_argument("--pose", required=True, help="x,y,theta [m, m, rad] of the view")
    ap.add_argument("--goal", default="E0", help="the goal node: id or label")
    ap.add_argument("--lighting", default=None, help="a lighting preset (low_sun, dusk, ...)")
    ap.add_argument("--faint", action="store_true", help="keep every faint key point")
    ap.add_argument("--top", type=int, default=8, help="nodes to print")
    ap.add_argument("--obstacle", action="append", default=[],
                    help="a new cylinder x,y,r [m], as goto's (repeatable)")
    a = ap.parse_args()
    pose = tuple(float(v) for v in a.pose.split(","))
    if len(pose) != 3:
        ap.error(f"expected --pose x,y,theta, got {a.pose!r}")
    goal, rows = rivals(a.map, pose, a.goal, a.lighting, a.faint, tuple(a.obstacle))
    rank = [r[0] for r in rows].index(goal) + 1
    print(f"goal {goal}: rank {rank} of {len(rows)}")
    for node, inliers, error in rows[: a.top]:
        print(f"  node {node:>4}{' (goal)' if node == goal else '':7} {inliers:>4} inliers,"
              f" scale error {error:.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
