"""Tests of image databases: Bielefeld files, bad folders, and a recorded grid loading back."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from topo_nav.errors import DatabaseError, InputError
from topo_nav.paper.database import load_database, read_poses, write_poses


def _pgm(path, h=20, w=60, seed=0):
    img = np.random.default_rng(seed).integers(0, 256, (h, w), dtype=np.uint8)
    assert cv2.imwrite(str(path), img)
    return img


def _png(path, h=20, w=60, seed=0):
    img = np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)
    assert cv2.imwrite(str(path), img[:, :, ::-1])  # cv2 writes BGR; the database reads RGB
    return img


# --------------------------------------------------------------------------- Bielefeld


def test_bielefeld_pgm_folder_loads_with_30cm_spacing(tmp_path):
    images = {}
    for i in range(3):
        for j in range(4):
            images[(i, j)] = _pgm(tmp_path / f"{i}_{j}.pgm", seed=10 * i + j)
    (tmp_path / "notes.txt").write_text("not an image")
    db = load_database(tmp_path)
    assert db.kind == "bielefeld"
    assert db.spacing == pytest.approx(0.30)
    assert db.cells() == sorted(images)
    assert db.shape == (20, 60)
    assert db.grid_size() == (3, 4)
    assert db.pose(2, 3) == pytest.approx((0.6, 0.9, 0.0))
    assert db.pose(0, 1) == pytest.approx((0.0, 0.3, 0.0))
    np.testing.assert_array_equal(db.image(1, 2), images[(1, 2)])
    assert db.current is None and db.current_views() is db


def test_png_folder_reads_rgb_and_poses(tmp_path):
    poses = {(0, 0): (1.0, 2.0, 0.5), (1, 0): (1.5, 2.0, -3.0), (0, 1): (1.0, 2.5, 0.0)}
    imgs = {c: _png(tmp_path / f"{c[0]}_{c[1]}.png", seed=k) for k, c in enumerate(poses)}
    write_poses(tmp_path / "poses.csv", poses)
    (tmp_path / "meta.json").write_text(json.dumps({"grid": {"spacing": 0.5}}))
    db = load_database(tmp_path)
    assert db.kind == "topo-nav" and db.spacing == 0.5 and db.shape == (20, 60, 3)
    for c, p in poses.items():
        assert db.pose(*c) == pytest.approx(p)
        np.testing.assert_array_equal(db.image(*c), imgs[c])
    assert db.image(0, 0) is db.image(0, 0)  # cached


def test_poses_round_trip_exactly(tmp_path):
    rng = np.random.default_rng(1)
    poses = {(i, j): tuple(rng.normal(size=3)) for i in range(3) for j in range(2)}
    write_poses(tmp_path / "poses.csv", poses)
    back = read_poses(tmp_path / "poses.csv")
    assert back == poses


# --------------------------------------------------------------------------- bad folders


def test_empty_folder(tmp_path):
    (tmp_path / "readme.txt").write_text("x")
    with pytest.raises(DatabaseError, match="empty") as e:
        load_database(tmp_path)
    assert str(tmp_path) in str(e.value)


def test_not_a_folder(tmp_path):
    with pytest.raises(DatabaseError, match="not a folder"):
        load_database(tmp_path / "nope")


def test_mixed_sizes_named(tmp_path):
    for j in range(3):
        _pgm(tmp_path / f"0_{j}.pgm")
    _pgm(tmp_path / "1_0.pgm", h=21)
    with pytest.raises(DatabaseError, match="mixed image sizes") as e:
        load_database(tmp_path)
    msg = str(e.value)
    assert "3 of 20x60x1" in msg and "1 of 21x60x1" in msg and "1_0" in msg


def test_missing_poses_file(tmp_path):
    _png(tmp_path / "0_0.png")
    with pytest.raises(DatabaseError, match=r"missing poses\.csv"):
        load_database(tmp_path)


def test_partial_poses_named(tmp_path):
    cells = [(i, j) for i in range(2) for j in range(5)]
    for c in cells:
        _png(tmp_path / f"{c[0]}_{c[1]}.png")
    have = [c for c in cells if c not in ((0, 4), (1, 2), (1, 3))]
    write_poses(tmp_path / "poses.csv", {c: (0.3 * c[0], 0.3 * c[1], 0.0) for c in have})
    with pytest.raises(DatabaseError) as e:
        load_database(tmp_path)
    assert "3 image(s) have no row in poses.csv: 0_4, 1_2, 1_3" in str(e.value)


def test_pose_rows_without_images(tmp_path):
    _png(tmp_path / "0_0.png")
    write_poses(tmp_path / "poses.csv", {(0, 0): (0, 0, 0), (5, 5): (1, 1, 0)})
    with pytest.raises(DatabaseError, match="1 row\\(s\\) with no image: 5_5"):
        load_database(tmp_path)


def test_bad_poses_header_and_values(tmp_path):
    _png(tmp_path / "0_0.png")
    (tmp_path / "poses.csv").write_text("a,b\n0,0\n")
    with pytest.raises(DatabaseError, match="expected the header i,j,x,y,theta"):
        load_database(tmp_path)
    (tmp_path / "poses.csv").write_text("i,j,x,y,theta\n0,0,1.0,abc,0\n")
    with pytest.raises(DatabaseError, match="line 2: not numbers"):
        load_database(tmp_path)


def test_current_set_must_match(tmp_path):
    poses = {(0, 0): (0, 0, 0), (0, 1): (0, 0.3, 0)}
    for c in poses:
        _png(tmp_path / f"{c[0]}_{c[1]}.png")
    write_poses(tmp_path / "poses.csv", poses)
    cur = tmp_path / "current"
    cur.mkdir()
    _png(cur / "0_0.png")
    write_poses(cur / "poses.csv", {(0, 0): (0, 0, 0)})
    with pytest.raises(DatabaseError, match="1 missing \\(0_1\\)"):
        load_database(tmp_path)
    _png(cur / "0_1.png", seed=5)
    write_poses(cur / "poses.csv", {(0, 0): (0, 0, 1.0), (0, 1): (0, 0.3, -1.0)})
    db = load_database(tmp_path)
    assert db.current is not None and db.current_views() is db.current
    assert db.current.pose(0, 1)[2] == pytest.approx(-1.0)
    assert not np.array_equal(db.image(0, 1), db.current.image(0, 1))
    assert math.isclose(db.current.spacing, db.spacing)


# --------------------------------------------------------------------------- recorded in sim

WORLD = "office"
SMALL = {"width": 128, "height": 32}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 3 x 3 grid at 0.4 m from a hand-picked origin, small panoramas, fixed heading 0.3."""
    from sim.camera import CameraParams
    from sim.record import record_grid

    out = tmp_path_factory.mktemp("db") / "office3x3"
    origin = _free_origin(3, 3, 0.4)
    db = record_grid(
        WORLD, out, nx=3, ny=3, spacing=0.4, origin=origin, heading=0.3,
        camera=CameraParams(**SMALL),
    )  # fmt: skip
    return out, origin, db


