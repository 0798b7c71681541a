"""The VFE bound of InducingGP against dense formulas, the exact GP, and finite differences."""

import numpy as np
import pytest

from mocap_gpdm.model.conditioning import ConditionedGP
from mocap_gpdm.model.inducing import InducingGP
from mocap_gpdm.model.kernels import RBF

from .test_latent import numeric_gradient

N, M, C = 40, 9, 3


@pytest.fixture
def problem():
    rng = np.random.default_rng(7)
    X = rng.normal(size=(N, 2))
    Z = X[rng.choice(N, M, replace=False)] + 0.1 * rng.normal(size=(M, 2))
    T = np.sin(X @ rng.normal(size=(2, C))) + 0.1 * rng.normal(size=(N, C))
    k = RBF(2, variance=1.3, length_scale=0.8)
    return k, X, Z, T, 0.05


def _dense_bound(K_ff, K_uu, K_fu, T, noise):
    """log N(T | 0, Q + σ²I) - c/(2σ²) tr(K_ff - Q), summed over columns, written out densely."""
    Q = K_fu @ np.linalg.solve(K_uu, K_fu.T)
    S = Q + noise * np.eye(len(T))
    _, logdet = np.linalg.slogdet(S)
    c = T.shape[1]
    return (-0.5 * c * logdet - 0.5 * np.sum(T * np.linalg.solve(S, T)) - 0.5 * len(T) * c * np.log(2 * np.pi)
            - 0.5 * c * np.trace(K_ff - Q) / noise)  # fmt: skip


def _gp(k, X, Z, T, noise):
    return InducingGP(k(Z), k(X, Z), k.diag(X), T, noise)


def test_bound_matches_the_dense_formula(problem):
    k, X, Z, T, noise = problem
    gp = _gp(k, X, Z, T, noise)
    assert gp.log_marginal_likelihood() == pytest.approx(_dense_bound(k(X), k(Z), k(X, Z), T, noise), rel=1e-10)


def test_bound_is_the_exact_likelihood_when_the_inducing_inputs_are_the_training_inputs(problem):
    k, X, _, T, noise = problem
    exact = ConditionedGP(k(X), T, noise)
    sparse = _gp(k, X, X, T, noise)
    assert sparse.jitter == 0.0
    assert sparse.log_marginal_likelihood() == pytest.approx(exact.log_marginal_likelihood(), rel=1e-9)
    Xs = np.linspace(-2, 2, 11)[:, None] * np.ones((1, 2))
    np.testing.assert_allclose(sparse.mean(k(Xs, X)), exact.mean(k(Xs, X)), atol=1e-7)
    np.testing.assert_allclose(sparse.variance(k(Xs, X), k.diag(Xs)), exact.variance(k(Xs, X), k.diag(Xs)), atol=1e-7)


def test_bound_is_below_the_exact_likelihood(problem):
    k, X, Z, T, noise = problem
    exact = ConditionedGP(k(X), T, noise).log_marginal_likelihood()
    for m in (2, 5, M):
        assert _gp(k, X, Z[:m], T, noise).log_marginal_likelihood() < exact


def test_predictions_match_titsias_dense_posterior(problem):
    k, X, Z, T, noise = problem
    gp = _gp(k, X, Z, T, noise)
    K_uu, K_fu = k(Z), k(X, Z)
    Sigma = np.linalg.inv(K_uu + K_fu.T @ K_fu / noise)
    Xs = np.random.default_rng(1).normal(size=(6, 2))
    K_su = k(Xs, Z)
    np.testing.assert_allclose(gp.mean(K_su), K_su @ Sigma @ K_fu.T @ T / noise, rtol=1e-8, atol=1e-10)
    var = k.diag(Xs) - np.sum(K_su @ (np.linalg.inv(K_uu) - Sigma) * K_su, axis=1)
    np.testing.assert_allclose(gp.variance(K_su, k.diag(Xs)), var, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(gp.variance_matrix(), np.linalg.inv(K_uu) - Sigma, rtol=1e-6, atol=1e-8)


def test_gradients_against_finite_differences(problem):
    k, X, Z, T, noise = problem
    K_uu, K_fu, kd = k(Z), k(X, Z), k.diag(X)
    g = InducingGP(K_uu, K_fu, kd, T, noise).gradients()

    def term(K_uu=K_uu, K_fu=K_fu, kd=kd, T=T, noise=noise):
        return InducingGP(K_uu, K_fu, kd, T, noise).data_term()

    # K_uu enters symmetrically: perturb both triangles and compare the symmetric derivative
    fd_uu = numeric_gradient(lambda A: term(K_uu=0.5 * (A + A.T)), K_uu)
    np.testing.assert_allclose(g.K_uu, 0.5 * (fd_uu + fd_uu.T), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(g.K_fu, numeric_gradient(lambda A: term(K_fu=A), K_fu), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(g.targets, numeric_gradient(lambda A: term(T=A), T), rtol=1e-5, atol=1e-5)
    assert g.k_diag * N == pytest.approx(numeric_gradient(lambda a: term(kd=kd + a[0]), np.zeros(1))[0], rel=1e-6)
    assert g.noise == pytest.approx(numeric_gradient(lambda a: term(noise=a[0]), np.array([noise]))[0], rel=1e-5)


def test_bad_input_is_refused(problem):
    k, X, Z, T, noise = problem
    with pytest.raises(ValueError, match="positive noise"):
        _gp(k, X, Z, T, 0.0)
    with pytest.raises(ValueError, match="do not fit"):
        InducingGP(k(Z), k(X, Z), k.diag(X), T[:-1], noise)
