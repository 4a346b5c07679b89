"""Tests of topo_nav.nav.map: round trips, bad files left untouched, crash safety, labels, edges."""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from topo_nav.errors import InputError, MapFileError
from topo_nav.homing.features import Features, extract_features
from topo_nav.homing.synthetic import synthetic_panorama
from topo_nav.nav.map import MapParams, TopoMap, keep_strongest, make_thumbnail

REPO = Path(__file__).resolve().parents[1]


def random_features(rng: np.random.Generator, n: int = 50, width: int = 1014) -> Features:
    """Hand-made features whose float64 values are not float32-exact (a lossy store shows)."""
    cols = rng.uniform(0, width, n)
    return Features(
        bearings=np.mod(np.pi - 2 * np.pi * cols / width + np.pi, 2 * np.pi) - np.pi,
        scales=rng.uniform(1.5, 30.0, n),
        descriptors=rng.integers(0, 256, (n, 128), dtype=np.uint8),
        columns=cols,
        rows=rng.uniform(0, 172, n),
        responses=rng.uniform(0.01, 0.1, n).astype(np.float32),
        width=width,
        height=172,
    )


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def assert_refused_unchanged(path: Path, match: str, readonly: tuple[bool, ...] = (False,)):
    """Opening ``path`` fails naming it, and leaves it and its folder byte for byte as they were."""
    before = digest(path)
    listing = sorted(f.name for f in path.parent.iterdir())
    for ro in readonly:
        with pytest.raises(MapFileError, match=match) as e:
            TopoMap.open(path, readonly=ro)
        assert str(path) in str(e.value)
    assert digest(path) == before
    assert sorted(f.name for f in path.parent.iterdir()) == listing


@pytest.fixture(scope="module")
def real_keyframes():
    panos = [synthetic_panorama(seed=s) for s in range(4)]
    return panos, [extract_features(p) for p in panos]


@pytest.fixture
def map_path(tmp_path: Path) -> Path:
    return tmp_path / "test.map"


# --------------------------------------------------------------------------- round trips