def _free_origin(nx, ny, spacing):
    """An origin where the whole grid is free, found with the world's own free-space test."""
    from sim.world import World

    with World.from_spec(WORLD) as w:
        for x, y in w.free_positions(200, 7):
            if all(
                w.is_free(x + spacing * i, y + spacing * j) for i in range(nx) for j in range(ny)
            ):
                return (float(x), float(y))
    raise AssertionError("no free 3 x 3 patch found")


def test_recorded_grid_loads_with_asked_poses(recorded):
    out, (ox, oy), db = recorded
    again = load_database(out)
    assert again.cells() == db.cells()
    assert again.cells() == [(i, j) for i in range(3) for j in range(3)]
    assert again.spacing == pytest.approx(0.4)
    assert again.shape == (32, 128, 3)
    for i in range(3):
        for j in range(3):
            assert again.pose(i, j) == pytest.approx((ox + 0.4 * i, oy + 0.4 * j, 0.3))
            img = again.image(i, j)
            assert img.dtype == np.uint8 and img.std() > 5  # a rendered scene, not blank
    meta = json.loads((out / "meta.json").read_text())
    assert meta["grid"] == {
        "nx": 3, "ny": 3, "spacing": 0.4, "origin": [ox, oy], "heading": 0.3,
    }  # fmt: skip
    assert meta["world"]["spec"] == WORLD
    assert meta["skipped"] == [] and meta["cells"] == 9
    assert meta["camera"]["width"] == 128 and meta["camera"]["height"] == 32
    assert again.current is None  # no people, no lighting change: no current set
    # neighbouring cells see different images
    assert not np.array_equal(again.image(0, 0), again.image(2, 2))


def test_record_refuses_a_non_empty_folder(recorded, tmp_path):
    from sim.record import record_grid

    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(InputError, match="empty or new output folder"):
        record_grid(WORLD, tmp_path, nx=1, ny=1)


