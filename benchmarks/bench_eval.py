"""Throughput of the homing evaluation (homing vectors per second) and its Table I.

Records a grid database in a simulated world (or reuses one given with ``--db``), runs
:func:`topo_nav.paper.evaluate.evaluate_homing` on it and prints where the time went: feature
extraction (once per image), matching + rotation vote (once per pair), the homing laws (once per
pair, law and outlier setting), and homing vectors per second with and without matching and
extraction counted; then Table I.

    python benchmarks/bench_eval.py                              # office, 10 x 17, 0.3 m
    python benchmarks/bench_eval.py --world two_rooms --nx 6 --ny 8 --snapshots 12
    python benchmarks/bench_eval.py --db out/db_office --outliers both --out out/eval_office
    python benchmarks/bench_eval.py --nx 5 --ny 5 --oracle --verified   # records with --depth

With ``--oracle`` / ``--verified`` the database is recorded with distance panoramas and the
methods get their ``+oracle`` / ``+verified`` variants (``docs/homing-families.md``); the
distance look-ups at the key points count as extraction, the verification as matching.
"""

from __future__ import annotations

import argparse
import os
import sys

# One BLAS thread: the matcher's distance matrix is small (~1000 x 1000), and on a shared
# 2-core machine a multi-threaded OpenBLAS made matching ~15x slower (0.8 -> 12 ms per pair).
# Set OPENBLAS_NUM_THREADS yourself to measure otherwise.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topo_nav.homing.laws import METHODS
from topo_nav.paper.database import load_database
from topo_nav.paper.evalplots import table_markdown, write_report
from topo_nav.paper.evaluate import evaluate_homing, with_variants


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", type=Path, help="an existing database folder (skips recording)")
    ap.add_argument("--world", default="office", help="world spec to record in")
    ap.add_argument("--nx", type=int, default=10)
    ap.add_argument("--ny", type=int, default=17)
    ap.add_argument("--spacing", type=float, default=0.3)
    ap.add_argument("--width", type=int, default=1014)
    ap.add_argument("--height", type=int, default=172)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--record-to", type=Path, help="where to record (default out/bench_db_WORLD)")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--outliers", default="both", choices=("on", "off", "both"))
    ap.add_argument("--snapshots", type=int, default=None, help="evenly spread snapshot count")
    ap.add_argument("--out", type=Path, help="also write the report (table1.md, figures) here")
    ap.add_argument("--oracle", action="store_true", help="add LAW+oracle (true distance ratios)")
    ap.add_argument("--verified", action="store_true", help="add METHOD+verified (true matches)")
    args = ap.parse_args(argv)

    if args.db is not None:
        db = load_database(args.db)
        print(f"database {db.path}: {len(db)} images of {db.shape}")
    else:
        from sim.camera import CameraParams
        from sim.record import record_grid

        folder = args.record_to or Path("out") / f"bench_db_{args.world.replace(':', '_')}"
        t = time.perf_counter()
        db = record_grid(
            args.world, folder, nx=args.nx, ny=args.ny, spacing=args.spacing, seed=args.seed,
            camera=CameraParams(width=args.width, height=args.height), overwrite=True,
            depth=args.oracle or args.verified,
        )  # fmt: skip
        dt = time.perf_counter() - t
        print(
            f"recorded {db.path}: {len(db)} images of {db.shape} in {dt:.1f} s "
            f"({dt / max(len(db), 1) * 1e3:.0f} ms per image incl. PNG writing); "
            f"{len(db.metadata.get('skipped', []))} cells skipped (not free)"
        )

    t = time.perf_counter()
    methods = with_variants(args.methods.split(","), oracle=args.oracle, verified=args.verified)
    res = evaluate_homing([db], methods, args.outliers, args.snapshots)
    wall = time.perf_counter() - t
    tm = res.timing
    rates = tm.rates()
    print(
        f"evaluation wall time {wall:.1f} s "
        f"(OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')})"
    )
    print(
        f"  extraction: {tm.n_images} images, {tm.extract_s:.2f} s, "
        f"{tm.extract_s / max(tm.n_images, 1) * 1e3:.1f} ms per image (incl. PNG reading)"
    )
    print(
        f"  matching + vote: {tm.n_pairs} pairs, {tm.match_s:.2f} s, "
        f"{tm.match_s / max(tm.n_pairs, 1) * 1e3:.2f} ms per pair"
    )
    print(
        f"  laws: {tm.n_vectors} vectors, {tm.homing_s:.2f} s, "
        f"{tm.homing_s / max(tm.n_vectors, 1) * 1e6:.1f} us per vector"
    )
    print(f"  metrics (AE, AAE, RR walks): {tm.metrics_s:.2f} s")
    print(
        "  homing vectors/s: "
        f"{rates['vectors_per_s_laws']:.0f} laws alone, "
        f"{rates['vectors_per_s_with_matching']:.0f} with matching, "
        f"{rates['vectors_per_s_with_extraction']:.0f} with extraction"
    )
    print()
    print(table_markdown(res))
    if args.out is not None:
        files = write_report(res, args.out)
        print(f"report: {len(files)} files in {args.out}")


if __name__ == "__main__":
    main()
