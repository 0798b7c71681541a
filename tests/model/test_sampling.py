"""Sampled latent trajectories (``GPDM.sample_trajectories``): one-step moments against the
dynamics predictive, the projected Gaussian of a step, reproducibility, vectorisation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from mocap_gpdm.errors import InputError
from mocap_gpdm.geometry import quaternion_from_rotation_vector, velocity_from_dual_quaternions
from mocap_gpdm.model.gpdm import GPDM


@pytest.fixture(scope="module")
def observations():
    """60 frames of a periodic SE(3) motion through a random linear map, with noise."""
    rng = np.random.default_rng(3)
    t = np.arange(60) * 0.2
    rotvec = np.stack([0.8 * np.sin(t), 0.5 * np.cos(t), 0.3 * np.sin(2 * t)], axis=1)
    translation = np.stack([np.cos(t), np.sin(t), 0.3 * np.sin(2 * t)], axis=1)
    features = np.concatenate([quaternion_from_rotation_vector(rotvec), translation], axis=1)
    return features @ rng.normal(size=(7, 12)) + 0.01 * rng.normal(size=(60, 12))


@pytest.fixture(scope="module", params=[("se3", 1), ("se3", 2), ("so3", 2), ("euclidean", 2)],
                ids=lambda p: f"{p[0]}-order{p[1]}")  # fmt: skip
def model(request, observations):
    latent, order = request.param
    return GPDM(latent, order=order).fit(observations, max_iter=60)


def _start(model):
    X = model.latent_points
    return X[-1], X[-2]


def test_one_step_moments_match_the_dynamics_predictive(model):
    x, before = _start(model)
    n = 40_000
    drawn = model.sample_trajectories(x, 1, n, np.random.default_rng(0), previous=before)
    mean, var = model.dynamics_predictive(x[None], before[None], noise=True)
    if model.latent.name == "se3":
        v = velocity_from_dual_quaternions(np.broadcast_to(x, (n, 8)), drawn.points[:, 1])
    elif model.latent.name == "so3":
        from mocap_gpdm.geometry import central_projection_inverse

        v = central_projection_inverse(np.broadcast_to(x, (n, 4)), drawn.points[:, 1])
    else:  # Wang's GPDM: the targets are the next states
        v = drawn.points[:, 1]
    sd = np.sqrt(var[0])
    np.testing.assert_allclose(v.mean(axis=0), mean[0], atol=5 * sd / np.sqrt(n))
    cov = np.cov(v.T)
    np.testing.assert_allclose(np.diag(cov), var[0], rtol=0.05)
    off = cov - np.diag(np.diag(cov))
    assert np.max(np.abs(off)) < 0.05 * var[0]  # var · I: no correlation between the m targets


def test_one_step_is_a_draw_of_the_step_distribution(model):
    """Same law as ``step_distribution(x).sample`` (on R^d: the Gaussian of the next state):
    the mean log-density of our draws and of theirs agree."""
    x, before = _start(model)
    ours = model.sample_trajectories(x, 1, 20_000, np.random.default_rng(1), previous=before).points[:, 1]
    if model.latent.projected:
        dist = model.step_distribution(x[None], before[None])
        theirs = dist.sample(np.random.default_rng(2), 20_000)[:, 0]
        a, b = dist.logpdf(ours[:, None])[:, 0], dist.logpdf(theirs[:, None])[:, 0]
    else:
        mean, var = model.dynamics_predictive(x[None], before[None], noise=True)
        gauss = multivariate_normal(mean[0], var[0] * np.eye(mean.shape[1]))
        a, b = gauss.logpdf(ours), gauss.logpdf(gauss.rvs(20_000, random_state=np.random.default_rng(2)))
    assert abs(a.mean() - b.mean()) < 5 * np.hypot(a.std(), b.std()) / np.sqrt(20_000)


def test_zero_variance_is_the_mean_prediction(model):
    x, before = _start(model)
    drawn = model.sample_trajectories(x, 8, 3, np.random.default_rng(0), previous=before, variance_scale=0.0)
    mean = model.simulate(x, 8, previous=before)
    for s in range(3):
        np.testing.assert_allclose(drawn.points[s], mean, atol=1e-12)
    np.testing.assert_allclose(drawn.observations[0], model.reconstruct(mean), atol=1e-10)


def test_samples_are_reproducible_and_seeds_differ(model):
    x, before = _start(model)
    a = model.sample_trajectories(x, 5, 4, np.random.default_rng(7), previous=before)
    b = model.sample_trajectories(x, 5, 4, np.random.default_rng(7), previous=before)
    c = model.sample_trajectories(x, 5, 4, np.random.default_rng(8), previous=before)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.observations, b.observations)
    assert not np.allclose(a.points[:, 1:], c.points[:, 1:])
    assert a.points.shape == (4, 6, model.latent_points.shape[1]) and a.observations.shape == (4, 6, 12)
    np.testing.assert_array_equal(a.points[:, 0], np.broadcast_to(x, (4, x.shape[0])))


def test_a_step_moves_every_sample_at_once(model, monkeypatch):
    """No per-sample loop: one dynamics evaluation per step, on all the samples' states."""
    x, before = _start(model)
    calls = []
    original = type(model).dynamics_predictive

    def counting(self, X, previous=None, **kw):
        calls.append(np.shape(X))
        return original(self, X, previous, **kw)

    monkeypatch.setattr(type(model), "dynamics_predictive", counting)
    model.sample_trajectories(x, 7, 50, np.random.default_rng(0), previous=before)
    assert calls == [(50, x.shape[0])] * 7


