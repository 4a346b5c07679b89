"""Study: what a kidnapping does to the view of the node followed, against what weak views do
without one (docs/teach.md, "The kidnap's signature, measured before moving jump_angle").

Drives a sweep's runs again with a trajectory (one CSV row per control cycle): the runs named
by ``--runs`` (default every kidnap, people, camera-effects and low-sun run) of each suite or
cases file given as ``SUITE:SWEEP_DIR``, on the maps that ``topo-nav sweep SUITE --out
SWEEP_DIR`` taught (``SWEEP_DIR/maps``; the runs' own seeds and conditions, as the sweep ran
them). Then, for every two consecutive following cycles on one node: the later view's inliers
over the mean of that node's last five usable views (its *level*), and its compass change less
the turn commanded in between [deg]. Printed: those figures at the first view after each
kidnapping (the ground-truth pose jumps more than 0.5 m between rows), and, over the views
without one that fell under 0.5 and under 0.7 of their level, the turn's percentiles and how
many turned more than 20-40 deg.

Run: ``python benchmarks/study_kidnap.py --out out/kid holdout:out/hold generalize:out/gen
benchmarks/fresh.toml:out/fresh`` (78 runs, about 30 min on 2 processes here).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _timing  # noqa: F401  (thread settings before numpy)

RUNS = ("kidnap", "people", "camera", "low_sun")
#: A ground-truth step longer than this between two rows is the kidnapping [m].
JUMP = 0.5
#: The control period [s].
DT = 0.2


def _jobs(spec: str, names: set[str], out: Path) -> list[tuple]:
    from sim.sweep import suites
    from sim.sweep.cases import load_cases

    suite, folder = spec.rsplit(":", 1)
    cases = load_cases(suite) if suite.endswith(".toml") else getattr(suites, suite)()
    maps = {json.loads(j.read_text())["case_id"]: j.with_suffix(".db")
            for j in (Path(folder) / "maps").glob("*.json")}  # fmt: skip
    return [(out / f"{Path(suite).stem}__{c.id}__{r.name}.csv", c, r, maps[c.id])
            for c in cases if c.id in maps for r in c.runs if r.name in names]  # fmt: skip


def _drive(job: tuple) -> str:
    from sim.runs import GotoOptions, goto
    from sim.sweep.tasks import goal_and_start

    path, case, run, db = job
    if path.exists():
        return str(path)
    goal, start = goal_and_start(db, case, run)
    goto(db, goal, case.world, GotoOptions(start=start, people=run.people, seed=run.seed,
                                           conditions=run.conditions(), trajectory=path))
    return str(path)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def signatures(path: Path) -> tuple[list[tuple], list[tuple]]:
    """``(after kidnappings, others)``: ``(inliers / level, turn [deg])`` of each view that
    follows a view of the same node while following."""
    rows = list(csv.DictReader(path.open()))
    jumps = {i for i in range(1, len(rows)) if math.hypot(
        _number(rows[i]["x"]) - _number(rows[i - 1]["x"]),
        _number(rows[i]["y"]) - _number(rows[i - 1]["y"])) > JUMP}  # fmt: skip
    kid, other, seen = [], [], []
    for i in range(1, len(rows)):
        a, b = rows[i - 1], rows[i]
        if not (a["target_node"] and a["target_node"] == b["target_node"]
                and a["phase"] in ("follow", "converge")
                and b["phase"] in ("follow", "converge", "lost")):  # fmt: skip
            seen = []
            continue
        ca, cb, ia, ib = (_number(a["compass"]), _number(b["compass"]), _number(a["inliers"]),
                          _number(b["inliers"]))  # fmt: skip
        if ia >= 12 and not math.isnan(ca):
            seen = [*seen, ia][-5:]
        if len(seen) < 2 or math.isnan(ca) or math.isnan(cb) or ib < 1:
            continue
        level = sum(seen[:-1]) / len(seen[:-1])
        turn = abs(math.remainder(cb - ca - _number(a["omega"]) * DT, math.tau))
        (kid if i - 1 in jumps else other).append((ib / level, math.degrees(turn)))
    return kid, other


def main() -> None:
    import numpy as np

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweeps", nargs="+", help="SUITE:SWEEP_DIR (a suite or cases file, and "
                                              "the --out of the sweep that taught its maps)")
    ap.add_argument("--out", required=True, type=Path, help="folder for the trajectories")
    ap.add_argument("--runs", default=",".join(RUNS), help="run names to drive again")
    ap.add_argument("--processes", type=int, default=2)
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    jobs = [j for s in a.sweeps for j in _jobs(s, set(a.runs.split(",")), a.out)]
    with Pool(a.processes) as pool:
        paths = sorted(pool.map(_drive, jobs, chunksize=1))
    kid, other = [], []
    for p in paths:
        k, o = signatures(Path(p))
        kid += [(*x, Path(p).stem) for x in k]
        other += o
    print(f"{len(paths)} runs; first views after a kidnapping (inliers / level, turn [deg]):")
    for ratio, turn, name in kid:
        print(f"  {ratio:5.2f} {turn:6.1f}  {name}")
    o = np.array(other)
    for below in (0.5, 0.7):
        sel = o[o[:, 0] < below]
        if not len(sel):
            continue
        p50, p90, p99, top = np.percentile(sel[:, 1], [50, 90, 99, 100])
        over = ", ".join(f"> {t}: {int((sel[:, 1] > t).sum())}" for t in (20, 25, 30, 35, 40))
        print(f"without: {len(sel)} of {len(o)} views under {below} of their level; turn "
              f"p50 {p50:.1f} p90 {p90:.1f} p99 {p99:.1f} max {top:.1f} deg; {over}")


if __name__ == "__main__":
    main()
