"""A Gaussian process conditioned through M inducing inputs: Titsias' collapsed variational bound.

:class:`InducingGP` is the sparse counterpart of
:class:`~mocap_gpdm.model.conditioning.ConditionedGP`: it takes ``K_uu = K(Z, Z)`` of the
M inducing inputs, the cross-covariances ``K_fu = K(X, Z)`` of the n training inputs,
the prior variances ``diag K(X, X)``, the targets ``T`` (n, c) and the noise σ², and
gives what the package needs from a GP, at ``O(n M²)`` cost and ``O(n M)`` memory (no
n × n matrix is formed):

* the variational free energy (VFE; Titsias, *Variational learning of inducing
  variables in sparse Gaussian processes*, AISTATS 2009, eq. 9), summed over the c
  columns that share the kernel,

      F = log N(T | 0, Q + σ²I) - c/(2σ²) tr(K_ff - Q),      Q = K_fu K_uu⁻¹ K_uf,

  a lower bound of the exact log marginal likelihood that equals it when the inducing
  inputs are the training inputs;
* the derivatives of ``-F`` with respect to ``K_uu``, ``K_fu``, ``diag K_ff``, σ² and
  ``T`` (:meth:`InducingGP.gradients`), which the kernels' contracted gradients
  (:class:`~mocap_gpdm.model.kernels.CrossGram`) carry on to hyperparameters, training
  inputs and inducing inputs;
* the predictive mean ``K_*u α_u`` and variance ``k_** - k_*uᵀ (K_uu⁻¹ - Σ) k_*u`` of the
  optimal ``q(u) = N(σ⁻² Σ K_uf T, Σ)``, ``Σ = (K_uu + σ⁻² K_uf K_fu)⁻¹`` (Titsias eq. 10),
  through the same ``mean(K_cross)`` / ``variance(K_cross, k_diag)`` interface as the exact
  GP, with ``K_cross`` taken against the inducing inputs.

Numerically everything goes through ``L_u L_uᵀ = K_uu`` and ``L_B L_Bᵀ = B = I + A Aᵀ``
with ``A = L_u⁻¹ K_uf / σ`` (M × n), the formulation of GPflow's SGPR: ``B`` has
eigenvalues ≥ 1, so its factor is well conditioned whatever ``K_uu`` is. ``L_u⁻¹`` is formed
once (LAPACK trtri, M³/3) and applied by triangular products (BLAS trmm), which run at the
speed of a matrix product, where triangular solves with ``L_u`` ran at a third of it.

With ``V = K_fu K_uu⁻¹ = σ Aᵀ L_u⁻¹`` and ``β = (Q + σ²I)⁻¹ T = σ⁻² (T - Aᵀ B⁻¹ A T)``,
the derivatives of ``-F`` (without its constant) are

    ∂/∂K_fu  = 2 G V,   G V = c/(2σ) Aᵀ B⁻¹ L_u⁻¹ - ½ β (βᵀ V) - c/(2σ²) V,
    ∂/∂K_uu  = -Vᵀ (G V),
    ∂/∂k_ii  = c/(2σ²),
    ∂/∂σ²    = c/(2σ²) (n - M + tr B⁻¹) - ½ |β|² - c/(2σ⁴) (tr K_ff - tr Q),
    ∂/∂T     = β,

where ``G = ½ (c (Q + σ²I)⁻¹ - β βᵀ) - c/(2σ²) I`` is the derivative with respect to
``Q`` (never formed) and ``(Q + σ²I)⁻¹ V = σ⁻¹ Aᵀ B⁻¹ L_u⁻¹``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ._lapack import gemm_nt_update, syrk_lower, trmm_lower, trsm_lower, trtri_lower
from .conditioning import LOG_2PI, clip_variance
from .linalg import CholeskyFactor, jittered_cholesky, mirror_lower

__all__ = ["InducingGP", "InducingGradients"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class InducingGradients:
    """Derivatives of the negative bound ``-F`` (:meth:`InducingGP.data_term`).

    Attributes
    ----------
    K_uu : ndarray, shape (M, M)
        With respect to ``K(Z, Z)`` (symmetric).
    K_fu : ndarray, shape (n, M)
        With respect to ``K(X, Z)``.
    k_diag : float
        With respect to every ``k(x_i, x_i)`` (the same value for all i).
    noise : float
        With respect to σ².
    targets : ndarray, shape (n, c), or None
        With respect to ``T`` (None when not asked for).
    target_products : ndarray, shape (c,)
        ``Σ_t T_td ∂/∂T_td`` per column (what the GPDM's per-dimension scales need).
    """

    K_uu: Array
    K_fu: Array
    k_diag: float
    noise: float
    targets: Array | None
    target_products: Array


class InducingGP:
    """A GP conditioned on targets ``T`` through M inducing inputs (VFE; see the module docstring).

    Parameters
    ----------
    K_uu : array_like, shape (M, M)
        Noiseless kernel matrix of the inducing inputs.
    K_fu : array_like, shape (n, M)
        Cross-covariances of the training inputs with the inducing inputs.
    k_diag : array_like, shape (n,)
        Prior variances ``k(x_i, x_i)`` of the training inputs.
    targets : array_like, shape (n, c)
    noise : float
        Noise variance σ² > 0.
    warn : bool
        Whether factorising ``K_uu`` warns when it needs jitter beyond round-off.

    Attributes
    ----------
    factor : CholeskyFactor
        ``L_u L_uᵀ = K_uu (+ jitter I)``, with the jitter it needed.
    alpha : ndarray, shape (M, c)
        ``α_u = σ⁻² Σ K_uf T``: the predictive mean is ``K_*u α_u``.
    """

    def __init__(
        self,
        K_uu: npt.ArrayLike,
        K_fu: npt.ArrayLike,
        k_diag: npt.ArrayLike,
        targets: npt.ArrayLike,
        noise: float,
        *,
        warn: bool = True,
    ) -> None:
        K_fu = np.asarray(K_fu, dtype=np.float64)
        self.targets = np.ascontiguousarray(targets, dtype=np.float64)
        self.k_diag = np.asarray(k_diag, dtype=np.float64)
        n, M = K_fu.shape
        if self.targets.ndim != 2 or self.targets.shape[0] != n or self.k_diag.shape != (n,):
            raise InputError(
                f"targets {self.targets.shape} and k_diag {self.k_diag.shape} do not fit K_fu {K_fu.shape}"
            )
        if not noise > 0:
            raise InputError(f"noise: the inducing-point bound needs a positive noise variance, got {noise!r}")
        self.noise = float(noise)
        sigma = np.sqrt(self.noise)
        self.factor: CholeskyFactor = jittered_cholesky(K_uu, warn=warn)
        # L_u⁻¹ once (M³/3), then Aᵀ = K_fu L_u⁻ᵀ / σ (n, M) by one BLAS trmm: at n = 1000,
        # M = 200 a third of the trsm that solves with L_u, whose kernel runs at a third of
        # the matrix product's speed; the gradient reuses L_u⁻¹. Forming A Aᵀ from K_uf K_fu
        # instead (GPy's VarDTC) saves the product but squares the condition number: with
        # repeated clips the inducing inputs nearly coincide and B then comes out indefinite.
        self._L_inv = self.factor.L.copy()
        if trtri_lower(self._L_inv) != 0:  # pragma: no cover (a Cholesky factor has a positive diagonal)
            raise AssertionError("the Cholesky factor of K_uu has a zero on its diagonal")
        self._At = trmm_lower(self._L_inv, np.array(K_fu, order="C"), right=True, transpose=True, alpha=1.0 / sigma)
        self._AAt = mirror_lower(syrk_lower(1.0, self._At, 0.0, np.zeros((M, M)), transpose=True))  # A Aᵀ (M, M)
        B = self._AAt.copy()
        B[np.diag_indices(M)] += 1.0
        self._factor_B: CholeskyFactor = jittered_cholesky(B, warn=False)  # eigenvalues ≥ 1: never needs jitter
        self._B_inv = self._factor_B.inverse()  # (potri) the gradient needs it; a product beats two solves
        self._AT = self._At.T @ self.targets  # A T (M, c)
        self._c = self._B_inv @ self._AT  # B⁻¹ A T
        # α_u = σ⁻¹ L_u⁻ᵀ B⁻¹ A T
        self.alpha = trmm_lower(self._L_inv, self._c.copy(), transpose=True, alpha=1.0 / sigma)

    @property
    def n(self) -> int:
        """Training points."""
        return int(self._At.shape[0])

    @property
    def m(self) -> int:
        """Target columns."""
        return int(self.targets.shape[1])

    @property
    def n_inducing(self) -> int:
        """Inducing inputs M."""
        return int(self._At.shape[1])

    @property
    def jitter(self) -> float:
        """Absolute jitter the factorisation of ``K_uu`` added (0.0 when none was needed)."""
        return self.factor.jitter

    def _trace_Q(self) -> float:
        """``tr Q = σ² tr(A Aᵀ)``."""
        return self.noise * float(np.trace(self._AAt))

    def logdet(self) -> float:
        """``ln |Q + σ²I| = n ln σ² + ln |B|`` (matrix determinant lemma)."""
        return self.n * np.log(self.noise) + self._factor_B.logdet()

    def data_term(self) -> float:
        """``-F`` without its constant: ``c/2 ln|Q + σ²I| + ½ tr(Tᵀ (Q + σ²I)⁻¹ T) + c/(2σ²) tr(K_ff - Q)``."""
        c = self.m
        quad = (float(np.sum(self.targets * self.targets)) - float(np.sum(self._AT * self._c))) / self.noise
        trace = float(np.sum(self.k_diag)) - self._trace_Q()
        return 0.5 * c * self.logdet() + 0.5 * quad + 0.5 * c * trace / self.noise

    def log_marginal_likelihood(self) -> float:
        """The bound ``F`` (≤ ``log p(T | X)``; equal when the inducing inputs are the training inputs)."""
        return -self.data_term() - 0.5 * self.n * self.m * LOG_2PI

    def gradients(self, targets: bool = True) -> InducingGradients:
        """Derivatives of :meth:`data_term` (see the module docstring for the formulas).

        ``targets=False`` leaves out ``∂/∂T`` (n × c), e.g. when only
        :attr:`InducingGradients.target_products` are needed.

        With ``A Aᵀ = B - I`` and ``β = (T - Aᵀ B⁻¹ A T)/σ²`` the formulas become
        ``∂/∂K_fu = Aᵀ ((c/σ)(B⁻¹ - I) L_u⁻¹ + B⁻¹ A T Eᵀ/σ²) - T Eᵀ/σ²`` with ``E = Vᵀ β``
        (M × c), and ``∂/∂K_uu = c/2 L_u⁻ᵀ (A Aᵀ - I + B⁻¹) L_u⁻¹ + ½ E Eᵀ``: one
        (n × M)·(M × M) and one (n × c)·(c × M) product are the only work of order n.
        """
        sigma, s2, c, M = np.sqrt(self.noise), self.noise, self.m, self.n_inducing
        eye, T, C = np.eye(M), self.targets, self._c
        # A β = (A T - A Aᵀ B⁻¹ A T)/σ² = (A T - (B - I) C)/σ² = C/σ²: β = (Q + σ²I)⁻¹ T is not formed
        E = trmm_lower(self._L_inv, C.copy(), transpose=True, alpha=sigma / s2)  # Vᵀ β = σ L_u⁻ᵀ A β
        B_inv = self._B_inv
        P = B_inv - eye
        trmm_lower(self._L_inv, P, right=True)  # (B⁻¹ - I) L_u⁻¹
        R = C @ E.T
        R *= 1.0 / s2
        R += (c / sigma) * P
        d_fu = gemm_nt_update(-1.0 / s2, T, E, self._At @ R)  # Aᵀ R - T Eᵀ/σ², no second (n, M) pass
        # L_u⁻ᵀ (A Aᵀ - I + B⁻¹) L_u⁻¹ = L_u⁻ᵀ (A Aᵀ L_u⁻¹ + P): two more trmm
        S = trmm_lower(self._L_inv, self._AAt.copy(), right=True)
        S += P
        d_uu = trmm_lower(self._L_inv, S, transpose=True, alpha=0.5 * c)
        d_uu += 0.5 * (E @ E.T)
        d_uu = 0.5 * (d_uu + d_uu.T)
        TT = np.einsum("ij,ij->j", T, T)  # |T_d|² per column
        products = (TT - np.einsum("ij,ij->j", self._AT, C)) / s2  # Σ_t T_td β_td
        # |β|² σ⁴ = |T|² - 2 <A T, C> + <C, A Aᵀ C>, and A Aᵀ C = (B - I) C = A T - C
        beta_sq = float(np.sum(products)) / s2 - float(np.sum(C * C)) / s2**2
        trace = float(np.sum(self.k_diag)) - self._trace_Q()
        d_noise = 0.5 * c / s2 * (self.n - M + float(np.trace(B_inv))) - 0.5 * beta_sq - 0.5 * c * trace / s2**2
        beta = (T - self._At @ C) / s2 if targets else None
        return InducingGradients(d_uu, d_fu, 0.5 * c / s2, d_noise, beta, products)

    def mean(self, K_cross: npt.ArrayLike) -> Array:
        """Predictive mean ``K_*u α_u`` (k, c) from the cross-covariances ``K_*u`` (k, M) with the inducing inputs."""
        return np.asarray(K_cross) @ self.alpha

    def variance_matrix(self) -> Array:
        """``C = K_uu⁻¹ - Σ`` (M, M): the predictive variance is ``k_** - k_*uᵀ C k_*u``."""
        L_inv = self._L_inv
        W = trsm_lower(self._factor_B.L, L_inv.copy())  # L_B⁻¹ L_u⁻¹
        return L_inv.T @ L_inv - W.T @ W

    def variance(self, K_cross: npt.ArrayLike, k_diag: npt.ArrayLike) -> Array:
        """Predictive variance of the latent function (k,) at test points (Titsias eq. 10).

        Parameters
        ----------
        K_cross : array_like, shape (k, M)
            Cross-covariances of the test points with the inducing inputs.
        k_diag : array_like, shape (k,)
            Prior variances of the test points.
        """
        v = trsm_lower(self.factor.L, np.array(np.asarray(K_cross, dtype=np.float64).T, order="C"))  # L_u⁻¹ k_*u
        w = trsm_lower(self._factor_B.L, v.copy())
        var = np.asarray(k_diag, dtype=np.float64) - np.sum(v * v, axis=0) + np.sum(w * w, axis=0)
        return clip_variance(var, k_diag)