def assert_same_features(a: Features, b: Features) -> None:
    for name in ("bearings", "scales", "descriptors", "columns", "rows", "responses"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        assert x.shape == y.shape, name
        assert np.array_equal(x, y), name
    assert (a.width, a.height) == (b.width, b.height)


def test_round_trip_hand_made_features_bit_identical(map_path):
    rng = np.random.default_rng(1)
    f = random_features(rng, 50)
    pano = synthetic_panorama(seed=3)
    desc = rng.standard_normal(128).astype(np.float32)
    with TopoMap.create(map_path, {"camera": {"width": 1014}}) as m:
        nid = m.add_node(
            f,
            thumbnail=pano,
            descriptor=desc,
            odom_pose=(1.5, -2.25, 0.125),
            gt_pose=(1.0, 2.0, -3.0),
            label="dock",
            route=4,
        )
    with TopoMap.open(map_path) as m:
        node = m.node(nid)
        assert_same_features(node.features, f)
        assert np.array_equal(node.descriptor, desc)
        assert node.info.odom_pose == (1.5, -2.25, 0.125)
        assert node.info.gt_pose == (1.0, 2.0, -3.0)
        assert node.label == "dock" and node.info.route == 4
        # PNG is lossless: the stored thumbnail is exactly the area-resized grey panorama.
        assert np.array_equal(node.thumbnail_image(), make_thumbnail(pano, 254, 43))
        assert m.meta["camera"] == {"width": 1014}


def test_round_trip_real_features_and_stored_dtypes(map_path, real_keyframes):
    panos, feats = real_keyframes
    with TopoMap.create(map_path, params=MapParams(max_features=0)) as m:
        ids = [m.add_node(f, thumbnail=p) for p, f in zip(panos, feats, strict=True)]
        for nid, f in zip(ids, feats, strict=True):
            assert_same_features(m.node(nid).features, f)
    # SIFT measures positions and sizes in float32: stored as 4 bytes, bearings as 8.
    con = sqlite3.connect(map_path)
    dtypes = json.loads(con.execute("SELECT dtypes FROM nodes LIMIT 1").fetchone()[0])
    n, blob = con.execute("SELECT n_features, scales FROM nodes LIMIT 1").fetchone()
    con.close()
    assert dtypes["scales"] == "<f4" and dtypes["bearings"] == "<f8"
    assert len(blob) == 4 * n


def test_add_node_keeps_strongest_features(map_path, real_keyframes):
    _, feats = real_keyframes
    f = feats[0]
    assert len(f) > 300
    with TopoMap.create(map_path, params=MapParams(max_features=120)) as m:
        stored = m.node(m.add_node(f, thumbnail=np.zeros((43, 254), np.uint8))).features
    assert len(stored) == 120
    # Independent answer: the 120 largest responses, as a multiset.
    assert np.array_equal(np.sort(stored.responses), np.sort(f.responses)[-120:])
    assert_same_features(stored, keep_strongest(f, 120))
    # original order kept: columns of stored features are a subsequence of the input's
    pos = [int(np.flatnonzero(f.columns == c)[0]) for c in stored.columns]
    assert pos == sorted(pos)


def test_bytes_per_node_under_target(map_path, real_keyframes):
    panos, feats = real_keyframes
    with TopoMap.create(map_path) as m:
        for p, f in zip(panos, feats, strict=True):
            m.add_node(f, thumbnail=p, descriptor=np.ones(128, np.float32))
    with TopoMap.open(map_path, readonly=True) as m:
        info = m.info()
    assert info["nodes"] == 4
    assert info["features_per_node"] == MapParams().max_features
    assert info["bytes_per_node"] <= 48 * 1024, info["bytes_per_node"]


# --------------------------------------------------------------------------- bad files


def test_missing_file_is_not_created(tmp_path):
    p = tmp_path / "nope.map"
    with pytest.raises(MapFileError, match="no such map file"):
        TopoMap.open(p)
    assert not p.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "not an SQLite file"),
        (b"hello, I am a text file\n" * 20, "not an SQLite file"),
        (b"SQLite format 3\x00" + b"\x00" * 20, "truncated"),
        (b"SQLite format 3\x00" + b"\x00" * 200, "page size 0"),
    ],
)
def test_not_a_map_left_unchanged(tmp_path, content, message):
    p = tmp_path / "x.map"
    p.write_bytes(content)
    assert_refused_unchanged(p, message)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["x.map"]


def test_other_sqlite_database_left_unchanged(tmp_path):
    p = tmp_path / "other.db"
    con = sqlite3.connect(p)
    con.execute("CREATE TABLE photos (id INTEGER PRIMARY KEY, name TEXT)")
    con.execute("INSERT INTO photos(name) VALUES ('cat')")
    con.commit()
    con.close()
    assert_refused_unchanged(p, "not a topo-nav map")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["other.db"]


