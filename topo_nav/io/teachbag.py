"""Teach from a ROS bag: the bag's images through the same :class:`~topo_nav.nav.teach.Teacher`
as a live drive, each node with the odometry and recorded poses nearest in time.

The map records where it came from in its meta table: ``bags``, one entry per route taught
from a bag (the bag's path, the topics, the ring model if any, and each node's time in the bag
[s]); ``world`` when the bag names the simulated world it was recorded in (``topo-nav record
route --bag``) or the caller gives one. ``docs/bags.md`` has the details.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from topo_nav.homing.panorama import RingModel
from topo_nav.io.bag import BagFrame, BagReader, bag_custom_data
from topo_nav.nav.map import TopoMap
from topo_nav.nav.teach import Teacher, TeachEvent, TeachParams

__all__ = ["BagTeachResult", "teach_from_bag"]

#: ``custom_data`` key of a ROS 2 bag naming the simulated world it was recorded in.
WORLD_KEY = "topo_nav.world"


@dataclass(frozen=True)
class BagTeachResult:
    """Summary of a map taught from a bag.

    Attributes:
        map_path: the map written.
        images: images read.
        nodes: ids of the nodes written, in order.
        node_times: each node's time in the bag since its first image [s].
        closures: (new node, existing node) loop-closure edges added.
        route_id: id of the route in the map.
        world: the world recorded in the map, or None.
        read_time: wall time spent reading and decoding the bag [s] (SIFT and the map not
            included).
    """

    map_path: Path
    images: int
    nodes: tuple[int, ...]
    node_times: tuple[float, ...]
    closures: tuple[tuple[int, int], ...]
    route_id: int
    world: str | None
    read_time: float


def teach_from_bag(
    bag: str | Path,
    map_path: str | Path,
    image_topic: str,
    odom_topic: str | None = None,
    truth_topic: str | None = None,
    *,
    ring: RingModel | None = None,
    panorama_size: tuple[int, int] = (1014, 172),
    world: str | None = None,
    append: bool = False,
    label_start: str | None = None,
    label_end: str | None = None,
    params: TeachParams | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    observer: Callable[[BagFrame, TeachEvent], None] | None = None,
) -> BagTeachResult:
    """Build (or extend) a map from the images of a ROS bag.

    Args:
        bag: ROS 1 ``.bag`` file or ROS 2 bag folder (sqlite3, MCAP).
        map_path: the map; created unless ``append``.
        image_topic, odom_topic, truth_topic: see :class:`topo_nav.io.bag.BagReader`.
        ring: unwrap the images with this ring model; panorama_size: (W, H) [px] then.
        world: the simulated world to record in the map (default: the one the bag names).
        append: add the bag as a new route of an existing map.
        label_start, label_end: labels of the first and last nodes.
        params: keyframe and loop-closure thresholds.
        progress: ``progress(done, total, label)`` per image.
        observer: called with every frame and what it did to the map (a Rerun log).

    Raises:
        InputError: a bad bag (the message lists its topics).
        MapFileError: the map cannot be created or opened.
    """
    import time

    reader = BagReader(bag, image_topic, odom_topic, truth_topic, ring=ring,
                       panorama_size=panorama_size)
    world = world or bag_custom_data(bag).get(WORLD_KEY)
    entry = {"path": str(Path(bag).resolve()), "topics": {"image": image_topic,
             "odom": odom_topic, "truth": truth_topic},
             "ring": None if ring is None else asdict(ring), "node_times": []}
    nodes: list[int] = []
    times: list[float] = []
    closures: list[tuple[int, int]] = []
    read_time, k = 0.0, 0
    topomap = TopoMap.open(map_path) if append else None
    frames = iter(reader)
    t0 = time.perf_counter()
    frame = next(frames)  # the first image: its size goes in the map's camera meta
    read_time += time.perf_counter() - t0
    if topomap is None:
        h, w = frame.panorama.shape[:2]
        meta = {"source": str(bag), "camera": {"model": "cylindrical", "width": w, "height": h}}
        topomap = TopoMap.create(map_path, {**meta, **({"world": world} if world else {})})
    with topomap:
        teacher = Teacher(topomap, params)
        route = teacher.start_route()
        entry["route"] = route
        while frame is not None:
            t0 = time.perf_counter()
            nxt = next(frames, None)  # read ahead: the last image is forced to be a node
            read_time += time.perf_counter() - t0
            last = nxt is None
            label = label_start if k == 0 else (label_end if last else None)
            ev = teacher.observe(frame.panorama, frame.odom, frame.truth, force=k == 0 or last,
                                 label=label)
            if ev.moved:  # the end went into the last node: its time is the end's
                times[-1] = round(frame.t, 6)
            elif ev.node is not None:
                nodes.append(ev.node)
                times.append(round(frame.t, 6))
                closures.extend((ev.node, c) for c in ev.closures)
            if observer is not None:
                observer(frame, ev)
            k += 1
            if progress is not None:
                progress(k, len(reader), f"{len(nodes)} nodes")
            frame = nxt
        entry["node_times"] = [[n, t] for n, t in zip(nodes, times, strict=True)]
        topomap.set_meta("bags", [*topomap.meta.get("bags", []), entry])
        if world and "world" not in topomap.meta:
            topomap.set_meta("world", world)
        world = topomap.meta.get("world")
    return BagTeachResult(Path(map_path), k, tuple(nodes), tuple(times), tuple(closures), route,
                          world, read_time)
