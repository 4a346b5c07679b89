"""The robot the navigator talks to: a small protocol, its optional abilities, a contract
checker and a fake robot.

The navigator needs only :class:`Robot`: ``panorama()`` (what the camera sees now),
``set_velocity(v, omega)`` (forward speed [m/s], turn rate [rad/s], counter-clockwise positive)
and ``step(dt)`` (let ``dt`` seconds pass; a real robot sleeps, a simulator integrates). A robot
may have more, each a small runtime-checkable protocol that :func:`check_robot` checks and the
navigator tests with ``isinstance``:

- :class:`Bumper`: ``collided()``, whether it touched something during the last step;
- :class:`BumpBearing`: ``bump_bearing()``, where (a bumper ring);
- :class:`FrameLatency`: ``latency``, the age [s] of the frame ``panorama()`` returns (a camera
  that delivers a frame while the last one is processed hands over one a control period old;
  the navigator then adds what it has turned since the frame was taken to the visual compass);
- :class:`Odometry`: ``odometry()``, the dead-reckoned :class:`~topo_nav.homing.drive.Pose`;
- :class:`FloorView`: ``floor_camera()``, the camera's calibration (the elevation of each
  panorama row, its height over the floor), which lets the navigator see free floor round a
  bump (:mod:`topo_nav.nav.floor`).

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
from topo_nav.homing.drive import Pose, arc, clip_command
from topo_nav.nav.floor import FloorCamera

__all__ = [
    "BumpBearing",
    "Bumper",
    "FakeRobot",
    "FloorView",
    "FrameLatency",
    "Odometry",
    "OdometryRobot",
    "Robot",
    "check_robot",
    "rolled_panorama_renderer",
]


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
class Odometry(Protocol):
    """Dead-reckoned odometry."""

    def odometry(self) -> Pose:
        """Pose (x [m], y [m], theta [rad]) in the robot's odometry frame (its start pose)."""
        ...


@runtime_checkable
class OdometryRobot(Robot, Odometry, Protocol):
    """A robot that also reports dead-reckoned odometry."""


@runtime_checkable
class Bumper(Protocol):
    """A contact sensor."""

    def collided(self) -> bool:
        """Whether the robot touched anything (but the floor) during the last step."""
        ...


@runtime_checkable
class BumpBearing(Protocol):
    """A contact sensor that tells where (a bumper ring)."""

    def bump_bearing(self) -> float | None:
        """Bearing [rad] of the last step's contact in the robot frame (0 ahead,
        counter-clockwise positive), None without a contact."""
        ...


@runtime_checkable
class FrameLatency(Protocol):
    """A camera whose frames are not of this instant."""

    @property
    def latency(self) -> float:
        """Age [s] of the frame ``panorama()`` returns now (>= 0)."""
        ...


