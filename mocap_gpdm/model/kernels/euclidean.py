"""Kernels on R^d: squared exponential (isotropic or ARD) and linear."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ...errors import InputError
from ..spaces import Euclidean
from ._sqdist import (
    sq_dist,
    sq_dist_contraction,
    sq_dist_contraction_per_dim,
    sq_dist_cross_contraction,
    sq_dist_cross_contraction_per_dim,
)
from .base import Kernel, _ScaledDiagGram
from .grams import CrossGram, DiagGram, ExpTerm, ExpTerms, Gram, _ExpCrossGram, _ExpGram

__all__ = ["RBF", "Linear"]


def _rbf_theta_gradient(kernel: RBF, WK: np.ndarray, length_sums) -> np.ndarray:
    """``theta`` order: variance, then length scale(s), free ones only.

    ``∂K/∂log σ² = K`` and ``∂K/∂log ℓ_d = K ⊙ (x_d - z_d)² / ℓ_d²``; ``length_sums(WK)``
    gives ``Σ WK ⊙ (Δ/ℓ)²`` (one value, or one per dimension for ARD).
    """
    out = []
    if not kernel._specs["variance"].fixed:
        out.append([WK.sum()])
    if not kernel._specs["length_scale"].fixed:
        out.append(length_sums(WK))
    return np.concatenate(out) if out else np.zeros(0)


class _RBFTerm(ExpTerm):
    """``E = x̃·z̃ - ½|x̃|² - ½|z̃|² + log σ²`` with ``x̃ = x/ℓ`` (:class:`ExpTerm`); Z None: a Gram's."""

    def __init__(self, kernel: RBF, X: np.ndarray, Z: np.ndarray | None = None) -> None:
        self.k, self.variance, ls = kernel, kernel.variance, kernel.length_scale
        self.symmetric = Z is None
        self.Xs = X / ls
        self.Zs = self.Xs if Z is None else Z / ls
        self.FX, self.FZ = self.Xs, self.Zs
        self.u = np.log(kernel.variance) - 0.5 * np.einsum("ij,ij->i", self.Xs, self.Xs)
        self.v = -0.5 * np.einsum("ij,ij->i", self.Zs, self.Zs)

    def left_gradient(self, gF: np.ndarray, r: np.ndarray) -> np.ndarray:
        # ∂E/∂x̃_i = z̃_j - x̃_i
        return (gF - r[:, None] * self.Xs) / self.k.length_scale

    def right_gradient(self, gF: np.ndarray, c: np.ndarray) -> np.ndarray:
        return (gF - c[:, None] * self.Zs) / self.k.length_scale

    def _length_sums(self, WK: np.ndarray):
        if self.symmetric:
            return sq_dist_contraction_per_dim(WK, self.Xs) if self.k.ard else [sq_dist_contraction(WK, self.Xs)]
        if self.k.ard:
            return sq_dist_cross_contraction_per_dim(WK, self.Xs, self.Zs)
        return [sq_dist_cross_contraction(WK, self.Xs, self.Zs)]

    def theta_gradient(self, WK: np.ndarray) -> np.ndarray:
        return _rbf_theta_gradient(self.k, WK, self._length_sums)

    def exponent_gradient(self) -> np.ndarray:
        k, out = self.k, []
        n = self.Xs.shape[0]
        if not k._specs["variance"].fixed:
            out.append(np.ones((n, n, 1)))
        if not k._specs["length_scale"].fixed:
            if k.ard:
                out.append((self.Xs[:, None, :] - self.Xs[None, :, :]) ** 2)
            else:
                out.append(sq_dist(self.Xs)[..., None])
        return np.concatenate(out, axis=-1) if out else np.zeros((n, n, 0))


