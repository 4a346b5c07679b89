"""The sweep engine, Dask's client side: the task graph, the cluster, faults, results, resume.

:func:`run_sweep` submits one teach task (:func:`sim.sweep.tasks.teach_case`) per distinct map
(cases with the same world, routes and teach seed share it) and one task per repeat run
(:func:`sim.sweep.tasks.run_repeat`) depending on its teach's future, so a map is taught once
and its runs start as soon as it exists (a task graph, not a flat pool).
Results are handled as they complete (``distributed.as_completed``) and written into ``DIR``
at once, atomically (temp file + rename): each record to ``DIR/runs/<run key>.json``, each map
to ``DIR/maps/<case key>.db`` (with ``<case key>.json``: the taught paths and teach time).

The cluster: by default a ``LocalCluster`` of single-threaded worker processes, one per core,
OpenCV and BLAS on one thread each (:class:`SingleThreaded`, checked on every worker), every
port (scheduler, workers, the scheduler's HTTP server) on 127.0.0.1 and chosen free; with
``scheduler`` (or Dask's ``DASK_SCHEDULER_ADDRESS`` / ``scheduler-address`` configuration) a
running cluster. Every worker must run the client's code (:func:`check_versions`, else
InputError). No shared file system is assumed: maps and records travel as task results. Each
run's Dask overhead comes from Dask's own timings (:func:`~sim.sweep.cluster.task_timings`).

Faults, each one a record with status ``"error"``, the reason and the traceback:

- a run that raises (caught in the task);
- a teach that raises: every run of its case, with the teach's reason;
- a task past its time limit (timed by a watchdog thread from the start event the task logs on
  :data:`~sim.sweep.tasks.EVENT_TOPIC`): "timed out after N s"; its worker process is ended
  (:func:`~sim.sweep.cluster.end_process`: Dask cannot stop a running task's thread; the
  worker's nanny starts a new one) and then the future cancelled; a task lost with a worker
  so ended is submitted again without using its retry;
- a lost worker: the task is submitted again once (``attempts`` 2; Dask's ``allowed-failures``
  is 0 on the local cluster; a remote scheduler's own setting applies first); lost a second
  time: "worker lost twice: <Dask's KilledWorker>". Lost with a worker it had not started on
  (only queued there), it is submitted again without using its retry. A result lost with its
  worker before the client handled it is not a fault: Dask computes it again and the client
  waits (at most ``REFETCHES`` times, then "result lost with its worker N times").
- no worker at all for :data:`NO_WORKER_LIMIT` seconds: every pending task, and any sent or
  awaited again after that, "no worker for N s".

Resume: records in ``DIR/runs`` whose key matches a run of this sweep are loaded and skipped
(``rerun_failed``: only those that succeeded), and a map already in ``DIR/maps`` is not taught
again.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.sweep.cases import Case, Run, case_key, code_version, run_key
from sim.sweep.cluster import connect, end_process, task_timings
from sim.sweep.store import atomic_write, load_records, write_json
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


@dataclass
class _Task:
    kind: str  # "teach", "map" (a map from DIR/maps) or "run"
    case: Case  # a teach's: the first case of its group
    run: Run | None
    attempt: int
    future: Any
    limit: float
    ckey: str  # the case key (the teach's group)
    free: int = 0  # resubmissions that did not count as an attempt (see _Sweep.restarted)


#: Resubmissions of one task after a worker the watchdog restarted, or one it was only queued
#: on, was lost (not counted as attempts).
FREE_RESUBMITS = 3
#: Times a group's map is sent again from DIR/maps after Dask lost it and its recomputation
#: was killed too.
RELOADS = 2
#: Seconds the cluster may be without any worker before the sweep gives up its pending tasks.
NO_WORKER_LIMIT = 300.0
#: Times a task whose result was lost with its worker is awaited again (Dask computes it anew).
REFETCHES = 2


class _Sweep:
    """The client's state during one sweep (one instance per :func:`run_sweep`).

    Cases with the same teach content (:func:`~sim.sweep.cases.case_key`) form a **group**
    that shares one teach (or map) task; its runs all depend on that one future.
    """

    def __init__(self, client, cases, out, version, todo, records, total, skipped,
                 time_limit, progress, hook):  # fmt: skip
        from distributed import as_completed

        self.client, self.cases, self.out, self.version = client, cases, out, version
        self.todo: dict[str, list[Run]] = todo  # case id -> runs to do
        self.records: dict[str, dict] = records  # run key -> record
        self.total, self.skipped = total, skipped
        self.time_limit, self.progress, self.hook = time_limit, progress, hook
        self.tasks: dict[str, _Task] = {}  # dask key -> task (current ones only)
        self.starts: dict[str, tuple[str, float]] = {}  # dask key -> (worker, monotonic)
        self.timed_out: dict[str, tuple[float, str]] = {}  # dask key -> (limit, worker)
        self.restarted: set[str] = set()  # worker addresses the watchdog restarted
        self.lock = threading.Lock()
        self.ac = as_completed(loop=client.loop)
        self.taught = 0
        self.ran = 0
        self.workers: set[str] = set()
        self.groups: dict[str, list[Case]] = {}  # case key -> its cases with runs to do
        for case in cases:
            if todo[case.id]:
                self.groups.setdefault(case_key(case, version), []).append(case)
        self.teach_keys: dict[str, str] = {}  # case key -> dask key of its current teach
        self.teach_futures: dict[str, Any] = {}  # case key -> its current teach (or map) future
        self.reloads: dict[str, int] = {}
        self.abandoned: str | None = None  # why every pending task was cancelled
        self.refetches: dict[str, int] = {}  # dask key -> times its lost result was awaited
        self.attempts: dict[str, int] = {}  # run key -> its latest attempt
        self.stop = threading.Event()
        self.serial = itertools.count()  # Dask keys are unique per submission
        self.rerun_dir: str | None = None  # run_sweep's: each run's Rerun recording goes there

    # ----------------------------------------------------------------- submit

    def _limit(self, case: Case, run: Run | None) -> float:
        """A run's limit: its own, its case's, the sweep's; a teach's: the default."""
        if run is None:
            return default_time_limit()
        return run.time_limit or case.time_limit or self.time_limit

    def _map_on_disk(self, ckey: str) -> TaughtMap | None:
        db, side = self.out / "maps" / f"{ckey}.db", self.out / "maps" / f"{ckey}.json"
        if not (db.exists() and side.exists()):
            return None
        try:
            return TaughtMap.from_sidecar(json.loads(side.read_text()), db.read_bytes())
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def submit_group(self, ckey: str, attempt: int = 1, free: int = 0) -> None:
        """The group's map (:meth:`submit_map`) and every run of its cases that has no record
        yet."""
        fut = self.submit_map(ckey, attempt, free)
        for c in self.groups[ckey]:
            for run in self.todo[c.id]:
                rkey = run_key(c, run, self.version)
                if rkey not in self.records:
                    self.submit_run(c, run, fut, self.attempts.get(rkey, 1))

    def submit_map(self, ckey: str, attempt: int = 1, free: int = 0):
        """The group's map as a task: from DIR/maps if it is there, else taught."""
        case = self.groups[ckey][0]
        taught = self._map_on_disk(ckey)
        if taught is not None:
            fut = self.client.submit(_loaded, taught, pure=False,
                                     key=f"map-{case.id}-{ckey}-{next(self.serial)}")  # fmt: skip
            kind = "map"
        else:
            fut = self.client.submit(teach_case, case, ckey, self.hook, pure=False,
                                     key=f"teach-{case.id}-{ckey}-{next(self.serial)}")  # fmt: skip
            kind = "teach"
        self._track(fut, _Task(kind, case, None, attempt, fut, self._limit(case, None), ckey,
                               free))  # fmt: skip
        self.teach_keys[ckey] = fut.key
        self.teach_futures[ckey] = fut
        return fut

    def submit_run(self, case: Case, run: Run, teach_future, attempt: int, free: int = 0) -> None:
        rkey = run_key(case, run, self.version)
        self.attempts[rkey] = attempt
        key = f"run-{case.id}-{run.name}-{rkey}-{next(self.serial)}"
        fut = self.client.submit(run_repeat, case, run, teach_future, rkey, self.version,
                                 self.hook, key=key, pure=False, priority=1,
                                 rerun_dir=self.rerun_dir)  # fmt: skip
        self._track(fut, _Task("run", case, run, attempt, fut, self._limit(case, run),
                               case_key(case, self.version), free))  # fmt: skip

    def _track(self, fut, task: _Task) -> None:
        """Wait for ``fut`` (``handle`` gets it when done); cancelled at once once the sweep is
        abandoned (:meth:`_workers_gone`): a handler under way then may still send a task
        again, or wait on one Dask computes again, that no worker will ever run."""
        with self.lock:
            self.tasks[fut.key] = task
        self.ac.add(fut)
        # after the insert: the watchdog sets abandoned before it reads tasks, so a future
        # added before its read is cancelled there, one added after it here
        if self.abandoned is not None:
            with contextlib.suppress(Exception):
                self.client.cancel(fut)

    # ----------------------------------------------------------------- events

    def on_event(self, event) -> None:
        _, msg = event
        if isinstance(msg, dict) and "key" in msg:
            with self.lock:
                self.starts[msg["key"]] = (str(msg.get("worker")), time.monotonic())

    def watchdog(self) -> None:
        workers_seen = time.monotonic()
        while not self.stop.wait(0.5):
            now = time.monotonic()
            if self._workers_gone(now, workers_seen):
                continue
            workers_seen = now
            with self.lock:
                late = [(k, w, self.tasks[k]) for k, (w, t0) in self.starts.items()
                        if k in self.tasks and k not in self.timed_out
                        and now - t0 > self.tasks[k].limit
                        and not self.tasks[k].future.done()]  # fmt: skip
                for k, w, task in late:
                    self.timed_out[k] = (task.limit, w)
                    self.restarted.add(w)
            for k, w, task in late:
                if task.future.done():  # finished after all: it keeps its result
                    with self.lock:
                        self.timed_out.pop(k, None)
                    continue
                # end the process first, cancel after: a task cancelled first frees the worker
                # in the scheduler's eyes, which hands it the next task, lost with the process.
                # Its nanny starts a new worker as after any crash (Client.restart_workers asks
                # the worker to close first, and a nanny whose worker will not may close too)
                with contextlib.suppress(Exception):
                    self.client.run(end_process, workers=[w], wait=False)
                    self._wait_gone(w)
                with contextlib.suppress(Exception):
                    self.client.cancel(task.future)

    def _workers_gone(self, now: float, seen: float) -> bool:
        """True while the cluster has no worker. After :data:`NO_WORKER_LIMIT` seconds without
        one, every pending task is cancelled (its record says why) and the sweep ends rather
        than waiting for ever (a nanny may close instead of starting a new worker: one whose
        new worker failed to start, or a remote cluster's, which has not our
        :data:`~sim.sweep.cluster.LOCAL_CONFIG`)."""
        try:
            if self.client.scheduler_info()["workers"]:
                return False
        except Exception:  # the scheduler does not answer: as good as no worker
            pass
        if now - seen > NO_WORKER_LIMIT and self.abandoned is None:
            self.abandoned = f"no worker for {NO_WORKER_LIMIT:g} s"
            with self.lock:
                futures = [t.future for t in self.tasks.values()]
            with contextlib.suppress(Exception):
                self.client.cancel(futures)
        return True

    def _wait_gone(self, worker: str, timeout: float = 60.0) -> None:
        """Until the scheduler has removed ``worker`` (its process ended), at most ``timeout``
        seconds."""
        end = time.monotonic() + timeout
        while worker in self.client.scheduler_info()["workers"] and time.monotonic() < end:
            time.sleep(0.1)

    # ----------------------------------------------------------------- results

    def record(self, case: Case, run: Run, rec: dict) -> None:
        self.records[rec["key"]] = rec
        if rec.get("worker"):
            self.workers.add(rec["worker"])
        write_json(self.out / "runs" / f"{rec['key']}.json", rec)
        self.ran += 1
        self._release(case_key(case, self.version))
        if self.progress is not None:
            self.progress(self.counts(rec["id"]))

    def _release(self, ckey: str) -> None:
        """Let go of a group's map future once none of its runs is pending (its data can go)."""
        with self.lock:
            pending = any(t.ckey == ckey for t in self.tasks.values())
        if not pending:
            self.teach_futures.pop(ckey, None)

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
        if task is None:  # superseded (a resubmitted group's old runs)
            return
        if not fut.done() and self.refetches.get(fut.key, 0) < REFETCHES:
            # lost with its worker since as_completed handed it over: Dask computes it again;
            # wait tracked (_failure's fut.exception() would wait for ever with no worker)
            self.refetches[fut.key] = self.refetches.get(fut.key, 0) + 1
            self._track(fut, task)
            return
        if task.kind in ("teach", "map"):
            self.handle_teach(fut, task, late)
        else:
            self.handle_run(fut, task, late)

    def _not_the_cause(self, fut) -> bool:
        """Lost on a worker the watchdog restarted (for another task's time-out), or on one it
        had not started on: Dask fails every task assigned to a worker that dies, those waiting
        in its queue too, though only the running one can have killed it."""
        worker = getattr(getattr(fut.exception(), "last_worker", None), "address", None)
        with self.lock:
            start = self.starts.get(fut.key)
            if worker in self.restarted or start is None:
                return True
            # a worker Dask did not name may have been the one the task started on
            return worker is not None and start[0] != worker

    def handle_teach(self, fut, task: _Task, late) -> None:
        ckey = task.ckey
        if fut.status == "finished":
            try:
                taught: TaughtMap | None = fut.result(timeout=120)
            except Exception:  # its worker died before the map reached the client
                taught = None
            if taught is not None:
                if task.kind == "teach":
                    atomic_write(self.out / "maps" / f"{ckey}.db", taught.map_bytes)
                    write_json(self.out / "maps" / f"{ckey}.json", taught.sidecar())
                    self.taught += 1
                return
            if fut.status not in ("error", "cancelled"):  # Dask recomputes it: wait again
                self._track(fut, task)
                return
        reason, tb = self._failure(fut, late)
        self._drop_runs(ckey)
        lost = _lost_worker(fut) and late is None
        if lost and self._not_the_cause(fut) and task.free < FREE_RESUBMITS:
            self.submit_group(ckey, task.attempt, task.free + 1)
            return
        if lost and task.attempt == 1:
            self.submit_group(ckey, attempt=2, free=task.free)
            return
        if lost:
            reason = f"worker lost twice: {reason}"
        for case in self.groups[ckey]:
            for run in self.todo[case.id]:
                if run_key(case, run, self.version) not in self.records:
                    self.error_record(case, run, f"teach failed: {reason}", tb, task.attempt,
                                      late[1] if late else None)  # fmt: skip

    def _drop_runs(self, ckey: str) -> None:
        """Forget (and cancel) the current run tasks of a group."""
        with self.lock:
            keys = [k for k, t in self.tasks.items() if t.kind == "run" and t.ckey == ckey]
            futs = [self.tasks.pop(k).future for k in keys]
        if futs:
            with contextlib.suppress(Exception):
                self.client.cancel(futs)

    def handle_run(self, fut, task: _Task, late) -> None:
        case, run = task.case, task.run
        assert run is not None
        rec = None
        if fut.status == "finished":  # even just past its limit: it has its result
            try:
                rec = fut.result(timeout=60)
            except Exception:  # its worker died (or was restarted) before the record came
                rec = None
            if rec is None and late is None and fut.status not in ("error", "cancelled") \
                    and self.refetches.get(fut.key, 0) < REFETCHES:
                # Dask computes it again (a worker that died after this run finished, while
                # the record was still on it): wait for that, as for a lost map
                self.refetches[fut.key] = self.refetches.get(fut.key, 0) + 1
                self._track(fut, task)
                return
        if rec is not None:
            rec.update(task_timings(self.client, fut.key))
            rec["attempts"] = task.attempt
            self.record(case, run, rec)
            return
        teach = self.tasks.get(self.teach_keys.get(task.ckey, ""))
        if late is None and teach is not None and teach.future.status in ("error", "cancelled"):
            # the teach failed: its own result (handled next) accounts for this run
            with self.lock:
                self.tasks[fut.key] = task
            return
        reason, tb = self._failure(fut, late)
        if _lost_worker(fut) and late is None:
            lost_key = getattr(fut.exception(), "task", None)
            if teach is None and lost_key is not None and lost_key != fut.key:
                # the map was lost after its teach finished, and its recomputation was killed
                # too: send it again from DIR/maps with the group's runs (no attempt used)
                n = self.reloads.get(task.ckey, 0)
                if n < RELOADS and self._map_on_disk(task.ckey) is not None:
                    self.reloads[task.ckey] = n + 1
                    self._drop_runs(task.ckey)
                    self.submit_group(task.ckey)
                    return
                reason = f"map lost: {reason}"
            elif self._not_the_cause(fut) and task.free < FREE_RESUBMITS:
                self.submit_run(case, run, self._map_future(task.ckey), task.attempt,
                                task.free + 1)  # fmt: skip
                return
            elif task.attempt == 1:
                self.submit_run(case, run, self._map_future(task.ckey), 2, task.free)
                return
            else:
                reason = f"worker lost twice: {reason}"
        self.error_record(case, run, reason, tb, task.attempt, late[1] if late else None)

    def _map_future(self, ckey: str):
        """The group's current map future (sent again if it was released)."""
        fut = self.teach_futures.get(ckey)
        return fut if fut is not None else self.submit_map(ckey)

    def _failure(self, fut, late) -> tuple[str, str | None]:
        if late is not None:
            return f"timed out after {late[0]:g} s", None
        if fut.status == "cancelled":
            return self.abandoned or "cancelled", None
        if not fut.done():  # lost again after REFETCHES waits: exception() would wait too
            return f"result lost with its worker {REFETCHES + 1} times", None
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
    rerun_dir: str | Path | None = None,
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
        rerun_dir: each run writes a Rerun recording ``<case>/<run>.rrd`` here (a folder the
            workers can write: any with a local cluster).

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
        with connect(scheduler, workers, version) as client:
            address = client.scheduler.address
            sweep = _Sweep(client, cases, out, version, todo, records, len(order), skipped,
                           time_limit or default_time_limit(), progress, hook)  # fmt: skip
            sweep.rerun_dir = None if rerun_dir is None else str(Path(rerun_dir).resolve())
            client.subscribe_topic(EVENT_TOPIC, sweep.on_event)
            guard = threading.Thread(target=sweep.watchdog, name="sweep-watchdog", daemon=True)
            guard.start()
            try:
                for ckey in sweep.groups:
                    sweep.submit_group(ckey)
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