def test_other_schema_version_left_unchanged(map_path):
    with TopoMap.create(map_path) as m:
        m.add_node(random_features(np.random.default_rng(0)), thumbnail=np.zeros((8, 8), np.uint8))
    con = sqlite3.connect(map_path)
    con.execute("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    con.commit()
    con.close()
    assert_refused_unchanged(map_path, "schema version 99", readonly=(False, True))
    assert sorted(f.name for f in map_path.parent.iterdir()) == [map_path.name]


@pytest.mark.parametrize("keep", [0.5, 0.9, 4096 + 17])
def test_truncated_map_left_unchanged(map_path, tmp_path, keep):
    rng = np.random.default_rng(2)
    with TopoMap.create(map_path) as m:
        for _ in range(5):
            m.add_node(random_features(rng, 100), thumbnail=np.zeros((43, 254), np.uint8))
    data = map_path.read_bytes()
    cut = int(len(data) * keep) if keep < 1 else keep
    short = tmp_path / "short.map"
    short.write_bytes(data[:cut])
    assert_refused_unchanged(short, "truncated")


def test_create_in_a_missing_folder_is_a_map_file_error(tmp_path):
    with pytest.raises(MapFileError, match="cannot create"):
        TopoMap.create(tmp_path / "no" / "such" / "dir.map")


def test_create_refuses_existing_file(map_path):
    map_path.write_bytes(b"precious")
    with pytest.raises(MapFileError, match="exists"):
        TopoMap.create(map_path)
    assert map_path.read_bytes() == b"precious"


def test_readonly_map_refuses_writes_and_stays_identical(map_path):
    rng = np.random.default_rng(3)
    with TopoMap.create(map_path) as m:
        a = m.add_node(random_features(rng), thumbnail=np.zeros((8, 8), np.uint8))
        b = m.add_node(random_features(rng), thumbnail=np.zeros((8, 8), np.uint8))
        m.add_edge(a, b, 1.0)
    before = digest(map_path)
    with TopoMap.open(map_path, readonly=True) as m:
        assert len(m) == 2
        with pytest.raises(MapFileError, match="read-only"):
            m.add_node(random_features(rng), thumbnail=np.zeros((8, 8), np.uint8))
        with pytest.raises(MapFileError, match="read-only"):
            m.set_blocked(a, b)
        with pytest.raises(MapFileError, match="read-only"):
            m.set_label(a, "x")
    assert digest(map_path) == before


# --------------------------------------------------------------------------- crash safety

_WRITER = """
import sys
import numpy as np
from topo_nav.homing.features import Features
from topo_nav.nav.map import TopoMap

rng = np.random.default_rng(0)
m = TopoMap.create(sys.argv[1])
thumb = rng.integers(0, 256, (43, 254), dtype=np.uint8)
n = 0
while True:
    k = 200
    f = Features(rng.uniform(-3, 3, k), rng.uniform(1, 9, k),
                 rng.integers(0, 256, (k, 128), dtype=np.uint8), rng.uniform(0, 1014, k),
                 rng.uniform(0, 172, k), rng.random(k).astype(np.float32), 1014, 172)
    nid = m.add_node(f, thumbnail=thumb, odom_pose=(n, 0.0, 0.0))
    if n:
        m.add_edge(nid - 1, nid, 1.0)
    n += 1
    print(n, flush=True)
"""


def test_sigkilled_writer_leaves_a_valid_map(tmp_path):
    p = tmp_path / "killed.map"
    script = tmp_path / "writer.py"
    script.write_text(textwrap.dedent(_WRITER))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, str(script), str(p)], stdout=subprocess.PIPE, env=env, text=True
    )
    reported = 0
    try:
        for line in proc.stdout:  # type: ignore[union-attr]
            reported = int(line)
            if reported == 10:  # a reader alongside the live writer sees what was committed
                with TopoMap.open(p, readonly=True) as live:
                    assert len(live) >= 10
            if reported >= 25:
                break
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    assert reported >= 25
    with TopoMap.open(p, readonly=True) as m:  # reads through the WAL the writer left
        assert len(m) >= reported
    with TopoMap.open(p) as m:
        info = m.info()
        assert info["nodes"] >= reported
        assert info["edges"] >= reported - 1
        # every node that made it is whole
        for k, node in enumerate(m.iter_nodes()):
            assert len(node.features) == 200
            assert node.info.odom_pose == (float(k), 0.0, 0.0)


# --------------------------------------------------------------------------- labels and edges


@pytest.fixture
def chain(map_path):
    rng = np.random.default_rng(4)
    m = TopoMap.create(map_path)
    ids = [
        m.add_node(random_features(rng, 10), thumbnail=np.zeros((8, 8), np.uint8)) for _ in range(4)
    ]
    for a, b in itertools.pairwise(ids):
        m.add_edge(a, b, 2.0)
    yield m, ids
    m.close()


