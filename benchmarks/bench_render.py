"""Benchmark: panorama render time, and the views-versus-resolution trade-off behind the defaults.

Prints, measured in this one run (the machine is shared: compare within a run):

(a) For the default camera (1014 x 172), the number and size of the pin-hole views, and the
    median / p90 render time over ~30 renders at a few poses of a bundled world (TARGET: median
    <= 50 ms on one core), split into the TinyRenderer views and the one cv2.remap.
(b) With ``--sweep``: for several (n_views, view_scale) the median time, the pixels rendered,
    the PSNR against a reference panorama rendered with many large views (supersampled, so
    "how close to the ideal cylinder image"), and the number of SIFT key points (what the
    navigator lives on).

Run: ``python benchmarks/bench_render.py [--world office] [--repeats 30] [--sweep] [--json]``.
TinyRenderer is single-threaded; OpenCV is held to one thread and the process is pinned to one
CPU (when the OS allows), so the figures are per-core costs.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

cv2.setNumThreads(1)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.camera import CameraParams  # noqa: E402
from sim.world import World  # noqa: E402

SWEEP = [
    (4, 0.9), (6, 0.9), (8, 0.6), (8, 0.75), (8, 0.9), (8, 1.0),
    (12, 0.6), (12, 0.75), (12, 0.8), (12, 0.9), (16, 0.8), (16, 0.9),
]  # fmt: skip
REFERENCE = CameraParams(n_views=16, view_scale=2.0)


def _poses(world: World, n: int, seed: int = 0) -> list[tuple[float, float, float]]:
    """The start pose, the named places and random reachable positions, random headings."""
    rng = np.random.default_rng(seed)
    xy = [world.spec.start[:2], *world.spec.places.values()]
    xy = [p for p in xy if world.is_reachable(*p)]
    if len(xy) < n:
        xy += [tuple(p) for p in world.free_positions(n - len(xy), rng)]
    return [(float(x), float(y), float(rng.uniform(-math.pi, math.pi))) for x, y in xy[:n]]


def _time_renders(world: World, camera: CameraParams, poses) -> dict:
    renderer = world.panorama_camera(camera)
    renderer.render(world.client, *poses[0], world.spec.light)  # warm-up (texture upload)
    total, views = [], []
    for pose in poses:
        t0 = time.perf_counter()
        renderer.render_views(world.client, *pose, world.spec.light)
        t1 = time.perf_counter()
        renderer.render(world.client, *pose, world.spec.light)
        t2 = time.perf_counter()
        views.append(t1 - t0)
        total.append(t2 - t1)
    lay = renderer.layout
    return {
        "n_views": lay.n_views,
        "view_size": [lay.width, lay.height],
        "pixels": lay.n_views * lay.width * lay.height,
        "median_ms": 1e3 * float(np.median(total)),
        "p90_ms": 1e3 * float(np.percentile(total, 90)),
        "views_median_ms": 1e3 * float(np.median(views)),
        "remap_median_ms": 1e3 * max(0.0, float(np.median(total) - np.median(views))),
        "renders": len(total),
    }


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 99.0 if mse == 0 else 10 * math.log10(255.0**2 / mse)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="office", help="world spec (default: office)")
    ap.add_argument("--repeats", type=int, default=30, help="renders timed (default 30)")
    ap.add_argument("--sweep", action="store_true", help="also sweep n_views x view_scale")
    ap.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

    out: dict = {"world": args.world}
    with World.from_spec(args.world) as world:
        n_poses = 6
        poses = _poses(world, n_poses)
        reps = max(1, math.ceil(args.repeats / n_poses))
        timed = [(x, y, th + 2 * math.pi * k / reps) for x, y, th in poses for k in range(reps)][
            : args.repeats
        ]
        out["default"] = {
            "camera": CameraParams().__dict__,
            **_time_renders(world, CameraParams(), timed),
        }

        if args.sweep:
            sift = cv2.SIFT_create()
            refs = [world.render_panorama(*pose, camera=REFERENCE) for pose in poses]
            rows = []
            for n_views, scale in SWEEP:
                cam = CameraParams(n_views=n_views, view_scale=scale)
                stats = _time_renders(world, cam, timed[: max(12, len(timed) // 2)])
                panos = [world.render_panorama(*pose, camera=cam) for pose in poses]
                stats["psnr_db"] = float(
                    np.median([_psnr(a, r) for a, r in zip(panos, refs, strict=True)])
                )
                stats["sift_keypoints"] = int(
                    np.median(
                        [len(sift.detect(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY))) for a in panos]
                    )
                )
                stats["view_scale"] = scale
                rows.append(stats)
            ref_kp = int(
                np.median([len(sift.detect(cv2.cvtColor(r, cv2.COLOR_RGB2GRAY))) for r in refs])
            )
            out["sweep"] = rows
            out["reference"] = {"n_views": REFERENCE.n_views, "view_scale": REFERENCE.view_scale,
                                "sift_keypoints": ref_kp}  # fmt: skip

    if args.json:
        print(json.dumps(out, indent=2))
        return
    d = out["default"]
    print(f"world {out['world']}: panorama 1014 x 172, {d['n_views']} pin-hole views of "
          f"{d['view_size'][0]} x {d['view_size'][1]} px ({d['pixels']} px rendered), "
          f"view_scale {CameraParams().view_scale}")  # fmt: skip
    print(f"  render: median {d['median_ms']:.1f} ms, p90 {d['p90_ms']:.1f} ms over {d['renders']} "
          f"renders (views {d['views_median_ms']:.1f} ms + remap {d['remap_median_ms']:.1f} ms); "
          f"target median <= 50 ms")  # fmt: skip
    if "sweep" in out:
        ref = out["reference"]
        print(f"  sweep (reference: {ref['n_views']} views at view_scale {ref['view_scale']}, "
              f"{ref['sift_keypoints']} SIFT key points):")  # fmt: skip
        print("    views  scale  view px    pixels  median ms  p90 ms  PSNR dB  SIFT kp")
        for r in out["sweep"]:
            size = f"{r['view_size'][0]}x{r['view_size'][1]}"
            print(f"    {r['n_views']:5d}  {r['view_scale']:5.2f}  {size:8s}  {r['pixels']:8d}"
                  f"  {r['median_ms']:9.1f}  {r['p90_ms']:6.1f}  {r['psnr_db']:7.1f}"
                  f"  {r['sift_keypoints']:7d}")  # fmt: skip


if __name__ == "__main__":
    main()
