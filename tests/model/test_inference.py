"""Latent states of new frames (``GPDM.infer``): the objective's gradient, recovery of the
training latents, and frames the model never saw."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.io import load_clip, sample_clip_path
from mocap_gpdm.model.gpdm import GPDM
from mocap_gpdm.model.inference import (
    PredictiveTerm,
    _TrajectoryObjective,
    aligned_rows,
    masked_sqdist,
    nearest_windows,
)
from mocap_gpdm.model.transitions import Transitions
from mocap_gpdm.observations import observations_from_clip

HEADING = {"root": "heading_velocity", "center": False, "drop_constant": False}


@pytest.fixture(scope="module")
def walk_rows():
    """The sample walk at 15 Hz: 120 rows, the first 90 for training, the last 30 held out."""
    clip = load_clip(sample_clip_path()).subsample(4)
    return observations_from_clip(clip, **HEADING).Y


@pytest.fixture(scope="module")
def between_rows():
    """Frames of the same walk half-way between the training rows' frames: never seen by the model."""
    clip = load_clip(sample_clip_path()).subsample(4, 2)
    return observations_from_clip(clip, **HEADING).Y


@pytest.fixture(scope="module", params=[("se3", 2, False), ("se3", 1, True), ("so3", 1, False), ("euclidean", 2, True)],
                ids=lambda p: f"{p[0]}-order{p[1]}{'-mean' if p[2] else ''}")  # fmt: skip
def fitted(request, walk_rows):
    latent, order, mean = request.param
    return GPDM(latent, order=order, mean_last_step=mean).fit(walk_rows[:90], max_iter=300)


def _numeric_gradient(f, x, eps=1e-6):
    return np.array([(f(x + eps * e)[0] - f(x - eps * e)[0]) / (2 * eps) for e in np.eye(x.size)])


@pytest.mark.parametrize("with_metric", [False, True])
def test_trajectory_objective_gradient_matches_finite_differences(fitted, walk_rows, with_metric, rng):
    model = fitted
    D = walk_rows.shape[1]
    metric = None
    if with_metric:
        A = rng.normal(size=(D, D))
        metric = A @ A.T / D
    Yn = (walk_rows[95:99] - model.y_mean_) / model.y_std_
    obs = PredictiveTerm(model.observation_kernel_, model.observation_support_, model.observation_gp_,
                         model.observation_noise_)  # fmt: skip
    dyn = PredictiveTerm(model.dynamics_kernel_, model.dynamics_support_, model.dynamics_gp_, model.dynamics_noise_)
    M = np.diag(model.scales_**2) if metric is None else metric
    transitions = Transitions.of([0], 6, model.order, model.mean_last_step)
    obj = _TrajectoryObjective(model.latent, transitions, obs, dyn, Yn, M, 1.7)
    x = model.params_[40:46].ravel() + 0.02 * rng.normal(size=6 * model.latent.param_dim)
    _, grad = obj(x)
    numeric = _numeric_gradient(obj, x)
    np.testing.assert_allclose(grad, numeric, rtol=1e-4, atol=1e-4 * np.abs(numeric).max())


def test_infer_recovers_the_training_latents(fitted, walk_rows):
    model = fitted
    result = model.infer(walk_rows[30:38], max_iter=300)
    X = model.latent_points
    spread = float(np.sqrt(np.mean(np.var(X, axis=0))))
    assert result.points.shape == (8, X.shape[1])
    assert result.start_rows[0] == 30  # warm-started from the very window
    # the context's states are a test point's MAP, not the training objective's: close, not equal
    assert np.max(np.linalg.norm(result.points - X[30:38], axis=1)) < 0.05 * spread


def test_infer_reconstructs_unseen_frames_better_than_the_nearest_training_state(fitted, between_rows):
    model = fitted
    held = between_rows[40:50]
    result = model.infer(held, max_iter=300)
    w = model.scales_

    def error(Y):
        return float(np.sqrt(np.mean(((Y - held) / model.y_std_ * w) ** 2)))

    train = model._Yn * w
    query = (held - model.y_mean_) / model.y_std_ * w
    nearest = np.argmin(((train[:, None] - query[None]) ** 2).sum(-1), axis=0)
    assert error(model.reconstruct(result.points)) < error(model.reconstruct(model.latent_points[nearest]))


