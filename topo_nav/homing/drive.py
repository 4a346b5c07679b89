"""From a homing vector to a differential-drive command (homing-math: "From a homing vector").

Pure functions: a homing law gives ``u`` in the robot frame (x forward, y left); a differential
drive can only go forward along x and turn. With ``alpha = atan2(u_y, u_x)``:

    omega = clip(k_omega * alpha, +-omega_max)
    v     = clip(k_v * |u| * cos(alpha), 0, v_max)      and v = 0 while |alpha| > turn_in_place

so the robot turns on the spot toward home when home is well off its nose, and never backs up
(its camera sees all around, so turning is as good as reversing and keeps contacts ahead).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_nav.errors import InputError


@dataclass(frozen=True)
class DriveParams:
    """Gains and limits of the homing-vector-to-wheels mapping.

    Attributes:
        k_v: forward speed per unit of homing-vector length [m/s per unit].
        k_omega: turn rate per radian of heading error [1/s].
        v_max: top forward speed [m/s].
        omega_max: top turn rate [rad/s].
        turn_in_place: above this heading error the robot only turns [rad].
    """

    k_v: float = 1.0
    k_omega: float = 1.5
    v_max: float = 0.4
    omega_max: float = 1.5
    turn_in_place: float = np.deg2rad(60.0)

    def __post_init__(self) -> None:
        for name in ("k_v", "k_omega", "v_max", "omega_max", "turn_in_place"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"expected DriveParams.{name} > 0, got {value}")


def drive_command(u, params: DriveParams = DriveParams()) -> tuple[float, float]:
    """Forward speed and turn rate that follow the homing vector ``u``.

    Args:
        u: (2,) homing vector in the robot frame.
        params: gains and limits.

    Returns:
        ``(v [m/s], omega [rad/s])``; ``(0, 0)`` for a zero vector.

    Raises:
        InputError: ``u`` is not a finite 2-vector.
    """
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (2,) or not np.all(np.isfinite(u)):
        raise InputError(f"expected a finite homing vector of shape (2,), got {u.shape} {u}")
    norm = float(np.hypot(u[0], u[1]))
    if norm == 0.0:
        return 0.0, 0.0
    alpha = float(np.arctan2(u[1], u[0]))
    omega = float(np.clip(params.k_omega * alpha, -params.omega_max, params.omega_max))
    if abs(alpha) > params.turn_in_place:
        return 0.0, omega
    v = float(np.clip(params.k_v * norm * np.cos(alpha), 0.0, params.v_max))
    return v, omega


def wheel_speeds(v: float, omega: float, wheel_radius: float, track: float) -> tuple[float, float]:
    """Left and right wheel angular speeds [rad/s] of a differential drive.

    Args:
        v: forward speed [m/s]. omega: turn rate, counter-clockwise [rad/s].
        wheel_radius: [m]. track: distance between the wheels [m].
    """
    half = 0.5 * track * omega
    return (v - half) / wheel_radius, (v + half) / wheel_radius
