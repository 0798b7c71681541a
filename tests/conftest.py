"""Shared fixtures: seeded random generators, the real mocap data folder, a heap-neutral environment."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

#: Environment variable that points the tests at ``shared/data/mocap``; ``.ci/run`` sets it.
DATA_ENV = "MOCAP_GPDM_DATA"


def heap_variables() -> list[str]:
    """The glibc heap variables this process's environment sets (``MALLOC_*``, ``GLIBC_TUNABLES``):
    a Dask cluster's nannies set theirs here too, and a later test would inherit them."""
    return [k for k in os.environ if k.startswith("MALLOC_") or k == "GLIBC_TUNABLES"]


@pytest.fixture
def no_heap_variables(monkeypatch):
    """This process's environment without heap variables (:func:`heap_variables`)."""
    for name in heap_variables():
        monkeypatch.delenv(name)


@pytest.fixture
def rng() -> np.random.Generator:
    """A freshly seeded generator, so every test is reproducible on its own."""
    return np.random.default_rng(20261212)


@pytest.fixture(scope="session")
def mocap_data() -> Path:
    """The folder of real clips (``$MOCAP_GPDM_DATA``); skips when it is not set."""
    value = os.environ.get(DATA_ENV)
    if not value:
        pytest.skip(f"{DATA_ENV} is not set: real-data tests need the shared mocap folder")
    path = Path(value)
    if not path.is_dir():  # e.g. the README's hint in a clone without ../shared beside it
        pytest.skip(f"{DATA_ENV}={value!r} is not a folder: real-data tests need the shared mocap folder")
    return path


def installed_command(name: str) -> str:
    """The console script ``name`` of an installed dependency (or of this package), never a skip.

    Looked for beside the running interpreter (the virtual environment's ``bin``) and then on
    PATH; a missing one fails the test, since ``rerun`` comes with rerun-sdk (a hard
    dependency) and ``mocap-gpdm`` with this package.
    """
    beside = Path(sys.executable).parent / name
    found = str(beside) if beside.exists() else shutil.which(name)
    if found is None:
        pytest.fail(f"the {name!r} command is not installed beside {sys.executable} nor on PATH")
    return found


@pytest.fixture(scope="session")
def rerun_command() -> str:
    """Path of the ``rerun`` command (installed with rerun-sdk)."""
    return installed_command("rerun")
