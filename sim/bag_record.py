"""Record a simulated drive as a ROS 2 bag (``topo-nav record route --bag``).

The scripted teach driver (:func:`sim.runs.drive_route`) drives the route; at every control
cycle (the camera rate, 1 / ``DriverParams.dt``) the bag gets

- ``/camera/image_raw``: ``sensor_msgs/Image`` rgb8, the panorama, or with ``ring`` the raw
  catadioptric ring image of :data:`RING_MODEL` (``/camera/image_raw/compressed``,
  ``sensor_msgs/CompressedImage`` JPEG, with ``compressed``);
- ``/odom``: ``nav_msgs/Odometry``, the robot's wheel odometry with noise
  (``RobotParams.odometry_noise``), in the odometry frame (the start pose is 0, 0, 0), its
  twist the odometry's change over the last period;
- ``/ground_truth``: ``nav_msgs/Odometry``, the true pose in the world frame;

all three with the same header stamp. The bag's ``custom_data`` names the world
(``topo_nav.world``) and, with ``ring``, the ring model (``topo_nav.ring``:
``cx,cy,r_inner,r_outer``), so ``teach --from-bag`` can record the world in the map. Written with
``rosbags`` (imported here, not by ``topo_nav``); seeded like every run. Format: ``docs/bags.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sim.people import random_people
from sim.robot import RobotParams, SimRobot
from sim.runs import DriverParams, _polyline_length, _route_waypoints, drive_route
from sim.world import World, resolve_spec
from topo_nav.errors import InputError
from topo_nav.homing.panorama import RingModel

IMAGE_TOPIC = "/camera/image_raw"
ODOM_TOPIC = "/odom"
TRUTH_TOPIC = "/ground_truth"
#: The simulated catadioptric camera of ``--ring``: a 480 x 480 image, the annulus between
#: radii 50 and 230 px around the image centre (``teach --ring 239.5,239.5,50,230``).
RING_MODEL = RingModel(cx=239.5, cy=239.5, r_inner=50.0, r_outer=230.0)
RING_SIZE = (480, 480)
#: Wheel odometry noise of the recorded drive [sqrt(rad)] (``RobotParams.odometry_noise``).
ODOMETRY_NOISE = 0.02
STAMP0 = 1_000_000_000  # the first message's time: 1 s after the epoch [ns]


@dataclass(frozen=True)
class BagRecordResult:
    """Summary of a recorded drive.

    Attributes:
        bag: the bag folder written.
        frames: images written (as many odometry and truth messages).
        length: driven length [m] (ground truth).
        sim_time: simulated time [s].
        topics: {topic: message type}.
    """

    bag: Path
    frames: int
    length: float
    sim_time: float
    topics: dict[str, str]


def _quaternion(yaw: float):
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def record_route_bag(
    world_spec: str,
    route: str,
    bag: str | Path,
    *,
    ring: bool = False,
    compressed: bool = False,
    people: int = 0,
    seed: int = 0,
    mcap: bool = False,
    driver: DriverParams | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> BagRecordResult:
    """Drive ``route`` in ``world_spec`` and write the drive as a ROS 2 bag folder ``bag``.

    Args:
        world_spec: bundled world name, world file or ``random:SEED``.
        route: ``"x,y;x,y;..."`` [m] or ``"random:N"``.
        bag: the bag folder to create (it must not exist).
        ring: write raw ring images (:data:`RING_MODEL`) instead of panoramas.
        compressed: write JPEG ``CompressedImage`` on ``/camera/image_raw/compressed``.
        people: walking people added to the world.
        seed: seed of a random route, the people and the odometry noise.
        mcap: MCAP storage instead of sqlite3.
        driver: the scripted driver (its ``dt`` is the camera period).
        progress: ``progress(done, total, label)`` with the route fraction in per mille.

    Raises:
        InputError: the bag exists, a bad route, or a start that is not free space.
    """
    import cv2
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    bag = Path(bag)
    if bag.exists():
        raise InputError(f"{bag}: expected a new bag folder, got one that exists")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    header = T["std_msgs/msg/Header"]
    stamp_t = T["builtin_interfaces/msg/Time"]
    image_type = T["sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image"]
    odom_type = T["nav_msgs/msg/Odometry"]
    geo = {n: T[f"geometry_msgs/msg/{n}"] for n in ("PoseWithCovariance", "Pose", "Point",
           "Quaternion", "TwistWithCovariance", "Twist", "Vector3")}  # fmt: skip
    cov = np.zeros(36, np.float64)
    image_topic = IMAGE_TOPIC + ("/compressed" if compressed else "")
    topics = {image_topic: image_type.__msgtype__, ODOM_TOPIC: odom_type.__msgtype__,
              TRUTH_TOPIC: odom_type.__msgtype__}
    d = driver or DriverParams()
    rng = np.random.default_rng(seed)
    spec = resolve_spec(world_spec)
    if people:
        with World(spec) as plain:
            spec = replace(spec, people=tuple(spec.people) + random_people(plain, people, rng))

    def odometry(stamp, frame: str, pose, v: float, omega: float):
        x, y, yaw = pose
        qx, qy, qz, qw = _quaternion(yaw)
        twist = geo["Twist"](linear=geo["Vector3"](x=v, y=0.0, z=0.0),
                             angular=geo["Vector3"](x=0.0, y=0.0, z=omega))
        return odom_type(
            header=header(stamp=stamp, frame_id=frame), child_frame_id="base_link",
            pose=geo["PoseWithCovariance"](pose=geo["Pose"](
                position=geo["Point"](x=float(x), y=float(y), z=0.0),
                orientation=geo["Quaternion"](x=qx, y=qy, z=qz, w=qw)), covariance=cov),
            twist=geo["TwistWithCovariance"](twist=twist, covariance=cov))

    with World(spec) as world:
        waypoints = _route_waypoints(world, route, rng)
        if not world.is_free(*waypoints[0]):
            raise InputError(f"route start {waypoints[0]} is not free space in {world_spec}")
        heading = math.atan2(waypoints[1][1] - waypoints[0][1], waypoints[1][0] - waypoints[0][0])
        robot = SimRobot(world, (*waypoints[0], heading),
                         RobotParams(odometry_noise=ODOMETRY_NOISE), seed=seed)
        total = _polyline_length(np.asarray(waypoints))
        storage = StoragePlugin.MCAP if mcap else StoragePlugin.SQLITE3
        state = {"k": 0, "driven": 0.0, "xy": robot.ground_truth_pose()[:2],
                 "odom": robot.odometry()}
        with Writer(bag, version=9, storage_plugin=storage) as writer:
            writer.set_custom_data("topo_nav.world", str(world_spec))
            if ring:
                m = RING_MODEL
                writer.set_custom_data("topo_nav.ring", f"{m.cx},{m.cy},{m.r_inner},{m.r_outer}")
            cons = {t: writer.add_connection(t, mt, typestore=ts) for t, mt in topics.items()}

            def write() -> None:
                ns = STAMP0 + round(state["k"] * d.dt * 1e9)
                stamp = stamp_t(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
                gt = robot.ground_truth_pose()
                img = world.render_ring(*gt, RING_MODEL, RING_SIZE) if ring else robot.panorama()
                h = header(stamp=stamp, frame_id="camera")
                if compressed:
                    _, jpg = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR),
                                           [cv2.IMWRITE_JPEG_QUALITY, 90])
                    msg = image_type(header=h, format="jpeg", data=jpg.ravel())
                else:
                    msg = image_type(header=h, height=img.shape[0], width=img.shape[1],
                                     encoding="rgb8", is_bigendian=0, step=img.shape[1] * 3,
                                     data=np.ascontiguousarray(img).ravel())
                odom = robot.odometry()
                prev = state["odom"]  # the twist: the odometry's change over the last period
                v = math.dist(odom[:2], prev[:2]) / d.dt if state["k"] else 0.0
                omega = math.remainder(odom[2] - prev[2], 2 * math.pi) / d.dt if state["k"] else 0.0
                state["odom"] = odom
                writer.write(cons[image_topic], ns, ts.serialize_cdr(msg, image_type.__msgtype__))
                for topic, frame, pose in ((ODOM_TOPIC, "odom", odom),
                                           (TRUTH_TOPIC, "map", gt)):
                    writer.write(cons[topic], ns, ts.serialize_cdr(
                        odometry(stamp, frame, pose, v, omega), odom_type.__msgtype__))
                state["driven"] += math.dist(gt[:2], state["xy"])
                state["xy"] = gt[:2]
                state["k"] += 1
                if progress is not None:
                    progress(min(1000, int(1000 * state["driven"] / max(total, 1e-9))), 1000,
                             f"{state['k']} frames")

            write()
            sim_time = drive_route(robot, waypoints, d, on_cycle=write)
            robot.close()
    return BagRecordResult(bag, state["k"], state["driven"], sim_time, topics)
