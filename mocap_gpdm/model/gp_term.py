"""One GP term of the GPDM objective with its gradients, exact or through inducing inputs.

Both terms of the GPDM's negative log posterior (the observation GP and the dynamics GP,
:mod:`~mocap_gpdm.model.gpdm_objective`) have the form ``-log p(T | X)`` of a GP with c
target columns sharing one kernel. :func:`gp_term` evaluates it and its derivatives with
respect to the inputs, the kernel's log hyperparameters, the log noise variance and the
targets (:func:`observation_term`: the observation GP's, summed over column groups where
entries are missing), with one of two solvers behind one interface:

* exact (``Z=None``): :class:`~mocap_gpdm.model.conditioning.ConditionedGP`, with
  ``∂/∂K = -½ W``, ``W = α αᵀ - c K⁻¹`` (R&W eq. 5.9), contracted by the kernel's
  :class:`~mocap_gpdm.model.kernels.Gram`; ``O(n³)``;
* inducing (``Z`` given, M × dim): :class:`~mocap_gpdm.model.inducing.InducingGP`, the
  negative of Titsias' bound, with its derivatives with respect to ``K_uu``, ``K_fu`` and
  ``diag K_ff`` contracted by the kernel's ``Gram`` of Z, its
  :class:`~mocap_gpdm.model.kernels.CrossGram` of (X, Z) and its
  :class:`~mocap_gpdm.model.kernels.DiagGram` of X; ``O(n M²)``, no n × n matrix.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .conditioning import ConditionedGP
from .inducing import InducingGP
from .kernels import Kernel

if TYPE_CHECKING:
    from .missing import ColumnGroup

__all__ = ["GPTerm", "gp_term", "observation_term"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class GPTerm:
    """``-log p(T | X)`` without its constant (or the negative VFE bound) and its derivatives.

    Attributes
    ----------
    value : float
    inputs : ndarray, shape (n, dim)
        With respect to the training inputs X.
    inducing : ndarray, shape (M, dim), or None
        With respect to the inducing inputs Z (None for the exact solver).
    theta : ndarray, shape (n_theta,)
        With respect to the kernel's free log hyperparameters.
    log_noise : float
        With respect to ``log σ²``.
    targets : ndarray, shape (n, c), or None
        With respect to the targets T (``K_y⁻¹ T`` for the exact solver); None when not asked for.
    target_products : ndarray, shape (c,)
        ``Σ_t T_td ∂/∂T_td`` per column: the derivative with respect to a log scale of column d.
    jitter : float
        Jitter the factorisation needed (of ``K + σ²I``, or of ``K_uu``).
    """

    value: float
    inputs: Array
    inducing: Array | None
    theta: Array
    log_noise: float
    targets: Array | None
    target_products: Array
    jitter: float


def gp_term(kernel: Kernel, X: Array, T: Array, noise: float, Z: Array | None = None, *,
            targets: bool = True) -> GPTerm:  # fmt: skip
    """Evaluate one GP term (see the module docstring).

    Parameters
    ----------
    kernel : Kernel
    X : ndarray, shape (n, dim)
        Training inputs (in the kernel's space; not validated).
    T : ndarray, shape (n, c)
        Targets.
    noise : float
        σ².
    Z : ndarray, shape (M, dim), optional
        Inducing inputs: use the inducing-point bound instead of the exact likelihood.
    targets : bool
        Whether to compute the gradient with respect to T (n × c; the sparse solver saves an
        (n × M)·(M × c) product without it); the per-column products are always computed.
    """
    if Z is None:
        gram = kernel._gram(X)
        gp = ConditionedGP(gram.K, T, noise, warn=False)  # the jitter is reported by the caller
        W = gp.gradient_weights()  # eq. 5.9
        theta = -0.5 * gram.theta_gradient(W) if kernel.n_theta else np.zeros(0)
        return GPTerm(gp.data_term(), -0.5 * gram.input_gradient(W), None, theta, -0.5 * noise * float(np.trace(W)),
                      gp.alpha, np.einsum("ij,ij->j", T, gp.alpha), gp.jitter)  # fmt: skip
    g_uu, g_fu, g_diag = kernel._gram(Z), kernel._cross_gram(X, Z), kernel._diag_gram(X)
    gp = InducingGP(g_uu.K, g_fu.K, g_diag.k, T, noise, warn=False)
    d = gp.gradients(targets)
    w_diag = np.full(X.shape[0], d.k_diag)
    g_X, g_Z = g_fu.input_gradients(d.K_fu)
    g_X = g_X + g_diag.input_gradient(w_diag)
    g_Z = g_Z + g_uu.input_gradient(d.K_uu)
    theta = np.zeros(0)
    if kernel.n_theta:
        theta = g_uu.theta_gradient(d.K_uu) + g_fu.theta_gradient(d.K_fu) + g_diag.theta_gradient(w_diag)
    return GPTerm(gp.data_term(), g_X, g_Z, theta, noise * d.noise, d.targets, d.target_products, gp.jitter)


def observation_term(k_Y: Kernel, X: Array, Yw: Array, noise: float, Z: Array | None,
                     groups: list[ColumnGroup] | None) -> GPTerm:  # fmt: skip
    """The observation GP term at kernel inputs ``X`` (N, dim) and targets ``Yw`` (N, D).

    With missing entries (``groups``: :func:`~mocap_gpdm.model.missing.column_groups`) the
    sum of one term per group of columns observed in the same rows.
    """
    if groups is None:
        return gp_term(k_Y, X, Yw, noise, Z, targets=False)
    value, log_noise, jitter = 0.0, 0.0, 0.0
    inputs = np.zeros_like(X)
    inducing = None if Z is None else np.zeros_like(Z)
    theta = np.zeros(k_Y.n_theta)
    products = np.zeros(Yw.shape[1])
    for g in groups:
        term = gp_term(k_Y, X[g.rows], Yw[np.ix_(g.rows, g.columns)], noise, Z, targets=False)
        value += term.value
        inputs[g.rows] += term.inputs
        if inducing is not None:
            inducing += term.inducing
        theta += term.theta
        log_noise += term.log_noise
        products[g.columns] = term.target_products
        jitter = max(jitter, term.jitter)
    return GPTerm(value, inputs, inducing, theta, log_noise, None, products, jitter)
