"""Homing laws against geometry computed here, independently of topo_nav.homing.laws."""

from __future__ import annotations

import numpy as np
import pytest

from topo_nav.errors import DegenerateInputError, InputError
from topo_nav.homing.laws import (
    METHODS,
    bearing_interaction,
    check_matches,
    homing_vector,
    sbvs_velocity,
    scale_interaction,
)


def observe(landmarks, sizes, x, y, theta):
    """Pin-hole point-landmark measurements: bearings [rad], scales, distances [m]."""
    dx, dy = landmarks[:, 0] - x, landmarks[:, 1] - y
    bearing = np.arctan2(dy, dx) - theta
    bearing = np.arctan2(np.sin(bearing), np.cos(bearing))
    dist = np.hypot(dx, dy)
    return bearing, sizes / dist, dist


def angle_between(u, v) -> float:
    """Unsigned angle between two 2-D vectors [deg]."""
    c = np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def home_direction(x, y, theta):
    """Unit direction to the origin, in the robot frame."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([c * -x + s * -y, -s * -x + c * -y])


def ring_world(n=72, radius=10.0):
    a = np.linspace(-np.pi, np.pi, n, endpoint=False)
    return np.column_stack((radius * np.cos(a), radius * np.sin(a))), np.full(n, 0.5)


def room_world(rng, n=80, half=(8.0, 5.0)):
    """Landmarks uniformly on the walls of a rectangle centred on home, random sizes."""
    t = rng.uniform(0, 1, n)
    side = rng.integers(0, 4, n)
    hx, hy = half
    x = np.where(side < 2, (2 * t - 1) * hx, np.where(side == 2, -hx, hx))
    y = np.where(side < 2, np.where(side == 0, -hy, hy), (2 * t - 1) * hy)
    return np.column_stack((x, y)), rng.uniform(0.2, 1.0, n)


@pytest.mark.parametrize("method", METHODS)
def test_symmetric_ring_every_law_points_home(method):
    # Landmarks on a circle around home: by symmetry the true home direction is the only answer.
    lm, size = ring_world()
    b0, s0, _ = observe(lm, size, 0.0, 0.0, 0.0)
    rng = np.random.default_rng(1)
    for _ in range(10):
        x, y = rng.uniform(-0.3, 0.3, 2)
        theta = rng.uniform(-np.pi, np.pi)
        b, s, _ = observe(lm, size, x, y, theta)
        u = homing_vector(method, b, s, b0, s0, rotation=theta)
        assert angle_between(u, home_direction(x, y, theta)) < 3.0, (method, x, y, theta)


@pytest.mark.parametrize("method", ["sovs", "bovs", "sbvs"])
def test_matrix_laws_with_true_distances_are_exact_near_home(method):
    # u = -L^+ e and e ~= L dp to first order: with true distances the step is exactly -dp.
    rng = np.random.default_rng(2)
    lm, size = room_world(rng)
    b0, s0, l0 = observe(lm, size, 0.0, 0.0, 0.0)
    for _ in range(10):
        x, y = rng.uniform(-0.05, 0.05, 2)
        theta = rng.uniform(-np.pi, np.pi)
        b, s, dist = observe(lm, size, x, y, theta)
        u = homing_vector(method, b, s, b0, s0, rotation=theta, distances=dist, ref_distances=l0)
        assert angle_between(u, home_direction(x, y, theta)) < 2.0
        # and the length is the displacement (first order)
        assert np.linalg.norm(u) == pytest.approx(np.hypot(x, y), rel=0.1)


@pytest.mark.parametrize("method", METHODS)
def test_every_law_is_a_descent_direction_in_a_random_room(method):
    rng = np.random.default_rng(3)
    lm, size = room_world(rng)
    b0, s0, _ = observe(lm, size, 0.0, 0.0, 0.0)
    errors = []
    for _ in range(40):
        x, y = rng.uniform(-1.0, 1.0, 2)
        theta = rng.uniform(-np.pi, np.pi)
        b, s, _ = observe(lm, size, x, y, theta)
        u = homing_vector(method, b, s, b0, s0, rotation=theta)
        errors.append(angle_between(u, home_direction(x, y, theta)))
    assert max(errors) < 90.0
    assert np.mean(errors) < 30.0


@pytest.mark.parametrize("method", ["ssvs", "ssvs_norm", "hsvs", "sovs"])
def test_scale_laws_need_no_heading(method):
    # The world-frame homing vector of a scale law does not depend on the robot's heading.
    rng = np.random.default_rng(4)
    lm, size = room_world(rng)
    b0, s0, _ = observe(lm, size, 0.0, 0.0, 0.0)
    world = []
    for theta in (0.0, 1.0, -2.5):
        b, s, _ = observe(lm, size, 0.7, -0.4, theta)
        ux, uy = homing_vector(method, b, s, b0, s0)
        c, sn = np.cos(theta), np.sin(theta)
        world.append([c * ux - sn * uy, sn * ux + c * uy])
    np.testing.assert_allclose(world[0], world[1], atol=1e-9)
    np.testing.assert_allclose(world[0], world[2], atol=1e-9)


def test_landmark_ahead_and_far_drives_forward():
    # One landmark straight ahead, smaller than at home: go forward, not sideways.
    for method in ("ssvs", "ssvs_norm", "hsvs"):
        u = homing_vector(method, [0.0], [2.0], [0.0], [4.0])
        assert u[0] > 0 and abs(u[1]) < 1e-12
    # and the constant-weight SSVS magnitude is the scale error itself
    assert homing_vector("ssvs", [np.pi / 2], [2.0], [np.pi / 2], [5.0])[1] == pytest.approx(3.0)


def test_alv_worked_example_from_homing_math():
    # Landmarks at (0, +-1), home at the origin, robot at (1, 0): u ~ (-0.71, 0).
    lm, size = np.array([[0.0, 1.0], [0.0, -1.0]]), np.ones(2)
    b0, s0, _ = observe(lm, size, 0.0, 0.0, 0.0)
    b, s, _ = observe(lm, size, 1.0, 0.0, 0.0)
    np.testing.assert_allclose(homing_vector("alv", b, s, b0, s0, rotation=0.0), [-0.7071, 0.0],
                               atol=1e-4)


def test_interaction_matrices_match_finite_differences():
    rng = np.random.default_rng(5)
    lm, size = room_world(rng, n=12)
    x, y, theta = 0.3, -0.2, 0.8
    b, s, dist = observe(lm, size, x, y, theta)
    L = np.vstack((scale_interaction(b, s, dist), bearing_interaction(b, dist)))
    eps = 1e-6
    c, sn = np.cos(theta), np.sin(theta)
    for k, (dx_r, dy_r, dth) in enumerate(((eps, 0, 0), (0, eps, 0), (0, 0, eps))):
        # a robot-frame displacement, expressed in the world frame
        b1, s1, _ = observe(lm, size, x + c * dx_r - sn * dy_r, y + sn * dx_r + c * dy_r,
                            theta + dth)
        numeric = np.concatenate(((s1 - s) / eps, np.angle(np.exp(1j * (b1 - b))) / eps))
        np.testing.assert_allclose(L[:, k], numeric, rtol=1e-4, atol=1e-6)


def test_sbvs_recovers_a_small_unknown_rotation():
    # At home but turned by 0.05 rad, without a compass: omega must undo the turn, u ~ 0.
    rng = np.random.default_rng(6)
    lm, size = room_world(rng)
    b0, s0, _ = observe(lm, size, 0.0, 0.0, 0.0)
    b, s, _ = observe(lm, size, 0.0, 0.0, 0.05)
    v = sbvs_velocity(check_matches(b, s, b0, s0))
    assert v[2] == pytest.approx(-0.05, abs=1e-9)
    assert np.linalg.norm(v[:2]) < 1e-9


# --- degenerate and bad input ---------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_no_matches_is_degenerate(method):
    with pytest.raises(DegenerateInputError, match="at least"):
        homing_vector(method, [], [], [], [], rotation=0.0)


@pytest.mark.parametrize("method", ["sovs", "bovs", "sbvs"])
def test_collinear_features_are_degenerate_for_matrix_laws(method):
    b = np.zeros(5)  # every feature straight ahead: the lateral direction is unobservable
    with pytest.raises(DegenerateInputError, match="rank"):
        homing_vector(method, b, np.full(5, 2.0), b, np.full(5, 3.0), rotation=0.0)


def test_bad_input_names_expected_and_got():
    with pytest.raises(InputError, match=r"expected scales of shape \(3,\).*got \(2,\)"):
        homing_vector("ssvs", [0, 1, 2], [1, 1], [0, 1, 2], [1, 1, 1])
    with pytest.raises(InputError, match="NaN"):
        homing_vector("ssvs", [0.0, np.nan], [1, 1], [0, 1], [1, 1])
    with pytest.raises(InputError, match="positive scales"):
        homing_vector("hsvs", [0.0], [0.0], [0.0], [1.0])
    with pytest.raises(InputError, match="expected a method in"):
        homing_vector("nope", [0.0], [1.0], [0.0], [1.0])
    with pytest.raises(InputError, match="rotation"):
        homing_vector("bovs", [0.0, 1.0], [1, 1], [0, 1], [1, 1])
    with pytest.raises(InputError, match=r"shape \(n,\)"):
        homing_vector("ssvs", np.zeros((2, 2)), [1, 1], [0, 1], [1, 1])
    with pytest.raises(InputError, match="both distances"):
        homing_vector("ssvs", [0.0], [1.0], [0.0], [1.0], distances=[1.0])
