"""Point-landmark world: observation model, trajectory metrics, simulated homing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from topo_nav.errors import InputError
from topo_nav.homing.laws import METHODS, homing_vector
from topo_nav.paper.pointworld import (
    DEFAULT_HOME,
    DEFAULT_ROOM,
    DEFAULT_START,
    Noise,
    PointWorld,
    make_world,
    mean_abs_curvature,
    observe,
    path_length,
    simulate_homing,
)

# --- observe: hand-computed bearings and scales ---------------------------------------------


def test_landmark_straight_ahead_and_to_the_left():
    # landmarks at (5, 0) size 2, at (0, 3) size 1.5, at (-4, 0) size 1; robot at the origin
    world = PointWorld(np.array([[5.0, 0.0], [0.0, 3.0], [-4.0, 0.0]]), np.array([2.0, 1.5, 1.0]))
    obs = observe(world, (0.0, 0.0, 0.0), focal=10.0)
    # ahead: bearing 0, scale 2 * 10 / 5 = 4; left: +pi/2, 1.5 * 10 / 3 = 5; behind: -pi (wrapped)
    np.testing.assert_allclose(obs.bearings, [0.0, np.pi / 2, -np.pi], atol=1e-12)
    np.testing.assert_allclose(obs.scales, [4.0, 5.0, 2.5])
    np.testing.assert_allclose(obs.distances, [5.0, 3.0, 4.0])


def test_bearing_is_relative_to_the_heading():
    world = PointWorld(np.array([[0.0, 3.0], [-4.0, 0.0]]), np.array([1.0, 1.0]))
    # facing +y: the landmark at (0, 3) is straight ahead, the one at (-4, 0) on the left
    obs = observe(world, (0.0, 0.0, np.pi / 2))
    np.testing.assert_allclose(obs.bearings, [0.0, np.pi / 2], atol=1e-12)
    # from (1, 1) facing +y, (0, 3) is ahead-left: atan2(2, -1) - pi/2
    obs = observe(world, (1.0, 1.0, np.pi / 2))
    assert obs.bearings[0] == pytest.approx(math.atan2(2.0, -1.0) - np.pi / 2)


def test_scale_grows_moving_toward_a_landmark():
    world = PointWorld(np.array([[10.0, 2.0]]), np.array([1.0]))
    xs = np.linspace(0.0, 8.0, 9)
    scales = [observe(world, (x, 2.0, 0.3)).scales[0] for x in xs]
    assert np.all(np.diff(scales) > 0)
    assert scales[-1] == pytest.approx(1.0 / 2.0)  # S f / l = 1 * 1 / 2


def test_noise_is_reproducible_by_seed():
    world = make_world(3, 200)
    noise = Noise(bearing_std=0.01, scale_rel_std=0.05)
    a = observe(world, (1.0, 2.0, 0.1), noise=noise, rng=42)
    b = observe(world, (1.0, 2.0, 0.1), noise=noise, rng=42)
    c = observe(world, (1.0, 2.0, 0.1), noise=noise, rng=43)
    np.testing.assert_array_equal(a.bearings, b.bearings)
    np.testing.assert_array_equal(a.scales, b.scales)
    assert not np.array_equal(a.bearings, c.bearings)
    clean = observe(world, (1.0, 2.0, 0.1))
    np.testing.assert_array_equal(a.distances, clean.distances)
    # the noise has the stated size (200 samples: std within 25 %)
    db = np.angle(np.exp(1j * (a.bearings - clean.bearings)))
    assert np.std(db) == pytest.approx(0.01, rel=0.25)
    assert np.std(np.log(a.scales / clean.scales)) == pytest.approx(0.05, rel=0.25)


def test_noise_without_a_seed_is_refused():
    with pytest.raises(InputError, match="seed"):
        observe(make_world(0, 5), (0.0, 0.0, 0.0), noise=Noise(0.01, 0.0))


def test_bad_inputs_name_what_was_expected():
    world = make_world(0, 5)
    with pytest.raises(InputError, match=r"\(x, y, theta\)"):
        observe(world, (0.0, 0.0))
    with pytest.raises(InputError, match="shape"):
        PointWorld(np.zeros((3, 3)), np.ones(3))
    with pytest.raises(InputError, match="positive"):
        PointWorld(np.zeros((2, 2)), np.array([1.0, 0.0]))


# --- make_world -----------------------------------------------------------------------------


def test_make_world_puts_landmarks_on_the_walls():
    xmin, xmax, ymin, ymax = DEFAULT_ROOM
    world = make_world(7, 500)
    x, y = world.positions.T
    on_wall = np.isclose(x, xmin) | np.isclose(x, xmax) | np.isclose(y, ymin) | np.isclose(y, ymax)
    assert on_wall.all()
    assert (x >= xmin - 1e-9).all() and (x <= xmax + 1e-9).all()
    assert (y >= ymin - 1e-9).all() and (y <= ymax + 1e-9).all()
    # uniform along the perimeter: each wall holds about its share of the 280 m perimeter
    assert np.mean(np.isclose(y, ymin)) == pytest.approx(80 / 280, abs=0.07)
    assert np.mean(np.isclose(x, xmax)) == pytest.approx(60 / 280, abs=0.07)
    assert world.sizes.min() >= 0.5 and world.sizes.max() <= 1.5
    again = make_world(7, 500)
    np.testing.assert_array_equal(world.positions, again.positions)
    assert not np.array_equal(world.positions, make_world(8, 500).positions)


def test_default_geometry_is_about_40_m():
    assert math.dist(DEFAULT_START[:2], DEFAULT_HOME[:2]) == pytest.approx(39.85, abs=0.01)


# --- trajectory metrics ---------------------------------------------------------------------


def test_metrics_of_known_paths():
    line = np.column_stack((np.linspace(0, 10, 11), np.linspace(0, 5, 11)))
    assert path_length(line) == pytest.approx(math.hypot(10, 5))
    assert mean_abs_curvature(line) == 0.0
    # a circle of radius 4: curvature 1/4 (the polygon's turning 2 pi over its perimeter)
    t = np.linspace(0, 2 * np.pi, 2001)
    circle = 4.0 * np.column_stack((np.cos(t), np.sin(t)))
    assert mean_abs_curvature(circle) == pytest.approx(0.25, rel=1e-3)
    # an L: one right-angle turn over 2 m; repeated points are ignored
    ell = np.array([[0, 0], [1, 0], [1, 0], [1, 1]], dtype=float)
    assert mean_abs_curvature(ell) == pytest.approx((np.pi / 2) / 2.0)
    # a zig-zag turns both ways: the absolute value counts both
    zig = np.array([[0, 0], [1, 1], [2, 0], [3, 1]], dtype=float)
    assert mean_abs_curvature(zig) == pytest.approx(2 * (np.pi / 2) / (3 * math.sqrt(2)))


# --- simulate_homing ------------------------------------------------------------------------


def _gain(world, start, home, method, fraction=1 / 60):
    """A gain whose first step covers ``fraction`` of the start-home distance."""
    ref, obs = observe(world, home), observe(world, start)
    u = homing_vector(
        method, obs.bearings, obs.scales, ref.bearings, ref.scales, start[2] - home[2]
    )
    return fraction * math.dist(start[:2], home[:2]) / np.hypot(*u)


WORLD = make_world(11, 80)
STARTS = [DEFAULT_START, (-30.0, -22.0, 0.0), (35.0, 25.0, 0.6)]


@pytest.mark.parametrize("method", METHODS)
def test_each_law_converges_in_the_point_world(method):
    for start in STARTS:
        run = simulate_homing(
            WORLD,
            start,
            DEFAULT_HOME,
            method,
            _gain(WORLD, start, DEFAULT_HOME, method),
            max_iters=1500,
            tol=0.25,
        )
        assert run.converged, (method, start, run.stop_reason, run.distances[-1])
        assert run.stop_reason == "converged"
        assert run.iterations < 1500
        assert math.dist(run.poses[-1, :2], DEFAULT_HOME[:2]) < 0.25
        # the heading is kept fixed; the metrics are consistent with the poses
        np.testing.assert_array_equal(run.poses[:, 2], start[2])
        assert len(run.distances) == len(run.scale_errors) == run.iterations + 1
        assert run.travelled + run.distances[-1] >= math.dist(start[:2], DEFAULT_HOME[:2]) - 1e-9


def test_ssvs_with_true_distances_never_raises_the_lyapunov_energy():
    # E = 1/2 sum ((s - s*)/s*)^2 and the Lyapunov weights: dE/dt <= 0 (homing-math.md), so with
    # small steps the relative scale error norm sqrt(2 E) must not increase
    run = simulate_homing(
        WORLD, STARTS[1], DEFAULT_HOME, "ssvs", 0.2, distances="true", max_iters=3000
    )
    assert run.converged
    assert np.all(np.diff(run.scale_errors) <= 1e-12)


def test_same_seed_gives_the_same_noisy_run():
    noise = Noise(bearing_std=0.02, scale_rel_std=0.02)
    kw = dict(noise=noise, max_iters=300, outlier_rejection=True, rotation_source="vote")
    gain = _gain(WORLD, DEFAULT_START, DEFAULT_HOME, "bovs")
    a = simulate_homing(WORLD, DEFAULT_START, DEFAULT_HOME, "bovs", gain, rng=5, **kw)
    b = simulate_homing(WORLD, DEFAULT_START, DEFAULT_HOME, "bovs", gain, rng=5, **kw)
    c = simulate_homing(WORLD, DEFAULT_START, DEFAULT_HOME, "bovs", gain, rng=6, **kw)
    np.testing.assert_array_equal(a.poses, b.poses)
    np.testing.assert_array_equal(a.scale_errors, b.scale_errors)
    assert not np.array_equal(a.poses, c.poses)


def test_vote_rotation_replaces_the_compass():
    start = (-18.0, 12.0, 1.0)  # heading 1 rad off the home heading
    gain = _gain(WORLD, start, DEFAULT_HOME, "bovs")
    run = simulate_homing(WORLD, start, DEFAULT_HOME, "bovs", gain, rotation_source="vote")
    assert run.converged


def test_missing_rotation_is_an_input_error():
    with pytest.raises(InputError, match="rotation"):
        simulate_homing(WORLD, DEFAULT_START, DEFAULT_HOME, "alv", 1.0, rotation_source=None)


def test_degenerate_law_ends_the_run_and_is_recorded():
    one = PointWorld(np.array([[40.0, 0.0]]), np.array([1.0]))  # SOVS needs 2 matches
    run = simulate_homing(one, DEFAULT_START, DEFAULT_HOME, "sovs", 1.0)
    assert not run.converged
    assert run.stop_reason.startswith("degenerate:")
    assert run.iterations == 0


def test_max_speed_caps_every_step():
    gain = 10 * _gain(WORLD, DEFAULT_START, DEFAULT_HOME, "ssvs")
    run = simulate_homing(
        WORLD, DEFAULT_START, DEFAULT_HOME, "ssvs", gain, max_speed=0.3, dt=0.5, max_iters=2000
    )
    steps = np.hypot(*np.diff(run.poses[:, :2], axis=0).T)
    assert steps.max() == pytest.approx(0.15)
    assert run.converged


def test_max_iters_stops_the_run():
    run = simulate_homing(WORLD, DEFAULT_START, DEFAULT_HOME, "ssvs", 1e-6, max_iters=7)
    assert (run.converged, run.stop_reason, run.iterations) == (False, "max_iters", 7)
