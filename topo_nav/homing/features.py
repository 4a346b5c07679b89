"""SIFT features of a panorama and their matching.

A feature carries what the homing laws need: its bearing [rad] in the project's panorama
convention (see :mod:`topo_nav.homing.panorama`) and its scale [px] (the SIFT key point size),
plus a
descriptor for matching.

The panorama is a closed cylinder, so extraction pads it circularly: the last ``P`` and the first
``P`` columns are concatenated to its sides, SIFT runs on the padded image, and a key point is
kept when its unpadded column lies in ``[0, W)``. A key point within a pixel or so of the seam is
seen twice, once in each copy; at full resolution both copies are found at the same place, but
in coarser octaves (sizes >~ 8 px) the two copies are sampled at different phases of the image
pyramid (W = 1014 is not a multiple of 2**octave) and their positions differ by up to a pixel or
two, and their orientations may differ. A plain ``[0, W)`` cut would then keep both copies or
neither, so locations straddling the seam are paired (position, size) and exactly one copy of
each pair is kept, with all its orientations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from topo_nav.checks import COUNT, NON_NEGATIVE, POSITIVE, POSITIVE_COUNT, Range, check_fields
from topo_nav.errors import InputError
from topo_nav.homing.panorama import bearing_of_column, check_panorama

__all__ = [
    "FeatureParams",
    "Features",
    "exposure_matched",
    "exposure_matched_to",
    "extract_features",
    "match_descriptors",
    "match_features",
]


# --------------------------------------------------------------------------- values


@dataclass(frozen=True, eq=False)
class Features:
    """Features of one panorama (N of them), arrays aligned index by index.

    The arrays are stored as read-only copies.

    Attributes:
        bearings: (N,) float64 [rad], robot-frame bearing in ``[-pi, pi)``, from the sub-pixel
            key point column.
        scales: (N,) float64 [px], SIFT key point size (diameter of the meaningful neighbourhood).
        descriptors: (N, D) uint8, D = 128 for SIFT.
        columns: (N,) float64 [px], key point column in ``[0, width)`` (pixel-centre convention).
        rows: (N,) float64 [px], key point row, 0 = top of the panorama.
        responses: (N,) float32, SIFT detector response (contrast of the DoG extremum).
        width: panorama width W [px].
        height: panorama height H [px].
    """

    bearings: NDArray[np.float64]
    scales: NDArray[np.float64]
    descriptors: NDArray[np.uint8]
    columns: NDArray[np.float64]
    rows: NDArray[np.float64]
    responses: NDArray[np.float32]
    width: int
    height: int

    def __post_init__(self) -> None:
        for name, v in (("width", self.width), ("height", self.height)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v <= 0:
                raise InputError(f"expected Features.{name} a positive int, got {v!r}")
        n = None
        for f in fields(self):
            if f.name in ("width", "height"):
                continue
            value = getattr(self, f.name)
            if f.name == "descriptors":
                arr = np.array(value, copy=True)
                if arr.ndim == 1 and arr.size == 0:
                    arr = arr.reshape(0, 128)
                if arr.ndim != 2 or arr.dtype != np.uint8:
                    raise InputError(
                        "expected Features.descriptors uint8 of shape (N, D), "
                        f"got {arr.dtype} {arr.shape}"
                    )
            else:
                dtype = np.float32 if f.name == "responses" else np.float64
                arr = np.array(value, dtype=dtype, copy=True)
                if arr.ndim != 1:
                    raise InputError(f"expected Features.{f.name} of shape (N,), got {arr.shape}")
            if n is None:
                n = arr.shape[0]
            elif arr.shape[0] != n:
                raise InputError(
                    f"expected Features arrays of one length N = {n} (from bearings), "
                    f"got {f.name} of length {arr.shape[0]}"
                )
            arr.flags.writeable = False
            object.__setattr__(self, f.name, arr)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    def __len__(self) -> int:
        return int(self.bearings.shape[0])

    @classmethod
    def empty(cls, width: int, height: int, descriptor_size: int = 128) -> Features:
        """No features, for a panorama of ``width`` x ``height`` [px]."""
        z = np.zeros(0)
        return cls(
            z,
            z,
            np.zeros((0, descriptor_size), np.uint8),
            z,
            z,
            np.zeros(0, np.float32),
            width,
            height,
        )

    def subset(self, index: Any) -> Features:
        """The features selected by an index array or boolean mask."""
        return Features(
            self.bearings[index],
            self.scales[index],
            self.descriptors[index],
            self.columns[index],
            self.rows[index],
            self.responses[index],
            self.width,
            self.height,
        )


@dataclass(frozen=True)
class FeatureParams:
    """Parameters of SIFT extraction and of matching.

    Defaults are OpenCV's (Lowe's) SIFT values. On the seeded textured 1014 x 172 panoramas
    ``synthetic_panorama(1014, 172, seed)``, seeds 0-4, they give 861-1212 features in ~45 ms
    (``python benchmarks/bench_features.py``); a contrast threshold of 0.03 gives 1356-1847 and
    0.06 gives 407-606. A rendered or real scene is less textured than these and gives fewer, so
    the threshold is left at the default.

    Attributes:
        n_features: keep at most this many features, the strongest by response; 0 = all.
        contrast_threshold: SIFT DoG contrast threshold (OpenCV scale, divided by the number of
            octave layers inside SIFT).
        edge_threshold: SIFT edge-response threshold (ratio of principal curvatures).
        sigma: Gaussian sigma of the first octave [px].
        n_octave_layers: layers per octave.
        pad_columns: circular pad P added on each side before detection [px]. The SIFT
            descriptor window of a key point of size s reaches ~5.3 s to each side (Gaussian
            weighted). Measured on seeds 0-2: with P = 64 every feature within 40 px of the seam
            has the same descriptor as when the panorama is rolled to put it in the middle;
            with P = 32 the 90th percentile descriptor distance is 22 and 1 % fail to match.
            P = 64 costs +13 % pixels; more costs time linearly for no gain.
        precise_upscale: OpenCV's ``enable_precise_upscale``: the doubled first octave maps pixel
            x to 2x. Without it OpenCV's key points sit +0.25 px right of and below the true
            position (measured on Gaussian blobs: +0.22..+0.30 px in x and y), a bearing bias
            of 0.09 deg at W = 1014.
        ratio: Lowe ratio test, a match is kept when best distance < ratio * second best.
        mutual: also require the reference feature's nearest current feature to be the same one.
        equalize: CLAHE clip limit of a local contrast equalization before detection (OpenCV
            ``createCLAHE``, 2 tiles across and 8 down, computed round the seam); 0 = none.
            Off by default, for the navigator too (:data:`NAV_FEATURES`): it localizes more
            views under other light -- views 0.18 m and 0.5 rad off every keyframe of a map,
            teach light / low sun / dusk: office 23/24/18 of 26 without, 26/25/24 with 2.0;
            field:1 19/20/18 of 22 without, 19/22/20 with -- but two route cases of
            tests/test_routes.py that pass without it fail with it (random2 and
            office_offset_start stop 0.59 and 0.32 m off, "reached"): equalized features
            match from farther away, and every threshold of the navigator was tuned without
            them (``docs/teach.md``).
    """

    n_features: int = 0
    contrast_threshold: float = 0.04
    edge_threshold: float = 10.0
    sigma: float = 1.6
    n_octave_layers: int = 3
    pad_columns: int = 64
    precise_upscale: bool = True
    ratio: float = 0.8
    mutual: bool = True
    equalize: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, n_features=COUNT, n_octave_layers=POSITIVE_COUNT, pad_columns=COUNT)
        check_fields(self, contrast_threshold=NON_NEGATIVE, edge_threshold=POSITIVE, sigma=POSITIVE)
        check_fields(self, ratio=Range(0.0, 1.0, lo_open=True), equalize=Range(0.0, 40.0))


#: The navigator's features (teach, repeat, localization); ``FeatureParams(equalize=2.0)``
#: matches better under other light but is off (see ``FeatureParams.equalize``).
NAV_FEATURES = FeatureParams(equalize=0.0)

#: Tiles of the equalization: (across, down).
_CLAHE_TILES = (2, 8)
#: The panorama is padded round by this fraction of its width on each side before it.
_CLAHE_PAD = 1 / 8


@lru_cache(maxsize=4)
def _clahe(clip: float) -> Any:
    return cv2.createCLAHE(clipLimit=clip, tileGridSize=_CLAHE_TILES)


def equalized(grey: NDArray[np.uint8], clip: float) -> NDArray[np.uint8]:
    """Local contrast equalization (CLAHE) of a grey panorama, continuous across the seam: it
    is computed on the panorama padded round by an eighth of its width on each side."""
    if clip <= 0:
        return grey
    w = grey.shape[1]
    pad = max(1, round(w * _CLAHE_PAD))
    wide = np.concatenate([grey[:, w - pad :], grey, grey[:, :pad]], axis=1)
    return np.ascontiguousarray(_clahe(float(clip)).apply(wide)[:, pad : pad + w])


#: A view whose mean grey level is within this factor of the reference is left as it is
#: (:func:`exposure_matched`): the mean of views 0.2 m apart under one light differs by a few
#: per cent, and the navigator's thresholds were tuned on views as they came.
EXPOSURE_TOLERANCE = 1.25
#: Most a view's grey levels are scaled by (a black view is not made into noise).
MAX_GAIN = 4.0


def exposure_matched(panorama: NDArray[np.uint8], reference: float) -> NDArray[np.uint8]:
    """The grey panorama scaled so its mean grey level is ``reference``: an exposure control
    toward the keyframe's, as a camera's automatic exposure would do it.

    SIFT's contrast threshold is absolute (a fraction of the grey range): a view at dusk, at a
    third of the teach light, loses most of its key points to it, although their descriptors,
    normalized, would match. Scaling the grey levels back brings them back: views 0.18 m and
    0.5 rad off the 26 keyframes of an office route localize 26/26 at dusk with it, 18/26
    without (``benchmarks/bench_light.py``; ``docs/teach.md``, "Exposure matched"). Views
    within :data:`EXPOSURE_TOLERANCE` of the reference are returned unchanged (grey); the gain
    is at most :data:`MAX_GAIN` either way.

    Args:
        panorama: uint8 (H, W) grey or (H, W, 3) RGB.
        reference: the mean grey level to match (a keyframe's thumbnail mean), > 0.

    Returns:
        (H, W) uint8 grey.
    """
    grey = _to_grey(check_panorama(panorama))
    mean = float(grey.mean())
    if not reference > 0 or mean <= 0:
        return grey
    gain = float(np.clip(reference / mean, 1 / MAX_GAIN, MAX_GAIN))
    if 1 / EXPOSURE_TOLERANCE < gain < EXPOSURE_TOLERANCE:
        return grey
    return cv2.convertScaleAbs(grey, alpha=gain)


#: Sectors round and bands down of :func:`exposure_matched_to` (15 deg x a quarter of the
#: height: a wall, the floor, seen from near a keyframe).
EXPOSURE_GRID = (24, 4)


def exposure_matched_to(
    panorama: NDArray[np.uint8], reference: NDArray[np.uint8], rotation: float
) -> NDArray[np.uint8]:
    """The grey panorama with each region's mean scaled to the reference view's there: an
    exposure control per sector, for light that changes unevenly (a low sun lights the walls
    that face it and leaves the rest in shade; one gain for the whole view cannot undo both).

    The reference (a keyframe's thumbnail: any size, grey) is turned by ``rotation`` (the
    heading change since it, :attr:`~topo_nav.nav.keyframe.ViewComparison.rotation`) so that
    its sectors lie where the view's do; both are averaged over :data:`EXPOSURE_GRID` cells,
    the gain of each cell (the reference's mean over the view's, within ``1/MAX_GAIN`` ..
    ``MAX_GAIN``) is interpolated smoothly across the view (round the seam too) and applied.
    A view within :data:`EXPOSURE_TOLERANCE` of the reference's mean is returned unchanged.

    Args:
        panorama: uint8 (H, W) grey or (H, W, 3) RGB.
        reference: uint8 (h, w) grey view of the same place, taken at the keyframe's heading.
        rotation: heading of the panorama minus that of the reference [rad].

    Returns:
        (H, W) uint8 grey.
    """
    grey = _to_grey(check_panorama(panorama))
    ref = _to_grey(check_panorama(reference))
    mean, ref_mean = float(grey.mean()), float(ref.mean())
    if mean <= 0 or ref_mean <= 0:
        return grey
    if 1 / EXPOSURE_TOLERANCE < ref_mean / mean < EXPOSURE_TOLERANCE:
        return grey
    h, w = grey.shape
    # a world direction the reference saw at column c is now at c + rotation * w / (2 pi)
    ref = np.roll(ref, round(rotation * ref.shape[1] / (2 * math.pi)), axis=1)
    cells = EXPOSURE_GRID
    a = cv2.resize(ref.astype(np.float32), cells, interpolation=cv2.INTER_AREA)
    b = cv2.resize(grey.astype(np.float32), cells, interpolation=cv2.INTER_AREA)
    gain = np.clip(a / np.maximum(b, 1.0), 1 / MAX_GAIN, MAX_GAIN)
    # smooth across the seam: one cell of each side wrapped on, resized, cut back
    wide = np.concatenate([gain[:, -1:], gain, gain[:, :1]], axis=1)
    cell_w = w / cells[0]
    full = cv2.resize(wide, (round(w + 2 * cell_w), h), interpolation=cv2.INTER_LINEAR)
    start = round(cell_w)
    field = full[:, start : start + w]
    return np.clip(grey * field + 0.5, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- extraction


@lru_cache(maxsize=8)
def _sift(
    n_octave_layers: int, contrast: float, edge: float, sigma: float, precise_upscale: bool
) -> Any:
    # nfeatures=0 here: the cap is applied after the seam is resolved, not on the padded image.
    # CV_8U descriptors: OpenCV rounds and saturates them to 0..255 itself.
    return cv2.SIFT_create(
        0, n_octave_layers, contrast, edge, sigma, cv2.CV_8U, enable_precise_upscale=precise_upscale
    )


# Seam pairing: the two copies of one key point location lie within this distance [px] of
# each other (measured on seeded panoramas: 0 px below size 8, <~ 0.1 * size + 0.5 px above) and
# have about the same size. Their orientations may differ (a flat orientation histogram is
# sampled at another phase), so whole locations are paired, not single oriented key points.
_SEAM_BAND = 16.0


def _seam_tolerance(size: NDArray[np.float64]) -> NDArray[np.float64]:
    return 0.5 + 0.15 * size


def _resolve_seam(
    u: NDArray[np.float64], v: NDArray[np.float64], size: NDArray[np.float64], width: int
) -> NDArray[np.bool_]:
    """Which key points to keep: each physical key point location once.

    SIFT gives one key point per (location, orientation); key points of one location share
    exactly the same position and size. A location near the seam is found in both copies
    (left pad side: ``u`` near 0, right: ``u`` near W). Pairs of locations across the seam are
    matched greedily by distance; of each pair the copy inside ``[0, W)`` is kept (the left one
    if both or neither are), with all its orientations. A location found in one copy only and
    just outside ``[0, W)`` is kept too: its twin inside was not detected.

    Args:
        u: (K,) unpadded columns [px], all in ``[-_SEAM_BAND, width + _SEAM_BAND)``.
        v: (K,) rows [px].
        size: (K,) key point sizes [px].
        width: panorama width W [px].

    Returns:
        (K,) bool keep mask.
    """
    inside = (u >= 0.0) & (u < width)
    near = (u < _SEAM_BAND) | (u >= width - _SEAM_BAND)
    if not near.any():
        return inside
    idx = np.flatnonzero(near)
    locs, loc_of = np.unique(np.c_[u[idx], v[idx], size[idx]], axis=0, return_inverse=True)
    lu, lv, ls = locs[:, 0], locs[:, 1], locs[:, 2]
    l_inside = (lu >= 0.0) & (lu < width)
    keep_loc = l_inside.copy()
    left = np.flatnonzero(lu < _SEAM_BAND)
    right = np.flatnonzero(lu >= width - _SEAM_BAND)
    paired = np.zeros(locs.shape[0], dtype=bool)
    if left.size and right.size:
        dist = np.hypot(
            (lu[right][None, :] - width) - lu[left][:, None], lv[right][None, :] - lv[left][:, None]
        )
        s_l, s_r = ls[left][:, None], ls[right][None, :]
        ok = (dist < _seam_tolerance(np.maximum(s_l, s_r))) & (np.abs(np.log(s_r / s_l)) < 0.2)
        cost = np.where(ok, dist, np.inf)
        for flat in np.argsort(cost, axis=None):  # greedy one-to-one, closest first
            a, b = divmod(int(flat), right.size)
            if not np.isfinite(cost[a, b]):
                break
            i, j = left[a], right[b]
            if paired[i] or paired[j]:
                continue
            paired[i] = paired[j] = True
            if l_inside[i] != l_inside[j]:
                keep_loc[i], keep_loc[j] = l_inside[i], l_inside[j]
            else:
                keep_loc[i], keep_loc[j] = True, False
    tol = _seam_tolerance(ls)
    keep_loc |= ~paired & ~l_inside & (lu >= -tol) & (lu < width + tol)
    keep = inside.copy()
    keep[idx] = keep_loc[loc_of.ravel()]
    return keep


def _to_grey(panorama: NDArray[np.uint8]) -> NDArray[np.uint8]:
    if panorama.ndim == 3:
        return cv2.cvtColor(panorama, cv2.COLOR_RGB2GRAY)
    return panorama


def extract_features(panorama: NDArray[np.uint8], params: FeatureParams | None = None) -> Features:
    """SIFT features of a panorama, each once, including those across the left/right seam.

    Args:
        panorama: uint8 (H, W) grey or (H, W, 3) colour (taken as RGB, converted to grey).
        params: extraction parameters; default ``FeatureParams()``.

    Returns:
        The features, bearings in the project's convention.

    Raises:
        InputError: not a uint8 (H, W) / (H, W, 3) non-empty array.
    """
    check_panorama(panorama)
    p = FeatureParams() if params is None else params
    grey = equalized(_to_grey(panorama), p.equalize)
    h, w = grey.shape
    pad = min(p.pad_columns, w)
    if pad > 0:
        img = np.concatenate([grey[:, w - pad :], grey, grey[:, :pad]], axis=1)
    else:
        img = np.ascontiguousarray(grey)
    # Detect only where a key point could be kept (the mask saves descriptors of pad points).
    band = int(min(math.ceil(_SEAM_BAND) + 1, pad))
    mask = np.zeros(img.shape, dtype=np.uint8)
    mask[:, pad - band : pad + w + band] = 255
    sift = _sift(
        p.n_octave_layers, p.contrast_threshold, p.edge_threshold, p.sigma, p.precise_upscale
    )
    keypoints, desc = sift.detectAndCompute(img, mask)
    if not keypoints:
        return Features.empty(w, h)
    pts = cv2.KeyPoint_convert(keypoints).astype(np.float64)  # (K, 2) x, y
    size, resp = np.array([(k.size, k.response) for k in keypoints]).T  # the one Python loop
    u = pts[:, 0] - pad
    v = pts[:, 1]
    sel = (u >= -_SEAM_BAND) & (u < w + _SEAM_BAND)
    idx = np.flatnonzero(sel)
    keep = _resolve_seam(u[idx], v[idx], size[idx], w) if pad > 0 else (u[idx] >= 0) & (u[idx] < w)
    idx = idx[keep]
    if p.n_features and idx.size > p.n_features:
        strongest = np.argsort(-resp[idx], kind="stable")[: p.n_features]
        idx = np.sort(idx[strongest])
    cols = np.mod(u[idx], w)
    cols = np.where(cols >= w, cols - w, cols)
    d = desc[idx]
    if d.dtype != np.uint8:
        d = np.clip(np.rint(d), 0, 255).astype(np.uint8)
    return Features(
        bearings=bearing_of_column(cols, w),
        scales=size[idx],
        descriptors=d,
        columns=cols,
        rows=v[idx],
        responses=resp[idx].astype(np.float32),
        width=w,
        height=h,
    )


# --------------------------------------------------------------------------- matching


def match_descriptors(
    current: NDArray[np.uint8],
    reference: NDArray[np.uint8],
    ratio: float = 0.8,
    mutual: bool = True,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Nearest-neighbour matching of descriptors with Lowe's ratio test and a mutual check.

    One float32 matrix of squared distances ``|a|^2 + |b|^2 - 2 a b^T`` (one BLAS product, the
    norms folded in as two extra columns) is read in both directions: row minima for the ratio
    test, column minima for the mutual check. For SIFT descriptors (uint8, D = 128, norm ~512)
    every partial sum is an integer below 2**24, so the distances are exact. On 1000 x 1000 SIFT
    descriptors this takes ~2 ms, ~5x faster than ``cv2.BFMatcher`` knnMatch alone (10 ms) and
    3-5 % of one extraction (``python benchmarks/bench_features.py``).

    Args:
        current: (N, D) uint8 descriptors of the current view.
        reference: (M, D) uint8 descriptors of the reference view.
        ratio: keep i -> j when ``dist(i, j) < ratio * dist(i, second nearest)``.
        mutual: also require ``i`` to be ``j``'s nearest current descriptor.

    Returns:
        (idx_cur, idx_ref): (K,) int64 each, pair by pair, in increasing ``idx_cur``.
    """
    a = np.asarray(current)
    b = np.asarray(reference)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise InputError(
            f"expected descriptors (N, D) and (M, D) of one length D, got {a.shape} and {b.shape}"
        )
    n, m = a.shape[0], b.shape[0]
    if n == 0 or m == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    d = a.shape[1]
    # Fold the norms into the product: [a, |a|^2, 1] . [-2b, 1, |b|^2] = |a - b|^2.
    aa = np.empty((n, d + 2), np.float32)
    aa[:, :d] = a
    aa[:, d] = np.einsum("ij,ij->i", aa[:, :d], aa[:, :d])
    aa[:, d + 1] = 1.0
    bb = np.empty((m, d + 2), np.float32)
    bb[:, :d] = b
    bb[:, d + 1] = np.einsum("ij,ij->i", bb[:, :d], bb[:, :d])
    bb[:, :d] *= -2.0
    bb[:, d] = 1.0
    d2 = aa @ bb.T  # (N, M) squared distances
    rows = np.arange(n)
    j1 = np.argmin(d2, axis=1)
    best = d2[rows, j1]
    d2[rows, j1] = np.inf
    second = d2.min(axis=1)  # inf when M == 1: the ratio test passes
    d2[rows, j1] = best
    ok = best < (ratio * ratio) * second
    if mutual:
        # i is j's nearest current descriptor iff no other row of column j is closer; a tie
        # (two rows equally near) leaves j ambiguous and both are dropped by the count below.
        ok &= best <= d2.min(axis=0)[j1]
        counts = np.bincount(j1[ok], minlength=m)
        ok &= counts[j1] == 1
    idx = np.flatnonzero(ok).astype(np.int64)
    return idx, j1[idx].astype(np.int64)


def match_features(
    current: Features, reference: Features, params: FeatureParams | None = None
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Match current features to reference features (ratio test + mutual check).

    Args:
        current: features of the current view.
        reference: features of the reference (home) view.
        params: ``ratio`` and ``mutual`` are read; default ``FeatureParams()``.

    Returns:
        (idx_cur, idx_ref): (K,) int64 each; ``current.bearings[idx_cur[k]]`` matches
        ``reference.bearings[idx_ref[k]]``. Empty arrays when either side is empty.

    Raises:
        InputError: not Features, or descriptors of different lengths.
    """
    for name, f in (("current", current), ("reference", reference)):
        if not isinstance(f, Features):
            raise InputError(f"expected {name} as Features, got {type(f).__name__}")
    p = FeatureParams() if params is None else params
    return match_descriptors(current.descriptors, reference.descriptors, p.ratio, p.mutual)
