"""Latent trajectories of new frames under a fitted GPDM, the model held fixed (``GPDM.infer``).

For observation rows ``y_1..y_c`` (a context: consecutive frames of a clip the model may
never have seen) and ``f ≥ 0`` further frames to forecast, the latent states
``x_1..x_{c+f}`` are the MAP estimate of

    -log p(x | y, model) = Σ_{t≤c} NLL_Y(y_t | x_t) + λ Σ_t NLL_X(v_t | z_t) + const

where ``NLL_Y`` is the observation GP's predictive negative log density of a row (mean
``k_*ᵀ K_Y⁻¹ Y``, variance ``s² = k_** - k_*ᵀ K_Y⁻¹ k_* + σ_Y²`` shared by the columns, the
residual measured by the model's column weights ``w²`` as in training, or by a caller's
metric; R&W Alg. 2.1 lines 4-6), and ``NLL_X`` the dynamics GP's, for every transition
(``z_t`` the dynamics input of ``x_t``, ``v_t = targets(x_t, x_{t+1})``; λ the training
weight, D/m for B-GPDM). The predictive variances keep the states where the model knows
the data and the dynamics: away from the learned states every term costs more
(Lawrence's GPLVM inference of new points; for the future states, Wang, Fleet and
Hertzmann's MAP forecast of a trajectory rather than the mean prediction step by step).

The search is warm-started from training windows of ``c`` consecutive frames close to
the context, each with the training states that follow it, and the best optimum kept,
so that a context taken from the training frames starts at their learned states.

Gradients are analytic: the predictive terms' derivatives with respect to the cross-
and self-covariances are contracted with the kernel's input gradient over the training
and new points together (one Gram of the stacked points per GP per evaluation).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from .conditioning import ConditionedGP
from .inducing import InducingGP
from .kernels import Kernel
from .latent import LatentSpace
from .linalg import blas_threads_for
from .transitions import Transitions

__all__ = [
    "InferenceResult",
    "PredictiveTerm",
    "aligned_rows",
    "map_trajectory",
    "masked_sqdist",
    "nearest_windows",
    "warm_start",
]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class InferenceResult:
    """What :func:`infer_latents` found.

    Attributes
    ----------
    params : ndarray, shape (c, param_dim)
        Latent parameters of the context frames.
    points : ndarray, shape (c, point_dim)
        Their kernel inputs (vectors, unit quaternions, unit dual quaternions).
    objective : float
        Negative log posterior at ``params`` (up to a constant).
    start_rows : tuple of int
        First training row of every window the search started from, best first.
    converged : bool
        Whether L-BFGS-B met its tolerance from the best start.
    """

    params: Array
    points: Array
    objective: float
    start_rows: tuple[int, ...]
    converged: bool


def nearest_windows(Y_train: Array, sequence_starts: npt.ArrayLike, Y: Array, n: int = 3, follow: int = 0
                    ) -> list[int]:  # fmt: skip
    """First rows of the ``n`` training windows of ``len(Y)`` consecutive rows closest to ``Y``.

    Windows lie inside one sequence and do not overlap each other; the distance is the
    summed squared Euclidean distance of the rows (over the entries of ``Y`` that are not
    NaN: :func:`masked_sqdist`). With ``follow``, only windows followed
    by at least that many rows of their sequence count (what a forecast of ``follow``
    frames can start from; all windows when none is). When no sequence is long enough,
    the rows nearest to ``Y``'s first row are returned (windows of one row).
    """
    T, c = Y_train.shape[0], Y.shape[0]
    starts = np.asarray(sequence_starts, dtype=np.intp)
    ends = np.append(starts[1:], T)
    d2 = masked_sqdist(Y_train, Y)  # (T, c)
    first = np.concatenate([np.arange(a, b - c + 1) for a, b in zip(starts, ends, strict=True) if b - a >= c]
                           or [np.zeros(0, dtype=np.intp)]).astype(np.intp)  # fmt: skip
    if first.size and follow > 0:
        room = ends[np.searchsorted(starts, first, side="right") - 1] - (first + c)
        if np.any(room >= follow):
            first = first[room >= follow]
    if first.size:
        cost = d2[first[:, None] + np.arange(c), np.arange(c)].sum(axis=1)
        width = c
    else:
        first, cost, width = np.arange(T), d2[:, 0], 1
    chosen: list[int] = []
    order = np.argsort(cost, kind="stable")
    for i in order:
        t = int(first[i])
        if all(abs(t - u) >= width for u in chosen):
            chosen.append(t)
            if len(chosen) == n:
                break
    return chosen


def masked_sqdist(A: Array, B: Array) -> Array:
    """Squared distances ``Σ_d (a_sd - b_td)²`` (n, k) of rows ``A`` (n, D) to rows ``B`` (k, D), over the
    entries of each ``b_t`` that are not NaN (matrix products, no (n, k, D) array)."""
    seen = ~np.isnan(B)
    Bz = np.where(seen, B, 0.0)
    if seen.all():
        return np.maximum(np.sum(A**2, 1)[:, None] + np.sum(Bz**2, 1)[None, :] - 2.0 * A @ Bz.T, 0.0)
    return np.maximum((A**2) @ seen.T.astype(np.float64) + np.sum(Bz**2, 1)[None, :] - 2.0 * A @ Bz.T, 0.0)


def aligned_rows(Y_train: Array, sequence_starts: npt.ArrayLike, Y: Array, jump_frames: float = 10.0
                 ) -> np.ndarray:  # fmt: skip
    """The training row that each row of ``Y`` (c, D) replays: nearest in sum, and consecutive where it can be.

    A start for a long stretch of frames with gaps (:meth:`GPDM.infer` with ``init``): the
    rows ``s_1..s_c`` minimise ``Σ_t d(t, s_t) + J · #{t : s_t ≠ s_{t-1} + 1}``, with ``d`` the
    squared distance over the observed (not NaN) entries of ``y_t`` (:func:`masked_sqdist`;
    0 for a row with none), a step to the next row of the same sequence free and any
    other step (a jump) costing ``J = jump_frames · median_t min_s d(t, s)``. Frames in a
    gap thus continue the training motion the frames before them matched, and a jump is
    made only where it pays for itself over about ``jump_frames`` frames. Dynamic
    programming (Viterbi) over the c frames, O(c · N) (a jump's best predecessor is the
    previous frame's best row); the training rows ``Y_train`` (N, D) are compared in the
    same units as ``Y``.
    """
    N, c = Y_train.shape[0], Y.shape[0]
    d = masked_sqdist(Y_train, Y).T  # (c, N)
    starts = np.zeros(N, dtype=bool)
    starts[np.asarray(sequence_starts, dtype=np.intp)] = True
    seen = ~np.isnan(Y).all(axis=1)
    J = jump_frames * (float(np.median(d[seen].min(axis=1))) if seen.any() else 0.0) + 1e-12
    cost = d[0].copy()
    keep = np.zeros((c, N), dtype=bool)  # s_t = s_{t-1} + 1 at (t, s)
    best_before = np.zeros(c, dtype=np.intp)
    for t in range(1, c):  # sequential by nature: each frame's costs need the previous frame's
        stay = np.full(N, np.inf)
        stay[1:] = np.where(starts[1:], np.inf, cost[:-1])
        best_before[t] = int(np.argmin(cost))
        keep[t] = stay <= cost[best_before[t]] + J
        cost = d[t] + np.where(keep[t], stay, cost[best_before[t]] + J)
    rows = np.empty(c, dtype=np.intp)
    rows[-1] = int(np.argmin(cost))
    for t in range(c - 1, 0, -1):
        rows[t - 1] = rows[t] - 1 if keep[t, rows[t]] else best_before[t]
    return rows


class PredictiveTerm:
    """One GP of a fitted GPDM as a predictive density: kernel, support, ``C``, ``α``, ``σ²``.

    The support ``X`` is what the GP's cross-covariances are taken against (its training
    inputs, or its inducing inputs), ``C`` its :meth:`variance_matrix` (``(K + σ²I)⁻¹`` of an
    exact GP).
    """

    def __init__(self, kernel: Kernel, X: Array, gp: ConditionedGP | InducingGP, noise: float) -> None:
        self.kernel, self.X, self.alpha, self.noise = kernel, X, gp.alpha, float(noise)
        self.inverse = gp.variance_matrix()  # once: every evaluation then needs products, not solves

    def nll(self, Xs: Array, T: Array, metric: Array, observed: np.ndarray | None = None
            ) -> tuple[float, Array, Array]:  # fmt: skip
        """``Σ_i ½ r_iᵀ M r_i / s_i² + m_i/2 ln s_i²`` (``r = t - μ``) and its gradients on ``Xs`` and ``T``.

        ``μ = K_* α`` and ``s² = k_** - k_*ᵀ K⁻¹ k_* + σ²`` are the GP's predictive mean and
        variance at the test inputs ``Xs`` (k, dim) (R&W Alg. 2.1 lines 4-6); ``M`` (m, m) is
        the metric of the residuals (``diag w²`` for the observation GP, ``I`` for the
        dynamics GP). With ``observed`` (k, m), a row's residual has only its observed
        entries (``r_oᵀ M_oo r_o``, the rest not read) and ``m_i`` is their number; else
        ``m_i = m``. The derivatives with respect to ``K_*`` and ``k_**`` are contracted
        with the kernel's cross-covariance and diagonal gradients (k × n, never (n + k)²).
        """
        cross, diag = self.kernel._cross_gram(Xs, self.X), self.kernel._diag_gram(Xs)
        Ks, kss = cross.K, diag.k
        B = self.inverse @ Ks.T  # K⁻¹ k_*, (n, k)
        s2 = np.maximum(kss - np.sum(Ks.T * B, axis=0) + self.noise, 1e-12)
        r = T - Ks @ self.alpha
        if observed is None:
            m = float(T.shape[1])
            rM = r @ metric
        else:
            m = observed.sum(axis=1).astype(np.float64)
            r = np.where(observed, r, 0.0)
            rM = np.where(observed, r @ metric, 0.0)
        q = np.sum(rM * r, axis=1)
        value = 0.5 * float(np.sum(q / s2)) + 0.5 * float(np.sum(m * np.log(s2)))
        g_mu = -rM / s2[:, None]
        g_s2 = -0.5 * q / s2**2 + 0.5 * m / s2
        g_Ks = g_mu @ self.alpha.T - 2.0 * g_s2[:, None] * B.T  # ∂/∂K_* through μ and s²
        g_Xs = cross.input_gradients(g_Ks)[0] + diag.input_gradient(g_s2)  # ∂s²/∂k_** = 1
        return value, g_Xs, -g_mu


class _Simulating(Protocol):
    params_: Array
    sequence_starts_: np.ndarray
    latent: LatentSpace

    def simulate(self, start: Array, n_steps: int, previous: Array | None = None) -> Array: ...


def warm_start(model: _Simulating, row: int, c: int, n: int) -> Array:
    """Parameters of ``n`` states: the training window of ``c`` rows from ``row`` and what follows it.

    Where the window's sequence ends first, the rest is the model's mean prediction from
    its last state; a window longer than its sequence is its first state repeated.
    """
    P = model.params_
    ends = np.append(np.asarray(model.sequence_starts_, dtype=np.intp)[1:], P.shape[0])
    end = int(ends[np.searchsorted(ends, row, side="right")])
    if row + c > end:
        return np.repeat(P[row : row + 1], n, axis=0)
    take = P[row : min(end, row + n)]
    if take.shape[0] == n:
        return take.copy()
    X = model.latent.points(take)
    more = model.simulate(X[-1], n - take.shape[0], previous=X[-2] if X.shape[0] > 1 else X[-1])[1:]
    return np.concatenate([take, model.latent.params_from_points(more)])


def map_trajectory(objective: _TrajectoryObjective, starts: Sequence[Array], *, max_iter: int = 100
                   ) -> tuple[Array, float, bool]:  # fmt: skip
    """The most probable latent trajectory (module docstring) from each start; the best one.

    Parameters
    ----------
    objective : _TrajectoryObjective
        ``-log p(x | y, model)`` of the ``n`` new states (built by ``GPDM.infer``).
    starts : sequence of ndarray, shape (n, param_dim)
        Initial parameters of the states.
    max_iter : int
        L-BFGS-B iteration cap per start.

    Returns
    -------
    params : ndarray, shape (n, param_dim)
    objective : float
    converged : bool
    """
    best = None
    with blas_threads_for(objective.observation.X.shape[0]):
        for P0 in starts:
            res = minimize(objective, P0.ravel(), jac=True, method="L-BFGS-B", options={"maxiter": int(max_iter)})
            if best is None or res.fun < best.fun:
                best = res
    return best.x.reshape(P0.shape), float(best.fun), bool(best.success)


class _TrajectoryObjective:
    """``P ↦ (-log p(x_1..x_n | y_1..y_c), gradient)``: observed rows ``Yn`` (standardised, NaN where
    missing) for the first ``c`` states, the dynamics for every transition."""

    def __init__(self, latent: LatentSpace, transitions: Transitions, observation: PredictiveTerm,
                 dynamics: PredictiveTerm, Yn: Array, metric: Array, weight: float) -> None:  # fmt: skip
        self.latent, self.observation, self.dynamics = latent, observation, dynamics
        observed = ~np.isnan(Yn)
        self._mask = None if observed.all() else observed  # the observation term reads only these entries
        self.Yn, self.metric, self.weight = np.where(observed, Yn, 0.0), metric, float(weight)
        self.c = Yn.shape[0]
        self.transitions = transitions

    def __call__(self, x: Array) -> tuple[float, Array]:
        lat = self.latent
        P = x.reshape(-1, lat.param_dim)
        X = lat.points(P)
        gX = np.zeros_like(X)
        value, gX[: self.c], _ = self.observation.nll(X[: self.c], self.Yn, self.metric, self._mask)
        tr = self.transitions
        if not tr.this.size:
            return float(value), lat.points_vjp(P, gX).ravel()
        Z, V = tr.inputs(lat, P, X)
        v_dyn, gZ, gV = self.dynamics.nll(Z, V, np.eye(V.shape[1]))
        gP = tr.inputs_vjp(lat, P, gX, self.weight * gZ, self.weight * gV)
        return float(value + self.weight * v_dyn), gP.ravel()
