"""The simulation study: its pieces on known answers, and a fast smoke run of the whole."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from topo_nav.errors import InputError
from topo_nav.paper.pointworld import DEFAULT_HOME, PointWorld, error_norms, make_world, observe
from topo_nav.paper.study import (
    FIGURES,
    StudyParams,
    error_fields,
    grid,
    log_fit,
    rotation_vote_maps,
    run_study,
    tune_gain,
)

QUICK = StudyParams(grid_cells=8, target_iters=60, max_iters=400)

# --- pieces ---------------------------------------------------------------------------------


def _fake(iters_of_gain, converges=lambda g: True):
    """A stand-in simulator: iterations as a known function of the gain."""

    def simulate(gain):
        return SimpleNamespace(gain=gain, iterations=iters_of_gain(gain), converged=converges(gain))

    return simulate


@pytest.mark.parametrize("gain0", [1e-4, 0.37, 500.0])
def test_tune_gain_finds_the_gain_of_the_target_count(gain0):
    # iterations = ceil(1000 / gain): the target 200 is reached at gain 5
    run = tune_gain(_fake(lambda g: math.ceil(1000.0 / g)), 200, gain0)
    assert run.converged
    assert abs(run.iterations - 200) <= 4
    assert run.gain == pytest.approx(5.0, rel=0.03)


def test_tune_gain_climbs_out_of_non_convergence():
    # below gain 2 the run never converges (a max_iters cap); above, 1000 / gain iterations
    run = tune_gain(_fake(lambda g: math.ceil(1000.0 / g), lambda g: g > 2.0), 100, 0.01)
    assert run.converged and abs(run.iterations - 100) <= 2


def test_grid_cell_centres():
    xs, ys = grid((-40.0, 40.0, -30.0, 30.0), 60)
    assert (len(xs), len(ys)) == (60, 45)
    np.testing.assert_allclose(np.diff(xs), 80 / 60)
    assert xs[0] == pytest.approx(-40 + 40 / 60) and ys[-1] == pytest.approx(30 - 40 / 60)


def test_error_fields_agree_with_observe_and_vanish_at_home():
    world = make_world(2, 40)
    xs, ys = np.array([DEFAULT_HOME[0], -5.0, 12.5]), np.array([DEFAULT_HOME[1], 7.0])
    f_scale, f_bearing = error_fields(world, DEFAULT_HOME, xs, ys)
    assert f_scale.shape == f_bearing.shape == (2, 3)
    assert f_scale[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert f_bearing[0, 0] == pytest.approx(0.0, abs=1e-12)
    ref = observe(world, DEFAULT_HOME)
    for iy, y in enumerate(ys):
        for ix, x in enumerate(xs):
            es, eb = error_norms(observe(world, (x, y, DEFAULT_HOME[2])), ref)
            assert f_scale[iy, ix] == pytest.approx(es)
            assert f_bearing[iy, ix] == pytest.approx(eb)


def test_rotation_vote_maps_known_cases():
    # landmarks on a circle of radius 10 around home; at home the view is a pure rotation (0)
    t = np.linspace(-np.pi, np.pi, 36, endpoint=False)
    world = PointWorld(
        10.0 * np.column_stack((np.cos(t), np.sin(t))), np.ones(36), (-10, 10, -10, 10)
    )
    home = (0.0, 0.0, 0.0)
    needed, outl = rotation_vote_maps(
        world, home, np.array([0.0, 5.0]), np.array([0.0]), (1.0, 0.5), (0.5, 1.0)
    )
    np.testing.assert_allclose(needed[:, 0, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(outl[:, 0, 0], 0.0)
    # off home the parallax grows: the 100 % threshold exceeds the 50 % one, outliers appear
    assert needed[0, 0, 1] > needed[1, 0, 1] > 0
    assert 0 < outl[0, 0, 1] <= 1 and outl[1, 0, 1] <= outl[0, 0, 1]
    # 5 m off centre, the landmark at (10, 0) ... (-10, 0): the one behind the motion moves most;
    # the largest parallax |beta - beta*| of any landmark bounds the 100 % threshold from below
    ref = observe(world, home)
    d = np.angle(np.exp(1j * (observe(world, (5.0, 0.0, 0.0)).bearings - ref.bearings)))
    assert needed[0, 0, 1] >= 0.5 * (d.max() - d.min()) - 1e-9


def test_log_fit_of_an_exponential():
    slope, r2 = log_fit(3.0 * np.exp(-0.1 * np.arange(50)))
    assert slope == pytest.approx(-0.1)
    assert r2 == pytest.approx(1.0)
    _, r2_lin = log_fit(np.linspace(10.0, 0.1, 50))  # linear decrease: not exponential
    assert r2_lin < 0.95


def test_bad_study_arguments():
    with pytest.raises(InputError, match="n_envs"):
        run_study("unused", n_envs=0)
    with pytest.raises(InputError, match="target_iters"):
        StudyParams(target_iters=500, max_iters=100)


# --- smoke run ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    calls = []
    result = run_study(out, seed=1, n_envs=3, params=QUICK, progress=lambda *a: calls.append(a))
    return result, calls


def test_smoke_run_writes_every_file(smoke):
    result, _ = smoke
    for name in FIGURES:
        data = (result.out_dir / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
    summary = json.loads((result.out_dir / "study.json").read_text())
    assert summary == json.loads(json.dumps(result.summary))
    for key in (
        "seed",
        "n_envs",
        "noise",
        "params",
        "geometry",
        "paper",
        "fig4",
        "fig5",
        "fig6",
        "fig7",
        "files",
        "elapsed_s",
    ):
        assert key in summary, key
    assert summary["seed"] == 1 and summary["n_envs"] == 3
    assert (
        set(summary["fig4"]["laws"])
        == set(summary["fig5"])
        == {"ssvs", "ssvs_norm", "hsvs", "sovs", "bovs", "sbvs", "alv"}
    )
    md = (result.out_dir / "study.md").read_text()
    assert "| mean travelled distance [m] | 42.1 | 41.3 |" in md
    assert {p.name for p in result.files} == set(FIGURES) | {"study.json", "study.md"}


def test_smoke_run_fig6_is_finite_and_no_shorter_than_a_straight_line(smoke):
    s = smoke[0].summary
    straight, tol = s["geometry"]["straight_line"], s["params"]["tol"]
    for dist in ("unit", "true"):
        f = s["fig6"][dist]
        assert len(f["per_env_travelled"]) == 3
        assert all(math.isfinite(v) for v in f["per_env_travelled"] + f["per_env_curvature"])
        assert f["converged_fraction"] == 1.0
        # triangle inequality: the path plus what is left to home is at least the straight line
        for travelled, left in zip(
            f["per_env_travelled"], f["per_env_final_distance"], strict=True
        ):
            assert left < tol
            assert travelled + left >= straight - 1e-9
        assert f["curvature"]["mean"] >= 0.0
    for r in s["fig4"]["laws"].values():
        assert r["converged"]
        assert abs(r["iterations"] - QUICK.target_iters) <= 0.1 * QUICK.target_iters
        assert r["travelled"] + r["final_distance"] >= straight - 1e-9


def test_smoke_run_reports_progress(smoke):
    _, calls = smoke
    done = [c[0] for c in calls]
    assert done == list(range(1, len(calls) + 1))
    assert all(c[1] == calls[-1][1] for c in calls) and done[-1] == calls[-1][1]
