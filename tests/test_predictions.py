"""Forecasts decoded to clips, the forecasting baselines and the error measures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm.io import Clip, Skeleton, load_clip
from mocap_gpdm.model.gpdm import GPDM
from mocap_gpdm.observations import observations_from_clip, root_trajectory
from mocap_gpdm.predictions import (
    BASELINES,
    constant_velocity_forecast,
    forecast_clip,
    forecast_errors,
    forecast_observations,
    freeze_forecast,
    mean_forecast,
    mpjpe,
    mpjpe_per_frame,
    nearest_neighbour_forecast,
    observation_rmse,
    root_relative_positions,
)

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "sample_walk.bvh"


def periodic(n: int, period: int = 20) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / period
    return np.stack([np.sin(t), np.cos(t), np.sin(2 * t)], axis=1)


def test_freeze_and_mean():
    Y = np.arange(12.0).reshape(4, 3)
    np.testing.assert_array_equal(freeze_forecast(Y, 2), [[9, 10, 11], [9, 10, 11]])
    np.testing.assert_array_equal(mean_forecast(Y, 3), np.repeat([[4.5, 5.5, 6.5]], 3, axis=0))


def test_nearest_neighbour_replays_the_next_period():
    Y = periodic(100)
    forecast = nearest_neighbour_forecast(Y[:65], 15)
    np.testing.assert_allclose(forecast, Y[65:80], atol=1e-12)


def test_nearest_neighbour_chains_past_the_training_window():
    Y = periodic(200)
    forecast = nearest_neighbour_forecast(Y[:65], 120)  # longer than any replay window
    np.testing.assert_allclose(forecast, Y[65:185], atol=1e-12)


def test_nearest_neighbour_stays_inside_sequences():
    # sequence 1: 0..9; sequence 2: 20, 21, 9.2. Row 9 (value 9) is nearest to the last
    # row but ends its sequence: its "successor" 20 belongs to another clip.
    Y = np.concatenate([np.arange(10.0), [20.0, 21.0, 9.2]])[:, None]
    np.testing.assert_array_equal(nearest_neighbour_forecast(Y, 1, sequence_starts=[0, 10]), [[9.0]])


def test_baselines_validate_their_input():
    with pytest.raises(ValueError, match="n_steps"):
        freeze_forecast(np.zeros((3, 2)), 0)
    with pytest.raises(ValueError, match="finite"):
        mean_forecast(np.full((3, 2), np.nan), 2)
    with pytest.raises(ValueError, match="successor"):
        nearest_neighbour_forecast(np.zeros((1, 2)), 2)
    with pytest.raises(ValueError, match="sequence_starts"):
        nearest_neighbour_forecast(np.zeros((5, 2)), 2, sequence_starts=[1])
    with pytest.raises(ValueError, match="context"):
        nearest_neighbour_forecast(np.zeros((5, 2)), 2, context=0)
    with pytest.raises(ValueError, match="features"):
        nearest_neighbour_forecast(np.zeros((5, 2)), 2, features=np.zeros((4, 3)))
    with pytest.raises(ValueError, match="rates"):
        constant_velocity_forecast(np.zeros((5, 2)), 2, rates=[True])
    assert set(BASELINES) == {"freeze", "constant_velocity", "nearest_neighbour", "mean"}
    Y = periodic(30)
    for name, baseline in BASELINES.items():  # one calling convention for all
        out = baseline(Y, 4, (0,), rates=np.zeros(3, bool), features=Y, context=3)
        assert out.shape == (4, 3), name


def test_constant_velocity_continues_the_last_step():
    Y = np.array([[0.0, 5.0], [1.0, 7.0], [3.0, 8.0]])
    np.testing.assert_allclose(constant_velocity_forecast(Y, 3), [[5, 9], [7, 10], [9, 11]])
    # a column that is already a rate is held: constant velocity of what it integrates to
    np.testing.assert_allclose(constant_velocity_forecast(Y, 2, rates=[False, True]), [[5, 8], [7, 8]])
    np.testing.assert_allclose(constant_velocity_forecast(Y[:1], 2), [[0, 5], [0, 5]])


def test_nearest_neighbour_matches_the_whole_context_window():
    """One row alone is ambiguous (the crossing of a figure eight); the window is not."""
    t = np.linspace(0, 2 * np.pi, 41)[:-1]
    eight = np.round(np.stack([np.sin(t), np.sin(t) * np.cos(t)], axis=1), 12)  # (0, 0) at t = 0 and t = π
    Y = np.concatenate([eight, eight, eight[:21]])  # ends at the crossing t = π
    # one row matches both passes equally, and the first (t = 0) replays the wrong lobe ...
    assert np.abs(nearest_neighbour_forecast(Y, 10, context=1) - eight[21:31]).max() > 0.5
    # ... five rows see where the path came from
    forecast = nearest_neighbour_forecast(Y, 10, context=5)
    np.testing.assert_allclose(forecast, eight[21:31], atol=1e-12)
    features = 3.0 * Y  # the match uses the given features, not the columns of Y
    np.testing.assert_allclose(nearest_neighbour_forecast(Y, 10, features=features, context=5), eight[21:31])


def test_observation_rmse_wraps_angles():
    a, b = np.array([[np.radians(350.0), 1.0]]), np.array([[np.radians(10.0), 1.0]])
    assert observation_rmse(a, b, angle_columns=[True, False]) == pytest.approx(np.radians(20.0) / np.sqrt(2))
    assert observation_rmse(a, b, angle_columns=[0]) == pytest.approx(np.radians(20.0) / np.sqrt(2))
    assert observation_rmse(a, b) == pytest.approx(np.radians(340.0) / np.sqrt(2))


def test_forecast_errors():
    a, b = np.zeros((12, 2)), np.ones((12, 2))
    b[:10] = 2.0
    errors = forecast_errors(a, b)
    assert errors["rmse_first10"] == pytest.approx(2.0)
    assert errors["rmse"] == pytest.approx(np.sqrt((10 * 4 + 2 * 1) / 12))
    with pytest.raises(ValueError, match="differ in shape"):
        forecast_errors(a, b[:5])


def _chain(n_frames: int, values: np.ndarray) -> Clip:
    """Root + two joints in a line along x (unit offsets), rotation channels only below the root."""
    six = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
    sk = Skeleton(
        ("root", "a", "b"), [-1, 0, 1], [[0, 0, 0], [1, 0, 0], [1, 0, 0]],
        (six, ("Zrotation",), ("Zrotation",)), ("ZYX", "Z", "Z"), np.tile([1.0, 0, 0, 0], (3, 1)),
        metres_per_unit=0.01,
    )  # fmt: skip
    return Clip(sk, values.reshape(n_frames, 8), 0.1)


def test_mpjpe_by_hand():
    """Joint a turns 90° about z: b moves from (2,0,0) to (1,1,0), |Δ| = √2 units; a does not move."""
    straight = _chain(2, np.zeros(16))
    bent_values = np.zeros((2, 8))
    bent_values[1, 6] = 90.0  # frame 1: joint a (b's parent) turns 90° about z
    bent = _chain(2, bent_values)
    per_frame = mpjpe_per_frame(bent, straight)
    # frame 0 identical; frame 1: joints a (0 mm) and b (√2 units = 14.14 mm at 1 cm per unit), root excluded
    np.testing.assert_allclose(per_frame, [0.0, np.sqrt(2) * 10.0 / 2], atol=1e-9)
    assert mpjpe(bent, straight) == pytest.approx(np.sqrt(2) * 10.0 / 4)
    moved = bent_values.copy()
    moved[:, :3] += 50.0  # the root's place is not charged
    np.testing.assert_allclose(mpjpe_per_frame(_chain(2, moved), straight), per_frame, atol=1e-9)
    with pytest.raises(ValueError, match="frames"):
        mpjpe_per_frame(bent.subsample(1, 0, 1), straight)


@pytest.fixture(scope="module")
def fitted_sample():
    clip = load_clip(SAMPLE).subsample(2, 0, 120)
    obs = observations_from_clip(clip, root="heading_velocity", center=False, drop_constant=False)
    model = GPDM("euclidean").fit(obs.Y, max_iter=30)
    return clip, obs, model


def test_forecast_decodes_to_a_clip_continuing_the_root(fitted_sample):
    clip, obs, model = fitted_sample
    Y = forecast_observations(model, 7)
    assert Y.shape == (7, obs.Y.shape[1])
    positions, headings = root_trajectory(obs, sequence=0)
    forecast = forecast_clip(model, obs.spec, 7, initial_position=positions[-1], initial_heading=headings[-1])
    assert forecast.n_frames == 7 and forecast.skeleton is obs.spec.skeleton
    # the first forecast root is one velocity step from the last training root, not at the origin
    root = root_relative_positions(forecast)
    np.testing.assert_allclose(root[:, 0], 0.0)
    step = np.linalg.norm(forecast.values[0, :3] - positions[-1])
    assert step < 10 * np.max(np.linalg.norm(np.diff(positions, axis=0), axis=1))
    with pytest.raises(ValueError, match="start_row"):
        forecast_observations(model, 3, start_row=10_000)


def test_root_relative_errors_ignore_a_shifted_root(fitted_sample):
    clip = fitted_sample[0].subsample(1, 0, 12)
    values = clip.values.copy()
    values[:, :3] += 100.0  # the whole body moved: no root-relative error
    moved = clip.with_values(values)
    errors = forecast_errors(np.zeros((12, 1)), np.zeros((12, 1)), moved, clip)
    assert errors["mpjpe_mm"] == pytest.approx(0.0, abs=1e-9)
