"""Shared fixtures: seeded random generators and the real mocap data folder."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

#: Environment variable that points the tests at ``shared/data/mocap``; ``.ci/run`` sets it.
DATA_ENV = "MOCAP_GPDM_DATA"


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
