"""Benchmark: teach-and-repeat success rate and SPL over many simulated cases, and the cycle rate.

Prints, measured in this one run:

(a) For each case (teach the route(s) with the scripted driver, then ``goto`` the last route's
    end with the navigator seeing only panoramas): success (within 0.25 m and 15 deg of the
    target node's recorded pose), position and heading error, SPL, re-plans, robot time, wall
    time; then the success rate and mean SPL of the static cases and of the cases with 4 moving
    people (TARGETS, issue 4: >= 95 % static, >= 90 % with people).
(b) The navigator's control cycle at the default camera (1014 x 172): render + SIFT + the view
    against two keyframes + the command, median over ~40 cycles, with OpenCV on one thread
    and on two (as ``topo-nav goto`` runs here); and the mean period with the next render
    overlapped in a second thread (a camera delivers frames while the last one is processed)
    (TARGET: >= 15 Hz).

(c) With ``--views [WORLD]``: the view study behind docs/teach.md (inliers and error by distance
    to a keyframe; how often each law's cross-route component has the right sign).

Run: ``python benchmarks/bench_nav.py [--set full|quick] [--jobs 2] [--only NAME] [--cycle-only]``
(``--jobs`` runs cases in parallel processes; each is single-threaded). The full set is 20
static + 10 with people; it takes ~25 min with two jobs on the 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
# _timing first: it sets the BLAS and OpenCV thread counts before numpy loads
import _timing  # noqa: F401

# isort: split
from sim.runs import RouteCase, run_case

OFFICE = "1.5,1.5;4.5,1.6;8.0,1.4;8.5,4.2"
CORRIDOR = "1.0,1.0;10.0,1.0"
CORRIDOR_TURN = "10.0,1.0;19.0,1.0;19.0,5.0"
TWO_ROOMS = "1.5,2.5;6.0,2.6;9.5,2.5"

STATIC = [
    RouteCase("office", "office", (OFFICE,)),
    RouteCase("office_desks", "office", ("1.6,5.0;4.4,4.3;5.6,5.6;8.3,6.5",)),
    RouteCase("office_back", "office", ("8.5,4.2;8.0,1.4;4.5,1.6",)),
    RouteCase("corridor", "corridor_loop", (CORRIDOR,)),
    RouteCase("corridor_turn", "corridor_loop", (CORRIDOR_TURN,)),
    RouteCase("corridor_north", "corridor_loop", ("1.0,7.0;1.0,13.0;10.0,13.0",)),
    RouteCase("two_rooms", "two_rooms", (TWO_ROOMS,)),
    RouteCase("two_rooms_corner", "two_rooms", ("4.8,4.0;6.0,2.6;11.0,0.9",)),
    *(RouteCase(f"random{s}", f"random:{s}", ("random:3",), seed=s) for s in range(1, 9)),
    RouteCase("office_offset", "office", (OFFICE,), start_offset=(0.5, math.pi / 2)),
    RouteCase("two_rooms_offset", "two_rooms", (TWO_ROOMS,), start_offset=(0.4, -math.pi / 2)),
    RouteCase("office_join", "office", ("1.5,1.5;4.5,1.6;8.0,1.4", "4.5,0.8;4.4,4.3;5.6,5.6"),
              target="E1"),
    RouteCase("corridor_join", "corridor_loop", (CORRIDOR, "10.0,1.0;10.25,6.5"),
              target="E1"),
]  # fmt: skip
PEOPLE = [
    RouteCase(c.name + "_people", c.world, c.routes, c.target, c.start_offset, 4, c.seed + 100)
    for c in (STATIC[0], STATIC[1], STATIC[3], STATIC[4], STATIC[6], STATIC[7], STATIC[8],
              STATIC[9], STATIC[10], STATIC[18])
]  # fmt: skip
QUICK = [STATIC[0], STATIC[3], STATIC[6], STATIC[8], STATIC[16], PEOPLE[0]]


def _run(case: RouteCase, pipelined: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        try:
            taught, res = run_case(case, tmp, pipelined=pipelined)
        except Exception as exc:  # a crash is a failed case, reported, not the end of the run
            return {"name": case.name, "people": case.people, "success": False, "spl": 0.0,
                    "position_error": math.nan, "heading_error_deg": math.nan, "replans": 0,
                    "nodes": 0, "sim_time": 0.0, "case_wall": time.perf_counter() - t0,
                    "reason": f"crashed: {type(exc).__name__}: {exc}"}  # fmt: skip
        out = res.to_json()
        out.update(name=case.name, people=case.people, nodes=sum(len(t.nodes) for t in taught),
                   closures=sum(len(t.closures) for t in taught),
                   taught_length=sum(t.length for t in taught),
                   case_wall=time.perf_counter() - t0)  # fmt: skip
        return out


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


def _random_keyframes(w, rng, n: int, behind: float) -> list[tuple[float, float, float]]:
    """``n`` random keyframe poses with free space from ``behind`` m behind to 0.5 m ahead
    and 0.25 m to either side."""
    fx, fy = w.spec.floor.size
    kfs: list[tuple[float, float, float]] = []
    while len(kfs) < n:
        x, y, th = rng.uniform(0.5, fx - 0.5), rng.uniform(0.5, fy - 0.5), rng.uniform(-3, 3)
        if all(w.is_free(x + d * math.cos(th) - o * math.sin(th),
                         y + d * math.sin(th) + o * math.cos(th))
               for d in (-behind, 0.5) for o in (-0.25, 0.25)):  # fmt: skip
            kfs.append((x, y, th))
    return kfs


def view_study(world_name: str = "office", n_keyframes: int = 8, seed: int = 2) -> None:
    """The view figures of docs/teach.md: along the axis of random keyframes, inliers and error
    by distance; 0.2 m off the route, how often each law's cross-route sign is right."""
    import numpy as np

    from sim.world import World
    from topo_nav.homing.features import FeatureParams, extract_features, match_features
    from topo_nav.homing.laws import check_matches, homing_vector_of
    from topo_nav.homing.outliers import reject_outliers
    from topo_nav.nav.keyframe import compare_views, route_frame
    from topo_nav.nav.map import keep_strongest

    fp = FeatureParams()
    rng = np.random.default_rng(seed)
    laws = ("ssvs_norm", "ssvs", "hsvs", "bovs", "alv")
    ahead = np.round(np.arange(-0.8, 0.45, 0.1), 2)
    by_d: dict[float, list] = {float(d): [] for d in ahead}
    right: dict[str, list] = {m: [] for m in laws}
    with World.from_spec(world_name) as w:
        kfs = _random_keyframes(w, rng, n_keyframes, behind=0.9)
        for kx, ky, kth in kfs:
            kf = keep_strongest(extract_features(w.render_panorama(kx, ky, kth), fp), 200)
            for off in (-0.2, 0.0, 0.2):
                for d in ahead:  # d > 0: the keyframe is d ahead of the robot
                    px = kx - d * math.cos(kth) - off * math.sin(kth)
                    py = ky - d * math.sin(kth) + off * math.cos(kth)
                    cur = extract_features(
                        w.render_panorama(px, py, kth + rng.normal(0, 0.15)), fp
                    )
                    if off == 0.0:
                        c = compare_views(cur, kf)
                        by_d[float(d)].append((c.inliers, c.error))
                    elif d in (0.0, 0.1, 0.2):
                        i, j = match_features(cur, kf, fp)
                        ok, rot = reject_outliers(cur.bearings[i], kf.bearings[j], threshold=1.0)
                        i, j = i[ok], j[ok]
                        if len(i) < 12:
                            continue
                        m = check_matches(cur.bearings[i], cur.scales[i], kf.bearings[j],
                                          kf.scales[j])  # fmt: skip
                        for law in laws:
                            _, lateral = route_frame(homing_vector_of(law, m, rot), rot)
                            right[law].append(lateral * off < 0)  # left of it: go right
    print(f"{world_name}: {n_keyframes} keyframes; keyframe ahead by d [m]: median (least) "
          "inliers, median error")  # fmt: skip
    for d, rows in by_d.items():
        inl = [r[0] for r in rows]
        err = [r[1] for r in rows]
        print(f"  d={d:+.1f}  inliers {np.median(inl):5.0f} ({min(inl):3d})  "
              f"error {np.median(err):.3f}")  # fmt: skip
    print("  cross-route sign right 0.2 m off the route, 0-0.2 m before the keyframe:")
    for law, ok in right.items():
        print(f"    {law:10s} {100 * np.mean(ok):3.0f} % of {len(ok)}")


