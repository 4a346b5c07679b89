"""Read ROS bags: a stream of (time, panorama, odometry pose, recorded pose) for teaching.

ROS 1 ``.bag`` files and ROS 2 bag folders (sqlite3 and MCAP storage) are read with
``rosbags`` (:class:`rosbags.highlevel.AnyReader`, no ROS installation needed) and the images
decoded with ``rosbags-image``. Both are imported inside the functions: ``topo_nav`` imports
without them.

- Images: ``sensor_msgs/Image`` in ``mono8``, ``rgb8`` or ``bgr8``, and
  ``sensor_msgs/CompressedImage`` (JPEG, PNG). A colour image becomes an RGB panorama (the
  project's convention), a grey one stays (H, W). With a :class:`RingModel` each image is a raw
  catadioptric ring image, unwrapped with tables built once (:func:`make_unwrap_tables`).
- Time: the image's header stamp, or its bag time when the stamp is 0 [s].
- Odometry pose: ``nav_msgs/Odometry`` on the odometry topic nearest in time to the image
  (x, y and the yaw of the orientation quaternion).
- Recorded pose: the truth topic's message nearest in time (``nav_msgs/Odometry``,
  ``geometry_msgs/PoseStamped`` or ``PoseWithCovarianceStamped``); without a truth topic the
  odometry pose.

A bad bag (missing, not a bag, truncated, empty topic, unknown encoding, a topic it does not
have) raises :class:`~topo_nav.errors.InputError` whose message lists the topics the bag has.
Format and options: ``docs/bags.md``.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import DependencyNotInstalled, InputError
from topo_nav.homing.panorama import RingModel, make_unwrap_tables, unwrap

__all__ = [
    "IMAGE_ENCODINGS",
    "IMAGE_TYPES",
    "POSE_TYPES",
    "BagFrame",
    "BagReader",
    "TopicInfo",
    "bag_custom_data",
    "bag_topics",
    "yaw_of_quaternion",
]

Pose = tuple[float, float, float]

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
"""Message types an image topic may have (ROS 2 names; ROS 1 bags map to them)."""
IMAGE_ENCODINGS = ("mono8", "rgb8", "bgr8")
"""Encodings of ``sensor_msgs/Image`` read."""
ODOM_TYPE = "nav_msgs/msg/Odometry"
POSE_TYPES = (ODOM_TYPE, "geometry_msgs/msg/PoseStamped",
              "geometry_msgs/msg/PoseWithCovarianceStamped")
"""Message types a truth topic may have."""


def _rosbags():
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - a dependency of the package
        raise DependencyNotInstalled("reading bags needs rosbags: pip install rosbags "
                                     "rosbags-image") from None
    return AnyReader, get_typestore(Stores.LATEST)


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: name, message type, number of messages."""

    topic: str
    msgtype: str
    count: int

    def __str__(self) -> str:
        return f"{self.topic} ({self.msgtype}, {self.count} messages)"


