"""The sweep engine, Dask's client side: the task graph, the cluster, faults, results, resume.

:func:`run_sweep` submits one task per case's teach (:func:`sim.sweep.tasks.teach_case`) and
one per repeat run (:func:`sim.sweep.tasks.run_repeat`) depending on its teach's future, so a
map is taught once and its runs start as soon as it exists (a task graph, not a flat pool).
Results are handled as they complete (``distributed.as_completed``) and written into ``DIR``
at once, atomically (temp file + rename): each record to ``DIR/runs/<run key>.json``, each map
to ``DIR/maps/<case key>.db`` (with ``<case key>.json``: the taught paths and teach time).

The cluster: by default a ``LocalCluster`` of single-threaded worker processes, one per core,
OpenCV and BLAS on one thread each (:class:`SingleThreaded`, checked on every worker), every
port (scheduler, workers, the scheduler's HTTP server) on 127.0.0.1 and chosen free; with
``scheduler`` (or Dask's ``DASK_SCHEDULER_ADDRESS`` / ``scheduler-address`` configuration) a
running cluster. No shared file system is assumed: maps
and records travel as task results.

Faults, each one a record with status ``"error"``, the reason and the traceback:

- a run that raises (caught in the task);
- a teach that raises: every run of its case, with the teach's reason;
- a task past its time limit (timed by a watchdog thread from the start event the task logs on
  :data:`~sim.sweep.tasks.EVENT_TOPIC`): "timed out after N s"; the future is cancelled and its
  worker restarted (``Client.restart_workers``: Dask cannot stop a running task's thread);
- a lost worker: the task is submitted again once (``attempts`` 2; on the local cluster Dask's
  own ``allowed-failures`` is 0 so Dask does not retry behind it; a remote scheduler's own
  setting applies first); lost a second time: "worker lost twice: <Dask's KilledWorker>".

Resume: records in ``DIR/runs`` whose key matches a run of this sweep are loaded and skipped
(``rerun_failed``: only those that succeeded), and a map already in ``DIR/maps`` is not taught
again.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin

from sim.sweep.cases import Case, Run, case_key, code_version, run_key
from sim.sweep.tasks import (
    EVENT_TOPIC,
    Hook,
    TaughtMap,
    base_record,
    one_line,
    run_repeat,
    teach_case,
)
from topo_nav.errors import InputError

#: Environment of every worker: one thread for OpenMP, OpenBLAS and MKL.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def default_time_limit() -> float:
    """3 x the navigator's ``max_time`` (robot seconds) as wall seconds: 2700 s by default."""
    from topo_nav.nav.params import NavParams

    return 3.0 * NavParams().max_time


