"""Benchmark: views under other light against keyframes taught under the world's light.

Teaches a route (default the office's of ``sim.sweep.suites.OFFICE``), renders a view 0.18 m
and 0.5 rad off every keyframe under the teach light and under each lighting preset, and for
each way of preparing the views counts the views localized globally (the winner within 3 nodes
of the keyframe it was taken at) and the median inliers against their own keyframe:

- ``as they come``: the navigator without exposure matching;
- ``exposure matched``: each view's grey levels scaled to the mean of its keyframe's thumbnail
  (``topo_nav.homing.features.exposure_matched``; what ``NavParams.match_exposure`` does);
- ``CLAHE``: keyframes and views equalized (``FeatureParams(equalize=2.0)``);
- ``sector matched``: per-sector exposure (``exposure_matched_to``);
- ``sector + faint``: that, and the view extracted at half the keyframes' contrast threshold,
  its faint key points kept when it is dim (``view_params``, ``dim_view_features``: what the
  navigator does).

The figures of docs/teach.md ("Exposure matched to the keyframe") come from it.

Run: ``python benchmarks/bench_light.py [--world office] [--route R] [--keep 200] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _timing  # noqa: F401  (thread settings before numpy)

#: The views' heading change from their keyframes [rad].
TURN = 0.5
LIGHTS = ("teach", "dim", "warm", "low_sun", "dusk")


def measure(world: str, route: str, keep: int = 200) -> dict:
    import numpy as np

    from sim.runs import teach_route
    from sim.spec import parse_lighting
    from sim.world import World, resolve_spec
    from topo_nav.homing.features import (
        NAV_FEATURES,
            exposure_matched,
        exposure_matched_to,
        extract_features,
        )
    from topo_nav.homing.viewfeatures import dim_view_features, view_params
    from topo_nav.nav.keyframe import CompareParams, compare_views
    from topo_nav.nav.localize import Localizer, global_descriptor
    from topo_nav.nav.map import TopoMap, keep_strongest

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.db"
        teach_route(world, route, path)
        with TopoMap.open(path, readonly=True) as m:
            nodes, graph = m.nodes(), m.graph()
            thumbs = [m.thumbnail(n.id) for n in nodes]
    means = [float(t.mean()) for t in thumbs]
    spec = resolve_spec(world)
    views: dict[str, list] = {}
    for light in LIGHTS:
        sp = spec if light == "teach" else replace(spec, light=parse_lighting(light, spec.light))
        with World(sp) as w:
            if light == "teach":
                keyframes = [w.render_panorama(*n.gt_pose) for n in nodes]
            views[light] = [w.render_panorama(n.gt_pose[0] + 0.15, n.gt_pose[1] + 0.1,
                                              n.gt_pose[2] + TURN) for n in nodes]  # fmt: skip
    clahe = replace(NAV_FEATURES, equalize=2.0)
    def sector(p, i):
        return exposure_matched_to(p, thumbs[i], TURN)

    ways = {
        "as they come": (NAV_FEATURES, lambda p, i: p, False),
        "exposure matched": (NAV_FEATURES, lambda p, i: exposure_matched(p, means[i]), False),
        "CLAHE": (clahe, lambda p, i: p, False),
        "sector matched": (NAV_FEATURES, sector, False),
        "sector + faint": (NAV_FEATURES, sector, True),
    }
    out: dict = {"world": world, "route": route, "keep": keep, "nodes": len(nodes), "ways": {}}
    for way, (fp, prepare, faint) in ways.items():
        kf = [keep_strongest(extract_features(p, fp), keep) for p in keyframes]
        desc = np.stack([global_descriptor(p) for p in keyframes])
        loc = Localizer([n.id for n in nodes], desc, kf, graph=graph)
        cp = CompareParams(features=fp)
        rows = {}
        for light in LIGHTS:
            ok, inliers = 0, []
            for i, (n, p) in enumerate(zip(nodes, views[light], strict=True)):
                if faint:
                    f = dim_view_features(extract_features(prepare(p, i), view_params(fp)), fp,
                                          len(kf[i]))  # fmt: skip
                else:
                    f = extract_features(prepare(p, i), fp)
                r = loc.localize(features=f, descriptor=global_descriptor(p))
                ok += bool(r.localized and abs(r.node - n.id) <= 3)
                inliers.append(compare_views(f, kf[i], cp).inliers)
            rows[light] = {"localized": ok, "median_inliers": float(np.median(inliers))}
        out["ways"][way] = rows
    return out


def main() -> None:
    from sim.sweep.suites import OFFICE

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="office", help="a world spec (office, field:1, ...)")
    ap.add_argument("--route", default=OFFICE, help="the route taught (x,y;x,y or random:N)")
    ap.add_argument("--keep", type=int, default=200,
                    help="features a keyframe keeps (the map's max_features, 200)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args()
    r = measure(a.world, a.route, a.keep)
    if a.json:
        json.dump(r, sys.stdout, indent=1)
        return
    print(f"{r['world']}: {r['nodes']} keyframes; views localized (median inliers)")
    print(f"{'light':<10}" + "".join(f"{w:>20}" for w in r["ways"]))
    for light in LIGHTS:
        cells = [f"{v[light]['localized']:>3}/{r['nodes']} ({v[light]['median_inliers']:.0f})"
                 for v in r["ways"].values()]
        print(f"{light:<10}" + "".join(f"{c:>20}" for c in cells))


if __name__ == "__main__":
    main()
