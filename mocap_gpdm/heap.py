"""The C heap's settings for work that allocates large arrays over and over (glibc only).

A fit evaluates its objective hundreds of times, and every evaluation allocates and frees
the same few dozen arrays of 1-20 MB (N × M cross-covariances, their gradients); a
conversion does the same per file with its frames' arrays. glibc's allocator serves blocks
above its *mmap threshold* with a fresh mapping and returns free memory above its *trim
threshold* at the top of the heap to the system, so those arrays' pages fault in again
(and are zeroed by the kernel) on every use. Its adaptive rule raises both thresholds once
a large block is freed, but the trim threshold only to twice that block: an evaluation's
arrays together exceed it, and the heap is trimmed and grown again each time. Measured on
this project's 2-core machine (one process, interleaved runs):

* sparse se3 fit, N = 1000, M = 200: 15.1-17.0 s against 12.2-14.0 s with
  :data:`REUSE_THRESHOLDS` (the same 576 iterations and the same objective);
  the exact fit 57.1 against 54.3 s;
* BVH → MCAP conversion: 19.0-20.7 against 16.0-16.9 ms per file; parsing alone is not
  affected (9.0-9.4 ms either way).

:func:`reusing_freed_memory` sets both thresholds high for the work in its block (the
objective's :meth:`~mocap_gpdm.model.gpdm_objective.GPDMObjective.evaluating`, and for
good in the worker processes this package starts itself); on leaving it the heap keeps
:data:`AFTER_THRESHOLDS`, the values glibc's adaptive rule reaches for blocks of 32 MiB (the
largest it adapts to), and ``malloc_trim`` gives what the work had kept back to the system.
Setting a threshold turns glibc's adaptive rule off for the rest of the process, as the
``MALLOC_MMAP_THRESHOLD_`` and ``MALLOC_TRIM_THRESHOLD_`` environment variables do; a process
started with one of them, ``MALLOC_TOP_PAD_`` or a ``glibc.malloc`` tunable (its owner's
choice) is left alone. Elsewhere (macOS, Windows, musl) nothing changes.

A Dask worker is such a process: its nanny starts it with ``MALLOC_TRIM_THRESHOLD_=65536``,
so that freed memory goes back to the system at once. The tasks this package runs there
(:mod:`~mocap_gpdm.executors`) borrow the heap instead (``reusing_freed_memory(borrow=True)``):
within a task freed memory is kept, and at its end it is given back and the thresholds the
environment set are restored, so that between tasks the worker's heap is what its nanny asked
for. Converting on such a worker, once tasks borrowed the heap, cost what it costs on this
package's process pool (BVH -> MCAP, 200 files, two workers of a running local cluster with
Dask's settings: 20.7-25.2 ms per file per worker against 22.1-25.0 on the process pool in the
same runs; 29.0-42.5 against 23.0-26.3 before; ``scripts/bench_convert.py``, 1000 files: 2.30
against 2.98 times the parse floor).
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["AFTER_THRESHOLDS", "REUSE_THRESHOLDS", "borrowed_environment", "reuse_freed_memory", "reusing_freed_memory"]

#: glibc's ``mallopt`` parameter numbers (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MIB = 2**20
#: ``(mmap threshold, trim threshold)`` in bytes while the work runs: blocks up to 32 MiB (the
#: most glibc allows on 64-bit systems) come from the heap, and up to 256 MiB of freed memory
#: stays there for the next evaluation or file.
REUSE_THRESHOLDS = (32 * _MIB, 256 * _MIB)
#: ``(mmap threshold, trim threshold)`` after it: what glibc's adaptive rule reaches for 32 MiB blocks.
AFTER_THRESHOLDS = (32 * _MIB, 64 * _MIB)
#: The environment variables of the two thresholds, in the order of :data:`REUSE_THRESHOLDS`.
_THRESHOLD_VARIABLES = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")
#: glibc's default thresholds (``DEFAULT_MMAP_THRESHOLD_MIN``, ``DEFAULT_TRIM_THRESHOLD``), which a
#: process keeps for a threshold its environment does not set once the other one is set.
_GLIBC_DEFAULTS = (128 * 1024, 128 * 1024)

_lock = threading.Lock()
_depth = 0  # blocks of reusing_freed_memory entered and not left
_applied = False  # whether the outermost one's setting took
_after = AFTER_THRESHOLDS  # the thresholds the outermost one restores
_borrowed = False  # whether the outermost one borrowed the heap from the environment's setting


def _glibc() -> ctypes.CDLL | None:
    """This process's C library when it is glibc (None elsewhere)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None)
    except OSError:
        return None
    # only glibc has gnu_get_libc_version (musl's mallopt does nothing)
    if not all(hasattr(libc, name) for name in ("gnu_get_libc_version", "mallopt", "malloc_trim")):
        return None
    return libc


