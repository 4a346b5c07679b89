"""Where a walking person is at time t: a pure function of the path, the speed and t."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def person_pose(
    waypoints: ArrayLike, speed: float, t: float, *, mode: str = "pingpong", offset: float = 0.0
) -> tuple[float, float, float]:
    """Pose of a person walking along a polyline at constant speed.

    Args:
        waypoints: (K, 2) polyline [m], K >= 2.
        speed: walking speed [m/s].
        t: time [s].
        mode: "loop" walks the closed polygon (last waypoint back to the first) round and round;
            "pingpong" walks to the last waypoint and back along the same path.
        offset: distance already walked at t = 0 [m].

    Returns:
        (x [m], y [m], yaw [rad]): position and walking direction.
    """
    pts = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
    if mode == "loop":
        pts = np.vstack([pts, pts[:1]])
    elif mode == "pingpong":
        pts = np.vstack([pts, pts[-2::-1]])
    else:
        raise ValueError(f"expected mode 'loop' or 'pingpong', got {mode!r}")
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    total = float(lengths.sum())
    if total <= 0.0:
        return float(pts[0, 0]), float(pts[0, 1]), 0.0
    s = math.fmod(offset + speed * t, total)
    if s < 0:
        s += total
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    k = int(np.searchsorted(cum, s, side="right") - 1)
    k = min(max(k, 0), len(lengths) - 1)
    while lengths[k] == 0.0:  # repeated waypoints: take the next real segment
        k = (k + 1) % len(lengths)
    frac = (s - cum[k]) / lengths[k] if lengths[k] > 0 else 0.0
    frac = min(max(frac, 0.0), 1.0)
    p = pts[k] + frac * seg[k]
    return float(p[0]), float(p[1]), math.atan2(seg[k, 1], seg[k, 0])
