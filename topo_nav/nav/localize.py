"""Which map node is the robot nearest, by appearance only.

Two stages:

1. **Shortlist** by a rotation-invariant global descriptor (:func:`global_descriptor`): every
   node's descriptor is one row of an (M, G) float32 matrix held in memory; one matrix-vector
   product gives the cosine similarity to all M nodes, the K most similar are kept.
2. **Confirm** each candidate by SIFT matching (:func:`~topo_nav.homing.features.match_features`)
   and the rotation vote (:func:`~topo_nav.homing.outliers.reject_outliers`); the candidate with
   the most inliers wins, and its vote is the heading change since the keyframe (a visual compass).

The global descriptor is a Fourier signature (after Menegatti, Maeda and Ishiguro, "Image-based
memory for robot navigation using properties of omnidirectional images", RAS 2004): the grey
panorama is cut into ``bands`` horizontal bands, each averaged over its rows into a signal along
azimuth; a rotation of the robot is a circular shift of that signal, which leaves the magnitudes
of its discrete Fourier transform unchanged. Harmonics 1..``harmonics`` (the DC term, i.e. the
brightness, is dropped) divided by W, square-rooted (so that low harmonics do not dominate),
make the descriptor, L2-normalised (a gain in brightness cancels). Because every column enters
the full-length FFT, ``np.roll`` of the panorama by any number of columns gives the same
descriptor up to float rounding, and a thumbnail gives nearly the same one (cosine ~0.9996 on
the synthetic panoramas), which is what :meth:`Localizer.from_map` falls back on for nodes
stored without a descriptor.

Decision (:class:`LocalizeParams`): with ``n1`` the inliers of the best candidate, ``m1`` its
matches, and ``n2`` the inliers of the best candidate that is neither the winner nor within
``exclude_hops`` graph hops of it (neighbours on a route look alike and are no ambiguity),

    confidence = (n1 - n2) / n1            in [0, 1]; 1 when nothing else matched
    localized  = n1 >= min_inliers and n1 / m1 >= min_inlier_ratio
                 and confidence >= min_confidence
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Annotated, Any

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from topo_nav.checks import COUNT, FRACTION, NON_NEGATIVE, POSITIVE_ANGLE, POSITIVE_COUNT, checked
from topo_nav.errors import DegenerateInputError, InputError, RobotLost
from topo_nav.homing.features import (
    NAV_FEATURES,
    FeatureParams,
    Features,
    extract_features,
    match_features,
)
from topo_nav.homing.outliers import reject_outliers
from topo_nav.homing.panorama import check_panorama
from topo_nav.nav.sequence import within

if TYPE_CHECKING:
    from topo_nav.nav.map import TopoMap

__all__ = [
    "Candidate",
    "DescriptorParams",
    "Localization",
    "LocalizeParams",
    "Localizer",
    "global_descriptor",
]


# --------------------------------------------------------------------------- global descriptor

# Harmonic amplitudes below this [grey levels] are rounding noise (a uint8 step is 1 level).
_FLAT = 1e-3


@dataclass(frozen=True)
@checked
class DescriptorParams:
    """Shape of the global descriptor; G = ``bands * harmonics``.

    Attributes:
        bands: horizontal bands the panorama rows are split into.
        harmonics: Fourier harmonics kept per band (1..harmonics; DC dropped).
    """

    bands: Annotated[int, POSITIVE_COUNT] = 8
    harmonics: Annotated[int, POSITIVE_COUNT] = 16


def global_descriptor(
    panorama: NDArray[np.uint8], params: DescriptorParams | None = None
) -> NDArray[np.float32]:
    """Rotation-invariant appearance descriptor of a panorama (a Fourier signature).

    Args:
        panorama: uint8 (H, W) grey or (H, W, 3) colour; H >= ``bands``, W > 2 * ``harmonics``.
        params: bands and harmonics (default :class:`DescriptorParams`).

    Returns:
        (G,) float32 of unit L2 norm, G = bands * harmonics; all zeros for an image without
        structure along azimuth (every harmonic below 1e-3 grey levels).

    Raises:
        InputError: not a panorama, or too small for the requested bands/harmonics.
    """
    img = check_panorama(panorama)
    p = DescriptorParams() if params is None else params
    grey = img.astype(np.float64) if img.ndim == 2 else img.astype(np.float64).mean(axis=2)
    h, w = grey.shape
    if h < p.bands or w <= 2 * p.harmonics:
        raise InputError(
            f"expected a panorama of at least {p.bands} rows and {2 * p.harmonics + 1} columns "
            f"for {p.bands} bands x {p.harmonics} harmonics, got {img.shape}"
        )
    edges = np.linspace(0, h, p.bands + 1).round().astype(int)
    bands = np.add.reduceat(grey, edges[:-1], axis=0) / np.diff(edges)[:, None]
    spectrum = np.abs(np.fft.rfft(bands, axis=1)[:, 1 : p.harmonics + 1]) / w
    if float(spectrum.max()) < _FLAT:
        return np.zeros(spectrum.size, np.float32)  # no structure along azimuth: no direction
    v = np.sqrt(spectrum).ravel()
    return (v / np.linalg.norm(v)).astype(np.float32)


# --------------------------------------------------------------------------- values


@dataclass(frozen=True)
@checked
class LocalizeParams:
    """Parameters of :class:`Localizer`.

    Attributes:
        shortlist: K, candidates confirmed by SIFT matching.
        outlier_threshold: inlier half-width of the rotation vote [rad] (the paper's 1.0).
        min_inliers: fewest inliers of the best candidate to be localized ...
        weak_inliers: ... or this many, when the confidence is at least ``weak_confidence``
            (a dark or relit scene matches less, but a lone clear winner is still one).
        weak_confidence: see ``weak_inliers``.
        min_inlier_ratio: fewest inliers / matches of the best candidate. Matches to an
            unrelated place vote at random: a 1 rad threshold admits about 1/pi of them.
        min_confidence: least ``(n1 - n2) / n1`` (see the module docstring).
        exclude_hops: candidates within this many graph hops of the winner do not count as
            rivals (needs a graph; without one every other node is a rival) ...
        exclude_distance: ... nor those within this distance of it along the graph's edges
            (their odometry cost; a loop closure counts 0) [m]: with keyframes 0.15-2 m apart a
            count of hops is no measure of nearness.
        widen_below: a shortlist whose best candidate has fewer inliers than this is widened
            to ``widen_to`` nodes, the next ones by descriptor (0: never) ...
        widen_to: ... (all of a smaller map). The descriptor, the brightness of row bands
            along azimuth, ranks a view poorly under other light: random:12 in low sun, at
            its start keyframe's very pose, ranked that keyframe 17th of 32; the five
            shortlisted, 2.4-2.9 m off, matched with 17-30 inliers, the start keyframe with
            121, and the robot set off from the wrong place. Confirming a node costs ~10 ms.
        feature_params: extraction (for a panorama query) and matching parameters.
        descriptor_params: global descriptor shape; must match the map's descriptors.
        cache_size: keyframe features kept in memory after loading (least recently used out).
    """

    shortlist: Annotated[int, POSITIVE_COUNT] = 5
    outlier_threshold: Annotated[float, POSITIVE_ANGLE, "rad"] = 1.0
    min_inliers: Annotated[int, COUNT] = 20
    weak_inliers: Annotated[int, COUNT] = 12
    weak_confidence: Annotated[float, FRACTION] = 0.6
    min_inlier_ratio: Annotated[float, FRACTION] = 0.5
    min_confidence: Annotated[float, FRACTION] = 0.3
    exclude_hops: Annotated[int, COUNT] = 2
    exclude_distance: Annotated[float, NON_NEGATIVE, "m"] = 1.0
    widen_below: Annotated[int, COUNT] = 40
    widen_to: Annotated[int, POSITIVE_COUNT] = 48
    feature_params: FeatureParams = NAV_FEATURES
    descriptor_params: DescriptorParams = field(default_factory=DescriptorParams)
    cache_size: Annotated[int, COUNT] = 512


@dataclass(frozen=True)
class Candidate:
    """One shortlisted node and how well it matched.

    Attributes:
        node: node id.
        similarity: cosine similarity of the global descriptors, in [-1, 1].
        matches: SIFT matches (ratio test + mutual check).
        inliers: matches consistent with the voted rotation.
        rotation: heading change ``theta_now - theta_node`` [rad] from the vote, or None
            when there was no match to vote with.
    """

    node: int
    similarity: float
    matches: int
    inliers: int
    rotation: float | None


@dataclass(frozen=True)
class Localization:
    """The answer of :meth:`Localizer.localize`.

    Attributes:
        node: best node id (the most inliers), or None if no candidate matched at all.
        localized: True when the best node passes the thresholds of :class:`LocalizeParams`.
        confidence: ``(n1 - n2) / n1`` in [0, 1] (0 when nothing matched).
        inliers: n1, the inliers of the best node.
        rotation: heading change ``theta_now - theta_node`` [rad] (visual compass), or None.
        shortlist: the candidates, most similar descriptor first.
        reason: why not localized ('' when localized).
    """

    node: int | None
    localized: bool
    confidence: float
    inliers: int
    rotation: float | None
    shortlist: tuple[Candidate, ...]
    reason: str = ""


FeatureSource = Callable[[int], Features] | Mapping[int, Features] | Sequence[Features]


# --------------------------------------------------------------------------- the localizer


class Localizer:
    """Shortlist by global descriptor, confirm by SIFT + rotation vote.

    Args:
        ids: (M,) node ids.
        descriptors: (M, G) global descriptors, index-aligned with ``ids`` (L2-normalised here).
        features: keyframe features per node: a callable ``id -> Features`` (called lazily, the
            result cached), a mapping ``id -> Features``, or a sequence aligned with ``ids``.
        graph: the map's graph, for ``exclude_hops`` (optional).
        params: thresholds (default :class:`LocalizeParams`).
    """

    def __init__(
        self,
        ids: Sequence[int] | NDArray[np.integer],
        descriptors: NDArray[np.floating],
        features: FeatureSource,
        *,
        graph: nx.Graph | None = None,
        params: LocalizeParams | None = None,
    ) -> None:
        self.params = LocalizeParams() if params is None else params
        id_arr = np.asarray(ids)
        if id_arr.ndim != 1 or (id_arr.size and not np.issubdtype(id_arr.dtype, np.integer)):
            raise InputError(f"expected ids as (M,) ints, got {id_arr.dtype} {id_arr.shape}")
        d = np.asarray(descriptors, dtype=np.float32)
        g = self.params.descriptor_params.bands * self.params.descriptor_params.harmonics
        if d.ndim != 2 or d.shape[0] != id_arr.shape[0] or (d.shape[0] and d.shape[1] != g):
            raise InputError(
                f"expected descriptors of shape ({id_arr.shape[0]}, {g}) aligned with ids, "
                f"got {d.shape}"
            )
        if id_arr.size == 0:
            raise DegenerateInputError("a localizer needs at least 1 node, got 0")
        if np.unique(id_arr).size != id_arr.size:
            raise InputError("expected unique node ids")
        norms = np.linalg.norm(d, axis=1, keepdims=True)
        self._ids = id_arr.astype(np.int64)
        self._index = {int(n): k for k, n in enumerate(self._ids)}
        self._desc = np.ascontiguousarray(d / np.where(norms > 0, norms, 1.0), dtype=np.float32)
        if isinstance(features, Mapping):
            self._load: Callable[[int], Features] = features.__getitem__
        elif callable(features):
            self._load = features
        elif isinstance(features, Sequence):
            if len(features) != id_arr.size:
                raise InputError(
                    f"expected {id_arr.size} Features aligned with ids, got {len(features)}"
                )
            seq = features
            self._load = lambda nid: seq[self._index[nid]]
        else:
            raise InputError(
                "expected features as a callable, mapping or sequence, "
                f"got {type(features).__name__}"
            )
        self._graph = graph
        self._cache: OrderedDict[int, Features] = OrderedDict()

    @classmethod
    def from_map(
        cls, topomap: TopoMap, params: LocalizeParams | None = None, *, preload: bool = False
    ) -> Localizer:
        """A localizer over every node of a map.

        Descriptors are read once into memory; nodes stored without one get the descriptor of
        their thumbnail. Keyframe features are read lazily (``preload=True`` reads them all now).

        Raises:
            DegenerateInputError: the map has no nodes.
        """
        from topo_nav.nav.keyframe import map_features

        p = LocalizeParams() if params is None else params
        # a query is extracted as the map's keyframes were (equalized or not)
        features = map_features(p.feature_params, topomap.meta)
        if features is not p.feature_params:
            p = replace(p, feature_params=features)
        ids, desc = topomap.descriptors()
        all_ids = topomap.node_ids()
        if all_ids.size == 0:
            raise DegenerateInputError(f"{topomap.path}: the map has no nodes to localize against")
        g = p.descriptor_params.bands * p.descriptor_params.harmonics
        by_id = {int(i): desc[k] for k, i in enumerate(ids) if desc.shape[1] == g}
        if ids.size and desc.shape[1] != g:
            raise InputError(
                f"{topomap.path}: map descriptors have {desc.shape[1]} values, "
                f"the localizer expects {g} ({p.descriptor_params})"
            )
        rows = []
        for nid in all_ids:
            d = by_id.get(int(nid))
            if d is None:
                d = global_descriptor(topomap.thumbnail(int(nid)), p.descriptor_params)
            rows.append(d)
        feats: FeatureSource
        if preload:
            feats = {n.id: n.features for n in topomap.iter_nodes()}
        else:
            feats = lambda nid: topomap.node(nid).features  # noqa: E731
        return cls(all_ids, np.stack(rows), feats, graph=topomap.graph(), params=p)

    def __len__(self) -> int:
        return int(self._ids.size)

    @property
    def ids(self) -> NDArray[np.int64]:
        """(M,) node ids, in the order of the descriptor matrix."""
        return self._ids

    def features(self, node_id: int) -> Features:
        """Keyframe features of one node (cached, least recently used dropped)."""
        nid = int(node_id)
        f = self._cache.get(nid)
        if f is not None:
            self._cache.move_to_end(nid)
            return f
        f = self._load(nid)
        if not isinstance(f, Features):
            raise InputError(f"expected Features for node {nid}, got {type(f).__name__}")
        if self.params.cache_size:
            self._cache[nid] = f
            while len(self._cache) > self.params.cache_size:
                self._cache.popitem(last=False)
        return f

    def shortlist(
        self,
        descriptor: NDArray[np.floating],
        k: int | None = None,
        *,
        among: Iterable[int] | None = None,
    ) -> list[tuple[int, float]]:
        """The ``k`` nodes of most similar descriptor, best first: ``[(id, cosine), ...]``.

        Args:
            descriptor: (G,) query descriptor.
            k: how many (default ``params.shortlist``).
            among: restrict to these node ids (e.g. near the expected node).
        """
        q = np.asarray(descriptor, dtype=np.float32)
        if q.shape != (self._desc.shape[1],):
            raise InputError(
                f"expected a descriptor of shape ({self._desc.shape[1]},), got {q.shape}"
            )
        n = float(np.linalg.norm(q))
        q = q / n if n > 0 else q
        k = self.params.shortlist if k is None else int(k)
        if among is None:
            sims = self._desc @ q
            rows = np.arange(self._ids.size)
        else:
            try:
                rows = np.array([self._index[int(i)] for i in among], dtype=np.int64)
            except KeyError as e:
                raise InputError(f"expected node ids of the localizer, got {e.args[0]}") from None
            sims = self._desc[rows] @ q
        k = min(k, sims.size)
        if k <= 0:
            return []
        top = np.argpartition(-sims, k - 1)[:k] if k < sims.size else np.arange(sims.size)
        top = top[np.argsort(-sims[top], kind="stable")]
        return [(int(self._ids[rows[t]]), float(sims[t])) for t in top]

    def localize(
        self,
        panorama: NDArray[np.uint8] | None = None,
        *,
        features: Features | None = None,
        descriptor: NDArray[np.floating] | None = None,
        among: Iterable[int] | None = None,
    ) -> Localization:
        """Find the node the robot is nearest.

        Give the panorama, or its features and descriptor (what is missing is computed from
        the panorama; a navigator that already extracted features passes them).

        Args:
            panorama: uint8 (H, W) or (H, W, 3) current view.
            features: its features (extracted with ``params.feature_params`` if None).
            descriptor: its (G,) global descriptor (computed if None).
            among: restrict the search to these node ids.

        Returns:
            A :class:`Localization`; ``localized`` False below the thresholds.

        Raises:
            InputError: neither a panorama nor both features and descriptor.
        """
        p = self.params
        if panorama is None and (features is None or descriptor is None):
            raise InputError("expected a panorama, or both its features and descriptor")
        if descriptor is None:
            descriptor = global_descriptor(panorama, p.descriptor_params)  # type: ignore[arg-type]
        if features is None:
            features = extract_features(panorama, p.feature_params)  # type: ignore[arg-type]
        elif not isinstance(features, Features):
            raise InputError(f"expected features as Features, got {type(features).__name__}")
        cands = [
            self._confirm(features, nid, sim)
            for nid, sim in self.shortlist(descriptor, among=among)
        ]
        if max((c.inliers for c in cands), default=0) < p.widen_below:
            # a poor best: the descriptor may have missed the place (other light)
            seen = {c.node for c in cands}
            cands += [self._confirm(features, nid, sim)
                      for nid, sim in self.shortlist(descriptor, p.widen_to, among=among)
                      if nid not in seen]  # fmt: skip
        return self._decide(tuple(cands))

    def require(self, panorama: NDArray[np.uint8] | None = None, **kwargs: Any) -> Localization:
        """:meth:`localize`, raising :class:`~topo_nav.errors.RobotLost` when not localized."""
        loc = self.localize(panorama, **kwargs)
        if not loc.localized:
            raise RobotLost(f"not localized: {loc.reason}")
        return loc

    def _confirm(self, query: Features, nid: int, sim: float) -> Candidate:
        ref = self.features(nid)
        ic, ir = match_features(query, ref, self.params.feature_params)
        if ic.size == 0:
            return Candidate(nid, sim, 0, 0, None)
        vote = reject_outliers(query.bearings[ic], ref.bearings[ir], self.params.outlier_threshold)
        return Candidate(nid, sim, int(ic.size), int(vote.inliers.sum()), vote.rotation)

    def _decide(self, cands: tuple[Candidate, ...]) -> Localization:
        p = self.params
        if not cands or max(c.inliers for c in cands) == 0:
            return Localization(None, False, 0.0, 0, None, cands, "no candidate matched")
        best = max(cands, key=lambda c: (c.inliers, c.similarity))
        near = self._near(best.node)
        rivals = [c.inliers for c in cands if c.node not in near]
        n1, n2 = best.inliers, max(rivals, default=0)
        confidence = (n1 - n2) / n1
        reasons = []
        if n1 < p.min_inliers and not (n1 >= p.weak_inliers and confidence >= p.weak_confidence):
            reasons.append(f"{n1} inliers < {p.min_inliers}")
        if n1 / best.matches < p.min_inlier_ratio:
            reasons.append(f"inlier ratio {n1}/{best.matches} < {p.min_inlier_ratio:g}")
        if confidence < p.min_confidence:
            reasons.append(
                f"confidence {confidence:.2f} < {p.min_confidence:g} (rival has {n2} inliers)"
            )
        return Localization(
            node=best.node,
            localized=not reasons,
            confidence=float(confidence),
            inliers=n1,
            rotation=best.rotation,
            shortlist=cands,
            reason="; ".join(reasons),
        )

    def _near(self, nid: int) -> set[int]:
        g, p = self._graph, self.params
        if g is None or nid not in g:
            return {nid}
        near = {nid}
        if p.exclude_hops:
            near |= set(nx.single_source_shortest_path_length(g, nid, cutoff=p.exclude_hops))
        if p.exclude_distance:
            near |= within(g, nid, p.exclude_distance)
        return near