@dataclass(frozen=True)
class SweepProgress:
    """Counts after each record (and once at the start, with the skipped ones).

    Attributes:
        done: records so far, skipped included; total: runs of the sweep.
        passed: successes; failed: done without success; errors: status "error";
        skipped: loaded from DIR; last: id of the latest record, or None.
    """

    done: int
    total: int
    passed: int
    failed: int
    errors: int
    skipped: int
    last: str | None = None


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did.

    Attributes:
        records: one per run, in the order of the cases and their runs.
        workers: the worker addresses seen in records run now, sorted.
        wall_time: the sweep's wall time [s].
        ran: runs run now (errors included); skipped: records loaded from DIR.
        taught: maps taught now.
        code_version: the code version of the keys.
        scheduler: the scheduler's address, or None when nothing was run.
    """

    records: tuple[dict, ...]
    workers: tuple[str, ...]
    wall_time: float
    ran: int
    skipped: int
    taught: int
    code_version: str
    scheduler: str | None


class SingleThreaded(WorkerPlugin):
    """A Dask ``WorkerPlugin``: OpenCV and the BLAS on one thread in every worker (set again
    on each restarted worker)."""

    name = "topo-nav-single-threaded"
    idempotent = True

    def setup(self, worker: Any) -> None:
        os.environ.update(THREAD_ENV)
        import cv2

        cv2.setNumThreads(1)


def _worker_threads() -> dict:
    import cv2

    return {"cv2": cv2.getNumThreads(), **{k: os.environ.get(k) for k in THREAD_ENV}}


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temp file and a rename."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def _json_default(v: Any) -> Any:
    if hasattr(v, "item"):
        return v.item()
    if isinstance(v, tuple | set):
        return list(v)
    raise TypeError(f"not JSON-serialisable: {type(v).__name__}")


def write_json(path: Path, obj: Any) -> None:
    atomic_write(path, json.dumps(obj, default=_json_default, indent=1).encode())


def load_records(runs_dir: Path) -> dict[str, dict]:
    """Records in ``DIR/runs`` by key (unreadable files are left out: they run again)."""
    out: dict[str, dict] = {}
    for p in sorted(runs_dir.glob("*.json")):
        try:
            rec = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(rec, dict) and isinstance(rec.get("key"), str):
            out[rec["key"]] = rec
    return out


def scheduler_address(scheduler: str | None) -> str | None:
    """``scheduler``, else Dask's ``scheduler-address`` configuration (set by
    ``DASK_SCHEDULER_ADDRESS``), else None (a local cluster)."""
    if scheduler:
        return scheduler
    import dask

    return dask.config.get("scheduler-address", None) or None


@dataclass
class _Task:
    kind: str  # "teach" or "run"
    case: Case
    run: Run | None
    attempt: int
    future: Any
    limit: float


class _Sweep:
    """The client's state during one sweep (one instance per :func:`run_sweep`)."""

    def __init__(self, client, cases, out, version, todo, records, total, skipped,
                 time_limit, progress, hook):  # fmt: skip
        from distributed import as_completed

        self.client, self.cases, self.out, self.version = client, cases, out, version
        self.todo: dict[str, list[Run]] = todo  # case id -> runs to do
        self.records: dict[str, dict] = records  # run key -> record
        self.total, self.skipped = total, skipped
        self.time_limit, self.progress, self.hook = time_limit, progress, hook
        self.tasks: dict[str, _Task] = {}  # dask key -> task (current ones only)
        self.teach: dict[str, str] = {}  # case id -> dask key of its current teach
        self.starts: dict[str, tuple[str, float]] = {}  # dask key -> (worker, monotonic)
        self.timed_out: dict[str, tuple[float, str]] = {}  # dask key -> (limit, worker)
        self.lock = threading.Lock()
        self.ac = as_completed(loop=client.loop)
        self.taught = 0
        self.ran = 0
        self.workers: set[str] = set()
        self.teach_futures: dict[str, Any] = {}  # case id -> its current teach (or map) future
        self.stop = threading.Event()
        self.serial = itertools.count()  # Dask keys are unique per submission

    # ----------------------------------------------------------------- submit

    def _limit(self, case: Case, run: Run | None) -> float:
        """A run's limit: its own, its case's, the sweep's; a teach's: the default."""
        if run is None:
            return default_time_limit()
        return run.time_limit or case.time_limit or self.time_limit

    def submit_case(self, case: Case, attempt: int = 1) -> None:
        ckey = case_key(case, self.version)
        db, side = self.out / "maps" / f"{ckey}.db", self.out / "maps" / f"{ckey}.json"
        if attempt == 1 and db.exists() and side.exists():
            try:
                taught = TaughtMap.from_sidecar(json.loads(side.read_text()), db.read_bytes())
            except (OSError, ValueError, KeyError, TypeError):
                taught = None
            if taught is not None:
                key = f"map-{case.id}-{ckey}-{next(self.serial)}"
                fut = self.client.submit(_loaded, taught, key=key, pure=False)
                self._track(fut, _Task("map", case, None, attempt, fut, self._limit(case, None)))
                self.teach[case.id] = fut.key
                self.teach_futures[case.id] = fut
                self._submit_runs(case, fut)
                return
        fut = self.client.submit(teach_case, case, ckey, self.hook,
                                 key=f"teach-{case.id}-{ckey}-{next(self.serial)}",
                                 pure=False)  # fmt: skip
        self._track(fut, _Task("teach", case, None, attempt, fut, self._limit(case, None)))
        self.teach[case.id] = fut.key
        self.teach_futures[case.id] = fut
        self._submit_runs(case, fut)

    def _submit_runs(self, case: Case, teach_future) -> None:
        for run in self.todo[case.id]:
            self.submit_run(case, run, teach_future, 1)

    def submit_run(self, case: Case, run: Run, teach_future, attempt: int) -> None:
        rkey = run_key(case, run, self.version)
        key = f"run-{case.id}-{run.name}-{rkey}-{next(self.serial)}"
        fut = self.client.submit(run_repeat, case, run, teach_future, rkey, self.version,
                                 self.hook, key=key, pure=False, priority=1)  # fmt: skip
        self._track(fut, _Task("run", case, run, attempt, fut, self._limit(case, run)))

    def _track(self, fut, task: _Task) -> None:
        with self.lock:
            self.tasks[fut.key] = task
        self.ac.add(fut)

    # ----------------------------------------------------------------- events

    def on_event(self, event) -> None:
        _, msg = event
        if isinstance(msg, dict) and "key" in msg:
            with self.lock:
                self.starts[msg["key"]] = (str(msg.get("worker")), time.monotonic())

    def watchdog(self) -> None:
        while not self.stop.wait(0.5):
            now = time.monotonic()
            with self.lock:
                late = [(k, w, self.tasks[k]) for k, (w, t0) in self.starts.items()
                        if k in self.tasks and k not in self.timed_out
                        and now - t0 > self.tasks[k].limit
                        and not self.tasks[k].future.done()]  # fmt: skip
                for k, w, task in late:
                    self.timed_out[k] = (task.limit, w)
            for _, w, task in late:
                with contextlib.suppress(Exception):
                    self.client.cancel(task.future)
                with contextlib.suppress(Exception):  # a worker without a nanny stays stuck
                    self.client.restart_workers([w], timeout=120, raise_for_error=False)

    # ----------------------------------------------------------------- results

    def record(self, case: Case, run: Run, rec: dict) -> None:
        self.records[rec["key"]] = rec
        if rec.get("worker"):
            self.workers.add(rec["worker"])
        write_json(self.out / "runs" / f"{rec['key']}.json", rec)
        self.ran += 1
        if self.progress is not None:
            self.progress(self.counts(rec["id"]))

    def counts(self, last: str | None) -> SweepProgress:
        recs = list(self.records.values())
        ok = sum(r.get("status") == "done" and bool(r.get("success")) for r in recs)
        err = sum(r.get("status") != "done" for r in recs)
        return SweepProgress(len(recs), self.total, ok, len(recs) - ok - err, err,
                             self.skipped, last)  # fmt: skip

    def error_record(self, case: Case, run: Run, reason: str, tb: str | None, attempt: int,
                     worker: str | None = None) -> None:  # fmt: skip
        rec = base_record(case, run, run_key(case, run, self.version), self.version)
        rec.update(reason=reason, traceback=tb, attempts=attempt, worker=worker)
        self.record(case, run, rec)

    def handle(self, fut) -> None:
        with self.lock:
            task = self.tasks.pop(fut.key, None)
            late = self.timed_out.get(fut.key)
        if task is None:  # superseded (a resubmitted case's old runs)
            return
        if task.kind in ("teach", "map"):
            self.handle_teach(fut, task, late)
        else:
            self.handle_run(fut, task, late)

    def handle_teach(self, fut, task: _Task, late) -> None:
        case = task.case
        if fut.status == "finished":
            taught: TaughtMap = fut.result()
            if task.kind == "teach":
                ckey = case_key(case, self.version)
                atomic_write(self.out / "maps" / f"{ckey}.db", taught.map_bytes)
                write_json(self.out / "maps" / f"{ckey}.json", taught.sidecar())
                self.taught += 1
            return
        reason, tb = self._failure(fut, late)
        if _lost_worker(fut) and late is None and task.attempt == 1:
            self._drop_runs(case)
            self.submit_case(case, attempt=2)
            return
        if _lost_worker(fut) and late is None:
            reason = f"worker lost twice: {reason}"
        self._drop_runs(case)
        for run in self.todo[case.id]:
            self.error_record(case, run, f"teach failed: {reason}", tb, task.attempt,
                              late[1] if late else None)  # fmt: skip

    def _drop_runs(self, case: Case) -> None:
        """Forget (and cancel) the current run tasks of ``case``."""
        with self.lock:
            keys = [k for k, t in self.tasks.items() if t.kind == "run" and t.case.id == case.id]
            futs = [self.tasks.pop(k).future for k in keys]
        if futs:
            with contextlib.suppress(Exception):
                self.client.cancel(futs)

    def handle_run(self, fut, task: _Task, late) -> None:
        case, run = task.case, task.run
        assert run is not None
        if fut.status == "finished" and late is None:
            rec = fut.result()
            t_start = rec.pop("t_start", None)
            if t_start is not None:
                rec["overhead"] = max(0.0, time.time() - t_start - rec["wall_time"])
            rec["attempts"] = task.attempt
            self.record(case, run, rec)
            return
        teach = self.tasks.get(self.teach.get(case.id, ""))
        if late is None and teach is not None and teach.future.status in ("error", "cancelled"):
            # the teach failed: its own result (handled next) accounts for this run
            with self.lock:
                self.tasks[fut.key] = task
            return
        reason, tb = self._failure(fut, late)
        if _lost_worker(fut) and late is None:
            if task.attempt == 1:
                self.submit_run(case, run, self.teach_futures[case.id], 2)
                return
            reason = f"worker lost twice: {reason}"
        self.error_record(case, run, reason, tb, task.attempt, late[1] if late else None)

    def _failure(self, fut, late) -> tuple[str, str | None]:
        if late is not None:
            return f"timed out after {late[0]:g} s", None
        if fut.status == "cancelled":
            return "cancelled", None
        exc = fut.exception()
        tb = fut.traceback()
        import traceback as tbm

        text = "".join(tbm.format_exception(type(exc), exc, tb)) if tb is not None else None
        return one_line(exc), text


