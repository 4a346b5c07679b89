"""How a view is extracted to be compared with keyframes: at a lower contrast threshold than
theirs, its faint key points kept only when it is dim.

The navigator (``topo_nav.nav.navigate``) extracts every view once with :func:`view_params`
and chooses its key points with :func:`dim_view_features`; teach and the keyframes keep the
map's own threshold (``docs/teach.md``, "The view's contrast: faint key points in a dim view").
"""

from __future__ import annotations

from dataclasses import replace

from topo_nav.checks import Range, check_value
from topo_nav.homing.features import FeatureParams, Features

__all__ = ["DIM_BELOW", "VIEW_CONTRAST", "dim_view_features", "view_params"]

#: A view compared with keyframes is extracted at this fraction of their contrast threshold
#: (:func:`view_params`), and its faint key points (below the keyframes' threshold) are kept
#: when the view is dim (:func:`dim_view_features`). SIFT's detector keeps a key point when
#: its contrast is above the threshold: a view's key points at a lower one are those at the
#: keyframes' plus fainter ones, with the same positions, scales and descriptors. Under other
#: light the faint ones are the keyframes' own key points dimmed below the threshold, and they
#: match again: at 6 nodes of corridor_loop in low sun 20-29 inliers a node at the keyframes'
#: threshold, 30-40 at half. Extraction costs +16 % (163 key points to 549 on a corridor view).
VIEW_CONTRAST = 0.5

#: A view keeps its faint key points when fewer than this fraction of the keyframe's count
#: pass the keyframe's threshold (:func:`dim_view_features`). Under noise (the camera effects,
#: grey-level noise 6) faint key points are mostly noise, and with them the office's goal stop
#: ended 0.29 m off, "reached"; a noisy view has more strong key points, not fewer.
DIM_BELOW = 0.75


def view_params(features: FeatureParams, ratio: float = VIEW_CONTRAST) -> FeatureParams:
    """``features`` (the keyframes') with the contrast threshold scaled by ``ratio`` in
    (0, 1]: how a view is extracted to be compared with keyframes (:data:`VIEW_CONTRAST`)."""
    check_value("view contrast ratio", ratio, Range(0.0, 1.0, lo_open=True))
    if ratio == 1.0:
        return features
    return replace(features, contrast_threshold=features.contrast_threshold * ratio)


def dim_view_features(
    view: Features, keyframes: FeatureParams, reference: float, below: float = DIM_BELOW
) -> Features:
    """A view's features (extracted at :func:`view_params`) as compared with keyframes
    extracted with ``keyframes``: its key points above their contrast threshold, and the
    fainter ones too when fewer than ``below * reference`` are (a view dimmer than the
    keyframe of ``reference`` features).

    OpenCV's SIFT keeps a key point when ``|DoG| * n_octave_layers`` reaches the contrast
    threshold, and reports ``|DoG|`` as its response: the key points a higher threshold would
    have kept are exactly those whose response passes it (``tests/test_features.py``).
    """
    strong = view.responses * keyframes.n_octave_layers >= keyframes.contrast_threshold
    n = int(strong.sum())
    if n == len(view) or n < below * reference:
        return view
    return view.subset(strong)