def test_labels_resolve_and_errors(chain):
    m, ids = chain
    m.set_label(ids[1], "kitchen")
    m.set_label(ids[3], "dock")
    assert m.labels() == {"dock": ids[3], "kitchen": ids[1]}
    assert m.resolve("kitchen") == ids[1]
    assert m.resolve(ids[2]) == ids[2]
    assert m.resolve(str(ids[2])) == ids[2]
    assert m.node_by_label("dock").id == ids[3]
    with pytest.raises(InputError, match=r"'garage'.*\['dock', 'kitchen'\]"):
        m.resolve("garage")
    with pytest.raises(InputError, match="no such node"):
        m.resolve(999)
    with pytest.raises(InputError, match="already node"):
        m.set_label(ids[0], "dock")
    with pytest.raises(InputError, match="not a number"):
        m.set_label(ids[0], "42")
    with pytest.raises(InputError, match="already node"):
        m.add_node(
            random_features(np.random.default_rng(0)), thumbnail=b"\x89PNG\r\n\x1a\n", label="dock"
        )
    m.set_label(ids[1], None)
    assert m.labels() == {"dock": ids[3]}


def test_edges_undirected_blocked_and_traversals(chain):
    m, ids = chain
    a, b = ids[2], ids[1]
    e = m.edge(a, b)
    assert (e.a, e.b) == (ids[1], ids[2]) and e.kind == "route" and not e.blocked
    with pytest.raises(InputError, match="exists"):
        m.add_edge(a, b, 1.0)
    with pytest.raises(InputError, match="two different nodes"):
        m.add_edge(a, a, 1.0)
    with pytest.raises(InputError, match="kind"):
        m.add_edge(ids[0], ids[3], 1.0, kind="teleport")
    with pytest.raises(InputError, match="existing node"):
        m.add_edge(ids[0], 999, 1.0)
    m.add_edge(ids[3], ids[0], 5.0, kind="loop_closure")
    assert m.remove_edge(ids[3], ids[0]).cost == 5.0
    assert not m.graph().has_edge(ids[0], ids[3]) and m.graph().has_edge(a, b)
    with pytest.raises(InputError, match="existing edge"):
        m.remove_edge(ids[0], ids[3])
    m.add_edge(ids[3], ids[0], 5.0, kind="loop_closure")
    assert m.set_blocked(a, b).blocked
    assert m.graph().edges[a, b]["blocked"] is True
    assert not m.set_blocked(b, a, False).blocked
    m.record_traversal(a, b, success=True, duration=10.0)
    m.record_traversal(b, a, success=False, duration=99.0)
    m.record_traversal(a, b, success=True)  # no clock: counted, not timed
    e = m.record_traversal(a, b, success=True, duration=20.0)
    assert (e.traversals, e.failures, e.timed) == (4, 1, 2)
    assert e.mean_time == pytest.approx(15.0)  # mean of the two timed successful ones
    info = m.info()
    assert info["edges_by_kind"] == {"route": 3, "loop_closure": 1}


def test_graph_and_exports_readable_by_other_tools(chain, tmp_path):
    m, ids = chain
    m.set_label(ids[0], "start")
    m.set_blocked(ids[0], ids[1])
    g = m.graph()
    assert set(g.nodes) == set(ids) and g.number_of_edges() == 3
    assert g.nodes[ids[0]]["label"] == "start"
    m.to_graphml(tmp_path / "m.graphml")
    back = nx.read_graphml(tmp_path / "m.graphml", node_type=int)
    assert set(back.nodes) == set(ids)
    assert back.edges[ids[0], ids[1]]["blocked"] is True
    assert back.edges[ids[1], ids[2]]["cost"] == 2.0
    m.to_node_link_json(tmp_path / "m.json")
    data = json.loads((tmp_path / "m.json").read_text())
    assert {n["id"] for n in data["nodes"]} == set(ids)
    assert len(data["links"]) == 3
    back = nx.node_link_graph(data, edges="links")
    assert back.nodes[ids[0]]["label"] == "start"


