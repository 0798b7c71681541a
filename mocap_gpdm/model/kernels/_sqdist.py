"""Squared Euclidean distances and their contractions without n×n×d temporaries."""

from __future__ import annotations

import numpy as np

__all__ = [
    "sq_dist",
    "sq_dist_contraction",
    "sq_dist_contraction_per_dim",
    "sq_dist_cross_contraction",
    "sq_dist_cross_contraction_per_dim",
    "sq_dist_cross_input_gradients",
    "bilinear_cross",
    "bilinear_cross_vjp",
    "bilinear_sym",
    "bilinear_sym_vjp",
]


def sq_dist(X: np.ndarray, Y: np.ndarray | None = None) -> np.ndarray:
    """``D_ij = |x_i - y_j|²``, shape (n, m), clipped at 0 against round-off.

    One (n, m) array: the cross case is one matrix product (:func:`bilinear_cross`), the
    symmetric one ``X Xᵀ`` scaled and shifted in place (exactly symmetric, zero diagonal).
    """
    if Y is None or Y is X:
        xx = np.sum(X * X, axis=1)
        D = X @ X.T
        D *= -2.0
        D += np.add.outer(xx, xx)
        np.maximum(D, 0.0, out=D)
        D[np.diag_indices_from(D)] = 0.0
        return D
    D = bilinear_cross(X, -2.0 * Y, np.einsum("ij,ij->i", X, X), np.einsum("ij,ij->i", Y, Y))
    np.maximum(D, 0.0, out=D)
    return D


def sq_dist_contraction(M: np.ndarray, X: np.ndarray) -> float:
    """``Σ_ij M_ij |x_i - x_j|²`` for symmetric M: ``2 Σ_i r_i |x_i|² - 2 Σ x ⊙ (M x)``, r = row sums."""
    r = M.sum(axis=1)
    return float(2.0 * r @ np.sum(X * X, axis=1) - 2.0 * np.sum(X * (M @ X)))


