"""Rotation vote: known rotations in, the same rotation and the planted outliers out."""

from __future__ import annotations

import numpy as np
import pytest

from topo_nav.errors import DegenerateInputError, InputError
from topo_nav.homing.outliers import reject_outliers


def wrapped(a):
    return np.arctan2(np.sin(a), np.cos(a))


@pytest.mark.parametrize("width", [1014, 360, 77])
@pytest.mark.parametrize("k", [0, 1, 13, -40, 500])
def test_column_shift_gives_k_times_two_pi_over_width(width, k):
    # A panorama rolled by k columns: every bearing decreases by 2 pi k / W (project convention).
    rng = np.random.default_rng(k + width)
    ref = rng.uniform(-np.pi, np.pi, 300)
    now = wrapped(ref - 2 * np.pi * k / width)
    inliers, rotation = reject_outliers(now, ref)
    assert inliers.all()
    assert wrapped(rotation - 2 * np.pi * k / width) == pytest.approx(0.0, abs=1e-9)


def test_random_bearing_matches_are_flagged():
    rng = np.random.default_rng(7)
    true_rot = 0.6
    ref = rng.uniform(-np.pi, np.pi, 400)
    now = wrapped(ref - true_rot + rng.normal(0, 0.03, ref.size))
    bad = rng.random(ref.size) < 0.3
    now[bad] = rng.uniform(-np.pi, np.pi, bad.sum())  # wrong matches: bearings anywhere
    for tau in (1.0, 0.2):
        inliers, rotation = reject_outliers(now, ref, threshold=tau)
        assert rotation == pytest.approx(true_rot, abs=0.01)
        off = np.abs(wrapped(now - ref + true_rot)) >= tau + 0.02  # clearly outside the window
        assert not inliers[off].any()
        assert inliers[~bad].all()
    # with the tight threshold almost every planted outlier goes
    inliers, _ = reject_outliers(now, ref, threshold=0.2)
    assert inliers[bad].mean() < 0.12


def test_coherent_moving_object_is_rejected():
    # 35 % of the matches sit on one object that moved 1.5 rad around the robot between views.
    rng = np.random.default_rng(8)
    ref = rng.uniform(-np.pi, np.pi, 200)
    now = wrapped(ref + 0.2 + rng.normal(0, 0.02, 200))
    moving = np.arange(200) < 70
    now[moving] = wrapped(now[moving] + 1.5)
    inliers, rotation = reject_outliers(now, ref)
    assert rotation == pytest.approx(-0.2, abs=0.01)
    assert not inliers[moving].any() and inliers[~moving].all()


def test_rotation_across_the_seam():
    # Votes straddling +-pi must form one peak, not two half peaks.
    rng = np.random.default_rng(9)
    ref = rng.uniform(-np.pi, np.pi, 300)
    now = wrapped(ref - 3.13 + rng.normal(0, 0.02, 300))
    inliers, rotation = reject_outliers(now, ref, threshold=0.3)
    assert inliers.mean() > 0.99
    assert abs(wrapped(rotation - 3.13)) < 0.01


def test_bad_and_degenerate_input():
    with pytest.raises(DegenerateInputError, match="at least 1"):
        reject_outliers([], [])
    with pytest.raises(InputError, match=r"expected ref_bearings of shape \(2,\).*got \(3,\)"):
        reject_outliers([0.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(InputError, match="finite"):
        reject_outliers([np.nan], [0.0])
    with pytest.raises(InputError, match="threshold"):
        reject_outliers([0.0], [0.0], threshold=0.0)


def test_compass_is_the_inlier_mean_not_the_histogram_peak():
    # Two equal clusters 0.1 rad apart around the true rotation (parallax on either side): the
    # histogram peak sits on one cluster, the circular mean of the inliers on the truth.
    ref = np.linspace(-np.pi, np.pi, 200, endpoint=False)
    offsets = np.where(np.arange(200) % 2 == 0, -0.05, 0.05)
    now = wrapped(ref - 0.4 + offsets)
    _, by_mean = reject_outliers(now, ref)
    _, by_peak = reject_outliers(now, ref, refine="peak")
    assert by_mean == pytest.approx(0.4, abs=1e-9)
    assert abs(by_peak - 0.4) == pytest.approx(0.05, abs=0.01)
    with pytest.raises(InputError, match="refine"):
        reject_outliers(now, ref, refine="median")
