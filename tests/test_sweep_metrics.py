"""Path metrics of the sweep (sim/sweep/metrics.py): known answers derived by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.sweep.metrics import distance_to_polyline, dtw, lateral_rmse, ndtw, resample, thin
from topo_nav.errors import InputError

LINE = np.array([[0.0, 0.0], [10.0, 0.0]])


def test_resample_spacing_and_ends():
    # an L of 1 m + 0.5 m: 1.5 m / 0.05 m = 30 gaps, 31 points, every one 0.05 m from the next
    p = resample([[0, 0], [1, 0], [1, 0.5]], 0.05)
    assert len(p) == 31
    np.testing.assert_allclose(p[0], [0, 0])
    np.testing.assert_allclose(p[-1], [1, 0.5])
    np.testing.assert_allclose(np.hypot(*np.diff(p, axis=0).T), 0.05, atol=1e-12)


def test_resample_last_gap_shorter_and_repeated_points():
    p = resample([[0, 0], [0, 0], [0.12, 0]], 0.05)  # 0, 0.05, 0.10, 0.12
    np.testing.assert_allclose(p[:, 0], [0, 0.05, 0.10, 0.12])
    assert len(resample([[2, 3], [2, 3]])) == 1


def test_distance_to_polyline_segments_and_ends():
    d = distance_to_polyline([[5, 2], [-3, 4], [12, 0]], LINE)
    # above the middle: 2; beyond the start: the 3-4-5 triangle to (0, 0); past the end: 2
    np.testing.assert_allclose(d, [2.0, 5.0, 2.0])


@pytest.mark.parametrize("offset", [0.1, 0.25, 1.0])
def test_lateral_rmse_of_parallel_path_is_the_offset(offset):
    assert lateral_rmse(LINE + np.array([0.0, offset]), LINE) == pytest.approx(offset, abs=1e-12)


def test_lateral_rmse_of_half_on_half_off():
    # first half on the line, second half 0.2 m off (a step across): RMS = sqrt(mean(d^2))
    driven = [[0, 0], [5, 0], [5, 0.2], [10, 0.2]]
    d = distance_to_polyline(resample(driven), LINE)
    assert lateral_rmse(driven, LINE) == pytest.approx(math.sqrt(np.mean(d**2)))
    # 101 samples on the line (0..5 m), 4 on the step (0.05..0.2 m off), 100 at 0.2 m
    expected = math.sqrt((0.05**2 + 0.1**2 + 0.15**2 + 0.2**2 + 100 * 0.2**2) / 205)
    assert lateral_rmse(driven, LINE) == pytest.approx(expected, rel=1e-9)


def test_ndtw_identical_paths_is_one():
    assert ndtw(LINE, LINE) == pytest.approx(1.0)


@pytest.mark.parametrize("offset", [0.05, 0.25, 0.5])
def test_ndtw_of_parallel_path(offset):
    # every point matches its counterpart at distance d: DTW = |R| d, nDTW = exp(-d / 0.25)
    expected = math.exp(-offset / 0.25)
    assert ndtw(LINE, LINE + np.array([0.0, offset])) == pytest.approx(expected, rel=1e-9)


def test_dtw_by_hand():
    # r = (0,0),(1,0); q = (0,0),(0.5,0),(1,0): best alignment (0-0, 0-1 or 1-1, 1-2): 0.5
    assert dtw(np.array([[0, 0], [1, 0]]), np.array([[0, 0], [0.5, 0], [1, 0]])) == 0.5
    # a single point against two: both distances count
    assert dtw(np.array([[0, 0]]), np.array([[1, 0], [2, 0]])) == 3.0


def test_ndtw_penalises_a_short_stop_more_than_a_detour():
    # The taught LINE resampled every 0.05 m: |R| = 201 samples; d_th = 0.25 m.
    # A 1 m out-and-back detour at x = 5: its 40 extra samples (5, y) all match R's (5, 0),
    # up 0.05..1.0 (sum 0.05 * 210 = 10.5) and down 0.95..0 (0.05 * 190 = 9.5): DTW = 20.
    detour = [[0, 0], [5, 0], [5, 1], [5, 0], [10, 0]]
    # Stopping 2 m short at x = 8: R's last 40 samples (8.05..10) all match (8, 0),
    # 0.05..2.0: DTW = 0.05 * 820 = 41.
    short = [[0, 0], [8, 0]]
    assert ndtw(LINE, detour) == pytest.approx(math.exp(-20 / (201 * 0.25)), rel=1e-9)
    assert ndtw(LINE, short) == pytest.approx(math.exp(-41 / (201 * 0.25)), rel=1e-9)
    assert ndtw(LINE, short) < ndtw(LINE, detour) < 1.0


def test_thin_keeps_ends_and_caps():
    pts = np.column_stack([np.arange(1000.0), np.zeros(1000)])
    out = thin(pts, 400)
    assert len(out) <= 400
    assert out[0] == [0.0, 0.0]
    assert out[-1] == [999.0, 0.0]


def test_bad_paths_raise():
    with pytest.raises(InputError, match="array of x, y"):
        lateral_rmse(np.zeros((3, 3)), LINE)
    with pytest.raises(InputError, match="step > 0"):
        resample(LINE, 0.0)
    with pytest.raises(InputError):
        ndtw(np.empty((0, 2)), LINE)
