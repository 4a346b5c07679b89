"""The sweep engine (sim/sweep/engine.py) on real two-worker Dask ``LocalCluster``s (worker
processes, not threads, not a mock) with the smoke suite: one office case, a 2.5 m route taught
once, two runs (~10 s each here).

Faults are made by a test-only hook the tasks call before their work (pickled by value, so the
workers need not import this file): a worker process killed with SIGKILL during a run, a run
that sleeps past its time limit, a run and a teach that raise. The interrupt-and-resume test
stops a sweep from its progress callback after the first record, as a Ctrl-C would.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import signal
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest

pytest.importorskip("pybullet")
distributed = pytest.importorskip("distributed")

import cloudpickle  # noqa: E402  (a dependency of distributed)
import dask  # noqa: E402

from sim.sweep import cluster as clusterlib  # noqa: E402
from sim.sweep import store  # noqa: E402
from sim.sweep.cases import Case, Run, code_version, run_key  # noqa: E402
from sim.sweep.engine import SweepProgress, run_sweep  # noqa: E402
from sim.sweep.suites import smoke  # noqa: E402
from sim.sweep.tasks import base_record  # noqa: E402
from topo_nav.errors import InputError  # noqa: E402

cloudpickle.register_pickle_by_value(sys.modules[__name__])

RECORD_KEYS = {
    "id", "case", "run", "world", "family", "condition", "target", "seed", "people",
    "expected_fail", "expect_reason", "status", "success", "reason", "position_error",
    "heading_error_deg", "spl", "lateral_rmse", "follow_lateral_rmse", "ndtw", "replans",
    "nodes_visited", "sim_time", "path_length", "shortest", "worker", "wall_time",
    "teach_wall_time", "overhead", "key", "code_version", "traceback", "attempts",
    "taught_path", "driven_path",
}  # fmt: skip


def _local_cluster(n: int) -> tuple[contextlib.ExitStack, distributed.LocalCluster]:
    """``n`` single-threaded worker processes configured as run_sweep's local cluster
    (``LOCAL_CONFIG``: Dask's own retries off, no nanny closed by the cluster), and the stack
    that closes them and the configuration."""
    stack = contextlib.ExitStack()
    stack.enter_context(dask.config.set(clusterlib.LOCAL_CONFIG))
    return stack, stack.enter_context(distributed.LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address="127.0.0.1:0"))  # fmt: skip


@pytest.fixture(scope="module")
def cluster():
    """Two single-threaded worker processes and a client of them."""
    stack, c = _local_cluster(2)
    with stack, distributed.Client(c, set_as_default=False) as client:
        yield c, client


# ------------------------------------------------------------------ without a cluster


def test_scheduler_address_from_argument_or_dask_config():
    assert clusterlib.scheduler_address("tcp://a:8786") == "tcp://a:8786"
    with dask.config.set({"scheduler-address": "tcp://b:8786"}):
        assert clusterlib.scheduler_address(None) == "tcp://b:8786"
        assert clusterlib.scheduler_address("tcp://a:8786") == "tcp://a:8786"
    with dask.config.set({"scheduler-address": None}):
        assert clusterlib.scheduler_address(None) is None


def test_worker_versions_must_match_the_clients():
    clusterlib.check_versions({"tcp://a:1": "v1", "tcp://b:2": "v1"}, "v1")
    with pytest.raises(InputError) as err:
        clusterlib.check_versions({"tcp://a:1": "v1", "tcp://b:2": "v2", "tcp://c:3": None}, "v1")
    msg = str(err.value)
    assert "tcp://b:2: code v2" in msg and "tcp://c:3: topo-nav not installed" in msg
    assert "tcp://a:1" not in msg and "(code v1)" in msg


def test_default_workers_are_the_usable_cores():
    expected = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert clusterlib.default_workers() == expected


def test_bad_arguments(tmp_path):
    (case,) = smoke()
    with pytest.raises(InputError, match="at least one case"):
        run_sweep([], tmp_path)
    with pytest.raises(InputError, match="unique case ids"):
        run_sweep([case, case], tmp_path)
    with pytest.raises(InputError, match="workers"):
        run_sweep([case], tmp_path, workers=0)
    with pytest.raises(InputError, match="time_limit"):
        run_sweep([case], tmp_path, time_limit=-1)


def test_done_sweep_needs_no_cluster_and_broken_files_run_again(tmp_path):
    cases = smoke()
    version = code_version()
    (tmp_path / "runs").mkdir()
    recs = []
    for c in cases:
        for r in c.runs:
            rec = base_record(c, r, run_key(c, r, version), version)
            rec.update(status="done", success=True, reason="reached")
            store.write_json(tmp_path / "runs" / f"{rec['key']}.json", rec)
            recs.append(rec)
    (tmp_path / "runs" / "junk.json").write_text("{not json")
    seen = []
    out = run_sweep(cases, tmp_path, scheduler="tcp://127.0.0.1:1", progress=seen.append)
    assert out.ran == 0 and out.skipped == 2 and out.scheduler is None
    assert list(out.records) == recs
    assert seen == [SweepProgress(2, 2, 2, 0, 0, 2)]
    assert set(store.load_records(tmp_path / "runs")) == {r["key"] for r in recs}


def test_a_task_lost_with_a_worker_it_had_not_started_on_keeps_its_retry():
    # Dask fails every task assigned to a worker that dies, those queued behind the running
    # one too: only a task whose start came from that very worker can have killed it
    from types import SimpleNamespace

    from distributed import KilledWorker

    from sim.sweep.engine import _Sweep

    def lost(key: str, worker: str):
        exc = KilledWorker(key, SimpleNamespace(address=worker), 0)
        return SimpleNamespace(key=key, exception=lambda: exc)

    sweep = SimpleNamespace(lock=threading.Lock(), restarted=set(),
                            starts={"ran": ("tcp://a:1", 0.0), "moved": ("tcp://b:2", 0.0)})
    assert not _Sweep._not_the_cause(sweep, lost("ran", "tcp://a:1"))  # its own crash
    assert _Sweep._not_the_cause(sweep, lost("queued", "tcp://a:1"))  # never started
    assert _Sweep._not_the_cause(sweep, lost("moved", "tcp://a:1"))  # started elsewhere
    sweep.restarted.add("tcp://a:1")  # the watchdog ended that worker for another task
    assert _Sweep._not_the_cause(sweep, lost("ran", "tcp://a:1"))


def test_a_run_whose_record_was_lost_with_its_worker_is_awaited_again():
    # a run finished on a worker that died before the client fetched its record (another
    # task queued there killed it): Dask computes the run again, so the client waits for it
    # rather than writing an error; a bounded number of times, and never after a time-out
    from types import SimpleNamespace

    from sim.sweep.engine import REFETCHES, _Sweep, _Task

    class LostRecord:
        key, status = "run-x", "finished"

        def result(self, timeout=None):
            self.status = "lost"  # the scheduler learns the worker is gone
            raise OSError("connection closed")

    tracked: list = []
    errors: list = []
    sweep = SimpleNamespace(refetches={}, tasks={}, teach_keys={},
                            _track=lambda f, t: tracked.append(f),
                            _failure=lambda f, late: ("lost", None),
                            error_record=lambda *a: errors.append(a))  # fmt: skip
    (case,) = smoke()
    task = _Task("run", case, case.runs[0], 1, None, 60.0, "ckey")
    fut = LostRecord()
    for n in range(REFETCHES):
        fut.status = "finished"
        _Sweep.handle_run(sweep, fut, task, None)
        assert tracked == [fut] * (n + 1) and not errors
    fut.status = "finished"
    _Sweep.handle_run(sweep, fut, task, None)  # lost once too often: an error record
    assert len(tracked) == REFETCHES and len(errors) == 1
    other = LostRecord()
    other.key = "run-y"
    _Sweep.handle_run(sweep, other, task, (3.0, "tcp://a:1"))  # timed out: no waiting
    assert len(tracked) == REFETCHES and len(errors) == 2


def test_a_result_lost_before_it_was_handled_is_awaited_again_a_bounded_number_of_times():
    # done when as_completed handed it over, 'lost' (not done) by the time the client handles
    # it: tracked again, REFETCHES times, then handled, its reason without fut.exception()
    # (which waits for Dask's recomputation)
    from types import SimpleNamespace

    from sim.sweep.engine import REFETCHES, _Sweep, _Task

    class Lost:
        key, status = "run-x", "lost"

        def done(self):
            return False

        def exception(self, timeout=None):
            raise AssertionError("waits for a worker")

    tracked: list = []
    handled: list = []
    sweep = SimpleNamespace(lock=threading.Lock(), tasks={}, timed_out={}, refetches={},
                            abandoned=None, _track=lambda f, t: tracked.append(f),
                            handle_run=lambda f, t, late: handled.append(
                                _Sweep._failure(sweep, f, late)))  # fmt: skip
    (case,) = smoke()
    task = _Task("run", case, case.runs[0], 1, None, 60.0, "ckey")
    fut = Lost()
    for n in range(REFETCHES + 1):
        sweep.tasks[fut.key] = task
        _Sweep.handle(sweep, fut)
        assert len(tracked) == min(n + 1, REFETCHES)
    assert handled == [(f"result lost with its worker {REFETCHES + 1} times", None)]


# -------------------------------------------------------------------- on a real cluster


def _files(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]


@pytest.mark.slow
def test_smoke_sweep_on_two_workers(tmp_path):
    seen: list[SweepProgress] = []
    t0 = time.perf_counter()
    out = run_sweep(smoke(), tmp_path, workers=2, progress=seen.append)
    wall = time.perf_counter() - t0
    assert len(out.records) == 2 and out.ran == 2 and out.skipped == 0 and out.taught == 1
    for rec in out.records:
        assert set(rec) >= RECORD_KEYS
        assert rec["status"] == "done", rec["traceback"]
        assert rec["success"], rec["reason"]
        assert rec["attempts"] == 1
        assert 0 <= rec["lateral_rmse"] < 0.3
        assert rec["follow_lateral_rmse"] == pytest.approx(rec["lateral_rmse"])  # no obstacle
        assert 0 < rec["ndtw"] <= 1
        # Dask's own timings: the task's compute holds the run; the overhead holds the transfer
        # and lies within the sweep's own wall time (a duration, not a clock reading). How large
        # it is depends on the machine's load and on whether Dask queued the run behind another
        # (1.6 s of a 7.3 s run once in CI): printed, not bounded by a guess
        assert rec["compute_time"] >= rec["wall_time"] > 0
        assert 0 <= rec["transfer_time"] <= rec["overhead"] < wall - rec["compute_time"]
        print(f"{rec['run']}: overhead {rec['overhead']:.2f} s of {rec['wall_time']:.2f} s")
        assert 2 <= len(rec["driven_path"]) <= 400 and 2 <= len(rec["taught_path"]) <= 400
        json.dumps(rec)
    # both runs start when the map exists, one on each single-threaded worker
    assert len(out.workers) == 2
    assert {r["worker"] for r in out.records} == set(out.workers)
    # the map was taught on one of them and travelled to the other: a transfer Dask timed
    assert max(r["transfer_time"] for r in out.records) > 0
    # written as they came, one file per run, and the map
    assert sorted(r["key"] for r in _files(tmp_path)) == sorted(r["key"] for r in out.records)
    assert len(list((tmp_path / "maps").glob("*.db"))) == 1
    assert [p.done for p in seen] == [0, 1, 2] and seen[-1].passed == 2
    print(f"smoke suite on 2 workers: {wall:.1f} s")


def _kill_once(marker: Path, when: str, phase: str, case_id: str, run_name: str | None) -> None:
    """Hook: the first time the teach (``when`` "teach") or run 'end' (``when`` "run") starts,
    say which worker runs it (the test kills it)."""
    if phase == when and run_name in (None, "end") and not marker.exists():
        from distributed import get_worker

        marker.write_text(get_worker().address)


@pytest.mark.slow
@pytest.mark.parametrize("when", ["run", "teach"])
def test_killed_worker_is_retried_once(cluster, tmp_path, when):
    _, client = cluster
    marker = tmp_path / "running"
    killed: list[int] = []

    def killer() -> None:
        deadline = time.monotonic() + 120
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(2.0)  # in the middle of the goto or the teach
        address = marker.read_text()
        pid = client.run(os.getpid, workers=[address])[address]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    out = run_sweep(smoke(), tmp_path / "out", scheduler=cluster[0].scheduler_address,
                    hook=functools.partial(_kill_once, marker, when))  # fmt: skip
    thread.join(5)
    assert killed, "the worker was not killed"
    recs = {r["run"]: r for r in out.records}
    assert set(recs) == {"end", "mid_offset"}
    if when == "teach":  # taught again once, then both runs ran once on the new map
        assert out.taught == 1
        assert all(r["status"] == "done" and r["success"] and r["attempts"] == 1
                   for r in recs.values())  # fmt: skip
        return
    assert recs["end"]["attempts"] == 2
    assert recs["end"]["status"] == "done" and recs["end"]["success"]
    assert recs["end"]["worker"] != marker.read_text()  # ran again elsewhere (or restarted)
    assert recs["mid_offset"]["attempts"] == 1 and recs["mid_offset"]["status"] == "done"


def _always_die(phase: str, case_id: str, run_name: str | None) -> None:
    """Hook: run 'end' kills its worker process, every time."""
    if phase == "run" and run_name == "end":
        os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.slow
def test_worker_lost_twice_is_an_error(cluster, tmp_path):
    out = run_sweep(smoke(), tmp_path, scheduler=cluster[0].scheduler_address,
                    hook=_always_die)  # fmt: skip
    recs = {r["run"]: r for r in out.records}
    assert recs["end"]["status"] == "error" and recs["end"]["attempts"] == 2
    assert recs["end"]["reason"].startswith("worker lost twice: KilledWorker")
    # queued behind 'end' on the dying worker or not, it never ran there: its retry is unused
    assert recs["mid_offset"]["status"] == "done" and recs["mid_offset"]["success"]
    assert recs["mid_offset"]["attempts"] == 1
    # the nannies bring the killed workers back (the next tests need them)
    cluster[1].wait_for_workers(1, timeout=120)


def _faults(phase: str, case_id: str, run_name: str | None) -> None:
    """Hook: a teach that raises, a run that raises, a run that hangs."""
    if phase == "teach" and case_id == "bad_teach":
        raise RuntimeError("no map today")
    if phase == "run" and run_name == "boom":
        raise ValueError("boom\nsecond line")
    if phase == "run" and run_name == "hang":
        time.sleep(600)


@pytest.mark.slow
def test_errors_timeouts_and_the_sweep_goes_on(tmp_path):
    # a cluster of its own: the hung worker's process is ended, the others keep their workers
    stack, c = _local_cluster(2)
    with stack, distributed.Client(c, set_as_default=False) as client:
        _errors_timeouts_and_the_sweep_goes_on(c, client, tmp_path)


def _errors_timeouts_and_the_sweep_goes_on(c, client, tmp_path) -> None:
    (base,) = smoke()
    case = replace(base, runs=(Run("hang", time_limit=3.0), Run("boom")))
    # teach seed 1: its own map (one with the same content as office_short would share its teach)
    bad = Case("bad_teach", "office", base.routes, 1, (Run("a"), Run("b")), "office",
               expect_fail="known")  # fmt: skip
    out = run_sweep([case, bad], tmp_path, scheduler=c.scheduler_address, hook=_faults)
    recs = {r["id"]: r for r in out.records}
    assert set(recs) == {"office_short/hang", "office_short/boom", "bad_teach/a", "bad_teach/b"}
    assert all(r["status"] == "error" and not r["success"] for r in recs.values())
    hang = recs["office_short/hang"]
    assert hang["reason"] == "timed out after 3 s"
    assert hang["worker"] and hang["attempts"] == 1
    boom = recs["office_short/boom"]
    assert boom["reason"] == "ValueError: boom"
    assert "ValueError: boom" in boom["traceback"] and "_faults" in boom["traceback"]
    for k in ("bad_teach/a", "bad_teach/b"):
        assert recs[k]["reason"] == "teach failed: RuntimeError: no map today"
        assert "no map today" in recs[k]["traceback"]
        assert recs[k]["expected_fail"] and recs[k]["expect_reason"] == "known"
    assert len(_files(tmp_path)) == 4
    # the hung worker's process was ended and its nanny started a new one: two workers again,
    # the hung one's address gone, OpenCV on one thread in each
    client.wait_for_workers(2, timeout=60)
    assert hang["worker"] not in client.scheduler_info()["workers"]
    threads = client.run(clusterlib.worker_threads)
    assert len(threads) == 2 and all(t["cv2"] == 1 for t in threads.values())


class _Stop(Exception):
    pass


@pytest.mark.slow
def test_interrupted_sweep_resumes(cluster, tmp_path):
    c, _ = cluster
    cases = smoke()

    def stop_after_first(p: SweepProgress) -> None:
        if p.done >= 1:
            raise _Stop

    with pytest.raises(_Stop):
        run_sweep(cases, tmp_path, scheduler=c.scheduler_address, progress=stop_after_first)
    (first,) = _files(tmp_path)
    assert len(list((tmp_path / "maps").glob("*.db"))) == 1

    out = run_sweep(cases, tmp_path, scheduler=c.scheduler_address)
    assert out.skipped == 1 and out.ran == 1 and out.taught == 0  # the map from DIR/maps
    recs = {r["key"]: r for r in out.records}
    assert len(recs) == 2
    assert recs[first["key"]] == first  # loaded, not run again
    other = next(r for k, r in recs.items() if k != first["key"])
    assert other["status"] == "done" and other["success"]

    # everything done: nothing runs, no cluster is needed
    again = run_sweep(cases, tmp_path, scheduler="tcp://127.0.0.1:1")
    assert again.skipped == 2 and again.ran == 0 and again.scheduler is None

    # a failure on file: --rerun-failed runs that one only
    path = tmp_path / "runs" / f"{first['key']}.json"
    path.write_text(json.dumps(first | {"success": False, "reason": "lost"}))
    rerun = run_sweep(cases, tmp_path, scheduler=c.scheduler_address, rerun_failed=True)
    assert rerun.ran == 1 and rerun.skipped == 1
    assert json.loads(path.read_text())["success"]


def _count_teaches(folder: Path, phase: str, case_id: str, run_name: str | None) -> None:
    """Hook: one file per teach that starts."""
    if phase == "teach":
        (folder / f"teach-{time.monotonic_ns()}").write_text(case_id)


@pytest.mark.slow
def test_cases_with_one_teach_content_share_one_teach(cluster, tmp_path):
    (base,) = smoke()
    copy = replace(base, id="office_short_copy", runs=(Run("end"),))
    seen = tmp_path / "teaches"
    seen.mkdir()
    out = run_sweep([base, copy], tmp_path / "out", scheduler=cluster[0].scheduler_address,
                    hook=functools.partial(_count_teaches, seen))  # fmt: skip
    assert len(list(seen.iterdir())) == 1 and out.taught == 1
    assert len(list((tmp_path / "out" / "maps").glob("*.db"))) == 1
    recs = {r["id"]: r for r in out.records}
    assert set(recs) == {"office_short/end", "office_short/mid_offset", "office_short_copy/end"}
    assert all(r["status"] == "done" and r["success"] for r in recs.values())
    assert recs["office_short_copy/end"]["case"] == "office_short_copy"  # records as before
    assert recs["office_short_copy/end"]["teach_wall_time"] == recs["office_short/end"][
        "teach_wall_time"]


@pytest.mark.slow
def test_every_worker_runs_the_clients_code(cluster):
    _, client = cluster
    clusterlib.prepare(client, code_version())
    with pytest.raises(InputError) as err:
        clusterlib.prepare(client, "0000000000000000")
    msg = str(err.value)
    assert all(f"{w}: code {code_version()}" in msg for w in client.scheduler_info()["workers"])


def _hang_first(phase: str, case_id: str, run_name: str | None) -> None:
    if phase == "run" and run_name == "hang":
        time.sleep(600)


@pytest.fixture(scope="module")
def one_worker():
    """One single-threaded worker process (so the next task surely goes to the same one)."""
    stack, c = _local_cluster(1)
    with stack:
        yield c


@pytest.mark.slow
def test_a_time_out_does_not_cost_the_next_task_on_that_worker_its_retry(one_worker, tmp_path):
    """'hang' times out and its worker is restarted; 'after', queued behind it for that
    worker, must not die with the restart (nor use its one retry)."""
    (base,) = smoke()
    case = replace(base, runs=(Run("hang", time_limit=3.0), Run("after")))
    out = run_sweep([case], tmp_path, scheduler=one_worker.scheduler_address, hook=_hang_first)
    recs = {r["run"]: r for r in out.records}
    assert recs["hang"]["status"] == "error" and recs["hang"]["reason"] == "timed out after 3 s"
    assert recs["after"]["status"] == "done" and recs["after"]["success"], recs["after"]
    assert recs["after"]["attempts"] == 1


def _sleep_then(seconds: float, value):
    time.sleep(seconds)
    return value


@pytest.mark.slow
def test_the_wait_on_a_busy_worker_is_not_dasks_overhead(one_worker):
    # two tasks on one map-like input, one thread: Dask hands both to the worker at once (they
    # have a dependency, so worker-saturation does not hold them back) and the second waits
    # there for the first's 1.5 s. That wait is the worker's queue, not Dask's overhead.
    with distributed.Client(one_worker, set_as_default=False) as client:
        client.sync(client.scheduler.get_task_stream_index)  # records from now on, as prepare
        x = client.submit(_sleep_then, 0.0, 1, key="queue-test-x")
        a = client.submit(_sleep_then, 1.5, x, key="queue-test-a")
        b = client.submit(_sleep_then, 1.5, x, key="queue-test-b")
        client.gather([a, b])
        (w,) = client.scheduler_info()["workers"]
        spans = {f.key: clusterlib.worker_spans(client, w, f.key) for f in (a, b)}
        timings = {f.key: clusterlib.task_timings(client, f.key) for f in (a, b)}
    waited = {k: v[0] for k, v in spans.items()}
    second = max(waited, key=waited.get)
    assert waited[second] >= 1.4  # it cannot start before the other's 1.5 s sleep ended
    assert min(waited.values()) < waited[second]
    for key, t in timings.items():
        assert t["compute_time"] >= 1.5 and spans[key][1] >= t["compute_time"] - 0.01
        assert 0.0 <= t["overhead"] < 0.5 * waited[second], (key, t, spans)
    assert clusterlib.worker_spans(client=None, worker=None, key="any") is None


@pytest.mark.slow
def test_tasks_queued_on_two_workers_count_no_queue_as_overhead(cluster):
    # six 1 s tasks on one input, two single-threaded workers: Dask sends them all to the
    # worker that holds the input and steals some for the other (if a nanny has not closed it),
    # so the scheduler had most 'processing' for 1-3 s or more, queued; the overhead is what
    # the task itself cost beyond its compute, not that
    _, client = cluster
    client.sync(client.scheduler.get_task_stream_index)
    x = client.submit(_sleep_then, 0.0, 1, key="steal-test-x", pure=False)
    fs = [client.submit(_sleep_then, 1.0, x, key=f"steal-test-{i}", pure=False)
          for i in range(6)]  # fmt: skip
    client.gather(fs)
    timings = [clusterlib.task_timings(client, f.key) for f in fs]
    for t in timings:
        assert t["compute_time"] >= 1.0
        assert 0.0 <= t["overhead"] < 0.25 * t["compute_time"], timings


def _lose_the_map(folder: Path, maps: Path, phase: str, case_id: str, run_name: str | None,
                  lag: float = 0.0) -> None:  # fmt: skip
    """Hook: the first run, once the client has written the map into DIR/maps, kills its worker
    (and the map on it, taught there); the teach that Dask then recomputes kills its worker
    too, ``lag`` seconds after the run's kill at the earliest."""
    if phase == "run" and not (folder / "run-killed").exists():
        deadline = time.monotonic() + 60
        while not list(maps.glob("*.db")) and time.monotonic() < deadline:
            time.sleep(0.1)
        (folder / "run-killed").write_text(repr(time.time()))
        os.kill(os.getpid(), signal.SIGKILL)
    if phase == "teach" and (folder / "run-killed").exists() \
            and not (folder / "teach-killed").exists():  # fmt: skip
        killed = float((folder / "run-killed").read_text())
        time.sleep(max(0.0, killed + lag - time.time()))
        (folder / "teach-killed").write_text("")
        os.kill(os.getpid(), signal.SIGKILL)


def _sweep_losing_the_map(address: str | None, folder: Path, lag: float = 0.0,
                          workers: int | None = None):  # fmt: skip
    (base,) = smoke()
    case = replace(base, runs=(Run("end"),))
    marks = folder / "marks"
    marks.mkdir(parents=True)
    hook = functools.partial(_lose_the_map, marks, folder / "out" / "maps", lag=lag)
    out = run_sweep([case], folder / "out", scheduler=address, workers=workers, hook=hook)
    assert (marks / "teach-killed").exists()  # the recomputed teach was killed
    return out


@pytest.mark.slow
def test_a_map_lost_after_its_teach_is_sent_again_from_dir(one_worker, tmp_path):
    out = _sweep_losing_the_map(one_worker.scheduler_address, tmp_path)
    (rec,) = out.records
    assert rec["status"] == "done" and rec["success"], rec["reason"]
    assert rec["attempts"] == 2  # its own worker lost once; the map's loss used no attempt
    assert out.taught == 1


@pytest.mark.slow
def test_a_restart_when_an_old_loss_times_out_keeps_the_nanny(tmp_path, monkeypatch):
    # The losses above, on run_sweep's own local cluster, the teach's kill just before the
    # cluster's lost-worker timer of the run's kill fires (Dask's default, 15 s): the nanny is
    # restarting its worker then, no worker of its name is registered. With that timer the
    # cluster closed the nanny: the new worker closed too, the run on it if it had one yet
    # (its second attempt: "worker lost twice", as once in CI, the timer there most likely
    # armed by an earlier test's loss on the same cluster), else the sweep had no worker left.
    from dask.utils import parse_timedelta

    from sim.sweep import engine

    monkeypatch.setattr(engine, "NO_WORKER_LIMIT", 30.0)  # that sweep fails in 30 s, not 300
    dask_default = dask.config.merge(*dask.config.defaults)
    timer = parse_timedelta(dask.config.get("distributed.deploy.lost-worker-timeout",
                                            config=dask_default))  # fmt: skip
    out = _sweep_losing_the_map(None, tmp_path, lag=timer - 0.1, workers=1)
    (rec,) = out.records
    assert rec["status"] == "done" and rec["success"], rec["reason"]
    assert rec["attempts"] == 2
    assert out.taught == 1
