"""Image databases on a grid: panoramas named ``<i>_<j>.png`` with their poses (Vardy's layout).

A database is a folder (the full reference is ``docs/database-format.md``)::

    db/
      meta.json          world spec, seed, grid, spacing, origin, camera size, options, version
      poses.csv          i,j,x,y,theta   one row per image  [m, m, rad]
      0_0.png 0_1.png .. unwrapped panoramas in the project's column convention
      depth/             optional: 16-bit PNG distance panoramas [mm] of the same cells (the
        0_0.png ..         oracle of the homing evaluation; ``record grid --depth``)
      current/           optional: the *current views* of the same cells (other people's
        poses.csv          positions, other lighting or other random headings); without it the
        0_0.png ..         snapshot images double as current views, as in Vardy's databases

The original Bielefeld databases (``<i>_<j>.pgm``, no poses file) load too: cell ``(i, j)`` is at
``(0.3 i, 0.3 j)`` [m] with heading 0, the 30 cm grid those databases were recorded on.

Images are read lazily (and cached) by :meth:`ImageDatabase.image`; :func:`load_database` checks
the whole folder up front from the PNG/PGM headers alone, so a wrong folder fails at once with a
:class:`~topo_nav.errors.DatabaseError` that names the folder and the problem.
"""

from __future__ import annotations

import csv
import json
import math
import re
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import DatabaseError

__all__ = [
    "BIELEFELD_SPACING",
    "CURRENT_DIR",
    "DEPTH_DIR",
    "DEPTH_UNIT",
    "POSE_FIELDS",
    "ImageDatabase",
    "cell_name",
    "load_database",
    "read_poses",
    "write_poses",
]

BIELEFELD_SPACING = 0.3
"""Grid spacing of the original Bielefeld databases [m]."""

CURRENT_DIR = "current"
"""Name of the optional sub-folder holding the current views."""

DEPTH_DIR = "depth"
"""Name of the optional sub-folder (of a set) holding the distance panoramas."""

DEPTH_UNIT = 0.001
"""Metres per unit of a distance panorama's 16-bit value (millimetres; 65.535 m at most)."""

POSE_FIELDS = ("i", "j", "x", "y", "theta")
"""Header of ``poses.csv``."""

_NAME = re.compile(r"^(\d+)_(\d+)\.(png|pgm)$", re.IGNORECASE)
_MAX_LISTED = 5  # cells named in an error message before "..."

Cell = tuple[int, int]
Pose = tuple[float, float, float]


def cell_name(cell: Cell) -> str:
    """The file stem of a cell, ``"<i>_<j>"``."""
    return f"{cell[0]}_{cell[1]}"


def _listing(cells: list[Cell]) -> str:
    names = [cell_name(c) for c in sorted(cells)]
    more = ", ..." if len(names) > _MAX_LISTED else ""
    return ", ".join(names[:_MAX_LISTED]) + more


# --------------------------------------------------------------------------- image headers


def _png_header(data: bytes) -> tuple[int, int, int] | None:
    """(height, width, channels) from a PNG's IHDR chunk, or None if not a PNG."""
    if len(data) < 26 or data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", data[16:24])
    channels = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}.get(data[25], 0)
    return height, width, channels


def _pgm_header(data: bytes) -> tuple[int, int, int] | None:
    """(height, width, 1) from a binary or ASCII PGM header, or None if not a PGM."""
    if data[:2] not in (b"P5", b"P2"):
        return None
    tokens: list[bytes] = []
    for line in data[2:].splitlines():
        tokens.extend(line.split(b"#", 1)[0].split())
        if len(tokens) >= 2:
            break
    try:
        return int(tokens[1]), int(tokens[0]), 1
    except (IndexError, ValueError):
        return None


def _image_shape(path: Path) -> tuple[int, int, int]:
    """(height, width, channels) of an image file, from its header when it can."""
    with path.open("rb") as f:
        head = f.read(512)
    shape = _png_header(head) or _pgm_header(head)
    if shape is not None:
        return shape
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DatabaseError(f"{path}: not a readable PNG/PGM image")
    return img.shape[0], img.shape[1], 1 if img.ndim == 2 else img.shape[2]


# --------------------------------------------------------------------------- poses.csv


