"""The jittered Cholesky reports the jitter it used and the smallest eigenvalue."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.model.linalg import (
    IndefiniteKernelWarning,
    KernelMatrixError,
    definiteness_report,
    jittered_cholesky,
    min_eigenvalue,
)


def test_positive_definite_needs_no_jitter(rng):
    A = rng.normal(size=(20, 20))
    K = A @ A.T + 20 * np.eye(20)
    chol = jittered_cholesky(K)
    assert chol.jitter == 0.0 and chol.min_eig is None
    np.testing.assert_allclose(chol.L @ chol.L.T, K, atol=1e-10)
    b = rng.normal(size=(20, 2))
    np.testing.assert_allclose(chol.solve(b), np.linalg.solve(K, b), atol=1e-10)
    np.testing.assert_allclose(chol.logdet(), np.linalg.slogdet(K)[1], atol=1e-10)
    np.testing.assert_allclose(chol.inverse(), np.linalg.inv(K), atol=1e-10)


def test_singular_matrix_gets_small_jitter_without_warning(rng):
    x = rng.normal(size=(30, 1))
    K = np.exp(-0.5 * (x - x.T) ** 2 / 100.0)  # numerically rank-deficient
    chol = jittered_cholesky(K)
    assert 0.0 < chol.jitter < 1e-4
    assert chol.min_eig is None  # only computed for a warning


def test_indefinite_matrix_warns_with_the_smallest_eigenvalue():
    K = np.array([[1.0, 0.9, 0.0], [0.9, 1.0, 0.9], [0.0, 0.9, 1.0]])  # eigenvalues 1 ± 0.9√2 < 0
    lo = min_eigenvalue(K)
    assert lo < -0.2
    with pytest.raises(KernelMatrixError, match="smallest eigenvalue -0.27"):
        jittered_cholesky(K, max_jitter=1e-2)
    with pytest.warns(IndefiniteKernelWarning, match="smallest eigenvalue"):
        chol = jittered_cholesky(K, max_jitter=10.0)
    assert chol.jitter >= -lo
    assert chol.min_eig == pytest.approx(lo)


def test_definiteness_report():
    rep = definiteness_report(np.diag([1.0, 2.0, -0.5]))
    assert rep == {"positive_definite": False, "min_eig": -0.5, "max_eig": 2.0, "relative_min_eig": -0.25}
    assert definiteness_report(np.eye(3))["positive_definite"]


def test_rejects_bad_matrices():
    with pytest.raises(ValueError, match="square"):
        jittered_cholesky(np.zeros((2, 3)))
    with pytest.raises(KernelMatrixError, match="NaN"):
        jittered_cholesky(np.array([[np.nan]]))


@pytest.mark.parametrize("n", [1, 7, 300, 600])
def test_weighted_inverse_is_the_gradient_weight(n, rng):
    """``B Bᵀ + s K⁻¹`` from one potri and a syrk, exactly symmetric (the mirror is in place, by blocks)."""
    from mocap_gpdm.model.linalg import jittered_cholesky

    A = rng.normal(size=(n, n))
    K = A @ A.T + n * np.eye(n)
    B = rng.normal(size=(n, 4))
    factor = jittered_cholesky(K)
    W = factor.weighted_inverse(-4.0, B)
    np.testing.assert_allclose(W, B @ B.T - 4.0 * np.linalg.inv(K), rtol=1e-10, atol=1e-12)
    assert np.array_equal(W, W.T)
    np.testing.assert_allclose(factor.inverse(), np.linalg.inv(K), rtol=1e-10, atol=1e-14)
