"""The map file: its SQLite schema, the checks before opening, creating and opening a file.

One map is one SQLite database (stdlib :mod:`sqlite3`, WAL journal) whose layout is written
down in ``docs/map-format.md``; :data:`SCHEMA_VERSION` names that layout. The SQLite header's
``application_id`` and ``user_version`` and the ``meta`` rows ``format`` and ``schema_version``
identify a topo-nav map.

Opening checks the file before SQLite writes anything: missing, not SQLite, truncated, not a
topo-nav map, or of another schema version is a :class:`~topo_nav.errors.MapFileError` naming
the file and the fault, and the file is left byte for byte as it was (nothing is ever created
on open). Durability: WAL with ``synchronous=NORMAL``, every write in its own transaction
(see :mod:`topo_nav.nav.map`).
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from topo_nav.errors import InputError, MapFileError

__all__ = [
    "APPLICATION_ID",
    "ARRAYS",
    "EDGE_COLS",
    "EDGE_KINDS",
    "FORMAT_NAME",
    "INFO_COLS",
    "KEYFRAME_COLS",
    "NODE_ARRAY_COLS",
    "RESERVED_META",
    "SCHEMA_VERSION",
    "check_file",
    "create_database",
    "meta_text",
    "new_meta",
    "now",
    "open_database",
]

SCHEMA_VERSION = 1
FORMAT_NAME = "topo-nav map"
APPLICATION_ID = 0x544F504E  # "TOPN": SQLite's header field for the file's application
EDGE_KINDS = ("route", "loop_closure")
RESERVED_META = ("format", "schema_version", "created", "map_params")
_SQLITE_MAGIC = b"SQLite format 3\x00"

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

ARRAYS = ("bearings", "scales", "descriptors", "columns", "rows", "responses")
"""The feature arrays of a node, in column order."""
NODE_ARRAY_COLS = ", ".join(ARRAYS)
INFO_COLS = (
    "id, label, created, route, width, height, n_features, "
    "odom_x, odom_y, odom_theta, gt_x, gt_y, gt_theta"
)
"""The columns of a :class:`~topo_nav.nav.map.NodeInfo`, in its row order."""
KEYFRAME_COLS = f"descriptor_size, dtypes, {NODE_ARRAY_COLS}, thumbnail, descriptor"
"""The columns :func:`topo_nav.nav.map.codec.decode_keyframe` reads, in its order."""
EDGE_COLS = "src, dst, cost, kind, traversals, failures, timed, mean_time, blocked"
"""The columns of an :class:`~topo_nav.nav.map.Edge`, in its row order."""


def new_meta(
    meta: Mapping[str, Any], map_params: dict[str, Any]
) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    """The meta table of a new map: the map's own keys and the caller's.

    Args:
        meta: the caller's JSON-serialisable values (keys other than :data:`RESERVED_META`).
        map_params: the map's storage parameters as a dict.

    Returns:
        ``(meta, rows)``: the full table, and its rows as ``(key, JSON text)``.

    Raises:
        InputError: a reserved key or a value that is not JSON-serialisable.
    """
    meta = dict(meta)
    reserved = sorted(set(meta) & set(RESERVED_META))
    if reserved:
        raise InputError(f"expected meta keys other than the map's own {reserved}")
    full = {
        "format": FORMAT_NAME,
        "schema_version": SCHEMA_VERSION,
        "created": now(),
        "map_params": map_params,
        **meta,
    }
    try:
        rows = [(k, json.dumps(v)) for k, v in full.items()]
    except (TypeError, ValueError) as e:
        raise InputError(f"expected JSON-serialisable meta values ({e})") from None
    return full, rows


def meta_text(key: Any, value: Any) -> str:
    """The JSON text of one meta value a caller sets.

    Raises:
        InputError: one of the map's own keys, or a value that is not JSON-serialisable.
    """
    if not isinstance(key, str) or key in RESERVED_META:
        raise InputError(f"expected a meta key other than {list(RESERVED_META)}, got {key!r}")
    try:
        return json.dumps(value)
    except (TypeError, ValueError) as e:
        raise InputError(f"expected a JSON-serialisable meta value for {key!r} ({e})") from None


def now() -> str:
    """The current time as ISO 8601 UTC with milliseconds (the ``created`` columns)."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


# --------------------------------------------------------------------------- file checks


def check_file(path: Path) -> None:
    """Reject a path that is not a complete SQLite file by reading its header only.

    Raises:
        MapFileError: missing, not a regular file, not SQLite, or truncated.
    """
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


def _configure(con: sqlite3.Connection) -> None:
    con.execute("PRAGMA synchronous=NORMAL")
    con.execute("PRAGMA foreign_keys=ON")


# --------------------------------------------------------------------------- create and open


def create_database(
    path: Path, meta_rows: list[tuple[str, str]], *, overwrite: bool = False
) -> sqlite3.Connection:
    """Create a new map file with the schema and the given meta rows.

    Args:
        path: file to create.
        meta_rows: the full meta table (the map's own keys included) as ``(key, JSON text)``.
        overwrite: replace an existing file and its side files.

    Returns:
        A writable connection configured for durability (WAL, ``synchronous=NORMAL``).

    Raises:
        MapFileError: the file exists and ``overwrite`` is False, or SQLite cannot create it.
    """
    if path.exists() or Path(str(path) + "-wal").exists():
        if not overwrite:
            raise MapFileError(f"{path}: exists; pass overwrite=True to replace it")
        for suffix in ("", "-wal", "-shm"):
            Path(str(path) + suffix).unlink(missing_ok=True)
    try:
        con = sqlite3.connect(path)
        con.execute("PRAGMA journal_mode=WAL")
        con.executescript(_SCHEMA)
        with con:
            con.executemany("INSERT INTO meta(key, value) VALUES (?, ?)", meta_rows)
        _configure(con)
    except sqlite3.Error as e:
        raise MapFileError(f"{path}: cannot create the map ({e})") from None
    return con


def open_database(path: Path, *, readonly: bool) -> tuple[sqlite3.Connection, dict[str, Any]]:
    """Open an existing map file, checking it first without writing anything.

    Args:
        path: the map file.
        readonly: open read-only (SQLite may create its ``-wal``/``-shm`` side files to read
            alongside a running writer; the map file itself is never written).

    Returns:
        ``(connection, meta)``: the meta table decoded from JSON.

    Raises:
        MapFileError: missing, not SQLite, truncated, not a topo-nav map, other schema
            version, or unreadable; the file is left unchanged.
    """
    check_file(path)
    wal = Path(str(path) + "-wal")
    # No WAL: the file is all there is, so read it as immutable (no side files, no locks).
    try:
        probe = _connect_ro(path, immutable=not wal.exists())
    except sqlite3.Error as e:
        raise MapFileError(f"{path}: cannot open ({e})") from None
    try:
        try:
            app_id = probe.execute("PRAGMA application_id").fetchone()[0]
        except sqlite3.DatabaseError as e:
            raise MapFileError(f"{path}: not a topo-nav map (SQLite says: {e})") from None
        if app_id != APPLICATION_ID:
            raise MapFileError(
                f"{path}: not a topo-nav map (SQLite application id {app_id:#x}, "
                f"expected {APPLICATION_ID:#x})"
            )
        meta = _read_meta(probe, path)
    finally:
        probe.close()
    try:
        con = _connect_ro(path, immutable=False) if readonly else sqlite3.connect(path)
        if not readonly:
            _configure(con)
    except sqlite3.Error as e:
        raise MapFileError(f"{path}: cannot open ({e})") from None
    return con, meta
