"""Squared Euclidean distances and their contractions without n×n×d temporaries."""

from __future__ import annotations

import numpy as np

__all__ = [
    "sq_dist",
    "sq_dist_contraction",
    "sq_dist_contraction_per_dim",
    "sq_dist_input_gradient",
    "sq_dist_cross_contraction",
    "sq_dist_cross_contraction_per_dim",
    "sq_dist_cross_input_gradients",
]


def sq_dist(X: np.ndarray, Y: np.ndarray | None = None) -> np.ndarray:
    """``D_ij = |x_i - y_j|²``, shape (n, m), clipped at 0 against round-off."""
    Y = X if Y is None else Y
    D = np.sum(X * X, axis=1)[:, None] + np.sum(Y * Y, axis=1)[None, :] - 2.0 * (X @ Y.T)
    np.maximum(D, 0.0, out=D)
    if Y is X:
        D[np.diag_indices_from(D)] = 0.0
    return D


def sq_dist_contraction(M: np.ndarray, X: np.ndarray) -> float:
    """``Σ_ij M_ij |x_i - x_j|²`` for symmetric M: ``2 Σ_i r_i |x_i|² - 2 Σ x ⊙ (M x)``, r = row sums."""
    r = M.sum(axis=1)
    return float(2.0 * r @ np.sum(X * X, axis=1) - 2.0 * np.sum(X * (M @ X)))


def sq_dist_contraction_per_dim(M: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``[Σ_ij M_ij (x_id - x_jd)²]_d`` for symmetric M, shape (dim,)."""
    r = M.sum(axis=1)
    return 2.0 * (r @ (X * X)) - 2.0 * np.sum(X * (M @ X), axis=0)


def sq_dist_input_gradient(C: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``∂/∂X Σ_ij C_ij |x_i - x_j|²`` for symmetric C: ``4 (r_k x_k - (C X)_k)``, shape (n, dim)."""
    return 4.0 * (C.sum(axis=1)[:, None] * X - C @ X)


# Cross-set versions, D_ij = |x_i - z_j|² for X (n, dim), Z (m, dim) and any M, C (n, m);
# r = M.sum(axis=1) (n,), c = M.sum(axis=0) (m,).


def sq_dist_cross_contraction(M: np.ndarray, X: np.ndarray, Z: np.ndarray) -> float:
    """``Σ_ij M_ij |x_i - z_j|²`` = ``r·|x|² + c·|z|² - 2 Σ X ⊙ (M Z)``."""
    return float(
        M.sum(axis=1) @ np.sum(X * X, axis=1) + M.sum(axis=0) @ np.sum(Z * Z, axis=1) - 2.0 * np.sum(X * (M @ Z))
    )


def sq_dist_cross_contraction_per_dim(M: np.ndarray, X: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """``[Σ_ij M_ij (x_id - z_jd)²]_d``, shape (dim,)."""
    return M.sum(axis=1) @ (X * X) + M.sum(axis=0) @ (Z * Z) - 2.0 * np.sum(X * (M @ Z), axis=0)


def sq_dist_cross_input_gradients(C: np.ndarray, X: np.ndarray, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``∂/∂X`` and ``∂/∂Z`` of ``Σ_ij C_ij |x_i - z_j|²``: ``2 (r_i x_i - (C Z)_i)``, ``2 (c_j z_j - (Cᵀ X)_j)``.

    Returns
    -------
    gX : ndarray, shape (n, dim)
    gZ : ndarray, shape (m, dim)
    """
    return 2.0 * (C.sum(axis=1)[:, None] * X - C @ Z), 2.0 * (C.sum(axis=0)[:, None] * Z - C.T @ X)
