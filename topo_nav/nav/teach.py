"""Teach: build the topological map incrementally from a stream of panoramas.

While a route is driven (by a person with a joystick, or a scripted driver in simulation), every
panorama is compared with the last keyframe (:func:`topo_nav.nav.keyframe.compare_views`). A new
keyframe node is written when the view has changed enough:

- the scale-error measure ``error`` (length of the mean normalised SSVS vector) against the last
  keyframe exceeds ``keyframe_error``, or
- fewer matches survive the rotation vote than the inlier threshold: ``keyframe_inliers``, or,
  in a scene that offers few stable features (grass, plain walls), ``keyframe_inlier_fraction``
  of the most inliers any view had against this keyframe (what the keyframe *can* match here),
  but never fewer than twice ``compare.min_inliers``;

and an edge joins it to the previous node, its cost the odometry distance driven between them
(or 1 per edge without odometry). Both thresholds were chosen by measurement in the bundled
worlds (``docs/teach.md``): they keep the next keyframe well inside the range where the homing
vector of the previous one points home and enough features match to home on it.

With odometry the spacing is bounded: no keyframe closer than ``keyframe_min_distance`` to the
last one (near features -- a tussock beside the camera -- change the view every few centimetres;
the navigator homes on the farther ones) unless the view is about to lose it (fewer than twice
``compare.min_inliers`` inliers), and always one after ``keyframe_max_distance``, or as soon as
the path driven since the last one strays ``keyframe_chord_error`` from the straight line
between them (the repeat homes straight from node to node: a bend between two is a corner it
cuts). A forced view (a route's end) closer than ``keyframe_min_distance`` to an unlabelled
last keyframe moves into that node instead of making another: a goal 3 cm past an intermediate
node made the robot drive through that node late and overshoot (office, camera effects: 0.45 m
past the goal).

Loop closure: each new node is localized by appearance (:class:`topo_nav.nav.localize.Localizer`)
among the nodes it is not already near -- the nodes of other routes and the nodes of its own
route more than ``closure_min_route_distance`` back -- and joined to the best one by a
``loop_closure`` edge when it is confirmed by at least ``closure_min_inliers`` inliers.
Routes that cross or share a corridor so become one graph. A place is joined once, from the
node of the route nearest it (the smallest scale error): a farther node is not joined to it,
and a farther closure made before is taken out of the map.

Every node is written in its own transaction (``TopoMap.add_node``): a teach killed at any moment
leaves a valid map of the nodes written so far.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Annotated

import numpy as np

from topo_nav.checks import (
    COUNT,
    NON_NEGATIVE,
    POSITIVE,
    POSITIVE_COUNT,
    POSITIVE_FRACTION,
    checked,
)
from topo_nav.errors import InputError
from topo_nav.homing.drive import Pose
from topo_nav.homing.features import FeatureParams, Features, extract_features
from topo_nav.nav.keyframe import (
    CONTRAST_KEY,
    EQUALIZE_KEY,
    CompareParams,
    ViewComparison,
    compare_views,
    map_features,
)
from topo_nav.nav.localize import LocalizeParams, Localizer, global_descriptor
from topo_nav.nav.map import TopoMap, keep_strongest


@dataclass(frozen=True)
@checked
class TeachParams:
    """When to write a keyframe and when to close a loop.

    Attributes:
        keyframe_error: new keyframe when the scale-error measure against the last one exceeds
            this (dimensionless; ~0.1 per 0.25 m at 2-4 m from the walls).
        keyframe_inliers: new keyframe when fewer inliers than this remain.
        closure_min_inliers: inliers a loop closure needs.
        closure_min_route_distance: nodes of the same route closer than this along the route
            (odometry) are not loop-closure candidates [m]; without odometry, 1 m per edge.
        closure_cost: cost of a loop-closure edge [m] (the two nodes look alike, so they are
            near; the true distance is unknown).
        closure_max_odometry_gap: a loop closure within one route is refused when the two
            nodes' odometry poses are farther apart than this [m]: the bundled two_rooms world
            has two look-alike rooms, and a route through both was closed between them.
            Across routes, the same bound through a closure already joining the two routes
            (see ``closure_odometry_drift``).
        closure_odometry_drift: across routes, odometry's drift allowed on top of
            ``closure_max_odometry_gap``, as a fraction of the distances the check spans.
        closure_place_gap: within one route, the two nodes' odometry poses may be at most this
            far apart [m], plus ``closure_odometry_drift`` of the route driven between them
            (and never more than ``closure_max_odometry_gap``): a closure is one place.
            random11's U-shaped route closed its two legs 1.36 m apart (2.5 m of route
            between them), and the repeat crossed the U's open side into a wall; random12's
            start and end, 1.0-1.4 m apart. The closures of generalize's maps that join one
            place are at most 0.45 m apart. On any route, a node more than this (by
            odometry) from a node of its route already joined to the same place with a
            smaller scale error is not joined to that place again.
        keyframe_inlier_fraction: ... or fewer than this fraction of the most inliers a view
            had against the last keyframe (the lower of the two thresholds applies, never below
            twice ``compare.min_inliers``).
        keyframe_min_distance: with odometry, no keyframe closer than this to the last one
            unless fewer than twice ``compare.min_inliers`` inliers remain [m].
        keyframe_max_distance: with odometry, a keyframe at the latest this far from the last
            one [m].
        keyframe_chord_error: with odometry, a keyframe (past ``keyframe_min_distance``) as
            soon as the path driven since the last one strays farther than this from the
            straight line between them [m]: the repeat homes straight from node to node, and
            a bend between two keyframes is a corner it cuts (random:22's route bent round a
            box's corner between two nodes 0.98 m apart, 0.13 m off their straight line, and
            every repeat met the box there).
        scene_min_features: a new map's first view with fewer SIFT features than this
            lowers the contrast threshold for the whole map (:func:`scene_contrast`).
        compare: how views are compared.
    """

    keyframe_error: Annotated[float, POSITIVE] = 0.12
    keyframe_inliers: Annotated[int, POSITIVE_COUNT] = 45
    keyframe_inlier_fraction: Annotated[float, POSITIVE_FRACTION] = 0.35
    keyframe_min_distance: Annotated[float, NON_NEGATIVE, "m"] = 0.15
    keyframe_max_distance: Annotated[float, POSITIVE, "m"] = 2.0
    keyframe_chord_error: Annotated[float, POSITIVE, "m"] = 0.1
    scene_min_features: Annotated[int, COUNT] = 100
    compare: CompareParams = field(default_factory=CompareParams)
    closure_min_inliers: Annotated[int, POSITIVE_COUNT] = 40
    closure_min_route_distance: Annotated[float, NON_NEGATIVE, "m"] = 3.0
    closure_cost: Annotated[float, NON_NEGATIVE, "m"] = 0.3
    closure_max_odometry_gap: Annotated[float, POSITIVE, "m"] = 1.5
    closure_odometry_drift: Annotated[float, NON_NEGATIVE] = 0.05
    closure_place_gap: Annotated[float, NON_NEGATIVE, "m"] = 0.5

    def __post_init__(self) -> None:
        if self.keyframe_inliers <= self.compare.min_inliers:
            raise InputError(
                f"expected keyframe_inliers > compare.min_inliers ({self.compare.min_inliers}), "
                f"got {self.keyframe_inliers}"
            )
        if self.keyframe_max_distance <= self.keyframe_min_distance:
            raise InputError(
                f"expected keyframe_max_distance > keyframe_min_distance "
                f"({self.keyframe_min_distance} m), got {self.keyframe_max_distance} m"
            )


def _chord_error(points: list[tuple[float, float]]) -> float:
    """The largest distance [m] of ``points`` from the segment joining the first to the last
    (0 for fewer than three)."""
    if len(points) < 3:
        return 0.0
    p = np.asarray(points)
    a, ab = p[0], p[-1] - p[0]
    t = np.clip((p - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return float(np.hypot(*(p - a - t[:, None] * ab).T).max())


#: How far :func:`scene_contrast` lowers the contrast threshold: halved at most this often.
CONTRAST_STEPS = 3


def scene_contrast(panorama: np.ndarray, features: FeatureParams, min_features: int) -> float:
    """The SIFT contrast threshold for a map whose first view is ``panorama``: ``features``'
    own, halved (at most :data:`CONTRAST_STEPS` times, to 1/8) until the view has
    ``min_features`` features. SIFT's threshold is absolute, and rooms of plain walls give
    24-91 features a panorama at OpenCV's 0.04 (``plain:3``, 1014 x 172), too few to home on;
    at 0.005, 174-231 and 50-73 inliers 0.3 m apart, as many as a textured room at 0.04. The
    bundled and generated textured worlds' route starts give 160-940 at 0.04 and stay there.
    """
    ct = features.contrast_threshold
    for _ in range(CONTRAST_STEPS):
        found = extract_features(panorama, replace(features, contrast_threshold=ct))
        if len(found) >= min_features:
            break
        ct /= 2.0
    return ct


@dataclass(frozen=True)
class TeachEvent:
    """What one observed panorama did to the map.

    Attributes:
        node: id of the node written, or None.
        comparison: the view against the last keyframe (None for a route's first view).
        closures: ids of nodes a loop-closure edge was added to.
        moved: the view went into the last node (``node``), not a new one.
    """

    node: int | None
    comparison: ViewComparison | None
    closures: tuple[int, ...] = ()
    moved: bool = False


class Teacher:
    """Writes keyframes and edges into a :class:`TopoMap` as panoramas come in.

    Args:
        topomap: an open, writable map (new or with earlier routes: ``--append``).
        params: keyframe and loop-closure thresholds.
    """

    def __init__(self, topomap: TopoMap, params: TeachParams | None = None) -> None:
        self.map = topomap
        params = params or TeachParams()
        # the map's keyframes are all made alike: a new map records how, an old one decides
        # (the contrast threshold is chosen on the first view: see scene_contrast)
        self._choose_contrast = len(topomap) == 0
        if len(topomap) == 0:
            topomap.set_meta(EQUALIZE_KEY, params.compare.features.equalize)
        features = map_features(params.compare.features, topomap.meta)
        if features is not params.compare.features:
            params = replace(params, compare=replace(params.compare, features=features))
        self.params = params
        self._features_per_node = topomap.params.max_features
        # every node's global descriptor, kept in memory for loop-closure queries
        ids, desc = topomap.descriptors()
        self._descriptors: dict[int, np.ndarray] = dict(zip(ids.tolist(), desc, strict=True))
        self._features: dict[int, Features] = {}
        self.route: int | None = None
        self._route_nodes: list[tuple[int, float]] = []  # (node, distance along the route [m])
        self._route_odom: dict[int, Pose] = {}  # this route's nodes' odometry poses
        # the loop closures this teach made, (new node, older node): the new one's scale error
        self._closure_errors: dict[tuple[int, int], float] = {}
        self._along = 0.0
        self._last: tuple[int, Features] | None = None
        self._odom_since = 0.0
        self._last_odom: Pose | None = None
        self._since: list[tuple[float, float]] = []  # odometry positions since the last keyframe
        self._best_inliers = 0  # the most inliers a view had against the last keyframe
        self._last_labelled = False

    # ------------------------------------------------------------------ routes

    def start_route(self) -> int:
        """Begin a new route; returns its id (one more than the largest in the map)."""
        routes = [n.route for n in self.map.nodes() if n.route is not None]
        self.route = (max(routes) + 1) if routes else 0
        self._route_nodes = []
        self._route_odom = {}
        self._along = 0.0
        self._last = None
        self._odom_since = 0.0
        self._last_odom = None
        self._since = []
        self._best_inliers = 0
        self._last_labelled = False
        return self.route

    def observe(
        self,
        panorama: np.ndarray,
        odom_pose: Pose | None = None,
        gt_pose: Pose | None = None,
        *,
        force: bool = False,
        label: str | None = None,
    ) -> TeachEvent:
        """Take one panorama of the route; write a keyframe if the view changed enough.

        Args:
            panorama: (H, W) or (H, W, 3) uint8.
            odom_pose: odometry pose (x [m], y [m], theta [rad]), if the robot has odometry.
            gt_pose: ground-truth pose, simulation only; stored for evaluation, never used here.
            force: write a keyframe whatever the change (a route's last view, a labelled place).
            label: name of the node, if one is written.
        """
        if self.route is None:
            self.start_route()
        if self._choose_contrast:
            self._set_contrast(panorama)
        self._accumulate(odom_pose)
        # all of the current view's features against the stored (strongest-only) keyframe: the
        # same comparison the navigator will make when it homes on that keyframe
        full = extract_features(panorama, self.params.compare.features)
        comparison = None
        if self._last is not None:
            comparison = compare_views(full, self._last[1], self.params.compare)
            self._best_inliers = max(self._best_inliers, comparison.inliers)
            if not (force or self._changed(comparison, odom_pose is not None)):
                return TeachEvent(None, comparison)
        feats = keep_strongest(full, self._features_per_node)
        descriptor = global_descriptor(panorama)
        if force and self._moves_into_last(odom_pose, label):
            return self._move_last(feats, panorama, descriptor, odom_pose, gt_pose, label,
                                   comparison)  # fmt: skip
        edge_from = None
        if self._last is not None:
            cost = self._odom_since if self._last_odom is not None else 1.0
            edge_from = (self._last[0], max(cost, 1e-3))
        # the node and its edge to the previous one in one transaction: kill-safe
        node = self.map.add_node(
            feats,
            thumbnail=panorama,
            descriptor=descriptor,
            odom_pose=odom_pose,
            gt_pose=gt_pose,
            label=label,
            route=self.route,
            edge_from=edge_from,
        )
        if edge_from is not None:
            self._along += edge_from[1]
        if odom_pose is not None:
            self._route_odom[node] = odom_pose
        closures = self._close_loops(node, descriptor, full)
        self._descriptors[node] = descriptor
        self._features[node] = feats
        self._route_nodes.append((node, self._along))
        self._last = (node, feats)
        self._last_labelled = label is not None
        self._odom_since = 0.0
        self._since = self._since[-1:]
        self._best_inliers = 0
        return TeachEvent(node, comparison, closures)

    def _moves_into_last(self, odom_pose: Pose | None, label: str | None) -> bool:
        """Whether a forced view goes into the last node: with odometry (the view's and the
        node's), nearer than ``keyframe_min_distance`` to it, the last node unlabelled and not
        the route's first."""
        return (self._last is not None and odom_pose is not None
                and self._last[0] in self._route_odom and len(self._route_nodes) >= 2
                and not self._last_labelled
                and self._odom_since < self.params.keyframe_min_distance)  # fmt: skip

    def _move_last(self, feats, panorama, descriptor, odom_pose, gt_pose, label,
                   comparison) -> TeachEvent:
        """The view into the last node (:meth:`_moves_into_last`): its keyframe, poses and
        label; the edge from the node before grows by the distance driven since."""
        assert self._last is not None
        node = self._last[0]
        (prev, prev_along), (_, at) = self._route_nodes[-2], self._route_nodes[-1]
        along = at + self._odom_since
        self.map.replace_keyframe(node, feats, thumbnail=panorama, descriptor=descriptor,
                                  odom_pose=odom_pose, gt_pose=gt_pose, label=label,
                                  edge_from=(prev, max(along - prev_along, 1e-3)))  # fmt: skip
        self._last_labelled = label is not None
        self._along = along
        self._route_odom[node] = odom_pose  # type: ignore[assignment]
        self._descriptors[node] = descriptor
        self._features[node] = feats
        self._route_nodes[-1] = (node, along)
        self._last = (node, feats)
        self._odom_since = 0.0
        self._since = self._since[-1:]
        self._best_inliers = 0
        return TeachEvent(node, comparison, moved=True)

    def _set_contrast(self, panorama: np.ndarray) -> None:
        """A new map's contrast threshold, from its first view (:func:`scene_contrast`),
        recorded in its meta (:data:`~topo_nav.nav.keyframe.CONTRAST_KEY`)."""
        self._choose_contrast = False
        features = self.params.compare.features
        ct = scene_contrast(panorama, features, self.params.scene_min_features)
        self.map.set_meta(CONTRAST_KEY, ct)
        if ct != features.contrast_threshold:
            compare = replace(self.params.compare,
                              features=replace(features, contrast_threshold=ct))  # fmt: skip
            self.params = replace(self.params, compare=compare)

    def inlier_threshold(self) -> int:
        """Fewer inliers than this against the last keyframe and a new one is written (see the
        module docstring): the absolute ``keyframe_inliers`` or the relative threshold, the
        lower, and at least twice ``compare.min_inliers``."""
        p = self.params
        relative = math.ceil(p.keyframe_inlier_fraction * self._best_inliers)
        return max(min(p.keyframe_inliers, relative), 2 * p.compare.min_inliers)

    def _changed(self, comparison: ViewComparison, odometry: bool) -> bool:
        """Whether the view has changed enough from the last keyframe for a new one."""
        p = self.params
        if odometry:
            if self._odom_since >= p.keyframe_max_distance:
                return True
            if self._odom_since < p.keyframe_min_distance:
                return comparison.inliers < 2 * p.compare.min_inliers
            if _chord_error(self._since) > p.keyframe_chord_error:
                return True
        return comparison.inliers < self.inlier_threshold() or comparison.error > p.keyframe_error

    def _accumulate(self, odom_pose: Pose | None) -> None:
        if odom_pose is not None and self._last_odom is not None:
            self._odom_since += math.hypot(
                odom_pose[0] - self._last_odom[0], odom_pose[1] - self._last_odom[1]
            )
        if odom_pose is not None:
            self._last_odom = odom_pose
            xy = (float(odom_pose[0]), float(odom_pose[1]))
            if not self._since or self._since[-1] != xy:  # standing adds nothing to the chord
                self._since.append(xy)

    def _keyframe(self, node: int) -> Features:
        if node not in self._features:
            self._features[node] = self.map.node(node).features
        return self._features[node]

    def _close_loops(self, node: int, descriptor: np.ndarray, feats: Features) -> tuple[int, ...]:
        near = self._along - self.params.closure_min_route_distance
        recent = {n for n, at in self._route_nodes if at > near} | {node}
        # the previous node is joined already, however far the robot drove to the new one
        recent |= set(self.map.graph().neighbors(node))
        among = [n for n in self._descriptors if n not in recent]
        if not among:
            return ()
        localizer = Localizer(
            among,
            np.stack([self._descriptors[n] for n in among]),
            self._keyframe,
            graph=self.map.graph(),
            # the closure's own count, without the weak rule of repeat localization (12
            # inliers at confidence 0.6): with it, office_two_routes joined views 1.9 and
            # 2.5 m apart, and the robot cycled through them
            params=LocalizeParams(min_inliers=self.params.closure_min_inliers,
                                  weak_inliers=self.params.closure_min_inliers, widen_below=0),
        )
        loc = localizer.localize(features=feats, descriptor=descriptor)
        if not loc.localized or loc.node is None:
            return ()
        # one route, one odometry frame: a look-alike farther than odometry allows is another
        # place (two alike rooms, the two legs of a U in one room), not a loop
        here, there = self._route_odom.get(node), self._route_odom.get(loc.node)
        if here is not None and there is not None and (
            math.dist(here[:2], there[:2]) > self._route_gap(loc.node)
        ):
            return ()
        # another route, another odometry frame; a closure already joining the two routes (a
        # shared start) ties them: two identical corridor junctions 9.3 m apart were joined
        if self._gap_through_closures(node, loc.node) > self.params.closure_max_odometry_gap:
            return ()
        error = compare_views(feats, self._keyframe(loc.node), self.params.compare).error
        if self._joined_nearer(node, loc.node, error):
            return ()
        self.map.add_edge(node, loc.node, self.params.closure_cost, kind="loop_closure")
        self._closure_errors[node, loc.node] = error
        self._drop_farther(node, loc.node, error)
        return (loc.node,)

    def _farther_closures(self, node: int, other: int) -> list[tuple[int, float]]:
        """The closures this teach made onto ``other`` (its keyframe the one matched) from another
        node of this route more than ``closure_place_gap`` from ``node`` by odometry:
        ``(their node, their scale error)``. A closure made *from* ``other`` onto an older
        node is not one: its error is ``other``'s view against that node's keyframe, which
        says nothing of how near ``node`` is to ``other``."""
        here = self._route_odom.get(node)
        if here is None:
            return []
        return [
            (m, e) for (m, onto), e in self._closure_errors.items()
            if onto == other and m in self._route_odom and m != node
            and math.dist(here[:2], self._route_odom[m][:2]) > self.params.closure_place_gap
        ]  # fmt: skip

    def _drop_farther(self, node: int, other: int, error: float) -> None:
        """Remove the closures onto ``other`` that ``node`` has just joined nearer (a smaller
        scale error, from more than ``closure_place_gap`` away): the place is one, and the
        farther closure is a shortcut the repeat would take for it.

        random:5's route turns back on itself; with a keyframe at its bend, node 12 on the
        way back joined node 5 0.60 m off (error 0.128), then node 14 joined node 5 at 0.24 m
        (error 0.091), and both were kept: :meth:`_joined_nearer` refuses only a later node
        that is farther."""
        for m, e in self._farther_closures(node, other):
            if e > error:
                self.map.remove_edge(m, other)
                del self._closure_errors[m, other]

    def _joined_nearer(self, node: int, other: int, error: float) -> bool:
        """Whether ``other`` is already joined by a loop closure to a node of this route that
        lies more than ``closure_place_gap`` from ``node`` by odometry and whose view against
        ``other``'s keyframe had a scale error of at most ``error``: that node is nearer the
        place (the error grows with the distance from a keyframe), and ``node`` is not at it
        (a closure is one place).

        random:21's node 28 was joined to node 5 (error 0.010, 0.24 m off); node 29, 0.99 m
        further on by odometry, to node 5 as well (error 0.092, 1.24 m off, let in by the
        drift allowance of the loop between), and the repeat took that closure for the goal's
        place and cut the corner (lateral RMSE 0.14 m). The inliers do not tell: random:7's
        node 26 matched node 17 with more of them 0.51 m off (error 0.136) than node 27 at
        0.26 m (error 0.052)."""
        return any(e <= error for _, e in self._farther_closures(node, other))

    def _route_gap(self, other: int) -> float:
        """The farthest [m] the new node's odometry may be from ``other``'s (this route) for a
        loop closure between them: ``closure_place_gap`` plus ``closure_odometry_drift`` of
        the route driven between them, at most ``closure_max_odometry_gap``."""
        p = self.params
        apart = self._along - dict(self._route_nodes).get(other, 0.0)
        return min(p.closure_max_odometry_gap,
                   p.closure_place_gap + p.closure_odometry_drift * abs(apart))  # fmt: skip

    def _gap_through_closures(self, node: int, other: int) -> float:
        """How far apart [m] ``node`` (this route) and ``other`` (an earlier route's) must at
        least be, from odometry alone (up to the tying closure's own offset, a few
        decimetres), through the loop closure already joining the two
        routes whose node on this route is the nearest to ``node`` (the least drift): the two
        distances from that closure's ends, each in its own route's frame, differ by at most
        the distance between ``node`` and ``other``; less ``closure_odometry_drift`` of the
        two. 0 without such a closure or without odometry. The first closure between two
        routes is checked by nothing: a wrong one would mislead every later check."""
        here = self._route_odom.get(node)
        info = {n.id: n for n in self.map.nodes()}
        route = info[other].route
        if here is None or route is None or route == self.route:
            return 0.0
        best: tuple[float, float] | None = None  # (distance from node, gap)
        for e in self.map.edges():
            if e.kind != "loop_closure":
                continue
            for mine, theirs in ((e.a, e.b), (e.b, e.a)):
                anchor, far = self._route_odom.get(mine), info[theirs]
                if anchor is None or far.route != route or far.odom_pose is None:
                    continue
                there = info[other].odom_pose
                if there is None:
                    return 0.0
                d_here = math.dist(here[:2], anchor[:2])
                d_there = math.dist(there[:2], far.odom_pose[:2])
                drift = self.params.closure_odometry_drift * (d_here + d_there)
                gap = abs(d_here - d_there) - drift
                if best is None or d_here < best[0]:
                    best = (d_here, gap)
        return 0.0 if best is None else max(best[1], 0.0)

