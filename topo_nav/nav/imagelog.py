"""Teach from a recorded panorama sequence (a real robot's log) instead of a live drive.

A log folder holds the panoramas as image files (PNG, JPEG, PGM, ...), taken in file-name order,
and optionally ``poses.csv`` with columns ``file,x,y,theta`` giving each image's odometry pose
[m, m, rad] (rows for images not in the folder are an error; images without a row get none).
The same :class:`topo_nav.nav.teach.Teacher` as in simulation decides the keyframes, so a map taught
from a log and one taught live follow the same rules.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2

from topo_nav.errors import DatabaseError
from topo_nav.nav.map import TopoMap
from topo_nav.nav.teach import Teacher, TeachParams

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".pgm", ".ppm", ".bmp", ".tif", ".tiff")

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class LogTeachResult:
    """Summary of a map taught from images.

    Attributes:
        map_path: the map written.
        images: panoramas read.
        nodes: ids of the nodes written, in order.
        closures: (new node, existing node) loop-closure edges added.
    """

    map_path: Path
    images: int
    nodes: tuple[int, ...]
    closures: tuple[tuple[int, int], ...]


def log_images(folder: str | Path) -> list[Path]:
    """The panoramas of a log folder, in file-name order.

    Raises:
        DatabaseError: not a folder, or no image in it.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DatabaseError(f"{folder}: expected a folder of panoramas, got no such folder")
    files = sorted(f for f in folder.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise DatabaseError(f"{folder}: expected panorama images ({', '.join(IMAGE_SUFFIXES)}), "
                            "found none")
    return files


def read_log_poses(folder: Path, files: list[Path]) -> dict[str, Pose]:
    """``poses.csv`` of a log folder, {file name: (x, y, theta)}; {} when there is none."""
    path = folder / "poses.csv"
    if not path.exists():
        return {}
    names = {f.name for f in files}
    poses: dict[str, Pose] = {}
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None or not {"file", "x", "y", "theta"} <= set(reader.fieldnames):
            raise DatabaseError(f"{path}: expected columns file,x,y,theta, got {reader.fieldnames}")
        for k, row in enumerate(reader, start=2):
            if row["file"] not in names:
                raise DatabaseError(f"{path}:{k}: no image {row['file']!r} in {folder}")
            try:
                poses[row["file"]] = (float(row["x"]), float(row["y"]), float(row["theta"]))
            except ValueError:
                raise DatabaseError(f"{path}:{k}: expected numbers x,y,theta, got {row}") from None
    return poses


def teach_from_images(
    folder: str | Path,
    map_path: str | Path,
    *,
    append: bool = False,
    label_start: str | None = None,
    label_end: str | None = None,
    params: TeachParams | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> LogTeachResult:
    """Build (or extend) a map from a recorded panorama sequence.

    Args:
        folder: the log folder (see the module docstring).
        map_path: the map; created unless ``append``.
        append: add the sequence as a new route of an existing map.
        label_start, label_end: labels of the first and last nodes.
        params: keyframe and loop-closure thresholds.
        progress: ``progress(done, total, label)``.

    Raises:
        DatabaseError: a bad folder, unreadable image, mixed sizes or a bad poses.csv.
        MapFileError: the map cannot be created or opened.
    """
    folder = Path(folder)
    files = log_images(folder)
    poses = read_log_poses(folder, files)
    first = cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED)
    if first is None:
        raise DatabaseError(f"{files[0]}: not a readable image")
    shape = first.shape
    meta = {"source": str(folder), "camera": {"model": "cylindrical", "width": shape[1],
                                              "height": shape[0]}}
    topomap = TopoMap.open(map_path) if append else TopoMap.create(map_path, meta)
    nodes: list[int] = []
    closures: list[tuple[int, int]] = []
    with topomap:
        teacher = Teacher(topomap, params)
        teacher.start_route()
        for k, f in enumerate(files):
            img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise DatabaseError(f"{f}: not a readable image")
            if img.shape != shape:
                raise DatabaseError(f"{f}: expected an image of shape {shape} like "
                                    f"{files[0].name}, got {img.shape}")
            if img.ndim == 3:
                img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
            last = k == len(files) - 1
            label = label_start if k == 0 else (label_end if last else None)
            ev = teacher.observe(img, poses.get(f.name), force=k == 0 or last, label=label)
            if ev.node is not None and not ev.moved:
                nodes.append(ev.node)
                closures.extend((ev.node, c) for c in ev.closures)
            if progress is not None:
                progress(k + 1, len(files), f"{len(nodes)} nodes")
    return LogTeachResult(Path(map_path), len(files), tuple(nodes), tuple(closures))
