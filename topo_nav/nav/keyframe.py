"""One view against one keyframe: match, vote, and the normalised SSVS homing vector.

This is the per-cycle comparison the teacher (is the view new enough for a keyframe?) and the
navigator (where is the keyframe, have I arrived?) both make:

1. ``match_features`` (ratio test + mutual check) pairs the current features with the keyframe's;
2. ``reject_outliers`` votes the bearing differences: inliers and the heading change (compass);
3. on the inliers, the SSVS law gives the homing vector; it is divided by the number of inliers,
   so ``u`` is a mean and its length ``error`` is a scale-free measure of how far the keyframe is
   (with ``ssvs_norm``: the mean relative scale change along the bearings; it falls to 0 at the
   keyframe and grows roughly linearly with the distance to it, ~0.1 per 0.25 m in a room whose
   walls are 2-4 m away).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from topo_nav.errors import InputError
from topo_nav.homing.features import NAV_FEATURES, FeatureParams, Features, match_features
from topo_nav.homing.laws import METHODS, check_matches, homing_vector_of
from topo_nav.homing.outliers import OutlierResult, reject_outliers
from topo_nav.homing.panorama import wrap_angle

#: ``steer_method`` of the bearing-parallax estimate (:func:`bearing_offset`); the other
#: accepted names are the homing laws of :data:`topo_nav.homing.laws.METHODS`.
BEARINGS = "bearings"


@dataclass(frozen=True)
class CompareParams:
    """How a view is compared with a keyframe.

    Attributes:
        method: homing law (one of :data:`topo_nav.homing.laws.METHODS`); SSVS with normalised
            weights by default: scale-free, O(n), no heading needed.
        outlier_threshold: rotation-vote inlier threshold [rad] (the paper's 1.0).
        min_inliers: fewer inliers than this and the comparison is not ``usable``.
        features: SIFT and matching parameters.
        steer_method: what gives the *direction* (unit vector) that steers the navigator:
            ``"bearings"`` (default), the robot's offset from the keyframe estimated from the
            bearing parallax of the inliers (:func:`bearing_offset`), or a homing law of
            :data:`topo_nav.homing.laws.METHODS`. Measured in the bundled office and corridor_loop
            worlds (``docs/teach.md``): the parallax estimate's along-route sign is right in
            nearly every view 0.1-0.3 m from a keyframe, HSVS's in 70-100 %; across the route
            they are alike.
        compass: ``"vote"`` (default): the rotation vote's (a mean over the inliers, pulled
            off by the parallax of near features away from the keyframe); ``"parallax"``: the
            rotation :func:`bearing_offset` estimates jointly with the offset, which models
            that parallax -- half the vote's error over random views, but in route runs it
            lost two random worlds the vote drives (``docs/teach.md``). The vote picks the
            inliers either way.
        consensus: the vote's peak is its sharpest (2 deg bins); when another rotation more
            than ``outlier_threshold`` from it has more matches within the threshold, vote
            again among those (:func:`consensus_vote`). Off by default (teach's keyframe
            criterion keeps the plain vote); the navigator's is on (:class:`NavParams`).
    """

    method: str = "ssvs_norm"
    outlier_threshold: float = 1.0
    min_inliers: int = 12
    features: FeatureParams = NAV_FEATURES
    steer_method: str = BEARINGS
    compass: str = "vote"
    consensus: bool = False

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"expected method in {', '.join(METHODS)}, got {self.method!r}")
        if self.steer_method not in (BEARINGS, *METHODS):
            raise InputError(
                f"expected steer_method {BEARINGS} or one of {', '.join(METHODS)}, "
                f"got {self.steer_method!r}"
            )
        if self.compass not in ("vote", "parallax"):
            raise InputError(f"expected compass 'vote' or 'parallax', got {self.compass!r}")
        if self.min_inliers < 2:
            raise InputError(f"expected min_inliers >= 2, got {self.min_inliers}")


@dataclass(frozen=True)
class ViewComparison:
    """The current view against a keyframe.

    Attributes:
        matches: number of matched features.
        inliers: number of matches consistent with the voted rotation.
        inlier_fraction: inliers / min(len(current), len(keyframe)) in [0, 1].
        rotation: heading change since the keyframe [rad] (visual compass); 0.0 if no match.
        u: (2,) mean homing vector in the robot frame (x forward, y left); zeros if not usable.
        error: |u|, the scale-free distance measure (see the module docstring).
        usable: enough inliers to trust ``u`` and ``rotation``.
        direction: (2,) unit vector toward the keyframe by ``steer_method`` in the robot frame;
            zeros if not usable.
        offset: (2,) the robot's position relative to the keyframe in the keyframe's frame by
            :func:`bearing_offset`, in units of a typical feature distance (~0.3-0.6 per metre
            within 0.3 m of a keyframe in the bundled worlds); zeros unless ``steer_method``
            is ``"bearings"`` or ``compass`` ``"parallax"``, and the view is usable.
        route_direction: (2,) ``direction`` in the keyframe's frame (x along the keyframe's
            heading, the taught travel direction; y to its left): where the keyframe lies
            seen along the route. With ``"bearings"`` it is ``-offset`` normalised, which
            needs no compass; with a homing law, ``direction`` turned by ``rotation``. Zeros if
            not usable.
    """

    matches: int
    inliers: int
    inlier_fraction: float
    rotation: float
    u: np.ndarray
    error: float
    usable: bool
    direction: np.ndarray = field(default_factory=lambda: np.zeros(2))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(2))
    route_direction: np.ndarray = field(default_factory=lambda: np.zeros(2))


def bearing_offset(
    bearings: np.ndarray, ref_bearings: np.ndarray, trim: float = 3.0
) -> tuple[np.ndarray, float]:
    """The robot's offset from the keyframe, from the bearing parallax of matched features.

    A feature at distance ``r`` and keyframe bearing ``b*``, seen from a robot displaced by
    ``p = (p_x, p_y)`` (keyframe frame) and turned by ``rotation``, has
    ``wrap(b* - b) = rotation + (p_y cos b* - p_x sin b*) / r`` to first order. With one unknown
    distance for all (``r`` = 1: ``p`` comes out in units of a typical feature distance) this is
    linear in ``(rotation, p_x, p_y)``; solved by least squares, then once more without the
    matches whose residual exceeds ``trim`` times the median absolute residual. The rotation
    is estimated jointly, so a compass error does not leak into ``p`` (it does, fully, when
    bearing-only homing subtracts a separately voted rotation).

    Args:
        bearings: (n,) current bearings of inlier matches [rad].
        ref_bearings: (n,) keyframe bearings of the same features [rad].
        trim: residual cut of the refit, in median absolute residuals.

    Returns:
        ``(p, rotation)``: ``p`` (2,) robot position relative to the keyframe in the keyframe
        frame (x along the keyframe's heading, y to its left), in units of the feature
        distance; ``rotation`` [rad] the heading change. ``p = 0`` if the geometry is
        degenerate (fewer than 3 matches or all bearings alike).
    """
    b = np.asarray(ref_bearings, dtype=np.float64)
    d = wrap_angle(b - np.asarray(bearings, dtype=np.float64))
    if len(b) < 3:
        return np.zeros(2), float(np.arctan2(np.sin(d).sum(), np.cos(d).sum()))
    # unwrap the differences around their circular mean so the fit sees no 2 pi jumps
    centre = float(np.arctan2(np.sin(d).sum(), np.cos(d).sum()))
    y = centre + wrap_angle(d - centre)
    a = np.column_stack((np.ones_like(b), -np.sin(b), np.cos(b)))
    keep = np.ones(len(b), dtype=bool)
    for _ in range(2):
        sol, _res, rank, _sv = np.linalg.lstsq(a[keep], y[keep], rcond=None)
        if rank < 3:
            return np.zeros(2), centre
        resid = np.abs(a @ sol - y)
        mad = float(np.median(resid[keep]))
        new_keep = resid <= trim * max(mad, 1e-6)
        if new_keep.sum() < 3 or np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return np.array([sol[1], sol[2]]), float(wrap_angle(sol[0]))


def toward_keyframe(offset: np.ndarray, rotation: float) -> np.ndarray:
    """The direction to the keyframe in the robot frame: ``-offset`` (keyframe frame, from
    :func:`bearing_offset`) turned by ``-rotation`` (the robot's heading off the keyframe's)."""
    c, s = np.cos(rotation), np.sin(rotation)
    return np.array([-c * offset[0] - s * offset[1], s * offset[0] - c * offset[1]])


def route_frame(u: np.ndarray, rotation: float, backward: bool = False) -> tuple[float, float]:
    """The homing vector in the keyframe's travel frame: (along, lateral).

    The robot's heading is ``rotation`` (visual compass, ``theta - theta_keyframe``) off the
    keyframe's; the travel direction is the keyframe's heading, or its opposite when the edge is
    driven ``backward``. ``along`` > 0: the keyframe is still ahead along the route; ``lateral``
    > 0: it lies to the left of the route through the robot (the robot must move left).

    Args:
        u: (2,) homing vector in the robot frame (x forward, y left).
        rotation: heading change since the keyframe [rad].
        backward: the route is driven against its taught direction.
    """
    rel = rotation - (math.pi if backward else 0.0)
    c, s = math.cos(rel), math.sin(rel)
    return float(c * u[0] - s * u[1]), float(s * u[0] + c * u[1])


def compare_views(
    current: Features, keyframe: Features, params: CompareParams | None = None
) -> ViewComparison:
    """Compare the current features with a keyframe's (match, vote, homing vector).

    Args:
        current: features of the current panorama.
        keyframe: features of the keyframe (as stored in the map).
        params: comparison parameters.

    Returns:
        A :class:`ViewComparison`; never raises for too few matches (``usable`` is False).
    """
    p = params or CompareParams()
    i, j = match_features(current, keyframe, p.features)
    denom = max(1, min(len(current), len(keyframe)))
    zero = np.zeros(2)
    if len(i) == 0:
        return ViewComparison(0, 0, 0.0, 0.0, zero, 0.0, False)
    vote = consensus_vote if p.consensus else reject_outliers
    inl, rotation = vote(current.bearings[i], keyframe.bearings[j], threshold=p.outlier_threshold)
    i, j = i[inl], j[inl]
    n = len(i)
    if n < p.min_inliers:
        return ViewComparison(len(inl), n, n / denom, rotation, zero, 0.0, False)
    m = check_matches(
        current.bearings[i], current.scales[i], keyframe.bearings[j], keyframe.scales[j]
    )
    u = homing_vector_of(p.method, m, rotation) / n
    offset = np.zeros(2)
    if p.steer_method == BEARINGS or p.compass == "parallax":
        offset, rot = bearing_offset(current.bearings[i], keyframe.bearings[j])
        if p.compass == "parallax":
            rotation = rot
    if p.steer_method == BEARINGS:
        # in the keyframe's frame -offset itself: turning it into the robot frame with the
        # fit's own rotation and back with another compass (the vote) would skew it by their
        # difference, 10 deg when people hide half the scene (tests/test_routes.py)
        d, route = toward_keyframe(offset, rot), -offset
    else:
        d = u if p.steer_method == p.method else homing_vector_of(p.steer_method, m, rotation)
        route = np.array(route_frame(d, rotation))
    return ViewComparison(
        len(inl), n, n / denom, rotation, u, float(np.hypot(*u)), True, _unit(d), offset,
        _unit(route),
    )


#: Rotations the consensus of :func:`consensus_vote` is counted at [rad apart].
_CONSENSUS_STEP = math.radians(2.0)


def consensus_vote(bearings: np.ndarray, ref_bearings: np.ndarray,
                   threshold: float = 1.0) -> OutlierResult:
    """:func:`~topo_nav.homing.outliers.reject_outliers`, unless another rotation has more
    matches within ``threshold``: then the vote among those.

    The vote takes the sharpest peak of the bearing differences (2 deg bins). Away from a
    keyframe the true matches spread over tens of degrees (the parallax of near features),
    while false matches between two walls of one texture can pile up in one bin pi away: the
    sharp false peak wins with fewer matches. random:5 in low sun, 0.57 m before node 21: 51
    matches, 12 + 8 of them within 0.3 rad of the true rotation, 7 + 5 near pi; the vote
    took pi (18 inliers), a compass pi off. The most matches within ``threshold`` (counted at
    every 2 deg) is the rotation most of them agree with; only a count farther than
    ``threshold`` from the vote's peak and higher than its inliers takes over, so a view whose
    votes are one cluster is voted as before."""
    result = reject_outliers(bearings, ref_bearings, threshold)
    b, rb = np.asarray(bearings, dtype=float), np.asarray(ref_bearings, dtype=float)
    d = np.angle(np.exp(1j * (b - rb)))
    centres = np.arange(-math.pi, math.pi, _CONSENSUS_STEP)
    near = np.abs(np.angle(np.exp(1j * (d[None, :] - centres[:, None])))) < threshold
    counts = near.sum(axis=1)
    best = int(np.argmax(counts))
    peak = -result.rotation  # the vote's rotation is minus its peak of b - rb
    if counts[best] <= int(result.inliers.sum()) or \
            abs(math.remainder(centres[best] - peak, math.tau)) <= threshold:
        return result
    sub = np.flatnonzero(near[best])
    again = reject_outliers(b[sub], rb[sub], threshold)
    inliers = np.zeros(b.shape, dtype=bool)
    inliers[sub[again.inliers]] = True
    return OutlierResult(inliers=inliers, rotation=again.rotation)


def _unit(v: np.ndarray) -> np.ndarray:
    norm = float(np.hypot(*v))
    return v / norm if norm > 0 else np.zeros(2)


#: Map meta key: the ``FeatureParams.equalize`` the map's keyframes were extracted with
#: (absent in maps taught before it existed: none).
EQUALIZE_KEY = "feature_equalize"


#: Map meta key: the SIFT ``FeatureParams.contrast_threshold`` the map's keyframes were
#: extracted with, chosen by teach for the scene (absent in maps taught before it existed: the
#: caller's, OpenCV's default 0.04).
CONTRAST_KEY = "feature_contrast"


def map_features(features: FeatureParams, meta: Mapping[str, Any]) -> FeatureParams:
    """``features`` with the equalization (meta :data:`EQUALIZE_KEY`; 0 for a map without it)
    and the contrast threshold (meta :data:`CONTRAST_KEY`; ``features``' own without it) the
    map's keyframes were made with: a view must be extracted as the keyframes it is compared
    with were."""
    eq = float(meta.get(EQUALIZE_KEY, 0.0))
    ct = float(meta.get(CONTRAST_KEY, features.contrast_threshold))
    if features.equalize == eq and features.contrast_threshold == ct:
        return features
    return replace(features, equalize=eq, contrast_threshold=ct)

