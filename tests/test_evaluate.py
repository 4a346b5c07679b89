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
