"""Tests of topo_nav.nav.localize: descriptor invariance, picking the right place, not-localized."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from topo_nav.errors import DegenerateInputError, InputError, RobotLost
from topo_nav.homing.features import extract_features
from topo_nav.homing.synthetic import synthetic_panorama
from topo_nav.nav.localize import LocalizeParams, Localizer, global_descriptor
from topo_nav.nav.map import TopoMap

W = 1014
N_PLACES = 6


@cache
def place(seed: int, colour: bool = False) -> np.ndarray:
    # 40 blobs instead of 160: 4x faster to draw, still ~1000 SIFT features
    pano = synthetic_panorama(W, 172, seed=seed, n_blobs=40, colour=colour)
    pano.flags.writeable = False
    return pano


@pytest.fixture(scope="module")
def places():
    panos = [place(1000 + s) for s in range(N_PLACES)]
    return panos, [extract_features(p) for p in panos], [global_descriptor(p) for p in panos]


def noisy_roll(pano: np.ndarray, k: int, seed: int, sigma: float = 6.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = np.roll(pano, k, axis=1).astype(np.float64) + rng.normal(0.0, sigma, pano.shape)
    return np.clip(np.round(q), 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- global descriptor


@pytest.mark.parametrize("k", [1, 37, 253, 507, 1013])
def test_descriptor_invariant_to_rotation(k):
    pano = place(7)
    d = global_descriptor(pano)
    assert d.shape == (128,) and d.dtype == np.float32
    assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(global_descriptor(np.roll(pano, k, axis=1)), d, atol=1e-5)


def test_descriptor_colour_rotation_and_gain():
    pano = place(8, colour=True)
    d = global_descriptor(pano)
    np.testing.assert_allclose(global_descriptor(np.roll(pano, 300, axis=1)), d, atol=1e-5)
    # brightness offset (DC dropped) and gain (L2 norm) cancel, up to uint8 rounding
    darker = np.round(pano.astype(np.float64) * 0.5 + 20).astype(np.uint8)
    assert float(global_descriptor(darker) @ d) > 0.999


def test_descriptor_separates_places(places):
    _, _, descs = places
    sims = np.stack(descs) @ np.stack(descs).T
    off = sims[~np.eye(N_PLACES, dtype=bool)]
    assert off.max() < 0.99
    # a rolled noisy copy is closer to its own place than to any other
    q = global_descriptor(noisy_roll(place(1003), 400, seed=1))
    assert int(np.argmax(np.stack(descs) @ q)) == 3


def test_descriptor_of_uniform_image_is_zero_not_nan():
    d = global_descriptor(np.full((172, W), 128, np.uint8))
    assert np.all(d == 0)


def test_descriptor_input_errors():
    with pytest.raises(InputError, match=r"\(H, W\) or \(H, W, 3\)"):
        global_descriptor(np.zeros((10, 100, 4), np.uint8))
    with pytest.raises(InputError, match="at least 8 rows"):
        global_descriptor(np.zeros((4, 100), np.uint8))


# --------------------------------------------------------------------------- localization


@pytest.fixture(scope="module")
def localizer(places):
    _, feats, descs = places
    ids = np.arange(10, 10 + N_PLACES)
    return Localizer(ids, np.stack(descs), list(feats))


@pytest.mark.parametrize("which, k", [(0, 0), (3, 150), (4, -400), (5, 1000)])
def test_localizes_rolled_noisy_copy(places, localizer, which, k):
    panos, _, _ = places
    loc = localizer.localize(noisy_roll(panos[which], k, seed=which))
    assert loc.localized, loc.reason
    assert loc.node == 10 + which
    assert loc.confidence > 0.8
    assert loc.inliers >= 50
    # np.roll by k columns = a counter-clockwise turn of 2*pi*k/W since the keyframe
    expected = np.angle(np.exp(2j * np.pi * k / W))
    assert abs(np.angle(np.exp(1j * (loc.rotation - expected)))) < 2 * np.pi / W
    assert len(loc.shortlist) == LocalizeParams().shortlist
    assert loc.shortlist[0].node == loc.node  # the descriptor shortlist ranks it first too


def test_unrelated_panorama_not_localized(localizer):
    stranger = place(4242)
    loc = localizer.localize(stranger)
    assert not loc.localized
    assert loc.inliers < LocalizeParams().min_inliers
    assert loc.reason
    with pytest.raises(RobotLost, match="not localized"):
        localizer.require(stranger)


def test_features_and_descriptor_given_instead_of_panorama(places, localizer):
    panos, _, _ = places
    q = noisy_roll(panos[2], 77, seed=9)
    loc = localizer.localize(features=extract_features(q), descriptor=global_descriptor(q))
    assert loc.localized and loc.node == 12
    with pytest.raises(InputError, match="panorama"):
        localizer.localize(features=extract_features(q))


def test_among_restricts_the_search(places, localizer):
    panos, _, _ = places
    q = noisy_roll(panos[4], 10, seed=3)
    loc = localizer.localize(q, among=[10, 11, 12])
    assert loc.node in (10, 11, 12) and not loc.localized
    with pytest.raises(InputError, match="node ids"):
        localizer.localize(q, among=[999])


def test_confidence_a_distant_twin_is_ambiguous_a_neighbour_is_not(places):
    """The same keyframe at two nodes: rivals unless the graph says they are neighbours."""
    import networkx as nx

    panos, feats, descs = places
    ids = [1, 2, 3, 4]
    d = np.stack([descs[0], descs[1], descs[2], descs[0]])
    f = [feats[0], feats[1], feats[2], feats[0]]
    q = noisy_roll(panos[0], 50, seed=4)
    far = nx.path_graph([1, 2, 3, 4])  # 1 and 4 three hops apart
    loc = Localizer(ids, d, f, graph=far).localize(q)
    assert loc.node in (1, 4) and loc.confidence == 0.0 and not loc.localized
    assert "confidence" in loc.reason
    near = nx.cycle_graph([1, 2, 3, 4])  # 1 and 4 adjacent
    loc = Localizer(ids, d, f, graph=near).localize(q)
    assert loc.localized and loc.node in (1, 4) and loc.confidence > 0.8


def test_from_map_lazy_features_and_thumbnail_fallback(places, tmp_path):
    panos, feats, descs = places
    with TopoMap.create(tmp_path / "loc.map") as m:
        for k, (p, f) in enumerate(zip(panos, feats, strict=True)):
            # node 3 stored without a descriptor: the localizer derives it from the thumbnail
            m.add_node(f, thumbnail=p, descriptor=None if k == 2 else descs[k])
            if k:
                m.add_edge(k, k + 1, 1.0)
        loc = Localizer.from_map(m)
        assert len(loc) == N_PLACES
        for which in (2, 5):
            r = loc.localize(noisy_roll(panos[which], 321, seed=which))
            assert r.localized and r.node == which + 1, r.reason
        # the stored features are the map's 200 strongest, not the full set
        assert len(loc.features(3)) == m.params.max_features


def test_localizer_input_errors(places):
    _, feats, descs = places
    with pytest.raises(InputError, match="aligned with ids"):
        Localizer([1, 2], np.stack(descs[:3]), feats[:2])
    with pytest.raises(InputError, match="unique"):
        Localizer([1, 1], np.stack(descs[:2]), feats[:2])
    with pytest.raises(DegenerateInputError):
        Localizer([], np.zeros((0, 128), np.float32), [])
    with pytest.raises(InputError, match="shortlist"):
        LocalizeParams(shortlist=0)


def test_a_poor_shortlist_is_widened(places):
    """The descriptor ranks the right place last (under other light it can: random:12 in low
    sun ranked the start's keyframe 17th of 32): its SIFT match still finds it, but only when
    the shortlist's best is poor enough to widen the search."""
    panos, feats, descs = places
    extra = [place(1006), place(1007)]
    f = [*feats, *(extract_features(p) for p in extra)]
    d = np.stack([*descs, *(global_descriptor(p) for p in extra)])
    d[3] = -d[3]  # cosine < 0 with every view (the entries are >= 0): ranked last of 8
    ids = np.arange(10, 18)
    q = noisy_roll(panos[3], 200, seed=5)
    loc = Localizer(ids, d, f).localize(q)
    assert loc.localized and loc.node == 13 and loc.inliers >= 50
    assert len(loc.shortlist) == 8  # the five by descriptor, then the other three
    narrow = Localizer(ids, d, f, params=LocalizeParams(widen_below=0)).localize(q)
    assert narrow.node != 13 and not narrow.localized and len(narrow.shortlist) == 5
    # a strong best is not widened: the place itself, ranked first
    q0 = noisy_roll(panos[0], 10, seed=6)
    assert len(Localizer(ids, d, f).localize(q0).shortlist) == 5