def write_poses(path: str | Path, poses: Mapping[Cell, Pose]) -> None:
    """Write ``poses.csv`` (header ``i,j,x,y,theta``; x, y [m], theta [rad]), sorted by cell."""
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(POSE_FIELDS)
        for (i, j), (x, y, th) in sorted(poses.items()):
            w.writerow((i, j, repr(float(x)), repr(float(y)), repr(float(th))))


def read_poses(path: str | Path) -> dict[Cell, Pose]:
    """Read ``poses.csv`` into ``{(i, j): (x [m], y [m], theta [rad])}``.

    Raises:
        DatabaseError: wrong header, a malformed or non-finite value, or a cell listed twice.
    """
    path = Path(path)
    poses: dict[Cell, Pose] = {}
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != POSE_FIELDS:
            raise DatabaseError(
                f"{path}: expected the header {','.join(POSE_FIELDS)}, got {header}"
            )
        for lineno, row in enumerate(reader, start=2):
            if not row or all(not v.strip() for v in row):
                continue
            if len(row) != len(POSE_FIELDS):
                raise DatabaseError(
                    f"{path}: line {lineno}: expected {len(POSE_FIELDS)} fields, got {len(row)}"
                )
            try:
                cell = (int(row[0]), int(row[1]))
                pose = (float(row[2]), float(row[3]), float(row[4]))
            except ValueError:
                raise DatabaseError(f"{path}: line {lineno}: not numbers: {row}") from None
            if not all(math.isfinite(v) for v in pose):
                raise DatabaseError(f"{path}: line {lineno}: non-finite pose {pose}")
            if cell in poses:
                raise DatabaseError(f"{path}: line {lineno}: cell {cell_name(cell)} listed twice")
            poses[cell] = pose
    return poses


# --------------------------------------------------------------------------- the database


@dataclass(frozen=True, eq=False)
class ImageDatabase:
    """A grid of panoramas with their poses.

    Attributes:
        path: the folder.
        files: ``{(i, j): image file}`` for every recorded cell.
        poses: ``{(i, j): (x [m], y [m], theta [rad])}`` world pose of each image.
        spacing: grid spacing [m].
        shape: (H, W) or (H, W, 3) of every image [px].
        metadata: the contents of ``meta.json`` (``{}`` for a Bielefeld folder).
        kind: ``"topo-nav"`` or ``"bielefeld"``.
        current: the current-view set from ``current/`` (same cells, other conditions), or None.
        depth_files: ``{(i, j): distance panorama file}`` from ``depth/`` (every cell), or None
            when the set has no distances.
    """

    path: Path
    files: Mapping[Cell, Path]
    poses: Mapping[Cell, Pose]
    spacing: float
    shape: tuple[int, ...]
    metadata: Mapping[str, Any] = field(default_factory=dict)
    kind: str = "topo-nav"
    current: ImageDatabase | None = None
    depth_files: Mapping[Cell, Path] | None = None
    _cache: dict[Cell, NDArray[np.uint8]] = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        """The folder name (a label for tables)."""
        return self.path.name

    def cells(self) -> list[Cell]:
        """Every recorded cell, sorted by (i, j)."""
        return sorted(self.files)

    def __len__(self) -> int:
        return len(self.files)

    def __contains__(self, cell: object) -> bool:
        return cell in self.files

    def _check_cell(self, i: int, j: int) -> Cell:
        cell = (int(i), int(j))
        if cell not in self.files:
            raise DatabaseError(f"{self.path}: no image for cell {cell_name(cell)}")
        return cell

    def pose(self, i: int, j: int) -> Pose:
        """World pose ``(x [m], y [m], theta [rad])`` of cell (i, j)."""
        return self.poses[self._check_cell(i, j)]

    def image(self, i: int, j: int) -> NDArray[np.uint8]:
        """The panorama of cell (i, j): uint8 (H, W) grey or (H, W, 3) RGB; read once, cached.

        Raises:
            DatabaseError: no such cell, or the file does not decode to the size its header said.
        """
        cell = self._check_cell(i, j)
        img = self._cache.get(cell)
        if img is None:
            path = self.files[cell]
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if img is None or img.dtype != np.uint8:
                got = "unreadable" if img is None else f"dtype {img.dtype}"
                raise DatabaseError(f"{path}: expected an 8-bit grey or colour image, got {got}")
            if img.ndim == 3 and img.shape[2] == 4:
                img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
            elif img.ndim == 3:
                img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
            if img.shape[:2] != self.shape[:2]:
                raise DatabaseError(
                    f"{path}: expected an image of {self.shape[:2]} like the rest of "
                    f"{self.path}, got {img.shape[:2]}"
                )
            img.setflags(write=False)
            self._cache[cell] = img
        return img

    @property
    def has_depth(self) -> bool:
        """Whether the set has a distance panorama of every cell (``depth/``)."""
        return self.depth_files is not None

    def distance(self, i: int, j: int) -> NDArray[np.float32]:
        """The distance panorama of cell (i, j): (H, W) float32 [m], the length of each pixel's
        ray from the optical centre to the surface it sees (not cached).

        Raises:
            DatabaseError: no such cell, no ``depth/`` folder, or a file that is not a 16-bit
                grey PNG of the panoramas' size.
        """
        cell = self._check_cell(i, j)
        if self.depth_files is None:
            raise DatabaseError(
                f"{self.path}: expected distance panoramas in {DEPTH_DIR}/ (record the grid "
                "with --depth), got none"
            )
        path = self.depth_files[cell]
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None or img.dtype != np.uint16 or img.shape != self.shape[:2]:
            got = "unreadable" if img is None else f"{img.dtype} {img.shape}"
            raise DatabaseError(
                f"{path}: expected a 16-bit grey PNG of {self.shape[:2]}, got {got}"
            )
        return img.astype(np.float32) * np.float32(DEPTH_UNIT)

    def current_views(self) -> ImageDatabase:
        """The set to take current views from: ``current`` when recorded, else this set."""
        return self.current if self.current is not None else self

    def grid_size(self) -> tuple[int, int]:
        """(nx, ny): one more than the largest i and j (the grid the cells were taken from)."""
        cells = self.cells()
        return max(c[0] for c in cells) + 1, max(c[1] for c in cells) + 1

    def positions(self, cells: list[Cell] | None = None) -> NDArray[np.float64]:
        """(n, 2) world positions [m] of ``cells`` (default: :meth:`cells`)."""
        cells = self.cells() if cells is None else cells
        return np.array([self.poses[c][:2] for c in cells], dtype=np.float64).reshape(-1, 2)


