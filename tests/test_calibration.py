"""Scores of probabilistic forecasts: interval coverage, the energy score, the random walk."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from mocap_gpdm.calibration import GaussianRandomWalk, energy_score, interval_hits
from mocap_gpdm.errors import InputError


def test_intervals_of_the_true_distribution_cover_their_level(rng):
    samples = rng.standard_normal((400, 2000))
    truth = rng.standard_normal(2000)
    coverage = interval_hits(samples, truth, (0.5, 0.9)).mean(axis=1)
    np.testing.assert_allclose(coverage, [0.5, 0.9], atol=0.03)
    # too narrow a forecast under-covers
    narrow = interval_hits(0.3 * samples, truth, (0.5, 0.9)).mean(axis=1)
    assert np.all(narrow < [0.25, 0.5])


def test_interval_hits_by_hand():
    samples = np.arange(1.0, 102.0)[:, None]  # 1 … 101: quantiles 0.05/0.95 are 6 and 96
    hits = interval_hits(samples, np.array([5.0]), (0.9,))
    assert hits.shape == (1, 1) and not hits[0, 0]
    assert interval_hits(samples, np.array([6.0]), (0.9,))[0, 0]
    assert not interval_hits(samples, np.array([np.nan]), (0.9,))[0, 0]  # missing: no hit


def test_energy_score_of_a_point_forecast_is_its_error():
    X = np.array([[[3.0, 4.0]]])
    np.testing.assert_allclose(energy_score(X, np.zeros((1, 2))), [5.0])


def test_energy_score_in_one_dimension_is_the_crps_of_the_gaussian(rng):
    """d = 1: ES = CRPS, closed form for N(μ, σ²) (Gneiting and Raftery 2007, eq. 21)."""
    mu, sigma, y = 0.3, 1.7, -0.8
    X = mu + sigma * rng.standard_normal((200, 400, 1))  # 400 independent estimates from 200 samples
    z = (y - mu) / sigma
    crps = sigma * (z * (2 * norm.cdf(z) - 1) + 2 * norm.pdf(z) - 1 / np.sqrt(np.pi))
    assert energy_score(X, np.full((400, 1), y)).mean() == pytest.approx(crps, rel=0.015)


def test_energy_score_prefers_the_true_distribution(rng):
    truth = rng.standard_normal((300, 5))
    true = energy_score(rng.standard_normal((200, 300, 5)), truth).mean()
    wide = energy_score(3.0 * rng.standard_normal((200, 300, 5)), truth).mean()
    narrow = energy_score(0.2 * rng.standard_normal((200, 300, 5)), truth).mean()
    shifted = energy_score(1.0 + rng.standard_normal((200, 300, 5)), truth).mean()
    assert true < min(wide, narrow, shifted)


def test_energy_score_leaves_missing_coordinates_out(rng):
    X = rng.standard_normal((50, 4, 3))
    y = rng.standard_normal((4, 3))
    y_missing = y.copy()
    y_missing[1, 2] = np.nan
    expected = energy_score(X[:, :, :2], y[:, :2])[1]
    assert energy_score(X, y_missing)[1] == pytest.approx(expected)


def test_random_walk_recovers_its_steps_and_spreads_as_the_square_root_of_time(rng):
    A = rng.standard_normal((3, 3))
    cov = A @ A.T + 0.1 * np.eye(3)
    drift = np.array([0.5, 0.0, -0.2])
    steps = drift + rng.standard_normal((20_000, 3)) @ np.linalg.cholesky(cov).T
    walk = GaussianRandomWalk.fit([np.cumsum(steps[:10_000], axis=0), np.cumsum(steps[10_000:], axis=0)])
    np.testing.assert_allclose(walk.drift, drift, atol=0.05)
    np.testing.assert_allclose(walk.covariance, cov, atol=0.1 * np.max(np.abs(cov)))
    draws = walk.sample(np.zeros(3), 9, 20_000, np.random.default_rng(1))
    assert draws.shape == (20_000, 9, 3)
    np.testing.assert_allclose(np.cov(draws[:, 8].T), 9 * walk.covariance, rtol=0.06, atol=0.05)
    np.testing.assert_allclose(draws[:, 3].mean(axis=0), 4 * walk.drift, atol=0.1)


def test_random_walk_with_more_coordinates_than_steps_still_samples(rng):
    walk = GaussianRandomWalk.fit([rng.standard_normal((5, 12))])  # covariance of rank 3
    draws = walk.sample(np.zeros(12), 4, 10, rng)
    assert draws.shape == (10, 4, 12) and np.all(np.isfinite(draws))


def test_bad_input_is_a_clear_error(rng):
    with pytest.raises(InputError, match="shape"):
        energy_score(rng.standard_normal((5, 3, 2)), np.zeros((3, 3)))
    with pytest.raises(InputError, match="levels"):
        interval_hits(rng.standard_normal((5, 3)), np.zeros(3), (1.2,))
    with pytest.raises(InputError, match="steps"):
        GaussianRandomWalk.fit([np.zeros((2, 3))])
    with pytest.raises(InputError, match="same width"):
        GaussianRandomWalk.fit([np.zeros((5, 3)), np.zeros((5, 2))])
    with pytest.raises(InputError, match="last"):
        GaussianRandomWalk.fit([rng.standard_normal((5, 3))]).sample(np.zeros(2), 3, 2, rng)