@dataclass(frozen=True)
class BagFrame:
    """One image of a bag with its poses.

    Attributes:
        t: time of the image since the bag's first image [s].
        stamp: the image's absolute time (header stamp, else bag time) [ns].
        panorama: (H, W) or (H, W, 3) uint8, RGB (unwrapped when a ring model was given).
        odom: odometry pose (x [m], y [m], theta [rad]) nearest in time, or None.
        truth: recorded pose (truth topic, else odometry), or None.
    """

    t: float
    stamp: int
    panorama: NDArray[np.uint8]
    odom: Pose | None
    truth: Pose | None


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] (rotation about z) of a unit quaternion, in [-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _pose_of(msg: Any) -> Pose:
    """(x, y, yaw) of an Odometry, PoseStamped or PoseWithCovarianceStamped message."""
    pose = msg.pose
    pose = getattr(pose, "pose", pose)  # Odometry and ...WithCovariance...: pose.pose
    p, q = pose.position, pose.orientation
    return float(p.x), float(p.y), yaw_of_quaternion(q.x, q.y, q.z, q.w)


def _stamp(msg: Any, bag_time: int) -> int:
    header = getattr(msg, "header", None)
    if header is None:
        return bag_time
    ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return ns if ns > 0 else bag_time


class _Track:
    """Poses of one topic sorted by time, looked up nearest in time."""

    def __init__(self, stamps: list[int], poses: list[Pose]) -> None:
        order = np.argsort(stamps, kind="stable")
        self.stamps = [stamps[i] for i in order]
        self.poses = [poses[i] for i in order]

    def nearest(self, stamp: int) -> Pose:
        k = bisect.bisect_left(self.stamps, stamp)
        after = k < len(self.stamps)
        if not after or (k > 0 and stamp - self.stamps[k - 1] <= self.stamps[k] - stamp):
            k -= 1
        return self.poses[k]


class BagReader:
    """Images of one topic of a ROS bag, with the poses nearest in time.

    Args:
        path: a ROS 1 ``.bag`` file or a ROS 2 bag folder (sqlite3 or MCAP).
        image_topic: ``sensor_msgs/Image`` or ``CompressedImage`` topic.
        odom_topic: ``nav_msgs/Odometry`` topic, or None.
        truth_topic: recorded-pose topic (``Odometry``, ``PoseStamped``,
            ``PoseWithCovarianceStamped``), or None.
        ring: unwrap each image as a catadioptric ring image with this model, or None.
        panorama_size: (W, H) of the unwrapped panorama [px] (with ``ring`` only).

    Raises:
        InputError: the bag cannot be read, a topic is missing or of the wrong type, or the
            image topic is empty; the message lists the topics the bag has.

    Iterate for :class:`BagFrame` values (the odometry and truth topics are read first, they are
    small; images one at a time). ``len()`` is the number of images.
    """

    def __init__(
        self,
        path: str | Path,
        image_topic: str,
        odom_topic: str | None = None,
        truth_topic: str | None = None,
        *,
        ring: RingModel | None = None,
        panorama_size: tuple[int, int] = (1014, 172),
    ) -> None:
        self.path = Path(path)
        self.image_topic, self.odom_topic, self.truth_topic = image_topic, odom_topic, truth_topic
        self.ring, self.panorama_size = ring, panorama_size
        if not self.path.exists():
            raise InputError(f"{self.path}: expected a ROS 1 .bag file or a ROS 2 bag folder, "
                             "got no such file or folder")
        self.topics = bag_topics(self.path)
        self._check_topic("image", image_topic, IMAGE_TYPES)
        if odom_topic is not None:
            self._check_topic("odometry", odom_topic, (ODOM_TYPE,))
        if truth_topic is not None:
            self._check_topic("truth", truth_topic, POSE_TYPES)
        self.count = next(t.count for t in self.topics if t.topic == image_topic)
        if self.count == 0:
            raise InputError(f"{self.path}: expected images on {image_topic}, got none; "
                             f"{self.listing()}")
        self._odom = self._track(odom_topic) if odom_topic else None
        self._truth = self._track(truth_topic) if truth_topic else None
        self._tables = None

    def listing(self) -> str:
        """'the bag has: topic (type, n messages), ...' for error messages."""
        return "the bag has: " + (", ".join(map(str, self.topics)) or "no topics")

    def _check_topic(self, what: str, topic: str, types: tuple[str, ...]) -> None:
        found = next((t for t in self.topics if t.topic == topic), None)
        if found is None:
            raise InputError(f"{self.path}: expected the {what} topic {topic}, got no such "
                             f"topic; {self.listing()}")
        if found.msgtype not in types:
            raise InputError(f"{self.path}: expected the {what} topic {topic} of type "
                             f"{' or '.join(types)}, got {found.msgtype}; {self.listing()}")

    def __len__(self) -> int:
        return self.count

    def _messages(self, topic: str) -> Iterator[tuple[int, Any]]:
        any_reader, typestore = _rosbags()
        try:
            with any_reader([self.path], default_typestore=typestore) as reader:
                cons = [c for c in reader.connections if c.topic == topic]
                for con, bag_time, raw in reader.messages(connections=cons):
                    msg = reader.deserialize(raw, con.msgtype)
                    yield _stamp(msg, bag_time), msg
        except InputError:
            raise
        except Exception as e:  # rosbags' reader and deserializer errors: a damaged bag
            raise InputError(f"{self.path}: cannot read {topic} ({type(e).__name__}: {e}); "
                             f"{self.listing()}") from None

    def _track(self, topic: str) -> _Track | None:
        stamps, poses = [], []
        for stamp, msg in self._messages(topic):
            stamps.append(stamp)
            poses.append(_pose_of(msg))
        return _Track(stamps, poses) if stamps else None

    def decode(self, msg: Any) -> NDArray[np.uint8]:
        """The panorama of one image message (unwrapped with the ring model, if any)."""
        import cv2
        from rosbags.image import message_to_cvimage

        encoding = getattr(msg, "encoding", None)
        if encoding is not None and encoding not in IMAGE_ENCODINGS:
            raise InputError(f"{self.path}: {self.image_topic}: expected an image encoding in "
                             f"{IMAGE_ENCODINGS}, got {encoding!r}; {self.listing()}")
        try:
            img = message_to_cvimage(msg)
        except Exception as e:  # a corrupt image (rosbags-image and cv2 errors)
            raise InputError(f"{self.path}: {self.image_topic}: cannot decode an image "
                             f"({type(e).__name__}: {e})") from None
        if img is None or img.dtype != np.uint8 or img.ndim not in (2, 3):
            raise InputError(f"{self.path}: {self.image_topic}: expected a uint8 mono or "
                             f"colour image, got {getattr(img, 'dtype', None)}")
        if img.ndim == 3 and img.shape[2] == 1:
            img = img[:, :, 0]
        elif img.ndim == 3 and encoding != "rgb8":  # bgr8, and compressed images decode to BGR
            img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB)
        img = np.ascontiguousarray(img)
        if self.ring is None:
            return img
        if self._tables is None or self._tables.source_shape != img.shape[:2]:
            self._tables = make_unwrap_tables(self.ring, *self.panorama_size, img.shape[:2])
        return unwrap(img, self._tables)

    def __iter__(self) -> Iterator[BagFrame]:
        first: int | None = None
        for stamp, msg in self._messages(self.image_topic):
            first = stamp if first is None else first
            odom = self._odom.nearest(stamp) if self._odom is not None else None
            truth = self._truth.nearest(stamp) if self._truth is not None else odom
            yield BagFrame((stamp - first) / 1e9, stamp, self.decode(msg), odom, truth)

    def raw_images(self, n: int) -> list[NDArray[np.uint8]]:
        """The first ``n`` images as decoded, before any unwrap (for :func:`estimate_ring`)."""
        ring, self.ring = self.ring, None
        try:
            out = []
            for _, msg in self._messages(self.image_topic):
                out.append(self.decode(msg))
                if len(out) >= n:
                    break
            return out
        finally:
            self.ring = ring


