"""The gap-filling baselines on signals where their answer is known."""

from __future__ import annotations

import numpy as np

from mocap_gpdm.training.gap_baselines import linear_fill, nearest_fill, pca_fill, spline_fill


def _gap(n, c, rows, cols):
    missing = np.zeros((n, c), dtype=bool)
    missing[np.ix_(rows, cols)] = True
    return missing


def test_interpolations_are_exact_on_their_own_kind_of_signal():
    t = np.arange(40.0)
    values = np.stack([2 * t + 1, 0.01 * t**3 - 0.2 * t**2 + t], axis=1)
    missing = _gap(40, 2, range(10, 20), [0, 1])
    angles = np.zeros(2, dtype=bool)
    lin = linear_fill(values, missing, angles)
    np.testing.assert_allclose(lin[:, 0], values[:, 0])
    np.testing.assert_array_equal(lin[~missing], values[~missing])
    np.testing.assert_allclose(spline_fill(values, missing, angles), values, atol=1e-9)


def test_angles_are_interpolated_the_short_way_round():
    values = np.array([[170.0], [175.0], [0.0], [0.0], [-175.0], [-170.0]])
    missing = _gap(6, 1, [2, 3], [0])
    out = linear_fill(values, missing, np.array([True]))
    np.testing.assert_allclose(out[2:4, 0], [175.0 + 10.0 / 3, 175.0 + 20.0 / 3], atol=1e-9)  # 185 is -175


def test_pca_is_exact_on_low_rank_frames_and_refuses_whole_frames(rng):
    basis = rng.normal(size=(2, 6))
    values = rng.normal(size=(50, 2)) @ basis + 3.0
    missing = _gap(50, 6, range(20, 26), [1, 4])
    np.testing.assert_allclose(pca_fill(values, missing, np.zeros(6, dtype=bool)), values, atol=1e-9)
    assert pca_fill(values, _gap(50, 6, range(20, 26), range(6)), np.zeros(6, dtype=bool)) is None


def test_nearest_neighbour_replays_an_exactly_periodic_signal(rng):
    period = np.sin(np.linspace(0, 2 * np.pi, 12, endpoint=False))[:, None] * rng.normal(size=(1, 4))
    values = np.tile(period, (5, 1))  # 60 frames, five identical periods
    angles = np.zeros(4, dtype=bool)
    joint_gap = _gap(60, 4, range(30, 36), [2, 3])
    np.testing.assert_allclose(nearest_fill(values, joint_gap, angles), values, atol=1e-12)
    whole = _gap(60, 4, range(30, 36), range(4))
    np.testing.assert_allclose(nearest_fill(values, whole, angles), values, atol=1e-12)
