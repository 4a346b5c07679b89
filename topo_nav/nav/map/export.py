"""What a map tells the world: its summary, its graph, and the files other tools read.

:func:`map_summary` is what ``topo-nav map info`` prints. :func:`map_graph` is the map without
its arrays as an undirected :class:`networkx.Graph`, which the planner and the localizer use too;
:func:`write_graphml` and :func:`write_node_link_json` write that graph as GraphML (yEd, Gephi,
Cytoscape) or node-link JSON (D3), as ``topo-nav map export`` does. The
:class:`~topo_nav.nav.map.TopoMap` methods ``info``, ``graph``, ``to_graphml`` and
``to_node_link_json`` call them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import networkx as nx

from topo_nav.nav.map.schema import EDGE_KINDS, SCHEMA_VERSION

if TYPE_CHECKING:
    from topo_nav.nav.map.topomap import TopoMap

__all__ = ["map_graph", "map_summary", "write_graphml", "write_node_link_json"]


def map_summary(topomap: TopoMap) -> dict[str, Any]:
    """A summary: counts, size on disk, bytes per node, schema version, labels, meta.

    ``bytes_per_node`` is the file size (with WAL) divided by the node count, SQLite's own
    overhead included; ``payload_bytes_per_node`` counts only the stored arrays, thumbnail and
    descriptor.
    """
    nodes, edges, meta = topomap.nodes(), topomap.edges(), topomap.meta
    n_nodes = len(nodes)
    feats = sum(n.n_features for n in nodes)
    size, payload = topomap.file_bytes(), topomap.payload_bytes()
    return {
        "path": str(topomap.path),
        "schema_version": meta.get("schema_version"),
        "created": meta.get("created"),
        "nodes": n_nodes,
        "edges": len(edges),
        "edges_by_kind": {k: sum(e.kind == k for e in edges) for k in EDGE_KINDS},
        "blocked_edges": sum(e.blocked for e in edges),
        "routes": sorted({n.route for n in nodes if n.route is not None}),
        "labels": topomap.labels(),
        "features_per_node": feats / n_nodes if n_nodes else 0.0,
        "file_bytes": size,
        "bytes_per_node": size / n_nodes if n_nodes else 0.0,
        "payload_bytes_per_node": payload / n_nodes if n_nodes else 0.0,
        "meta": meta,
    }


def map_graph(topomap: TopoMap) -> nx.Graph:
    """The map as an undirected :class:`networkx.Graph` (no arrays).

    Node attributes: ``label``, ``route``, ``n_features``, ``x``, ``y``, ``theta`` (odometry,
    when known), ``gt_x``, ``gt_y``, ``gt_theta`` (ground truth, when known). Edge attributes:
    ``cost``, ``kind``, ``traversals``, ``failures``, ``mean_time`` (when known), ``blocked``.
    The graph's own attributes: ``name`` (the map's path) and ``schema_version``.
    """
    g = nx.Graph(name=str(topomap.path), schema_version=SCHEMA_VERSION)
    for n in topomap.nodes():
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
    for e in topomap.edges():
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


def write_graphml(topomap: TopoMap, path: str | os.PathLike[str]) -> None:
    """Write :func:`map_graph` as GraphML (yEd, Gephi, Cytoscape read it)."""
    nx.write_graphml(map_graph(topomap), os.fspath(path))


def write_node_link_json(topomap: TopoMap, path: str | os.PathLike[str]) -> None:
    """Write :func:`map_graph` as node-link JSON (``nodes``/``links``, as D3 reads it).

    ``networkx.node_link_graph(data, edges="links")`` reads it back. The map's meta and
    node count go in ``graph``; arrays are left out.
    """
    data = nx.node_link_data(map_graph(topomap), edges="links")
    data["graph"]["meta"] = topomap.meta
    Path(path).write_text(json.dumps(data, indent=1))
