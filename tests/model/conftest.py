"""Fixtures of the model tests: a known smooth SE(3) trajectory seen through a random linear map."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.geometry import quaternion_from_rotation_vector

#: Standard deviation of the observation noise of :func:`trajectory`.
NOISE = 0.01


@pytest.fixture(scope="module")
def trajectory():
    """100 frames of a periodic SE(3) motion (period 31.4 frames) through a random linear map, with noise."""
    rng = np.random.default_rng(7)
    n = 100
    t = np.arange(n) * 0.2
    rotvec = np.stack([0.8 * np.sin(t), 0.5 * np.cos(t), 0.3 * np.sin(2 * t)], axis=1)
    translation = np.stack([np.cos(t), np.sin(t), 0.3 * np.sin(2 * t)], axis=1)
    features = np.concatenate([quaternion_from_rotation_vector(rotvec), translation], axis=1)
    return features @ rng.normal(size=(7, 20)) + NOISE * rng.normal(size=(n, 20))
