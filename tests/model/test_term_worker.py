"""The observation term in a worker process: the same numbers, errors and warnings brought back, a
thread when the worker is gone, and no process left behind."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import mocap_gpdm.model.gpdm_objective as objective_module
from mocap_gpdm import heap
from mocap_gpdm.model import GPDM
from mocap_gpdm.model.gpdm_objective import GPDMObjective
from mocap_gpdm.model.kernels import make_kernel
from mocap_gpdm.model.term_worker import TermWorker, WorkerError

from .test_gpdm_objective import problem


@pytest.fixture
def side_by_side(rng):
    """A second-order se3 objective set to run its terms side by side, a point and its value in one process."""
    obj, x = problem("se3-se3", rng, order=2)
    value = obj(x)[0]
    obj.parallel = True
    return obj, x, value


@pytest.mark.parametrize("inducing", [0, 4])
def test_the_worker_gives_the_numbers_of_one_process(inducing, rng):
    obj, x = problem("se3-se3", rng, order=2, inducing=inducing)
    value, grad = obj(x)
    obj.parallel = True
    with obj.evaluating():
        worker = obj._term_worker
        assert worker is not None and worker.alive and worker.wait_ready(60)
        for _ in range(2):  # the data are sent once; every evaluation after it alike
            value_2, grad_2 = obj(x)
            np.testing.assert_allclose(value_2, value, rtol=1e-12)
            np.testing.assert_allclose(grad_2, grad, rtol=1e-9, atol=1e-12 * np.abs(grad).max())
    assert obj._term_worker is None and not worker.alive  # stopped with the context


@pytest.mark.skipif(heap._glibc() is None or not os.path.exists("/proc/self/environ"), reason="glibc and /proc")
def test_a_fit_in_a_borrowed_heap_gives_its_worker_the_same_heap(monkeypatch, no_heap_variables, rng):
    """On a Dask worker (its nanny set MALLOC_TRIM_THRESHOLD_) a task borrows the heap; the term
    worker it starts inherits the nanny's variable, so the fit hands it the reuse thresholds."""
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    monkeypatch.setattr(heap, "_set", lambda libc, thresholds: True)  # this process's own heap stays as it is
    obj, x = problem("se3-se3", rng, order=2)
    obj.parallel = True

    def child_heap() -> dict[str, str]:
        with obj.evaluating():
            environ = Path(f"/proc/{obj._term_worker._proc.pid}/environ").read_bytes().split(b"\0")
        pairs = (entry.decode().split("=", 1) for entry in environ if entry.startswith(b"MALLOC_"))
        return dict(pairs)

    assert child_heap() == {"MALLOC_TRIM_THRESHOLD_": "65536"}  # not borrowed: the environment's, as it is
    with heap.reusing_freed_memory(borrow=True) as borrowed:
        assert borrowed
        assert child_heap() == {"MALLOC_MMAP_THRESHOLD_": str(heap.REUSE_THRESHOLDS[0]),
                                "MALLOC_TRIM_THRESHOLD_": str(heap.REUSE_THRESHOLDS[1])}  # fmt: skip
    assert heap.borrowed_environment() == {}


def test_missing_entries_go_to_the_worker_as_column_groups(rng):
    latent = GPDM("se3").latent
    Y = rng.normal(size=(14, 4))
    observed = np.ones_like(Y, dtype=bool)
    observed[3:6, 1] = observed[9, 2:] = False
    obj = GPDMObjective(latent, Y, [0], make_kernel("se3"), make_kernel("se3"), observed=observed)
    P = 0.3 * rng.normal(size=(14, latent.param_dim))
    P[:, 0] += 1.0
    x = obj.pack(P)
    value, grad = obj(x)
    obj.parallel = True
    with obj.evaluating():
        assert obj._term_worker.wait_ready(60)
        value_2, grad_2 = obj(x)
    np.testing.assert_allclose(value_2, value, rtol=1e-12)
    np.testing.assert_allclose(grad_2, grad, rtol=1e-9, atol=1e-12 * np.abs(grad).max())