def _other_heap_settings() -> bool:
    """Whether the environment sets the heap beyond the two thresholds (``MALLOC_TOP_PAD_``, a tunable)."""
    return "MALLOC_TOP_PAD_" in os.environ or "glibc.malloc" in os.environ.get("GLIBC_TUNABLES", "")


def _settable() -> ctypes.CDLL | None:
    """glibc, when the process's owner did not set its heap thresholds in the environment."""
    if any(v in os.environ for v in _THRESHOLD_VARIABLES) or _other_heap_settings():
        return None
    return _glibc()


def _environment_thresholds() -> tuple[int, int] | None:
    """``(mmap, trim)`` thresholds as the environment sets them, for a heap to return to after a
    borrowed block; None when it sets neither, sets something else too (``MALLOC_TOP_PAD_``, a
    ``glibc.malloc`` tunable) or a value that is not a plain number of bytes."""
    if _other_heap_settings() or not any(v in os.environ for v in _THRESHOLD_VARIABLES):
        return None
    values = []
    for name, default in zip(_THRESHOLD_VARIABLES, _GLIBC_DEFAULTS, strict=True):
        text = os.environ.get(name, str(default)).strip()
        if not text.isdigit() or int(text) >= 2**31:
            return None
        values.append(int(text))
    return values[0], values[1]


def _set(libc: ctypes.CDLL, thresholds: tuple[int, int]) -> bool:
    mmap, trim = thresholds
    return bool(libc.mallopt(_M_MMAP_THRESHOLD, ctypes.c_int(mmap))) and bool(
        libc.mallopt(_M_TRIM_THRESHOLD, ctypes.c_int(trim))
    )


def reuse_freed_memory() -> bool:
    """Keep freed memory for reuse for the rest of this process (:data:`REUSE_THRESHOLDS`).

    For a worker process that this package starts and that does nothing else (the GPDM
    objective's observation term, a conversion's workers). Returns whether the heap took
    the setting (False off glibc, or when the process's environment sets the thresholds).
    """
    libc = _settable()
    return libc is not None and _set(libc, REUSE_THRESHOLDS)


@contextmanager
def reusing_freed_memory(*, borrow: bool = False) -> Iterator[bool]:
    """Within this block freed memory is kept for reuse (see the module docstring); yields whether it is.

    Blocks may nest and run on several threads: the thresholds are set when the first
    block is entered and, when the last one is left, relaxed to :data:`AFTER_THRESHOLDS`,
    with the kept memory returned (``malloc_trim``).

    ``borrow=True``: also in a process whose environment sets the thresholds (a Dask
    worker's nanny sets ``MALLOC_TRIM_THRESHOLD_``), which gets them back, as the
    environment set them, instead of :data:`AFTER_THRESHOLDS` (the outermost block decides).
    A process whose environment sets ``MALLOC_TOP_PAD_`` or a ``glibc.malloc`` tunable is
    still left alone.
    """
    global _depth, _applied, _after, _borrowed
    libc, after = _settable(), AFTER_THRESHOLDS
    borrowed = libc is None and borrow and (env := _environment_thresholds()) is not None
    if borrowed:
        libc, after = _glibc(), env
    if libc is None:
        yield False
        return
    with _lock:
        _depth += 1
        if _depth == 1:
            _applied, _after = _set(libc, REUSE_THRESHOLDS), after
            _borrowed = _applied and borrowed
        applied = _applied
    try:
        yield applied
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                _set(libc, _after)
                libc.malloc_trim(ctypes.c_size_t(0))


def borrowed_environment() -> dict[str, str]:
    """Heap variables for a child process this one starts for its work (the objective's term worker).

    Inside a borrowed block (:func:`reusing_freed_memory` with ``borrow=True``, e.g. a fit in a
    task on a Dask worker), :data:`REUSE_THRESHOLDS` as ``MALLOC_MMAP_THRESHOLD_`` and
    ``MALLOC_TRIM_THRESHOLD_``, which override the environment's while the child lives: it
    inherits the environment's thresholds, and would keep them. Otherwise nothing: the child
    inherits the environment as it is, and sets its heap itself where that is its owner's choice.
    """
    with _lock:
        if not (_depth and _borrowed):
            return {}
    return {name: str(value) for name, value in zip(_THRESHOLD_VARIABLES, REUSE_THRESHOLDS, strict=True)}