def sq_dist_contraction_per_dim(M: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``[Σ_ij M_ij (x_id - x_jd)²]_d`` for symmetric M, shape (dim,)."""
    r = M.sum(axis=1)
    return 2.0 * (r @ (X * X)) - 2.0 * np.sum(X * (M @ X), axis=0)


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

    Two passes over C (:func:`bilinear_cross_vjp`; the sums r, c come with the products).

    Returns
    -------
    gX : ndarray, shape (n, dim)
    gZ : ndarray, shape (m, dim)
    """
    CZ, r, CtX, c = bilinear_cross_vjp(C, X, Z)
    return 2.0 * (r[:, None] * X - CZ), 2.0 * (c[:, None] * Z - CtX)


# E_ij = a_i · b_j + u_i + v_j as one matrix product: the exponents of the Gaussian kernels'
# cross grams (n, m) are of this form, so they cost one pass and one (n, m) array.


def bilinear_cross(A: np.ndarray, B: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``E_ij = a_i · b_j + u_i + v_j`` (n, m) as ``[A, u, 1] [B, 1, v]ᵀ``.

    Parameters
    ----------
    A, B : ndarray, shapes (n, k), (m, k)
        Features (k may be 0).
    u, v : ndarray, shapes (n,), (m,)
        Offsets per row and per column.
    """
    k = A.shape[1]
    PA = np.empty((A.shape[0], k + 2))
    PA[:, :k], PA[:, k], PA[:, k + 1] = A, u, 1.0
    PB = np.empty((B.shape[0], k + 2))
    PB[:, :k], PB[:, k], PB[:, k + 1] = B, 1.0, v
    return PA @ PB.T


#: Elements of C per block in :func:`bilinear_cross_vjp`: 512 KB, which stays in cache between
#: the two products (measured at n = 10,000, m = 200: 64-512 KB blocks all beat one pass per product).
_BLOCK = 65536


def bilinear_cross_vjp(
    C: np.ndarray, A: np.ndarray, B: np.ndarray, factor: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gradients of ``Σ_ij C_ij E_ij`` for :func:`bilinear_cross`'s ``E``: by A, u, B, v.

    ``C B``, ``r = C 1``, ``Cᵀ A``, ``c = Cᵀ 1`` (the sums ride along as a column of ones),
    formed over blocks of rows of C that stay in cache for both products; ``factor``
    (n, m): use ``C ⊙ factor`` instead of C, one block at a time (no (n, m) temporary).

    Returns
    -------
    CB : ndarray, shape (n, k)
    r : ndarray, shape (n,)
    CtA : ndarray, shape (m, k)
    c : ndarray, shape (m,)
    """
    (n, k), m = A.shape, B.shape[0]
    PB = np.empty((m, k + 1))
    PB[:, :k], PB[:, k] = B, 1.0
    PA = np.empty((k + 1, n))  # Cᵀ [A, 1] as ([A, 1]ᵀ C)ᵀ: faster in OpenBLAS
    PA[:k], PA[k] = A.T, 1.0
    gA, gB = np.empty((n, k + 1)), np.zeros((k + 1, m))
    for rows, block in _row_blocks(C, factor):
        np.matmul(block, PB, out=gA[rows])
        gB += PA[:, rows] @ block
    return gA[:, :k], gA[:, k], gB[:k].T, gB[k]


# The symmetric versions, E_ij = a_i · b_j + u_i + v_j on one point set with E symmetric
# (a = b up to column scales, u - v constant): the Gaussian kernels' Gram matrices (n, n).


def _sym_rows(n: int) -> int:
    return max(1, min(n, max(64, _BLOCK // max(n, 1))))  # never more rows than the matrix has


def bilinear_sym(
    A: np.ndarray, B: np.ndarray, u: np.ndarray, v: np.ndarray, *, exp: bool = False, diag: float | None = None
) -> np.ndarray:
    """:func:`bilinear_cross` of one point set whose ``E`` is symmetric, made exactly symmetric.

    The lower triangle is computed by blocks of rows (one product each, exponentiated in
    place while in cache with ``exp``) and mirrored onto the upper one, so the result is
    symmetric to the bit whatever the product's rounding; ``diag`` overwrites the diagonal.

    Parameters
    ----------
    A, B : ndarray, shape (n, k)
    u, v : ndarray, shape (n,)
    exp : bool
        Return ``exp(E)`` instead of ``E``.
    diag : float, optional
        Value of the diagonal (set after the exponential).
    """
    n, k = A.shape
    PA = np.empty((n, k + 2))
    PA[:, :k], PA[:, k], PA[:, k + 1] = A, u, 1.0
    PB = np.empty((n, k + 2))
    PB[:, :k], PB[:, k], PB[:, k + 1] = B, 1.0, v
    E = np.empty((n, n))
    rows = _sym_rows(n)
    for s in range(0, n, rows):
        e = min(n, s + rows)
        block = E[s:e, :e]
        np.matmul(PA[s:e], PB[:e].T, out=block)
        if exp:
            np.exp(block, out=block)
    upper = np.triu(np.ones((rows, rows), dtype=bool), 1)
    for s in range(0, n, rows):
        e = min(n, s + rows)
        E[:s, s:e] = E[s:e, :s].T
        square = E[s:e, s:e]
        np.copyto(square, square.T, where=upper[: e - s, : e - s])
    if diag is not None:
        E.flat[:: n + 1] = diag
    return E


def bilinear_sym_vjp(C: np.ndarray, B: np.ndarray, factor: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``C B`` and ``r = C 1`` for symmetric C (n, n), by blocks of rows; ``factor``: of ``C ⊙ factor``.

    For :func:`bilinear_sym`'s ``E`` (``a = b ⊙ s``), ``Σ_ij C_ij E_ij`` has the gradients
    ``2 (C B) ⊙ s`` by B and ``2 r`` by u: one product, against the two of :func:`bilinear_cross_vjp`.

    Returns
    -------
    CB : ndarray, shape (n, k)
    r : ndarray, shape (n,)
    """
    n, k = B.shape
    PB = np.empty((n, k + 1))
    PB[:, :k], PB[:, k] = B, 1.0
    out = np.empty((n, k + 1))
    for rows, block in _row_blocks(C, factor):
        np.matmul(block, PB, out=out[rows])
    return out[:, :k], out[:, k]


def _row_blocks(C: np.ndarray, factor: np.ndarray | None):
    """``(rows, C[rows] ⊙ factor[rows])`` by blocks of about :data:`_BLOCK` elements (one reused buffer)."""
    n, m = C.shape
    step = max(1, _BLOCK // max(m, 1))
    buf = None if factor is None else np.empty((min(step, n), m))
    for s in range(0, n, step):
        rows = slice(s, min(s + step, n))
        block = C[rows]
        if factor is not None:
            block = np.multiply(block, factor[rows], out=buf[: block.shape[0]])
        yield rows, block
