"""Rerun recordings of a run: what the navigator saw and did, on the run's own timeline.

:class:`RunRecording` writes a ``.rrd`` file (and/or streams to a spawned viewer) with
``rerun-sdk``, imported when a recording is made: ``topo_nav`` imports without it, and a run
without a recording costs nothing (no recording object exists). The entity paths, their
archetypes and when each is logged are listed in ``docs/rerun.md``; in short:

- static: ``map/graph`` (GraphNodes and GraphEdges at the nodes' recorded poses, labels),
  ``map/blocked`` (the blocked edges, also at the end of a goto),
  ``world/map/nodes``, ``world/map/edges``, ``world/map/taught_path``;
- every control cycle, on the timelines ``time`` (robot time [s]) and ``cycle`` (0, 1, ...):
  ``nav/*`` scalars (node, inliers, matches, error, compass, v, omega, phase index; sent as
  columns every :data:`SCALAR_BATCH` cycles) and ``nav/phase`` text; when the cycle looked:
  ``camera/panorama`` (JPEG), its key points and the inlier matches to the followed keyframe,
  ``camera/keyframe`` (the map's thumbnail of it), ``world/robot/compass`` and
  ``world/robot/steering`` arrows, ``world/belief/target``;
- from a simulator (evaluation only, never the navigator's): ``world/robot`` (the true pose as a
  transform, so the arrows are drawn where the robot is), ``world/truth/position`` and at the end
  ``world/truth/path``; blocked edges at the end as ``world/map/blocked``.

The inlier matches are computed again here (match and vote, the same functions and parameters
as :func:`topo_nav.nav.keyframe.compare_views`) only when a recording is on; the cost is
measured by ``benchmarks/bench_rerun.py``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from topo_nav.errors import DependencyNotInstalled
from topo_nav.homing.features import Features, match_features
from topo_nav.homing.outliers import reject_outliers
from topo_nav.nav.keyframe import CompareParams

__all__ = ["PHASES", "RunRecording", "open_recording"]

APP_ID = "topo-nav"
#: ``nav/phase_id`` value of each cycle's phase name (:class:`topo_nav.nav.navigate.Cycle`);
#: a name not listed logs -1.
PHASES = ("localize", "follow", "converge", "dock", "align", "lost", "back_off", "yield",
          "detour", "retrace", "recheck", "carry")
#: Cycles of scalars sent at once (a live viewer sees them up to this many cycles late).
SCALAR_BATCH = 10
_GREY, _BLUE, _RED, _GREEN, _ORANGE = ((150, 150, 150), (60, 120, 255), (230, 40, 40),
                                       (40, 200, 80), (255, 160, 0))


def _rerun():
    try:
        import rerun as rr
    except ImportError:  # pragma: no cover - a dependency of the package
        raise DependencyNotInstalled("recordings need rerun-sdk: pip install rerun-sdk") from None
    return rr


def _jpeg(rr: Any, image: np.ndarray) -> Any:
    """An RGB or grey uint8 image as a JPEG ``EncodedImage`` (quality 80: ~35 KB for a
    1014 x 172 panorama instead of 523 KB raw)."""
    import cv2

    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
    _, jpg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return rr.EncodedImage(contents=jpg.tobytes(), media_type="image/jpeg")


def open_recording(path: str | Path | None, spawn: bool = False, name: str = "run",
                   compare: CompareParams | None = None) -> RunRecording | None:
    """A :class:`RunRecording` to ``path`` and/or a spawned viewer; None when neither is asked
    for (then nothing is logged and nothing costs)."""
    if path is None and not spawn:
        return None
    return RunRecording(path, spawn=spawn, name=name, compare=compare)


class RunRecording:
    """One run's Rerun recording.

    Args:
        path: the ``.rrd`` file to write (written to ``PATH.part`` and renamed on
            :meth:`close`), or None.
        spawn: also stream to a Rerun viewer started now.
        name: the recording's name (the map's, the run's).
        compare: the navigator's comparison parameters (for the inlier matches).
    """

    def __init__(self, path: str | Path | None = None, *, spawn: bool = False,
                 name: str = "run", compare: CompareParams | None = None) -> None:
        rr = _rerun()
        self.rr = rr
        self.path = None if path is None else Path(path)
        self.compare = compare or CompareParams()
        self.rec = rr.RecordingStream(APP_ID)  # a fresh recording id: two runs never merge
        self.rec.set_log_time_enabled(False)  # only the run's own timelines
        self.rec.set_log_tick_enabled(False)
        sinks: list[Any] = []
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._part = self.path.with_name(self.path.name + ".part")
            sinks.append(rr.FileSink(str(self._part)))
        if spawn:
            rr.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        self.rec.set_sinks(*sinks)
        self.rec.send_recording_name(name)
        self.cycles = 0
        self._map: Any = None
        self._poses: dict[int, tuple[float, float, float]] = {}
        self._keyframes: dict[int, Features] = {}
        self._view: tuple[np.ndarray, Features] | None = None
        self._shown_keyframe: int | None = None
        self._phase: str | None = None
        self._buffer: list[tuple[float, int, str, dict[str, float]]] = []

    # ------------------------------------------------------------------ time

    def _at(self, t: float, cycle: int | None = None) -> None:
        self.rec.set_time("time", duration=float(t))
        if cycle is not None:
            self.rec.set_time("cycle", sequence=int(cycle))

    def _scalar(self, t: float, values: dict[str, float], prefix: str) -> None:
        """Buffer one cycle's scalars; sent as columns every :data:`SCALAR_BATCH` cycles (one
        call per entity instead of one per entity and cycle: the largest share of the cost)."""
        self._buffer.append((t, self.cycles - 1, prefix, values))
        if len(self._buffer) >= SCALAR_BATCH:
            self._send_scalars()

    def _send_scalars(self) -> None:
        rr, rows = self.rr, self._buffer
        self._buffer = []
        for prefix in dict.fromkeys(r[2] for r in rows):
            mine = [r for r in rows if r[2] == prefix]
            index = [rr.TimeColumn("time", duration=np.array([r[0] for r in mine])),
                     rr.TimeColumn("cycle", sequence=np.array([r[1] for r in mine]))]
            for name in mine[0][3]:
                values = np.array([float(r[3][name]) for r in mine], np.float64)
                self.rec.send_columns(f"{prefix}/{name}", indexes=index,
                                      columns=rr.Scalars.columns(scalars=values))

    # ------------------------------------------------------------------ the map

    def log_map(self, topomap: Any) -> None:
        """The map, static: graph (nodes, edges, labels), nodes and edges in the world at the
        recorded poses (ground truth when the map has it, else odometry), taught paths. A goto
        reads the keyframes it follows from ``topomap`` later: keep it open."""
        rr, rec = self.rr, self.rec
        self._map = topomap
        nodes = topomap.nodes()
        for n in nodes:
            pose = n.gt_pose or n.odom_pose
            if pose is not None:
                self._poses[n.id] = tuple(pose)
        ids = [n.id for n in nodes if n.id in self._poses]
        labels = [f"{n.id} {n.label}" if n.label else str(n.id) for n in nodes
                  if n.id in self._poses]
        xy = np.array([self._poses[i][:2] for i in ids], np.float64).reshape(-1, 2)
        edges = [e for e in topomap.edges() if e.a in self._poses and e.b in self._poses]
        rec.log("map/graph", rr.GraphNodes([str(i) for i in ids], positions=xy * [1.0, -1.0],
                                           labels=labels), static=True)
        rec.log("map/graph", rr.GraphEdges([(str(e.a), str(e.b)) for e in edges],
                                           graph_type="undirected"), static=True)
        rec.log("world/map/nodes", rr.Points3D(np.c_[xy, np.zeros(len(ids))], labels=labels,
                                               radii=0.05, colors=_BLUE), static=True)
        strips = [[(*self._poses[e.a][:2], 0.0), (*self._poses[e.b][:2], 0.0)] for e in edges]
        colors = [_GREY if e.kind == "route" else _BLUE for e in edges]
        rec.log("world/map/edges", rr.LineStrips3D(strips, colors=colors, radii=0.01),
                static=True)
        self._log_blocked([(e.a, e.b) for e in edges if e.blocked], static=True)
        routes: dict[int, list[int]] = {}
        for n in nodes:
            if n.route is not None and n.id in self._poses:
                routes.setdefault(n.route, []).append(n.id)
        paths = [[(*self._poses[i][:2], 0.0) for i in r] for r in routes.values() if len(r) > 1]
        rec.log("world/map/taught_path", rr.LineStrips3D(paths, colors=_GREEN, radii=0.015,
                labels=[f"route {r}" for r, v in routes.items() if len(v) > 1]), static=True)

    def _log_blocked(self, pairs: list[tuple[int, int]], static: bool = False) -> None:
        rr, rec = self.rr, self.rec
        pairs = [(a, b) for a, b in pairs if a in self._poses and b in self._poses]
        strips = [[(*self._poses[a][:2], 0.01), (*self._poses[b][:2], 0.01)] for a, b in pairs]
        rec.log("world/map/blocked", rr.LineStrips3D(strips, colors=_RED, radii=0.02),
                static=static)
        ends = sorted({n for e in pairs for n in e})  # the blocked edges as a graph of their own
        rec.log("map/blocked", rr.GraphNodes(
            [str(n) for n in ends], positions=[(self._poses[n][0], -self._poses[n][1])
                                               for n in ends], colors=_RED), static=static)
        rec.log("map/blocked", rr.GraphEdges([(str(a), str(b)) for a, b in pairs],
                                             graph_type="undirected"), static=static)

    def _keyframe(self, node: int) -> Features | None:
        if self._map is None:
            return None
        if node not in self._keyframes:
            self._keyframes[node] = self._map.node(node).features
        return self._keyframes[node]

    # ------------------------------------------------------------------ goto

    def view(self, panorama: np.ndarray, features: Features) -> None:
        """The panorama the navigator just looked at and its features (``Navigator(on_view=)``);
        logged with the cycle that follows."""
        self._view = (panorama, features)

    def cycle(self, c: Any, truth: tuple[float, float, float] | None = None) -> None:
        """One control cycle (a :class:`topo_nav.nav.navigate.Cycle`), and the true pose after
        it when a simulator knows it (:meth:`truth`)."""
        rr, rec = self.rr, self.rec
        self._at(c.t, self.cycles)
        self.cycles += 1
        if truth is not None:
            self.truth(truth)
        node = -1 if c.target is None else c.target
        self._scalar(c.t, {"node": node, "inliers": c.inliers, "matches": c.matches,
                           "error": c.error, "compass": c.rotation, "v": c.v, "omega": c.omega,
                           "phase_id": PHASES.index(c.phase) if c.phase in PHASES else -1},
                     "nav")
        if c.phase != self._phase:
            rec.log("nav/phase", rr.TextLog(f"{c.phase} (node {c.target})"))
            self._phase = c.phase
        if self._view is None:
            return
        pano, feats = self._view
        self._view = None  # a cycle that did not look logs no panorama
        self._log_panorama(pano, feats)
        view = getattr(c, "view", None)
        if c.target is None:
            return
        self._log_matches(feats, c.target)
        if c.target in self._poses:
            x, y, _ = self._poses[c.target]
            rec.log("world/belief/target", rr.Points3D([(x, y, 0.0)], radii=0.08,
                                                       colors=_ORANGE))
        if view is not None and view.usable:
            rot = float(view.rotation)
            d = np.asarray(view.direction, np.float64)
            rec.log("world/robot/compass", rr.Arrows3D(
                vectors=[(0.5 * math.cos(-rot), 0.5 * math.sin(-rot), 0.0)], colors=_BLUE,
                labels=["taught heading"]))
            rec.log("world/robot/steering", rr.Arrows3D(
                vectors=[(0.5 * d[0], 0.5 * d[1], 0.0)], colors=_ORANGE, labels=["steering"]))

    def _log_panorama(self, pano: np.ndarray, feats: Features) -> None:
        rr, rec = self.rr, self.rec
        rec.log("camera/panorama", _jpeg(rr, pano))
        rec.log("camera/panorama/keypoints", rr.Points2D(
            np.c_[feats.columns, feats.rows], radii=1.5, colors=_GREEN))

    def _log_matches(self, feats: Features, target: int) -> None:
        rr, rec = self.rr, self.rec
        key = self._keyframe(target)
        if key is None:
            return
        if target != self._shown_keyframe:
            thumb = self._map.thumbnail(target)
            sx, sy = thumb.shape[1] / key.width, thumb.shape[0] / key.height
            rec.log("camera/keyframe", rr.Image(thumb))
            rec.log("camera/keyframe/keypoints", rr.Points2D(
                np.c_[key.columns * sx, key.rows * sy], radii=1.0, colors=_BLUE))
            self._shown_keyframe = target
        i, j = match_features(feats, key, self.compare.features)
        if len(i) == 0:
            rec.log("camera/panorama/inliers", rr.LineStrips2D([]))
            return
        inl = reject_outliers(feats.bearings[i], key.bearings[j],
                              self.compare.outlier_threshold).inliers
        i, j = i[inl], j[inl]
        # key points of the keyframe in this panorama's pixels (the same W x H when taught here)
        sx, sy = feats.width / key.width, feats.height / key.height
        a = np.c_[feats.columns[i], feats.rows[i]]
        b = np.c_[key.columns[j] * sx, key.rows[j] * sy]
        rec.log("camera/panorama/inliers", rr.LineStrips2D(np.stack([a, b], axis=1),
                                                           colors=_ORANGE, radii=0.5))

    # ------------------------------------------------------------------ the simulator's side

    def truth(self, pose: tuple[float, float, float]) -> None:
        """The true pose after the last cycle (evaluation only: from a simulator)."""
        rr, rec = self.rr, self.rec
        x, y, th = (float(v) for v in pose)
        rec.log("world/robot", rr.Transform3D(
            translation=(x, y, 0.0), rotation_axis_angle=rr.RotationAxisAngle((0, 0, 1), th)))
        rec.log("world/truth/position", rr.Points3D([(x, y, 0.0)], radii=0.04, colors=_RED))

    def finish(self, trail: Any = (), blocked: Any = ()) -> None:
        """The end of the run: the whole true path and the edges blocked during it."""
        rr = self.rr
        if len(trail):
            xy = np.asarray(trail, np.float64)[:, :2]
            self.rec.log("world/truth/path", rr.LineStrips3D(
                [np.c_[xy, np.zeros(len(xy))]], colors=_RED, radii=0.01))
        if blocked:
            self._log_blocked([tuple(e) for e in blocked])

    # ------------------------------------------------------------------ teach

    def teach_frame(self, t: float, panorama: np.ndarray, event: Any,
                    odom: Any = None, truth: Any = None) -> None:
        """One teach frame: the panorama, the comparison with the last keyframe, the poses."""
        rr, rec = self.rr, self.rec
        self._at(t, self.cycles)
        self.cycles += 1
        rec.log("camera/panorama", _jpeg(rr, panorama))
        cmp = event.comparison
        self._scalar(t, {"inliers": cmp.inliers if cmp else math.nan,
                         "error": cmp.error if cmp else math.nan}, "teach")
        if getattr(event, "moved", False):  # a route's end went into the last node
            rec.log("teach/moved", rr.TextLog(f"the end moved into node {event.node}"))
        elif event.node is not None:
            rec.log("teach/node", rr.TextLog(f"node {event.node}"))
        for name, pose, color in (("odometry", odom, _BLUE), ("truth", truth, _RED)):
            if pose is not None:
                rec.log(f"world/{name}/position", rr.Points3D(
                    [(float(pose[0]), float(pose[1]), 0.0)], radii=0.04, colors=color))

    def close(self, keep: bool = True) -> None:
        """Flush, close the sinks and move the file into place (``keep=False``: a run that
        failed with an error leaves no file and an existing one untouched)."""
        self._send_scalars()
        self.rec.flush()
        self.rec.disconnect()
        if self.path is not None:
            if keep:
                self._part.replace(self.path)
            else:
                self._part.unlink(missing_ok=True)
