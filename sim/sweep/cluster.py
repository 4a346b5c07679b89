"""The Dask cluster of a sweep: a local one, or a running one by address, prepared alike.

:func:`connect` yields a client: of the scheduler given (or of Dask's ``DASK_SCHEDULER_ADDRESS``
/ ``scheduler-address`` configuration, :func:`scheduler_address`), else of a new
``LocalCluster`` of single-threaded worker processes, one per core (:func:`default_workers`),
every port on 127.0.0.1, Dask's own retries off (the engine retries a lost task once itself).
Either way :func:`prepare` checks that every worker runs the client's code
(:func:`check_versions`, else :class:`~topo_nav.errors.InputError`) and puts OpenCV and the
BLAS on one thread in every worker (:class:`SingleThreaded`), checking that it took.
"""

from __future__ import annotations

import contextlib
import os
import signal
from typing import Any

from distributed import WorkerPlugin

from topo_nav.errors import InputError

#: Environment of every worker: one thread for OpenMP, OpenBLAS and MKL.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

#: Dask configuration of the local cluster. Dask's own retries off (the engine retries a lost
#: task once itself). ``lost-worker-timeout``: a ``LocalCluster`` arms a timer for each worker
#: it loses (Dask's default 15 s) and, when it fires, closes that worker's nanny for good if no
#: worker of that name is registered at that instant. It does not check that the loss was
#: recent: a timer from an earlier loss that fires while the nanny is restarting its worker
#: after a later one closes the nanny, and the new worker with it, running task and all
#: (a sweep's run charged a loss it did not cause, "worker lost twice", or no worker left at
#: all). The nannies restart their workers themselves: the cluster never closes one.
LOCAL_CONFIG = {"distributed.scheduler.allowed-failures": 0,
                "distributed.scheduler.worker-saturation": 1.0,
                "distributed.deploy.lost-worker-timeout": "36500 days"}  # fmt: skip


class SingleThreaded(WorkerPlugin):
    """A Dask ``WorkerPlugin``: OpenCV and the BLAS on one thread in every worker (set again
    on each restarted worker)."""

    name = "topo-nav-single-threaded"
    idempotent = True

    def setup(self, worker: Any) -> None:
        os.environ.update(THREAD_ENV)
        import cv2

        cv2.setNumThreads(1)


def worker_threads() -> dict:
    import cv2

    return {"cv2": cv2.getNumThreads(), **{k: os.environ.get(k) for k in THREAD_ENV}}


def scheduler_address(scheduler: str | None) -> str | None:
    """``scheduler``, else Dask's ``scheduler-address`` configuration (set by
    ``DASK_SCHEDULER_ADDRESS``), else None (a local cluster)."""
    if scheduler:
        return scheduler
    import dask

    return dask.config.get("scheduler-address", None) or None


