"""What a kernel evaluation returns: a matrix with the data for its contracted derivatives.

* :class:`Gram`: ``K(X, X)``, ``theta_gradient(W)`` = ``[Σ_ij W_ij ∂K_ij/∂θ_p]_p`` for symmetric
  ``W`` and ``input_gradient(A)`` = ``∂/∂X Σ_ij A_ij K_ij``;
* :class:`CrossGram`: ``K(X, Z)`` (n, m) with ``theta_gradient(W)`` for any ``W`` (n, m) and
  ``input_gradients(W)`` = ``(∂/∂X, ∂/∂Z) Σ_ij W_ij K(X, Z)_ij``;
* :class:`DiagGram`: ``k(x_i, x_i)`` (n,) with ``theta_gradient(w)`` and ``input_gradient(w)``.

Gaussian-type kernels (RBF, the chordal pose kernels, constants) are ``exp(E)`` with an
exponent bilinear in per-point features (:class:`ExpTerm`). Their grams, and those of
products of them (e.g. the second-order dynamics kernel), are one matrix product of the
stacked features exponentiated in place (:class:`_ExpGram`, :class:`_ExpCrossGram`): the
gram is the only n×n (n×m) array, and every derivative is a contraction of ``W ⊙ K``
(formed by blocks) with the features, since ``∂K = K ⊙ ∂E`` for each factor.
"""

from __future__ import annotations

import numpy as np

from ._sqdist import bilinear_cross, bilinear_cross_vjp, bilinear_sym, bilinear_sym_vjp

__all__ = ["Gram", "CrossGram", "DiagGram", "ExpTerm", "ExpTerms"]


class Gram:
    """``K(X, X)`` of one kernel with the data for its contracted derivatives."""

    def __init__(self, K: np.ndarray) -> None:
        self.K = K

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        """``[Σ_ij W_ij ∂K_ij/∂θ_p]_p`` for symmetric ``W`` (n, n); shape (n_theta,)."""
        raise NotImplementedError

    def input_gradient(self, A: np.ndarray) -> np.ndarray:
        """``∂/∂X Σ_ij A_ij K_ij`` for symmetric ``A`` (n, n); shape (n, dim)."""
        raise NotImplementedError

    def full_gradient(self) -> np.ndarray:
        """``∂K/∂θ``, shape (n, n, n_theta); memory n²·n_theta, for small n and tests."""
        raise NotImplementedError


