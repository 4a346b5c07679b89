"""The robot the navigator talks to: a small protocol, a contract checker and a fake robot.

The navigator needs only ``panorama()`` (what the camera sees now), ``set_velocity(v, omega)``
(forward speed [m/s], turn rate [rad/s], counter-clockwise positive) and ``step(dt)`` (let
``dt`` seconds pass; a real robot sleeps, a simulator integrates). ``odometry()`` is optional,
and so is a ``latency`` attribute: the age [s] of the frame ``panorama()`` returns (a camera
that delivers a frame while the last one is processed hands over one a control period old);
the navigator then adds what it has turned since the frame was taken to the visual compass.
``sim.robot.SimRobot`` is one implementation, :class:`FakeRobot` another (for tests, no
simulator), a real robot later a third. :func:`check_robot` exercises any object against the
contract, as Gymnasium's ``env_checker`` does for environments.

This module imports no simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import InputError

__all__ = ["FakeRobot", "OdometryRobot", "Robot", "check_robot", "rolled_panorama_renderer"]


@runtime_checkable
class Robot(Protocol):
    """What the navigator needs from a robot."""

    def panorama(self) -> NDArray[np.uint8]:
        """The current panorama, uint8 (H, W, 3) or (H, W), the same shape on every call."""
        ...

    def set_velocity(self, v: float, omega: float) -> None:
        """Command forward speed ``v`` [m/s] and turn rate ``omega`` [rad/s].

        Implementations clip to their limits and raise ``InputError`` (a ``ValueError``) for a
        non-finite value.
        """
        ...

    def step(self, dt: float) -> None:
        """Let ``dt`` [s] (> 0) pass while driving with the last commanded velocity."""
        ...


@runtime_checkable
class OdometryRobot(Robot, Protocol):
    """A robot that also reports dead-reckoned odometry."""

    def odometry(self) -> tuple[float, float, float]:
        """Pose (x [m], y [m], theta [rad]) in the robot's odometry frame."""
        ...


def _fail(robot: object, what: str) -> InputError:
    return InputError(f"{type(robot).__name__} breaks the Robot contract: {what}")


def _check_panorama(robot: object, image: object, call: str) -> tuple[int, ...]:
    if not isinstance(image, np.ndarray):
        raise _fail(robot, f"{call} returned {type(image).__name__}, expected a numpy array")
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise _fail(robot, f"{call} returned shape {image.shape}, expected (H, W) or (H, W, 3)")
    if image.dtype != np.uint8:
        raise _fail(robot, f"{call} returned dtype {image.dtype}, expected uint8")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise _fail(robot, f"{call} returned an empty image {image.shape}")
    return image.shape


def _check_pose(robot: object, pose: object) -> tuple[float, float, float]:
    try:
        x, y, th = (float(v) for v in pose)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise _fail(robot, f"odometry() returned {pose!r}, expected (x, y, theta)") from None
    if not all(math.isfinite(v) for v in (x, y, th)):
        raise _fail(robot, f"odometry() returned a non-finite pose {(x, y, th)}")
    return x, y, th


def check_robot(robot: object, *, dt: float = 0.1, speed: float = 0.1) -> None:
    """Exercise ``robot`` against the :class:`Robot` contract; it is left stopped.

    Checks: the methods exist; ``panorama()`` returns a non-empty uint8 (H, W) or (H, W, 3)
    array of the same shape on every call and not the same buffer twice; ``set_velocity``
    accepts ints and floats and rejects NaN and infinity with a ``ValueError``; ``step``
    accepts a positive ``dt`` and rejects NaN and negative ones; with ``odometry()``, the pose is
    three finite floats and changes after driving at ``speed`` [m/s] for a few steps and does
    not change while stopped (a stopped robot's odometry is still).

    Args:
        robot: the object to check.
        dt: step used [s].
        speed: forward speed used for the drive check [m/s] (it moves about ``5*dt*speed``).

    Raises:
        InputError: naming what is wrong.
    """
    for name in ("panorama", "set_velocity", "step"):
        if not callable(getattr(robot, name, None)):
            raise _fail(robot, f"no method {name}()")
    r: Robot = robot  # type: ignore[assignment]
    first = r.panorama()
    shape = _check_panorama(robot, first, "panorama()")
    r.set_velocity(0, 0)
    r.set_velocity(0.0, 0.0)
    for bad in ((math.nan, 0.0), (0.0, math.nan), (math.inf, 0.0)):
        try:
            r.set_velocity(*bad)
        except ValueError:
            continue
        raise _fail(robot, f"set_velocity{bad} was accepted, expected a ValueError")
    for bad_dt in (math.nan, -dt):
        try:
            r.step(bad_dt)
        except ValueError:
            continue
        raise _fail(robot, f"step({bad_dt}) was accepted, expected a ValueError")
    r.step(dt)
    second = r.panorama()
    if _check_panorama(robot, second, "panorama() after step()") != shape:
        raise _fail(robot, f"panorama() changed shape from {shape} to {second.shape}")
    if second is first or np.shares_memory(first, second):
        raise _fail(robot, "panorama() returned the same buffer twice (copy it)")
    odometry = getattr(robot, "odometry", None)
    if odometry is None:
        return
    if not callable(odometry):
        raise _fail(robot, "odometry is not a method")
    before = _check_pose(robot, odometry())
    r.step(dt)
    if math.dist(_check_pose(robot, odometry())[:2], before[:2]) > 1e-3:
        raise _fail(robot, "odometry() moved while the robot was stopped")
    r.set_velocity(speed, 0.0)
    for _ in range(5):
        r.step(dt)
    r.set_velocity(0.0, 0.0)
    r.step(dt)
    after = _check_pose(robot, odometry())
    if math.dist(after[:2], before[:2]) < 1e-4:
        raise _fail(robot, f"odometry() did not change after driving at {speed} m/s")


