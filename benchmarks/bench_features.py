"""Benchmark: SIFT extraction on a 1014x172 panorama, matching two feature sets, unwrapping.

Prints medians over ``--repeats`` (default 20) calls, measured in this one run (the machine is
shared: compare figures within a run). Matching is measured for the library's BLAS matcher and
for ``cv2.BFMatcher`` (knnMatch k=2 plus the reverse match for the mutual check), the
alternative the library did not keep.

By default everything runs on one core (BLAS and OpenCV threads set to 1, as in
``bench_homing.py``): the figures are per-core costs, and on the shared 2-core machine a
2-thread OpenBLAS product occasionally stalls (2 ms -> 15 ms) while another process holds a core.

Run: ``python benchmarks/bench_features.py [--repeats N] [--threads N]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
# _timing first: it sets the BLAS and OpenCV thread counts before numpy loads
from _timing import THREADS, time_it

# isort: split
import cv2
import numpy as np

from topo_nav.homing.features import FeatureParams, extract_features, match_features
from topo_nav.homing.panorama import RingModel, make_unwrap_tables, ring_from_panorama, unwrap
from topo_nav.homing.synthetic import synthetic_panorama


def bf_match(cur: np.ndarray, ref: np.ndarray, ratio: float = 0.8) -> tuple[np.ndarray, ...]:
    """The same ratio + mutual matching with cv2.BFMatcher, for comparison."""
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    a = cur.astype(np.float32)
    b = ref.astype(np.float32)
    knn = matcher.knnMatch(a, b, k=2)
    back = {m.queryIdx: m.trainIdx for m in matcher.match(b, a)}
    pairs = [
        (m[0].queryIdx, m[0].trainIdx)
        for m in knn
        if len(m) == 2
        and m[0].distance < ratio * m[1].distance
        and back.get(m[0].trainIdx) == m[0].queryIdx
    ]
    arr = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--threads", type=int, default=1, help="BLAS and OpenCV threads")
    args = parser.parse_args()
    reps = args.repeats
    width, height = 1014, 172
    params = FeatureParams()
    pano = synthetic_panorama(width, height, seed=0)
    other = synthetic_panorama(width, height, seed=1)
    # the "current" view: the panorama turned by 37 columns plus sensor noise
    rng = np.random.default_rng(2)
    noisy = np.clip(np.roll(pano, 37, axis=1) + rng.normal(0, 3.0, pano.shape), 0, 255)
    current = noisy.astype(np.uint8)

    f_ref = extract_features(pano, params)
    f_cur = extract_features(current, params)
    f_other = extract_features(other, params)
    i, _ = match_features(f_cur, f_ref, params)
    i_bf, _ = bf_match(f_cur.descriptors, f_ref.descriptors)

    # interleave extraction and matching so drift on a shared machine hits both alike
    t_ext, t_match, t_bf = [], [], []
    for _ in range(3):
        t_ext.append(time_it(lambda: extract_features(current, params), reps // 3 + 1))
        t_match.append(time_it(lambda: match_features(f_cur, f_ref, params), 3 * reps))
        t_bf.append(time_it(lambda: bf_match(f_cur.descriptors, f_ref.descriptors), reps // 3 + 1))
    te, tm, tb = (float(np.median(t)) for t in (t_ext, t_match, t_bf))

    model = RingModel(320.0, 240.0, 40.0, 161.0)  # 640x480 camera, outer circle ~ 1014 px
    tables = make_unwrap_tables(model, width, height, (480, 640))
    ring = ring_from_panorama(pano, model, (480, 640))
    tu = time_it(lambda: unwrap(ring, tables), 5 * reps)

    print(
        f"panorama {width}x{height} (synthetic_panorama seed 0), FeatureParams() defaults, "
        f"{THREADS} thread(s), medians of {reps}+ calls"
    )
    print(f"features: reference {len(f_ref)}, current {len(f_cur)}, unrelated {len(f_other)}")
    print(f"extraction (SIFT, circular pad {params.pad_columns})  median {1e3 * te:8.2f} ms")
    print(
        f"matching {len(f_cur)}x{len(f_ref)} (BLAS, ratio+mutual)  median {1e3 * tm:8.2f} ms"
        f"  = {100 * tm / te:.1f} % of extraction, {len(i)} matches"
    )
    print(
        f"matching {len(f_cur)}x{len(f_ref)} (cv2.BFMatcher)       median {1e3 * tb:8.2f} ms"
        f"  = {100 * tb / te:.1f} % of extraction, {len(i_bf)} matches"
    )
    print(f"unwrap 640x480 ring -> {width}x{height} (cv2.remap)  median {1e3 * tu:8.2f} ms")


if __name__ == "__main__":
    main()
