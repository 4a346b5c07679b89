"""Ground truth for the homing evaluation: true distance ratios and truly correct matches.

A database recorded with distance panoramas (``record grid --depth``, ``depth/``) knows, for
every pixel, how far the surface it sees is from the optical centre. Two things follow, each a
suffix of an evaluated method name:

- ``+oracle`` (a scale law only, :data:`SCALE_LAWS`): each current scale is replaced so that
  ``s / s* = d* / d``, the true ratio of the distances from the camera to the surface seen at
  the key point at home (``d*``) and now (``d``) (:func:`oracle_matches`). The home scales stay
  SIFT's, so each feature keeps its weight; only the ratio SIFT measures is replaced.
- ``+verified`` (any method): only the matches that are truly the same surface point are kept
  (:func:`verified`): the home key point's ray and distance put a point in the world; seen from
  the current pose it must lie within ``bearing_tol`` of the current key point's bearing and at
  the current key point's distance to within ``distance_tol`` (relative). This removes the wrong
  matches the rotation vote keeps (with a few right ones whose key points lie on a depth edge or
  apart: 40 % of its inliers over 60 random pairs of an 11 x 11 office grid at 0.4 m), so
  ``LAW+verified`` against ``LAW`` is what wrong matches cost.

``LAW+oracle+verified`` has both. Read together: ``LAW`` -> ``LAW+verified`` is the cost of
wrong matches, ``LAW+verified`` -> ``LAW+oracle+verified`` the cost of SIFT's scale measurement
on right matches, and what is left is the law's own (its model of the geometry, the spread of
the features).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import DatabaseError, InputError
from topo_nav.homing.features import Features
from topo_nav.homing.laws import METHODS, Matches
from topo_nav.homing.panorama import wrap_angle

__all__ = [
    "EVAL_METHODS",
    "ORACLE",
    "PARALLAX",
    "SCALE_LAWS",
    "VERIFIED",
    "keypoint_distances",
    "keypoint_elevations",
    "oracle_matches",
    "split_method",
    "verified",
    "with_variants",
]

PARALLAX = "parallax"
"""The navigator's bearing-parallax direction as an evaluated method."""

ORACLE = "+oracle"
"""Suffix of a scale law whose scale ratios are the true distance ratios."""

VERIFIED = "+verified"
"""Suffix of a method given only the truly correct matches."""

SCALE_LAWS: tuple[str, ...] = ("ssvs", "ssvs_norm", "hsvs", "sovs", "sbvs")
"""The laws that use scales (the others are the same with the oracle)."""

_BASE = (*METHODS, PARALLAX)
EVAL_METHODS: tuple[str, ...] = (
    *_BASE,
    *(m + ORACLE for m in SCALE_LAWS),
    *(m + VERIFIED for m in _BASE),
    *(m + ORACLE + VERIFIED for m in SCALE_LAWS),
)
"""Every method name the evaluation accepts."""

_MIN_DISTANCE = 1e-3  # [m] a distance panorama's 0 (nothing nearer than a millimetre)


def split_method(method: str) -> tuple[str, bool, bool]:
    """``(law, oracle, verified)`` of an evaluated method name.

    ``"ssvs+oracle+verified"`` -> ``("ssvs", True, True)``; ``"parallax"`` ->
    ``("parallax", False, False)``.

    Raises:
        InputError: a name not in :data:`EVAL_METHODS`.
    """
    if method not in EVAL_METHODS:
        raise InputError(f"expected methods from {', '.join(EVAL_METHODS)}, got {method!r}")
    ver = method.endswith(VERIFIED)
    rest = method.removesuffix(VERIFIED)
    return rest.removesuffix(ORACLE), rest.endswith(ORACLE), ver


def with_variants(
    methods: Sequence[str], oracle: bool = False, verified: bool = False
) -> tuple[str, ...]:
    """``methods`` with, after each, its ``+oracle`` (scale laws), ``+verified`` and
    ``+oracle+verified`` variants as asked (no name twice)."""
    out: list[str] = []
    for m in methods:
        names = [m]
        if oracle and m in SCALE_LAWS:
            names.append(m + ORACLE)
        if verified and m in _BASE:
            names.append(m + VERIFIED)
            if oracle and m in SCALE_LAWS:
                names.append(m + ORACLE + VERIFIED)
        out.extend(n for n in names if n not in out)
    return tuple(out)