def _scan_images(folder: Path) -> dict[Cell, Path]:
    files: dict[Cell, Path] = {}
    for p in sorted(folder.iterdir()):
        m = _NAME.match(p.name)
        if m is None or not p.is_file():
            continue
        cell = (int(m.group(1)), int(m.group(2)))
        if cell in files:
            raise DatabaseError(
                f"{folder}: cell {cell_name(cell)} has two images: {files[cell].name}, {p.name}"
            )
        files[cell] = p
    return files


def _check_sizes(folder: Path, files: Mapping[Cell, Path]) -> tuple[int, ...]:
    by_shape: dict[tuple[int, int, int], list[Cell]] = {}
    for cell, p in files.items():
        by_shape.setdefault(_image_shape(p), []).append(cell)
    if len(by_shape) > 1:
        parts = [
            f"{len(cells)} of {h}x{w}x{c} (e.g. {_listing(cells)})"
            for (h, w, c), cells in sorted(by_shape.items(), key=lambda kv: -len(kv[1]))
        ]
        raise DatabaseError(f"{folder}: mixed image sizes (H x W x channels): {'; '.join(parts)}")
    ((h, w, c),) = by_shape
    if c not in (1, 3, 4):
        raise DatabaseError(f"{folder}: expected grey or colour images, got {c} channels")
    return (h, w) if c == 1 else (h, w, 3)


