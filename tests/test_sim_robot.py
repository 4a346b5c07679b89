"""The simulated differential-drive robot: straight driving, odometry, walls, limits, contract."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from sim.camera import CameraParams
from sim.robot import (
    RobotGeometry,
    RobotParams,
    SimRobot,
    body_to_wheels,
    integrate_odometry,
    read_geometry,
)
from sim.world import World
from sim.worldfile import Floor, Material, Person, Wall, WorldSpec
from topo_nav.errors import InputError
from topo_nav.nav.robot import BumpBearing, Bumper, FrameLatency, Odometry, Robot, check_robot

SMALL = CameraParams(width=128, height=24)
WALL_X = 6.0  # centre line of the test wall [m]; thickness 0.1
SPEC = WorldSpec(
    name="test",
    source="test",
    floor=Floor(size=(10.0, 10.0), material=Material(color=(0.5, 0.5, 0.5))),
    walls=(Wall(start=(WALL_X, 0.5), end=(WALL_X, 9.5), material=Material(color=(0.2, 0.6, 0.8))),),
    start=(1.0, 5.0, 0.0),
)


@pytest.fixture(scope="module")
def world():
    with World(SPEC, camera=SMALL) as w:
        yield w


@pytest.fixture
def make_robot(world):
    made: list[SimRobot] = []

    def make(pose=(1.0, 5.0, 0.0), seed=0, **params) -> SimRobot:
        robot = SimRobot(world, pose, RobotParams(camera=SMALL, **params), seed=seed)
        robot.step(0.3)  # settle on the floor
        made.append(robot)
        return robot

    yield make
    for robot in made:
        p.removeBody(robot.body, physicsClientId=world.client)


def _in_start_frame(start, pose):
    """Pose expressed in the frame of ``start`` (where odometry starts at (0, 0, 0))."""
    dx, dy = pose[0] - start[0], pose[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    return c * dx + s * dy, -s * dx + c * dy, math.remainder(pose[2] - start[2], 2 * math.pi)


def _drive_straight(robot: SimRobot, v: float, steps: int, settle: float) -> None:
    """Drive at ``v`` [m/s] for ``steps`` steps of 0.1 s, stop, and let ``settle`` [s] pass."""
    robot.set_velocity(v, 0.0)
    for _ in range(steps):
        robot.step(0.1)
    robot.set_velocity(0.0, 0.0)
    robot.step(settle)


def test_geometry_is_read_from_the_urdf():
    g = read_geometry()
    assert g == RobotGeometry(wheel_radius=0.05, wheel_separation=0.32, radius=pytest.approx(0.21))


def test_body_to_wheels_known_answers():
    g, params = read_geometry(), RobotParams()
    assert body_to_wheels(0.3, 0.0, g, params) == pytest.approx((6.0, 6.0))  # v / r
    assert body_to_wheels(0.0, 1.0, g, params) == pytest.approx((-3.2, 3.2))  # omega * b/2 / r
    assert body_to_wheels(9.0, 0.0, g, params) == pytest.approx((10.0, 10.0))  # v clipped to 0.5
    left, right = body_to_wheels(0.5, 2.0, g, params)  # (3.6, 16.4) scaled to max 12 rad/s
    assert right == pytest.approx(12.0) and left / right == pytest.approx(3.6 / 16.4)


def test_integrate_odometry_known_answers():
    g = RobotGeometry(wheel_radius=0.05, wheel_separation=0.32, radius=0.21)
    assert integrate_odometry((1.0, 2.0, math.pi / 2), 4.0, 4.0, g) == pytest.approx(
        (1.0, 2.2, math.pi / 2)
    )
    x, y, th = integrate_odometry((0.0, 0.0, 0.0), -1.0, 1.0, g)
    assert (x, y) == pytest.approx((0.0, 0.0)) and th == pytest.approx(0.05 * 2.0 / 0.32)


def test_sim_robot_passes_the_contract(make_robot):
    robot = make_robot()
    assert isinstance(robot, Robot)
    check_robot(robot)
    pano = robot.panorama()
    assert pano.shape == (24, 128, 3) and pano.dtype == np.uint8


def test_equal_wheel_speeds_go_straight_and_odometry_agrees(make_robot):
    robot = make_robot(pose=(1.0, 3.0, 0.4))
    start = robot.ground_truth_pose()
    odo0 = robot.odometry()
    _drive_straight(robot, 0.4, 30, 0.5)
    fwd, lat, dth = _in_start_frame(start, robot.ground_truth_pose())
    assert fwd > 1.0  # it really drove (about 1.1 m with the acceleration ramps)
    assert abs(dth) < 1e-3  # heading change tiny [rad] (measured: 3e-5)
    assert abs(lat) < 2e-3  # lateral drift tiny [m] (measured: 5e-5)
    ox, oy, oth = robot.odometry()  # noise-free wheel odometry (measured: within 1 mm)
    assert math.hypot(ox - odo0[0] - fwd, oy - odo0[1] - lat) < 5e-3
    assert abs(oth - dth) < 1e-3
    assert not robot.collided()


def test_noisy_odometry_is_seeded_and_within_its_predicted_spread(world):
    sigma = 0.02
    results = []
    for seed in (1, 1, 2):  # one robot at a time, each removed after its run
        robot = SimRobot(
            world, (1.0, 7.5, 0.0), RobotParams(camera=SMALL, odometry_noise=sigma), seed
        )
        robot.step(0.3)
        start = robot.ground_truth_pose()
        _drive_straight(robot, 0.4, 20, 0.4)
        truth = _in_start_frame(start, robot.ground_truth_pose())
        results.append((robot.odometry(), truth))
        p.removeBody(robot.body, physicsClientId=robot.world.client)
    (odo_a, truth_a), (odo_b, _), (odo_c, _) = results
    assert odo_a == odo_b  # same seed, same noise, deterministic physics
    assert odo_a != odo_c
    # each wheel's angle error has variance sigma^2 * (wheel angle turned)
    phi = truth_a[0] / 0.05
    std_heading = 0.05 / 0.32 * sigma * math.sqrt(2 * phi)
    std_dist = 0.05 * sigma * math.sqrt(phi / 2)
    assert abs(odo_a[2] - truth_a[2]) < 4 * std_heading + 0.005
    assert abs(odo_a[0] - truth_a[0]) < 4 * std_dist + 0.01


def test_turning_in_place(make_robot):
    robot = make_robot(pose=(2.0, 5.0, 0.0))
    start = robot.ground_truth_pose()
    robot.set_velocity(0.0, 1.0)
    for _ in range(15):
        robot.step(0.1)
    robot.set_velocity(0.0, 0.0)
    robot.step(0.5)
    end = robot.ground_truth_pose()
    turned = math.remainder(end[2] - start[2], 2 * math.pi)
    assert 1.2 < turned < 1.6  # ~1.5 rad minus the ramps
    assert math.dist(start[:2], end[:2]) < 0.02
    assert abs(robot.odometry()[2] - turned) < 0.02


def test_driving_into_a_wall_stops_the_robot(make_robot):
    robot = make_robot(pose=(4.5, 5.0, 0.0))
    robot.set_velocity(0.5, 0.0)
    touched = False
    for _ in range(60):  # 6 s at 0.5 m/s would be 3 m: far through the wall
        robot.step(0.1)
        touched |= robot.collided()
    x, _y, _ = robot.ground_truth_pose()
    face = WALL_X - 0.05
    front = 0.2  # the body cylinder's radius: the robot's front (the wheels stick out sideways)
    assert touched and robot.collided()  # still pressing against it
    assert x <= face - front + 0.005  # it did not pass through (5 mm of contact softness)
    assert x >= face - front - 0.03  # it got there
    assert robot.odometry()[0] > 2.0  # the wheels kept turning (slipping)
    assert abs(robot.bump_bearing()) < math.radians(10)  # the wall is dead ahead


def test_bump_bearing_reports_the_side_of_the_contact(make_robot):
    # backing into the wall with the robot facing away from it: the bump is behind
    robot = make_robot(pose=(WALL_X - 0.6, 5.0, math.pi))
    robot.set_velocity(-0.3, 0.0)
    for _ in range(40):
        robot.step(0.1)
    assert robot.collided()
    assert abs(math.remainder(robot.bump_bearing() - math.pi, 2 * math.pi)) < math.radians(10)
    # a robot touching nothing reports no bearing
    robot2 = make_robot(pose=(WALL_X - 0.6, 3.0, math.pi / 2))
    assert robot2.bump_bearing() is None


def test_physics_is_deterministic():
    def run() -> tuple:
        with World(SPEC, camera=SMALL) as w:
            robot = SimRobot(w, (1.0, 5.0, 0.2), RobotParams(camera=SMALL, odometry_noise=0.01), 5)
            for v, om in ((0.3, 0.0), (0.2, 0.8), (0.0, -1.0)):
                robot.set_velocity(v, om)
                robot.step(0.7)
            return robot.ground_truth_pose(), robot.odometry()

    assert run() == run()


def test_bad_commands_raise(make_robot):
    robot = make_robot()
    for bad in ((math.nan, 0.0), (0.0, math.inf), ("1", 0.0), (True, 0.0)):
        with pytest.raises(InputError):
            robot.set_velocity(*bad)
    for dt in (0.0, -0.1, math.nan):
        with pytest.raises(InputError):
            robot.step(dt)
    with pytest.raises(InputError):
        RobotParams(max_speed=0.0)
    with pytest.raises(InputError):
        RobotParams(odometry_noise=-1.0)


def test_pipelined_camera_returns_the_frame_of_the_step_before(world):
    """With the camera thread, panorama() after step k is the view from the pose after step
    k - 1, rendered independently here at the recorded poses; the first call sees the start."""
    robot = SimRobot(world, (1.0, 5.0, 0.0), RobotParams(camera=SMALL), pipelined=True)
    try:
        poses = [robot.ground_truth_pose()]
        frames = [robot.panorama()]
        assert robot.latency == 0.0
        robot.set_velocity(0.2, 0.8)
        for _ in range(4):
            robot.step(0.2)
            poses.append(robot.ground_truth_pose())
            frames.append(robot.panorama())
            assert robot.latency == pytest.approx(0.2)
        robot.close()
        assert len({p_[2] for p_ in poses}) == 5  # it turned: every pose sees a new view
        np.testing.assert_array_equal(frames[0], world.render_panorama(*poses[0]))
        for k in range(1, 5):
            np.testing.assert_array_equal(frames[k], world.render_panorama(*poses[k - 1]))
        assert not np.array_equal(frames[4], world.render_panorama(*poses[4]))
    finally:
        p.removeBody(robot.body, physicsClientId=world.client)


def test_step_aside_keeps_the_clearance_and_leaves_others_alone():
    from sim.world import step_aside

    # walking east straight through a robot at the origin: pushed sideways to the clearance
    x, y = step_aside(0.0, 0.0, 0.0, (0.0, 0.0), 0.6)
    assert math.hypot(x, y) == pytest.approx(0.6) and x == pytest.approx(0.0)
    # a little left of it: stays on its side, just far enough
    x, y = step_aside(-0.3, 0.1, 0.0, (0.0, 0.0), 0.6)
    assert x == pytest.approx(-0.3) and math.hypot(x, y) == pytest.approx(0.6) and y > 0
    # not in the way (ahead beyond the clearance, or already wide of it): unchanged
    assert step_aside(0.7, 0.0, 0.0, (0.0, 0.0), 0.6) == (0.7, 0.0)
    assert step_aside(0.0, -0.65, 0.0, (0.0, 0.0), 0.6) == (0.0, -0.65)


def test_a_person_walks_round_a_parked_robot():
    person = Person(waypoints=((1.0, 5.0), (5.0, 5.0)), speed=0.8, mode="loop")
    spec = WorldSpec(name="walk", source="test", floor=SPEC.floor, people=(person,),
                     start=(3.0, 5.0, 0.0))  # fmt: skip
    with World(spec, camera=SMALL) as w:
        robot = SimRobot(w, (3.0, 5.0, math.pi / 2), RobotParams(camera=SMALL))
        (pid,) = w.body_ids["person"]
        closest = math.inf
        for _ in range(40):  # 4 s at 0.8 m/s: the person passes the robot's spot at x = 3
            robot.step(0.1)
            assert not robot.collided()
            px, py = p.getBasePositionAndOrientation(pid, physicsClientId=w.client)[0][:2]
            closest = min(closest, math.dist((px, py), robot.ground_truth_pose()[:2]))
        assert math.dist(robot.ground_truth_pose()[:2], (3.0, 5.0)) < 0.01
        assert closest == pytest.approx(person.radius + robot.geometry.radius + 0.15, abs=0.02)


def test_blind_robot_declares_its_abilities_but_no_pose(make_robot):
    from sim.blind import BlindOdometryRobot, BlindRobot, blind

    robot = make_robot()
    plain, with_odometry = blind(robot), blind(robot, odometry=True)
    assert type(plain) is BlindRobot and type(with_odometry) is BlindOdometryRobot
    assert isinstance(robot, Odometry) and isinstance(with_odometry, Odometry)
    assert not isinstance(plain, Odometry)  # odometry only on demand
    for r in (robot, plain, with_odometry):
        assert isinstance(r, Bumper) and isinstance(r, BumpBearing) and isinstance(r, FrameLatency)
        assert not hasattr(r, "pose")
    assert not hasattr(plain, "ground_truth_pose") and not hasattr(plain, "odometry")
    check_robot(with_odometry)