def keypoint_distances(features: Features, distance: NDArray[np.float32]) -> NDArray[np.float64]:
    """The distance panorama's value at each key point's pixel (nearest; columns wrap) [m].

    Args:
        features: N key points with ``rows`` and ``columns`` [px] of the panorama.
        distance: (H, W) distances [m] of the same panorama.

    Returns:
        (N,) distances [m], at least 1 mm.
    """
    h, w = distance.shape
    r = np.clip(np.rint(features.rows).astype(np.int64), 0, h - 1)
    c = np.rint(features.columns).astype(np.int64) % w
    return np.maximum(distance[r, c].astype(np.float64), _MIN_DISTANCE)


def keypoint_elevations(features: Features, camera: Mapping[str, Any]) -> NDArray[np.float64]:
    """Elevation [rad] of each key point's row, rows at equal angle from ``elevation_max_deg``
    at the top edge to ``elevation_min_deg`` at the bottom (``sim.camera``'s convention).

    Args:
        features: N key points.
        camera: the database's ``meta.json`` ``camera`` (``height``, ``elevation_min_deg``,
            ``elevation_max_deg``).

    Raises:
        DatabaseError: a camera without those keys.
    """
    try:
        e_max = math.radians(float(camera["elevation_max_deg"]))
        e_min = math.radians(float(camera["elevation_min_deg"]))
        height = int(camera["height"])
    except (KeyError, TypeError, ValueError):
        raise DatabaseError(
            f"expected meta.json camera with height, elevation_min_deg, elevation_max_deg for "
            f"the verified matches, got {dict(camera) if camera else camera}"
        ) from None
    return e_max - (np.asarray(features.rows) + 0.5) * (e_max - e_min) / height


def oracle_matches(
    matches: Matches, distances: NDArray[np.float64], ref_distances: NDArray[np.float64]
) -> Matches:
    """``matches`` with the current scales set to ``s* d* / d`` (the true distance ratio).

    Args:
        matches: n matches (SIFT bearings and scales).
        distances: (n,) true distances now [m], > 0.
        ref_distances: (n,) true distances at home [m], > 0.
    """
    scales = matches.ref_scales * (np.asarray(ref_distances) / np.asarray(distances))
    return Matches(matches.bearings, scales, matches.ref_bearings, matches.ref_scales)


def verified(
    ref_pose: Sequence[float],
    ref_bearings: NDArray[np.float64],
    ref_elevations: NDArray[np.float64],
    ref_distances: NDArray[np.float64],
    pose: Sequence[float],
    bearings: NDArray[np.float64],
    distances: NDArray[np.float64],
    *,
    bearing_tol: float = math.radians(2.0),
    distance_tol: float = 0.1,
) -> NDArray[np.bool_]:
    """Which matches are the same surface point in both views (ground truth).

    The home key point's ray (bearing, elevation) and distance put the point at
    ``X = (x*, y*, 0) + d* (cos e cos(b* + th*), cos e sin(b* + th*), sin e)`` relative to the
    optical centre's height (both views at one height); it is kept when, from the current pose,
    its bearing is within ``bearing_tol`` [rad] of the current key point's and its distance
    within ``distance_tol`` (|log ratio|) of the current key point's.

    Args:
        ref_pose, pose: ``(x, y, theta)`` at home and now [m, m, rad].
        ref_bearings, ref_elevations, ref_distances: (n,) of the home key points [rad, rad, m].
        bearings, distances: (n,) of the current key points [rad, m].

    Returns:
        (n,) bool.
    """
    x0, y0, th0 = (float(v) for v in ref_pose[:3])
    x1, y1, th1 = (float(v) for v in pose[:3])
    e, d0 = np.asarray(ref_elevations), np.asarray(ref_distances)
    horiz = d0 * np.cos(e)
    px = x0 + horiz * np.cos(np.asarray(ref_bearings) + th0) - x1
    py = y0 + horiz * np.sin(np.asarray(ref_bearings) + th0) - y1
    dist = np.sqrt(px * px + py * py + (d0 * np.sin(e)) ** 2)
    off = np.abs(wrap_angle(np.arctan2(py, px) - th1 - np.asarray(bearings)))
    return (off < bearing_tol) & (np.abs(np.log(dist / np.asarray(distances))) < distance_tol)