@runtime_checkable
class FloorView(Protocol):
    """A calibrated camera: where each panorama row looks, and how high over the floor."""

    def floor_camera(self) -> FloorCamera:
        """The camera's :class:`~topo_nav.nav.floor.FloorCamera` (fixed for the robot)."""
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
    accepts a positive ``dt`` and rejects NaN and negative ones. The optional abilities, where
    the robot declares them: a :class:`Bumper`'s ``collided()`` is a bool; a
    :class:`BumpBearing`'s ``bump_bearing()`` is None or a finite angle; a
    :class:`FrameLatency`'s ``latency`` is a finite number >= 0; a :class:`FloorView`'s
    ``floor_camera()`` is a :class:`~topo_nav.nav.floor.FloorCamera` of one elevation per
    panorama row; an :class:`Odometry`'s pose is
    three finite floats, changes after driving at ``speed`` [m/s] for a few steps and does
    not change while stopped (a stopped robot's odometry is still).

    Args:
        robot: the object to check.
        dt: step used [s].
        speed: forward speed used for the drive check [m/s] (it moves about ``5*dt*speed``).

    Raises:
        InputError: naming what is wrong.
    """
    if not isinstance(robot, Robot):
        raise _fail(robot, "expected methods panorama(), set_velocity(v, omega) and step(dt)")
    r: Robot = robot
    for name, method in (("panorama", r.panorama), ("set_velocity", r.set_velocity),
                         ("step", r.step)):  # fmt: skip
        if not callable(method):
            raise _fail(robot, f"{name} is not a method")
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
    _check_abilities(robot, shape[0])
    if isinstance(robot, Odometry):
        _check_odometry(r, robot, dt, speed)


def _check_abilities(robot: object, rows: int) -> None:
    """The bumper, its bearing, the frame latency and the floor camera (for a panorama of
    ``rows`` rows), where the robot declares them."""
    if isinstance(robot, Bumper):
        hit = robot.collided()
        if not isinstance(hit, bool | np.bool_):
            raise _fail(robot, f"collided() returned {hit!r}, expected a bool")
    if isinstance(robot, BumpBearing):
        bearing = robot.bump_bearing()
        if bearing is not None and not (
            isinstance(bearing, int | float | np.number) and math.isfinite(bearing)
        ):
            raise _fail(robot, f"bump_bearing() returned {bearing!r}, expected None or [rad]")
    if isinstance(robot, FrameLatency):
        latency = robot.latency
        if not (isinstance(latency, int | float | np.number) and math.isfinite(latency)
                and latency >= 0):  # fmt: skip
            raise _fail(robot, f"latency is {latency!r}, expected a finite number >= 0 [s]")
    if isinstance(robot, FloorView):
        cam = robot.floor_camera()
        if not isinstance(cam, FloorCamera) or len(cam.elevations) != rows:
            got = len(cam.elevations) if isinstance(cam, FloorCamera) else type(cam).__name__
            raise _fail(robot, f"floor_camera() gave {got}, expected a FloorCamera of {rows} "
                               "row elevations (the panorama's height)")  # fmt: skip


def _check_odometry(r: Robot, robot: Odometry, dt: float, speed: float) -> None:
    odometry = robot.odometry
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
        pose: tuple[float, float, float] = Pose(0.0, 0.0, 0.0),
        *,
        max_speed: float = 0.5,
        max_turn_rate: float = 2.0,
        odometry_noise: float = 0.0,
        seed: int | np.random.Generator | None = 0,
    ) -> None:
        self._render = render or rolled_panorama_renderer()
        self._pose = Pose(*(float(v) for v in pose))
        self._start = self._pose
        self.max_speed = float(max_speed)
        self.max_turn_rate = float(max_turn_rate)
        self.odometry_noise = float(odometry_noise)
        self._rng = np.random.default_rng(seed)
        self._cmd = (0.0, 0.0)
        self._odom = Pose(0.0, 0.0, 0.0)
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
        self._cmd = clip_command(vals[0], vals[1], self.max_speed, self.max_turn_rate)

    def step(self, dt: float) -> None:
        """Move along the arc of the commanded velocity for ``dt`` [s] (> 0)."""
        if not (isinstance(dt, int | float | np.number) and math.isfinite(dt) and dt > 0):
            raise InputError(f"expected dt > 0 [s], got {dt!r}")
        v, omega = self._cmd
        self._pose = arc(self._pose, v * dt, omega * dt)
        ds, dth = v * dt, omega * dt
        if self.odometry_noise > 0:
            e = self._rng.normal(0.0, self.odometry_noise, size=2)
            ds, dth = ds * (1 + e[0]), dth * (1 + e[1])
        self._odom = arc(self._odom, ds, dth)
        self.time += float(dt)

    def odometry(self) -> Pose:
        """Dead-reckoned pose in the start frame (x [m], y [m], theta [rad])."""
        x, y, th = self._odom
        return Pose(x, y, math.remainder(th, 2 * math.pi))

    def ground_truth_pose(self) -> Pose:
        """True pose in the world (x [m], y [m], theta [rad]) -- for evaluation only."""
        x, y, th = self._pose
        return Pose(x, y, math.remainder(th, 2 * math.pi))
