"""Shared by the benchmark scripts: thread settings, then wall-clock timing.

Import this module FIRST in a benchmark (before numpy or cv2): it reads ``--threads N`` from the
command line (default 1) and sets the BLAS thread variables before numpy loads, then OpenCV's
thread count. One thread is the default because the figures are per-core costs and because, on
a small shared machine, BLAS threads spinning after a matrix product steal the core SIFT runs on.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def _threads_from_argv(argv: list[str]) -> int:
    for k, arg in enumerate(argv):
        if arg == "--threads" and k + 1 < len(argv):
            return int(argv[k + 1])
        if arg.startswith("--threads="):
            return int(arg.split("=", 1)[1])
    return 1


THREADS = _threads_from_argv(sys.argv)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, str(THREADS))

import cv2  # noqa: E402

cv2.setNumThreads(THREADS)
# the repository root, so the benchmarks run from a checkout without installing
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def time_it(fn: Callable[[], Any], repeats: int = 20, warmup: int = 1) -> float:
    """Median wall-clock time of ``fn()`` [s] over ``repeats`` calls, after ``warmup`` calls.

    The median, not the mean, because the machine is shared: a few calls hit by another
    process should not move the figure.
    """
    if repeats < 1:
        raise ValueError(f"expected repeats >= 1, got {repeats}")
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    times.sort()
    mid = len(times) // 2
    return times[mid] if len(times) % 2 else 0.5 * (times[mid - 1] + times[mid])