def test_a_dead_worker_leaves_the_term_to_a_thread(rng):
    obj, x = problem("se3-se3", rng, order=2, inducing=4)
    value, grad = obj(x)
    obj.parallel = True
    with obj.evaluating():
        assert obj._term_worker.wait_ready(60)
        obj._term_worker._proc.kill()
        obj._term_worker._proc.wait()
        with pytest.warns(RuntimeWarning, match="worker process (died|is not running).*runs on a thread instead"):
            value_2, grad_2 = obj(x)
        assert obj._term_worker is None
        assert obj(x)[0] == value  # the thread from now on: the numbers of one process, to the bit
    np.testing.assert_allclose(value_2, value, rtol=1e-12)
    np.testing.assert_allclose(grad_2, grad, rtol=1e-9, atol=1e-12 * np.abs(grad).max())


def test_an_interrupted_evaluation_stops_the_worker(rng):
    obj, x = problem("se3-se3", rng, order=2)
    obj.parallel = True
    with obj.evaluating():
        worker = obj._term_worker
        assert worker.wait_ready(60)

        def interrupted():
            raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            obj._observation_term_beside(obj.k_Y, obj.latent.points(obj.unpack(x)["latent"]), obj.scales,
                                         obj.noise_Y, None, interrupted)  # fmt: skip
        assert obj._term_worker is None  # its answer would be read by the wrong evaluation
        assert not worker.alive
        obj(x)  # on a thread


def test_errors_and_warnings_of_the_child_come_back():
    worker = TermWorker(np.zeros((6, 2)), None)
    try:
        kernel = make_kernel("rbf", 2)
        with pytest.raises(ValueError, match="does not fit"):  # 5 inputs for 6 rows of targets
            worker.submit(kernel, np.zeros((5, 2)), np.ones(2), 0.1, None)
            worker.result()
        X = np.arange(12.0).reshape(6, 2)
        with pytest.warns(RuntimeWarning, match="invalid value"):  # 0 × inf in the child's Y ⊙ w
            worker.submit(kernel, X, np.array([1.0, np.inf]), 0.1, None)
            term = worker.result()
        assert np.isnan(term.value)
        worker.submit(kernel, X, np.ones(2), 0.1, None)
        assert np.isfinite(worker.result().value)  # still serving after both
    finally:
        worker.close()
    assert not worker.alive
    with pytest.raises(WorkerError, match="not running"):
        worker.submit(make_kernel("rbf", 2), np.zeros((6, 2)), np.ones(2), 0.1, None)


def test_a_worker_that_cannot_start_leaves_the_term_to_a_thread(side_by_side, monkeypatch):
    def refuse(*args, **kwargs):
        raise WorkerError("could not start the worker process: refused")

    monkeypatch.setattr(objective_module, "TermWorker", refuse)
    obj, x, value = side_by_side
    with pytest.warns(RuntimeWarning, match="refused; the observation term runs on a thread"), obj.evaluating():
        assert obj._term_worker is None
        assert obj(x)[0] == value


def test_a_fit_with_parallel_terms_uses_the_worker(monkeypatch, rng):
    started = []

    class Counting(TermWorker):
        def __init__(self, *args):
            super().__init__(*args)
            started.append(self)

    monkeypatch.setattr(objective_module, "TermWorker", Counting)
    monkeypatch.setattr("mocap_gpdm.model.gpdm.PARALLEL_TERMS_FROM", 10)
    t = np.linspace(0, 4 * np.pi, 40)
    Y = np.stack([np.sin(t), np.cos(t), np.sin(2 * t)], axis=1) + 0.01 * rng.normal(size=(40, 3))
    model = GPDM("euclidean").fit(Y, max_iter=15)
    assert model.objective_.parallel and len(started) == 1 and not started[0].alive
    assert model.report_.iterations > 0


def test_a_worker_that_dies_while_starting_leaves_the_term_to_a_thread(side_by_side):
    obj, x, value = side_by_side
    with obj.evaluating():
        worker = obj._term_worker
        worker._proc.kill()
        with pytest.raises(WorkerError, match="died while starting"):
            worker.wait_ready(60)
        with pytest.warns(RuntimeWarning, match="died while starting.*runs on a thread instead"):
            assert obj(x)[0] == value
        assert obj._term_worker is None


def test_evaluations_before_the_worker_is_ready_run_on_a_thread(side_by_side):
    obj, x, value = side_by_side
    with obj.evaluating():
        worker = obj._term_worker
        assert worker.wait_ready(60)
        worker._ready.clear()  # as while it imports
        assert not worker.ready and obj(x)[0] == value  # a thread: the numbers of one process, to the bit
        worker._ready.set()
        assert worker.ready
