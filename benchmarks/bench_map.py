"""Benchmark: map size per node, creation throughput, localization and planning on a big map.

Prints, measured in this one run (the machine is shared: compare figures within a run):

1. **Bytes per node** of a map of real keyframes (``extract_features`` on seeded 1014x172
   ``synthetic_panorama`` images, default :class:`~topo_nav.nav.map.MapParams`), and for a few
   feature caps the bytes per node next to the inliers a perturbed view (rolled, noisy, 6 %
   vertically zoomed) keeps against the capped keyframe -- what the cap costs the homing.
2. **Homing need**: SSVS (``ssvs_norm``) mean angular error against the number of matched
   landmarks in the point world of ``topo_nav.paper.pointworld`` (15 % scale noise, 0.01 rad bearing
   noise), the other half of the cap decision.
3. **Creation throughput** of a synthetic ``--nodes`` (default 10,000) node map: ``--routes``
   chains of route edges plus random loop closures between them. A few real keyframes are
   stored as they are at known nodes; every other node is a decoy made from a real keyframe
   (its geometry, rolled; the shuffled noisy SIFT descriptors of another keyframe; its global
   descriptor perturbed): generation stays fast and only the true node matches well.
4. **Localization** on that map: median over ``--repeats`` queries (a rolled noisy view of a
   true node) of :meth:`Localizer.localize`, with the query's features given (the navigator has
   them already) -- keyframe features cached, and read from SQLite on every query
   (``cache_size=0``) -- and with the query's SIFT extraction included; plus how many queries
   found their node.
5. **Planning** on that map's graph (median over random pairs), and on a 100x100 grid graph
   (a dense mesh, the worst case for Dijkstra; not what taught routes look like).

By default everything runs on one core (BLAS and OpenCV threads set to 1, as in the other
benchmarks).

Run: ``python benchmarks/bench_map.py [--nodes N] [--repeats N] [--threads N] [--keep PATH]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
# _timing first: it sets the BLAS and OpenCV thread counts before numpy loads
from _timing import THREADS, time_it

# isort: split
import cv2
import networkx as nx
import numpy as np

from topo_nav.homing.features import Features, extract_features, match_features
from topo_nav.homing.laws import homing_vector
from topo_nav.homing.outliers import reject_outliers
from topo_nav.homing.synthetic import synthetic_panorama
from topo_nav.nav.localize import LocalizeParams, Localizer, global_descriptor
from topo_nav.nav.map import MapParams, TopoMap, keep_strongest, make_thumbnail
from topo_nav.nav.plan import plan_path
from topo_nav.paper.pointworld import Noise, make_world, observe

W, H = 1014, 172


def perturbed_view(pano: np.ndarray, shift: int, rng: np.random.Generator) -> np.ndarray:
    """Rolled by ``shift`` columns, zoomed 6 % vertically (a little closer), noise sigma 6."""
    q = np.roll(pano, shift, axis=1).astype(np.float64)
    tall = cv2.resize(q, (W, int(H * 1.06)))
    top = (tall.shape[0] - H) // 2
    q = tall[top : top + H] + rng.normal(0.0, 6.0, (H, W))
    return np.clip(np.round(q), 0, 255).astype(np.uint8)


def noisy_roll(pano: np.ndarray, shift: int, rng: np.random.Generator) -> np.ndarray:
    q = np.roll(pano, shift, axis=1) + rng.normal(0.0, 6.0, pano.shape)
    return np.clip(np.round(q), 0, 255).astype(np.uint8)


def decoy(f: Features, other: Features, rng: np.random.Generator) -> Features:
    """A keyframe with the geometry of ``f`` and the (noisy, shuffled) descriptors of ``other``.

    It costs the matcher what a real keyframe costs but matches a view of ``f`` only by chance
    (descriptors merely perturbed would still pass the ratio test against a view of ``f``).
    """
    n = min(len(f), len(other))
    f = f.subset(np.arange(n))
    pick = rng.permutation(len(other))[:n]
    noise = rng.normal(0.0, 8.0, (n, other.descriptors.shape[1]))
    desc = np.clip(other.descriptors[pick] + noise, 0, 255).astype(np.uint8)
    cols = np.mod(f.columns + rng.uniform(0, W), W).astype(np.float32).astype(np.float64)
    return Features(
        np.mod(np.pi - 2 * np.pi * cols / W + np.pi, 2 * np.pi) - np.pi,
        f.scales,
        desc,
        cols,
        f.rows,
        f.responses,
        f.width,
        f.height,
    )


def section_size(panos, feats, tmp: Path) -> None:
    path = tmp / "real.map"
    with TopoMap.create(path) as m:
        for p, f in zip(panos, feats, strict=True):
            m.add_node(f, thumbnail=p, descriptor=global_descriptor(p))
    with TopoMap.open(path, readonly=True) as m:
        info = m.info()
    print(
        f"\n1. map of {info['nodes']} real keyframes (~{np.mean([len(f) for f in feats]):.0f} SIFT "
        f"features each), MapParams() = {MapParams().max_features} kept: "
        f"{info['bytes_per_node'] / 1024:.1f} KiB/node on disk (payload "
        f"{info['payload_bytes_per_node'] / 1024:.1f} KiB: arrays, PNG thumbnail, descriptor)"
    )
    rng = np.random.default_rng(3)
    views = [perturbed_view(p, int(rng.integers(0, W)), rng) for p in panos[:6]]
    fq = [extract_features(v) for v in views]
    print("   cap   KiB/node   inliers of a perturbed view (median over 6)")
    for cap in (100, 150, 200, 256, 300, 0):
        path = tmp / f"cap{cap}.map"
        with TopoMap.create(path, params=MapParams(max_features=cap)) as m:
            for p, f in zip(panos, feats, strict=True):
                m.add_node(f, thumbnail=p, descriptor=global_descriptor(p))
        size = path.stat().st_size / len(panos)
        inl = []
        for q, f in zip(fq, feats[: len(fq)], strict=True):
            ref = keep_strongest(f, cap)
            ic, ir = match_features(q, ref)
            inl.append(int(reject_outliers(q.bearings[ic], ref.bearings[ir]).inliers.sum()))
        print(f"   {cap or 'all':>4}  {size / 1024:8.1f}   {int(np.median(inl)):5d}")


def section_homing_need() -> None:
    rng = np.random.default_rng(0)
    world = make_world(1, n_landmarks=400)
    home = np.array([20.0, 0.0, 0.0])
    ref = observe(world, home)
    poses = [(rng.uniform(-35, 35), rng.uniform(-25, 25)) for _ in range(400)]
    poses = [p for p in poses if np.hypot(p[0] - 20.0, p[1]) > 2.0][:300]
    line = []
    for n in (25, 50, 100, 150, 200, 300):
        aes = []
        for x, y in poses:
            sel = rng.choice(400, n, replace=False)
            o = observe(world, (x, y, 0.0), noise=Noise(0.01, 0.15), rng=rng)
            u = homing_vector(
                "ssvs_norm", o.bearings[sel], o.scales[sel], ref.bearings[sel], ref.scales[sel]
            )
            err = np.arctan2(u[1], u[0]) - np.arctan2(-y, 20.0 - x)
            aes.append(abs(np.angle(np.exp(1j * err))))
        line.append(f"{n}: {np.degrees(np.mean(aes)):.1f}")
    print(
        "\n2. SSVS-norm mean angular error [deg] by matched landmarks (point world, 300 poses, "
        "15 % scale noise):\n   " + ",  ".join(line)
    )


def build_big_map(path: Path, panos, feats, n_nodes: int, n_routes: int, seed: int):
    """Write the synthetic map; return (true node -> keyframe index, seconds, graph)."""
    rng = np.random.default_rng(seed)
    thumbs = [cv2.imencode(".png", make_thumbnail(p))[1].tobytes() for p in panos]
    descs = [global_descriptor(p) for p in panos]
    kept = [keep_strongest(f, MapParams().max_features) for f in feats]
    per_route = n_nodes // n_routes
    true_at = {int(v): k for k, v in enumerate(rng.choice(n_nodes, len(panos), replace=False) + 1)}
    t0 = time.perf_counter()
    with TopoMap.create(path, {"synthetic": {"seed": seed, "nodes": n_nodes}}) as m:
        for i in range(1, n_nodes + 1):
            route = (i - 1) // per_route
            k = true_at.get(i)
            if k is None:
                base = int(rng.integers(len(panos)))
                d = descs[base] + rng.normal(0.0, 0.05, descs[base].shape)
                m.add_node(
                    decoy(kept[base], kept[(base + 1) % len(kept)], rng),
                    thumbnail=thumbs[base],
                    descriptor=d / np.linalg.norm(d),
                    odom_pose=(float(i % per_route), float(route), 0.0),
                    route=route,
                )
            else:
                m.add_node(kept[k], thumbnail=thumbs[k], descriptor=descs[k], route=route)
            if (i - 1) % per_route:
                m.add_edge(i - 1, i, float(rng.uniform(0.3, 0.6)))
        closed: set[tuple[int, int]] = set()
        for _ in range(n_nodes // 25):
            a, b = sorted(int(v) for v in rng.integers(1, n_nodes + 1, 2))
            if (a - 1) // per_route != (b - 1) // per_route and (a, b) not in closed:
                closed.add((a, b))
                m.add_edge(a, b, float(rng.uniform(0.5, 2.0)), kind="loop_closure")
        seconds = time.perf_counter() - t0
        graph = m.graph()
        size = m.file_bytes()
    return true_at, seconds, graph, size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=10_000)
    parser.add_argument("--routes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--threads", type=int, default=1, help="BLAS and OpenCV threads")
    parser.add_argument("--keep", type=Path, default=None, help="write the big map here")
    args = parser.parse_args()

    panos = [synthetic_panorama(W, H, seed=s) for s in range(12)]
    feats = [extract_features(p) for p in panos]
    print(f"{THREADS} thread(s); panoramas {W}x{H} synthetic_panorama seeds 0-11")
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        section_size(panos, feats, tmp)
        section_homing_need()

        path = args.keep or tmp / "big.map"
        true_at, secs, graph, size = build_big_map(path, panos, feats, args.nodes, args.routes, 0)
        n_e = graph.number_of_edges()
        print(
            f"\n3. created a {args.nodes}-node map ({n_e} edges, {size / 2**20:.0f} MiB) in "
            f"{secs:.1f} s: {args.nodes / secs:.0f} nodes/s, {size / 2**20 / secs:.1f} MiB/s "
            "(one transaction per node and per edge)"
        )

        with TopoMap.open(path, readonly=True) as m:
            t0 = time.perf_counter()
            loc = Localizer.from_map(m)
            t_build = time.perf_counter() - t0
            cold = Localizer.from_map(m, LocalizeParams(cache_size=0))
            rng = np.random.default_rng(7)
            nodes = sorted(true_at)
            queries = []
            for r in range(args.repeats):
                nid = nodes[r % len(nodes)]
                view = noisy_roll(panos[true_at[nid]], int(rng.integers(0, W)), rng)
                queries.append((nid, view, extract_features(view), global_descriptor(view)))
            hits = sum(
                int(res.localized and res.node == nid)
                for nid, _, f, d in queries
                for res in [loc.localize(features=f, descriptor=d)]
            )
            it = iter(range(10**9))

            def one(localizer: Localizer, with_extraction: bool = False) -> None:
                _, view, f, d = queries[next(it) % len(queries)]
                if with_extraction:
                    localizer.localize(view)
                else:
                    localizer.localize(features=f, descriptor=d)

            t_warm = time_it(lambda: one(loc), args.repeats)
            t_cold = time_it(lambda: one(cold), args.repeats)
            t_full = time_it(lambda: one(cold, True), args.repeats)
            d_q = queries[0][3]
            t_short = time_it(lambda: loc.shortlist(d_q), 5 * args.repeats)
        k = LocalizeParams().shortlist
        print(
            f"\n4. localization on {args.nodes} nodes (shortlist K = {k}; Localizer.from_map "
            f"{1e3 * t_build:.0f} ms once):\n"
            f"   shortlist only (one {args.nodes}x128 product)     median {1e3 * t_short:7.2f} ms\n"
            f"   features given, keyframes cached           median {1e3 * t_warm:7.2f} ms\n"
            f"   features given, keyframes read from SQLite median {1e3 * t_cold:7.2f} ms\n"
            f"   with the query's SIFT extraction           median {1e3 * t_full:7.2f} ms\n"
            f"   localized at the true node in {hits}/{len(queries)} queries"
        )

        rng = np.random.default_rng(9)
        ids = np.array(sorted(graph.nodes))
        pairs = [tuple(int(v) for v in rng.choice(ids, 2, replace=False)) for _ in range(200)]
        pairs = [p for p in pairs if nx.has_path(graph, *p)][: args.repeats]
        it2 = iter(range(10**9))
        t_plan = time_it(lambda: plan_path(graph, *pairs[next(it2) % len(pairs)]), args.repeats)
        lengths = [len(plan_path(graph, *p)) for p in pairs]
        grid = nx.convert_node_labels_to_integers(nx.grid_2d_graph(100, 100))
        for a, b in grid.edges:
            grid.edges[a, b]["cost"] = float(rng.uniform(0.5, 1.5))
        gpairs = [tuple(int(v) for v in rng.choice(10_000, 2, replace=False)) for _ in range(20)]
        it3 = iter(range(10**9))
        t_grid = time_it(lambda: plan_path(grid, *gpairs[next(it3) % len(gpairs)]), args.repeats)
        t_corner = time_it(lambda: plan_path(grid, 0, 9_999), 5)
        print(
            f"\n5. planning on the {args.nodes}-node map: median {1e3 * t_plan:.2f} ms over "
            f"{len(pairs)} random pairs (paths of {min(lengths)}-{max(lengths)} nodes)\n"
            f"   100x100 grid (dense mesh, worst case): median {1e3 * t_grid:.2f} ms over random "
            f"pairs, corner to corner {1e3 * t_corner:.2f} ms"
        )


if __name__ == "__main__":
    main()
