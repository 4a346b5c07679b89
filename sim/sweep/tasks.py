"""What a sweep worker runs: teach one case's map, run one repeat on it.

Both are functions of values returning values (no shared file system: the map travels as the
bytes of its SQLite file, the run as a JSON-serialisable record); each works in its own
temporary directory. Inside a Dask worker they announce their start on the
``topo-nav-sweep`` event topic (the client's watchdog times runs from it); elsewhere they run
as plain functions (``worker`` is then ``"local"``).
"""

from __future__ import annotations

import math
import sqlite3
import tempfile
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.sweep import metrics
from sim.sweep.cases import Case, Run

EVENT_TOPIC = "topo-nav-sweep"

#: A test-only hook: ``hook(phase, case_id, run_name)`` runs in the task before its work
#: (``phase`` "teach" or "run"; run_name None for a teach).
Hook = Callable[[str, str, "str | None"], None]


@dataclass(frozen=True)
class TaughtMap:
    """A case's taught map, as it travels from the teach task to the runs and the client.

    Attributes:
        case_id: the case.
        map_bytes: the SQLite map file (WAL checkpointed into it).
        routes: per taught route, the true (x, y) [m] of its nodes in order, ((x, y), ...).
        nodes: node count; closures: loop-closure edges added.
        length: taught length [m] (ground truth), all routes.
        teach_wall_time: wall time of the teach task [s].
        worker: address of the worker that taught it (``"local"`` outside Dask).
    """

    case_id: str
    map_bytes: bytes
    routes: tuple[tuple[tuple[float, float], ...], ...]
    nodes: int
    closures: int
    length: float
    teach_wall_time: float
    worker: str

    def sidecar(self) -> dict:
        """Everything but the bytes, JSON-serialisable (``DIR/maps/<key>.json``)."""
        return {"case_id": self.case_id, "routes": [list(map(list, r)) for r in self.routes],
                "nodes": self.nodes, "closures": self.closures, "length": self.length,
                "teach_wall_time": self.teach_wall_time, "worker": self.worker}  # fmt: skip

    @classmethod
    def from_sidecar(cls, data: dict, map_bytes: bytes) -> TaughtMap:
        return cls(data["case_id"], map_bytes,
                   tuple(tuple((float(x), float(y)) for x, y in r) for r in data["routes"]),
                   int(data["nodes"]), int(data["closures"]), float(data["length"]),
                   float(data["teach_wall_time"]), str(data["worker"]))  # fmt: skip


