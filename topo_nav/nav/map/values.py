"""The map's values: storage parameters, nodes, node summaries and edges (frozen dataclasses).

Also the checks of the small values a caller passes in (a pose, a label), so that every
writer of the map rejects them with the same message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from topo_nav.checks import COUNT, POSITIVE_COUNT, check_fields
from topo_nav.errors import InputError
from topo_nav.homing.features import Features
from topo_nav.nav.map.codec import decode_png

__all__ = [
    "Edge",
    "MapParams",
    "Node",
    "NodeInfo",
    "Pose",
    "check_label",
    "check_node_id",
    "check_pose",
    "edge_pair",
]


@dataclass(frozen=True)
class MapParams:
    """How keyframes are stored; written into the map's meta table at creation.

    Attributes:
        max_features: keep at most this many features per keyframe, the strongest by SIFT
            response; 0 keeps all. 200 keeps a 1014x172 keyframe at about 41 KB on disk
            (target 48 KB) and still gives ~150 inliers against a perturbed view; the
            measurements behind the choice are in ``docs/map-format.md``.
        thumbnail_width: stored grey thumbnail width [px].
        thumbnail_height: stored grey thumbnail height [px].
    """

    max_features: int = 200
    thumbnail_width: int = 254
    thumbnail_height: int = 43

    def __post_init__(self) -> None:
        check_fields(self, max_features=COUNT)
        check_fields(self, thumbnail_width=POSITIVE_COUNT, thumbnail_height=POSITIVE_COUNT)


Pose = tuple[float, float, float]
"""(x [m], y [m], theta [rad])."""


@dataclass(frozen=True)
class NodeInfo:
    """A node without its arrays (cheap to list for every node).

    Attributes:
        id: node id.
        label: unique name or None.
        created: ISO 8601 UTC time the node was written.
        route: id of the taught route the node belongs to, or None.
        width: panorama width W [px] of the keyframe.
        height: panorama height H [px] of the keyframe.
        n_features: features stored.
        odom_pose: (x [m], y [m], theta [rad]) in the odometry frame, or None.
        gt_pose: ground-truth (x [m], y [m], theta [rad]) -- evaluation only, or None.
    """

    id: int
    label: str | None
    created: str
    route: int | None
    width: int
    height: int
    n_features: int
    odom_pose: Pose | None
    gt_pose: Pose | None

    @classmethod
    def from_row(cls, row: tuple[Any, ...]) -> NodeInfo:
        """The node of a ``nodes`` row of :data:`~topo_nav.nav.map.schema.INFO_COLS`."""
        odom = None if row[7] is None else (float(row[7]), float(row[8]), float(row[9]))
        gt = None if row[10] is None else (float(row[10]), float(row[11]), float(row[12]))
        return cls(
            id=int(row[0]),
            label=row[1],
            created=row[2],
            route=row[3],
            width=int(row[4]),
            height=int(row[5]),
            n_features=int(row[6]),
            odom_pose=odom,
            gt_pose=gt,
        )


@dataclass(frozen=True, eq=False)
class Node:
    """One keyframe of the map.

    Attributes:
        info: id, label, poses and counts (:class:`NodeInfo`).
        features: the stored keyframe features (at most ``MapParams.max_features``).
        thumbnail: PNG bytes of the grey thumbnail; :meth:`thumbnail_image` decodes them.
        descriptor: (G,) float32 global appearance descriptor, or None if none was stored.
    """

    info: NodeInfo
    features: Features
    thumbnail: bytes
    descriptor: NDArray[np.float32] | None

    @property
    def id(self) -> int:
        return self.info.id

    @property
    def label(self) -> str | None:
        return self.info.label

    def thumbnail_image(self) -> NDArray[np.uint8]:
        """The thumbnail decoded: (h, w) uint8 grey."""
        return decode_png(self.thumbnail, f"node {self.id}")


@dataclass(frozen=True)
class Edge:
    """An undirected edge; ``a < b``.

    Attributes:
        a: smaller node id.
        b: larger node id.
        cost: planning cost (e.g. travelled distance [m] or time [s]; the teacher decides).
        kind: ``'route'`` (taught consecutively) or ``'loop_closure'``.
        traversals: attempts recorded by :meth:`TopoMap.record_traversal`.
        failures: failed attempts among them.
        timed: successful attempts whose duration was recorded.
        mean_time: mean duration of the timed successful attempts [s], or None.
        blocked: True if the planner must leave the edge out.
    """

    a: int
    b: int
    cost: float
    kind: str
    traversals: int
    failures: int
    timed: int
    mean_time: float | None
    blocked: bool

    @classmethod
    def from_row(cls, row: tuple[Any, ...]) -> Edge:
        """The edge of an ``edges`` row of :data:`~topo_nav.nav.map.schema.EDGE_COLS`."""
        return cls(
            a=int(row[0]),
            b=int(row[1]),
            cost=float(row[2]),
            kind=row[3],
            traversals=int(row[4]),
            failures=int(row[5]),
            timed=int(row[6]),
            mean_time=None if row[7] is None else float(row[7]),
            blocked=bool(row[8]),
        )


def check_pose(name: str, pose: Any) -> Pose | None:
    """``pose`` as three finite floats (None stays None).

    Raises:
        InputError: not three finite numbers; the message names ``name``.
    """
    if pose is None:
        return None
    try:
        values = tuple(float(v) for v in pose)
    except (TypeError, ValueError):
        raise InputError(f"expected {name} as (x, y, theta) numbers, got {pose!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(f"expected {name} as 3 finite numbers (x, y, theta), got {pose!r}")
    return values  # type: ignore[return-value]


def check_label(label: Any) -> str:
    """A node label: a non-empty string that is not a number (numbers are node ids).

    Raises:
        InputError: an empty or numeric label, or not a string.
    """
    if not isinstance(label, str) or not label.strip():
        raise InputError(f"expected a label as a non-empty string, got {label!r}")
    if label.strip().lstrip("+-").isdigit():
        raise InputError(
            f"expected a label that is not a number (numbers are node ids), got {label!r}"
        )
    return label


def check_node_id(node_id: Any) -> int:
    """A node id as an int (numpy integers accepted, bools not).

    Raises:
        InputError: not an integer.
    """
    if isinstance(node_id, bool) or not isinstance(node_id, int | np.integer):
        raise InputError(f"expected a node id as an int, got {node_id!r}")
    return int(node_id)


def edge_pair(a: Any, b: Any) -> tuple[int, int]:
    """The key ``(smaller id, larger id)`` of the undirected edge between ``a`` and ``b``.

    Raises:
        InputError: an id that is not an integer, or ``a == b``.
    """
    for v in (a, b):
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            raise InputError(f"expected node ids as ints, got {v!r}")
    a, b = int(a), int(b)
    if a == b:
        raise InputError(f"expected an edge between two different nodes, got {a} -- {b}")
    return (a, b) if a < b else (b, a)
