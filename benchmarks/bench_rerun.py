"""Benchmark: the cost of a Rerun recording of a goto run, on and off, in one run.

Teaches a short route in the office world, then drives it twice with the same seed (the same
cycles): without a recording (``--rerun`` off: no recording object exists, the navigator's
hooks are None) and with one to a ``.rrd`` file. Prints the control cycle's wall time of each
run (render, SIFT, comparisons, command and everything else of ``sim.runs.goto``), the time
spent inside the recording's calls per cycle (JPEG panorama, key points, the inlier matches
computed again, arrows, scalars, true pose), and that time as a share of the cycle; and the
same in CPU time (``time.process_time`` over the run, every thread, Rerun's writer included;
``time.thread_time`` inside the calls), which the load of other jobs on a shared machine
inflates far less than wall time.
TARGET: <= 10 % of a control cycle when on; nothing when off.

Run: ``python benchmarks/bench_rerun.py [--route "1.5,1.5;4.5,1.6"] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _timing  # noqa: F401  (thread settings before numpy)


def measure(route: str) -> dict:
    from sim.recorded import goto
    from sim.runs import teach_route
    from topo_nav.viz import rerun_log

    spent = {"t": 0.0, "cpu": 0.0, "calls": 0}
    for name in ("view", "cycle", "truth"):  # time every call the run makes into the recording
        method = getattr(rerun_log.RunRecording, name)

        def timed(self, *a, _m=method, **k):
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return _m(self, *a, **k)
            finally:
                spent["t"] += time.perf_counter() - t0
                spent["cpu"] += time.thread_time() - c0
                spent["calls"] += 1
        setattr(rerun_log.RunRecording, name, timed)
    with tempfile.TemporaryDirectory() as tmp:
        m = Path(tmp) / "m.db"
        teach_route("office", route, m, label_end="end")
        runs = {}
        for key, rrd in (("off", None), ("on", Path(tmp) / "run.rrd")):
            spent.update(t=0.0, cpu=0.0, calls=0)
            cpu0 = time.process_time()
            res = goto(m, "end", rerun=rrd)
            cpu = time.process_time() - cpu0  # every thread: SIFT, render, Rerun's writer
            runs[key] = {"cycles": res.cycles, "frames": round(res.cycle_rate * res.wall_time),
                         "cycle_ms": 1e3 * res.wall_time / res.cycles,
                         "cycle_cpu_ms": 1e3 * cpu / res.cycles,
                         "logging_ms": 1e3 * spent["t"] / res.cycles,
                         "logging_cpu_ms": 1e3 * spent["cpu"] / res.cycles,
                         "logging_calls": spent["calls"],
                         "rrd_bytes": rrd.stat().st_size if rrd else 0}
    on, off = runs["on"], runs["off"]
    return {"route": route, **runs,
            "logging_share_of_cycle": on["logging_ms"] / off["cycle_ms"],
            "logging_cpu_share": on["logging_cpu_ms"] / off["cycle_cpu_ms"],
            "extra_cpu_share": on["cycle_cpu_ms"] / off["cycle_cpu_ms"] - 1.0,
            "same_cycles": on["cycles"] == off["cycles"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--route", default="1.5,1.5;4.5,1.6", help="the route taught and driven")
    ap.add_argument("--threads", type=int, default=1, help="OpenCV/BLAS threads")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args()
    r = measure(a.route)
    if a.json:
        json.dump(r, sys.stdout, indent=1)
        return
    off, on = r["off"], r["on"]
    print(f"goto along {r['route']} in office, {off['cycles']} cycles off, {on['cycles']} on "
          f"({'the same' if r['same_cycles'] else 'NOT the same'} run):")
    print(f"  recording off: {off['cycle_ms']:6.1f} ms per cycle, {off['logging_calls']} calls "
          "into a recording (none exists)")
    print(f"  recording on:  {on['cycle_ms']:6.1f} ms per cycle, of which {on['logging_ms']:5.2f} "
          f"ms in the recording = {100 * r['logging_share_of_cycle']:.1f} % of a cycle "
          f"(TARGET <= 10 %); {on['rrd_bytes'] / on['cycles'] / 1024:.0f} KiB per cycle")
    print(f"  CPU time (what the load of other jobs does not inflate): cycle "
          f"{off['cycle_cpu_ms']:.1f} ms off, {on['cycle_cpu_ms']:.1f} ms on "
          f"(+{100 * r['extra_cpu_share']:.1f} %, Rerun's writer thread included); inside the "
          f"recording's calls {on['logging_cpu_ms']:.2f} ms = "
          f"{100 * r['logging_cpu_share']:.1f} % of a cycle")


if __name__ == "__main__":
    main()