def rolled_panorama_renderer(
    size: tuple[int, int] = (32, 256), seed: int = 0
) -> Callable[[float, float, float], NDArray[np.uint8]]:
    """A panorama renderer for a robot that only rotates the view: a fixed random panorama
    rolled by the heading, in the project convention.

    Turning counter-clockwise by ``theta`` is ``np.roll(base, k, axis=1)`` with
    ``k = round(theta * W / (2*pi))``, so the rotation vote can be checked against the pose.
    Translation does not change the image.

    Args:
        size: (H, W) [px].
        seed: seed of the base panorama.

    Returns:
        ``render(x, y, theta) -> (H, W, 3) uint8``.
    """
    h, w = size
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, 256, size=(max(1, h // 4), max(1, w // 4), 3), dtype=np.uint8)
    base = np.repeat(np.repeat(coarse, 4, axis=0), 4, axis=1)[:h, :w]
    base = np.ascontiguousarray(
        np.pad(base, ((0, h - base.shape[0]), (0, w - base.shape[1]), (0, 0)))
    )

    def render(x: float, y: float, theta: float) -> NDArray[np.uint8]:
        return np.roll(base, round(theta * w / (2 * math.pi)), axis=1)

    return render


class FakeRobot:
    """A differential-drive robot without a simulator: exact unicycle kinematics.

    ``step(dt)`` integrates the commanded (v, omega) exactly along a circular arc; the panorama
    comes from ``render(x, y, theta)``. Odometry is the true pose relative to the start pose,
    plus optional seeded Gaussian noise on every step's travelled distance and turn.

    Args:
        render: ``(x, y, theta) -> uint8 panorama``; default :func:`rolled_panorama_renderer`.
        pose: start pose (x [m], y [m], theta [rad]) in the world.
        max_speed: |v| limit [m/s].
        max_turn_rate: |omega| limit [rad/s].
        odometry_noise: relative standard deviation of the noise on each step's distance and
            turn (0 = exact).
        seed: seed of the noise.
    """

    def __init__(
        self,
        render: Callable[[float, float, float], NDArray[np.uint8]] | None = None,
        pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
        *,
        max_speed: float = 0.5,
        max_turn_rate: float = 2.0,
        odometry_noise: float = 0.0,
        seed: int | np.random.Generator | None = 0,
    ) -> None:
        self._render = render or rolled_panorama_renderer()
        self._pose = tuple(float(v) for v in pose)
        self._start = self._pose
        self.max_speed = float(max_speed)
        self.max_turn_rate = float(max_turn_rate)
        self.odometry_noise = float(odometry_noise)
        self._rng = np.random.default_rng(seed)
        self._cmd = (0.0, 0.0)
        self._odom = (0.0, 0.0, 0.0)
        self.time = 0.0

    def panorama(self) -> NDArray[np.uint8]:
        """The panorama at the current pose (a fresh array)."""
        return np.array(self._render(*self._pose), dtype=np.uint8, copy=True)

    def set_velocity(self, v: float, omega: float) -> None:
        """Command (v [m/s], omega [rad/s]), clipped to the limits; non-finite -> InputError."""
        vals = []
        for name, value in (("v", v), ("omega", omega)):
            if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                raise InputError(f"expected {name} a real number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"expected {name} a finite number, got {value}")
            vals.append(float(value))
        self._cmd = (
            min(max(vals[0], -self.max_speed), self.max_speed),
            min(max(vals[1], -self.max_turn_rate), self.max_turn_rate),
        )

    def step(self, dt: float) -> None:
        """Move along the arc of the commanded velocity for ``dt`` [s] (> 0)."""
        if not (isinstance(dt, int | float | np.number) and math.isfinite(dt) and dt > 0):
            raise InputError(f"expected dt > 0 [s], got {dt!r}")
        v, omega = self._cmd
        self._pose = _arc(self._pose, v * dt, omega * dt)
        ds, dth = v * dt, omega * dt
        if self.odometry_noise > 0:
            e = self._rng.normal(0.0, self.odometry_noise, size=2)
            ds, dth = ds * (1 + e[0]), dth * (1 + e[1])
        self._odom = _arc(self._odom, ds, dth)
        self.time += float(dt)

    def odometry(self) -> tuple[float, float, float]:
        """Dead-reckoned pose in the start frame (x [m], y [m], theta [rad])."""
        x, y, th = self._odom
        return x, y, math.remainder(th, 2 * math.pi)

    def ground_truth_pose(self) -> tuple[float, float, float]:
        """True pose in the world (x [m], y [m], theta [rad]) -- for evaluation only."""
        x, y, th = self._pose
        return x, y, math.remainder(th, 2 * math.pi)


def _arc(pose, ds: float, dth: float) -> tuple[float, float, float]:
    """Exact unicycle motion: distance ``ds`` [m] along an arc turning ``dth`` [rad]."""
    x, y, th = pose
    if abs(dth) < 1e-9:
        return x + ds * math.cos(th), y + ds * math.sin(th), th
    r = ds / dth
    return (
        x + r * (math.sin(th + dth) - math.sin(th)),
        y - r * (math.cos(th + dth) - math.cos(th)),
        th + dth,
    )
