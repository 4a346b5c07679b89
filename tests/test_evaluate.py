"""Tests of the homing evaluation: metrics on hand-made vector fields, then the image pipeline.

The metric tests build a grid and a vector field whose errors are known by construction (the
true direction home computed here from the geometry, independently of ``topo_nav.paper.evaluate``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from topo_nav.errors import InputError
from topo_nav.paper.evaluate import aae_stats, angular_errors, returns_home

SPACING = 0.3
NX, NY = 6, 9
ORIGIN = (1.0, -2.0)


def grid(seed: int = 0, random_headings: bool = True, skip: tuple = ()):
    """Cells, poses of a NX x NY grid at SPACING from ORIGIN, headings random or 0."""
    rng = np.random.default_rng(seed)
    cells = [(i, j) for i in range(NX) for j in range(NY) if (i, j) not in skip]
    c = np.array(cells)
    th = rng.uniform(-math.pi, math.pi, len(cells)) if random_headings else np.zeros(len(cells))
    poses = np.column_stack((ORIGIN[0] + SPACING * c[:, 0], ORIGIN[1] + SPACING * c[:, 1], th))
    return cells, c, poses


def field_towards(poses, home_xy, rotate_deg=0.0, scale=1.0):
    """Homing vectors in each robot frame: the true direction home turned by rotate_deg."""
    dx = home_xy[0] - poses[:, 0]
    dy = home_xy[1] - poses[:, 1]
    ang = np.arctan2(dy, dx) - poses[:, 2] + math.radians(rotate_deg)
    return scale * np.column_stack((np.cos(ang), np.sin(ang)))


def field_home(home_cell, seed=0, random_headings=True, skip=(), rotate_deg=0.0, scale=1.0):
    """A grid (see :func:`grid`) and the field towards its cell ``home_cell``.

    Returns:
        cells, c, poses, index of the home cell, (N, 2) vectors.
    """
    cells, c, poses = grid(seed, random_headings, skip)
    home = cells.index(home_cell)
    return cells, c, poses, home, field_towards(poses, poses[home, :2], rotate_deg, scale)


def test_perfect_field_zero_error_full_return():
    cells, c, poses, home, u = field_home((2, 4), scale=3.7)
    ae = angular_errors(u, poses, poses[home, :2])
    others = np.arange(len(cells)) != home
    assert np.nanmax(ae[others]) < 1e-9
    ok = returns_home(u, poses, c, home, SPACING)
    assert ok[others].all()
    assert not ok[home]


def test_rotated_field_has_that_error():
    cells, _, poses = grid(seed=1)
    home = cells.index((4, 1))
    for deg in (30.0, -30.0, 170.0):
        u = field_towards(poses, poses[home, :2], rotate_deg=deg)
        ae = angular_errors(u, poses, poses[home, :2])
        others = np.arange(len(cells)) != home
        np.testing.assert_allclose(np.degrees(ae[others]), abs(deg), atol=1e-9)


def test_heading_is_taken_into_account():
    # vectors correct in the world frame but reported as if heading were 0: errors = |theta|
    cells, _, poses = grid(seed=2)
    home = cells.index((3, 3))
    world = field_towards(poses * np.array([1, 1, 0]), poses[home, :2])
    ae = angular_errors(world, poses, poses[home, :2])
    expect = np.abs((poses[:, 2] + math.pi) % (2 * math.pi) - math.pi)
    others = np.arange(len(cells)) != home
    np.testing.assert_allclose(ae[others], expect[others], atol=1e-9)


def test_vectors_pointing_away_never_return():
    _, c, poses, home, u = field_home((2, 4), seed=3, rotate_deg=180.0)
    ok = returns_home(u, poses, c, home, SPACING)
    assert not ok.any()


def test_failed_cell_stops_its_walk_only():
    # a far corner without a direction: its own walk fails; straight walks of the others
    # toward home never come near it
    cells, c, poses, home, u = field_home((1, 1), seed=4, random_headings=False)
    corner = cells.index((NX - 1, NY - 1))
    u[corner] = np.nan
    ok = returns_home(u, poses, c, home, SPACING)
    others = [k for k in range(len(cells)) if k not in (home, corner)]
    assert ok[others].all()
    assert not ok[corner]
    u[corner] = 0.0  # a zero vector has no direction either
    assert not returns_home(u, poses, c, home, SPACING)[corner]


def test_walk_uses_the_nearest_cell_and_skipped_cells():
    # cells skipped (as inside an obstacle) are stood in for by their neighbours
    skip = ((3, 3), (3, 4), (4, 4))
    cells, c, poses, home, u = field_home((0, 0), seed=5, skip=skip)
    ok = returns_home(u, poses, c, home, SPACING)
    assert ok[np.arange(len(cells)) != home].all()
    # every cell pointing along world +x, away from home at (0, 0): every walk leaves the grid
    u2 = np.column_stack((np.cos(-poses[:, 2]), np.sin(-poses[:, 2])))
    ok2 = returns_home(u2, poses, c, home, SPACING)
    assert not ok2.any()


def test_step_budget_limits_the_walk():
    cells, c, poses, home, u = field_home((0, 0), seed=6, random_headings=False)
    far = cells.index((NX - 1, NY - 1))
    dist = math.hypot(NX - 1, NY - 1)  # in spacings; needs ceil(dist - 1) steps
    need = math.ceil(dist - 1.0)
    assert returns_home(u, poses, c, home, SPACING, max_steps=need)[far]
    assert not returns_home(u, poses, c, home, SPACING, max_steps=need - 1)[far]


def test_aae_stats_known_values():
    nan = np.nan
    ae = np.radians(np.array([[nan, 10.0, 20.0], [30.0, nan, nan], [nan, nan, nan]]))
    aae, st = aae_stats(ae)
    np.testing.assert_allclose(np.degrees(aae[:2]), [15.0, 30.0])
    assert np.isnan(aae[2])
    assert math.degrees(st.taae) == pytest.approx(22.5)
    assert math.degrees(st.aae_min) == pytest.approx(15.0)
    assert math.degrees(st.aae_max) == pytest.approx(30.0)
    assert math.degrees(st.aae_std) == pytest.approx(7.5)


def test_metric_input_errors():
    cells, c, poses = grid()
    with pytest.raises(InputError, match="one pose per vector"):
        angular_errors(np.zeros((3, 2)), poses, (0, 0))
    with pytest.raises(InputError, match="home index"):
        returns_home(np.zeros((len(cells), 2)), poses, c, len(cells), SPACING)
    with pytest.raises(InputError, match="spacing"):
        returns_home(np.zeros((len(cells), 2)), poses, c, 0, 0.0)


# --------------------------------------------------------------------------- the image pipeline

WORLD = "office"


@pytest.fixture(scope="module")
def small_db(tmp_path_factory):
    """A 3 x 4 grid at 0.3 m, 512 x 96 panoramas, random headings (so the vote has work)."""
    from sim.camera import CameraParams
    from sim.record import record_grid

    out = tmp_path_factory.mktemp("eval") / "small"
    return record_grid(
        WORLD, out, nx=3, ny=4, spacing=0.3, random_headings=True, seed=2,
        camera=CameraParams(width=512, height=96),
    )  # fmt: skip


def test_pipeline_shapes_counts_and_report(small_db, tmp_path):
    from topo_nav.paper.evalplots import write_report
    from topo_nav.paper.evaluate import evaluate_homing

    methods = ("ssvs", "hsvs", "bovs")
    res = evaluate_homing([small_db], methods, "both", snapshots=5)
    n = len(small_db)
    assert res.timing.n_images == n  # one extraction per image, snapshots reused
    assert res.timing.n_pairs == 5 * (n - 1)
    assert res.timing.n_vectors == 5 * (n - 1) * len(methods) * 2
    for m in methods:
        for s in ("on", "off"):
            f = res.field_of(small_db.name, m, s)
            assert f.vectors.shape == (5, n, 2) and f.metrics.ae.shape == (5, n)
            own = [f.cells.index(c) for c in f.snapshots]
            assert np.all(np.isnan(f.vectors[np.arange(5), own]))
            # every pair is either failed or has an angular error, never both
            has_ae = np.isfinite(f.metrics.ae)
            assert not np.any(has_ae & f.failed)
            assert has_ae.sum() + f.failed.sum() == f.n_pairs == 5 * (n - 1)
            assert f.row()["pairs"] == 5 * (n - 1)
    # the scale laws point home better than chance (90 deg) with outlier rejection
    assert res.field_of(small_db.name, "ssvs", "on").metrics.stats.taae < math.radians(60)
    files = {p.name for p in write_report(res, tmp_path)}
    assert {"table1.md", "table1.json", "aae.json"} <= files
    assert f"fig9_vectors_{small_db.name}_on.png" in files
    assert f"fig9_aae_{small_db.name}_off.png" in files
    table = json.loads((tmp_path / "table1.json").read_text())
    assert [(r["method"], r["outliers"]) for r in table["rows"]] == [
        (m, s) for m in methods for s in ("on", "off")
    ]
    assert set(table["rows"][0]["databases"][small_db.name]) >= {"TAAE", "min", "max", "std", "RR"}


def test_vote_heading_against_true_heading(small_db):
    # With random headings BOVS needs the heading change. Given the truth it homes well; given
    # the vote's rotation it is worse -- the vote errs by ~6 deg (median, 16 deg max) on this
    # grid, as large as the bearing changes BOVS homes on (the paper: BOVS needs a heading
    # "in general vague using visual compass methods") -- but far better than a rotation of
    # the wrong sign or none, which with random headings leaves BOVS near chance (90 deg).
    # Measured (random:3, 512 x 96): truth 20.6 deg, vote 55.5 deg.
    from topo_nav.paper.evaluate import evaluate_homing

    vote = evaluate_homing([small_db], ("bovs",), "on", snapshots=4, heading="vote")
    truth = evaluate_homing([small_db], ("bovs",), "on", snapshots=4, heading="truth")
    tv = vote.field_of(small_db.name, "bovs", "on").metrics.stats.taae
    tt = truth.field_of(small_db.name, "bovs", "on").metrics.stats.taae
    assert tt < math.radians(35)
    assert tt < tv < math.radians(75)


def test_dynamic_study_needs_a_current_set(small_db):
    from topo_nav.paper.evaluate import dynamic_study

    with pytest.raises(InputError, match="current/ set"):
        dynamic_study(small_db)


def test_evaluate_input_errors(small_db):
    from topo_nav.paper.evaluate import evaluate_homing

    with pytest.raises(InputError, match="expected methods"):
        evaluate_homing([small_db], ("nope",))
    with pytest.raises(InputError, match="outliers"):
        evaluate_homing([small_db], ("ssvs",), "sometimes")
    with pytest.raises(InputError, match="not in it: 9_9"):
        evaluate_homing([small_db], ("ssvs",), snapshots=[(9, 9)])


@pytest.mark.slow
def test_ssvs_with_outlier_rejection_beats_hsvs_in_office(tmp_path):
    # The paper (Table I) finds SSVS more precise than HSVS. Measured here on a 5 x 5 grid at
    # 0.3 m in the bundled office, 1014 x 172 panoramas, fixed heading, every cell a snapshot:
    # SSVS (outliers on) TAAE 13.3 deg against HSVS (outliers on) 15.1 deg; RR 0.980 vs 0.977.
    # (On random:5, 6 x 6, it does not hold: SSVS 19.5 against HSVS 18.1 deg; ssvs_norm 16.9.)
    from sim.record import record_grid
    from topo_nav.paper.evaluate import evaluate_homing

    db = record_grid(WORLD, tmp_path / "office5", nx=5, ny=5, spacing=0.3, seed=0)
    res = evaluate_homing([db], ("ssvs", "hsvs"), "on")
    ssvs = res.field_of(db.name, "ssvs", "on")
    hsvs = res.field_of(db.name, "hsvs", "on")
    assert ssvs.n_failed == hsvs.n_failed == 0
    assert ssvs.metrics.stats.taae < hsvs.metrics.stats.taae
    assert ssvs.return_ratio >= 0.95


# --------------------------------------------------------------------------- oracle, parallax, bins

PW, PH = 720, 120  # panorama of the oracle tests [px], rows equal angle from +30 to -30 deg
E_MAX = math.radians(30.0)
MOUNT = 0.5  # [m] optical centre above the floor
WALL = 3.0  # [m] a flat wall x = 3, facing both cameras


def _ray(col, row):
    """Bearing and elevation [rad] of panorama pixel coordinates (the project's convention)."""
    return math.pi - 2 * math.pi * col / PW, E_MAX - (row + 0.5) * 2 * E_MAX / PH


def _pixel(bearing, elevation):
    col = ((math.pi - bearing) * PW / (2 * math.pi)) % PW
    return col, (E_MAX - elevation) * PH / (2 * E_MAX) - 0.5


def _wall_distance_panorama(x, y, theta):
    """(PH, PW) distance [m] from a camera at (x, y, MOUNT) heading theta to the wall x = WALL
    along every pixel's ray (60 m where the ray runs away from it)."""
    b, e = _ray(np.arange(PW)[None, :], np.arange(PH)[:, None])
    along_x = np.cos(e) * np.cos(b + theta)
    with np.errstate(divide="ignore"):
        d = np.where(along_x > 1e-6, (WALL - x) / along_x, 60.0)
    return d.astype(np.float32)


def _features(cols, rows):
    from topo_nav.homing.features import Features

    n = len(cols)
    bearings = np.array([_ray(c, 0)[0] for c in cols])
    return Features(
        bearings=(bearings + math.pi) % (2 * math.pi) - math.pi, scales=np.full(n, 4.0),
        descriptors=np.zeros((n, 128), np.uint8), columns=np.asarray(cols, float),
        rows=np.asarray(rows, float), responses=np.ones(n, np.float32), width=PW, height=PH,
    )  # fmt: skip


def test_oracle_ratios_equal_the_true_distance_ratios_on_a_wall():
    # Points on the wall x = 3, seen from home (0, 0) heading 0 and from (0.8, 0.5) heading 0.3:
    # their 3-D distances from both optical centres give the true ratio d*/d; the oracle reads
    # the distances from the two distance panoramas at the points' pixels.
    from topo_nav.homing.laws import Matches
    from topo_nav.paper.evaluate.oracle import keypoint_distances, oracle_matches

    home, cur = (0.0, 0.0, 0.0), (0.8, 0.5, 0.3)
    pts = [(WALL, y, z) for y in (-1.5, -0.4, 0.3, 1.2) for z in (0.25, 0.7, 1.1)]
    views = []
    for x, y, th in (home, cur):
        pix = [_pixel(math.atan2(py - y, px - x) - th,
                      math.atan2(pz - MOUNT, math.hypot(px - x, py - y))) for px, py, pz in pts]
        feats = _features([c for c, _ in pix], [r for _, r in pix])
        views.append((feats, keypoint_distances(feats, _wall_distance_panorama(x, y, th))))
    (f_home, d_home), (f_cur, d_cur) = views
    truth = [math.dist(p, (*home[:2], MOUNT)) / math.dist(p, (*cur[:2], MOUNT)) for p in pts]
    assert d_home == pytest.approx([math.dist(p, (0.0, 0.0, MOUNT)) for p in pts], rel=0.01)
    m = Matches(f_cur.bearings, f_cur.scales, f_home.bearings, f_home.scales * 1.5)
    o = oracle_matches(m, d_cur, d_home)
    assert o.scales / o.ref_scales == pytest.approx(truth, rel=0.01)
    assert np.array_equal(o.ref_scales, m.ref_scales) and np.array_equal(o.bearings, m.bearings)


def _twin_db(tmp_path, depth=True):
    """Two cells 1 m apart with the same panorama; distances 2 m everywhere at (0, 0), 4 m at
    (1, 0)."""
    import cv2

    from topo_nav.homing.synthetic import synthetic_panorama
    from topo_nav.paper.database import load_database, write_poses

    pano = synthetic_panorama(PW, PH, seed=4)
    img = np.clip(255 * pano, 0, 255).astype(np.uint8) if pano.dtype != np.uint8 else pano
    (tmp_path / "depth").mkdir(parents=True)
    for i, mm in ((0, 2000), (1, 4000)):
        assert cv2.imwrite(str(tmp_path / f"{i}_0.png"), img)
        if depth:
            assert cv2.imwrite(str(tmp_path / "depth" / f"{i}_0.png"),
                               np.full((PH, PW), mm, np.uint16))  # fmt: skip
    if not depth:
        (tmp_path / "depth").rmdir()
    write_poses(tmp_path / "poses.csv", {(0, 0): (0.0, 0.0, 0.0), (1, 0): (1.0, 0.0, 0.0)})
    return load_database(tmp_path)


def test_oracle_reaches_the_laws_through_evaluate_homing(tmp_path):
    # Identical images: SIFT sees no scale change, so ssvs gives a zero vector (failed). The
    # oracle's ratios are 2/4 from (1, 0) to home (0, 0) and 4/2 the other way, so
    # u = sum (s* - s) c_i is 0.5 sum s* c_i one way and -sum s* c_i the other: u_10 = -2 u_01.
    from topo_nav.errors import DatabaseError
    from topo_nav.paper.evaluate import evaluate_homing

    db = _twin_db(tmp_path / "twin")
    res = evaluate_homing([db], ("ssvs", "ssvs+oracle"), "off")
    sift, oracle = (res.field_of(db.name, m, "off") for m in ("ssvs", "ssvs+oracle"))
    assert sift.failed.sum() == 2 and oracle.failed.sum() == 0
    u = oracle.vectors  # (snapshot, current, 2)
    assert u[0, 1] == pytest.approx(-0.5 * u[1, 0], rel=1e-9)
    assert np.hypot(*u[0, 1]) > 0
    from topo_nav.paper.evalplots import write_report

    files = {p.name for p in write_report(res, tmp_path / "report")}
    assert {"by_distance.md", "catchment_twin_off.png"} <= files
    text = (tmp_path / "report" / "by_distance.md").read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith("| ssvs+oracle |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # the two cells are 1 m apart: both pairs in the 1-1.5 m bin and in 0.5-2 m, no other
    assert [c.endswith("(2)") for c in cells[1:]] == [False, False, True, False, False, True]
    with pytest.raises(DatabaseError, match="--depth"):
        evaluate_homing([_twin_db(tmp_path / "plain", depth=False)], ("hsvs+oracle",))
    with pytest.raises(InputError, match="expected methods"):
        evaluate_homing([db], ("bovs+oracle",))  # bovs uses no scale: no oracle variant


def test_variants_follow_each_method():
    from topo_nav.paper.evaluate import with_variants

    assert with_variants(["ssvs", "bovs", "parallax", "sovs", "ssvs"], oracle=True) == (
        "ssvs", "ssvs+oracle", "bovs", "parallax", "sovs", "sovs+oracle")  # fmt: skip
    assert with_variants(["hsvs", "parallax"], oracle=True, verified=True) == (
        "hsvs", "hsvs+oracle", "hsvs+verified", "hsvs+oracle+verified", "parallax",
        "parallax+verified")  # fmt: skip
    assert with_variants(["alv", "alv"]) == ("alv",)


def test_parallax_points_home_from_near_a_home_among_far_landmarks():
    # Landmarks on a circle of 8 m round home; the robot 0.4 m off home, turned by 0.7 rad.
    # First order in 0.4 / 8 the parallax fit recovers the offset: the direction home is the
    # geometry's to a degree or two.
    from topo_nav.homing.laws import Matches
    from topo_nav.paper.evaluate.vectors import law_vector

    ang = np.linspace(-math.pi, math.pi, 40, endpoint=False)
    lx, ly = 8.0 * np.cos(ang), 8.0 * np.sin(ang)
    x, y, th = 0.3, -0.25, 0.7
    b = np.arctan2(ly - y, lx - x) - th
    m = Matches(b, np.ones(40), np.arctan2(ly, lx), np.ones(40))
    u = law_vector("parallax", m, None)
    want = math.atan2(-y, -x) - th
    err = (math.atan2(u[1], u[0]) - want + math.pi) % (2 * math.pi) - math.pi
    assert abs(err) < math.radians(2.0)
    assert law_vector("parallax", Matches(b[:2], np.ones(2), ang[:2], np.ones(2)), None) is None


def test_by_distance_bins_by_hand():
    from topo_nav.paper.evaluate import by_distance

    home = np.array([[0.0, 0.0, 0.0]])
    starts = np.array([[0.0, 0.0, 0], [0.3, 0.0, 0], [0.0, 0.4, 0], [0.6, 0.8, 0], [1.2, 0, 0],
                       [2.5, 0.0, 0]])  # fmt: skip  # distances 0, 0.3, 0.4, 1.0, 1.2, 2.5 m
    ae = np.radians([[np.nan, 10.0, 20.0, 30.0, np.nan, 50.0]])
    failed = np.array([[False, False, False, False, True, False]])
    returned = np.array([[False, True, False, True, False, True]])
    b = by_distance(ae, returned, failed, starts, home, (0.0, 0.5, 1.5, 3.0))
    assert b.pairs.tolist() == [2, 2, 1]  # the own cell left out
    assert b.failed.tolist() == [0, 1, 0]
    assert np.degrees(b.mean_ae) == pytest.approx([15.0, 30.0, 50.0])
    assert b.returned.tolist() == [0.5, 0.5, 1.0]
    assert b.rows()[1] == {"from_m": 0.5, "to_m": 1.5, "pairs": 2, "failed": 1, "mean_AE": 30.0,
                           "median_AE": 30.0, "RR": 0.5}  # fmt: skip
    with pytest.raises(InputError, match="increasing"):
        by_distance(ae, returned, failed, starts, home, (0.0, 0.0))
