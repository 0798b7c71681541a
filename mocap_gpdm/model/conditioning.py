"""One Gaussian process conditioned on its training targets: the package's only GP solver.

:class:`ConditionedGP` takes the noiseless kernel matrix of the training inputs, the noise
variance and the targets, factorises ``K + σ²I`` once with the jittered Cholesky
(:func:`~mocap_gpdm.model.linalg.jittered_cholesky`) and gives everything the package
computes from that factor (Rasmussen & Williams, *Gaussian Processes for Machine
Learning*, 2006, Algorithm 2.1 and eq. 5.9):

* ``α = (K + σ²I)⁻¹ T`` (Alg. 2.1 line 3) and the log determinant (line 7);
* the data term ``m/2 ln|K + σ²I| + ½ tr(Tᵀ α)`` of a negative log likelihood, and the
  log marginal likelihood (line 8);
* ``W = α αᵀ - m (K + σ²I)⁻¹``, which every analytic gradient contracts with the kernel's
  derivatives (eq. 5.9, summed over the m target columns);
* the predictive mean ``K_* α`` (line 4) and variance ``k_** - ||L⁻¹ K_*ᵀ||²`` (lines
  5-6), negative round-off clipped to 0 and a warning beyond it.

:class:`~mocap_gpdm.model.gp.GaussianProcess`, the observation term and the dynamics term
of the GPDM objective (:mod:`~mocap_gpdm.model.gpdm_objective`) and the GPDM's
predictions (:class:`~mocap_gpdm.model.gpdm.GPDM`) all use it; an inducing-point solver
implements the same interface.
"""

from __future__ import annotations

import warnings

import numpy as np
import numpy.typing as npt
from scipy.linalg import solve_triangular

from .linalg import CholeskyFactor, jittered_cholesky

__all__ = ["ConditionedGP", "LOG_2PI", "clip_variance"]

Array = npt.NDArray[np.float64]
LOG_2PI = float(np.log(2.0 * np.pi))
#: Negative predictive variances down to this fraction of the prior variance are round-off.
_ROUND_OFF = 1e-8


class ConditionedGP:
    """A GP conditioned on targets ``T``: ``K + σ²I`` factorised once.

    Parameters
    ----------
    K : array_like, shape (n, n)
        Noiseless kernel matrix of the training inputs (not modified).
    targets : array_like, shape (n, m)
        Training targets, one column per output (they share the kernel).
    noise : float
        Noise variance σ² added to the diagonal.
    warn : bool
        Whether the factorisation warns when it needs jitter beyond round-off
        (:class:`~mocap_gpdm.model.linalg.IndefiniteKernelWarning`); inside an objective
        the caller reports the jitter instead.

    Attributes
    ----------
    factor : CholeskyFactor
        ``L Lᵀ = K + σ²I (+ jitter I)``, with the jitter it needed.
    alpha : ndarray, shape (n, m)
        ``(K + σ²I)⁻¹ T``.
    targets : ndarray, shape (n, m)
    """

    def __init__(self, K: npt.ArrayLike, targets: npt.ArrayLike, noise: float = 0.0, *, warn: bool = True) -> None:
        self.factor: CholeskyFactor = jittered_cholesky(K, noise=noise, warn=warn)  # R&W Alg. 2.1 line 2
        self.targets = np.asarray(targets, dtype=np.float64)
        self.alpha = self.factor.solve(self.targets)  # line 3

    @property
    def n(self) -> int:
        """Training points."""
        return self.factor.n

    @property
    def m(self) -> int:
        """Target columns."""
        return int(self.targets.shape[1])

    @property
    def jitter(self) -> float:
        """Absolute jitter the factorisation added (0.0 when none was needed)."""
        return self.factor.jitter

    def logdet(self) -> float:
        """``ln |K + σ²I|`` (Alg. 2.1 line 7)."""
        return self.factor.logdet()

    def data_term(self) -> float:
        """``m/2 ln|K + σ²I| + ½ tr(Tᵀ (K + σ²I)⁻¹ T)``: the negative log likelihood without its constant."""
        return 0.5 * self.m * self.logdet() + 0.5 * float(np.sum(self.targets * self.alpha))

    def log_marginal_likelihood(self) -> float:
        """``log p(T | X)`` summed over the m columns (Alg. 2.1 line 8)."""
        return -self.data_term() - 0.5 * self.n * self.m * LOG_2PI

    def gradient_weights(self) -> Array:
        """``W = α αᵀ - m (K + σ²I)⁻¹`` (n, n): ``∂ log p / ∂θ = ½ Σ W ⊙ ∂K/∂θ`` (eq. 5.9)."""
        return self.factor.weighted_inverse(-self.m, self.alpha)

    def mean(self, K_cross: npt.ArrayLike) -> Array:
        """Predictive mean ``K_* α`` (k, m) from the cross-covariances ``K_*`` (k, n) (Alg. 2.1 line 4)."""
        return np.asarray(K_cross) @ self.alpha

    def variance(self, K_cross: npt.ArrayLike, k_diag: npt.ArrayLike) -> Array:
        """Predictive variance of the latent function (k,), shared by the m columns (Alg. 2.1 lines 5-6).

        Parameters
        ----------
        K_cross : array_like, shape (k, n)
            Cross-covariances of the test points with the training points.
        k_diag : array_like, shape (k,)
            Prior variances of the test points.

        Negative values are clipped to 0: silently where they are round-off (down to
        ``1e-8`` of the prior variance), with a ``RuntimeWarning`` where they are larger,
        which means the kernel matrix is (nearly) indefinite.
        """
        v = solve_triangular(self.factor.L, np.asarray(K_cross).T, lower=True, check_finite=False)  # line 5
        return clip_variance(np.asarray(k_diag, dtype=np.float64) - np.sum(v * v, axis=0), k_diag)  # line 6

    def variance_matrix(self) -> Array:
        """``C = (K + σ²I)⁻¹`` (n, n): the predictive variance is ``k_** - k_*ᵀ C k_*``."""
        return self.factor.inverse()


def clip_variance(var: Array, k_diag: npt.ArrayLike) -> Array:
    """Predictive variances ``var`` with negative round-off clipped to 0 (a warning beyond round-off).

    Values down to ``-1e-8`` of the prior variance ``k_diag`` are round-off; larger negative
    ones mean the kernel matrix is (nearly) indefinite and raise a ``RuntimeWarning``.
    """
    k_diag = np.asarray(k_diag, dtype=np.float64)
    bad = var < -_ROUND_OFF * np.maximum(np.abs(k_diag), 1e-300)
    if np.any(bad):
        warnings.warn(
            f"clipped {int(np.sum(bad))} negative predictive variances (down to {float(np.min(var)):.3g}) to 0: "
            "the kernel matrix is nearly indefinite",
            RuntimeWarning,
            stacklevel=3,
        )
    return np.maximum(var, 0.0)
