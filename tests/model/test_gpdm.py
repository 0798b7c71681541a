"""GPDM fits: the sanity case of a known smooth SE(3) trajectory seen through a random linear map."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.model.gpdm import GPDM
from mocap_gpdm.model.gpdm_objective import GPDMObjective
from mocap_gpdm.model.persistence import ModelFileError, load_gpdm, save_gpdm

from .conftest import NOISE


@pytest.mark.parametrize("latent", ["se3", "so3", "euclidean"])
def test_sanity_case_reconstructs_and_continues(trajectory, latent):
    train, future = trajectory[:80], trajectory[80:95]
    model = GPDM(latent).fit(train)
    assert model.report_.converged, model.report_.message
    rmse = np.sqrt(np.mean((model.reconstruct() - train) ** 2))
    assert rmse < 2 * NOISE  # the noise level, not an interpolation of it
    forecast = model.reconstruct(model.simulate(n_steps=len(future))[1:])
    frozen = np.sqrt(np.mean((train[-1] - future) ** 2))  # 1.35: half a period away
    forecast_rmse = np.sqrt(np.mean((forecast - future) ** 2))
    assert forecast_rmse < 5 * NOISE and forecast_rmse < 0.05 * frozen  # measured: 0.011-0.031


def test_fixed_dynamics_alone_leaves_the_latent_scale_degenerate(trajectory):
    """With a learned observation length scale, (X, ℓ) → (sX, sℓ) keeps the observation term
    and lowers the rest without bound (DESIGN.md errata 3): why GPDM fixes its kernel."""
    model = GPDM("euclidean", learn_observation_kernel=True)
    Y = (trajectory - trajectory.mean(0)) / trajectory.std(0)
    k_Y, k_X = model.initial_kernels()
    obj = GPDMObjective(model.latent, Y, [0], k_Y, k_X)
    P = model.initial_params(trajectory)
    values, observation = [], []
    for s in (1.0, 0.3, 0.1, 0.03):
        obj.k_Y = k_Y.clone_with_theta([0.0, np.log(s)])  # variance 1, ℓ = s
        value, _, parts = obj.evaluate(obj.pack(s * P))
        values.append(value)
        observation.append(parts.observation)
    np.testing.assert_allclose(observation, observation[0], rtol=1e-9)
    assert np.all(np.diff(values) < 0)


@pytest.mark.parametrize("latent", ["euclidean", "se3"])
def test_fitted_latent_scale_is_a_minimum(trajectory, latent):
    """With the gauges fixed, shrinking or growing the fitted latents (translations on SE(3)) costs."""
    model = GPDM(latent).fit(trajectory[:80])
    obj = model.objective_
    P = model.params_
    x = obj.pack(P)
    best = obj(x)[0]
    for s in (0.9, 1.1):
        Ps = P * s if latent == "euclidean" else np.concatenate([P[:, :4], s * P[:, 4:]], axis=1)
        assert obj(obj.pack(Ps))[0] > best


def test_seeds_agree_on_the_forecast(trajectory):
    train, future = trajectory[:80], trajectory[80:95]
    rng = np.random.default_rng(0)
    forecasts = []
    for _ in range(3):
        model = GPDM("so3")
        init = model.initial_params(train)
        model.fit(train, init=init + 0.01 * rng.standard_normal(init.shape))
        forecasts.append(model.reconstruct(model.simulate(n_steps=len(future))[1:]))
    spread = np.max(np.abs(np.array(forecasts) - np.mean(forecasts, axis=0)))
    assert spread < 5 * NOISE


def test_latent_rotations_stay_unit(trajectory):
    model = GPDM("se3").fit(trajectory[:40], max_iter=50)
    X = model.latent_points
    np.testing.assert_allclose(np.linalg.norm(X[:, :4], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(X[:, :4] * X[:, 4:], axis=1), 0.0, atol=1e-12)


def test_errors():
    with pytest.raises(ValueError, match="frames"):
        GPDM().fit(np.zeros((2, 3)))
    with pytest.raises(RuntimeError, match="not fitted"):
        _ = GPDM().latent_points


def test_save_load_predicts_the_same(trajectory, tmp_path):
    model = GPDM("se3").fit(trajectory[:40], max_iter=40)
    path = save_gpdm(model, tmp_path / "model.npz", extra={"note": "test"}, extra_arrays={"mean": np.arange(3.0)})
    loaded, extra, arrays = load_gpdm(path)
    assert extra == {"note": "test"}
    np.testing.assert_array_equal(arrays["mean"], np.arange(3.0))
    np.testing.assert_array_equal(loaded.reconstruct(), model.reconstruct())
    np.testing.assert_array_equal(loaded.simulate(n_steps=5), model.simulate(n_steps=5))
    # a model file holds no pickles: numpy refuses object arrays when loading it
    with np.load(path, allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)


def test_load_rejects_other_files(tmp_path):
    bad = tmp_path / "not_a_model.npz"
    bad.write_bytes(b"hello")
    with pytest.raises(ModelFileError, match="not a mocap_gpdm model file"):
        load_gpdm(bad)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ModelFileError, match="metadata"):
        load_gpdm(tmp_path / "other.npz")


def test_step_distribution_is_a_projected_gaussian(trajectory):
    model = GPDM("se3").fit(trajectory[:40], max_iter=40)
    X = model.latent_points[:3]
    dist = model.step_distribution(X)
    samples = dist.sample(np.random.default_rng(0), 5)
    assert samples.shape == (5, 3, 8)
    mean, var = model.dynamics_predictive(X)
    assert mean.shape == (3, 6) and var.shape == (3,)


def test_checkpoint_and_resume(trajectory, tmp_path):
    ckpt = tmp_path / "ckpt.npz"
    first = GPDM("se3").fit(trajectory[:40], max_iter=20, checkpoint=lambda m: save_gpdm(m, ckpt), checkpoint_every=5)
    assert ckpt.exists()
    resumed = GPDM("se3").fit(trajectory[:40], max_iter=20, resume=load_gpdm(ckpt)[0])
    assert resumed.report_.objective <= first.report_.history[4] + 1e-9  # starts from the checkpoint, then improves
    with pytest.raises(ValueError, match="resume"):
        GPDM("se3").fit(trajectory[:30], resume=load_gpdm(ckpt)[0])


def test_ctrl_c_keeps_the_best_state(trajectory):
    def interrupt(iteration, value):
        if iteration == 5:
            raise KeyboardInterrupt

    model = GPDM("euclidean").fit(trajectory[:40], max_iter=100, callback=interrupt)
    assert "interrupted" in model.report_.message
    assert not model.report_.converged
    assert model.report_.objective <= min(model.report_.history) + 1e-9
    assert model.reconstruct().shape == (40, trajectory.shape[1])


def test_should_stop_ends_the_fit_like_ctrl_c(trajectory):
    """A flag (set by a signal handler) stops the fit at the next evaluation, keeping the best state."""
    calls = []

    def stop() -> bool:
        calls.append(1)
        return len(calls) > 8

    model = GPDM("euclidean").fit(trajectory[:40], max_iter=100, should_stop=stop)
    assert "interrupted" in model.report_.message and len(calls) == 9
    assert model.report_.objective <= min(model.report_.history) + 1e-9


def test_checkpoints_go_to_a_callable_every_ten_iterations(trajectory):
    seen = []
    GPDM("euclidean").fit(trajectory[:40], max_iter=35, checkpoint=lambda m: seen.append(m.report_.iterations))
    assert seen == [10, 20, 30]


def test_evaluation_seconds_times_one_evaluation_without_fitting(trajectory):
    model = GPDM("so3")
    seconds = model.evaluation_seconds(trajectory[:40], repeat=2)
    assert 0 < seconds < 5 and model.params_ is None
    with pytest.raises(ValueError, match="at least 3 frames"):
        model.evaluation_seconds(trajectory[:2])


def test_noise_floor_is_respected(trajectory):
    model = GPDM("euclidean", noise_floor=5e-2).fit(trajectory[:40], max_iter=50)
    assert model.observation_noise_ >= 5e-2 * (1 - 1e-9)


def test_small_fits_run_on_one_blas_thread(trajectory):
    """Multi-threaded LAPACK on ~100×100 matrices is many times slower on a busy machine."""
    import threadpoolctl

    seen = []

    def callback(iteration, value):
        seen.extend(i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas")

    GPDM("euclidean").fit(trajectory[:40], max_iter=3, callback=callback)
    assert seen and set(seen) == {1}


def test_fit_keeps_the_constructor_arguments(trajectory):
    """The fitted kernels and noises are observation_kernel_ etc.; the constructor's stay as given."""
    model = GPDM("euclidean", observation_noise=0.05).fit(trajectory[:40], max_iter=30)
    assert model.observation_kernel is None and model.dynamics_kernel is None and model.observation_noise == 0.05
    assert model.observation_noise_ != 0.05
    k_Y, k_X = model.initial_kernels()
    assert k_Y.describe() == model.observation_kernel_.describe()  # the gauges stay fixed
    again = GPDM("euclidean", observation_noise=0.05).fit(trajectory[:40], max_iter=30)
    np.testing.assert_array_equal(again.params_, model.params_)