def test_input_errors(map_path):
    rng = np.random.default_rng(5)
    with TopoMap.create(map_path) as m:
        with pytest.raises(InputError, match="Features"):
            m.add_node({"bearings": []}, thumbnail=np.zeros((8, 8), np.uint8))  # type: ignore[arg-type]
        with pytest.raises(InputError, match=r"\(H, W\) or \(H, W, 3\)"):
            m.add_node(random_features(rng), thumbnail=np.zeros((8, 8, 4), np.uint8))
        with pytest.raises(InputError, match="PNG"):
            m.add_node(random_features(rng), thumbnail=b"GIF89a")
        with pytest.raises(InputError, match="odom_pose"):
            m.add_node(random_features(rng), thumbnail=np.zeros((8, 8), np.uint8), odom_pose=(1, 2))
        with pytest.raises(InputError, match="descriptor"):
            m.add_node(
                random_features(rng),
                thumbnail=np.zeros((8, 8), np.uint8),
                descriptor=np.zeros((2, 64), np.float32),
            )
        with pytest.raises(InputError, match="existing node"):
            m.node(1)
        assert len(m) == 0
    with pytest.raises(InputError, match="map's own"):
        TopoMap.create(map_path.with_suffix(".b"), {"schema_version": 7})


def test_add_node_with_its_edge_in_one_transaction(map_path):
    rng = np.random.default_rng(9)
    pano = synthetic_panorama(seed=4)
    with TopoMap.create(map_path) as m:
        a = m.add_node(random_features(rng, 20), thumbnail=pano)
        b = m.add_node(random_features(rng, 20), thumbnail=pano, edge_from=(a, 0.75))
        (e,) = m.edges()
        assert (e.a, e.b, e.cost, e.kind) == (a, b, 0.75, "route")
        with pytest.raises(InputError, match="existing node"):
            m.add_node(random_features(rng, 20), thumbnail=pano, edge_from=(99, 1.0))
        with pytest.raises(InputError, match="edge cost"):
            m.add_node(random_features(rng, 20), thumbnail=pano, edge_from=(a, -1.0))
        assert len(m) == 2 and len(m.edges()) == 1  # a refused edge writes no node either


def test_replace_keyframe_puts_another_view_in_a_node(map_path):
    rng = np.random.default_rng(11)
    pano, other = synthetic_panorama(seed=4), synthetic_panorama(seed=5)
    with TopoMap.create(map_path) as m:
        a = m.add_node(random_features(rng, 20), thumbnail=pano, odom_pose=(0, 0, 0))
        b = m.add_node(random_features(rng, 20), thumbnail=pano, odom_pose=(0.5, 0, 0),
                       label="end", route=0, edge_from=(a, 0.5))  # fmt: skip
        c = m.add_node(random_features(rng, 20), thumbnail=pano)
        m.add_edge(b, c, 0.3, kind="loop_closure")
        new = random_features(rng, 30)
        m.replace_keyframe(b, new, thumbnail=other, odom_pose=(0.56, 0.01, 0.1),
                           gt_pose=(1.0, 2.0, 0.0), edge_from=(a, 0.56))  # fmt: skip
        node = m.node(b)
        assert_same_features(node.features, new)
        assert node.info.odom_pose == pytest.approx((0.56, 0.01, 0.1))
        assert node.info.gt_pose == pytest.approx((1.0, 2.0, 0.0))
        assert (node.info.label, node.info.route) == ("end", 0)
        assert m.edge(a, b).cost == pytest.approx(0.56) and m.edge(b, c).cost == 0.3
        assert np.array_equal(m.thumbnail(b), m.thumbnail(m.add_node(new, thumbnail=other)))
        with pytest.raises(InputError, match="existing node"):
            m.replace_keyframe(99, new, thumbnail=other)
        with pytest.raises(InputError, match="edge"):
            m.replace_keyframe(b, new, thumbnail=other, edge_from=(c + 1, 1.0))
        with pytest.raises(InputError, match="edge cost"):
            m.replace_keyframe(b, new, thumbnail=other, edge_from=(a, -1.0))
        m.set_label(c, "elsewhere")
        with pytest.raises(InputError, match="already node"):
            m.replace_keyframe(b, random_features(rng, 10), thumbnail=pano, label="elsewhere")
        # refused: nothing written, the edge's cost and the label included
        assert_same_features(m.node(b).features, new)
        assert m.edge(a, b).cost == pytest.approx(0.56) and m.labels()["end"] == b
        m.replace_keyframe(b, new, thumbnail=other, label="finish")  # a label of its own
        assert m.labels() == {"elsewhere": c, "finish": b}
