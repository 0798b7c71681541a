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


def environment_variable(name: str) -> str | None:
    """The worker process's value of the environment variable ``name`` (None when unset)."""
    return os.environ.get(name)
