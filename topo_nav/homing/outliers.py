"""Outlier rejection by rotation voting (the paper's section VII-B); its peak is a visual compass.

Hypothesis: between the current and the home view the dominant change is a pure rotation, so for
a static, distant landmark ``wrap(beta_i - beta*_i) ~= -delta_theta`` for every match i.

1. ``d_i = wrap(beta_i - beta*_i)`` for every match.
2. ``d_i`` is voted into a circular histogram of ``bin_width`` bins, smoothed circularly with a
   ``[1, 2, 1]`` kernel; the fullest bin is the peak.
3. The peak is refined by the circular mean of the votes within ``refine_window`` of it, giving
   ``rho``.
4. Inliers: ``|wrap(d_i - rho)| < threshold``; the paper uses 1.0 rad.
5. ``rotation = -rho'``: the heading change since the home view [rad], counter-clockwise
   positive, where ``rho'`` is ``rho`` refined once more by the circular mean of the inliers
   (``refine="inliers"``, the paper's choice) or left at the peak (``refine="peak"``).

Measured on the office and two_rooms grid databases (150 random snapshot/current pairs each,
true heading change known): median compass error 9.3 and 9.5 deg with the inlier mean against
9.9 and 12.9 deg at the peak. The peak is the more robust of the two when many wrong matches
fall inside the threshold by chance (they pull the mean, not the mode).

Features on moving objects form their own peaks or background and drop out.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from topo_nav.errors import DegenerateInputError, InputError
from topo_nav.homing.panorama import wrap_angle as wrap

TWO_PI = 2.0 * np.pi


class OutlierResult(NamedTuple):
    """Result of :func:`reject_outliers`; unpacks as ``inliers, rotation``.

    Attributes:
        inliers: (n,) bool, True for matches consistent with the voted rotation.
        rotation: estimated heading change ``theta - theta_home`` [rad] in [-pi, pi).
    """

    inliers: np.ndarray
    rotation: float


def _bearings(name: str, value: object) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1:
        raise InputError(f"expected {name} of shape (n,), got {arr.shape}")
    return arr


def reject_outliers(
    bearings,
    ref_bearings,
    threshold: float = 1.0,
    *,
    bin_width: float = np.deg2rad(2.0),
    refine_window: float | None = None,
    refine: str = "inliers",
) -> OutlierResult:
    """Vote the bearing differences for one rotation; flag matches that disagree.

    Args:
        bearings: (n,) bearings of the matches now [rad].
        ref_bearings: (n,) bearings of the same features at home [rad].
        threshold: inlier half-width around the voted rotation [rad], in (0, pi].
        bin_width: histogram bin width [rad].
        refine_window: half-width of the peak refinement [rad]; default 1.5 bins.
        refine: ``"inliers"`` (the compass is the circular mean of the inliers) or ``"peak"``.

    Returns:
        :class:`OutlierResult` ``(inliers, rotation)``.

    Raises:
        InputError: shapes differ, non-finite values, or a threshold/bin width out of range.
        DegenerateInputError: no matches to vote with.
    """
    b = _bearings("bearings", bearings)
    rb = _bearings("ref_bearings", ref_bearings)
    if b.shape != rb.shape:
        raise InputError(f"expected ref_bearings of shape {b.shape} like bearings, got {rb.shape}")
    if not (np.all(np.isfinite(b)) and np.all(np.isfinite(rb))):
        raise InputError("expected finite bearings, got NaN/inf")
    if not 0.0 < threshold <= np.pi:
        raise InputError(f"expected a threshold in (0, pi] rad, got {threshold}")
    if not 0.0 < bin_width <= np.pi:
        raise InputError(f"expected a bin width in (0, pi] rad, got {bin_width}")
    if refine not in ("inliers", "peak"):
        raise InputError(f"expected refine 'inliers' or 'peak', got {refine!r}")
    if b.size == 0:
        raise DegenerateInputError("rotation vote needs at least 1 match, got 0")

    d = wrap(b - rb)
    n_bins = max(1, round(TWO_PI / bin_width))
    width = TWO_PI / n_bins
    idx = np.floor((d + np.pi) / width).astype(np.int64) % n_bins
    counts = np.bincount(idx, minlength=n_bins).astype(np.float64)
    smooth = 2.0 * counts + np.roll(counts, 1) + np.roll(counts, -1)
    peak = -np.pi + (int(np.argmax(smooth)) + 0.5) * width

    window = 1.5 * width if refine_window is None else refine_window
    near = np.abs(wrap(d - peak)) <= window
    # the peak bin always holds votes after smoothing ties; fall back to it if the window is empty
    rho = peak + float(np.angle(np.mean(np.exp(1j * wrap(d[near] - peak))))) if near.any() else peak
    inliers = np.abs(wrap(d - rho)) < threshold
    if refine == "inliers" and inliers.any():
        rho = rho + float(np.angle(np.mean(np.exp(1j * wrap(d[inliers] - rho)))))
    return OutlierResult(inliers=inliers, rotation=float(wrap(-rho)))