def test_infer_with_a_future_returns_the_whole_trajectory(walk_rows):
    model = GPDM("se3").fit(walk_rows[:60], max_iter=100)
    result = model.infer(walk_rows[60:64], n_future=5)
    assert result.points.shape == (9, 8)
    q = result.points[:, :4]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)


def test_infer_validates_its_input(walk_rows):
    model = GPDM("euclidean").fit(walk_rows[:40], max_iter=20)
    with pytest.raises(ValueError, match="shape"):
        model.infer(walk_rows[:3, :5])
    with pytest.raises(ValueError, match="not all missing"):
        model.infer(np.full((3, walk_rows.shape[1]), np.nan))
    with pytest.raises(ValueError, match="n_future"):
        model.infer(walk_rows[:3], n_future=-1)
    with pytest.raises(ValueError, match="metric"):
        model.infer(walk_rows[:3], metric=np.eye(2))
    with pytest.raises(ValueError, match="start_rows"):
        model.infer(walk_rows[:3], start_rows=[400])
    with pytest.raises(ValueError, match="fitted"):
        GPDM("se3").infer(walk_rows[:3])


def test_nearest_windows_stay_inside_sequences_and_apart():
    Y = np.zeros((10, 1))
    Y[[2, 3, 7, 8], 0] = [1.0, 2.0, 1.0, 2.1]
    query = np.array([[1.0], [2.0]])
    assert nearest_windows(Y, [0], query, 2) == [2, 7]
    # a window may not straddle the start of the second sequence at row 3
    assert nearest_windows(Y, [0, 3], query, 1) == [7]
    # a forecast of 4 frames starts from a window with 4 frames after it (here the one at row 2)
    assert nearest_windows(Y, [0], query, 1, follow=4) == [2]
    # no sequence as long as the query: the rows nearest its first row
    assert nearest_windows(Y[:4], [0, 1, 2, 3], np.ones((3, 1)), 1) == [2]


def test_masked_sqdist_is_the_distance_over_each_query_rows_observed_entries(rng):
    A, B = rng.normal(size=(7, 5)), rng.normal(size=(4, 5))
    B[1, [0, 3]] = np.nan
    B[2] = np.nan
    seen = ~np.isnan(B)
    brute = np.array([[np.sum((a[s] - b[s]) ** 2) for b, s in zip(B, seen, strict=True)] for a in A])
    np.testing.assert_allclose(masked_sqdist(A, B), brute, atol=1e-12)
    np.testing.assert_allclose(masked_sqdist(A, B[[0, 3]]), ((A[:, None] - B[None, [0, 3]]) ** 2).sum(-1), atol=1e-12)


def test_aligned_rows_replay_a_stretch_and_carry_it_through_a_gap():
    # two training sequences: rows 0-9 a ramp, rows 10-19 the same ramp shifted by 100
    Y = np.concatenate([np.arange(10.0), 100.0 + np.arange(10.0)])[:, None]
    query = np.array([2.0, 3.0, np.nan, np.nan, 6.0, 7.0])[:, None]
    np.testing.assert_array_equal(aligned_rows(Y, [0, 10], query), [2, 3, 4, 5, 6, 7])
    # a query that moves from one sequence to the other jumps once, where it must
    query = np.array([7.0, 8.0, 9.0, 104.0, 105.0])[:, None]
    np.testing.assert_array_equal(aligned_rows(Y, [0, 10], query), [7, 8, 9, 14, 15])
    # a sequence's first row is never reached by continuing from the row before it
    query = np.array([9.0, 100.0])[:, None]
    assert aligned_rows(Y, [0, 10], query, jump_frames=0.0).tolist() == [9, 10]