def test_each_sample_conditions_on_its_own_history(model):
    """Two steps from one start: the second step's mean is the dynamics mean at the sample's own state."""
    x, before = _start(model)
    drawn = model.sample_trajectories(x, 2, 6, np.random.default_rng(4), previous=before)
    X1, X2 = drawn.points[:, 1], drawn.points[:, 2]
    mean, var = model.dynamics_predictive(X1, np.broadcast_to(x, X1.shape), noise=True)
    # the realised second step lies within a few sd of the sample's own predictive mean
    mean_state = model.latent.step(X1, mean)
    gap = np.linalg.norm(X2 - mean_state, axis=1)
    spread = np.linalg.norm(model.latent.step(X1, mean) - model.latent.step(X1, mean + np.sqrt(var)[:, None]), axis=1)
    assert np.all(gap < 8 * spread)
    # and the samples' second-step means differ (they do not share one history)
    assert np.ptp(mean, axis=0).max() > 0


def test_observation_noise_adds_the_observation_predictive_spread(model):
    x, before = _start(model)
    plain = model.sample_trajectories(x, 0, 20_000, np.random.default_rng(0), previous=before)
    noisy = model.sample_trajectories(x, 0, 20_000, np.random.default_rng(0), previous=before, observation_noise=4.0)
    np.testing.assert_allclose(plain.observations[:, 0], np.broadcast_to(model.reconstruct(x[None])[0], (20_000, 12)))
    Ks = model.observation_kernel_(x[None], model.observation_support_)
    var = model.observation_gp_.variance(Ks, model.observation_kernel_.diag(x[None]))[0] + model.observation_noise_
    expected = np.sqrt(4.0 * var) / model.scales_ * model.y_std_
    np.testing.assert_allclose(noisy.observations[:, 0].std(axis=0), expected, rtol=0.03)


def test_bad_arguments_are_clear_errors(model):
    x, before = _start(model)
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="n_samples"):
        model.sample_trajectories(x, 3, 0, rng)
    with pytest.raises(InputError, match="n_steps"):
        model.sample_trajectories(x, -1, 2, rng)
    with pytest.raises(InputError, match="rng"):
        model.sample_trajectories(x, 3, 2, 0)
    with pytest.raises(InputError, match="start"):
        model.sample_trajectories(x[:-1], 3, 2, rng)
    with pytest.raises(InputError, match="variance_scale"):
        model.sample_trajectories(x, 3, 2, rng, variance_scale=-1.0)
    with pytest.raises(InputError, match="observation_noise"):
        model.sample_trajectories(x, 3, 2, rng, observation_noise=float("nan"))
    with pytest.raises(InputError, match="fitted"):
        GPDM("se3").sample_trajectories(x, 3, 2, rng)


def test_observation_misfit_is_about_one_on_the_model_s_own_draws(model):
    """Rows drawn from the observation GP's predictive have a misfit near 1; shifted rows more."""
    X = model.latent_points[::3]
    n = 400
    rng = np.random.default_rng(0)
    Y = np.concatenate([model.sample_trajectories(x, 0, n, rng, observation_noise=1.0).observations[:, 0] for x in X])
    states = np.repeat(X, n, axis=0)
    assert model.observation_misfit(Y, states) == pytest.approx(1.0, rel=0.05)
    assert model.observation_misfit(Y + 3 * model.y_std_, states) > 10
    with pytest.raises(InputError, match="row"):
        model.observation_misfit(Y[:, :-1], states)


def test_correlated_observation_noise_is_an_ar1_from_zero(model):
    """With ``noise_correlation`` ρ the noise has variance (1 - ρ^2k) of the full one at step k
    and lag-one correlation ρ; the latent draws are those of independent noise (same seed)."""
    x, before = _start(model)
    rho, n = 0.8, 8_000
    kw = {"previous": before, "variance_scale": 0.0, "observation_noise": 4.0}
    plain = model.sample_trajectories(x, 6, n, np.random.default_rng(0), previous=before, variance_scale=0.0)
    ar = model.sample_trajectories(x, 6, n, np.random.default_rng(1), noise_correlation=rho, **kw)
    iid = model.sample_trajectories(x, 6, n, np.random.default_rng(2), **kw)
    e_ar, e_iid = ar.observations - plain.observations, iid.observations - plain.observations
    np.testing.assert_array_equal(e_ar[:, 0], 0.0)  # the start is the start
    for k in (1, 3, 6):
        ratio = e_ar[:, k].var(axis=0) / e_iid[:, k].var(axis=0)
        np.testing.assert_allclose(ratio, 1 - rho ** (2 * k), rtol=0.12)
    corr = [np.corrcoef(e_ar[:, 5, d], e_ar[:, 6, d])[0, 1] for d in range(3)]
    np.testing.assert_allclose(corr, np.sqrt((1 - rho**10) / (1 - rho**12)) * rho, atol=0.04)
    with pytest.raises(InputError, match="noise_correlation"):
        model.sample_trajectories(x, 2, 2, np.random.default_rng(0), noise_correlation=1.0)
