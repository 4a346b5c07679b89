"""The simulated robot as the navigator sees it in a goto run: through the Robot protocol only.

:class:`BlindRobot` passes on what a real robot would have (panoramas, velocities, time, the
bumper, the frame's age, the camera's calibration) and no pose of any kind;
:class:`BlindOdometryRobot` adds wheel odometry (dead reckoning). :func:`sim.runs.goto` hands
the navigator one of them (:func:`blind`) and judges the run on ground truth itself.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sim.robot import SimRobot
from topo_nav.homing.drive import Pose
from topo_nav.nav.floor import FloorCamera

__all__ = ["BlindOdometryRobot", "BlindRobot", "blind"]


class BlindRobot:
    """A :class:`SimRobot` seen through the Robot protocol only: no pose of any kind.

    The navigator gets panoramas, gives velocities, lets time pass, and may ask whether it
    bumped into something and where (a bumper ring a real robot would have), how old the
    frame is and how the camera is calibrated. It is a :class:`~topo_nav.nav.robot.Bumper`, a
    :class:`~topo_nav.nav.robot.BumpBearing`, a :class:`~topo_nav.nav.robot.FrameLatency` and
    a :class:`~topo_nav.nav.robot.FloorView`, not an :class:`~topo_nav.nav.robot.Odometry`
    (:class:`BlindOdometryRobot` is; see :func:`blind`).
    """

    def __init__(self, robot: SimRobot, after_step: Callable[[], None] | None = None) -> None:
        self._robot = robot
        self._after_step = after_step  # the run's conditions (sim.conditions.Stage)

    def panorama(self) -> np.ndarray:
        return self._robot.panorama()

    def set_velocity(self, v: float, omega: float) -> None:
        self._robot.set_velocity(v, omega)

    def step(self, dt: float) -> None:
        self._robot.step(dt)
        if self._after_step is not None:
            self._after_step()

    def collided(self) -> bool:
        return self._robot.collided()

    def bump_bearing(self) -> float | None:
        return self._robot.bump_bearing()

    @property
    def latency(self) -> float:
        """Age of the last panorama [s] (the camera thread's frame is one step old)."""
        return self._robot.latency

    def floor_camera(self) -> FloorCamera:
        """The camera's calibration (row elevations, height): a real robot's is known."""
        return self._robot.floor_camera()


class BlindOdometryRobot(BlindRobot):
    """A :class:`BlindRobot` with wheel odometry (dead reckoning, never the true pose)."""

    def odometry(self) -> Pose:
        return self._robot.odometry()


def blind(robot: SimRobot, odometry: bool = False,
          after_step: Callable[[], None] | None = None) -> BlindRobot:  # fmt: skip
    """``robot`` without its pose: a :class:`BlindRobot`, with odometry a
    :class:`BlindOdometryRobot`; ``after_step()`` runs after each of its steps."""
    return (BlindOdometryRobot if odometry else BlindRobot)(robot, after_step)
