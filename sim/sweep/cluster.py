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
    config = {"distributed.scheduler.allowed-failures": 0,
              "distributed.scheduler.worker-saturation": 1.0}  # fmt: skip
    with dask.config.set(config), LocalCluster(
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
    """Dask's own timings of a finished task: ``compute_time`` [s] (the compute interval
    the worker reports), ``transfer_time`` [s] (fetching its inputs, the map, from other
    workers) and ``overhead`` [s]: the time the scheduler had it assigned to a worker
    (processing -> memory, the scheduler's clock) less ``compute_time`` and less the time it
    waited on the worker before it started, but for the transfer (:func:`worker_queue_time`;
    durations on the worker's clock): the message to the worker, the transfer, deserialising,
    and the report back. Every figure is a duration on one clock. None where Dask no longer
    has them.
    """
    out: dict[str, float | None] = {"overhead": None, "transfer_time": None,
                                    "compute_time": None}  # fmt: skip
    try:
        story = client.sync(client.scheduler.get_story, keys_or_stimuli=[key])
        stream = client.sync(client.scheduler.get_task_stream, count=64)
    except Exception:
        return out
    t_proc = t_mem = None
    for t in story:
        if t[0] != key:
            continue
        if t[2] == "processing":
            t_proc = t[-1]
        elif t[1] == "processing" and t[2] == "memory":
            t_mem = t[-1]
    entry = next((r for r in reversed(stream) if r.get("key") == key), None)
    if entry is None:
        return out
    spans = entry.get("startstops") or ()
    compute = sum(s["stop"] - s["start"] for s in spans if s.get("action") == "compute")
    out["compute_time"] = compute
    out["transfer_time"] = sum(s["stop"] - s["start"] for s in spans
                               if s.get("action") == "transfer")  # fmt: skip
    queued = worker_queue_time(client, entry.get("worker"), key)
    if t_proc is not None and t_mem is not None and queued is not None:
        # the wait on the worker holds the transfer: that one counts as overhead
        out["overhead"] = max(0.0, t_mem - t_proc - compute - queued + out["transfer_time"])
    return out


def worker_queue_time(client, worker: str | None, key: str) -> float | None:
    """How long the task ``key`` waited on ``worker`` before it started [s]: from its arrival
    (the worker's last ``compute-task`` for it) to ``executing``, on the worker's clock (its
    transitions log), the fetch of its inputs included. A task with dependencies is handed to
    a worker as soon as they exist, a busy one too (``worker-saturation`` queues only tasks
    without dependencies on the scheduler), so a run whose map has just been taught can wait
    there behind another run, for its thread and for the fetch of its map (a worker running a
    task serves its event loop slowly). None where the worker is gone or no longer has the
    log."""
    if worker is None:
        return None

    def story(dask_worker):  # local: pickled by value, runs without topo-nav
        return [(t[1], t[2] if len(t) >= 6 else None, t[-1])
                for t in dask_worker.state.story(key) if t[0] == key]

    try:
        steps = client.run(story, workers=[worker])[worker]
    except Exception:
        return None
    arrived = queued = None
    for first, finish, when in steps:  # (event or start state, end state or None, time)
        if first == "compute-task":
            arrived = when
        elif finish == "executing" and arrived is not None:  # the last start counts
            queued = when - arrived
    return None if queued is None else max(0.0, queued)  # None: the log lost its start
