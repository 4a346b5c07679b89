"""Tests of image databases: Bielefeld files, bad folders, and a recorded grid loading back."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from topo_nav.database import load_database, read_poses, write_poses
from topo_nav.errors import DatabaseError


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
