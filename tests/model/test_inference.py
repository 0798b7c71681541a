"""Latent states of new frames (``GPDM.infer``): the objective's gradient, recovery of the
training latents, and frames the model never saw."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.io import load_clip, sample_clip_path
from mocap_gpdm.model.gpdm import GPDM
from mocap_gpdm.model.gpdm_objective import Transitions
from mocap_gpdm.model.inference import PredictiveTerm, _TrajectoryObjective, nearest_windows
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
    with pytest.raises(ValueError, match="finite"):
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
