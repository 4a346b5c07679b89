"""Benchmark: cost of the homing laws, and of one control cycle against SIFT extraction alone.

Prints, measured in this one run (compare within a run; the machine is shared and noisy):

(a) SSVS against SBVS per call for n = 100, 1000, 10000 matches (target: SSVS at least 5x cheaper
    at n = 1000, and linear in n). Both through the public ``homing_vector`` (input checks
    included) and through ``homing_vector_of`` on pre-validated matches (the law alone).
(b) For a 1014x172 panorama, one control cycle (extract, match against the home keyframe, vote,
    SSVS) against feature extraction alone (target: cycle <= 1.15x extraction).

Run: ``python benchmarks/bench_homing.py`` (add ``--json`` for machine-readable output).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
# _timing first: it sets the BLAS and OpenCV thread counts before numpy loads
from _timing import time_it

# isort: split
import numpy as np

from topo_nav.homing.features import extract_features, match_features
from topo_nav.homing.laws import check_matches, homing_vector, homing_vector_of
from topo_nav.homing.outliers import reject_outliers
from topo_nav.homing.synthetic import synthetic_panorama


def bench_laws(sizes=(100, 1000, 10000)) -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    for n in sizes:
        b, rb = rng.uniform(-np.pi, np.pi, (2, n))
        s, rs = rng.uniform(2.0, 20.0, (2, n))
        m = check_matches(b, s, rb, rs)
        repeats = max(20, 20000 // n)
        row = {"n": n}
        for method in ("ssvs", "sbvs"):
            args = (method, b, s, rb, rs)
            row[f"{method}_us"] = 1e6 * time_it(
                lambda a=args: homing_vector(*a, rotation=0.1), repeats
            )
            row[f"{method}_core_us"] = 1e6 * time_it(
                lambda method=method, m=m: homing_vector_of(method, m, 0.1), repeats
            )
        row["speedup"] = row["sbvs_us"] / row["ssvs_us"]
        row["speedup_core"] = row["sbvs_core_us"] / row["ssvs_core_us"]
        rows.append(row)
    return rows


def bench_cycle(width=1014, height=172, repeats=31) -> dict:
    home = synthetic_panorama(width, height, seed=1)
    # the current view: the home view turned by 37 columns with a little sensor noise
    rng = np.random.default_rng(2)
    noise = rng.normal(0.0, 3.0, home.shape)
    now = np.clip(np.roll(home, 37, axis=1) + noise, 0, 255).astype(np.uint8)
    ref = extract_features(home)  # the keyframe's features are stored once, not per cycle

    def cycle():
        cur = extract_features(now)
        i, j = match_features(cur, ref)
        inliers, _ = reject_outliers(cur.bearings[i], ref.bearings[j])
        k, r = i[inliers], j[inliers]
        return homing_vector("ssvs", cur.bearings[k], cur.scales[k], ref.bearings[r],
                             ref.scales[r])

    def extract():
        return extract_features(now)

    cur = extract_features(now)
    n_matches = len(match_features(cur, ref)[0])

    def rest():  # everything of the cycle but SIFT
        a, b = match_features(cur, ref)
        inliers, _ = reject_outliers(cur.bearings[a], ref.bearings[b])
        k, r = a[inliers], b[inliers]
        return homing_vector("ssvs", cur.bearings[k], cur.scales[k], ref.bearings[r],
                             ref.scales[r])

    # Alternate call by call so a burst of load elsewhere hits all alike; CPU time of this
    # process (time.process_time) is what other processes on a shared machine disturb least.
    walls = {"extract": [], "cycle": [], "rest": []}
    cpus = {"extract": [], "cycle": [], "rest": []}
    fns = {"extract": extract, "cycle": cycle, "rest": rest}
    for _ in range(repeats):
        for name, fn in fns.items():
            w0, c0 = time.perf_counter(), time.process_time()
            fn()
            walls[name].append(time.perf_counter() - w0)
            cpus[name].append(time.process_time() - c0)
    wall = {k: float(np.median(v)) for k, v in walls.items()}
    cpu = {k: float(np.median(v)) for k, v in cpus.items()}
    return {
        "width": width,
        "height": height,
        "features": len(cur),
        "matches": n_matches,
        "extract_ms": 1e3 * wall["extract"],
        "cycle_ms": 1e3 * wall["cycle"],
        "rest_ms": 1e3 * wall["rest"],
        "extract_cpu_ms": 1e3 * cpu["extract"],
        "cycle_cpu_ms": 1e3 * cpu["cycle"],
        "ratio": wall["cycle"] / wall["extract"],
        "ratio_cpu": cpu["cycle"] / cpu["extract"],
        "ratio_parts": 1.0 + wall["rest"] / wall["extract"],
    }


def main() -> None:
    laws = bench_laws()
    cycle = bench_cycle()
    if "--json" in sys.argv:
        print(json.dumps({"laws": laws, "cycle": cycle}, indent=2))
        return
    print("(a) homing law cost per call [us], median (public API / law alone)")
    print(f"{'n':>6} {'SSVS':>16} {'SBVS':>18} {'SBVS/SSVS':>14}")
    for r in laws:
        print(f"{r['n']:>6} {r['ssvs_us']:>8.1f} /{r['ssvs_core_us']:>6.1f} "
              f"{r['sbvs_us']:>9.1f} /{r['sbvs_core_us']:>7.1f} "
              f"{r['speedup']:>6.1f} /{r['speedup_core']:>5.1f}x")
    print(f"\n(b) control cycle at {cycle['width']}x{cycle['height']}: "
          f"{cycle['features']} features, {cycle['matches']} matches")
    print(f"    wall: extraction {cycle['extract_ms']:.1f} ms, full cycle "
          f"{cycle['cycle_ms']:.1f} ms -> ratio {cycle['ratio']:.3f}")
    print(f"    cpu:  extraction {cycle['extract_cpu_ms']:.1f} ms, full cycle "
          f"{cycle['cycle_cpu_ms']:.1f} ms -> ratio {cycle['ratio_cpu']:.3f}")
    print(f"    parts: match + vote + SSVS {cycle['rest_ms']:.2f} ms -> ratio "
          f"{cycle['ratio_parts']:.3f} (target <= 1.15)")


if __name__ == "__main__":
    main()