class CrossGram:
    """``K(X, Z)`` (n, m) of one kernel with the data for its contracted derivatives."""

    def __init__(self, K: np.ndarray) -> None:
        self.K = K

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        """``[Σ_ij W_ij ∂K_ij/∂θ_p]_p`` for any ``W`` (n, m); shape (n_theta,)."""
        raise NotImplementedError

    def input_gradients(self, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``∂/∂X`` and ``∂/∂Z`` of ``Σ_ij W_ij K_ij`` for any ``W`` (n, m); shapes (n, dim), (m, dim)."""
        raise NotImplementedError


class DiagGram:
    """``k_i = k(x_i, x_i)`` (n,) of one kernel with the data for its contracted derivatives."""

    def __init__(self, k: np.ndarray) -> None:
        self.k = k

    def theta_gradient(self, w: np.ndarray) -> np.ndarray:
        """``[Σ_i w_i ∂k_i/∂θ_p]_p`` for ``w`` (n,); shape (n_theta,)."""
        raise NotImplementedError

    def input_gradient(self, w: np.ndarray) -> np.ndarray:
        """``∂/∂X Σ_i w_i k_i`` for ``w`` (n,); shape (n, dim)."""
        raise NotImplementedError


class ExpTerm:
    """The exponent ``E(x, z) = a(x) · b(z) + u(x) + v(z)`` of one Gaussian-type kernel ``exp(E)``.

    Built on inputs X (n) and Z (m), or on X alone for a Gram (then ``E`` is symmetric:
    ``a = b ⊙ s`` for column scales s and ``u - v`` constant); the log variance is part of u.

    Attributes
    ----------
    FX, FZ : ndarray, shapes (n, f), (m, f)
        ``a(x_i)`` and ``b(z_j)`` (f may be 0).
    u, v : ndarray, shapes (n,), (m,)
    variance : float
        ``exp(E(x, x))``, the kernel's value on its diagonal.
    """

    FX: np.ndarray
    FZ: np.ndarray
    u: np.ndarray
    v: np.ndarray
    variance: float

    def left_gradient(self, gF: np.ndarray, r: np.ndarray) -> np.ndarray:
        """``∂/∂X Σ_ij B_ij E_ij`` from ``gF = B FZ`` (n, f) and ``r = B 1`` (n,); shape (n, dim)."""
        raise NotImplementedError

    def right_gradient(self, gF: np.ndarray, c: np.ndarray) -> np.ndarray:
        """``∂/∂Z Σ_ij B_ij E_ij`` from ``gF = Bᵀ FX`` (m, f) and ``c = Bᵀ 1`` (m,); shape (m, dim)."""
        raise NotImplementedError

    def theta_gradient(self, WK: np.ndarray) -> np.ndarray:
        """``[Σ_ij WK_ij ∂E_ij/∂θ_p]_p`` over the kernel's ``theta``; for ``WK = W ⊙ K`` this is the
        contracted derivative of the gram ``K`` (of this kernel or of a product it is a factor of)."""
        raise NotImplementedError

    def exponent_gradient(self) -> np.ndarray:
        """``∂E/∂θ`` (n, n, n_theta) of a Gram's term, for :meth:`Gram.full_gradient`."""
        raise NotImplementedError


#: Terms of a (product) kernel, each with the columns [start, stop) of the inputs it reads.
ExpTerms = list[tuple[ExpTerm, int, int]]


def _stacked(terms: ExpTerms) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``E = Σ_t E_t`` as one bilinear form: the terms' features side by side, offsets summed."""
    if len(terms) == 1:
        t = terms[0][0]
        return t.FX, t.FZ, t.u, t.v
    ts = [t for t, _, _ in terms]
    return (
        np.concatenate([t.FX for t in ts], axis=1),
        np.concatenate([t.FZ for t in ts], axis=1),
        np.sum([t.u for t in ts], axis=0),
        np.sum([t.v for t in ts], axis=0),
    )


def _split_gradients(terms: ExpTerms, gF: np.ndarray, g: np.ndarray, n: int, dim: int, side: str) -> np.ndarray:
    """Input gradient (n, dim) from the stacked features' gradient ``gF`` and sums ``g``, term by term."""
    out, f = np.zeros((n, dim)), 0
    for t, a, b in terms:
        k = t.FZ.shape[1]
        piece = gF[:, f : f + k]
        out[:, a:b] += t.left_gradient(piece, g) if side == "left" else t.right_gradient(piece, g)
        f += k
    return out


class _ExpGram(Gram):
    """``K = exp(Σ_t E_t)`` of Gaussian-type terms on one point set (a kernel or a product of them).

    One product of the stacked features, computed by blocks of the lower triangle,
    exponentiated in place and mirrored (exactly symmetric), its diagonal set to the
    product of the terms' variances (as ``k(x, x)`` is, exactly). For symmetric A,
    ``∂/∂X Σ A_ij K_ij`` is twice the gradient through the left argument: one product of
    ``A ⊙ K`` (formed by blocks) with ``[b, 1]``.
    """

    def __init__(self, terms: ExpTerms, dim: int) -> None:
        self.terms, self.dim = terms, dim
        FX, self.FZ, u, v = _stacked(terms)
        diag = 1.0
        for t, _, _ in terms:
            diag *= t.variance
        super().__init__(bilinear_sym(FX, self.FZ, u, v, exp=True, diag=diag))

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        WK = W * self.K
        return np.concatenate([t.theta_gradient(WK) for t, _, _ in self.terms])

    def input_gradient(self, A: np.ndarray) -> np.ndarray:
        gF, r = bilinear_sym_vjp(A, self.FZ, factor=self.K)
        gF *= 2.0
        r *= 2.0
        return _split_gradients(self.terms, gF, r, self.K.shape[0], self.dim, "left")

    def full_gradient(self) -> np.ndarray:
        dE = np.concatenate([t.exponent_gradient() for t, _, _ in self.terms], axis=-1)
        return self.K[..., None] * dE


class _ExpCrossGram(CrossGram):
    """``K(X, Z) = exp(Σ_t E_t)`` (n, m): one product of the stacked features (:func:`bilinear_cross`),
    exponentiated in place; the input gradients are two products of ``W ⊙ K`` formed by blocks."""

    def __init__(self, terms: ExpTerms, dim: int) -> None:
        self.terms, self.dim = terms, dim
        self.FX, self.FZ, u, v = _stacked(terms)
        E = bilinear_cross(self.FX, self.FZ, u, v)
        np.exp(E, out=E)
        super().__init__(E)

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        WK = W * self.K
        return np.concatenate([t.theta_gradient(WK) for t, _, _ in self.terms])

    def input_gradients(self, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        gFX, r, gFZ, c = bilinear_cross_vjp(W, self.FX, self.FZ, factor=self.K)
        n, m = self.K.shape
        return (
            _split_gradients(self.terms, gFX, r, n, self.dim, "left"),
            _split_gradients(self.terms, gFZ, c, m, self.dim, "right"),
        )
