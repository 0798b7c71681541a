"""A small trained model of the sample walk, shared by the training tests (trained once)."""

from __future__ import annotations

import pytest

from mocap_gpdm.io import load_clip, sample_clip_path
from mocap_gpdm.training import train_on_clips

#: Thinning of the shared model: the sample walk at 15 Hz.
EVERY = 4


@pytest.fixture(scope="session")
def walk():
    return load_clip(sample_clip_path())


@pytest.fixture(scope="session")
def trained(walk):
    """A model of the first 320 frames of the sample walk at 15 Hz."""
    return train_on_clips([walk.subsample(1, 0, 320)], latent="se3", every=EVERY, iters=300)