def test_record_skips_cells_in_obstacles_random_headings_people_lighting(tmp_path):
    from sim.camera import CameraParams
    from sim.record import record_grid
    from sim.world import World

    # a grid across the whole floor: some cells fall in walls or furniture
    with World.from_spec(WORLD) as w:
        fx, fy = w.spec.floor.origin
        sx, sy = w.spec.floor.size
        nx, ny = 5, 4
        sp = min(sx / (nx - 1), sy / (ny - 1))
        origin = (fx, fy)  # corner to corner: the edge cells are on the walls
        blocked = sorted(
            (i, j) for i in range(nx) for j in range(ny)
            if not w.is_free(origin[0] + sp * i, origin[1] + sp * j)
        )  # fmt: skip
    assert blocked, "the test needs a grid with some blocked cells"
    db = record_grid(
        WORLD, tmp_path / "db", nx=nx, ny=ny, spacing=sp, origin=origin,
        random_headings=True, people=2, lighting="dim", seed=3, camera=CameraParams(**SMALL),
    )  # fmt: skip
    meta = db.metadata
    assert sorted(tuple(c) for c in meta["skipped"]) == blocked
    assert len(db) == nx * ny - len(blocked)
    assert db.current is not None and db.current.cells() == db.cells()
    heads = np.array([db.pose(*c)[2] for c in db.cells()])
    cur_heads = np.array([db.current.pose(*c)[2] for c in db.cells()])
    assert np.all((heads >= -math.pi) & (heads < math.pi)) and np.ptp(heads) > 0.5
    assert not np.allclose(heads, cur_heads)  # each set draws its own headings
    for c in db.cells():
        assert db.current.pose(*c)[:2] == pytest.approx(db.pose(*c)[:2])
    # the dim current set is darker than the snapshot set, cell by cell on average
    snap = np.mean([db.image(*c).mean() for c in db.cells()])
    cur = np.mean([db.current.image(*c).mean() for c in db.cells()])
    assert cur < 0.9 * snap
    times = meta["sets"]["current"]["times"]
    assert min(times.values()) >= 600.0 and max(meta["sets"]["snapshot"]["times"].values()) < 600


def test_people_move_between_the_sets(tmp_path):
    # same poses, same light: the snapshot and current images differ only where people are
    from sim.camera import CameraParams
    from sim.record import record_grid

    origin = _free_origin(3, 3, 0.4)
    db = record_grid(
        WORLD, tmp_path / "db", nx=3, ny=3, spacing=0.4, origin=origin, people=3, seed=1,
        camera=CameraParams(**SMALL),
    )  # fmt: skip
    assert db.current is not None and len(db.metadata["sets"]["snapshot"]["light"]) > 0
    differ = [c for c in db.cells() if not np.array_equal(db.image(*c), db.current.image(*c))]
    assert len(differ) >= 3, f"people visible in too few cells: {differ}"
    # and where they differ, only part of the panorama changes (a person, not the whole scene)
    c = differ[0]
    changed = np.any(db.image(*c) != db.current.image(*c), axis=2).mean()
    assert 0.0 < changed < 0.6


# --------------------------------------------------------------------------- distance panoramas


def _depth_db(tmp_path, cells=((0, 0), (0, 1)), depth_cells=None, depth_shape=(20, 60)):
    """A two-cell PNG database; depth/ holds 16-bit PNGs whose pixel (r, c) is 1000 r + c mm."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    poses = {}
    for k, c in enumerate(cells):
        _png(tmp_path / f"{c[0]}_{c[1]}.png", seed=k)
        poses[c] = (0.3 * c[0], 0.3 * c[1], 0.0)
    write_poses(tmp_path / "poses.csv", poses)
    (tmp_path / "depth").mkdir()
    h, w = depth_shape
    mm = (1000 * np.arange(h)[:, None] + np.arange(w)[None, :]).astype(np.uint16)
    for c in cells if depth_cells is None else depth_cells:
        assert cv2.imwrite(str(tmp_path / "depth" / f"{c[0]}_{c[1]}.png"), mm)
    return tmp_path


def test_distance_panoramas_read_in_metres(tmp_path):
    db = load_database(_depth_db(tmp_path))
    assert db.has_depth
    d = db.distance(0, 1)
    assert d.shape == (20, 60) and d.dtype == np.float32
    assert d[3, 7] == pytest.approx(3.007) and d[19, 59] == pytest.approx(19.059)


def test_a_database_without_depth_still_loads_and_says_so(tmp_path):
    _png(tmp_path / "0_0.png")
    write_poses(tmp_path / "poses.csv", {(0, 0): (0.0, 0.0, 0.0)})
    db = load_database(tmp_path)
    assert not db.has_depth
    with pytest.raises(DatabaseError, match="--depth"):
        db.distance(0, 0)


def test_depth_folder_must_match_the_images(tmp_path):
    with pytest.raises(DatabaseError, match=r"depth: expected the same cells .* 1 missing \(0_1\)"):
        load_database(_depth_db(tmp_path / "a", depth_cells=[(0, 0)]))
    with pytest.raises(DatabaseError, match=r"expected a grey distance panorama of \(20, 60\)"):
        load_database(_depth_db(tmp_path / "b", depth_shape=(20, 61)))
