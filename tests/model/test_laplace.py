"""The Laplace approximation of latent states: against closed forms on quadratic objectives."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from mocap_gpdm.model.laplace import latent_covariance, propagated_variance


class Quadratic:
    """``½ (x - m)ᵀ A (x - m)`` with its gradient, shaped like a GPDM objective with ``param_dim``."""

    def __init__(self, A, m, param_dim):
        self.A, self.m = A, m
        self.latent = SimpleNamespace(param_dim=param_dim)

    def __call__(self, x):
        r = x - self.m
        return 0.5 * r @ self.A @ r, self.A @ r


def test_covariance_is_the_inverse_of_the_conditional_hessian(rng):
    B = rng.normal(size=(12, 12))
    A = B @ B.T + 12 * np.eye(12)
    obj = Quadratic(A, rng.normal(size=12), param_dim=3)
    rows = np.array([1, 3])
    idx = np.r_[3:6, 9:12]
    cov = latent_covariance(obj, obj.m.copy(), rows)
    np.testing.assert_allclose(cov, np.linalg.inv(A[np.ix_(idx, idx)]), rtol=1e-6)  # given the rest: not inv(A)[idx]


def test_directions_without_curvature_are_left_out(rng):
    v = np.array([1.0, 1.0]) / np.sqrt(2)
    A = np.eye(2) - np.outer(v, v)  # flat along v (like the norm of a quaternion parameter)
    obj = Quadratic(2.0 * A, np.zeros(2), param_dim=2)
    cov = latent_covariance(obj, np.zeros(2), [0])
    np.testing.assert_allclose(cov, 0.5 * A, atol=1e-8)
    np.testing.assert_allclose(cov @ v, 0.0, atol=1e-8)


def test_propagated_variance_of_a_linear_map(rng):
    M = rng.normal(size=(3, 4))
    L = rng.normal(size=(6, 6))
    cov = L @ L.T
    P = rng.normal(size=(2, 3))
    var = propagated_variance(lambda p: p @ M, P, cov)
    for t in range(2):
        block = cov[3 * t : 3 * t + 3, 3 * t : 3 * t + 3]
        np.testing.assert_allclose(var[t], np.diag(M.T @ block @ M), rtol=1e-7)


def test_a_long_gap_gets_the_banded_hessian_with_few_evaluations(rng):
    """A chain of frames coupled to their neighbours only (like the dynamics): the band is exact."""
    n, pd = 30, 2
    A = np.zeros((n * pd, n * pd))
    for t in range(n):
        block = rng.normal(size=(pd, pd))
        A[t * pd : t * pd + pd, t * pd : t * pd + pd] = block @ block.T + 4 * np.eye(pd)
        if t + 1 < n:
            c = 0.5 * rng.normal(size=(pd, pd))
            A[t * pd : t * pd + pd, (t + 1) * pd : (t + 2) * pd] = c
            A[(t + 1) * pd : (t + 2) * pd, t * pd : t * pd + pd] = c.T
    obj = Quadratic(A, np.zeros(n * pd), param_dim=pd)
    calls = []
    counted = lambda x: calls.append(1) or obj(x)  # noqa: E731
    counted.latent = obj.latent
    cov = latent_covariance(counted, np.zeros(n * pd), np.arange(n), bandwidth=2)
    assert len(calls) == 2 * 5 * pd  # not 2 · n · pd
    np.testing.assert_allclose(cov, np.linalg.inv(A), rtol=1e-6, atol=1e-10)
