"""Study: what scale error does a view of the goal's own place measure, and what does the scene ask?

For each map given, renders the panorama at poses ``d`` metres from the goal's recorded pose
(random directions, the heading turned by a normal draw of 0.2 rad, seeded) in the map's world,
optionally under other light, lets the navigator look at it against the goal (as in a run:
exposure matched, the faint key points of a dim view) and prints the median and 90th percentile
of the scale-error measure at each distance, with the goal's scene factor and the "near"
threshold it gives (``SceneScale.near_error``). Where the threshold is under the medians at
d = 0, no view of the goal meets it. The table of docs/teach.md ("The scale error's floor")
comes from it.

Run: ``python benchmarks/study_error_floor.py MAP [MAP ...] [--goal E0] [--lighting low_sun]
[--views 8] [--seed 0]``.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _timing  # noqa: F401  (thread settings before numpy work)

DISTANCES = (0.0, 0.05, 0.1, 0.2, 0.4, 0.8)


def goal_errors(map_path: str, goal: str, lighting: str | None, views: int, seed: int
                ) -> tuple[float, float, dict[float, list[float]]]:  # fmt: skip
    """``(error factor, near threshold, {distance: errors of the usable views})``."""
    from sim.blind import blind
    from sim.robot import SimRobot
    from sim.spec import parse_lighting
    from sim.world import World, resolve_spec
    from topo_nav.nav.map import TopoMap
    from topo_nav.nav.navigate import Navigator
    from topo_nav.nav.params import NavParams
    from topo_nav.nav.phases import Look
    from topo_nav.nav.scene import scene_scale

    rng = np.random.default_rng(seed)
    with TopoMap.open(map_path, readonly=True) as m:
        goal_id = m.resolve(int(goal) if goal.isdigit() else goal)
        gx, gy, gth = m.node(goal_id).info.gt_pose
        scale = scene_scale(m.graph(), goal_id, lambda n: m.node(n).features)
        near = scale.near_error(NavParams().goal.goal_near_error)
        spec = resolve_spec(m.meta["world"])
        if lighting:
            spec = replace(spec, light=parse_lighting(lighting, spec.light))
        out: dict[float, list[float]] = {}
        with World(spec) as world:
            robot = SimRobot(world, (gx, gy, gth), seed=seed)
            nav = Navigator(m, blind(robot, True))
            for d in DISTANCES:
                errors = []
                for _ in range(views):
                    a = rng.uniform(-math.pi, math.pi)
                    x, y = gx + d * math.cos(a), gy + d * math.sin(a)
                    turn = rng.normal(0.0, 0.2)
                    if not world.is_free(x, y):
                        continue
                    robot.teleport((x, y, gth + turn))
                    robot.step(0.05)
                    v = nav.observe(Look(nodes=(goal_id,))).views[goal_id]
                    if v.usable:
                        errors.append(float(v.error))
                out[d] = errors
            robot.close()
    return scale.error_factor, near, out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("maps", nargs="+", help="taught maps (SQLite)")
    ap.add_argument("--goal", default="E0", help="goal node: id or label")
    ap.add_argument("--lighting", default=None, help="a lighting preset (record grid's)")
    ap.add_argument("--views", type=int, default=8, help="views per distance")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    for path in a.maps:
        factor, near, errors = goal_errors(path, a.goal, a.lighting, a.views, a.seed)
        print(f"{path}: error factor {factor:.3f}, near threshold {near:.4f}"
              f" ({a.lighting or 'teach light'})")  # fmt: skip
        for d, e in errors.items():
            if e:
                print(f"  d={d:.2f} m: median {np.median(e):.4f}, p90 {np.percentile(e, 90):.4f}"
                      f" ({len(e)} usable views)")  # fmt: skip
            else:
                print(f"  d={d:.2f} m: no usable view")


if __name__ == "__main__":
    main()
