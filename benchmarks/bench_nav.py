"""Benchmark: teach-and-repeat success rate and SPL over many simulated cases, and the cycle rate.

Prints, measured in this one run:

(a) For each case (teach the route(s) with the scripted driver, then ``goto`` the last route's
    end with the navigator seeing only panoramas): success (within 0.25 m and 15 deg of the
    target node's recorded pose), position and heading error, SPL, re-plans, robot time, wall
    time; then the success rate and mean SPL of the static cases and of the cases with 4 moving
    people (TARGETS, issue 4: >= 95 % static, >= 90 % with people).
(b) The navigator's control cycle at the default camera (1014 x 172): render + SIFT + the view
    against two keyframes + the command, median over ~40 cycles on one core (TARGET: >= 15 Hz).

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
    RouteCase("corridor_join", "corridor_loop", (CORRIDOR, "10.0,1.0;10.0,7.0;15.5,5.5"),
              target="E1"),
]  # fmt: skip
PEOPLE = [
    RouteCase(c.name + "_people", c.world, c.routes, c.target, c.start_offset, 4, c.seed + 100)
    for c in (STATIC[0], STATIC[1], STATIC[3], STATIC[4], STATIC[6], STATIC[7], STATIC[8],
              STATIC[9], STATIC[10], STATIC[18])
]  # fmt: skip
QUICK = [STATIC[0], STATIC[3], STATIC[6], STATIC[8], STATIC[16], PEOPLE[0]]


def _run(case: RouteCase) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        taught, res = run_case(case, tmp)
        out = res.to_json()
        out.update(name=case.name, people=case.people, nodes=sum(len(t.nodes) for t in taught),
                   closures=sum(len(t.closures) for t in taught),
                   taught_length=sum(t.length for t in taught),
                   case_wall=time.perf_counter() - t0)  # fmt: skip
        return out


def control_cycle(repeats: int = 40) -> dict:
    """Median time of one navigator cycle at 1014 x 172 in the office world (one core)."""
    import numpy as np

    from sim.world import World
    from topo_nav.features import extract_features
    from topo_nav.keyframe import compare_views
    from topo_nav.map import keep_strongest
    from topo_nav.navigate import NavParams, follow_command, route_frame

    p = NavParams()
    with World.from_spec("office") as w:
        poses = [(1.5 + 0.05 * k, 1.5, 0.0) for k in range(repeats + 1)]
        kf_a = keep_strongest(extract_features(w.render_panorama(2.0, 1.5, 0.0)), 200)
        kf_b = keep_strongest(extract_features(w.render_panorama(2.4, 1.5, 0.0)), 200)
        times = {"render": [], "sift": [], "compare2": [], "total": []}
        w.render_panorama(*poses[0])
        for pose in poses[1:]:
            t0 = time.perf_counter()
            pano = w.render_panorama(*pose)
            t1 = time.perf_counter()
            f = extract_features(pano, p.compare.features)
            t2 = time.perf_counter()
            a = compare_views(f, kf_a, p.compare)
            compare_views(f, kf_b, p.compare)
            _, lateral = route_frame(a.direction, a.rotation)
            follow_command(a.rotation, lateral, p.cruise, p)
            t3 = time.perf_counter()
            for k, v in zip(times, (t1 - t0, t2 - t1, t3 - t2, t3 - t0), strict=True):
                times[k].append(v)
        shape = pano.shape
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"panorama": f"{shape[1]}x{shape[0]}", **{k + "_ms": 1e3 * v for k, v in med.items()},
            "rate_hz": 1.0 / med["total"]}  # fmt: skip


def _summary(rows: list[dict], label: str) -> str:
    if not rows:
        return f"{label}: no cases"
    ok = [r["success"] for r in rows]
    return (f"{label}: success {sum(ok)}/{len(ok)} = {100 * sum(ok) / len(ok):.0f} %, "
            f"mean SPL {statistics.fmean(r['spl'] for r in rows):.2f}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", choices=("full", "quick", "static", "people"), default="full")
    ap.add_argument("--only", action="append", help="run only the named case(s)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1, help="OpenCV/BLAS threads per process")
    ap.add_argument("--cycle-only", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    cycle = control_cycle()
    print(f"control cycle at {cycle['panorama']}: render {cycle['render_ms']:.0f} ms + SIFT "
          f"{cycle['sift_ms']:.0f} ms + 2 comparisons and command {cycle['compare2_ms']:.1f} ms "
          f"= {cycle['total_ms']:.0f} ms -> {cycle['rate_hz']:.1f} Hz (median, one core)",
          flush=True)  # fmt: skip
    if a.cycle_only:
        return
    cases = {"full": STATIC + PEOPLE, "quick": QUICK, "static": STATIC, "people": PEOPLE}[a.set]
    if a.only:
        cases = [c for c in STATIC + PEOPLE if c.name in a.only]
    rows = []
    head = (f"{'case':22s} {'ok':>3s} {'pos[m]':>7s} {'head[deg]':>9s} {'SPL':>5s} "
            f"{'replans':>7s} {'nodes':>5s} {'robot[s]':>8s} {'wall[s]':>7s}  reason")
    print(head, flush=True)
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        for fut in as_completed([pool.submit(_run, c) for c in cases]):
            r = fut.result()
            rows.append(r)
            print(f"{r['name']:22s} {'yes' if r['success'] else 'NO':>3s} "
                  f"{r['position_error']:7.3f} {r['heading_error_deg']:9.1f} {r['spl']:5.2f} "
                  f"{r['replans']:7d} {r['nodes']:5d} {r['sim_time']:8.1f} "
                  f"{r['case_wall']:7.1f}  {r['reason']}", flush=True)  # fmt: skip
    print(_summary([r for r in rows if r["people"] == 0], "static"))
    print(_summary([r for r in rows if r["people"] > 0], "4 people"))
    if a.json:
        json.dump({"cycle": cycle, "cases": rows}, sys.stdout, default=str, indent=1)


if __name__ == "__main__":
    main()