def worker_address() -> str:
    """The Dask worker running this task, or ``"local"``."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "local"


def announce(phase: str) -> None:
    """Tell the client (event topic :data:`EVENT_TOPIC`) that this task (its Dask key) starts
    here."""
    try:
        from distributed import get_worker

        w = get_worker()
    except (ImportError, ValueError):
        return
    msg = {"key": w.get_current_task(), "phase": phase, "worker": w.address, "t": time.time()}
    w.log_event(EVENT_TOPIC, msg)
    # the worker's batched stream sends every 2 ms: a task that kills its worker at once still
    # gets its start out, which tells the engine it ran there (a lost retry, not a free one)
    time.sleep(0.05)


def teach_case(case: Case, key: str = "", hook: Hook | None = None) -> TaughtMap:
    """Teach ``case``'s routes into one map (route i labelled ``S{i}``/``E{i}``, seed
    ``teach_seed + i``, routes after the first appended) and return it as bytes.

    Raises:
        whatever teaching raises (the engine turns it into error records of every run).
    """
    from sim.runs import teach_route

    announce("teach")
    wall0 = time.perf_counter()
    if hook is not None:
        hook("teach", case.id, None)
    with tempfile.TemporaryDirectory(prefix="topo-nav-teach-") as tmp:
        path = Path(tmp) / "map.db"
        taught = [
            teach_route(case.world, route, path, append=i > 0, label_start=f"S{i}",
                        label_end=f"E{i}", seed=case.teach_seed + i)
            for i, route in enumerate(case.routes)
        ]  # fmt: skip
        data = map_file_bytes(path)
        routes = _route_positions(path)
    return TaughtMap(case.id, data, routes, sum(len(t.nodes) for t in taught),
                     sum(len(t.closures) for t in taught), sum(t.length for t in taught),
                     time.perf_counter() - wall0, worker_address())  # fmt: skip


def map_file_bytes(path: Path) -> bytes:
    """The bytes of a closed SQLite map with its WAL checkpointed into the main file."""
    con = sqlite3.connect(path)
    try:
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    finally:
        con.close()
    return path.read_bytes()


def _route_positions(path: Path) -> tuple[tuple[tuple[float, float], ...], ...]:
    from topo_nav.nav.map import TopoMap

    with TopoMap.open(path, readonly=True) as m:
        by_route: dict[int, list[tuple[float, float]]] = {}
        for n in m.nodes():
            if n.gt_pose is not None and n.route is not None:
                by_route.setdefault(n.route, []).append((round(n.gt_pose[0], 4),
                                                         round(n.gt_pose[1], 4)))  # fmt: skip
    return tuple(tuple(by_route[r]) for r in sorted(by_route))


def resolve_target(topomap, case: Case, run: Run) -> int | str:
    """The goal of ``run`` on the taught map: ``mid:I`` is route I's middle node; a label or
    node id as it is; None the last route's end."""
    if run.target is None:
        return f"E{len(case.routes) - 1}"
    if run.target.startswith("mid:"):
        i = int(run.target[4:])
        routes = sorted({n.route for n in topomap.nodes() if n.route is not None})
        ids = [n.id for n in topomap.nodes() if n.route == routes[i]]
        return ids[len(ids) // 2]
    return int(run.target) if run.target.isdigit() else run.target


def taught_path(topomap, start_xy: tuple[float, float], goal: int) -> np.ndarray:
    """(K, 2) true positions [m] of the taught nodes along the map's shortest path (edge costs)
    from the node nearest ``start_xy`` (by recorded position) to ``goal``."""
    from topo_nav.nav.plan import plan_path

    nodes = {n.id: n.gt_pose for n in topomap.nodes() if n.gt_pose is not None}
    ids = list(nodes)
    xy = np.array([nodes[i][:2] for i in ids])
    start = ids[int(np.argmin(np.hypot(*(xy - np.asarray(start_xy)).T)))]
    path = plan_path(topomap.graph(), start, goal)
    return np.array([nodes[i][:2] for i in path])


def run_repeat(case: Case, run: Run, taught: TaughtMap, key: str = "", version: str = "",
               hook: Hook | None = None, rerun_dir: str | None = None) -> dict:  # fmt: skip
    """Run one repeat on the taught map and judge it on ground truth; never raises.

    Returns:
        the run's record (keys in ``docs/sweep-cases.md``): status ``"done"`` with the figures,
        or ``"error"`` with the reason and traceback. The client adds ``overhead``,
        ``transfer_time``, ``compute_time`` (from Dask's own timings) and ``attempts``.
        With ``rerun_dir`` the run is recorded to ``rerun_dir/<case>/<run>.rrd`` (Rerun).
    """
    announce("run")
    wall0 = time.perf_counter()
    rec = base_record(case, run, key, version)
    rec.update(worker=worker_address(), teach_wall_time=taught.teach_wall_time)
    try:
        if hook is not None:
            hook("run", case.id, run.name)
        rec.update(_repeat(case, run, taught, rerun_dir))
        rec["status"] = "done"
    except Exception as exc:
        rec.update(status="error", success=False, reason=one_line(exc),
                   traceback=traceback.format_exc())  # fmt: skip
    rec["wall_time"] = time.perf_counter() - wall0
    return rec


def one_line(exc: BaseException) -> str:
    """``Type: message``, first line only."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def base_record(case: Case, run: Run, key: str, version: str) -> dict:
    """A run's record before it runs: an error with no figures (see :func:`run_repeat`)."""
    expect = case.run_expect(run)
    return {
        "id": f"{case.id}/{run.name}", "case": case.id, "run": run.name, "world": case.world,
        "family": case.family, "condition": run.condition,
        "target": run.target if run.target is not None else f"E{len(case.routes) - 1}",
        "seed": run.seed, "people": run.people, "expected_fail": expect is not None,
        "expect_reason": expect, "status": "error", "success": False, "reason": "",
        "position_error": None, "heading_error_deg": None, "spl": None, "lateral_rmse": None,
        "follow_lateral_rmse": None, "ndtw": None, "replans": None, "nodes_visited": None,
        "sim_time": None, "path_length": None, "shortest": None, "worker": None, "wall_time": 0.0,
        "teach_wall_time": None, "overhead": None, "compute_time": None,
        "transfer_time": None, "path_note": None, "key": key, "code_version": version,
        "traceback": None, "attempts": 1, "taught_path": [], "driven_path": [],
        "lighting": run.lighting, "kidnap": list(run.kidnap), "obstacles": list(run.obstacles),
        "camera": run.camera, "reached": None, "false_success": None, "bumps": None,
        "kidnaps": [], "blocked": None,
    }  # fmt: skip


def goal_and_start(path: Path, case: Case, run: Run) -> tuple[int, tuple | None]:
    """The run's goal node on the map at ``path`` and its start pose (None: the pose of the
    map's first node, ``goto``'s default), as the sweep repeats it."""
    from sim.runs import offset_start
    from topo_nav.nav.map import TopoMap

    with TopoMap.open(path, readonly=True) as m:
        goal = m.resolve(resolve_target(m, case, run))
    if run.start.kind == "pose":
        return goal, tuple(run.start.values)
    if run.start.kind == "offset":
        return goal, offset_start(path, case.world, *run.start.values)
    return goal, None


def _repeat(case: Case, run: Run, taught: TaughtMap, rerun_dir: str | None = None) -> dict:
    from sim.recorded import goto  # sim.runs.goto, recorded with a rerun_dir
    from sim.runs import GotoOptions
    from topo_nav.nav.map import TopoMap

    with tempfile.TemporaryDirectory(prefix="topo-nav-run-") as tmp:
        path = Path(tmp) / "map.db"
        path.write_bytes(taught.map_bytes)
        goal, start = goal_and_start(path, case, run)
        with TopoMap.open(path, readonly=True) as m:
            first = m.nodes()[0].gt_pose
        rrd = None if rerun_dir is None else Path(rerun_dir) / case.id / f"{run.name}.rrd"
        res = goto(path, goal, case.world,
                   GotoOptions(start=start, people=run.people, seed=run.seed,
                               conditions=run.conditions()), rerun=rrd)
        driven = np.array([p[:2] for p in res.trail])
        with TopoMap.open(path, readonly=True) as m:
            set_down = tuple(tuple(k["to"][:2]) for k in res.kidnaps)
            paths = path_metrics(m, (start or first)[:2], goal, driven, set_down, res.phases)
    return {
        "goal_node": goal, "success": bool(res.success), "reason": res.reason,
        "position_error": res.position_error,
        "heading_error_deg": math.degrees(res.heading_error), "spl": res.spl,
        "replans": res.replans,
        "nodes_visited": len(res.nodes_visited), "sim_time": res.sim_time,
        "path_length": res.path_length, "shortest": res.shortest, **paths,
        "reached": bool(res.reached), "false_success": bool(res.false_success),
        "bumps": res.bumps, "kidnaps": list(res.kidnaps), "blocked": [list(e) for e in res.blocked],
    }  # fmt: skip


def path_metrics(topomap, start_xy: tuple[float, float], goal: int, driven: np.ndarray,
                 set_down: tuple[tuple[float, float], ...] = (),
                 labels: Sequence[str] | None = None) -> dict:  # fmt: skip
    """``lateral_rmse``, ``follow_lateral_rmse``, ``ndtw``, ``taught_path``, ``driven_path``
    and ``path_note`` of a finished run.

    A kidnapped run's lateral RMSE is over its legs
    (:func:`~sim.sweep.metrics.legs_lateral_rmse`): the driven path cut at each carrying, each
    leg against the taught path from where it starts (the run's start, then each place the
    robot was ``set_down``); ``taught_path`` and ``ndtw`` stay those of the run's start.
    ``follow_lateral_rmse`` is the same over the stretches the robot follows, the obstacle
    phases left out (:func:`~sim.sweep.metrics.following_pieces`); None without ``labels``.

    The taught path is computed apart from the run: when the map has no path from the node
    nearest the start to the goal (a disconnected map, e.g. a loop closure that failed; the
    navigator then stops with its own "no path" reason), the path figures are None,
    ``taught_path`` is empty and ``path_note`` says why; the run's own result stands.

    Args:
        topomap: the taught map, open.
        start_xy: the run's true start position [m].
        goal: the goal node id.
        driven: (N, 2) the robot's true positions [m], the start and one per cycle.
        set_down: (x, y) [m] where each kidnapping set the robot down, in time order.
        labels: the N - 1 cycles' labels (``Cycle.phase``), in order.
    """
    from topo_nav.errors import TopoNavError

    out = {"lateral_rmse": None, "follow_lateral_rmse": None, "ndtw": None,
           "taught_path": [], "driven_path": metrics.thin(driven), "path_note": None}  # fmt: skip
    try:
        reference = taught_path(topomap, start_xy, goal)
    except TopoNavError as exc:
        out["path_note"] = f"no taught path to compare with: {one_line(exc)}"
        return out
    out["taught_path"] = metrics.thin(reference)
    if len(driven) == 0:
        out["path_note"] = "no driven path"
        return out
    cuts = metrics.carrying_cuts(driven, len(set_down))
    refs = [reference]
    for xy in set_down[: len(cuts)]:
        try:
            refs.append(taught_path(topomap, xy, goal))
        except TopoNavError:  # no taught path from there: against the start's
            refs.append(reference)
    legs = list(zip([0, *cuts], [*cuts, len(driven)], refs, strict=True))
    out.update(lateral_rmse=metrics.legs_lateral_rmse([(driven[a:b], r) for a, b, r in legs]),
               ndtw=metrics.ndtw(reference, driven))  # fmt: skip
    if labels is not None:
        pieces = metrics.following_pieces(driven, labels)
        follow = [(driven[max(a, i) : min(b, j)], r) for a, b, r in legs for i, j in pieces
                  if max(a, i) < min(b, j)]  # fmt: skip
        out["follow_lateral_rmse"] = metrics.legs_lateral_rmse(follow) if follow else None
    return out
