"""Where jobs run (``mocap_gpdm.executors``): the process pool with a worker that dies, a local Dask
cluster, a scheduler address, and clear errors."""

from __future__ import annotations

import builtins

import pytest

from mocap_gpdm.errors import InputError
from mocap_gpdm.executors import DASK_MAX_BATCH, WorkerLost, check_scheduler, dask_batch, run_jobs
from mocap_gpdm.heap import REUSE_THRESHOLDS, _glibc
from tests.conftest import heap_variables
from tests.jobs_for_tests import environment_and_dask_setting, page_faults_of_freed_arrays, square_or_die


def _collect(args, **kwargs):
    out = {}
    run_jobs(square_or_die, args, lambda i, r, e: out.__setitem__(i, (r, e)), **kwargs)
    return out


def test_a_worker_that_dies_fails_only_its_job():
    args = [(x, 5) for x in range(12)]
    out = _collect(args, jobs=2)
    assert sorted(out) == list(range(12))
    for i, (result, error) in out.items():
        if i == 5:
            assert result is None and isinstance(error, WorkerLost) and "died" in str(error)
        else:
            assert error is None and result == i * i


def test_a_jobs_own_error_is_its_result():
    out = _collect([(3,), (-1,), (4,)], jobs=2)
    assert out[0] == (9, None) and out[2] == (16, None)
    assert isinstance(out[1][1], ValueError) and "negative" in str(out[1][1])


@pytest.mark.parametrize("bad", ["thread", "tcp://", "dask://x", ""])
def test_unknown_schedulers_are_clear_errors(bad):
    with pytest.raises(InputError, match="expected processes, dask or a scheduler address"):
        check_scheduler(bad)
    assert check_scheduler("tcp://127.0.0.1:8786") == "tcp://127.0.0.1:8786"


def test_without_distributed_the_dask_schedulers_say_how_to_install_it(monkeypatch):
    real_import = builtins.__import__

    def no_distributed(name, *args, **kwargs):
        if name == "distributed" or name.startswith("distributed."):
            raise ImportError("No module named 'distributed'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_distributed)
    with pytest.raises(InputError, match=r'pip install "mocap-gpdm\[dask\]"'):
        _collect([(1,)], scheduler="dask")


@pytest.fixture(scope="module")
def dask_cluster():
    """A local Dask cluster of two single-threaded worker processes, shared by the module's tests, with
    Dask's own worker settings (the nannies set their variables in this process too: an earlier
    module's cluster leaves them for the workers here to inherit, which the module clears meanwhile)."""
    distributed = pytest.importorskip("distributed", reason="the optional [dask] extra is not installed")
    import dask

    # give up on a job after 2 deaths, not 4, and on a dead worker's results after 5 s, not 30: faster
    quick = {"distributed.scheduler.allowed-failures": 1, "distributed.comm.timeouts.connect": "5s"}
    with pytest.MonkeyPatch.context() as mp, dask.config.set(quick):
        for name in heap_variables():
            mp.delenv(name)
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                           silence_logs=40)  # fmt: skip
        yield cluster
        cluster.close()


def test_jobs_run_on_a_dask_scheduler_and_a_lost_worker_fails_only_its_job(dask_cluster):
    out = _collect([(x, 3) for x in range(6)], scheduler=dask_cluster.scheduler_address)
    assert {i: r for i, (r, e) in out.items() if e is None} == {i: i * i for i in range(6) if i != 3}
    assert isinstance(out[3][1], WorkerLost) and "KilledWorker" in str(out[3][1])  # alone, it killed them again


def test_dask_batches_jobs_and_a_lost_worker_still_fails_only_its_job(dask_cluster):
    """40 jobs on two workers: tasks of two; the job that kills its worker does not take its task's partner."""
    assert dask_batch(40, 2) == 2 and dask_batch(5, 2) == 1 and dask_batch(10**6, 2) == DASK_MAX_BATCH
    out = _collect([(x, 7) for x in range(40)] + [(-1,)], scheduler=dask_cluster.scheduler_address, jobs=2)
    assert {i: r for i, (r, e) in out.items() if e is None} == {i: i * i for i in range(40) if i != 7}
    assert isinstance(out[7][1], WorkerLost)
    assert isinstance(out[40][1], ValueError) and "negative" in str(out[40][1])  # the job's own error, in-band


@pytest.mark.skipif(_glibc() is None, reason="the heap settings are glibc's (Linux)")
def test_a_task_borrows_a_dask_workers_heap_and_gives_it_back(dask_cluster):
    """The module's cluster has Dask's own worker settings (the nannies' MALLOC_TRIM_THRESHOLD_=65536):
    freed arrays fault in again outside our tasks, and are reused inside them."""
    import distributed

    pages = 8 * 1_000_000 // 4096
    out = {}
    run_jobs(page_faults_of_freed_arrays, [()] * 2, lambda i, r, e: out.__setitem__(i, (r, e)),
             scheduler=dask_cluster.scheduler_address, jobs=2)  # fmt: skip
    assert all(e is None and r < pages // 10 for r, e in out.values()), out
    with distributed.Client(dask_cluster.scheduler_address, timeout="10s") as client:
        outside = client.run(page_faults_of_freed_arrays)  # on every worker, after the tasks
    assert all(faults > 10 * pages for faults in outside.values()), outside


def test_a_local_dask_cluster_starts_and_stops_for_the_jobs(monkeypatch):
    pytest.importorskip("distributed", reason="the optional [dask] extra is not installed")
    # as in a fresh command: the module's own cluster has set the nannies' variable in this process
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    out = _collect([(x,) for x in range(4)], scheduler="dask", jobs=2)
    assert out == {i: (i * i, None) for i in range(4)}
    # its workers keep freed memory for reuse, not the nannies' trimming (10-15 % of a conversion's time),
    # and run without the profiler a plain Dask worker runs (4 % of a conversion's time on two cores)
    settings = {}
    run_jobs(environment_and_dask_setting, [("MALLOC_TRIM_THRESHOLD_", "distributed.worker.profile.enabled")] * 2,
             lambda i, r, e: settings.__setitem__(i, (r, e)), scheduler="dask", jobs=2)  # fmt: skip
    assert settings == {i: ((str(REUSE_THRESHOLDS[1]), False), None) for i in range(2)}
