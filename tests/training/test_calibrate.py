"""Sampled forecasts of a clip and the sampling scales fitted on validation forecasts."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.calibration import pose_coordinates
from mocap_gpdm.errors import InputError
from mocap_gpdm.predictions import mpjpe_per_frame
from mocap_gpdm.training import (
    SamplingScales,
    fit_sampling_scales,
    forecast_after_training,
    forecast_from_clip,
    sample_forecast,
    sampling_scales_of,
)
from mocap_gpdm.training.calibrate import MODEL_SCALES
from tests.training.conftest import EVERY


@pytest.fixture(scope="module")
def forecasts(trained, walk):
    """Forecasts of frames the model did not see (it was trained on the first 320)."""
    return [forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, k, 8) for k in (340, 380, 420)]


def test_sampled_forecasts_are_clips_like_the_mean_prediction(trained, walk):
    f = forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, 360, 6, samples=5,
                           rng=np.random.default_rng(3), variance_scale=0.01, observation_noise=1.0)  # fmt: skip
    assert len(f.samples) == 5 and f.sample_latent.shape == (5, 7, 8)
    for clip in f.samples:
        assert clip.n_frames == 6 and clip.skeleton.joint_names == walk.skeleton.joint_names
        assert clip.frame_time == pytest.approx(f.predicted.frame_time)
    # the samples start from the last context state, the mean prediction's start
    np.testing.assert_allclose(f.sample_latent[:, 0], np.broadcast_to(f.latent[f.context_frames - 1], (5, 8)))
    # the same seed draws the same samples; sample_forecast does it without a new inference
    again = sample_forecast(trained.model, f, 5, np.random.default_rng(3), variance_scale=0.01, observation_noise=1.0)
    for a, b in zip(f.samples, again.samples, strict=True):
        np.testing.assert_array_equal(a.values, b.values)


def test_samples_without_variance_are_the_mean_dynamics(trained, walk):
    f = forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, 360, 6, method="mean")
    drawn = sample_forecast(trained.model, f, 2, variance_scale=0.0)
    assert mpjpe_per_frame(drawn.samples[0], f.predicted).max() < 1e-6


def test_sample_count_is_checked(trained, walk):
    with pytest.raises(InputError, match="samples"):
        forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, 360, 6, samples=-2)


def test_fitted_scales_are_calibrated_on_their_validation_forecasts(trained, forecasts):
    scales = fit_sampling_scales(trained.model, forecasts, n_samples=30, variance_scales=(0.001, 0.01, 0.1),
                                 observation_noises=(0.0, 0.1, 0.3, 1.0), fitted_on="test")  # fmt: skip
    assert scales.n_forecasts == 3 and scales.n_frames == 24 and scales.fitted_on == "test" and scales.per_context
    # the 90 % intervals are fitted (sharpest within tolerance, or the best calibrated grid point);
    # the 50 % ones are reported
    assert abs(scales.coverage[1] - 0.9) <= 0.05 and 0.0 < scales.coverage[0] < scales.coverage[1]
    # per_context: the pose noise of a forecast is κ times its context's misfit
    kw = scales.kwargs(forecasts[0])
    assert kw["observation_noise"] == pytest.approx(scales.observation_noise * forecasts[0].context_misfit)
    with pytest.raises(InputError, match="forecast"):
        scales.kwargs()


def test_the_model_s_own_scales_are_far_from_calibrated(trained, forecasts):
    own = fit_sampling_scales(trained.model, forecasts, n_samples=40, variance_scales=(1.0,),
                              observation_noises=(0.0,), per_context=False)  # fmt: skip
    assert own.variance_scale == MODEL_SCALES["variance_scale"]
    assert own.coverage[1] < 0.8  # measured: the samples diffuse off the walk within a few steps


def test_a_pose_noise_that_is_too_wide_covers_everything(trained, forecasts):
    f = sample_forecast(trained.model, forecasts[0], 60, variance_scale=0.001, observation_noise=1e4)
    S = np.stack([pose_coordinates(c) for c in f.samples])
    y = pose_coordinates(forecasts[0].observed)
    lo, hi = np.quantile(S, [0.05, 0.95], axis=0)
    assert np.mean((lo <= y) & (y <= hi)) > 0.93  # measured 0.96: wrapped angles bound the positions


def test_scales_round_trip_and_bad_records_are_refused(trained, forecasts):
    scales = fit_sampling_scales(trained.model, forecasts[:1], n_samples=10, variance_scales=(0.01,),
                                 observation_noises=(0.1,))  # fmt: skip
    assert SamplingScales.from_dict(scales.to_dict()) == scales
    assert sampling_scales_of({"report": {"sampling": scales.to_dict()}}) == scales
    assert sampling_scales_of({"report": {}}) is None
    with pytest.raises(InputError, match="variance_scale"):
        SamplingScales.from_dict({**scales.to_dict(), "variance_scale": -1})
    with pytest.raises(InputError, match="incomplete"):
        SamplingScales.from_dict({"variance_scale": 1.0})
    with pytest.raises(InputError, match="one per forecast"):
        fit_sampling_scales([trained.model], forecasts)
    with pytest.raises(InputError, match="observed"):
        fit_sampling_scales(trained.model, [forecast_after_training(trained.model, trained.spec, {}, 4)])


def test_training_with_held_out_frames_fits_and_stores_the_scales(walk):
    from mocap_gpdm.training import train_on_clips

    result = train_on_clips([walk.subsample(1, 0, 320)], latent="se3", every=EVERY, iters=150, holdout=0.3)
    record = result.report["sampling"]
    scales = SamplingScales.from_dict(record)
    assert scales.n_forecasts == 1 and "held-out" in scales.fitted_on
    assert abs(scales.coverage[1] - 0.9) <= 0.05  # bisection for the 90 % level


def test_the_context_residual_is_carried_with_its_decay(trained, forecasts):
    from mocap_gpdm.training.forecast import carry_residual

    f = forecasts[0]
    rows = np.zeros((2, 4, f.rows.shape[1]))
    np.testing.assert_array_equal(carry_residual(f, rows, 0.0), rows)
    carried = carry_residual(f, rows, 0.5)
    for k in range(4):  # frame k + 1 gets 0.5^(k + 1) of the residual, every sample alike
        expected = np.broadcast_to(0.5 ** (k + 1) * f.context_residual, (2, rows.shape[2]))
        np.testing.assert_allclose(carried[:, k], expected)
    assert f.context_residual.shape == (f.rows.shape[1],) and np.all(np.isfinite(f.context_residual))
    with pytest.raises(InputError, match="residual_decay"):
        carry_residual(f, rows, 1.5)


def test_the_residual_decay_is_fitted_on_the_mean_predictions(trained, forecasts):
    scales = fit_sampling_scales(trained.model, forecasts, n_samples=10, variance_scales=(0.001,),
                                 observation_noises=(0.1,), residual_decays=(0.0, 0.9))  # fmt: skip
    assert scales.residual_decay in (0.0, 0.9)
    assert scales.kwargs(forecasts[0])["residual_decay"] == scales.residual_decay
    assert SamplingScales.from_dict(scales.to_dict()) == scales
    with pytest.raises(InputError, match="residual_decay"):
        SamplingScales.from_dict({**scales.to_dict(), "residual_decay": 2.0})
