"""Study: how long the loop closures of taught maps are on ground truth, and how their views
compare (docs/teach.md, "A place is joined once, from its nearest node").

A loop closure says "these two nodes are one place": the repeat crosses it at once where it
joins the path's first node or the goal. For every closure of the maps a sweep taught
(``SWEEP_DIR/maps/*.db`` with their ``.json`` sidecars, as ``topo-nav sweep SUITE --out
SWEEP_DIR`` leaves them; any number of folders), this prints its two nodes, whether they are on
one route, its length on ground truth [m], and the scale error and inliers of the later node's
keyframe against the earlier one's (the stored keyframes, as ``compare_views`` compares them).
Then per folder: how many closures, their length's median and largest, how many are longer
than the place gap (``TeachParams.closure_place_gap``, 0.5 m) and than 1 m, and how many
places are joined by two or more nodes of one route.

Run: ``python benchmarks/study_closures.py out/hold out/gen out/std out/fresh`` (the folders of
``topo-nav sweep holdout|generalize|standard|benchmarks/fresh.toml --out ...``; a few seconds a
map), ``--json`` for one JSON object instead of the tables.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from topo_nav.homing.features import NAV_FEATURES
from topo_nav.nav.keyframe import CompareParams, compare_views, map_features
from topo_nav.nav.map import TopoMap
from topo_nav.nav.teach import TeachParams


def closures(db: Path) -> list[dict]:
    """Every loop closure of the map ``db``, the earlier node first."""
    out = []
    with TopoMap.open(db, readonly=True) as m:
        params = CompareParams(features=map_features(NAV_FEATURES, m.meta))
        nodes = {n.id: n for n in m.nodes()}
        for e in m.edges():
            if e.kind != "loop_closure":
                continue
            a, b = sorted((e.a, e.b))
            na, nb = nodes[a], nodes[b]
            gt = (math.dist(na.gt_pose[:2], nb.gt_pose[:2])
                  if na.gt_pose is not None and nb.gt_pose is not None else None)  # fmt: skip
            cmp = compare_views(m.node(b).features, m.node(a).features, params)
            out.append({"a": a, "b": b, "route_b": nb.route, "one_route": na.route == nb.route,
                        "length": gt, "error": cmp.error, "inliers": cmp.inliers})  # fmt: skip
    return out


def summary(maps: dict[str, list[dict]], gap: float) -> dict:
    """Counts over one folder's maps (lengths on ground truth, where the map has it)."""
    lengths = np.array([c["length"] for cs in maps.values() for c in cs
                        if c["length"] is not None])  # fmt: skip
    shared = 0
    for cs in maps.values():  # places joined by two or more nodes of one (later) route
        per_place = Counter((c["a"], c["route_b"]) for c in cs)
        shared += sum(1 for n in per_place.values() if n >= 2)
    return {
        "maps": len(maps),
        "closures": int(sum(len(cs) for cs in maps.values())),
        "median_length": float(np.median(lengths)) if len(lengths) else None,
        "longest": float(lengths.max()) if len(lengths) else None,
        "over_place_gap": int((lengths > gap).sum()),
        "over_1m": int((lengths > 1.0).sum()),
        "places_joined_twice": shared,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", type=Path, help="sweep output folders (with maps/)")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = ap.parse_args(argv)
    gap = TeachParams().closure_place_gap
    result = {}
    for folder in args.folders:
        sidecars = sorted((folder / "maps").glob("*.json"))
        if not sidecars:
            print(f"study_closures: no maps in {folder / 'maps'} (expected a sweep's --out "
                  f"folder)", file=sys.stderr)  # fmt: skip
            return 2
        maps = {json.loads(j.read_text())["case_id"]: closures(j.with_suffix(".db"))
                for j in sidecars}  # fmt: skip
        result[str(folder)] = {"summary": summary(maps, gap), "maps": maps}
    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    for folder, r in result.items():
        print(f"\n{folder}")
        for case, cs in sorted(r["maps"].items()):
            for c in cs:
                length = "?" if c["length"] is None else f"{c['length']:.2f}"
                print(f"  {case:<26} {c['a']:>3}-{c['b']:<3} "
                      f"{'route' if c['one_route'] else 'routes'}  {length:>5} m  "
                      f"error {c['error']:.3f}  {c['inliers']:>3} inliers")  # fmt: skip
        s = r["summary"]
        if s["median_length"] is None:
            print(f"  {s['maps']} maps, {s['closures']} closures with a ground-truth length")
            continue
        print(f"  {s['maps']} maps, {s['closures']} closures: median {s['median_length']:.2f} "
              f"m, longest {s['longest']:.2f} m, {s['over_place_gap']} over {gap:g} m, "
              f"{s['over_1m']} over 1 m; {s['places_joined_twice']} places joined by two or "
              f"more nodes of one route")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
