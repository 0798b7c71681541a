"""Module-level jobs for the executor tests (the workers import them by name)."""

from __future__ import annotations

import os
import signal


def square_or_die(x: int, die_on: int | None = None) -> int:
    """``x²``; the process kills itself with SIGKILL (as the out-of-memory killer would) when ``x == die_on``."""
    if x == die_on:
        os.kill(os.getpid(), signal.SIGKILL)
    if x < 0:
        raise ValueError(f"negative: {x}")
    return x * x


def environment_and_dask_setting(name: str, key: str) -> tuple[str | None, object]:
    """The worker process's value of the environment variable ``name`` (None when unset) and of
    the Dask configuration ``key``."""
    import dask

    return os.environ.get(name), dask.config.get(key)


def page_faults_of_freed_arrays() -> int:
    """Minor page faults of 20 rounds of eight 1 MB arrays allocated and freed, after one round that
    fills the heap: near 0 when freed memory is reused, ~40,000 when every array is a fresh mapping."""
    import resource

    import numpy as np

    def work() -> None:
        for _ in range(20):
            arrays = [np.ones(125_000) for _ in range(8)]
            del arrays

    work()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    work()
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