def steer_study(world_name: str = "office", n_keyframes: int = 10, seed: int = 7) -> None:
    """The steering table of docs/teach.md: around random keyframes (0-0.4 m ahead or behind,
    0-0.25 m to the side, heading +-0.3 rad), the angular error of the direction toward the
    keyframe and how often its along- and cross-route signs are right, for the bearing-parallax
    estimate and for HSVS; and the compass error of the rotation vote and of the joint parallax
    fit."""
    import numpy as np

    from sim.world import World
    from topo_nav.homing.features import FeatureParams, extract_features
    from topo_nav.nav.keyframe import CompareParams, compare_views
    from topo_nav.nav.map import keep_strongest

    rng = np.random.default_rng(seed)
    fp = FeatureParams()
    laws = ("bearings", "hsvs")
    out: dict[str, list] = {m: [] for m in laws}
    compass_err: dict[str, list] = {"vote": [], "parallax": []}
    with World.from_spec(world_name) as w:
        kfs = _random_keyframes(w, rng, n_keyframes, behind=0.5)
        for kx, ky, kth in kfs:
            kf = keep_strongest(extract_features(w.render_panorama(kx, ky, kth), fp), 200)
            for _ in range(8):
                d, off = rng.uniform(-0.4, 0.4), rng.uniform(-0.25, 0.25)  # d > 0: kf ahead
                px = kx - d * math.cos(kth) - off * math.sin(kth)
                py = ky - d * math.sin(kth) + off * math.cos(kth)
                head = rng.normal(0, 0.3)
                cur = extract_features(w.render_panorama(px, py, kth + head), fp)
                for compass in compass_err:
                    c = compare_views(cur, kf, CompareParams(compass=compass))
                    if c.usable:
                        compass_err[compass].append(abs(math.remainder(c.rotation - head,
                                                                       2 * math.pi)))
                for law in laws:
                    c = compare_views(cur, kf, CompareParams(steer_method=law))
                    if not c.usable:
                        continue
                    along, lat = c.route_direction
                    err = abs(math.remainder(math.atan2(lat, along) - math.atan2(-off, d),
                                             2 * math.pi))  # fmt: skip
                    out[law].append((err, (along > 0) == (d > 0), (lat > 0) == (off < 0),
                                     abs(d), abs(off)))  # fmt: skip
    print(f"{world_name}: direction toward the keyframe, {n_keyframes} keyframes x 8 views")
    for law, rows in out.items():
        r = np.array(rows)
        print(f"  {law:9s} angle error median {np.degrees(np.median(r[:, 0])):3.0f} deg, p90 "
              f"{np.degrees(np.percentile(r[:, 0], 90)):3.0f} deg; along sign right "
              f"{100 * r[r[:, 3] > 0.1, 1].mean():3.0f} % (|along| > 0.1 m), across "
              f"{100 * r[r[:, 4] > 0.1, 2].mean():3.0f} % (|across| > 0.1 m); {len(r)} views")
    for compass, err in compass_err.items():
        print(f"  compass by {compass:8s}: error median {np.degrees(np.median(err)):.2f} deg, "
              f"p90 {np.degrees(np.percentile(err, 90)):.2f} deg")


