"""The topological map API: keyframe nodes and traversable edges in one SQLite file.

:class:`TopoMap` opens or creates a map file (:mod:`topo_nav.nav.map.schema` checks it first),
adds keyframes (stored through :mod:`topo_nav.nav.map.codec`), names them, connects them, records
traversals, and summarises the map; :mod:`topo_nav.nav.map.export` turns it into a graph.

Durability: every write (a node, an edge, a label, a traversal) commits in its own transaction.
WAL with ``synchronous=NORMAL`` survives the writer being killed at any moment (SIGKILL): the
map then holds every node whose :meth:`TopoMap.add_node` returned. After a power loss or an OS
crash the last few commits may roll back, the file stays valid.
"""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Iterator, Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from topo_nav.checks import NON_NEGATIVE, check_value
from topo_nav.errors import InputError, MapFileError
from topo_nav.homing.features import Features
from topo_nav.nav.map import codec, export, schema
from topo_nav.nav.map import values as v
from topo_nav.nav.map.schema import EDGE_COLS, EDGE_KINDS, INFO_COLS, KEYFRAME_COLS
from topo_nav.nav.map.values import Edge, MapParams, Node, NodeInfo, Pose

__all__ = ["TopoMap"]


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
        full, rows = schema.new_meta(meta or {}, asdict(params))
        return cls(schema.create_database(p, rows, overwrite=overwrite), p, full, readonly=False)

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
        con, meta = schema.open_database(p, readonly=readonly)
        return cls(con, p, meta, readonly=readonly)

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

    def _rows(self, sql: str, *args: Any) -> list[tuple[Any, ...]]:
        return self._db().execute(sql, args).fetchall()

    def _row(self, sql: str, *args: Any) -> tuple[Any, ...] | None:
        return self._db().execute(sql, args).fetchone()

    @property
    def meta(self) -> dict[str, Any]:
        """The meta table, values decoded from JSON (a copy)."""
        return json.loads(json.dumps(self._meta))

    def set_meta(self, key: str, value: Any) -> None:
        """Write one meta value (JSON-serialisable); the map's own keys are refused."""
        text = schema.meta_text(key, value)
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
        columns = self._keyframe_columns(features, thumbnail, descriptor, odom_pose, gt_pose)
        if label is not None:
            v.check_label(label)
        if route is not None and (
            isinstance(route, bool) or not isinstance(route, int | np.integer)
        ):
            raise InputError(f"expected a route id as an int, got {route!r}")
        if edge_from is not None:
            prev, edge_cost = self._existing(edge_from[0]), float(edge_from[1])
            check_value("the edge cost", edge_cost, NON_NEGATIVE)
        columns.update(label=label, created=schema.now(),
                       route=None if route is None else int(route))  # fmt: skip
        names, marks = ", ".join(columns), ", ".join("?" * len(columns))
        con = self._db(write=True)
        try:
            with con:
                cur = con.execute(
                    f"INSERT INTO nodes({names}) VALUES ({marks})", tuple(columns.values())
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

    def replace_keyframe(
        self,
        node_id: int,
        features: Features,
        *,
        thumbnail: NDArray[np.uint8] | bytes,
        descriptor: NDArray[np.floating] | None = None,
        odom_pose: Pose | None = None,
        gt_pose: Pose | None = None,
        label: str | None = None,
        edge_from: tuple[int, float] | None = None,
    ) -> None:
        """Put another view in an existing node, in one transaction: its features, thumbnail,
        descriptor and poses, and a label if one is given (route and edges stay). Teach uses it
        for a route's end a few centimetres past the last keyframe: one node at the end, not
        two.

        Args:
            node_id: the node.
            features, thumbnail, descriptor, odom_pose, gt_pose: as for :meth:`add_node`.
            label: a new unique name for the node (None: its label stays).
            edge_from: ``(previous node, cost)``: the new cost of the existing edge between
                the two (the node's view moved along the route).

        Raises:
            InputError: no such node or edge, bad features, thumbnail, descriptor or pose, or a
                label held by another node (nothing is written then).
        """
        nid = self._existing(node_id)
        if label is not None:
            self._check_free_label(label, nid)
        columns = self._keyframe_columns(features, thumbnail, descriptor, odom_pose, gt_pose)
        if label is not None:
            columns["label"] = label
        if edge_from is not None:
            self.edge(edge_from[0], nid)  # raises for a missing edge
            edge_cost = float(edge_from[1])
            check_value("the edge cost", edge_cost, NON_NEGATIVE)
        sets = ", ".join(f"{c} = ?" for c in columns)
        con = self._db(write=True)
        with con:
            con.execute(f"UPDATE nodes SET {sets} WHERE id = ?", (*columns.values(), nid))
            if edge_from is not None:
                a, b = sorted((int(edge_from[0]), nid))
                con.execute("UPDATE edges SET cost = ? WHERE src = ? AND dst = ?",
                            (edge_cost, a, b))  # fmt: skip

    def _keyframe_columns(self, features, thumbnail, descriptor, odom_pose, gt_pose) -> dict:
        """The ``nodes`` columns of a keyframe (:func:`codec.encode_keyframe`) and its poses,
        checked."""
        columns = codec.encode_keyframe(
            features,
            thumbnail,
            descriptor,
            max_features=self.params.max_features,
            thumbnail_size=(self.params.thumbnail_width, self.params.thumbnail_height),
        )
        odom = v.check_pose("odom_pose", odom_pose)
        gt = v.check_pose("gt_pose", gt_pose)
        columns.update(
            **dict(zip(("odom_x", "odom_y", "odom_theta"), odom or (None,) * 3, strict=True)),
            **dict(zip(("gt_x", "gt_y", "gt_theta"), gt or (None,) * 3, strict=True)),
        )
        return columns

    def _check_free_label(self, label: str, nid: int) -> None:
        """A valid label not held by a node other than ``nid``, else :class:`InputError`."""
        v.check_label(label)
        holder = self.labels().get(label)
        if holder is not None and holder != nid:
            raise InputError(f"label {label!r} is already node {holder}")

    def __len__(self) -> int:
        return int(self._db().execute("SELECT COUNT(*) FROM nodes").fetchone()[0])

    def __contains__(self, node_id: object) -> bool:
        if isinstance(node_id, bool) or not isinstance(node_id, int | np.integer):
            return False
        return self._row("SELECT 1 FROM nodes WHERE id = ?", int(node_id)) is not None

    def node(self, node_id: int) -> Node:
        """The node ``node_id`` with its features, thumbnail and descriptor.

        Raises:
            InputError: no such node.
        """
        nid = v.check_node_id(node_id)
        row = self._row(f"SELECT {INFO_COLS}, {KEYFRAME_COLS} FROM nodes WHERE id = ?", nid)
        if row is None:
            raise InputError(f"expected an existing node id, got {nid} ({self._known()})")
        return self._node_from_row(row)

    def _node_from_row(self, row: tuple[Any, ...]) -> Node:
        info = NodeInfo.from_row(row[:13])
        what = f"{self.path}: node {info.id}"
        feats, png, desc = codec.decode_keyframe(
            row[13:], info.n_features, info.width, info.height, what
        )
        return Node(info=info, features=feats, thumbnail=png, descriptor=desc)

    def iter_nodes(self) -> Iterator[Node]:
        """Every node with its arrays, in id order (one at a time: a large map need not fit)."""
        cur = self._db().execute(f"SELECT {INFO_COLS}, {KEYFRAME_COLS} FROM nodes ORDER BY id")
        for row in cur:
            yield self._node_from_row(row)

    def nodes(self) -> list[NodeInfo]:
        """Every node without its arrays, in id order."""
        rows = self._rows(f"SELECT {INFO_COLS} FROM nodes ORDER BY id")
        return [NodeInfo.from_row(r) for r in rows]

    def node_ids(self) -> NDArray[np.int64]:
        """(M,) int64 node ids in increasing order."""
        rows = self._rows("SELECT id FROM nodes ORDER BY id")
        return np.array([r[0] for r in rows], dtype=np.int64)

    def descriptors(self) -> tuple[NDArray[np.int64], NDArray[np.float32]]:
        """Global descriptors of the nodes that have one: ``(ids (M,), descriptors (M, G))``.

        Raises:
            MapFileError: the stored descriptors differ in length.
        """
        rows = self._rows(
            "SELECT id, descriptor FROM nodes WHERE descriptor IS NOT NULL ORDER BY id"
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
        nid = v.check_node_id(node_id)
        row = self._row("SELECT thumbnail FROM nodes WHERE id = ?", nid)
        if row is None:
            raise InputError(f"expected an existing node id, got {nid} ({self._known()})")
        return codec.decode_png(row[0], f"{self.path}: node {nid}")

    def set_descriptor(self, node_id: int, descriptor: NDArray[np.floating]) -> None:
        """Store (or replace) a node's global descriptor, e.g. after a descriptor change."""
        nid = self._existing(node_id)
        d = np.asarray(descriptor)
        if d.ndim != 1 or d.size == 0 or not np.all(np.isfinite(d)):
            raise InputError(f"expected a finite float descriptor (G,), got {d.dtype} {d.shape}")
        con = self._db(write=True)
        (dtypes_text,) = con.execute("SELECT dtypes FROM nodes WHERE id = ?", (nid,)).fetchone()
        dtypes = json.loads(dtypes_text)
        dtypes["descriptor"], blob = codec.encode_descriptor(d)
        with con:
            con.execute(
                "UPDATE nodes SET descriptor = ?, dtypes = ? WHERE id = ?",
                (blob, json.dumps(dtypes), nid),
            )

    # ------------------------------------------------------------------ labels

    def _existing(self, node_id: Any) -> int:
        nid = v.check_node_id(node_id)
        if nid not in self:
            raise InputError(f"expected an existing node id, got {nid} ({self._known()})")
        return nid

    def _known(self) -> str:
        n, lo, hi = self._db().execute("SELECT COUNT(*), MIN(id), MAX(id) FROM nodes").fetchone()
        return "the map is empty" if n == 0 else f"{n} nodes, ids {lo}..{hi}"

    def labels(self) -> dict[str, int]:
        """``{label: node id}`` of every labelled node."""
        rows = self._rows("SELECT label, id FROM nodes WHERE label IS NOT NULL ORDER BY label")
        return {lab: int(i) for lab, i in rows}

    def set_label(self, node_id: int, label: str | None) -> None:
        """Name a node (None removes its label).

        Raises:
            InputError: no such node, a numeric or empty label, or a label held by another node.
        """
        nid = self._existing(node_id)
        if label is not None:
            self._check_free_label(label, nid)
        con = self._db(write=True)
        with con:
            con.execute("UPDATE nodes SET label = ? WHERE id = ?", (label, nid))

    def node_by_label(self, label: str) -> NodeInfo:
        """The node named ``label``.

        Raises:
            InputError: no node has it; the message lists the labels.
        """
        row = self._row(f"SELECT {INFO_COLS} FROM nodes WHERE label = ?", label)
        if row is None:
            known = sorted(self.labels())
            raise InputError(f"expected a known label, got {label!r}; labels: {known or 'none'}")
        return NodeInfo.from_row(row)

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
        lo, hi = v.edge_pair(a, b)
        cost = float(cost)
        check_value("the edge cost", cost, NON_NEGATIVE)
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
        lo, hi = v.edge_pair(a, b)
        row = self._row(f"SELECT {EDGE_COLS} FROM edges WHERE src = ? AND dst = ?", lo, hi)
        if row is None:
            raise InputError(f"expected an existing edge, got {lo} -- {hi}: not in the map")
        return Edge.from_row(row)

    def edges(self) -> list[Edge]:
        """Every edge, ordered by ``(a, b)``."""
        rows = self._rows(f"SELECT {EDGE_COLS} FROM edges ORDER BY src, dst")
        return [Edge.from_row(r) for r in rows]

    def remove_edge(self, a: int, b: int) -> Edge:
        """Delete the edge between ``a`` and ``b`` (either order) and return it as it was.

        Raises:
            InputError: no such edge.
        """
        e = self.edge(a, b)
        with self._db(write=True) as con:
            con.execute("DELETE FROM edges WHERE src = ? AND dst = ?", (e.a, e.b))
        return e

    def set_blocked(self, a: int, b: int, flag: bool = True) -> Edge:
        """Mark an edge blocked (left out of every plan) or clear the mark."""
        lo, hi = v.edge_pair(a, b)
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
        lo, hi = v.edge_pair(a, b)
        e = self.edge(lo, hi)
        if duration is not None:
            duration = float(duration)
            check_value("a duration [s]", duration, NON_NEGATIVE)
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

    def payload_bytes(self) -> int:
        """Bytes of the stored arrays, thumbnails and global descriptors of every node."""
        return int(
            self._db()
            .execute(
                "SELECT COALESCE(SUM(length(bearings) + length(scales) + length(descriptors) + "
                "length(columns) + length(rows) + length(responses) + length(thumbnail) + "
                "COALESCE(length(descriptor), 0)), 0) FROM nodes"
            )
            .fetchone()[0]
        )

    def info(self) -> dict[str, Any]:
        """A summary: counts, size on disk, bytes per node, schema version, labels, meta.

        ``bytes_per_node`` is the file size (with WAL) divided by the node count, SQLite's own
        overhead included; ``payload_bytes_per_node`` counts only the stored arrays, thumbnail
        and descriptor. See :func:`topo_nav.nav.map.export.map_summary`.
        """
        return export.map_summary(self)

    def graph(self) -> nx.Graph:
        """The map as an undirected :class:`networkx.Graph` (no arrays).

        Node attributes: ``label``, ``route``, ``n_features``, ``x``, ``y``, ``theta`` (odometry,
        when known), ``gt_x``, ``gt_y``, ``gt_theta`` (ground truth, when known). Edge attributes:
        ``cost``, ``kind``, ``traversals``, ``failures``, ``mean_time`` (when known), ``blocked``.
        See :func:`topo_nav.nav.map.export.map_graph`.
        """
        return export.map_graph(self)

    def to_graphml(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`graph` as GraphML (yEd, Gephi, Cytoscape read it)."""
        export.write_graphml(self, path)

    def to_node_link_json(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`graph` as node-link JSON (``nodes``/``links``, as D3 reads it).

        ``networkx.node_link_graph(data, edges="links")`` reads it back. The map's meta and
        node count go in ``graph``; arrays are left out.
        """
        export.write_node_link_json(self, path)