def test_a_masked_row_costs_what_its_observed_entries_cost(fitted, walk_rows, rng):
    model = fitted
    obs = PredictiveTerm(model.observation_kernel_, model.observation_support_, model.observation_gp_,
                         model.observation_noise_)  # fmt: skip
    X = model.latent_points[50:53]
    T = (walk_rows[95:98] - model.y_mean_) / model.y_std_
    observed = np.ones(T.shape, dtype=bool)
    observed[0, :10] = False
    observed[2, 5:] = False
    M = np.diag(model.scales_**2)
    value, _, _ = obs.nll(X, np.where(observed, T, 0.0), M, observed)
    parts = 0.0
    for i in range(3):  # each row alone, with only its observed columns (metric restricted to them)
        o = observed[i]
        sub = PredictiveTerm(model.observation_kernel_, model.observation_support_, model.observation_gp_,
                             model.observation_noise_)  # fmt: skip
        sub.alpha = model.observation_gp_.alpha[:, o]
        parts += sub.nll(X[i : i + 1], T[i : i + 1, o], M[np.ix_(o, o)])[0]
    np.testing.assert_allclose(value, parts, rtol=1e-9)


def test_trajectory_objective_with_missing_entries_has_the_right_gradient(fitted, walk_rows, rng):
    model = fitted
    Yn = (walk_rows[95:100] - model.y_mean_) / model.y_std_
    Yn[1, 3:20] = np.nan
    Yn[2] = np.nan  # a frame only the dynamics place
    obs = PredictiveTerm(model.observation_kernel_, model.observation_support_, model.observation_gp_,
                         model.observation_noise_)  # fmt: skip
    dyn = PredictiveTerm(model.dynamics_kernel_, model.dynamics_support_, model.dynamics_gp_, model.dynamics_noise_)
    transitions = Transitions.of([0], 5, model.order, model.mean_last_step)
    obj = _TrajectoryObjective(model.latent, transitions, obs, dyn, Yn, np.diag(model.scales_**2), 1.0)
    x = model.params_[40:45].ravel() + 0.02 * rng.normal(size=5 * model.latent.param_dim)
    value, grad = obj(x)
    assert np.isfinite(value)
    numeric = _numeric_gradient(obj, x)
    np.testing.assert_allclose(grad, numeric, rtol=1e-4, atol=1e-4 * np.abs(numeric).max())


def test_predict_missing_fills_lost_columns_of_unseen_frames(walk_rows, between_rows):
    model = GPDM("se3").fit(walk_rows[:90], max_iter=300)
    truth = between_rows[30:60]
    Y = truth.copy()
    lost = np.s_[10:18, 20:40]
    Y[lost] = np.nan
    Y[24:26] = np.nan
    start = aligned_rows(model._Yn * model.scales_, model.sequence_starts_,
                         (Y - model.y_mean_) / model.y_std_ * model.scales_)  # fmt: skip
    mean, std, result = model.predict_missing(Y, init=model.params_[start])
    missing = np.isnan(Y)
    assert result.points.shape[0] == 30 and np.all(np.isfinite(mean)) and np.all(std > 0)
    z = ((mean - truth) / model.y_std_)[missing]
    column_mean = ((np.nanmean(Y, axis=0) - truth) / model.y_std_)[missing]
    assert np.sqrt(np.mean(z**2)) < 0.5 * np.sqrt(np.mean(column_mean**2))
    _, std_fixed, _ = model.predict_missing(Y, init=model.params_[start], latent_uncertainty=False)
    assert np.all(std[missing] >= std_fixed[missing] - 1e-12)  # the states' uncertainty only adds
    np.testing.assert_allclose(std[~missing.any(axis=1)], std_fixed[~missing.any(axis=1)])


def test_infer_takes_missing_entries_and_an_explicit_start(walk_rows):
    model = GPDM("euclidean").fit(walk_rows[:40], max_iter=20)
    Y = walk_rows[10:16].copy()
    Y[2:4] = np.nan
    result = model.infer(Y, init=model.params_[10:16])
    assert result.points.shape == (6, model.latent_points.shape[1]) and result.start_rows == ()
    with pytest.raises(ValueError, match="init"):
        model.infer(Y, init=model.params_[:3])
    Y[0, 0] = np.inf
    with pytest.raises(ValueError, match="NaN where missing"):
        model.infer(Y)
