"""The simulated differential-drive robot (``sim/robot.urdf``) with a panoramic camera.

``SimRobot`` implements :class:`topo_nav.nav.robot.Robot` (``panorama()``, ``set_velocity(v,
omega)``, ``step(dt)``) and the optional abilities ``Odometry`` (``odometry()``), ``Bumper``
(``collided()``), ``BumpBearing`` (``bump_bearing()``) and ``FrameLatency`` (``latency``). The
wheels are driven through PyBullet ``VELOCITY_CONTROL`` motors with a torque limit, so the
robot really pushes against walls and obstacles (and stops there, wheels slipping). Odometry
integrates the wheel joint angles read after every physics step, with optional Gaussian noise on
each wheel increment.

``ground_truth_pose()`` is for evaluation only; a navigator must never need it.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import numpy as np
from numpy.typing import NDArray

from sim._bullet import p
from sim.camera import CameraParams
from sim.effects import CameraEffects, EffectsFilter
from sim.world import World
from topo_nav.checks import NON_NEGATIVE, POSITIVE, checked
from topo_nav.errors import InputError
from topo_nav.homing.drive import Pose, clip_command, wheel_speeds
from topo_nav.nav.floor import FloorCamera

URDF_PATH = Path(__file__).parent / "robot.urdf"

#: Lateral friction of the wheels; Bullet multiplies it with the floor's (World.FLOOR_FRICTION).
WHEEL_FRICTION = 2.0


@dataclass(frozen=True)
class RobotGeometry:
    """Dimensions of the URDF the kinematics need.

    Attributes:
        wheel_radius: [m].
        wheel_separation: distance between the wheel contact points [m].
        radius: footprint radius (the farthest point of the robot from its centre) [m].
    """

    wheel_radius: float
    wheel_separation: float
    radius: float


def read_geometry(urdf: Path = URDF_PATH) -> RobotGeometry:
    """Wheel radius, wheel separation and footprint radius of the robot URDF."""
    root = ET.parse(urdf).getroot()
    joints = {j.get("name"): j for j in root.iter("joint")}
    links = {lk.get("name"): lk for lk in root.iter("link")}
    ys = []
    for side in ("left", "right"):
        xyz = joints[f"{side}_wheel_joint"].find("origin").get("xyz")  # type: ignore[union-attr]
        ys.append(float(xyz.split()[1]))  # type: ignore[union-attr]
    wheel = links["left_wheel"].find("collision/geometry/sphere")
    r = float(wheel.get("radius"))  # type: ignore[union-attr, arg-type]
    body = links["base_link"].find("collision/geometry/cylinder")
    body_r = float(body.get("radius"))  # type: ignore[union-attr, arg-type]
    radius = max(body_r, max(abs(y) for y in ys) + r)
    return RobotGeometry(wheel_radius=r, wheel_separation=abs(ys[0] - ys[1]), radius=radius)


@dataclass(frozen=True)
@checked
class RobotParams:
    """Limits, motors, odometry noise and camera of the simulated robot.

    Attributes:
        max_speed: forward speed limit [m/s].
        max_turn_rate: turn rate limit [rad/s].
        max_wheel_speed: wheel speed limit [rad/s]; commands are scaled down together (keeping
            the curvature) so neither wheel exceeds it.
        max_wheel_torque: motor torque limit [N m].
        max_wheel_accel: the motors' target speeds ramp towards the command at this rate
            [rad/s^2] (traction-limited jumps would make the wheels slip and odometry drift).
        odometry_noise: standard deviation of the noise added to each wheel's angle increment,
            per square root of the increment [sqrt(rad)]; the variance grows linearly with the
            distance a wheel turns, whatever the physics rate. 0 gives exact wheel odometry.
        camera: the panoramic camera (its ``mount_height`` is the camera height).
    """

    max_speed: Annotated[float, POSITIVE, "m/s"] = 0.5
    max_turn_rate: Annotated[float, POSITIVE, "rad/s"] = 2.0
    max_wheel_speed: Annotated[float, POSITIVE, "rad/s"] = 12.0
    max_wheel_torque: Annotated[float, POSITIVE, "N m"] = 3.0
    max_wheel_accel: Annotated[float, POSITIVE, "rad/s^2"] = 20.0
    odometry_noise: Annotated[float, NON_NEGATIVE, "sqrt(rad)"] = 0.0
    camera: CameraParams = field(default_factory=CameraParams)


def body_to_wheels(
    v: float, omega: float, geometry: RobotGeometry, params: RobotParams
) -> tuple[float, float]:
    """Wheel speeds (left, right) [rad/s] for a body velocity, within the robot's limits.

    ``v`` is clipped to ``max_speed``, ``omega`` to ``max_turn_rate``
    (:func:`~topo_nav.homing.drive.clip_command`); then both wheel speeds are scaled by one
    factor if either exceeds ``max_wheel_speed`` (:func:`~topo_nav.homing.drive.wheel_speeds`).
    """
    v, omega = clip_command(v, omega, params.max_speed, params.max_turn_rate)
    return wheel_speeds(v, omega, geometry.wheel_radius, geometry.wheel_separation,
                        params.max_wheel_speed)  # fmt: skip


def integrate_odometry(
    pose: tuple[float, float, float],
    d_left: float,
    d_right: float,
    geometry: RobotGeometry,
) -> Pose:
    """Dead-reckon one step from wheel angle increments (midpoint heading).

    Args:
        pose: (x [m], y [m], theta [rad]) before the step.
        d_left, d_right: wheel angle increments [rad].
        geometry: wheel radius and separation.

    Returns:
        the pose after the step; theta is not wrapped.
    """
    x, y, th = pose
    ds = geometry.wheel_radius * (d_left + d_right) / 2
    dth = geometry.wheel_radius * (d_right - d_left) / geometry.wheel_separation
    mid = th + dth / 2
    return Pose(x + ds * math.cos(mid), y + ds * math.sin(mid), th + dth)


def _finite_float(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"expected {name} a real number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"expected {name} a finite number, got {value}")
    return value


class SimRobot:
    """A differential-drive robot in a :class:`~sim.world.World`.

    Args:
        world: the world it drives in (its physics steps are the world's).
        start_pose: (x [m], y [m], theta [rad]) in the world; default the world's start.
        params: limits, motors, noise, camera.
        seed: seed (or Generator) of the odometry noise.
        pipelined: render in a camera thread, as a real camera delivers a frame while the
            last one is being processed: after every :meth:`step` the panorama at the new pose
            starts rendering in the background, and :meth:`panorama` returns the frame taken at
            the end of the step before (one control period old; the very first call renders
            the current pose). Render and the caller's processing of the previous frame then
            share the two cores. Deterministic: which frame is returned never depends on
            timing. Call :meth:`close` before the world is closed.
        effects: camera effects (gain, noise, motion blur, dropped and frozen frames) applied
            to every frame, drawn from ``seed`` (:class:`sim.effects.EffectsFilter`).

    The odometry frame is the start pose: ``odometry()`` starts at (0, 0, 0).
    :meth:`teleport` carries the robot elsewhere (a kidnapping) without its odometry knowing.
    """

    def __init__(
        self,
        world: World,
        start_pose: tuple[float, float, float] | None = None,
        params: RobotParams | None = None,
        seed: int | np.random.Generator | None = 0,
        pipelined: bool = False,
        effects: CameraEffects | None = None,
    ) -> None:
        self.world = world
        self.params = params or RobotParams()
        self.geometry = read_geometry()
        pose = world.spec.start if start_pose is None else start_pose
        x, y, th = (_finite_float(v, "start_pose") for v in pose)
        self._rng = np.random.default_rng(seed)
        self._effects = None
        if effects is not None and effects.active:
            self._effects = EffectsFilter(effects, seed if isinstance(seed, int) else 0)
        c = world.client
        self.body = p.loadURDF(
            str(URDF_PATH),
            basePosition=(x, y, self.geometry.wheel_radius + 0.001),
            baseOrientation=p.getQuaternionFromEuler((0.0, 0.0, th)),
            physicsClientId=c,
        )
        names = {
            p.getJointInfo(self.body, j, physicsClientId=c)[1].decode(): j
            for j in range(p.getNumJoints(self.body, physicsClientId=c))
        }
        self._wheels = [names["left_wheel_joint"], names["right_wheel_joint"]]
        for j in self._wheels:
            p.changeDynamics(
                self.body, j, lateralFriction=WHEEL_FRICTION, spinningFriction=0.001,
                rollingFriction=0.0, frictionAnchor=True,
                maxJointVelocity=self.params.max_wheel_speed * 1.05, physicsClientId=c,
            )  # fmt: skip
        for name in ("front_caster_joint", "back_caster_joint"):
            p.changeDynamics(
                self.body, names[name], lateralFriction=0.0, spinningFriction=0.0,
                rollingFriction=0.0, physicsClientId=c,
            )  # fmt: skip
        self._command = (0.0, 0.0)
        self._target = (0.0, 0.0)  # wheel speeds [rad/s] commanded
        self._motor = (0.0, 0.0)  # wheel speeds [rad/s] the motors currently aim at
        self._apply_motors(0.0, 0.0)
        self._phi = self._wheel_angles()
        self._odom = Pose(0.0, 0.0, 0.0)
        self._collided = False
        self._bump: float | None = None
        self._static_others = set(world.body_ids["floor"])
        world.add_robot(self.body, self.geometry.radius)
        self._pose = self._read_pose()
        self._motion = (0.0, 0.0)  # true (v [m/s], omega [rad/s]) after the last step
        self._camera = ThreadPoolExecutor(1, "camera") if pipelined else None
        self._frame: NDArray[np.uint8] | None = None  # pipelined: the frame panorama() gives
        self._pending: Future | None = None  # pipelined: the frame rendering now
        self._time = 0.0  # robot time: the sum of the steps [s]
        self._frame_time = 0.0  # pipelined: when the pose of _frame was current [s]
        self._pending_time = 0.0

    # ------------------------------------------------------------------ Robot protocol

    def panorama(self) -> NDArray[np.uint8]:
        """The panorama, (H, W, 3) uint8, rendered at the true pose (pipelined: at the pose
        after the step before last, see the class)."""
        if self._camera is None:
            return self._shot(self._pose, self._time, self._motion)
        if self._frame is None:
            self._frame = self._shot(self._pose, self._time, self._motion)
            self._frame_time = self._time
        return self._frame

    @property
    def latency(self) -> float:
        """Age of the frame :meth:`panorama` returns [s of robot time]: 0 unless pipelined,
        then the last step's ``dt`` (the robot has moved on by one step since)."""
        return self._time - self._frame_time if self._camera is not None else 0.0

    def set_velocity(self, v: float, omega: float) -> None:
        """Command forward speed ``v`` [m/s] and turn rate ``omega`` [rad/s] (clipped).

        Raises:
            InputError: a non-finite or non-numeric value.
        """
        v = _finite_float(v, "v [m/s]")
        omega = _finite_float(omega, "omega [rad/s]")
        self._command = (v, omega)
        self._target = body_to_wheels(v, omega, self.geometry, self.params)

    def step(self, dt: float) -> None:
        """Advance the world by ``dt`` [s] (> 0), driving with the last commanded velocity."""
        dt = _finite_float(dt, "dt [s]")
        if dt <= 0:
            raise InputError(f"expected dt > 0 [s], got {dt}")
        if self._pending is not None:  # the world must not move while the camera renders
            self._frame, self._pending = self._pending.result(), None
            self._frame_time = self._pending_time
        self._collided, self._bump = False, None
        self._ramp_motors()
        self.world.step(dt, on_substep=self._after_physics_step)
        self._pose = self._read_pose()
        self._motion = self._read_motion()
        self._time += dt
        if self._camera is not None:
            self._pending = self._camera.submit(self._shot, self._pose, self._time,
                                                self._motion)
            self._pending_time = self._time

    def close(self) -> None:
        """Wait for a frame still rendering and stop the camera thread (pipelined mode)."""
        if self._pending is not None:
            self._pending.result()
            self._pending = None
        if self._camera is not None:
            self._camera.shutdown()

    def odometry(self) -> Pose:
        """Dead-reckoned pose (x [m], y [m], theta [rad]) in the odometry (start) frame."""
        x, y, th = self._odom
        return Pose(x, y, math.remainder(th, 2 * math.pi))

    # ------------------------------------------------------------------ extras

    def teleport(self, pose: tuple[float, float, float]) -> None:
        """Carry the robot to ``pose`` (x [m], y [m], theta [rad]) and set it down at rest
        (base and wheels still, motors aiming at 0 until the next command ramps them up).

        The wheel angles are kept, so odometry goes on from where it was: it does not know.
        Pipelined, the frame rendering now (at the old pose) is still delivered next.
        """
        x, y, th = (_finite_float(v, "teleport pose") for v in pose)
        if self._pending is not None:
            self._frame, self._pending = self._pending.result(), None
            self._frame_time = self._pending_time
        c = self.world.client
        p.resetBasePositionAndOrientation(
            self.body, (x, y, self.geometry.wheel_radius + 0.001),
            p.getQuaternionFromEuler((0.0, 0.0, th)), physicsClientId=c)
        p.resetBaseVelocity(self.body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=c)
        for j, phi in zip(self._wheels, self._wheel_angles(), strict=True):
            p.resetJointState(self.body, j, phi, 0.0, physicsClientId=c)
        self._motor = (0.0, 0.0)
        self._apply_motors(0.0, 0.0)
        self._pose = self._read_pose()
        self._motion = (0.0, 0.0)

    def ground_truth_pose(self) -> Pose:
        """True pose (x [m], y [m], theta [rad]) in the world frame -- for evaluation only.

        Read after every :meth:`step` (never while the camera thread renders)."""
        return self._pose

    def collided(self) -> bool:
        """True if the robot touched anything but the floor during the last :meth:`step`."""
        return self._collided

    def floor_camera(self) -> FloorCamera:
        """The camera's rows and height (:class:`topo_nav.nav.robot.FloorView`)."""
        c = self.params.camera
        return FloorCamera.equal_angle(c.height, c.elevation_min_deg, c.elevation_max_deg,
                                       c.mount_height)  # fmt: skip

    def bump_bearing(self) -> float | None:
        """Bearing [rad] of the last contact during the last :meth:`step` in the robot frame
        (0 ahead, counter-clockwise positive), as a bumper ring reports it; None without one."""
        return self._bump

    @property
    def time(self) -> float:
        """Robot time: the sum of the steps so far [s]."""
        return self._time

    @property
    def command(self) -> tuple[float, float]:
        """The last (v, omega) passed to :meth:`set_velocity`, before clipping."""
        return self._command

    # ------------------------------------------------------------------ internals

    def _read_pose(self) -> Pose:
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.world.client)
        yaw = p.getEulerFromQuaternion(orn)[2]
        return Pose(float(pos[0]), float(pos[1]), float(yaw))

    def _render(self, pose: tuple[float, float, float]) -> NDArray[np.uint8]:
        return self.world.render_panorama(*pose, camera=self.params.camera)

    def _shot(self, pose: tuple[float, float, float], t: float,
              motion: tuple[float, float]) -> NDArray[np.uint8]:  # fmt: skip
        """The frame the camera delivers at ``pose`` and robot time ``t`` (effects applied)."""
        if self._effects is None:
            return self._render(pose)
        return self._effects.apply(self._render(pose), t, *motion)

    def _read_motion(self) -> tuple[float, float]:
        lin, ang = p.getBaseVelocity(self.body, physicsClientId=self.world.client)
        th = self._pose[2]
        return (float(lin[0] * math.cos(th) + lin[1] * math.sin(th)), float(ang[2]))

    def _apply_motors(self, left: float, right: float) -> None:
        p.setJointMotorControlArray(
            self.body,
            self._wheels,
            p.VELOCITY_CONTROL,
            targetVelocities=[left, right],
            forces=[self.params.max_wheel_torque] * 2,
            physicsClientId=self.world.client,
        )

    def _ramp_motors(self) -> None:
        if self._motor == self._target:
            return
        dv = self.params.max_wheel_accel * self.world.time_step
        self._motor = tuple(  # type: ignore[assignment]
            m + min(max(t - m, -dv), dv) for m, t in zip(self._motor, self._target, strict=True)
        )
        self._apply_motors(*self._motor)

    def _wheel_angles(self) -> tuple[float, float]:
        states = p.getJointStates(self.body, self._wheels, physicsClientId=self.world.client)
        return float(states[0][0]), float(states[1][0])

    def _after_physics_step(self) -> None:
        phi = self._wheel_angles()
        d_left, d_right = phi[0] - self._phi[0], phi[1] - self._phi[1]
        self._phi = phi
        sigma = self.params.odometry_noise
        if sigma > 0:
            noise = self._rng.normal(0.0, 1.0, size=2)
            d_left += sigma * math.sqrt(abs(d_left)) * noise[0]
            d_right += sigma * math.sqrt(abs(d_right)) * noise[1]
        self._odom = integrate_odometry(self._odom, d_left, d_right, self.geometry)
        self._ramp_motors()
        for contact in p.getContactPoints(bodyA=self.body, physicsClientId=self.world.client):
            if contact[2] not in self._static_others:
                self._collided = True
                x, y, th = self._read_pose()
                cx, cy = contact[5][:2]  # the contact point on the robot, world frame
                self._bump = float(math.remainder(math.atan2(cy - y, cx - x) - th, 2 * math.pi))
                break
