"""Timing helper shared by the benchmark scripts (wall clock, median of repeats)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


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
