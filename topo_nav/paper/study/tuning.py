"""Gain tuning of the simulation study: every law's gain set so that it takes about N iterations.

:func:`tune_gain` is a bracket-and-bisect search on the gain of any ``gain -> run`` simulator;
:func:`initial_gain` gives it a safe start from the first homing vector.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from topo_nav.homing.laws import homing_vector
from topo_nav.paper.pointworld import HomingRun, PointWorld, observe

__all__ = ["initial_gain", "tune_gain"]


def tune_gain(
    simulate: Callable[[float], HomingRun],
    target_iters: int,
    gain0: float,
    *,
    max_evals: int = 40,
    rel_tol: float = 0.02,
) -> HomingRun:
    """Find the gain for which ``simulate(gain)`` converges in about ``target_iters`` iterations.

    A run is *slow* when it does not converge or takes more than ``target_iters`` iterations,
    *fast* otherwise. From ``gain0`` the gain is scaled (by the iteration ratio, at most x4, or
    x2 for a run that did not converge) until a slow and a fast gain bracket the target, then
    bisected geometrically. Stops when a converged run is within ``rel_tol * target_iters``
    (at least 1) iterations of the target.

    Returns:
        The converged run closest to the target (its ``gain`` is the tuned gain); if none
        converged, the last run.
    """
    slow: float | None = None
    fast: float | None = None
    best: HomingRun | None = None
    run: HomingRun | None = None
    gain = gain0
    tol_iters = max(1, round(rel_tol * target_iters))
    for _ in range(max_evals):
        run = simulate(gain)
        if run.converged and (
            best is None or abs(run.iterations - target_iters) < abs(best.iterations - target_iters)
        ):
            best = run
        if run.converged and abs(run.iterations - target_iters) <= tol_iters:
            break
        if run.converged and run.iterations < target_iters:
            if fast is None or gain < fast:
                fast = gain
        elif (fast is None or gain < fast) and (slow is None or gain > slow):
            slow = gain  # a slow run above a fast gain is instability: not a bracket end
        if slow is not None and fast is not None:
            gain = math.sqrt(slow * fast)
        elif fast is None:
            gain = slow * (min(4.0, run.iterations / target_iters) if run.converged else 2.0)
        else:
            gain = fast * max(0.25, run.iterations / target_iters)
    assert run is not None
    return best if best is not None else run


def initial_gain(
    world: PointWorld, start: tuple, home: tuple, method: str, distances: str, dt: float
) -> float:
    """Gain whose first step covers 1/ (2 * 40) of the start-home distance: a safe start."""
    ref, obs = observe(world, home), observe(world, start)
    kw = {}
    if distances == "true":
        kw = {"distances": obs.distances, "ref_distances": ref.distances}
    u = homing_vector(
        method, obs.bearings, obs.scales, ref.bearings, ref.scales, start[2] - home[2], **kw
    )
    dist = math.hypot(start[0] - home[0], start[1] - home[1])
    return dist / 80.0 / (dt * max(float(np.hypot(*u)), 1e-300))
