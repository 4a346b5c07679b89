"""Teaching from ROS bags: bags written here with rosbags (ROS 1, ROS 2 sqlite3 and MCAP; raw
and compressed images) and bags of simulated drives (``record route --bag``); bad bags."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from cli import ExitCode, app
from topo_nav.errors import InputError
from topo_nav.homing.panorama import RingModel, ring_from_panorama
from topo_nav.homing.synthetic import synthetic_panorama
from topo_nav.io.bag import BagReader, bag_topics, yaw_of_quaternion
from topo_nav.io.ringfit import estimate_ring
from topo_nav.io.teachbag import teach_from_bag
from topo_nav.nav.map import TopoMap

runner = CliRunner(env={"COLUMNS": "250"})
S = 1_000_000_000  # ns per s
T0 = 50 * S  # the first image's stamp


def _panoramas(n: int = 4) -> list[np.ndarray]:
    return [synthetic_panorama(160, 40, seed=10 + k, colour=True) for k in range(n)]


def _write_bag(path: Path, kind: str, encoding: str, panos, odom=None, truth=None,
               image_topic: str = "/cam") -> Path:
    """A bag written directly with rosbags: images at T0 + k * 0.1 s, odometry and truth
    (nav_msgs/Odometry, geometry_msgs/PoseStamped) at the given (time [ns], (x, y, yaw))."""
    from rosbags.typesys import Stores, get_typestore

    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    T = ts.types
    if ros1:
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(path, version=9, storage_plugin=plugin)
    ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr

    def header(ns):
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // S, nanosec=ns % S)
        extra = {"seq": 0} if ros1 else {}
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id="f", **extra)

    def pose(x, y, yaw):
        g = T
        return g["geometry_msgs/msg/Pose"](
            position=g["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=g["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                          w=math.cos(yaw / 2)))

    compressed = encoding in ("jpeg", "png")
    itype = "sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image"
    with writer:
        cam = writer.add_connection(image_topic, itype, typestore=ts)
        for k, p in enumerate(panos):
            ns = T0 + k * S // 10
            if compressed:
                data = cv2.imencode("." + encoding, p[:, :, ::-1])[1].ravel()
                msg = T[itype](header=header(ns), format=encoding, data=data)
            else:
                img = {"rgb8": p, "bgr8": p[:, :, ::-1],
                       "mono8": cv2.cvtColor(p, cv2.COLOR_RGB2GRAY)}.get(encoding, p)
                img = np.ascontiguousarray(img)
                step = img.shape[1] * (1 if img.ndim == 2 else 3)
                msg = T[itype](header=header(ns), height=img.shape[0], width=img.shape[1],
                               encoding=encoding, is_bigendian=0, step=step, data=img.ravel())
            writer.write(cam, ns, ser(msg, itype))
        if odom is not None:
            con = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
            cov = np.zeros(36)
            tw = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0, y=0, z=0),
                                              angular=T["geometry_msgs/msg/Vector3"](x=0, y=0,
                                                                                    z=0))
            for ns, xyz in odom:
                msg = T["nav_msgs/msg/Odometry"](
                    header=header(ns), child_frame_id="b",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(*xyz), covariance=cov),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=cov))
                writer.write(con, ns, ser(msg, "nav_msgs/msg/Odometry"))
        if truth is not None:
            con = writer.add_connection("/truth", "geometry_msgs/msg/PoseStamped", typestore=ts)
            for ns, xyz in truth:
                msg = T["geometry_msgs/msg/PoseStamped"](header=header(ns), pose=pose(*xyz))
                writer.write(con, ns, ser(msg, "geometry_msgs/msg/PoseStamped"))
    return path


def _name(kind: str) -> str:
    return "b.bag" if kind == "ros1" else "b"


# --------------------------------------------------------------------------- reading


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "mono8", "png", "jpeg"])
def test_images_come_back_as_written(tmp_path, kind, encoding):
    panos = _panoramas(3)
    bag = _write_bag(tmp_path / _name(kind), kind, encoding, panos)
    frames = list(BagReader(bag, "/cam"))
    assert [f.t for f in frames] == pytest.approx([0.0, 0.1, 0.2])
    assert [f.stamp for f in frames] == [T0, T0 + S // 10, T0 + 2 * S // 10]
    for f, p in zip(frames, panos, strict=True):
        if encoding == "mono8":
            assert np.array_equal(f.panorama, cv2.cvtColor(p, cv2.COLOR_RGB2GRAY))
        elif encoding == "jpeg":  # lossy: close to the RGB panorama, far from its BGR swap
            err = np.abs(f.panorama.astype(int) - p).mean()
            assert f.panorama.shape == p.shape and err < 6.0
            assert err < np.abs(f.panorama.astype(int) - p[:, :, ::-1]).mean()
        else:  # rgb8, bgr8 and PNG: exactly the RGB panorama (bgr8 swapped back)
            assert np.array_equal(f.panorama, p)
        assert f.odom is None and f.truth is None


def test_poses_are_the_nearest_in_time(tmp_path):
    # images at 0.0, 0.1, 0.2 s; odometry at 0.04, 0.06 (nearer 0.1), 0.16 and 0.26 s
    odom = [(T0 + int(t * S), (t, 2 * t, 0.5)) for t in (0.04, 0.06, 0.16, 0.26)]
    truth = [(T0 + int(t * S), (10 + t, 0.0, -1.0)) for t in (0.0, 0.2)]
    bag = _write_bag(tmp_path / "b", "sqlite3", "rgb8", _panoramas(3), odom, truth)
    frames = list(BagReader(bag, "/cam", "/odom", "/truth"))
    assert [f.odom[0] for f in frames] == pytest.approx([0.04, 0.06, 0.16])  # by hand
    assert [f.odom[2] for f in frames] == pytest.approx([0.5] * 3)
    assert [f.truth[0] for f in frames] == pytest.approx([10.0, 10.0, 10.2])  # 0.1: tie, earlier
    assert [f.truth[2] for f in frames] == pytest.approx([-1.0] * 3)
    no_truth = list(BagReader(bag, "/cam", "/odom"))
    assert [f.truth for f in no_truth] == [f.odom for f in no_truth]  # recorded = odometry


def test_yaw_of_quaternion():
    for yaw in (-3.0, -1.0, 0.0, 0.7, 3.1):
        assert yaw_of_quaternion(0, 0, math.sin(yaw / 2), math.cos(yaw / 2)) == pytest.approx(yaw)
    # 90 deg about x (roll) then nothing about z: yaw 0
    assert yaw_of_quaternion(math.sin(math.pi / 4), 0, 0, math.cos(math.pi / 4)) == \
        pytest.approx(0.0, abs=1e-12)


# --------------------------------------------------------------------------- teaching


@pytest.mark.parametrize(("kind", "encoding"), [("ros1", "rgb8"), ("sqlite3", "jpeg"),
                                                ("mcap", "mono8")])
def test_teach_from_a_rosbags_bag(tmp_path, kind, encoding):
    panos = _panoramas(4)
    odom = [(T0 + k * S // 10, (0.3 * k, 0.0, 0.0)) for k in range(4)]
    bag = _write_bag(tmp_path / _name(kind), kind, encoding, panos, odom)
    r = runner.invoke(app, ["teach", "--from-bag", str(bag), "--image-topic", "/cam",
                            "--odom-topic", "/odom", "--map", str(tmp_path / "m.db"),
                            "--label-end", "end", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["images"] == 4 and out["nodes"][0] == 1 and out["world"] is None
    with TopoMap.open(tmp_path / "m.db", readonly=True) as m:
        nodes = m.nodes()
        meta = m.meta
    # first and last are always nodes; every node's poses are its image's odometry (exact)
    assert nodes[0].odom_pose == pytest.approx((0.0, 0.0, 0.0))
    assert nodes[-1].label == "end" and nodes[-1].odom_pose == pytest.approx((0.9, 0.0, 0.0))
    assert [n.gt_pose for n in nodes] == [n.odom_pose for n in nodes]  # no truth topic
    (entry,) = meta["bags"]
    assert entry["topics"] == {"image": "/cam", "odom": "/odom", "truth": None}
    assert entry["path"] == str(bag.resolve())
    times = dict(map(tuple, entry["node_times"]))
    for n in nodes:  # a node at x = 0.3 k was taken at k * 0.1 s
        assert times[n.id] == pytest.approx(n.odom_pose[0] / 3.0)
    assert (nodes[0].width, nodes[0].height) == (160, 40)


def test_teach_appends_a_second_bag(tmp_path):
    bag = _write_bag(tmp_path / "b", "sqlite3", "rgb8", _panoramas(2))
    teach_from_bag(bag, tmp_path / "m.db", "/cam")
    res = teach_from_bag(bag, tmp_path / "m.db", "/cam", append=True)
    assert res.route_id == 1
    with TopoMap.open(tmp_path / "m.db", readonly=True) as m:
        assert [b["route"] for b in m.meta["bags"]] == [0, 1]
        assert len(m) == 4


def test_ring_images_are_unwrapped(tmp_path):
    model = RingModel(cx=80.0, cy=70.0, r_inner=15.0, r_outer=60.0)
    panos = _panoramas(3)
    rings = [ring_from_panorama(p, model, (140, 160)) for p in panos]
    bag = _write_bag(tmp_path / "b", "sqlite3", "rgb8", rings)
    frames = list(BagReader(bag, "/cam", ring=model, panorama_size=(160, 40)))
    for f, p in zip(frames, panos, strict=True):
        assert f.panorama.shape == p.shape
        # the round trip through the ring blurs; it must look like its own panorama
        err = np.abs(f.panorama.astype(int) - p).mean()
        assert err < 0.5 * np.abs(f.panorama.astype(int) - panos[0][:, ::-1]).mean()


def test_estimate_ring_finds_the_ring():
    model = RingModel(cx=130.0, cy=118.0, r_inner=30.0, r_outer=100.0)
    rng = np.random.default_rng(0)
    images = [ring_from_panorama(rng.integers(0, 255, (60, 500), dtype=np.uint8), model,
                                 (240, 260)) for _ in range(5)]
    m = estimate_ring(images)
    assert (m.cx, m.cy) == pytest.approx((130.0, 118.0), abs=0.5)  # given above
    assert (m.r_inner, m.r_outer) == pytest.approx((30.0, 100.0), abs=1.5)
    with pytest.raises(InputError, match="at least 2"):
        estimate_ring(images[:1])
    with pytest.raises(InputError, match="identical"):
        estimate_ring([images[0], images[0]])


# --------------------------------------------------------------------------- bad bags


def _bad(tmp_path, bag, *extra):
    r = runner.invoke(app, ["teach", "--from-bag", str(bag), "--image-topic", "/cam",
                            "--map", str(tmp_path / "bad.db"), *extra])
    assert r.exit_code == ExitCode.BAD_INPUT, r.output
    assert not (tmp_path / "bad.db").exists()  # no map is left behind
    return " ".join(r.output.split())


def test_bad_bags_exit_2_and_list_the_topics(tmp_path):
    panos = _panoramas(2)
    odom = [(T0, (0.0, 0.0, 0.0))]
    bag = _write_bag(tmp_path / "b", "sqlite3", "rgb8", panos, odom, image_topic="/other")
    text = _bad(tmp_path, bag)  # missing image topic
    assert "/cam" in text and "/other (sensor_msgs/msg/Image, 2 messages)" in text
    assert "/odom (nav_msgs/msg/Odometry, 1 messages)" in text
    good = _write_bag(tmp_path / "c", "sqlite3", "rgb8", panos, odom)
    text = _bad(tmp_path, good, "--odom-topic", "/cam")  # an image topic is not odometry
    assert "nav_msgs/msg/Odometry" in text and "the bag has" in text
    enc = _write_bag(tmp_path / "e", "sqlite3", "rgba8", panos)  # unknown encoding
    assert "'rgba8'" in _bad(tmp_path, enc) and "rgb8" in _bad(tmp_path, enc)
    empty = _write_bag(tmp_path / "z", "sqlite3", "rgb8", [])
    text = _bad(tmp_path, empty)
    assert "got none" in text and "/cam (sensor_msgs/msg/Image, 0 messages)" in text
    text = _bad(tmp_path, tmp_path / "nothing.bag")
    assert "no such file" in text
    text = _bad(tmp_path, good, "--route", "0,0;1,0")  # two sources at once
    assert "--from-bag" in text and "--route" in text


def test_truncated_and_foreign_files_exit_2(tmp_path):
    panos = _panoramas(3)
    ros1 = _write_bag(tmp_path / "b.bag", "ros1", "rgb8", panos)
    data = ros1.read_bytes()
    ros1.write_bytes(data[: len(data) // 2])
    assert "b.bag" in _bad(tmp_path, ros1)
    ros2 = _write_bag(tmp_path / "r2", "sqlite3", "rgb8", panos)
    db3 = next(ros2.glob("*.db3"))
    db3.write_bytes(db3.read_bytes()[:3000])
    assert "r2" in _bad(tmp_path, ros2)
    foreign = tmp_path / "x.bag"
    foreign.write_text("not a bag")
    assert "x.bag" in _bad(tmp_path, foreign)
    with pytest.raises(InputError):
        bag_topics(foreign)


# --------------------------------------------------------------------------- simulated drives


@pytest.fixture(scope="module")
def office_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("rec") / "drive"
    r = runner.invoke(app, ["record", "route", "--world", "office", "--route",
                            "1.5,1.5;2.3,1.5", "--bag", str(bag), "--json"])
    assert r.exit_code == 0, r.output
    return bag, json.loads(r.stdout)


def test_record_route_writes_a_ros2_bag(office_bag):
    bag, out = office_bag
    topics = {t.topic: (t.msgtype, t.count) for t in bag_topics(bag)}
    n = out["frames"]
    assert topics == {"/camera/image_raw": ("sensor_msgs/msg/Image", n),
                      "/odom": ("nav_msgs/msg/Odometry", n),
                      "/ground_truth": ("nav_msgs/msg/Odometry", n)}
    # 0.8 m at <= 0.25 m/s at 5 Hz: at least 0.8 / 0.25 * 5 = 16 frames, plus the first
    assert n >= 17 and out["length_m"] == pytest.approx(0.8, abs=0.1)
    frames = list(BagReader(bag, "/camera/image_raw", "/odom", "/ground_truth"))
    assert [f.t for f in frames[:3]] == pytest.approx([0.0, 0.2, 0.4])  # the camera rate
    assert frames[0].panorama.shape == (172, 1014, 3)
    assert frames[0].odom == pytest.approx((0.0, 0.0, 0.0))  # odometry starts at the start
    assert frames[0].truth[:2] == pytest.approx((1.5, 1.5), abs=0.02)
    assert frames[-1].truth[:2] == pytest.approx((2.3, 1.5), abs=0.1)
    drift = math.dist(frames[-1].odom[:2], (frames[-1].truth[0] - 1.5, frames[-1].truth[1] - 1.5))
    assert 0.0 < drift < 0.1  # noisy odometry, but odometry


def test_teach_from_a_recorded_bag_records_the_world(office_bag, tmp_path):
    bag, out = office_bag
    r = runner.invoke(app, ["teach", "--from-bag", str(bag), "--image-topic", "/camera/image_raw",
                            "--odom-topic", "/odom", "--truth-topic", "/ground_truth",
                            "--map", str(tmp_path / "m.db"), "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    assert res["world"] == "office" and res["images"] == out["frames"]
    with TopoMap.open(tmp_path / "m.db", readonly=True) as m:
        nodes, meta = m.nodes(), m.meta
    assert meta["world"] == "office" and len(nodes) >= 2
    assert nodes[0].gt_pose[:2] == pytest.approx((1.5, 1.5), abs=0.02)
    assert nodes[-1].gt_pose[:2] == pytest.approx((2.3, 1.5), abs=0.1)
    assert nodes[-1].odom_pose[0] == pytest.approx(0.8, abs=0.1)


def test_record_ring_bag_and_find_its_ring(tmp_path):
    bag = tmp_path / "ring"
    r = runner.invoke(app, ["record", "route", "--world", "office", "--route", "1.5,1.5;1.9,1.5",
                            "--bag", str(bag), "--ring", "--compressed", "--json"])
    assert r.exit_code == 0, r.output
    topic = "/camera/image_raw/compressed"
    r = runner.invoke(app, ["bag", "ring", str(bag), "--image-topic", topic, "--json"])
    assert r.exit_code == 0, r.output
    ring = json.loads(r.stdout)
    # the simulated camera's ring: centre (239.5, 239.5), radii 50 and 230 (sim/bag_record.py)
    assert (ring["cx"], ring["cy"]) == pytest.approx((239.5, 239.5), abs=1.5)
    assert (ring["r_inner"], ring["r_outer"]) == pytest.approx((50, 230), abs=4)
    r = runner.invoke(app, ["teach", "--from-bag", str(bag), "--image-topic", topic,
                            "--ring", "239.5,239.5,50,230", "--map", str(tmp_path / "m.db"),
                            "--json"])
    assert r.exit_code == 0, r.output
    with TopoMap.open(tmp_path / "m.db", readonly=True) as m:
        assert (m.nodes()[0].width, m.nodes()[0].height) == (1014, 172)
        assert m.meta["bags"][0]["ring"]["r_outer"] == 230
    r = runner.invoke(app, ["teach", "--from-bag", str(bag), "--image-topic", topic,
                            "--ring", "1,2,30,20", "--map", str(tmp_path / "n.db")])
    assert r.exit_code == ExitCode.BAD_INPUT and "R_INNER" in r.output


def test_bag_info_lists_topics(office_bag):
    r = runner.invoke(app, ["bag", "info", str(office_bag[0]), "--json"])
    assert r.exit_code == 0, r.output
    assert {t["topic"] for t in json.loads(r.stdout)} == {"/camera/image_raw", "/odom",
                                                          "/ground_truth"}