class RBF(Kernel):
    """Squared exponential ``σ² exp(-½ Σ_d (x_d - x'_d)² / ℓ_d²)`` (seed eq. 8).

    Parameters
    ----------
    dim : int
        Input dimension.
    variance : float
        Signal variance σ².
    length_scale : float or array_like of shape (dim,)
        One length scale (isotropic) or one per dimension (ARD).
    variance_bounds, length_scale_bounds : tuple of float
    fixed : sequence of str
        Names of hyperparameters to keep fixed.
    """

    def __init__(
        self,
        dim: int,
        variance: float = 1.0,
        length_scale: npt.ArrayLike = 1.0,
        variance_bounds=(1e-5, 1e5),
        length_scale_bounds=(1e-3, 1e3),
        fixed: tuple[str, ...] = (),
    ) -> None:
        super().__init__()
        self.space = Euclidean(int(dim))
        ls = np.atleast_1d(np.asarray(length_scale, dtype=np.float64))
        if ls.size not in (1, dim):
            raise InputError(f"length_scale: expected 1 or {dim} values, got {ls.size}")
        self.ard = ls.size > 1
        self._add_param("variance", variance, variance_bounds, "variance" in fixed)
        self._add_param("length_scale", ls, length_scale_bounds, "length_scale" in fixed)

    def _init_args(self) -> dict:
        return {"dim": self.space.dim, "length_scale": [1.0] * self._params["length_scale"].size}

    @property
    def variance(self) -> float:
        return float(self._params["variance"][0])

    @property
    def length_scale(self) -> np.ndarray:
        ls = self._params["length_scale"]
        return ls if self.ard else ls[0]

    _fusable = True

    def _exp_terms(self, X: np.ndarray, Z: np.ndarray | None = None) -> ExpTerms:
        return [(_RBFTerm(self, X, Z), 0, X.shape[1])]

    def _gram(self, X: np.ndarray) -> Gram:
        return _ExpGram(self._exp_terms(X), X.shape[1])

    def _cross(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        ls = self.length_scale
        return self.variance * np.exp(-0.5 * sq_dist(X / ls, Y / ls))

    def _diag(self, X: np.ndarray) -> np.ndarray:
        return np.full(X.shape[0], self.variance)

    def _cross_gram(self, X: np.ndarray, Z: np.ndarray) -> CrossGram:
        return _ExpCrossGram(self._exp_terms(X, Z), X.shape[1])

    def _diag_gram(self, X: np.ndarray) -> DiagGram:
        return _ScaledDiagGram(self._diag(X), self._theta_mask(("variance",)), self.space.dim)


class _LinearGram(Gram):
    def __init__(self, kernel: Linear, X: np.ndarray) -> None:
        self.k, self.X = kernel, X
        super().__init__(kernel.variance * (X @ X.T))

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        return np.array([np.sum(W * self.K)]) if self.k.n_theta else np.zeros(0)

    def input_gradient(self, A: np.ndarray) -> np.ndarray:
        return 2.0 * self.k.variance * (A @ self.X)

    def full_gradient(self) -> np.ndarray:
        n = self.K.shape[0]
        return self.K[..., None] if self.k.n_theta else np.zeros((n, n, 0))


class _LinearCrossGram(CrossGram):
    def __init__(self, kernel: Linear, X: np.ndarray, Z: np.ndarray) -> None:
        self.k, self.X, self.Z = kernel, X, Z
        super().__init__(kernel.variance * (X @ Z.T))

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        return np.array([np.sum(W * self.K)]) if self.k.n_theta else np.zeros(0)

    def input_gradients(self, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.k.variance
        return s * (W @ self.Z), s * (W.T @ self.X)


class _LinearDiagGram(DiagGram):
    def __init__(self, kernel: Linear, X: np.ndarray) -> None:
        self.kernel, self.X = kernel, X
        super().__init__(kernel._diag(X))

    def theta_gradient(self, w: np.ndarray) -> np.ndarray:
        return np.array([w @ self.k]) if self.kernel.n_theta else np.zeros(0)

    def input_gradient(self, w: np.ndarray) -> np.ndarray:
        return 2.0 * self.kernel.variance * w[:, None] * self.X


class Linear(Kernel):
    """Linear kernel ``σ² xᵀx'`` (the linear term of Wang's GPDM dynamics kernel).

    Parameters
    ----------
    dim : int
    variance : float
    bounds : tuple of float
    fixed : bool
    """

    def __init__(self, dim: int, variance: float = 1.0, bounds=(1e-6, 1e5), fixed: bool = False) -> None:
        super().__init__()
        self.space = Euclidean(int(dim))
        self._add_param("variance", variance, bounds, fixed)

    def _init_args(self) -> dict:
        return {"dim": self.space.dim}

    @property
    def variance(self) -> float:
        return float(self._params["variance"][0])

    def _gram(self, X: np.ndarray) -> Gram:
        return _LinearGram(self, X)

    def _cross(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        return self.variance * (X @ Y.T)

    def _diag(self, X: np.ndarray) -> np.ndarray:
        return self.variance * np.sum(X * X, axis=1)

    def _cross_gram(self, X: np.ndarray, Z: np.ndarray) -> CrossGram:
        return _LinearCrossGram(self, X, Z)

    def _diag_gram(self, X: np.ndarray) -> DiagGram:
        return _LinearDiagGram(self, X)
