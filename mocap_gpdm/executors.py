"""Where independent jobs run: this machine's processes or a Dask cluster (DESIGN.md §11).

:func:`run_jobs` runs one function over many argument tuples on the executor that
``scheduler`` names and hands every result (or failure) to a callback as it arrives:

* ``"processes"``: a :class:`concurrent.futures.ProcessPoolExecutor` of ``jobs`` workers;
* ``"dask"``: a ``distributed.LocalCluster`` of ``jobs`` worker processes with one thread
  each (Dask's nannies start their workers with one BLAS thread), whose heaps keep freed
  memory for reuse and which run without Dask's profiler (:data:`LOCAL_CLUSTER_CONFIG`);
* ``"tcp://HOST:PORT"`` (any address ``distributed.Client`` takes): an existing Dask
  scheduler, e.g. one that ``dask-jobqueue`` started on a SLURM cluster; its workers keep
  their heap settings between tasks, and a task reuses the memory it frees until it ends
  (:func:`_in_band`).

Dask is optional (``pip install "mocap-gpdm[dask]"`` installs ``distributed``); without it
the two Dask schedulers are a clear error that says how to install it.

A worker that dies (a segfault, the out-of-memory killer) fails only the jobs it held:

* in the process pool, every job runs in a window of at most two per worker submitted
  at a time, so when the pool breaks (:class:`~concurrent.futures.process.BrokenProcessPool`)
  the jobs in flight are known; each of them is run again alone in a fresh process,
  which tells the one that kills its process from those that were only next to it, and
  the others go on in a new pool;
* on Dask, where jobs run in tasks of a few (:func:`dask_batch`), the scheduler
  reschedules a lost worker's task and gives up on it after
  ``distributed.scheduler.allowed-failures`` deaths (``KilledWorker``); the jobs of the
  tasks it gave up on run again one at a time, so that only one that kills its workers
  alone fails.

Either way the job is reported as failed with what happened, and the others finish.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from .errors import InputError
from .heap import REUSE_THRESHOLDS, reusing_freed_memory

__all__ = [
    "DASK_INSTALL",
    "LOCAL_CLUSTER_CONFIG",
    "SCHEDULERS",
    "WorkerLost",
    "check_scheduler",
    "dask_batch",
    "executor",
    "run_jobs",
]

#: The named schedulers (besides a scheduler address such as ``tcp://HOST:PORT``).
SCHEDULERS = ("processes", "dask")
#: What to install for the Dask schedulers.
DASK_INSTALL = 'pip install "mocap-gpdm[dask]"  (or: pip install distributed)'
_ADDRESS_PREFIXES = ("tcp://", "tls://", "ucx://", "inproc://", "ws://", "wss://")
#: Dask settings of the local cluster: its workers keep freed memory for reuse, as this
#: package's own worker processes do (:mod:`~mocap_gpdm.heap`). Dask's nannies otherwise start
#: them with ``MALLOC_TRIM_THRESHOLD_=65536``, which hands freed memory back to the system at
#: once and, being set, turns off glibc's adaptive mmap threshold: every array of more than
#: 128 KiB is then a fresh mapping whose pages fault in again. A conversion ran 10-15 % slower
#: so (BVH -> MCAP, 200 files: 21.8 against 19.0 ms per file in one process started with and
#: without it). A variable the user's environment sets wins; a scheduler address's workers
#: keep their own settings between tasks, and each task borrows the heap (:func:`_in_band`).
#:
#: Its workers also run without Dask's statistical profiler, which samples the task thread's
#: stack every 10 ms for the dashboard's profile page: on two cores, BVH -> Parquet of 200 files
#: on two workers took 0.96× the time without it (median ratio of six interleaved rounds,
#: 0.86-0.98, every round faster; the workers' CPU time 0.93×). A user's own cluster keeps its
#: settings.
LOCAL_CLUSTER_CONFIG = {
    "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_": REUSE_THRESHOLDS[0],
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": REUSE_THRESHOLDS[1],
    "distributed.worker.profile.enabled": False,
}


class WorkerLost(RuntimeError):
    """The worker process running a job died (a crash or the out-of-memory killer), the job with it."""


def check_scheduler(scheduler: str) -> str:
    """``scheduler`` if it names one (:data:`SCHEDULERS` or a scheduler address); a clear error otherwise."""
    text = str(scheduler)
    if text in SCHEDULERS or (text.startswith(_ADDRESS_PREFIXES) and len(text.split("://", 1)[1]) > 0):
        return text
    raise InputError(f"scheduler: expected processes, dask or a scheduler address such as tcp://HOST:8786, "
                     f"got {text!r}")  # fmt: skip


def _distributed():
    try:
        import distributed
    except ImportError:
        raise InputError(f"the Dask schedulers need the optional package distributed: {DASK_INSTALL}") from None
    return distributed


@contextmanager
def executor(scheduler: str, jobs: int, *, initializer: Callable[[], None] | None = None) -> Iterator[Executor]:
    """A :class:`concurrent.futures.Executor` on ``scheduler`` (module docstring), shut down on exit.

    ``jobs``: the workers of the process pool or of the local Dask cluster (an address's
    cluster has its own). ``initializer``: run in each process-pool worker first.
    """
    scheduler = check_scheduler(scheduler)
    if scheduler == "processes":
        with ProcessPoolExecutor(max_workers=max(1, int(jobs)), initializer=initializer) as pool:
            yield pool
        return
    distributed = _distributed()
    cluster = None
    try:
        if scheduler == "dask":
            import dask

            with dask.config.set(LOCAL_CLUSTER_CONFIG):  # read when the nannies are made
                cluster = distributed.LocalCluster(n_workers=max(1, int(jobs)), threads_per_worker=1, processes=True,
                                                   dashboard_address=":0", silence_logs=40)  # fmt: skip
            client = distributed.Client(cluster)
        else:
            try:
                client = distributed.Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise InputError(f"scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            yield client.get_executor()
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def run_jobs(
    fn: Callable[..., Any],
    jobs_args: Sequence[tuple[Any, ...]],
    on_done: Callable[[int, Any, BaseException | None], None],
    *,
    scheduler: str = "processes",
    jobs: int | None = None,
    initializer: Callable[[], None] | None = None,
) -> None:
    """Run ``fn(*args)`` for every tuple of ``jobs_args`` and call ``on_done(i, result, error)`` as each ends.

    ``error`` is None for a job that returned, the exception it raised otherwise
    (:class:`WorkerLost` when its worker died, ``KilledWorker`` on Dask). ``fn`` must be
    importable by the workers (a module-level function). ``jobs``: worker processes
    (default: the machine's cores).
    """
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    todo = list(range(len(jobs_args)))
    if not todo:
        return
    if scheduler == "processes":
        _run_in_processes(fn, jobs_args, todo, on_done, jobs, initializer)
        return
    with executor(scheduler, jobs) as ex:
        _run_on_dask(ex, fn, jobs_args, todo, on_done, batch=dask_batch(len(todo), jobs))


#: How often a Dask job is submitted again after an error of the cluster's own (not the job's, not KilledWorker).
DASK_RESUBMISSIONS = 2


#: Largest number of jobs in one Dask task (see :func:`dask_batch`).
DASK_MAX_BATCH = 16


def dask_batch(n_jobs: int, workers: int) -> int:
    """How many jobs go into one Dask task: about eight tasks per worker, at most :data:`DASK_MAX_BATCH`.

    A Dask task costs the scheduler and the worker about a millisecond, as much as a
    small job itself; batches keep that off each job, and eight of them per worker keep
    the workers' loads even.
    """
    return max(1, min(DASK_MAX_BATCH, int(n_jobs) // (8 * max(1, int(workers)))))


def _run_on_dask(ex: Executor, fn, jobs_args, todo: list[int], on_done, batch: int = 1) -> None:
    """Dask: the jobs run in tasks of ``batch`` jobs, whose own errors come back in-band
    (:func:`_in_band`), so that an exception a task's future raises is the cluster's.
    ``KilledWorker`` (the scheduler gave up after the task's workers died) makes its jobs
    suspects: a job queued on the same worker as the one that kills it, or in its task,
    gets it too, so the suspects run again one at a time at the end, and only one that
    still kills its workers alone fails. Any other error of the cluster (a result lost
    with a worker that died) submits the task again, up to :data:`DASK_RESUBMISSIONS` times."""
    groups = [todo[k : k + batch] for k in range(0, len(todo), max(1, batch))]
    tries = dict.fromkeys(range(len(groups)), 0)
    suspects: list[int] = []

    def submit(g: int) -> Future:
        return ex.submit(_in_band, fn, [jobs_args[i] for i in groups[g]], pure=False)

    futures = {submit(g): g for g in range(len(groups))}
    while futures:
        done, _ = wait(futures, return_when=FIRST_COMPLETED)
        for fut in done:
            g = futures.pop(fut)
            error = fut.exception()
            if error is None:
                for i, (result, job_error) in zip(groups[g], fut.result(), strict=True):
                    on_done(i, result, job_error)
            elif type(error).__name__ == "KilledWorker":
                suspects += groups[g]
            elif tries[g] >= DASK_RESUBMISSIONS:
                for i in groups[g]:
                    on_done(i, None, error)
            else:
                tries[g] += 1
                futures[submit(g)] = g
    for i in sorted(suspects):  # alone on the cluster now
        fut = ex.submit(_in_band, fn, [jobs_args[i]], pure=False)
        error = fut.exception()
        if error is None:
            on_done(i, *fut.result()[0])
        else:
            on_done(i, None, WorkerLost(f"its workers died running it ({type(error).__name__}: {error})"))


def _in_band(fn: Callable[..., Any], jobs_args: Sequence[tuple[Any, ...]]) -> list[tuple[Any, BaseException | None]]:
    """Per job ``(fn(*args), None)``, or ``(None, the exception it raised)``: the jobs' errors as results.

    The task borrows the worker's heap (:func:`~mocap_gpdm.heap.reusing_freed_memory` with
    ``borrow=True``): its jobs reuse the memory they free, and at its end the memory goes
    back and the worker's own thresholds (its nanny's ``MALLOC_TRIM_THRESHOLD_``) return.
    """
    out: list[tuple[Any, BaseException | None]] = []
    with reusing_freed_memory(borrow=True):
        for args in jobs_args:
            try:
                out.append((fn(*args), None))
            except Exception as exc:  # noqa: BLE001 - returned to the caller, who reports it for this job
                out.append((None, exc))
    return out


def _run_in_processes(fn, jobs_args, todo: list[int], on_done, jobs: int, initializer) -> None:
    """The process pool with a window of two jobs per worker in flight; a broken pool's jobs rerun alone.

    The second job of a worker waits in the pool's queue, so that the worker starts it while
    this process records the first one's result (with one, the worker idled meanwhile).
    """
    window = 2 * jobs
    queue = list(reversed(todo))
    while queue:
        in_flight: dict[Future, int] = {}
        broken: list[int] = []
        with ProcessPoolExecutor(max_workers=min(jobs, len(queue)), initializer=initializer) as pool:
            while queue or in_flight:
                while queue and len(in_flight) < window:
                    i = queue.pop()
                    in_flight[pool.submit(fn, *jobs_args[i])] = i
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = in_flight.pop(fut)
                    error = fut.exception()
                    if isinstance(error, BrokenProcessPool):
                        broken.append(i)
                    else:
                        on_done(i, None if error is not None else fut.result(), error)
                if broken:  # the pool is gone: the rest of the window broke with it
                    broken += [in_flight[f] for f in in_flight]
                    break
        for i in sorted(broken):  # alone in a fresh process: a job that kills it again is the culprit
            with ProcessPoolExecutor(max_workers=1, initializer=initializer) as single:
                fut = single.submit(fn, *jobs_args[i])
                try:
                    on_done(i, fut.result(), None)
                except BrokenProcessPool:
                    on_done(i, None, WorkerLost("its worker process died (a crash, or killed for memory)"))
                except Exception as exc:  # noqa: BLE001 - the job's own error, reported for it
                    on_done(i, None, exc)
