"""The Robot protocol, its checker and the fake robot (no simulator needed).

``SimRobot`` is checked against the same contract in tests/test_sim_robot.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from topo_nav.errors import InputError
from topo_nav.homing.drive import Pose
from topo_nav.nav.floor import FloorCamera
from topo_nav.nav.robot import (
    BumpBearing,
    Bumper,
    FakeRobot,
    FloorView,
    FrameLatency,
    Odometry,
    OdometryRobot,
    Robot,
    check_robot,
    rolled_panorama_renderer,
)


def test_fake_robot_passes_the_contract():
    robot = FakeRobot()
    assert isinstance(robot, Robot) and isinstance(robot, OdometryRobot)
    check_robot(robot)
    assert robot.time > 0


def test_fake_robot_drives_exact_arcs():
    robot = FakeRobot(pose=(1.0, 2.0, 0.0), max_speed=1.0, max_turn_rate=1.0)
    robot.set_velocity(math.pi / 2, math.pi / 2)  # a quarter circle of radius 1 in 1 s...
    robot.step(0.5)
    robot.step(0.5)  # ...in two steps
    x, y, th = robot.ground_truth_pose()
    # omega is clipped to 1 rad/s: radius v/omega = 1, but v is clipped to 1 m/s too
    assert (x, y, th) == pytest.approx((1.0 + math.sin(1.0), 2.0 + 1 - math.cos(1.0), 1.0))
    assert robot.odometry() == pytest.approx((math.sin(1.0), 1 - math.cos(1.0), 1.0))


def test_fake_robot_straight_line_and_odometry_frame():
    robot = FakeRobot(pose=(0.0, 0.0, math.pi / 2))
    robot.set_velocity(0.5, 0.0)
    for _ in range(4):
        robot.step(0.5)
    assert robot.ground_truth_pose() == pytest.approx((0.0, 1.0, math.pi / 2))
    assert robot.odometry() == pytest.approx((1.0, 0.0, 0.0))  # start frame: x is forward


def test_fake_odometry_noise_is_seeded():
    def run(seed):
        robot = FakeRobot(odometry_noise=0.05, seed=seed)
        robot.set_velocity(0.3, 0.2)
        for _ in range(10):
            robot.step(0.2)
        return robot.odometry(), robot.ground_truth_pose()

    a, b, c = run(1), run(1), run(2)
    assert a == b and a[0] != c[0]
    assert a[1] == c[1]  # the true motion is the same
    assert a[0] != pytest.approx(a[1], abs=1e-6)  # the noise did something


def test_rolled_renderer_follows_the_convention():
    render = rolled_panorama_renderer((16, 64), seed=3)
    base = render(0.0, 0.0, 0.0)
    assert base.shape == (16, 64, 3) and base.dtype == np.uint8
    # turning counter-clockwise by 2*pi*k/W is np.roll(pano, k, axis=1)
    assert np.array_equal(render(0.0, 0.0, 2 * math.pi * 5 / 64), np.roll(base, 5, axis=1))
    assert np.array_equal(render(3.0, -1.0, 0.0), base)  # translation does not change it


class _Good:
    def __init__(self):
        self.x = 0.0
        self.v = 0.0

    def panorama(self):
        return np.zeros((8, 32, 3), dtype=np.uint8)

    def set_velocity(self, v, omega):
        if not (math.isfinite(v) and math.isfinite(omega)):
            raise ValueError("non-finite")
        self.v = float(v)

    def step(self, dt):
        if not (dt > 0):
            raise ValueError("bad dt")
        self.x += self.v * dt


class _WrongDtype(_Good):
    def panorama(self):
        return np.zeros((8, 32, 3), dtype=np.float32)


class _WrongShape(_Good):
    def panorama(self):
        return np.zeros((8, 32, 4), dtype=np.uint8)


class _ShapeChanges(_Good):
    def panorama(self):
        return (
            np.zeros((8, 32 + int(self.x * 100), 3), dtype=np.uint8)
            if self.x
            else np.zeros((8, 16, 3), dtype=np.uint8)
        )

    def step(self, dt):
        super().step(dt)
        self.x += 1.0


class _SameBuffer(_Good):
    buf = np.zeros((8, 32, 3), dtype=np.uint8)

    def panorama(self):
        return self.buf


class _AcceptsNaN(_Good):
    def set_velocity(self, v, omega):
        self.v = v


class _AcceptsNegativeDt(_Good):
    def step(self, dt):
        self.x += self.v * dt


class _StuckOdometry(_Good):
    def odometry(self):
        return (0.0, 0.0, 0.0)


class _CreepingOdometry(_Good):
    def odometry(self):
        self.x += 0.01
        return (self.x, 0.0, 0.0)


class _NoStep:
    def panorama(self):
        return np.zeros((8, 32, 3), dtype=np.uint8)

    def set_velocity(self, v, omega):
        pass


def test_a_minimal_good_robot_passes():
    check_robot(_Good())


def test_fake_robot_rejects_bad_commands():
    robot = FakeRobot()
    for bad in ((math.nan, 0.0), (0.0, -math.inf), ("fast", 0.0)):
        with pytest.raises(InputError):
            robot.set_velocity(*bad)
    with pytest.raises(InputError):
        robot.step(0.0)


# --------------------------------------------------------------------------- optional abilities


class _Equipped(_Good):
    """A good robot with every optional ability: bumper, bump bearing, frame latency, odometry,
    floor camera."""

    latency = 0.2

    def floor_camera(self):
        return FloorCamera.equal_angle(8, -30.0, 30.0, 0.5)  # _Good's panorama: 8 rows

    def collided(self):
        return False

    def bump_bearing(self):
        return None

    def odometry(self):
        return Pose(self.x, 0.0, 0.0)


class _BumperSaysYes(_Good):
    def collided(self):
        return "yes"


class _BearingNaN(_Good):
    def bump_bearing(self):
        return math.nan


class _NegativeLatency(_Good):
    latency = -0.1


class _FloorOfOtherRows(_Good):
    def floor_camera(self):
        return FloorCamera.equal_angle(172, -30.0, 30.0, 0.5)


def test_abilities_are_declared_protocols():
    fake, equipped, plain = FakeRobot(), _Equipped(), _Good()
    assert isinstance(fake, Odometry) and not isinstance(fake, Bumper)
    assert not isinstance(fake, FrameLatency) and not isinstance(fake, BumpBearing)
    for ability in (Bumper, BumpBearing, FrameLatency, Odometry, FloorView):
        assert isinstance(equipped, ability), ability.__name__
        assert not isinstance(plain, ability), ability.__name__
    check_robot(equipped)


def test_ability_violations_are_named():
    bad = {
        _BumperSaysYes: "collided() returned 'yes', expected a bool",
        _BearingNaN: "bump_bearing() returned nan",
        _NegativeLatency: "latency is -0.1",
        _FloorOfOtherRows: "floor_camera() gave 172, expected a FloorCamera of 8 row elevations",
    }
    for cls, words in bad.items():
        with pytest.raises(InputError) as err:
            check_robot(cls())
        assert words in str(err.value) and cls.__name__ in str(err.value)


def test_odometry_is_a_pose_that_unpacks():
    robot = FakeRobot(pose=(0.0, 0.0, 0.0))
    robot.set_velocity(0.5, 0.0)
    robot.step(1.0)
    pose = robot.odometry()
    assert isinstance(pose, Pose)
    x, y, th = pose  # still unpacks as a tuple
    assert (pose.x, pose.y, pose.theta) == (x, y, th) == pytest.approx((0.5, 0.0, 0.0))


@pytest.mark.parametrize(
    ("robot", "words"),
    [
        (_WrongDtype(), "dtype float32"),
        (_WrongShape(), "(8, 32, 4)"),
        (_ShapeChanges(), "changed shape"),
        (_SameBuffer(), "same buffer"),
        (_AcceptsNaN(), "set_velocity(nan, 0.0) was accepted"),
        (_AcceptsNegativeDt(), "step(nan) was accepted"),
        (_StuckOdometry(), "did not change after driving"),
        (_CreepingOdometry(), "moved while the robot was stopped"),
        (_NoStep(), "and step(dt)"),
    ],
)
def test_contract_violations_are_named(robot, words):
    with pytest.raises(InputError) as err:
        check_robot(robot)
    assert words in str(err.value)
    assert type(robot).__name__ in str(err.value)