def _summary(rows: list[dict], label: str) -> str:
    if not rows:
        return f"{label}: no cases"
    ok = [r["success"] for r in rows]
    return (f"{label}: success {sum(ok)}/{len(ok)} = {100 * sum(ok) / len(ok):.0f} %, "
            f"mean SPL {statistics.fmean(r['spl'] for r in rows):.2f}")  # fmt: skip


def _row(r: dict) -> str:
    return (f"{r['name']:22s} {'yes' if r['success'] else 'NO':>3s} "
            f"{r['position_error']:7.3f} {r['heading_error_deg']:9.1f} {r['spl']:5.2f} "
            f"{r['replans']:7d} {r['nodes']:5d} {r['sim_time']:8.1f} "
            f"{r['case_wall']:7.1f}  {r['reason']}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", choices=("full", "quick", "static", "people"), default="full")
    ap.add_argument("--only", action="append", help="run only the named case(s)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1, help="OpenCV/BLAS threads per process")
    ap.add_argument("--cycle-only", action="store_true")
    ap.add_argument("--views", nargs="?", const="office", metavar="WORLD",
                    help="the view study of docs/teach.md in WORLD (default office), then stop")
    ap.add_argument("--pipelined", action="store_true",
                    help="goto runs with the camera thread (frames one control period old)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.views:
        view_study(a.views)
        steer_study(a.views)
        return
    cycle = control_cycle()
    print_cycle(cycle)
    if a.cycle_only:
        return
    cases = {"full": STATIC + PEOPLE, "quick": QUICK, "static": STATIC, "people": PEOPLE}[a.set]
    if a.only:
        cases = [c for c in STATIC + PEOPLE if c.name in a.only]
    rows = []
    print(f"goto runs {'with' if a.pipelined else 'without'} the camera thread", flush=True)
    print(f"{'case':22s} {'ok':>3s} {'pos[m]':>7s} {'head[deg]':>9s} {'SPL':>5s} "
          f"{'replans':>7s} {'nodes':>5s} {'robot[s]':>8s} {'wall[s]':>7s}  reason", flush=True)
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        for fut in as_completed([pool.submit(_run, c, a.pipelined) for c in cases]):
            rows.append(fut.result())
            print(_row(rows[-1]), flush=True)
    print(_summary([r for r in rows if r["people"] == 0], "static"))
    print(_summary([r for r in rows if r["people"] > 0], "4 people"))
    if a.json:
        json.dump({"cycle": cycle, "cases": rows}, sys.stdout, default=str, indent=1)


if __name__ == "__main__":
    main()