def _load_set(folder: Path, meta: Mapping[str, Any], bielefeld_ok: bool) -> ImageDatabase:
    if not folder.is_dir():
        raise DatabaseError(f"{folder}: not a folder")
    files = _scan_images(folder)
    if not files:
        raise DatabaseError(f"{folder}: empty: no images named <i>_<j>.png or <i>_<j>.pgm")
    shape = _check_sizes(folder, files)
    poses_file = folder / "poses.csv"
    all_pgm = all(p.suffix.lower() == ".pgm" for p in files.values())
    if poses_file.is_file():
        poses = read_poses(poses_file)
        kind = "topo-nav" if meta else ("bielefeld" if all_pgm else "topo-nav")
    elif bielefeld_ok and all_pgm and not meta:
        s = BIELEFELD_SPACING
        poses = {c: (s * c[0], s * c[1], 0.0) for c in files}
        kind = "bielefeld"
    else:
        raise DatabaseError(
            f"{folder}: missing poses.csv (only a folder of Bielefeld <i>_<j>.pgm files without "
            "meta.json may go without one)"
        )
    no_pose = [c for c in files if c not in poses]
    if no_pose:
        raise DatabaseError(
            f"{folder}: {len(no_pose)} image(s) have no row in poses.csv: {_listing(no_pose)}"
        )
    no_image = [c for c in poses if c not in files]
    if no_image:
        raise DatabaseError(
            f"{folder}: poses.csv has {len(no_image)} row(s) with no image: {_listing(no_image)}"
        )
    spacing = float(meta.get("grid", {}).get("spacing", BIELEFELD_SPACING))
    if not (math.isfinite(spacing) and spacing > 0):
        raise DatabaseError(f"{folder}: expected a positive grid spacing [m], got {spacing}")
    depth = _load_depth(folder, files, shape)
    return ImageDatabase(folder, files, poses, spacing, shape, dict(meta), kind, depth_files=depth)


def _load_depth(
    folder: Path, files: Mapping[Cell, Path], shape: tuple[int, ...]
) -> dict[Cell, Path] | None:
    """The ``depth/`` files of a set (one per image, of its size), or None without the folder."""
    dfolder = folder / DEPTH_DIR
    if not dfolder.is_dir():
        return None
    depth = _scan_images(dfolder)
    missing = [c for c in files if c not in depth]
    extra = [c for c in depth if c not in files]
    if missing or extra:
        pairs = (("missing", missing), ("extra", extra))
        parts = [f"{len(v)} {k} ({_listing(v)})" for k, v in pairs if v]
        raise DatabaseError(f"{dfolder}: expected the same cells as {folder}; {', '.join(parts)}")
    for p in depth.values():
        h, w, c = _image_shape(p)
        if (h, w) != shape[:2] or c != 1:
            raise DatabaseError(
                f"{p}: expected a grey distance panorama of {shape[:2]}, got {h}x{w}x{c}"
            )
    return depth


def load_database(path: str | Path) -> ImageDatabase:
    """Open an image database folder (topo-nav or original Bielefeld layout).

    Args:
        path: the folder.

    Returns:
        The :class:`ImageDatabase`; its ``current`` is the ``current/`` set when recorded (the
        same cells, checked to have the same image size).

    Raises:
        DatabaseError: not a folder, no images, mixed image sizes, poses missing for some images
            or listed for missing ones, a malformed ``poses.csv`` or ``meta.json``.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise DatabaseError(f"{folder}: not a folder")
    meta: dict[str, Any] = {}
    meta_file = folder / "meta.json"
    if meta_file.is_file():
        try:
            meta = json.loads(meta_file.read_text())
        except json.JSONDecodeError as e:
            raise DatabaseError(f"{meta_file}: not valid JSON: {e}") from None
        if not isinstance(meta, dict):
            raise DatabaseError(f"{meta_file}: expected a JSON object, got {type(meta).__name__}")
    db = _load_set(folder, meta, bielefeld_ok=True)
    cur_folder = folder / CURRENT_DIR
    if not cur_folder.is_dir():
        return db
    cur = _load_set(cur_folder, meta, bielefeld_ok=True)
    if cur.shape != db.shape:
        raise DatabaseError(
            f"{cur_folder}: expected images of {db.shape} like the snapshot set, got {cur.shape}"
        )
    missing = [c for c in db.files if c not in cur.files]
    extra = [c for c in cur.files if c not in db.files]
    if missing or extra:
        parts = [
            f"{len(v)} {k} ({_listing(v)})"
            for k, v in (("missing", missing), ("extra", extra))
            if v
        ]
        raise DatabaseError(
            f"{cur_folder}: expected the same cells as {folder}; {', '.join(parts)}"
        )
    return ImageDatabase(
        db.path, db.files, db.poses, db.spacing, db.shape, db.metadata, db.kind, current=cur,
        depth_files=db.depth_files,
    )
