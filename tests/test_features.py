"""Tests of topo_nav.homing.features: SIFT extraction on a panorama and matching.

Known answers: a Gaussian blob drawn at a known column gives a feature at that column; rolling a
panorama by k columns shifts every bearing by -2*pi*k/W; a key point across the seam comes out
once, as the same key point does when the image content sits in the middle (rolling by 512 keeps
SIFT's pyramid sampling phase, so that reference is detected exactly as the seam copy is).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from topo_nav.errors import InputError
from topo_nav.homing.features import (
    FeatureParams,
    Features,
    exposure_matched,
    exposure_matched_to,
    extract_features,
    match_descriptors,
    match_features,
)
from topo_nav.homing.panorama import wrap_angle
from topo_nav.homing.synthetic import blob_field, synthetic_panorama
from topo_nav.homing.viewfeatures import dim_view_features, view_params

W, H = 1014, 172


@pytest.fixture(scope="module")
def pano():
    return synthetic_panorama(W, H, seed=0)


@pytest.fixture(scope="module")
def feats(pano):
    return extract_features(pano)


def _locations(f, centre=0.0):
    """Distinct key point locations (column relative to centre, wrapped; row; size)."""
    dc = (f.columns - centre + W / 2) % W - W / 2
    return np.unique(np.c_[dc, f.rows, f.scales], axis=0)


def _same_location(a, b):
    """(len(a), len(b)) bool: location a[i] and b[j] are one key point within tolerance."""
    tol = 0.5 + 0.15 * np.maximum(a[:, 2][:, None], b[:, 2][None, :])
    dist = np.hypot(a[:, 0][:, None] - b[:, 0][None, :], a[:, 1][:, None] - b[:, 1][None, :])
    return (dist < tol) & (np.abs(np.log(a[:, 2][:, None] / b[:, 2][None, :])) < 0.2)


# --------------------------------------------------------------------------- extraction


def test_extract_shapes_dtypes_and_convention(feats):
    n = len(feats)
    assert 300 <= n <= 1500
    assert feats.bearings.shape == (n,) and feats.bearings.dtype == np.float64
    assert feats.descriptors.shape == (n, 128) and feats.descriptors.dtype == np.uint8
    assert feats.responses.dtype == np.float32
    assert (feats.width, feats.height) == (W, H)
    assert np.all((feats.columns >= 0) & (feats.columns < W))
    assert np.all((feats.rows > -1) & (feats.rows < H))
    assert np.all(feats.scales > 0)
    # Bearings by hand from the convention.
    by_hand = (math.pi - 2 * math.pi * feats.columns / W + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(wrap_angle(feats.bearings - by_hand), 0.0, atol=1e-12)
    assert not feats.bearings.flags.writeable
    assert feats.descriptors.max() > 100  # really SIFT values, not a 0..1 float scale


def test_blob_at_known_column_gives_feature_at_that_bearing():
    rng = np.random.default_rng(3)
    for _ in range(4):
        col, row, sigma = rng.uniform(50, 950), rng.uniform(60, 110), rng.uniform(3, 8)
        img = np.round(60 + 150 * blob_field(W, H, col, row, sigma)).astype(np.uint8)
        f = extract_features(img)
        assert len(f) >= 1
        i = np.argmin(np.hypot(f.columns - col, f.rows - row))
        assert abs(f.columns[i] - col) < 0.15  # sub-pixel, no 0.25 px up-sampling bias
        assert abs(f.rows[i] - row) < 0.15
        expected = wrap_angle(math.pi - 2 * math.pi * col / W)
        assert abs(wrap_angle(f.bearings[i] - expected)) < 0.15 * 2 * math.pi / W


def test_colour_panorama_is_accepted():
    colour = synthetic_panorama(W, H, seed=4, colour=True)
    f = extract_features(colour)
    grey = np.round(colour @ np.array([0.299, 0.587, 0.114])).astype(np.uint8)
    g = extract_features(grey)
    assert len(f) > 200
    assert abs(len(f) - len(g)) < 0.05 * len(g)


@pytest.mark.parametrize("k", [1, 2, 37, 512, 507])
def test_rolling_shifts_every_bearing(pano, feats, k):
    rolled = extract_features(np.roll(pano, k, axis=1))
    assert abs(len(rolled) - len(feats)) <= 0.03 * len(feats)
    ic, ir = match_features(rolled, feats)
    assert len(ic) >= 0.8 * len(feats)
    d = wrap_angle(rolled.bearings[ic] - feats.bearings[ir] + 2 * math.pi * k / W)
    one_px = 2 * math.pi / W
    assert np.mean(np.abs(d) < one_px) >= 0.97
    assert np.median(np.abs(d)) < 0.05 * one_px
    np.testing.assert_allclose(rolled.scales[ic], feats.scales[ir], rtol=0.2)


def test_blob_on_the_seam_found_once_as_in_the_middle():
    def blob_image(col):
        img = 60 + 150 * blob_field(W, H, col, 86.0, 6.0)
        return np.round(img).astype(np.uint8)

    middle = _locations(extract_features(blob_image(512.0)), 512.0)
    seam = _locations(extract_features(blob_image(0.0)), 0.0)
    assert len(middle) >= 1
    assert len(seam) == len(middle)
    same = _same_location(seam, middle)
    assert np.all(same.sum(axis=0) == 1) and np.all(same.sum(axis=1) == 1)


@pytest.mark.parametrize("offset", np.arange(-2.5, -0.49, 0.25))
def test_coarse_key_points_across_the_seam_neither_lost_nor_doubled(offset):
    # A blob with a satellite: its size-~17 px key point (a coarse octave, where the two seam
    # copies are sampled at different pyramid phases) sits ~1.5 px right of the blob centre,
    # so these offsets sweep it across column 0. A plain [0, W) cut loses it at offset -1.5.
    sigma = 10.0

    def image(col):
        img = (
            60
            + 150 * blob_field(W, H, col, 86.0, sigma)
            + 60 * blob_field(W, H, col + 0.9 * sigma, 86.0 - 0.5 * sigma, 0.4 * sigma)
        )
        return np.round(img).astype(np.uint8)

    def near(locs):
        return locs[np.hypot(locs[:, 0], locs[:, 1] - 86.0) < 3 * sigma]

    reference = near(_locations(extract_features(image(offset + 512.0)), offset + 512.0))
    seam = near(_locations(extract_features(image(offset)), offset))
    assert len(reference) >= 1
    same = _same_location(seam, reference)
    assert np.all(same.sum(axis=0) == 1), "a key point at the seam was lost or doubled"
    assert np.all(same.sum(axis=1) == 1), "the seam produced a key point the middle has not"


def test_n_features_keeps_the_strongest(pano, feats):
    few = extract_features(pano, FeatureParams(n_features=100))
    assert len(few) == 100
    cutoff = np.sort(feats.responses)[-100]
    assert np.all(few.responses >= cutoff - 1e-6)


def test_blank_panorama_gives_empty_features():
    f = extract_features(np.full((H, W), 128, np.uint8))
    assert len(f) == 0
    assert f.descriptors.shape == (0, 128)
    assert (f.width, f.height) == (W, H)


@pytest.mark.parametrize(
    ("image", "fragments"),
    [
        (np.zeros((H, W, 4), np.uint8), ["(H, W) or (H, W, 3)", f"({H}, {W}, 4)"]),
        (np.zeros(W, np.uint8), ["(H, W) or (H, W, 3)", f"({W},)"]),
        (np.zeros((1, H, W, 3), np.uint8), ["(H, W) or (H, W, 3)", f"(1, {H}, {W}, 3)"]),
        (np.zeros((H, W), np.float64), ["uint8", "float64"]),
        (np.zeros((0, W), np.uint8), ["non-empty", f"(0, {W})"]),
    ],
)
def test_extract_rejects_bad_input(image, fragments):
    with pytest.raises(InputError) as err:
        extract_features(image)
    for fragment in fragments:
        assert fragment in str(err.value)


# --------------------------------------------------------------------------- Features value


def test_features_validation_and_empty():
    e = Features.empty(100, 20)
    assert len(e) == 0 and e.descriptors.shape == (0, 128)
    z3 = np.zeros(3)
    with pytest.raises(InputError, match="length"):
        Features(z3, np.zeros(2), np.zeros((3, 128), np.uint8), z3, z3, z3, 100, 20)
    with pytest.raises(InputError, match="uint8"):
        Features(z3, z3, np.zeros((3, 128)), z3, z3, z3, 100, 20)
    with pytest.raises(InputError, match="width"):
        Features(z3, z3, np.zeros((3, 128), np.uint8), z3, z3, z3, 0, 20)


def test_feature_params_validation():
    with pytest.raises(InputError, match="ratio"):
        FeatureParams(ratio=1.5)
    with pytest.raises(InputError):
        FeatureParams(pad_columns=-1)


# --------------------------------------------------------------------------- matching


def test_self_matching_is_one_to_one(feats):
    ic, ir = match_features(feats, feats)
    assert ic.dtype == np.int64 and ir.dtype == np.int64
    np.testing.assert_array_equal(ic, ir)
    assert len(ic) >= 0.95 * len(feats)


def test_unrelated_panoramas_match_little(feats):
    other = extract_features(synthetic_panorama(W, H, seed=11))
    ic, _ = match_features(feats, other)
    assert len(ic) < 0.05 * min(len(feats), len(other))


def _brute_force(a, b, ratio, mutual):
    """Independent reference: float64 distances, loops."""
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2))
    out = []
    for i in range(len(a)):
        order = np.argsort(d[i])
        j = order[0]
        if len(b) > 1 and not d[i, j] < ratio * d[i, order[1]]:
            continue
        if mutual and np.argmin(d[:, j]) != i:
            continue
        out.append((i, j))
    return [p[0] for p in out], [p[1] for p in out]


@pytest.mark.parametrize("mutual", [True, False])
@pytest.mark.parametrize("ratio", [0.7, 0.9, 1.0])
def test_match_descriptors_equals_brute_force(ratio, mutual):
    rng = np.random.default_rng(5)
    ref = rng.integers(0, 256, size=(60, 128), dtype=np.uint8)
    noise = rng.integers(-25, 26, size=(60, 128))
    cur = np.clip(ref.astype(int) + noise, 0, 255).astype(np.uint8)[rng.permutation(60)[:45]]
    cur = np.concatenate([cur, rng.integers(0, 256, size=(20, 128), dtype=np.uint8)])
    ic, ir = match_descriptors(cur, ref, ratio, mutual)
    bi, bj = _brute_force(cur, ref, ratio, mutual)
    assert ic.tolist() == bi and ir.tolist() == bj
    assert len(ic) > 0


def _features_from_descriptors(desc):
    n = len(desc)
    z = np.zeros(n)
    return Features(z, np.ones(n), np.asarray(desc, np.uint8), z, z, z, 100, 20)


def test_ratio_test_removes_an_ambiguous_match():
    base = np.full(128, 100, np.uint8)
    cur = _features_from_descriptors([base])
    b1, b2, far = base.copy(), base.copy(), np.zeros(128, np.uint8)
    b1[0] += 10
    b2[1] += 11  # b2 is nearly as close as b1: ambiguous
    ref = _features_from_descriptors([far, b1, b2])
    ic, _ = match_features(cur, ref, FeatureParams(ratio=0.8))
    assert len(ic) == 0
    ic, ir = match_features(cur, ref, FeatureParams(ratio=1.0))
    assert ic.tolist() == [0] and ir.tolist() == [1]


def test_mutual_check_removes_a_many_to_one_match():
    b = np.full(128, 100, np.uint8)
    a1, a2 = b.copy(), b.copy()
    a1[0] += 5  # a1 is b's nearest current descriptor
    a2[0] += 30  # a2's nearest is b too, but b prefers a1
    cur = _features_from_descriptors([a1, a2])
    ref = _features_from_descriptors([b, np.zeros(128, np.uint8)])
    ic, ir = match_features(cur, ref, FeatureParams(mutual=True))
    assert ic.tolist() == [0] and ir.tolist() == [0]
    ic, ir = match_features(cur, ref, FeatureParams(mutual=False))
    assert ic.tolist() == [0, 1] and ir.tolist() == [0, 0]


def test_matching_empty_and_mismatched_inputs(feats):
    empty = Features.empty(W, H)
    for ic, ir in (match_features(empty, feats), match_features(feats, empty)):
        assert ic.shape == (0,) and ir.shape == (0,) and ic.dtype == np.int64
    short = _features_from_descriptors(np.zeros((3, 64), np.uint8))
    with pytest.raises(InputError) as err:
        match_features(short, feats)
    assert "(3, 64)" in str(err.value) and "128" in str(err.value)
    with pytest.raises(InputError, match="Features"):
        match_features(feats.descriptors, feats)
    one = _features_from_descriptors(feats.descriptors[:1])
    ic, ir = match_features(one, feats)
    assert ic.tolist() == [0] and ir.tolist() == [0]


def test_features_do_not_depend_on_the_opencv_thread_count():
    """Route runs are reproducible whether SIFT runs on one thread (the benchmarks) or on one
    per core (``topo-nav goto``): the same panorama gives exactly the same features."""
    import cv2

    before = cv2.getNumThreads()
    try:
        pano = synthetic_panorama(1014, 172, seed=3)
        got = []
        for threads in (1, 2):
            cv2.setNumThreads(threads)
            got.append(extract_features(pano))
    finally:
        cv2.setNumThreads(before)
    a, b = got
    assert len(a) > 100
    for name in ("bearings", "scales", "descriptors", "rows", "responses"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


# --------------------------------------------------------------------------- exposure


def test_a_lower_threshold_adds_key_points_and_keeps_those_of_the_higher(pano, feats):
    low = extract_features(pano, view_params(FeatureParams()))  # contrast 0.02, not 0.04
    assert len(low) > 1.5 * len(feats)
    # every key point at 0.04 is one at 0.02, the same place, size and descriptor
    loc_hi, loc_lo = _locations(feats), _locations(low)
    assert _same_location(loc_hi, loc_lo).any(axis=1).all()
    # and they are exactly those whose response passes 0.04 / n_octave_layers (3)
    strong = dim_view_features(low, FeatureParams(), reference=len(feats))
    assert len(strong) == len(feats)
    assert np.array_equal(np.sort(strong.columns), np.sort(feats.columns))
    assert np.array_equal(strong.descriptors[np.argsort(strong.columns)],
                          feats.descriptors[np.argsort(feats.columns)])  # fmt: skip


def test_a_dim_view_keeps_its_faint_key_points(pano, feats):
    grey = pano if pano.ndim == 2 else pano.mean(axis=2).astype(np.uint8)
    dark = (grey.astype(np.uint16) // 3).astype(np.uint8)  # a third of the light
    low = extract_features(dark, view_params(FeatureParams()))
    n_strong = len(extract_features(dark))  # what passes the keyframes' threshold
    # fewer than 0.75 of the keyframe's (the bright view's) count pass: all of them are kept
    assert n_strong < 0.75 * len(feats)
    assert len(dim_view_features(low, FeatureParams(), reference=len(feats))) == len(low)
    # against a keyframe with as few features as the dark view's strong ones: strong only
    assert len(dim_view_features(low, FeatureParams(), reference=n_strong)) == n_strong
    # and the faint ones match the bright keyframe: more matches than the strong ones alone
    kept = dim_view_features(low, FeatureParams(), reference=len(feats))
    strong = dim_view_features(low, FeatureParams(), reference=n_strong)
    assert len(match_features(kept, feats)[0]) > 1.2 * len(match_features(strong, feats)[0])


def test_exposure_matched_brings_back_what_a_dark_view_loses(pano):
    grey = pano if pano.ndim == 2 else pano.mean(axis=2).astype(np.uint8)
    dark = (grey.astype(np.uint16) // 3).astype(np.uint8)  # a third of the light
    n_teach = len(extract_features(grey))
    n_dark = len(extract_features(dark))
    restored = exposure_matched(dark, float(grey.mean()))
    # the detector's contrast threshold is absolute: a third of the contrast loses key points
    assert n_dark < 0.8 * n_teach
    assert abs(restored.mean() / grey.mean() - 1) < 0.02  # the mean is the reference's
    assert len(extract_features(restored)) > 0.9 * n_teach


def test_exposure_matched_leaves_a_view_near_the_reference(pano):
    grey = pano if pano.ndim == 2 else pano.mean(axis=2).astype(np.uint8)
    for factor in (0.85, 1.0, 1.2):  # within 25 %
        out = exposure_matched(grey, float(grey.mean()) * factor)
        assert np.array_equal(out, grey)


def test_exposure_matched_gain_is_bounded():
    black = np.ones((40, 200), np.uint8)  # mean 1
    assert exposure_matched(black, 200.0).max() == 4  # at most 4x
    white = np.full((40, 200), 200, np.uint8)
    assert exposure_matched(white, 10.0).max() == 50  # at least 1/4
    assert np.array_equal(exposure_matched(white, 0.0), white)  # no reference: as it is


def test_exposure_matched_to_undoes_uneven_light_where_the_reference_is(pano):
    import cv2

    grey = pano if pano.ndim == 2 else pano.mean(axis=2).astype(np.uint8)
    w = grey.shape[1]
    thumb = cv2.resize(grey, (254, 43), interpolation=cv2.INTER_AREA)  # a keyframe thumbnail
    shift = w // 8  # the robot turned by 2 pi / 8 since the keyframe: columns move right
    view = np.roll(grey, shift, axis=1).astype(np.float64)
    view[:, : w // 2] *= 0.3  # half the view in shade
    view = view.astype(np.uint8)
    want = np.roll(grey, shift, axis=1).astype(np.float64)

    def quarter_errors(img):  # relative error of each quarter's mean against the lit view's
        q = w // 4
        return [abs(img[:, i * q:(i + 1) * q].mean() / want[:, i * q:(i + 1) * q].mean() - 1)
                for i in range(4)]

    turned = exposure_matched_to(view, thumb, 2 * np.pi * shift / w)
    assert max(quarter_errors(turned)) < 0.06
    # the reference not turned: its cells fall on other parts of the view
    assert max(quarter_errors(exposure_matched_to(view, thumb, 0.0))) > 0.1
    # one gain for the whole view leaves the shade dark and the light too bright
    assert max(quarter_errors(exposure_matched(view, float(grey.mean())))) > 0.3
    # within the tolerance of the reference's mean: as it came
    assert np.array_equal(exposure_matched_to(np.roll(grey, shift, axis=1), thumb, 0.0),
                          np.roll(grey, shift, axis=1))
