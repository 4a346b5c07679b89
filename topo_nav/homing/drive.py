"""Differential-drive kinematics and the one drive law (homing-math: "From a homing vector").

Pure functions, used by the navigator, the scripted teach driver and the simulator alike:

- :class:`Pose`: (x [m], y [m], theta [rad]), a named tuple (it unpacks as ``x, y, th``).
- :func:`turn_and_drive`: the turn-then-drive law. Given a heading error ``err`` (where the
  robot should head, relative to where it heads) and a wanted speed::

      omega = clip(k_turn * err, +-omega_max)
      v     = max(0, speed * cos(err))        and v = 0 while |err| > turn_in_place

  so the robot turns on the spot when the way is well off its nose, and never backs up (its
  camera sees all around, so turning is as good as reversing and keeps contacts ahead).
- :func:`drive_command`: the law applied to a homing vector ``u`` (robot frame, x forward,
  y left): ``err = atan2(u_y, u_x)``, ``speed = k_v * |u|``, ``v`` at most ``v_max``.
- :func:`clip_command` and :func:`wheel_speeds`: a body velocity to the wheels' angular speeds,
  with the robot's limits.
- :func:`arc`: exact unicycle motion along a circular arc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, NamedTuple

import numpy as np

from topo_nav.checks import POSITIVE, checked
from topo_nav.errors import InputError

__all__ = [
    "DriveParams",
    "Pose",
    "arc",
    "clip_command",
    "drive_command",
    "turn_and_drive",
    "wheel_speeds",
]


class Pose(NamedTuple):
    """A planar pose.

    Attributes:
        x: [m]. y: [m]. theta: heading, counter-clockwise from the x axis [rad].
    """

    x: float
    y: float
    theta: float


@dataclass(frozen=True)
@checked
class DriveParams:
    """Gains and limits of the homing-vector-to-wheels mapping.

    Attributes:
        k_v: forward speed per unit of homing-vector length [m/s per unit].
        k_omega: turn rate per radian of heading error [1/s].
        v_max: top forward speed [m/s].
        omega_max: top turn rate [rad/s].
        turn_in_place: above this heading error the robot only turns [rad].
    """

    k_v: Annotated[float, POSITIVE, "m/s per unit"] = 1.0
    k_omega: Annotated[float, POSITIVE, "1/s"] = 1.5
    v_max: Annotated[float, POSITIVE, "m/s"] = 0.4
    omega_max: Annotated[float, POSITIVE, "rad/s"] = 1.5
    turn_in_place: Annotated[float, POSITIVE, "rad"] = np.deg2rad(60.0)


def turn_and_drive(
    err: float, speed: float, k_turn: float, turn_in_place: float, omega_max: float = math.inf
) -> tuple[float, float]:
    """The turn-then-drive law: turn toward a heading error, drive at ``speed * cos(err)``.

    Args:
        err: heading error, the wanted heading minus the robot's, wrapped [rad].
        speed: forward speed wanted when on course [m/s].
        k_turn: turn rate per radian of error [1/s].
        turn_in_place: above this |error| the robot only turns [rad].
        omega_max: |turn rate| limit [rad/s] (none by default).

    Returns:
        ``(v [m/s], omega [rad/s])``; ``v >= 0``.
    """
    omega = float(np.clip(k_turn * err, -omega_max, omega_max))
    if abs(err) > turn_in_place:
        return 0.0, omega
    return max(0.0, speed * math.cos(err)), omega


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
    v, omega = turn_and_drive(alpha, params.k_v * norm, params.k_omega, params.turn_in_place,
                              params.omega_max)  # fmt: skip
    return min(v, params.v_max), omega


def clip_command(
    v: float, omega: float, max_speed: float, max_turn_rate: float
) -> tuple[float, float]:
    """``v`` clipped to +-``max_speed`` [m/s], ``omega`` to +-``max_turn_rate`` [rad/s]."""
    return (
        min(max(v, -max_speed), max_speed),
        min(max(omega, -max_turn_rate), max_turn_rate),
    )


def wheel_speeds(
    v: float, omega: float, wheel_radius: float, track: float, max_wheel_speed: float = math.inf
) -> tuple[float, float]:
    """Left and right wheel angular speeds [rad/s] of a differential drive.

    Args:
        v: forward speed [m/s]. omega: turn rate, counter-clockwise [rad/s].
        wheel_radius: [m]. track: distance between the wheels [m].
        max_wheel_speed: if either wheel would exceed this [rad/s], both are scaled down by
            one factor (the curvature stays).
    """
    half = 0.5 * track * omega
    left, right = (v - half) / wheel_radius, (v + half) / wheel_radius
    peak = max(abs(left), abs(right))
    if peak > max_wheel_speed:
        left, right = left * max_wheel_speed / peak, right * max_wheel_speed / peak
    return left, right


def arc(pose: tuple[float, float, float], ds: float, dth: float) -> Pose:
    """Exact unicycle motion: distance ``ds`` [m] along an arc turning ``dth`` [rad].

    Args:
        pose: (x [m], y [m], theta [rad]) before.

    Returns:
        the pose after; theta is not wrapped.
    """
    x, y, th = pose
    if abs(dth) < 1e-9:
        return Pose(x + ds * math.cos(th), y + ds * math.sin(th), th)
    r = ds / dth
    return Pose(
        x + r * (math.sin(th + dth) - math.sin(th)),
        y - r * (math.cos(th + dth) - math.cos(th)),
        th + dth,
    )
