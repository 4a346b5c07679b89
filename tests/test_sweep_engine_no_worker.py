"""The sweep engine (sim/sweep/engine.py) when the cluster is left without any worker: the
sweep gives up after ``NO_WORKER_LIMIT`` seconds with a record for every run, and nothing sent
or awaited again after that keeps it waiting (real one-worker Dask ``LocalCluster``s, as in
tests/test_sweep_engine.py, whose cluster helper these share; hooks pickled by value).
"""

from __future__ import annotations

import functools
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("distributed")

import cloudpickle
from test_sweep_engine import _local_cluster

from sim.sweep import store
from sim.sweep.cases import code_version
from sim.sweep.engine import SweepProgress, run_sweep
from sim.sweep.suites import smoke

cloudpickle.register_pickle_by_value(sys.modules[__name__])


def _teach_slowly(marker: Path, phase: str, case_id: str, run_name: str | None) -> None:
    """Hook: the teach says it started, then takes its time."""
    if phase == "teach":
        marker.write_text("")
        time.sleep(60)


@pytest.mark.slow
def test_a_cluster_left_without_workers_ends_the_sweep(tmp_path, monkeypatch):
    from sim.sweep import engine

    monkeypatch.setattr(engine, "NO_WORKER_LIMIT", 5.0)
    marker = tmp_path / "teaching"
    stack, c = _local_cluster(1)
    with stack:
        def close_every_worker() -> None:  # as a nanny that closes instead of restarting
            deadline = time.monotonic() + 120
            while not marker.exists() and time.monotonic() < deadline:
                time.sleep(0.1)
            c.scale(0)

        thread = threading.Thread(target=close_every_worker, daemon=True)
        thread.start()
        out = run_sweep(smoke(), tmp_path / "out", scheduler=c.scheduler_address,
                        hook=functools.partial(_teach_slowly, marker))  # fmt: skip
        thread.join(5)
    assert marker.exists()
    assert [r["status"] for r in out.records] == ["error", "error"]
    # ended by the missing workers (a teach that finished, or was lost, would say otherwise)
    assert all(r["reason"] == "teach failed: no worker for 5 s" for r in out.records)


def _die_teaching(marker: Path, phase: str, case_id: str, run_name: str | None) -> None:
    """Hook: the teach says which worker runs it, then kills that worker's process."""
    if phase == "teach":
        from distributed import get_worker

        marker.write_text(get_worker().address)
        os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.slow
@pytest.mark.timeout(120)  # the old engine waited for ever: fail with the stacks instead
def test_a_task_sent_again_after_the_sweep_gave_up_is_cancelled_at_once(tmp_path, monkeypatch):
    # The teach's worker dies and the cluster has no worker left; the client is still handling
    # the teach's loss (held here until the watchdog gives up, as a handler waiting on Dask
    # can be) when every pending task is cancelled. The loss sends the group again: a teach
    # and runs submitted after the cancel, that no worker would ever run.
    from sim.sweep import engine

    monkeypatch.setattr(engine, "NO_WORKER_LIMIT", 3.0)
    handle_teach = engine._Sweep.handle_teach

    def after_the_sweep_gave_up(self, fut, task, late):
        deadline = time.monotonic() + 60
        while self.abandoned is None and time.monotonic() < deadline:
            time.sleep(0.1)
        handle_teach(self, fut, task, late)

    monkeypatch.setattr(engine._Sweep, "handle_teach", after_the_sweep_gave_up)
    marker = tmp_path / "teaching"
    stack, c = _local_cluster(1)
    with stack:
        def close_every_worker() -> None:  # once the killed worker is gone (its teach lost)
            deadline = time.monotonic() + 120
            while not marker.exists() and time.monotonic() < deadline:
                time.sleep(0.1)
            while marker.read_text() in c.scheduler.workers and time.monotonic() < deadline:
                time.sleep(0.1)
            c.scale(0)  # its nanny closes rather than restart it

        thread = threading.Thread(target=close_every_worker, daemon=True)
        thread.start()
        out = run_sweep(smoke(), tmp_path / "out", scheduler=c.scheduler_address,
                        hook=functools.partial(_die_teaching, marker))  # fmt: skip
        thread.join(5)
    assert [r["status"] for r in out.records] == ["error", "error"]
    assert all(r["reason"] == "teach failed: no worker for 3 s" for r in out.records)
    assert all(r["attempts"] == 2 for r in out.records)  # the teach sent again, then cancelled


def _runs_raise(phase: str, case_id: str, run_name: str | None) -> None:
    """Hook: every run fails at once (a record all the same, and no real repeat)."""
    if phase == "run":
        raise ValueError("quick")


@pytest.mark.slow
@pytest.mark.timeout(120)  # the old engine waited for ever: fail with the stacks instead
def test_a_result_lost_before_the_client_handled_it_is_awaited_again(tmp_path, monkeypatch):
    # A run finishes (its future done, handed over by as_completed), then the last worker, with
    # its record, is gone before the client handles it (busy with the other run's record here,
    # in the progress callback). Dask turns the future 'lost' and would compute it again: the
    # old handler took that for a failure and waited in fut.exception() for a worker that never
    # came, the task no longer tracked, so the watchdog could not cancel it.
    from sim.sweep import engine
    from sim.sweep.cases import case_key
    from sim.sweep.tasks import TaughtMap

    monkeypatch.setattr(engine, "NO_WORKER_LIMIT", 3.0)
    (case,) = smoke()
    ckey = case_key(case, code_version())
    maps = tmp_path / "maps"
    maps.mkdir()  # a map on file: no teach (the runs raise before they would read it)
    taught = TaughtMap(case.id, b"not a map", (((0.0, 0.0), (1.0, 0.0)),), 2, 0, 1.0, 0.1, "x")
    store.atomic_write(maps / f"{ckey}.db", taught.map_bytes)
    store.write_json(maps / f"{ckey}.json", taught.sidecar())
    seen: dict[str, float] = {}
    stack, c = _local_cluster(1)
    with stack:
        def close_every_worker(p: SweepProgress) -> None:  # after the first record
            if p.done != 1:
                return
            other = next(r.name for r in case.runs if p.last != f"{case.id}/{r.name}")
            seen["other"], t0 = other, time.monotonic()
            while time.monotonic() - t0 < 30 and not any(
                    k.startswith(f"run-{case.id}-{other}-") and ts.state == "memory"
                    for k, ts in list(c.scheduler.tasks.items())):  # fmt: skip
                time.sleep(0.05)
            seen["finished"] = time.monotonic() - t0 < 30  # the other run is done, on the worker
            c.scale(0)  # its nanny closes rather than restart it
            while c.scheduler.workers and time.monotonic() - t0 < 60:
                time.sleep(0.05)
            time.sleep(0.5)  # the client learns its result is lost

        out = run_sweep([case], tmp_path, scheduler=c.scheduler_address, hook=_runs_raise,
                        progress=close_every_worker)  # fmt: skip
    assert seen["finished"]
    recs = {r["run"]: r for r in out.records}
    assert set(recs) == {r.name for r in case.runs}  # every run has its record
    assert all(r["status"] == "error" and r["attempts"] == 1 for r in recs.values())
    other = seen["other"]
    assert recs[other]["reason"] == "no worker for 3 s"  # awaited again, then given up
    (first,) = set(recs) - {other}
    assert recs[first]["reason"] == "ValueError: quick"
