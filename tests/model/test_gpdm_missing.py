"""The GPDM objective with missing observations: one GP term per group of columns observed in
the same rows, its value against a column-by-column sum and its gradient against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.errors import InputError
from mocap_gpdm.model.conditioning import ConditionedGP
from mocap_gpdm.model.gpdm import GPDM
from mocap_gpdm.model.gpdm_objective import GPDMObjective
from mocap_gpdm.model.missing import column_groups, interpolate_missing, nan_standardise, observed_mask
from mocap_gpdm.model.persistence import load_gpdm, save_gpdm

from .conftest import NOISE
from .test_gpdm_objective import SECOND_ORDER, problem


def _mask(N: int = 12, D: int = 5) -> np.ndarray:
    """Frame 3 missing whole, columns 1-2 missing in frames 8-10 (a joint lost), column 4 in frame 0."""
    observed = np.ones((N, D), dtype=bool)
    observed[3] = False
    observed[8:11, 1:3] = False
    observed[0, 4] = False
    return observed


def _with_mask(obj: GPDMObjective, observed, inducing: int = 0) -> GPDMObjective:
    Y = np.where(observed, obj.Y, np.nan)
    return GPDMObjective(obj.latent, Y, obj.starts, obj.k_Y, obj.k_X, learn_dynamics_noise=obj.learn_noise_X,
                         balanced=obj.weight != 1.0, order=obj.order, inducing=inducing, observed=observed)  # fmt: skip


def test_groups_of_columns_by_their_observed_rows():
    groups = column_groups(_mask())
    assert [g.columns.tolist() for g in groups] == [[0, 3], [1, 2], [4]]
    assert groups[0].rows.tolist() == [r for r in range(12) if r != 3]
    assert groups[1].rows.tolist() == [0, 1, 2, 4, 5, 6, 7, 11]
    assert groups[2].rows.tolist() == [r for r in range(1, 12) if r != 3]


def test_a_full_mask_is_the_objective_without_one(rng):
    obj, x = problem("se3-se3", rng)
    full = _with_mask(obj, np.ones_like(obj.Y, dtype=bool))
    assert full.groups is None
    v0, g0 = obj(x)
    v1, g1 = full(x)
    assert v0 == v1 and np.array_equal(g0, g1)


def test_observation_term_is_the_sum_over_columns_of_their_observed_rows(rng):
    obj, x = problem("so3-chordal", rng)
    observed = _mask()
    masked = _with_mask(obj, observed)
    _, _, parts = masked.evaluate(x)
    u = masked.unpack(x)
    k_Y = masked.k_Y.clone_with_theta(u["theta_Y"])
    noise = float(np.exp(u["log_noise_Y"][0]))
    w = np.exp(u["log_scales"])
    X = masked.latent.points(u["latent"])
    expected = 0.0
    for d in range(obj.D):
        rows = np.flatnonzero(observed[:, d])
        gp = ConditionedGP(k_Y(X[rows]), (obj.Y[rows, d] * w[d])[:, None], noise)
        expected += gp.data_term() - rows.size * np.log(w[d])
    assert parts.observation == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(("case", "order"), [("euclidean-rbf+linear", 1), ("se3-mag", 1)]
                         + [(case, 2) for case in SECOND_ORDER])  # fmt: skip
@pytest.mark.parametrize("inducing", [0, 4])
def test_gradient_with_missing_entries_matches_finite_differences(case, order, inducing, rng):
    """Latents (also of the frame without observations), inducing inputs and hyperparameters."""
    obj, x = problem(case, rng, order=order, inducing=inducing)
    masked = _with_mask(obj, _mask(), inducing)
    assert len(masked.groups) == 3
    _, grad = masked(x)
    eps = 1e-6
    numeric = np.array([(masked(x + eps * e)[0] - masked(x - eps * e)[0]) / (2 * eps) for e in np.eye(x.size)])
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-5 * np.abs(numeric).max())


def test_observed_mask_and_its_errors():
    Y = np.arange(12.0).reshape(4, 3)
    assert observed_mask(Y) is None
    Y[1, 2] = np.nan
    assert observed_mask(Y).tolist() == [[True] * 3, [True, True, False], [True] * 3, [True] * 3]
    Y[2, 0] = np.inf
    with pytest.raises(InputError, match=r"entry \(2, 0\) is infinite"):
        observed_mask(Y)
    Y[:, 1] = np.nan
    Y[2, 0] = 0.0
    with pytest.raises(InputError, match="column 1 has no observed entry"):
        observed_mask(Y)


def test_objective_rejects_bad_masks(rng):
    obj, _ = problem("euclidean-rbf+linear", rng)
    with pytest.raises(InputError, match="mask of Y's shape"):
        GPDMObjective(obj.latent, obj.Y, obj.starts, obj.k_Y, obj.k_X, observed=np.ones((3, 3), dtype=bool))
    observed = np.ones_like(obj.Y, dtype=bool)
    observed[:, 2] = False
    with pytest.raises(InputError, match="column 2 has no observed entry"):
        GPDMObjective(obj.latent, obj.Y, obj.starts, obj.k_Y, obj.k_X, observed=observed)
    Y = obj.Y.copy()
    Y[0, 0] = np.nan
    with pytest.raises(InputError, match="observed mask"):
        GPDMObjective(obj.latent, Y, obj.starts, obj.k_Y, obj.k_X)


def test_interpolation_for_the_start_stays_within_each_sequence():
    Y = np.array([[0.0, 1.0], [np.nan, np.nan], [2.0, 3.0], [10.0, np.nan], [np.nan, np.nan], [14.0, np.nan]])
    filled = interpolate_missing(Y, [0, 3])
    np.testing.assert_array_equal(filled[:, 0], [0.0, 1.0, 2.0, 10.0, 12.0, 14.0])
    np.testing.assert_array_equal(filled[:, 1], [1.0, 2.0, 3.0, 2.0, 2.0, 2.0])  # no observation in sequence 2
    mean, std, Yn = nan_standardise(Y)
    assert mean[1] == pytest.approx(2.0) and std[1] == pytest.approx(1.0)
    assert np.isnan(Yn[1, 0]) and Yn[0, 1] == pytest.approx(-1.0)


# ---------------------------------------------------------------------------- fits with gaps
def _gaps(Y: np.ndarray) -> np.ndarray:
    """Frames 30-35 missing whole; columns 0-5 (a 'joint') missing in frames 50-62."""
    gappy = Y.copy()
    gappy[30:36] = np.nan
    gappy[50:63, :6] = np.nan
    return gappy


@pytest.mark.parametrize("inducing", [0, 30])
def test_a_fit_with_gaps_predicts_the_missing_entries(trajectory, inducing):
    Y = trajectory[:80]
    gappy = _gaps(Y)
    model = GPDM("se3", order=2, inducing=inducing).fit(gappy)
    assert model.report_.converged, model.report_.message
    assert model.observed_ is not None and model.observed_.sum() == np.isfinite(gappy).sum()
    mean, std = model.missing_predictions()
    missing = np.isnan(gappy)
    err = mean[missing] - Y[missing]
    rmse = np.sqrt(np.mean(err**2))
    spread = np.sqrt(np.mean((Y - Y.mean(0)) ** 2))
    linear = interpolate_missing(gappy, [0])[missing] - Y[missing]
    assert rmse < 0.5 * np.sqrt(np.mean(linear**2))  # the latent dynamics know the motion; a straight line does not
    assert rmse < 0.1 * spread
    assert np.all(std[missing] > 0) and np.all(std[missing] >= std[~missing].min())
    inside = np.mean(np.abs(err) <= 1.645 * std[missing])  # measured 0.98-0.99
    _, gp_only = model.missing_predictions(latent_uncertainty=False)
    narrow = np.mean(np.abs(err) <= 1.645 * gp_only[missing])  # measured 0.47-0.67: the latents' share is missing
    assert inside >= 0.85 and narrow < inside and np.all(gp_only <= std + 1e-15)
    np.testing.assert_allclose(mean[~missing], Y[~missing], atol=4 * NOISE)  # at the noise level where observed
    # every prediction of the model works on the completed observations
    assert np.all(np.isfinite(model.reconstruct())) and np.all(np.isfinite(model.simulate(n_steps=5)))


def test_a_model_with_gaps_round_trips(trajectory, tmp_path):
    gappy = _gaps(trajectory[:80])
    model = GPDM("so3").fit(gappy, max_iter=60)
    save_gpdm(model, tmp_path / "gappy.npz")
    loaded, _, _ = load_gpdm(tmp_path / "gappy.npz")
    assert np.array_equal(np.isnan(loaded.observed_observations), np.isnan(gappy))  # the file says what was observed
    assert np.array_equal(loaded.observed_, model.observed_)
    (mean_l, std_l), (mean_m, std_m) = loaded.missing_predictions(), model.missing_predictions()
    np.testing.assert_array_equal(mean_l, mean_m)
    np.testing.assert_allclose(std_l, std_m, rtol=1e-6)  # the loaded model rebuilds the objective for the Laplace step
    np.testing.assert_array_equal(loaded.reconstruct(), model.reconstruct())


def test_fit_rejects_infinite_entries_and_empty_columns(trajectory):
    Y = trajectory[:20].copy()
    Y[3, 1] = np.inf
    with pytest.raises(InputError, match=r"entry \(3, 1\) is infinite"):
        GPDM("euclidean").fit(Y)
    Y[3, 1] = 0.0
    Y[:, 4] = np.nan
    with pytest.raises(InputError, match="column 4 has no observed entry"):
        GPDM("euclidean").fit(Y)
