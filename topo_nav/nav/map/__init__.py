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

The modules, one concern each:

- :mod:`~topo_nav.nav.map.schema`: the SQLite schema, the file checks, creating and opening.
- :mod:`~topo_nav.nav.map.codec`: feature arrays as BLOBs, thumbnails as PNG, descriptors.
- :mod:`~topo_nav.nav.map.values`: :class:`MapParams`, :class:`Node`, :class:`NodeInfo`,
  :class:`Edge`.
- :mod:`~topo_nav.nav.map.topomap`: the :class:`TopoMap` API.
- :mod:`~topo_nav.nav.map.export`: the map as a graph, GraphML and node-link JSON.
"""

from topo_nav.nav.map.codec import keep_strongest, make_thumbnail
from topo_nav.nav.map.schema import EDGE_KINDS, SCHEMA_VERSION
from topo_nav.nav.map.topomap import TopoMap
from topo_nav.nav.map.values import Edge, MapParams, Node, NodeInfo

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