def default_workers() -> int:
    """One worker per core this process may run on (``os.sched_getaffinity``, else
    ``os.cpu_count()``)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def connect(scheduler: str | None, workers: int | None, version: str):
    """A client of the given scheduler, or of a new local cluster (closed after), prepared
    (:func:`prepare`)."""
    import dask
    from distributed import Client, LocalCluster

    address = scheduler_address(scheduler)
    if address is not None:
        with Client(address, set_as_default=False) as client:
            prepare(client, version)
            yield client
        return
    n = workers or default_workers()
    with dask.config.set(LOCAL_CONFIG), LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address="127.0.0.1:0", env=dict(THREAD_ENV),
    ) as cluster, Client(cluster, set_as_default=False) as client:  # fmt: skip
        prepare(client, version)
        yield client


def worker_versions(client) -> dict[str, str | None]:
    """The code version every worker runs (None: it cannot import topo-nav's ``sim``)."""

    def version() -> str | None:  # local: pickled by value, so it runs without topo-nav
        try:
            from sim.sweep.cases import code_version
        except ImportError:
            return None
        return code_version()

    return client.run(version)


def check_versions(versions: dict[str, str | None], mine: str) -> None:
    """Raise :class:`InputError` naming every worker whose code version is not ``mine``."""
    wrong = {w: v for w, v in sorted(versions.items()) if v != mine}
    if wrong:
        each = "; ".join(f"{w}: " + ("topo-nav not installed" if v is None else f"code {v}")
                         for w, v in wrong.items())  # fmt: skip
        raise InputError(f"expected every Dask worker to run this topo-nav (code {mine}), got "
                         f"{each}; install the same topo-nav on the workers")


def prepare(client, version: str) -> None:
    """Check that every worker runs this code (:func:`check_versions`); OpenCV and BLAS on one
    thread in every worker, and check that it took."""
    check_versions(worker_versions(client), version)
    # the scheduler's task stream (Dask's per-task timings, see task_timings) records from
    # its first use on
    client.sync(client.scheduler.get_task_stream_index)
    client.register_plugin(SingleThreaded(), name=SingleThreaded.name)
    threads = client.run(worker_threads)
    wrong = {w: t for w, t in threads.items() if t["cv2"] != 1}
    if wrong:
        raise RuntimeError(f"OpenCV did not take one thread on the workers: {wrong}")


async def end_process() -> None:
    """Run on a worker (``Client.run(..., wait=False)``, which takes a coroutine function): end
    its process at once, a task's hung thread and all. Its nanny, seeing a worker die, starts a
    new one (a worker without a nanny is gone)."""
    os.kill(os.getpid(), signal.SIGKILL)


def task_timings(client, key: str) -> dict:
    """Dask's own timings of a finished task, each a duration on one machine's clock:
    ``compute_time`` [s] (the compute interval the worker reports), ``transfer_time`` [s]
    (fetching its inputs, the map, from other workers) and ``overhead`` [s]: on the worker
    that ran it, the time from its start (``executing``) to its result stored (``memory``)
    beyond ``compute_time`` (deserialising the task, storing the result), plus the transfer
    (:func:`worker_spans`). What it waited on workers before it started is not overhead: Dask
    hands a task with dependencies to a worker as soon as they exist, busy or not, and may
    move it to another later (work stealing), so the scheduler's ``processing`` interval
    holds minutes of queueing in a sweep of many maps. The scheduler's messages (a few ms on
    one machine) are not in it either. None where Dask no longer has them.
    """
    out: dict[str, float | None] = {"overhead": None, "transfer_time": None,
                                    "compute_time": None}  # fmt: skip
    try:
        stream = client.sync(client.scheduler.get_task_stream, count=64)
    except Exception:
        return out
    entry = next((r for r in reversed(stream) if r.get("key") == key), None)
    if entry is None:
        return out
    spans = entry.get("startstops") or ()
    compute = sum(s["stop"] - s["start"] for s in spans if s.get("action") == "compute")
    out["compute_time"] = compute
    out["transfer_time"] = sum(s["stop"] - s["start"] for s in spans
                               if s.get("action") == "transfer")  # fmt: skip
    times = worker_spans(client, entry.get("worker"), key)
    if times is not None:
        out["overhead"] = max(0.0, times[1] - compute) + out["transfer_time"]
    return out


def worker_spans(client, worker: str | None, key: str) -> tuple[float, float] | None:
    """``(waited, executed)`` [s] of the task ``key`` on ``worker``, from the worker's own
    transitions log (its clock): from its arrival there (the last ``compute-task``) to
    ``executing``, its thread and the fetch of its inputs awaited (a worker busy with a run
    serves its event loop slowly: generalize's office in dim light waited 41 s there for a
    17 ms transfer), and from ``executing`` to ``memory``. None where the worker is gone or
    its log no longer holds the task."""
    if worker is None:
        return None

    def story(dask_worker):  # local: pickled by value, runs without topo-nav
        return [(t[1], t[2] if len(t) >= 6 else None, t[-1])
                for t in dask_worker.state.story(key) if t[0] == key]

    try:
        steps = client.run(story, workers=[worker])[worker]
    except Exception:
        return None
    arrived = started = done = None
    for first, finish, when in steps:  # (event or start state, end state or None, time)
        if first == "compute-task":
            arrived, started, done = when, None, None
        elif finish == "executing":
            started = when
        elif first == "executing" and finish == "memory":
            done = when
    if arrived is None or started is None or done is None:
        return None
    return max(0.0, started - arrived), max(0.0, done - started)
