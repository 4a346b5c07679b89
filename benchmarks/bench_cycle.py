"""Benchmark: the navigator's control cycle at the default camera (1014 x 172).

Prints, measured in this one run in the office world: render + SIFT + the view against two
keyframes + the command, median over ~40 cycles, with OpenCV on one thread (the per-core cost)
and on two (as ``topo-nav goto`` runs on this 2-core machine); and the mean period with the
next render overlapped in a second thread (a camera delivers frames while the last one is
processed; ``goto --camera-thread``). TARGET: >= 15 Hz.

Run: ``python benchmarks/bench_cycle.py [--repeats 40] [--json]``. Route success and SPL are
measured by ``topo-nav sweep standard`` (docs/sweep.md).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
# _timing first: it sets the BLAS and OpenCV thread counts before numpy loads
import _timing  # noqa: F401


def control_cycle(repeats: int = 40) -> dict:
    """The navigator's cycle at 1014 x 172 in the office world, three ways, in this one run.

    - ``serial``: render, then SIFT + two comparisons + the command, with OpenCV on one
      thread (the per-core cost; medians of the parts over ``repeats`` cycles);
    - ``serial_2t``: the same with OpenCV on two threads, as ``topo-nav goto`` runs on a
      2-core machine (OpenCV's default: one thread per core);
    - ``pipelined``: one OpenCV thread; the next panorama renders in a second thread while
      this one is processed (``goto --camera-thread``), mean period.
    """
    from concurrent.futures import ThreadPoolExecutor

    import cv2
    import numpy as np

    from sim.world import World
    from topo_nav.homing.features import extract_features
    from topo_nav.nav.keyframe import compare_views, route_frame
    from topo_nav.nav.map import keep_strongest
    from topo_nav.nav.navigate import NavParams, follow_command

    p = NavParams()
    threads_before = cv2.getNumThreads()
    out: dict = {}
    with World.from_spec("office") as w:
        poses = [(1.5 + 0.05 * k, 1.5, 0.0) for k in range(repeats + 1)]
        kf_a = keep_strongest(extract_features(w.render_panorama(2.0, 1.5, 0.0)), 200)
        kf_b = keep_strongest(extract_features(w.render_panorama(2.4, 1.5, 0.0)), 200)

        def process(pano):
            f = extract_features(pano, p.compare.features)
            a = compare_views(f, kf_a, p.compare)
            compare_views(f, kf_b, p.compare)
            _, lateral = route_frame(a.direction, a.rotation)
            follow_command(a.rotation, lateral, p.follow.cruise, p)

        for key, threads in (("serial", 1), ("serial_2t", 2)):
            cv2.setNumThreads(threads)
            times = {"render": [], "process": [], "total": []}
            process(w.render_panorama(*poses[0]))
            for pose in poses[1:]:
                t0 = time.perf_counter()
                pano = w.render_panorama(*pose)
                t1 = time.perf_counter()
                process(pano)
                t2 = time.perf_counter()
                for k, v in zip(times, (t1 - t0, t2 - t1, t2 - t0), strict=True):
                    times[k].append(v)
            med = {k: 1e3 * float(np.median(v)) for k, v in times.items()}
            out[key] = {k + "_ms": v for k, v in med.items()} | {"rate_hz": 1e3 / med["total"]}
            shape = pano.shape
        cv2.setNumThreads(1)
        with ThreadPoolExecutor(max_workers=1) as cam:
            nxt = cam.submit(w.render_panorama, *poses[0])
            t0 = time.perf_counter()
            for k in range(1, len(poses)):
                pano = nxt.result()
                nxt = cam.submit(w.render_panorama, *poses[k])
                process(pano)
            nxt.result()
            out["pipelined"] = {"rate_hz": (len(poses) - 1) / (time.perf_counter() - t0)}
    cv2.setNumThreads(threads_before)
    return {"panorama": f"{shape[1]}x{shape[0]}", **out}


def print_cycle(cycle: dict) -> None:
    """The three cycle figures of :func:`control_cycle`, one line each."""
    print(f"control cycle at {cycle['panorama']} (TARGET >= 15 Hz):", flush=True)
    for key, label in (("serial", "one core"), ("serial_2t", "OpenCV on 2 threads")):
        c = cycle[key]
        print(f"  {label:20s} render {c['render_ms']:4.0f} ms + SIFT, 2 comparisons, command "
              f"{c['process_ms']:4.0f} ms = {c['total_ms']:4.0f} ms -> {c['rate_hz']:5.1f} Hz "
              "(median)", flush=True)  # fmt: skip
    print(f"  {'camera thread':20s} next render overlapped with processing (2 cores) "
          f"-> {cycle['pipelined']['rate_hz']:5.1f} Hz (mean)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=40, help="cycles measured per setting")
    ap.add_argument("--threads", type=int, default=1, help="OpenCV/BLAS threads (one: per core)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args()
    cycle = control_cycle(a.repeats)
    if a.json:
        json.dump(cycle, sys.stdout, indent=1)
    else:
        print_cycle(cycle)


if __name__ == "__main__":
    main()
