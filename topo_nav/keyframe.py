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

from dataclasses import dataclass, field

import numpy as np

from topo_nav.errors import InputError
from topo_nav.features import FeatureParams, Features, match_features
from topo_nav.homing import METHODS, check_matches, homing_vector_of
from topo_nav.outliers import reject_outliers


@dataclass(frozen=True)
class CompareParams:
    """How a view is compared with a keyframe.

    Attributes:
        method: homing law (one of :data:`topo_nav.homing.METHODS`); SSVS with normalised
            weights by default: scale-free, O(n), no heading needed.
        outlier_threshold: rotation-vote inlier threshold [rad] (the paper's 1.0).
        min_inliers: fewer inliers than this and the comparison is not ``usable``.
        features: SIFT and matching parameters.
        steer_method: the law whose *direction* (unit vector) steers the navigator. HSVS (the
            sign of each scale change) by default: measured in the bundled office and
            corridor_loop worlds (16 keyframes, 0.2 m off the route, 0-0.2 m before the node),
            its lateral component had the right sign in 91-94 % of views, SSVS with
            normalised weights in 72-75 %, constant-weight SSVS in 81-84 %
            (``docs/teach.md``).
    """

    method: str = "ssvs_norm"
    outlier_threshold: float = 1.0
    min_inliers: int = 12
    features: FeatureParams = field(default_factory=FeatureParams)
    steer_method: str = "hsvs"

    def __post_init__(self) -> None:
        for name in ("method", "steer_method"):
            if getattr(self, name) not in METHODS:
                raise InputError(
                    f"expected {name} in {', '.join(METHODS)}, got {getattr(self, name)!r}"
                )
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
    """

    matches: int
    inliers: int
    inlier_fraction: float
    rotation: float
    u: np.ndarray
    error: float
    usable: bool
    direction: np.ndarray = field(default_factory=lambda: np.zeros(2))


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
    inl, rotation = reject_outliers(
        current.bearings[i], keyframe.bearings[j], threshold=p.outlier_threshold
    )
    i, j = i[inl], j[inl]
    n = len(i)
    if n < p.min_inliers:
        return ViewComparison(len(inl), n, n / denom, rotation, zero, 0.0, False)
    m = check_matches(
        current.bearings[i], current.scales[i], keyframe.bearings[j], keyframe.scales[j]
    )
    u = homing_vector_of(p.method, m, rotation) / n
    d = u if p.steer_method == p.method else homing_vector_of(p.steer_method, m, rotation)
    norm = float(np.hypot(*d))
    d = d / norm if norm > 0 else np.zeros(2)
    return ViewComparison(len(inl), n, n / denom, rotation, u, float(np.hypot(*u)), True, d)