def _loaded(taught: TaughtMap) -> TaughtMap:
    """A map from ``DIR/maps``, as a task (so it can be recomputed if its worker is lost)."""
    return taught


def _lost_worker(fut) -> bool:
    from distributed import KilledWorker

    if fut.status != "error":
        return False
    return isinstance(fut.exception(), KilledWorker)


def run_sweep(
    cases: Sequence[Case],
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    rerun_failed: bool = False,
    time_limit: float | None = None,
    progress: Callable[[SweepProgress], None] | None = None,
    hook: Hook | None = None,
) -> SweepOutcome:
    """Run a sweep on Dask: teach each case's map once, make its runs, write the records.

    Args:
        cases: the cases (ids unique).
        out_dir: DIR: ``runs/<key>.json`` per run and ``maps/<case key>.db`` per map.
        workers: worker processes of the local cluster (default one per core).
        scheduler: ``tcp://host:8786`` of a running cluster (default Dask's
            ``scheduler-address`` configuration, else a local cluster).
        rerun_failed: run again the runs whose record in DIR is not a success.
        time_limit: wall-clock limit of a run [s] when neither it nor its case gives one
            (default :func:`default_time_limit`; a teach always has the default).
        progress: called with a :class:`SweepProgress` at the start and after each record.
        hook: test-only, passed to the tasks (see :data:`sim.sweep.tasks.Hook`).

    Raises:
        InputError: no cases, repeated case ids, bad ``workers`` or ``time_limit``.
    """
    wall0 = time.perf_counter()
    if not cases:
        raise InputError("expected at least one case, got none")
    ids = [c.id for c in cases]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise InputError(f"expected unique case ids, got {dup} more than once")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):  # fmt: skip
        raise InputError(f"expected workers to be an integer >= 1, got {workers!r}")
    if time_limit is not None and not (isinstance(time_limit, int | float) and time_limit > 0):
        raise InputError(f"expected time_limit to be a number > 0 [s], got {time_limit!r}")
    out = Path(out_dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    (out / "maps").mkdir(parents=True, exist_ok=True)
    version = code_version()
    existing = load_records(out / "runs")
    records: dict[str, dict] = {}
    todo: dict[str, list[Run]] = {}
    order: list[str] = []
    for case in cases:
        todo[case.id] = []
        for run in case.runs:
            key = run_key(case, run, version)
            order.append(key)
            old = existing.get(key)
            if old is not None and not (rerun_failed and not (old.get("status") == "done"
                                                              and old.get("success"))):
                records[key] = old
            else:
                todo[case.id].append(run)
    skipped = len(records)
    sweep = None
    address = None
    if progress is not None:
        progress(SweepProgress(skipped, len(order), *_tally(records.values()), skipped))
    if any(todo.values()):
        with _cluster(scheduler, workers) as client:
            address = client.scheduler.address
            sweep = _Sweep(client, cases, out, version, todo, records, len(order), skipped,
                           time_limit or default_time_limit(), progress, hook)  # fmt: skip
            client.subscribe_topic(EVENT_TOPIC, sweep.on_event)
            guard = threading.Thread(target=sweep.watchdog, name="sweep-watchdog", daemon=True)
            guard.start()
            try:
                for case in cases:
                    if todo[case.id]:
                        sweep.submit_case(case)
                for fut in sweep.ac:
                    sweep.handle(fut)
            finally:
                sweep.stop.set()
                guard.join(timeout=180)  # a worker restart under way finishes first
                with contextlib.suppress(Exception):
                    client.unsubscribe_topic(EVENT_TOPIC)
    recs = tuple(records[k] for k in order if k in records)
    seen = tuple(sorted(sweep.workers)) if sweep else ()
    return SweepOutcome(recs, seen, time.perf_counter() - wall0,
                        sweep.ran if sweep else 0, skipped, sweep.taught if sweep else 0,
                        version, address)  # fmt: skip


def _tally(recs) -> tuple[int, int, int]:
    recs = list(recs)
    ok = sum(r.get("status") == "done" and bool(r.get("success")) for r in recs)
    err = sum(r.get("status") != "done" for r in recs)
    return ok, len(recs) - ok - err, err


@contextlib.contextmanager
def _cluster(scheduler: str | None, workers: int | None):
    """A client of the given scheduler, or of a new local cluster (closed after)."""
    import dask
    from distributed import Client, LocalCluster

    address = scheduler_address(scheduler)
    if address is not None:
        with Client(address, set_as_default=False) as client:
            _prepare(client)
            yield client
        return
    n = workers or os.cpu_count() or 1
    config = {"distributed.scheduler.allowed-failures": 0,
              "distributed.scheduler.worker-saturation": 1.0}  # fmt: skip
    with dask.config.set(config), LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address="127.0.0.1:0", env=dict(THREAD_ENV),
    ) as cluster, Client(cluster, set_as_default=False) as client:  # fmt: skip
        _prepare(client)
        yield client


def _prepare(client) -> None:
    """OpenCV and BLAS on one thread in every worker, and check that it took."""
    client.register_plugin(SingleThreaded(), name=SingleThreaded.name)
    threads = client.run(_worker_threads)
    wrong = {w: t for w, t in threads.items() if t["cv2"] != 1}
    if wrong:
        raise RuntimeError(f"OpenCV did not take one thread on the workers: {wrong}")
