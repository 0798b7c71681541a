"""The GPDM objective's observation term in a child process, beside the dynamics term in this one.

The two GP terms of the objective (:mod:`~mocap_gpdm.model.gpdm_objective`) are independent
until their gradients meet on the latents. On two threads of one process they run side by
side only while both are inside GIL-free BLAS and LAPACK calls; the Python between those
calls takes turns on the GIL. In a child process the observation term has an interpreter of
its own: at N = 1000 (se3, second-order dynamics) the sparse objective (M = 200) took 1.2-1.3×
and the exact one 1.1× as long on two threads as with this worker (interleaved rounds in one
process; ``scripts/bench_gpdm.py`` measures it as a fit runs it). The worker takes the
observation term, the heavier one (D = 96 columns against dof = 6): this process keeps the
dynamics term and the work around both, and handing the worker the dynamics term instead was
5 % slower.

The child is a fresh interpreter running :func:`main`: not a fork (this process has BLAS and
other threads, which a fork would copy in whatever state they are in), nor multiprocessing's
spawn (which imports the user's main script again, and runs it where it has no
``if __name__ == "__main__"`` guard). It runs BLAS on one thread, keeps freed memory for reuse
(:func:`~mocap_gpdm.heap.reuse_freed_memory`; inside a task on a Dask worker, whose nanny set
the heap, as the task does: :func:`~mocap_gpdm.heap.borrowed_environment`) and ignores Ctrl-C (the
parent stops it). Requests and answers are pickled on its stdin and stdout, between two
processes of this package and nothing else: the observations once (answered by "ready", on
a thread of the parent, which evaluates on a thread meanwhile: the child takes about half a
second to import numpy and scipy), then per evaluation the kernel, the latent points
(N × point_dim), the scales, the noise and the inducing inputs, and back the
:class:`~mocap_gpdm.model.gp_term.GPTerm` and any warnings it raised.

:class:`TermWorker` is the parent's end. When the child cannot start, or dies, the objective
says so once (``RuntimeWarning``) and evaluates the term on a thread instead
(:meth:`~mocap_gpdm.model.gpdm_objective.GPDMObjective.evaluating`).
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import threading
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..heap import borrowed_environment, reuse_freed_memory
from .gp_term import GPTerm, observation_term
from .kernels import Kernel
from .missing import ColumnGroup

__all__ = ["TermWorker", "WorkerError", "main"]

Array = npt.NDArray[np.float64]
_PROTOCOL = pickle.HIGHEST_PROTOCOL
#: BLAS libraries read these when they load: the child runs one thread, like a term on a thread.
_ONE_THREAD = {name: "1" for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}


class WorkerError(RuntimeError):
    """The worker process is gone (it could not start, or it died): its term must be evaluated here."""


class TermWorker:
    """A child process that evaluates the observation term of one objective (see the module docstring).

    Parameters
    ----------
    Y : ndarray, shape (N, D)
        The objective's centred observations (unobserved entries zero).
    groups : list of ColumnGroup, or None
        Column groups observed in the same rows (None: every entry is observed).

    Raises
    ------
    WorkerError
        When the child process cannot be started.
    """

    def __init__(self, Y: Array, groups: list[ColumnGroup] | None) -> None:
        # the child imports this package from where this process did, whatever its sys.path
        root = str(Path(__file__).resolve().parents[2])
        path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
        env = {**os.environ, **_ONE_THREAD, "PYTHONPATH": path, **borrowed_environment()}
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", f"from {__name__} import main; main()"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env,
            )  # fmt: skip
        except OSError as exc:
            raise WorkerError(f"could not start the worker process: {exc}") from exc
        self._pending = False
        self._ready = threading.Event()
        self._failure: WorkerError | None = None
        # the child takes about half a second to import numpy and scipy: the observations go
        # to it, and its "ready" comes back, on a thread, while the fit evaluates without it
        data = ("data", np.ascontiguousarray(Y, dtype=np.float64), groups)
        self._starting = threading.Thread(target=self._start, args=(data,), name="mocap-gpdm-worker-start",
                                          daemon=True)  # fmt: skip
        self._starting.start()

    def _start(self, data: tuple) -> None:
        try:
            self._send(data)
            status, *_ = pickle.load(self._proc.stdout)
            if status != "ready":  # pragma: no cover - the child's protocol
                raise WorkerError(f"the worker process answered {status!r} instead of ready")
        except WorkerError as exc:
            self._failure = exc
        except (EOFError, OSError, ValueError, pickle.UnpicklingError) as exc:
            self._failure = WorkerError(f"the worker process died while starting (exit code {self._proc.poll()})")
            self._failure.__cause__ = exc
        self._ready.set()

    @property
    def alive(self) -> bool:
        """Whether the child is running."""
        return self._proc.poll() is None

    @property
    def ready(self) -> bool:
        """Whether the child has its data and waits for terms (until then, evaluate elsewhere)."""
        return self._ready.is_set() and self._failure is None

    def wait_ready(self, timeout: float | None = None) -> bool:
        """Wait until the child is :attr:`ready` (or failed); returns :attr:`ready`.

        Raises
        ------
        WorkerError
            When the child failed to start.
        """
        self._ready.wait(timeout)
        if self._failure is not None:
            raise self._failure
        return self.ready

    @property
    def failure(self) -> WorkerError | None:
        """Why the child could not start (None while it starts or once it is ready)."""
        return self._failure

    def submit(self, k_Y: Kernel, X: Array, w: Array, noise: float, Z: Array | None) -> None:
        """Start evaluating the observation term at these arguments (targets ``Y ⊙ w``); see :meth:`result`.

        Waits until the child is :attr:`ready`.
        """
        self.wait_ready()
        if self._pending:
            raise RuntimeError("the worker's last result has not been read")
        self._send(("term", k_Y, X, w, float(noise), Z))
        self._pending = True

    def result(self) -> GPTerm:
        """The term :meth:`submit` started; the child's warnings are raised here again.

        Raises
        ------
        WorkerError
            When the child died before answering.
        Exception
            What the evaluation raised in the child (e.g. a ``KernelMatrixError``).
        """
        self._pending = False
        try:
            status, payload, caught = pickle.load(self._proc.stdout)
        except (EOFError, OSError, pickle.UnpicklingError) as exc:
            raise WorkerError(f"the worker process died (exit code {self._proc.poll()})") from exc
        for message, category in caught:
            warnings.warn(message, category, stacklevel=2)
        if status == "error":
            raise payload
        return payload

    def close(self) -> None:
        """Stop the child (it finishes when its stdin closes; killed after 5 s, or at once with a result pending)."""
        proc = self._proc
        for stream in (proc.stdin, proc.stdout):
            try:
                stream.close()
            except OSError:  # pragma: no cover - a broken pipe on close
                pass
        if (self._pending or not self._ready.is_set()) and proc.poll() is None:
            proc.kill()  # busy with a term nobody will read, or still starting: do not wait for it
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:  # pragma: no cover - a child that ignores its closed stdin
            proc.kill()
            proc.wait()
        self._starting.join()

    def _send(self, message: tuple) -> None:
        try:
            pickle.dump(message, self._proc.stdin, protocol=_PROTOCOL)
            self._proc.stdin.flush()
        except (OSError, ValueError) as exc:  # a broken pipe, or one closed by close()
            raise WorkerError(f"the worker process is not running (exit code {self._proc.poll()})") from exc


def _serve(requests, answers) -> None:
    """The child's loop: take the observations and say ready, then answer terms until stdin closes."""
    try:
        _, Y, groups = pickle.load(requests)  # the observations first
        answers.write(pickle.dumps(("ready", None, []), protocol=_PROTOCOL))
        answers.flush()
    except (EOFError, BrokenPipeError, OSError):
        return
    while True:
        try:
            _, k_Y, X, w, noise, Z = pickle.load(requests)
        except EOFError:
            return
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                answer: tuple[str, Any] = ("ok", observation_term(k_Y, X, Y * w, noise, Z, groups))
            except Exception as exc:  # noqa: BLE001 - sent back and raised in the parent
                answer = ("error", exc)
        warned = [(str(record.message), record.category) for record in caught]
        try:
            data = pickle.dumps((*answer, warned), protocol=_PROTOCOL)
        except Exception:  # noqa: BLE001 - an exception that does not pickle: its type and message
            data = pickle.dumps(("error", RuntimeError(f"{type(answer[1]).__name__}: {answer[1]}"), warned))
        try:
            answers.write(data)
            answers.flush()
        except (BrokenPipeError, OSError):  # the parent stopped listening (closed, or Ctrl-C)
            return


def main() -> None:
    """The child process: serve requests on stdin until it closes (see the module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and closes the pipes
    reuse_freed_memory()  # this process only evaluates the term, fit after fit
    answers = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # a stray print must not corrupt the answers
    _serve(sys.stdin.buffer, answers)