def bag_topics(path: str | Path) -> list[TopicInfo]:
    """The topics of a bag, sorted by name.

    Raises:
        InputError: missing, not a ROS 1 or ROS 2 bag, or damaged.
    """
    path = Path(path)
    any_reader, typestore = _rosbags()
    try:
        with any_reader([path], default_typestore=typestore) as reader:
            counts: dict[tuple[str, str], int] = {}
            for c in reader.connections:
                key = (c.topic, c.msgtype)
                counts[key] = counts.get(key, 0) + c.msgcount
    except Exception as e:  # AnyReaderError and the storage readers' errors
        kind = "a ROS 2 bag folder" if path.is_dir() else "a ROS 1 .bag file"
        raise InputError(f"{path}: expected {kind} that rosbags can read, got "
                         f"{type(e).__name__}: {' '.join(str(e).split())}") from None
    return [TopicInfo(t, m, n) for (t, m), n in sorted(counts.items())]


def bag_custom_data(path: str | Path) -> dict[str, str]:
    """The ``custom_data`` of a ROS 2 bag's ``metadata.yaml`` ({} for ROS 1 bags or none)."""
    meta = Path(path) / "metadata.yaml"
    if not meta.is_file():
        return {}
    from ruamel.yaml import YAML  # rosbags' own YAML reader

    try:
        data = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
        custom = data["rosbag2_bagfile_information"].get("custom_data") or {}
    except Exception:  # a damaged metadata.yaml: the reader reports it
        return {}
    return {str(k): str(v) for k, v in custom.items()}
