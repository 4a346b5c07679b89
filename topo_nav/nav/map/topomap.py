"""The topological map: keyframe nodes and traversable edges in one SQLite file.

One map is one SQLite database (stdlib :mod:`sqlite3`, WAL journal). Nothing is pickled: a
node's feature arrays are BLOBs of raw little-endian numbers whose dtype is written next to them,
so any tool reads them (``numpy.frombuffer(blob, dtype)``). The layout, dtypes and semantics are
written down in ``docs/map-format.md``; :data:`SCHEMA_VERSION` names that layout.

Durability: every write (a node, an edge, a label, a traversal) commits in its own transaction.
WAL with ``synchronous=NORMAL`` survives the writer being killed at any moment (SIGKILL): the
map then holds every node whose :meth:`TopoMap.add_node` returned. After a power loss or an OS
crash the last few commits may roll back, the file stays valid.

Opening checks the file before SQLite writes anything: missing, not SQLite, truncated, not a
topo-nav map, or of another schema version is a :class:`~topo_nav.errors.MapFileError` naming
the file and the fault, and the file is left byte for byte as it was (nothing is ever created
on open).

Size: a keyframe keeps at most :attr:`MapParams.max_features` features, the strongest by SIFT
response (see ``docs/map-format.md`` for the measured bytes per node and the reasoning).
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import cv2
import networkx as nx
import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import InputError, MapFileError
from topo_nav.homing.features import Features

__all__ = [
    "EDGE_KINDS",
    "SCHEMA_VERSION",
    "Edge",
    "MapParams",
    "Node",
    "NodeInfo",
    "TopoMap",
    "keep_strongest",
    "make_thumbnail",
]

SCHEMA_VERSION = 1
FORMAT_NAME = "topo-nav map"
APPLICATION_ID = 0x544F504E  # "TOPN": SQLite's header field for the file's application
EDGE_KINDS = ("route", "loop_closure")
_RESERVED_META = ("format", "schema_version", "created", "map_params")
_SQLITE_MAGIC = b"SQLite format 3\x00"
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

_SCHEMA = f"""
PRAGMA application_id = {APPLICATION_ID};
PRAGMA user_version = {SCHEMA_VERSION};
CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL                -- JSON text
);
CREATE TABLE nodes (
    id          INTEGER PRIMARY KEY,
    label       TEXT UNIQUE,
    created     TEXT NOT NULL,         -- ISO 8601 UTC
    route       INTEGER,
    width       INTEGER NOT NULL,      -- panorama width W [px] the features come from
    height      INTEGER NOT NULL,      -- panorama height H [px]
    n_features  INTEGER NOT NULL,      -- N
    descriptor_size INTEGER NOT NULL,  -- D (128 for SIFT)
    dtypes      TEXT NOT NULL,         -- JSON {{array name: numpy dtype string, e.g. "<f4"}}
    bearings    BLOB NOT NULL,         -- (N,) [rad]
    scales      BLOB NOT NULL,         -- (N,) [px]
    descriptors BLOB NOT NULL,         -- (N, D) uint8, row-major
    columns     BLOB NOT NULL,         -- (N,) [px]
    rows        BLOB NOT NULL,         -- (N,) [px]
    responses   BLOB NOT NULL,         -- (N,)
    thumbnail   BLOB NOT NULL,         -- PNG bytes, grey
    descriptor  BLOB,                  -- (G,) global appearance descriptor, see dtypes
    odom_x REAL, odom_y REAL, odom_theta REAL,  -- [m, m, rad], odometry frame
    gt_x REAL, gt_y REAL, gt_theta REAL         -- [m, m, rad], ground truth: evaluation only
);
CREATE TABLE edges (
    src        INTEGER NOT NULL REFERENCES nodes(id),
    dst        INTEGER NOT NULL REFERENCES nodes(id),
    cost       REAL NOT NULL,
    kind       TEXT NOT NULL CHECK (kind IN ('route', 'loop_closure')),
    traversals INTEGER NOT NULL DEFAULT 0,
    failures   INTEGER NOT NULL DEFAULT 0,
    timed      INTEGER NOT NULL DEFAULT 0,  -- successful traversals with a duration
    mean_time  REAL,                   -- mean duration of those [s]
    blocked    INTEGER NOT NULL DEFAULT 0,
    PRIMARY KEY (src, dst),
    CHECK (src < dst)                  -- undirected: each pair stored once, smaller id first
) WITHOUT ROWID;
CREATE INDEX edges_dst ON edges(dst);
"""

_ARRAYS = ("bearings", "scales", "descriptors", "columns", "rows", "responses")
_NODE_ARRAY_COLS = ", ".join(_ARRAYS)
_INFO_COLS = (
    "id, label, created, route, width, height, n_features, "
    "odom_x, odom_y, odom_theta, gt_x, gt_y, gt_theta"
)


# --------------------------------------------------------------------------- values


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
        for name in ("max_features", "thumbnail_width", "thumbnail_height"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, int)
                or v < (0 if name == "max_features" else 1)
            ):
                raise InputError(f"expected MapParams.{name} a non-negative int, got {v!r}")


Pose = tuple[float, float, float]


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
        img = cv2.imdecode(np.frombuffer(self.thumbnail, np.uint8), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise MapFileError(f"node {self.id}: thumbnail is not a decodable PNG")
        return img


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


# --------------------------------------------------------------------------- pure helpers


def keep_strongest(features: Features, n: int) -> Features:
    """The ``n`` strongest features by response, in their original order (all if N <= n or n == 0).

    Args:
        features: any features.
        n: how many to keep; 0 keeps all.

    Returns:
        The selected features.
    """
    if n < 0:
        raise InputError(f"expected n >= 0 features to keep, got {n}")
    if n == 0 or len(features) <= n:
        return features
    idx = np.sort(np.argsort(-features.responses, kind="stable")[:n])
    return features.subset(idx)


def make_thumbnail(
    panorama: NDArray[np.uint8], width: int = 254, height: int = 43
) -> NDArray[np.uint8]:
    """A grey, area-averaged thumbnail of a panorama.

    Args:
        panorama: uint8 (H, W) grey or (H, W, 3) RGB.
        width: thumbnail width [px].
        height: thumbnail height [px].

    Returns:
        (height, width) uint8.
    """
    img = _check_image(panorama, "thumbnail")
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
    if grey.shape == (height, width):
        return np.ascontiguousarray(grey)
    return cv2.resize(grey, (width, height), interpolation=cv2.INTER_AREA)


def _check_image(image: Any, name: str) -> NDArray[np.uint8]:
    if not isinstance(image, np.ndarray):
        raise InputError(
            f"expected a {name} as a uint8 array or PNG bytes, got {type(image).__name__}"
        )
    if (
        image.dtype != np.uint8
        or image.ndim not in (2, 3)
        or (image.ndim == 3 and image.shape[2] != 3)
    ):
        raise InputError(
            f"expected a {name} uint8 of shape (H, W) or (H, W, 3), got {image.dtype} {image.shape}"
        )
    if image.size == 0:
        raise InputError(f"expected a non-empty {name}, got shape {image.shape}")
    return image


def _narrowest_float(arr: NDArray[np.floating]) -> np.dtype:
    """``<f4`` if every value survives a float32 round trip (SIFT measures in float32), else f8."""
    if arr.dtype == np.float32:
        return np.dtype("<f4")
    with np.errstate(over="ignore"):
        f32 = arr.astype(np.float32)
    same = (f32.astype(arr.dtype) == arr) | (np.isnan(arr) & np.isnan(f32))
    return np.dtype("<f4") if bool(np.all(same)) else np.dtype("<f8")


def _encode(arr: NDArray[Any], dtype: np.dtype) -> bytes:
    return np.ascontiguousarray(arr, dtype=dtype).tobytes()


def _decode(blob: bytes, dtype: str, count: int, what: str) -> NDArray[Any]:
    dt = np.dtype(dtype)
    if len(blob) != dt.itemsize * count:
        raise MapFileError(
            f"{what}: expected {count} x {dt.itemsize} bytes of {dtype}, got {len(blob)} bytes"
        )
    return np.frombuffer(blob, dtype=dt, count=count)


def _pose(name: str, pose: Any) -> Pose | None:
    if pose is None:
        return None
    try:
        values = tuple(float(v) for v in pose)
    except (TypeError, ValueError):
        raise InputError(f"expected {name} as (x, y, theta) numbers, got {pose!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(f"expected {name} as 3 finite numbers (x, y, theta), got {pose!r}")
    return values  # type: ignore[return-value]


def _check_label(label: Any) -> str:
    if not isinstance(label, str) or not label.strip():
        raise InputError(f"expected a label as a non-empty string, got {label!r}")
    if label.strip().lstrip("+-").isdigit():
        raise InputError(
            f"expected a label that is not a number (numbers are node ids), got {label!r}"
        )
    return label


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


# --------------------------------------------------------------------------- file checks


def _check_file(path: Path) -> None:
    """Reject a path that is not a complete SQLite file by reading its header only."""
    if not path.exists():
        raise MapFileError(f"{path}: no such map file")
    if not path.is_file():
        raise MapFileError(f"{path}: not a regular file")
    size = path.stat().st_size
    with path.open("rb") as f:
        header = f.read(100)
    if len(header) < 100:
        if header.startswith(_SQLITE_MAGIC[: len(header)]) and header:
            raise MapFileError(
                f"{path}: truncated: {size} bytes, shorter than the 100-byte SQLite header"
            )
        raise MapFileError(f"{path}: not a topo-nav map (not an SQLite file, {size} bytes)")
    if not header.startswith(_SQLITE_MAGIC):
        raise MapFileError(f"{path}: not a topo-nav map (not an SQLite file)")
    page_size = int.from_bytes(header[16:18], "big")
    page_size = 65536 if page_size == 1 else page_size
    if page_size < 512 or page_size & (page_size - 1):
        raise MapFileError(f"{path}: not a valid SQLite file (page size {page_size} in its header)")
    pages = int.from_bytes(header[28:32], "big")
    size_valid = header[24:28] == header[92:96] and pages > 0
    wal = Path(str(path) + "-wal")
    # With a WAL present (a writer running or killed mid-checkpoint) SQLite recovers from it.
    has_wal = wal.exists() and wal.stat().st_size > 0
    if size_valid and not has_wal and size < pages * page_size:
        raise MapFileError(
            f"{path}: truncated: the header promises {pages} pages of {page_size} bytes "
            f"({pages * page_size} bytes), the file has {size} bytes"
        )
    if size % page_size:
        raise MapFileError(
            f"{path}: truncated: {size} bytes is not a whole number of {page_size}-byte pages"
        )


def _read_meta(con: sqlite3.Connection, path: Path) -> dict[str, Any]:
    try:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {"meta", "nodes", "edges"} <= tables:
            raise MapFileError(
                f"{path}: not a topo-nav map (an SQLite file without the meta/nodes/edges tables)"
            )
        raw = dict(con.execute("SELECT key, value FROM meta").fetchall())
    except sqlite3.DatabaseError as e:
        raise MapFileError(f"{path}: not a readable SQLite map ({e})") from None
    try:
        meta = {k: json.loads(v) for k, v in raw.items()}
    except (TypeError, json.JSONDecodeError) as e:
        raise MapFileError(f"{path}: meta table holds non-JSON values ({e})") from None
    if meta.get("format") != FORMAT_NAME:
        raise MapFileError(f"{path}: not a topo-nav map (meta 'format' is {meta.get('format')!r})")
    version = meta.get("schema_version")
    if version != SCHEMA_VERSION:
        raise MapFileError(
            f"{path}: map schema version {version!r}, this topo-nav reads version {SCHEMA_VERSION}"
        )
    return meta


def _connect_ro(path: Path, *, immutable: bool) -> sqlite3.Connection:
    uri = path.resolve().as_uri() + ("?immutable=1" if immutable else "?mode=ro")
    return sqlite3.connect(uri, uri=True)


# --------------------------------------------------------------------------- the map


class TopoMap:
    """A topological map stored in one SQLite file. Use :meth:`create` or :meth:`open`.

    A context manager: ``with TopoMap.open(path) as m: ...`` closes the file at the end.
    """

    def __init__(self, con: sqlite3.Connection, path: Path, meta: dict[str, Any], readonly: bool):
        self._con = con
        self.path = path
        self.readonly = readonly
        self._meta = meta
        mp = meta.get("map_params", {})
        self.params = MapParams(**mp) if isinstance(mp, dict) else MapParams()

    # ------------------------------------------------------------------ opening

    @classmethod
    def create(
        cls,
        path: str | os.PathLike[str],
        meta: Mapping[str, Any] | None = None,
        *,
        params: MapParams | None = None,
        overwrite: bool = False,
    ) -> TopoMap:
        """Create a new, empty map file.

        Args:
            path: file to create.
            meta: JSON-serialisable values stored in the meta table, e.g. ``camera`` (model and
                resolution), ``feature_params``, ``homing_params``, ``world`` (the world spec a
                simulated map was taught in). Keys ``format``, ``schema_version``, ``created``,
                ``map_params`` are the map's own.
            params: keyframe storage parameters (default :class:`MapParams`).
            overwrite: replace an existing file (otherwise an existing file is an error).

        Raises:
            MapFileError: the file exists and ``overwrite`` is False.
            InputError: a reserved or non-JSON meta value.
        """
        p = Path(path)
        params = MapParams() if params is None else params
        meta = dict(meta or {})
        reserved = sorted(set(meta) & set(_RESERVED_META))
        if reserved:
            raise InputError(f"expected meta keys other than the map's own {reserved}")
        full = {
            "format": FORMAT_NAME,
            "schema_version": SCHEMA_VERSION,
            "created": _now(),
            "map_params": asdict(params),
            **meta,
        }
        try:
            rows = [(k, json.dumps(v)) for k, v in full.items()]
        except (TypeError, ValueError) as e:
            raise InputError(f"expected JSON-serialisable meta values ({e})") from None
        if p.exists() or Path(str(p) + "-wal").exists():
            if not overwrite:
                raise MapFileError(f"{p}: exists; pass overwrite=True to replace it")
            for suffix in ("", "-wal", "-shm"):
                Path(str(p) + suffix).unlink(missing_ok=True)
        try:
            con = sqlite3.connect(p)
            con.execute("PRAGMA journal_mode=WAL")
            con.executescript(_SCHEMA)
            with con:
                con.executemany("INSERT INTO meta(key, value) VALUES (?, ?)", rows)
            cls._configure(con)
        except sqlite3.Error as e:
            raise MapFileError(f"{p}: cannot create the map ({e})") from None
        return cls(con, p, full, readonly=False)

    @classmethod
    def open(cls, path: str | os.PathLike[str], *, readonly: bool = False) -> TopoMap:
        """Open an existing map, checking it first without writing anything.

        Args:
            path: the map file.
            readonly: open read-only (SQLite may create its ``-wal``/``-shm`` side files to read
                alongside a running writer; the map file itself is never written).

        Raises:
            MapFileError: missing, not SQLite, truncated, not a topo-nav map, other schema
                version, or unreadable; the file is left unchanged.
        """
        p = Path(path)
        _check_file(p)
        wal = Path(str(p) + "-wal")
        # No WAL: the file is all there is, so read it as immutable (no side files, no locks).
        try:
            probe = _connect_ro(p, immutable=not wal.exists())
        except sqlite3.Error as e:
            raise MapFileError(f"{p}: cannot open ({e})") from None
        try:
            try:
                app_id = probe.execute("PRAGMA application_id").fetchone()[0]
            except sqlite3.DatabaseError as e:
                raise MapFileError(f"{p}: not a topo-nav map (SQLite says: {e})") from None
            if app_id != APPLICATION_ID:
                raise MapFileError(
                    f"{p}: not a topo-nav map (SQLite application id {app_id:#x}, "
                    f"expected {APPLICATION_ID:#x})"
                )
            meta = _read_meta(probe, p)
        finally:
            probe.close()
        try:
            con = _connect_ro(p, immutable=False) if readonly else sqlite3.connect(p)
            if not readonly:
                cls._configure(con)
        except sqlite3.Error as e:
            raise MapFileError(f"{p}: cannot open ({e})") from None
        return cls(con, p, meta, readonly=readonly)

    @staticmethod
    def _configure(con: sqlite3.Connection) -> None:
        con.execute("PRAGMA synchronous=NORMAL")
        con.execute("PRAGMA foreign_keys=ON")

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._con is not None:
            self._con.close()
            self._con = None  # type: ignore[assignment]

    def __enter__(self) -> TopoMap:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._con is None else ("read-only" if self.readonly else "open")
        return f"TopoMap({str(self.path)!r}, {state})"

    def _db(self, write: bool = False) -> sqlite3.Connection:
        if self._con is None:
            raise MapFileError(f"{self.path}: map is closed")
        if write and self.readonly:
            raise MapFileError(f"{self.path}: map was opened read-only")
        return self._con

    @property
    def meta(self) -> dict[str, Any]:
        """The meta table, values decoded from JSON (a copy)."""
        return json.loads(json.dumps(self._meta))

    def set_meta(self, key: str, value: Any) -> None:
        """Write one meta value (JSON-serialisable); the map's own keys are refused."""
        if not isinstance(key, str) or key in _RESERVED_META:
            raise InputError(f"expected a meta key other than {list(_RESERVED_META)}, got {key!r}")
        try:
            text = json.dumps(value)
        except (TypeError, ValueError) as e:
            raise InputError(f"expected a JSON-serialisable meta value for {key!r} ({e})") from None
        con = self._db(write=True)
        with con:
            con.execute("INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)", (key, text))
        self._meta[key] = json.loads(text)

    # ------------------------------------------------------------------ nodes

    def add_node(
        self,
        features: Features,
        *,
        thumbnail: NDArray[np.uint8] | bytes,
        descriptor: NDArray[np.floating] | None = None,
        odom_pose: Pose | None = None,
        gt_pose: Pose | None = None,
        label: str | None = None,
        route: int | None = None,
        edge_from: tuple[int, float] | None = None,
    ) -> int:
        """Add one keyframe in its own transaction and return its id.

        Args:
            features: the keyframe's features; the strongest ``params.max_features`` are kept.
            thumbnail: the panorama or a thumbnail (uint8 (H, W) or (H, W, 3), resized to the
                map's thumbnail size, stored grey PNG), or PNG bytes stored as given.
            descriptor: (G,) global appearance descriptor
                (:func:`topo_nav.nav.localize.global_descriptor` of the full panorama), or None.
            odom_pose: (x [m], y [m], theta [rad]) in the odometry frame.
            gt_pose: ground-truth (x [m], y [m], theta [rad]), for evaluation only.
            label: a unique name (not a number).
            route: id of the taught route the node belongs to.
            edge_from: ``(previous node, cost)``: a ``route`` edge from an existing node to the
                new one, written in the same transaction (a writer killed between the two can
                not leave the node without its edge).

        Returns:
            The new node id.

        Raises:
            InputError: bad features, thumbnail, descriptor, pose, or a label already in use.
        """
        if not isinstance(features, Features):
            raise InputError(f"expected features as Features, got {type(features).__name__}")
        f = keep_strongest(features, self.params.max_features)
        png = self._thumbnail_png(thumbnail)
        dtypes: dict[str, str] = {}
        blobs: list[bytes] = []
        for name in _ARRAYS:
            arr = getattr(f, name)
            dt = np.dtype("<u1") if name == "descriptors" else _narrowest_float(arr)
            dtypes[name] = dt.str
            blobs.append(_encode(arr, dt))
        desc_blob = None
        if descriptor is not None:
            d = np.asarray(descriptor)
            if d.ndim != 1 or d.size == 0 or not np.issubdtype(d.dtype, np.floating):
                raise InputError(f"expected a descriptor float (G,), got {d.dtype} {d.shape}")
            if not np.all(np.isfinite(d)):
                raise InputError("expected a finite descriptor, got NaN/inf")
            dtypes["descriptor"] = "<f4"
            desc_blob = _encode(d, np.dtype("<f4"))
        odom = _pose("odom_pose", odom_pose)
        gt = _pose("gt_pose", gt_pose)
        if label is not None:
            _check_label(label)
        if route is not None and (
            isinstance(route, bool) or not isinstance(route, int | np.integer)
        ):
            raise InputError(f"expected a route id as an int, got {route!r}")
        if edge_from is not None:
            prev, edge_cost = self._existing(edge_from[0]), float(edge_from[1])
            if not math.isfinite(edge_cost) or edge_cost < 0:
                raise InputError(f"expected a finite edge cost >= 0, got {edge_cost}")
        con = self._db(write=True)
        try:
            with con:
                cur = con.execute(
                    f"INSERT INTO nodes(label, created, route, width, height, n_features, "
                    f"descriptor_size, dtypes, {_NODE_ARRAY_COLS}, thumbnail, descriptor, "
                    "odom_x, odom_y, odom_theta, gt_x, gt_y, gt_theta) "
                    f"VALUES ({', '.join('?' * 22)})",
                    (
                        label,
                        _now(),
                        None if route is None else int(route),
                        f.width,
                        f.height,
                        len(f),
                        int(f.descriptors.shape[1]),
                        json.dumps(dtypes),
                        *blobs,
                        png,
                        desc_blob,
                        *(odom or (None, None, None)),
                        *(gt or (None, None, None)),
                    ),
                )
                if edge_from is not None:  # the new id is the larger one: src = prev
                    con.execute(
                        "INSERT INTO edges(src, dst, cost, kind) VALUES (?, ?, ?, 'route')",
                        (prev, int(cur.lastrowid), edge_cost),  # type: ignore[arg-type]
                    )
        except sqlite3.IntegrityError:
            raise InputError(
                f"label {label!r} is already node {self.node_by_label(label).id}"  # type: ignore[arg-type]
            ) from None
        return int(cur.lastrowid)  # type: ignore[arg-type]

    def _thumbnail_png(self, thumbnail: Any) -> bytes:
        if isinstance(thumbnail, bytes | bytearray | memoryview):
            data = bytes(thumbnail)
            if not data.startswith(_PNG_MAGIC):
                raise InputError("expected thumbnail bytes in PNG format (PNG signature missing)")
            return data
        small = make_thumbnail(
            _check_image(thumbnail, "thumbnail"),
            self.params.thumbnail_width,
            self.params.thumbnail_height,
        )
        ok, buf = cv2.imencode(".png", small, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        if not ok:  # pragma: no cover - OpenCV always encodes uint8 grey
            raise InputError("could not encode the thumbnail as PNG")
        return buf.tobytes()

    def __len__(self) -> int:
        return int(self._db().execute("SELECT COUNT(*) FROM nodes").fetchone()[0])

    def __contains__(self, node_id: object) -> bool:
        if isinstance(node_id, bool) or not isinstance(node_id, int | np.integer):
            return False
        q = "SELECT 1 FROM nodes WHERE id = ?"
        return self._db().execute(q, (int(node_id),)).fetchone() is not None

    @staticmethod
    def _info(row: tuple[Any, ...]) -> NodeInfo:
        odom = None if row[7] is None else (float(row[7]), float(row[8]), float(row[9]))
        gt = None if row[10] is None else (float(row[10]), float(row[11]), float(row[12]))
        return NodeInfo(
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

    def node(self, node_id: int) -> Node:
        """The node ``node_id`` with its features, thumbnail and descriptor.

        Raises:
            InputError: no such node.
        """
        nid = self._node_id(node_id)
        row = (
            self._db()
            .execute(
                f"SELECT {_INFO_COLS}, descriptor_size, dtypes, {_NODE_ARRAY_COLS}, thumbnail, "
                "descriptor FROM nodes WHERE id = ?",
                (nid,),
            )
            .fetchone()
        )
        if row is None:
            raise InputError(f"expected an existing node id, got {nid} ({self._known()})")
        return self._node_from_row(row)

    def _node_from_row(self, row: tuple[Any, ...]) -> Node:
        info = self._info(row[:13])
        d_size = int(row[13])
        dtypes = json.loads(row[14])
        n = info.n_features
        what = f"{self.path}: node {info.id}"
        arrays = {}
        for k, name in enumerate(_ARRAYS):
            count = n * d_size if name == "descriptors" else n
            arr = _decode(row[15 + k], dtypes[name], count, f"{what} {name}")
            arrays[name] = arr.reshape(n, d_size) if name == "descriptors" else arr
        feats = Features(**arrays, width=info.width, height=info.height)
        desc = None
        if row[22] is not None:
            blob = row[22]
            desc = _decode(blob, dtypes["descriptor"], len(blob) // 4, f"{what} descriptor").copy()
        return Node(info=info, features=feats, thumbnail=bytes(row[21]), descriptor=desc)

    def iter_nodes(self) -> Iterator[Node]:
        """Every node with its arrays, in id order (one at a time: a large map need not fit)."""
        cur = self._db().execute(
            f"SELECT {_INFO_COLS}, descriptor_size, dtypes, {_NODE_ARRAY_COLS}, thumbnail, "
            "descriptor FROM nodes ORDER BY id"
        )
        for row in cur:
            yield self._node_from_row(row)

    def nodes(self) -> list[NodeInfo]:
        """Every node without its arrays, in id order."""
        rows = self._db().execute(f"SELECT {_INFO_COLS} FROM nodes ORDER BY id").fetchall()
        return [self._info(r) for r in rows]

    def node_ids(self) -> NDArray[np.int64]:
        """(M,) int64 node ids in increasing order."""
        rows = self._db().execute("SELECT id FROM nodes ORDER BY id").fetchall()
        return np.array([r[0] for r in rows], dtype=np.int64)

    def descriptors(self) -> tuple[NDArray[np.int64], NDArray[np.float32]]:
        """Global descriptors of the nodes that have one: ``(ids (M,), descriptors (M, G))``.

        Raises:
            MapFileError: the stored descriptors differ in length.
        """
        rows = (
            self._db()
            .execute("SELECT id, descriptor FROM nodes WHERE descriptor IS NOT NULL ORDER BY id")
            .fetchall()
        )
        ids = np.array([r[0] for r in rows], dtype=np.int64)
        if not rows:
            return ids, np.zeros((0, 0), np.float32)
        sizes = {len(r[1]) for r in rows}
        if len(sizes) != 1:
            raise MapFileError(
                f"{self.path}: global descriptors of different lengths {sorted(sizes)}"
            )
        buf = b"".join(r[1] for r in rows)
        return ids, np.frombuffer(buf, "<f4").reshape(len(rows), -1).astype(np.float32)

    def thumbnail(self, node_id: int) -> NDArray[np.uint8]:
        """The decoded grey thumbnail of one node: (h, w) uint8."""
        nid = self._node_id(node_id)
        row = self._db().execute("SELECT thumbnail FROM nodes WHERE id = ?", (nid,)).fetchone()
        if row is None:
            raise InputError(f"expected an existing node id, got {nid} ({self._known()})")
        img = cv2.imdecode(np.frombuffer(row[0], np.uint8), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise MapFileError(f"{self.path}: node {nid}: thumbnail is not a decodable PNG")
        return img

    def set_descriptor(self, node_id: int, descriptor: NDArray[np.floating]) -> None:
        """Store (or replace) a node's global descriptor, e.g. after a descriptor change."""
        nid = self._existing(node_id)
        d = np.asarray(descriptor)
        if d.ndim != 1 or d.size == 0 or not np.all(np.isfinite(d)):
            raise InputError(f"expected a finite float descriptor (G,), got {d.dtype} {d.shape}")
        con = self._db(write=True)
        dtypes = json.loads(
            con.execute("SELECT dtypes FROM nodes WHERE id = ?", (nid,)).fetchone()[0]
        )
        dtypes["descriptor"] = "<f4"
        with con:
            con.execute(
                "UPDATE nodes SET descriptor = ?, dtypes = ? WHERE id = ?",
                (_encode(d, np.dtype("<f4")), json.dumps(dtypes), nid),
            )

    # ------------------------------------------------------------------ labels

    def _node_id(self, node_id: Any) -> int:
        if isinstance(node_id, bool) or not isinstance(node_id, int | np.integer):
            raise InputError(f"expected a node id as an int, got {node_id!r}")
        return int(node_id)

    def _existing(self, node_id: Any) -> int:
        nid = self._node_id(node_id)
        if nid not in self:
            raise InputError(f"expected an existing node id, got {nid} ({self._known()})")
        return nid

    def _known(self) -> str:
        row = self._db().execute("SELECT COUNT(*), MIN(id), MAX(id) FROM nodes").fetchone()
        return "the map is empty" if row[0] == 0 else f"{row[0]} nodes, ids {row[1]}..{row[2]}"

    def labels(self) -> dict[str, int]:
        """``{label: node id}`` of every labelled node."""
        rows = (
            self._db()
            .execute("SELECT label, id FROM nodes WHERE label IS NOT NULL ORDER BY label")
            .fetchall()
        )
        return {lab: int(i) for lab, i in rows}

    def set_label(self, node_id: int, label: str | None) -> None:
        """Name a node (None removes its label).

        Raises:
            InputError: no such node, a numeric or empty label, or a label held by another node.
        """
        nid = self._existing(node_id)
        if label is not None:
            _check_label(label)
            holder = self.labels().get(label)
            if holder is not None and holder != nid:
                raise InputError(f"label {label!r} is already node {holder}")
        con = self._db(write=True)
        with con:
            con.execute("UPDATE nodes SET label = ? WHERE id = ?", (label, nid))

    def node_by_label(self, label: str) -> NodeInfo:
        """The node named ``label``.

        Raises:
            InputError: no node has it; the message lists the labels.
        """
        row = (
            self._db()
            .execute(f"SELECT {_INFO_COLS} FROM nodes WHERE label = ?", (label,))
            .fetchone()
        )
        if row is None:
            known = sorted(self.labels())
            raise InputError(f"expected a known label, got {label!r}; labels: {known or 'none'}")
        return self._info(row)

    def resolve(self, target: int | str) -> int:
        """A node id from an id, a label, or a string of digits (an id given on a command line).

        Raises:
            InputError: unknown id or label; the message lists the labels.
        """
        if isinstance(target, str) and target.strip().lstrip("+-").isdigit():
            target = int(target)
        if isinstance(target, int | np.integer) and not isinstance(target, bool):
            nid = int(target)
            if nid not in self:
                known = sorted(self.labels())
                raise InputError(
                    f"expected a node id or label, got {nid}: no such node "
                    f"({self._known()}; labels: {known or 'none'})"
                )
            return nid
        if isinstance(target, str):
            return self.node_by_label(target).id
        raise InputError(f"expected a node id (int) or label (str), got {target!r}")

    # ------------------------------------------------------------------ edges

    @staticmethod
    def _pair(a: Any, b: Any) -> tuple[int, int]:
        for v in (a, b):
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise InputError(f"expected node ids as ints, got {v!r}")
        a, b = int(a), int(b)
        if a == b:
            raise InputError(f"expected an edge between two different nodes, got {a} -- {b}")
        return (a, b) if a < b else (b, a)

    @staticmethod
    def _edge(row: tuple[Any, ...]) -> Edge:
        return Edge(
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

    _EDGE_COLS = "src, dst, cost, kind, traversals, failures, timed, mean_time, blocked"

    def add_edge(self, a: int, b: int, cost: float, kind: str = "route") -> Edge:
        """Connect two nodes (undirected; stored once with the smaller id as ``src``).

        Args:
            a: one node id.
            b: the other node id.
            cost: non-negative finite planning cost.
            kind: ``'route'`` or ``'loop_closure'``.

        Raises:
            InputError: unknown node, a self-loop, a bad cost or kind, or the edge exists.
        """
        lo, hi = self._pair(a, b)
        cost = float(cost)
        if not math.isfinite(cost) or cost < 0:
            raise InputError(f"expected a finite cost >= 0, got {cost}")
        if kind not in EDGE_KINDS:
            raise InputError(f"expected an edge kind in {EDGE_KINDS}, got {kind!r}")
        for nid in (lo, hi):
            self._existing(nid)
        con = self._db(write=True)
        try:
            with con:
                con.execute(
                    "INSERT INTO edges(src, dst, cost, kind) VALUES (?, ?, ?, ?)",
                    (lo, hi, cost, kind),
                )
        except sqlite3.IntegrityError:
            raise InputError(f"expected a new edge, got {lo} -- {hi} which exists") from None
        return self.edge(lo, hi)

    def edge(self, a: int, b: int) -> Edge:
        """The edge between ``a`` and ``b`` (either order).

        Raises:
            InputError: no such edge.
        """
        lo, hi = self._pair(a, b)
        row = (
            self._db()
            .execute(f"SELECT {self._EDGE_COLS} FROM edges WHERE src = ? AND dst = ?", (lo, hi))
            .fetchone()
        )
        if row is None:
            raise InputError(f"expected an existing edge, got {lo} -- {hi}: not in the map")
        return self._edge(row)

    def edges(self) -> list[Edge]:
        """Every edge, ordered by ``(a, b)``."""
        rows = (
            self._db().execute(f"SELECT {self._EDGE_COLS} FROM edges ORDER BY src, dst").fetchall()
        )
        return [self._edge(r) for r in rows]

    def set_blocked(self, a: int, b: int, flag: bool = True) -> Edge:
        """Mark an edge blocked (left out of every plan) or clear the mark."""
        lo, hi = self._pair(a, b)
        self.edge(lo, hi)
        con = self._db(write=True)
        with con:
            con.execute(
                "UPDATE edges SET blocked = ? WHERE src = ? AND dst = ?", (int(bool(flag)), lo, hi)
            )
        return self.edge(lo, hi)

    def record_traversal(
        self, a: int, b: int, *, success: bool, duration: float | None = None
    ) -> Edge:
        """Count one attempt to drive an edge; a successful one updates the mean time.

        Args:
            a: node driven from.
            b: node driven to.
            success: whether the robot reached ``b``.
            duration: time the attempt took [s]; folded into ``mean_time`` when successful
                (a failed attempt's duration is checked and not used).

        Returns:
            The updated edge.
        """
        lo, hi = self._pair(a, b)
        e = self.edge(lo, hi)
        if duration is not None:
            duration = float(duration)
            if not math.isfinite(duration) or duration < 0:
                raise InputError(f"expected a finite duration >= 0 [s], got {duration}")
        mean, timed = e.mean_time, e.timed
        if success and duration is not None:
            timed += 1
            mean = duration if mean is None else mean + (duration - mean) / timed
        con = self._db(write=True)
        with con:
            con.execute(
                "UPDATE edges SET traversals = traversals + 1, failures = failures + ?, "
                "timed = ?, mean_time = ? WHERE src = ? AND dst = ?",
                (0 if success else 1, timed, mean, lo, hi),
            )
        return self.edge(lo, hi)

    # ------------------------------------------------------------------ summaries

    def file_bytes(self) -> int:
        """Bytes on disk: the map file plus its WAL, if any."""
        total = 0
        for suffix in ("", "-wal"):
            f = Path(str(self.path) + suffix)
            if f.exists():
                total += f.stat().st_size
        return total

    def info(self) -> dict[str, Any]:
        """A summary: counts, size on disk, bytes per node, schema version, labels, meta.

        ``bytes_per_node`` is the file size (with WAL) divided by the node count, SQLite's own
        overhead included; ``payload_bytes_per_node`` counts only the stored arrays, thumbnail
        and descriptor.
        """
        con = self._db()
        n_nodes, payload, feats = con.execute(
            "SELECT COUNT(*), COALESCE(SUM(length(bearings) + length(scales) + "
            "length(descriptors) + length(columns) + length(rows) + length(responses) + "
            "length(thumbnail) + COALESCE(length(descriptor), 0)), 0), "
            "COALESCE(SUM(n_features), 0) FROM nodes"
        ).fetchone()
        kinds = dict(con.execute("SELECT kind, COUNT(*) FROM edges GROUP BY kind").fetchall())
        n_blocked = con.execute("SELECT COUNT(*) FROM edges WHERE blocked").fetchone()[0]
        routes = [
            r[0] for r in con.execute("SELECT DISTINCT route FROM nodes WHERE route IS NOT NULL")
        ]
        size = self.file_bytes()
        return {
            "path": str(self.path),
            "schema_version": self._meta.get("schema_version"),
            "created": self._meta.get("created"),
            "nodes": int(n_nodes),
            "edges": int(sum(kinds.values())),
            "edges_by_kind": {k: int(kinds.get(k, 0)) for k in EDGE_KINDS},
            "blocked_edges": int(n_blocked),
            "routes": sorted(routes),
            "labels": self.labels(),
            "features_per_node": feats / n_nodes if n_nodes else 0.0,
            "file_bytes": size,
            "bytes_per_node": size / n_nodes if n_nodes else 0.0,
            "payload_bytes_per_node": payload / n_nodes if n_nodes else 0.0,
            "meta": self.meta,
        }

    def graph(self) -> nx.Graph:
        """The map as an undirected :class:`networkx.Graph` (no arrays).

        Node attributes: ``label``, ``route``, ``n_features``, ``x``, ``y``, ``theta`` (odometry,
        when known), ``gt_x``, ``gt_y``, ``gt_theta`` (ground truth, when known). Edge attributes:
        ``cost``, ``kind``, ``traversals``, ``failures``, ``mean_time`` (when known), ``blocked``.
        """
        g = nx.Graph(name=str(self.path), schema_version=SCHEMA_VERSION)
        for n in self.nodes():
            attrs: dict[str, Any] = {"n_features": n.n_features}
            if n.label is not None:
                attrs["label"] = n.label
            if n.route is not None:
                attrs["route"] = n.route
            if n.odom_pose is not None:
                attrs.update(zip(("x", "y", "theta"), n.odom_pose, strict=True))
            if n.gt_pose is not None:
                attrs.update(zip(("gt_x", "gt_y", "gt_theta"), n.gt_pose, strict=True))
            g.add_node(n.id, **attrs)
        for e in self.edges():
            attrs = {
                "cost": e.cost,
                "kind": e.kind,
                "traversals": e.traversals,
                "failures": e.failures,
                "blocked": e.blocked,
            }
            if e.mean_time is not None:
                attrs["mean_time"] = e.mean_time
            g.add_edge(e.a, e.b, **attrs)
        return g

    def to_graphml(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`graph` as GraphML (yEd, Gephi, Cytoscape read it)."""
        nx.write_graphml(self.graph(), os.fspath(path))

    def to_node_link_json(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`graph` as node-link JSON (``nodes``/``links``, as D3 reads it).

        ``networkx.node_link_graph(data, edges="links")`` reads it back. The map's meta and
        node count go in ``graph``; arrays are left out.
        """
        data = nx.node_link_data(self.graph(), edges="links")
        data["graph"]["meta"] = self.meta
        Path(path).write_text(json.dumps(data, indent=1))
