"""How uncertain the learned latent states of some frames are: a Laplace approximation.

A GPDM fit is a MAP estimate: it gives every frame one latent state. For frames that were
observed that is usually enough, but the state of a frame in a gap is only pinned by the
dynamics (whole frames missing) or by the joints still seen: its predictions should carry
that uncertainty. Around the MAP state ``x̂`` the negative log posterior ``L`` is
approximately quadratic in the latent parameters ``p`` of the chosen frames, with the rest
of ``x`` held at the MAP,

    p(p | Y, rest) ≈ N(p̂, H⁻¹),   H = ∂²L / ∂p²  at x̂,

(Laplace's method; Rasmussen & Williams §3.4 use it for GP classification). ``H`` is
computed here by central differences of the analytic gradient (two objective evaluations
per parameter of the chosen frames, or, for long gaps, per parameter of a band of frames).
Directions in which ``L`` does not change (the norm of an unnormalised quaternion
parameter, whose point is the same) have no curvature and move no prediction; they, and
any direction without positive curvature, are left out (a pseudo-inverse over the
positive eigenvalues).

A prediction ``μ(p)`` of the frames then gets the variance ``J H⁻¹ Jᵀ`` (first order,
``J = ∂μ/∂p`` by central differences as well) on top of its own GP variance.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["latent_covariance", "propagated_variance"]

Array = npt.NDArray[np.float64]

#: Relative step of the central differences (of a gradient: its error is O(h²) against the O(eps/h) of round-off).
STEP = 1e-5
#: Frames farther apart than this are treated as uncoupled when a gap is long (see :func:`latent_covariance`).
BANDWIDTH = 4
#: Eigenvalues below this fraction of the largest count as no curvature.
RELATIVE_CURVATURE = 1e-9


def latent_covariance(objective, x: Array, rows: npt.ArrayLike, *, step: float = STEP,
                      bandwidth: int = BANDWIDTH) -> Array:  # fmt: skip
    """Covariance of the latent parameters of ``rows`` given everything else at the MAP state ``x``.

    Parameters
    ----------
    objective : GPDMObjective
        The fitted objective (``objective(x) -> (value, gradient)``; latent parameters first,
        row-major).
    x : ndarray
        The MAP state of the objective.
    rows : array_like of int, shape (k,)
        The frames whose latent parameters are uncertain (increasing).
    step : float
        Relative finite-difference step.
    bandwidth : int
        When the rows span more than ``2·bandwidth + 1`` frames, the Hessian is taken as
        banded: frames more than ``bandwidth`` apart are treated as uncoupled (the dynamics
        couple a frame with its few neighbours; what the observation GP adds between distant
        frames is left out). Frames ``2·bandwidth + 1`` apart are then perturbed together,
        so the cost is ``2 (2·bandwidth + 1) param_dim`` evaluations however long the gap.

    Returns
    -------
    ndarray, shape (k · param_dim, k · param_dim)
        The pseudo-inverse of the Hessian over its positive eigenvalues (parameters in the
        order of ``rows``, each frame's ``param_dim`` parameters together).
    """
    rows = np.asarray(rows, dtype=np.intp)
    pd = objective.latent.param_dim
    idx = (rows[:, None] * pd + np.arange(pd)).reshape(-1)
    period = 2 * int(bandwidth) + 1
    banded = rows.size and int(rows[-1] - rows[0]) >= period
    colours = rows % period if banded else np.arange(rows.size)
    frame_of = np.repeat(rows, pd)
    H = np.zeros((idx.size, idx.size))
    for colour in np.unique(colours):
        members = np.flatnonzero(colours == colour)
        for k in range(pd):
            cols = members * pd + k  # positions in idx of the coordinates perturbed together
            h = step * np.maximum(1.0, np.abs(x[idx[cols]]))
            up, down = x.copy(), x.copy()
            up[idx[cols]] += h
            down[idx[cols]] -= h
            diff = objective(up)[1][idx] - objective(down)[1][idx]
            if not banded:
                H[:, cols[0]] = diff / (2.0 * h[0])
                continue
            # each row's change comes from the perturbed frame nearest to it (within the band)
            nearest = np.abs(frame_of[:, None] - rows[members][None, :]).argmin(axis=1)
            near = np.abs(frame_of - rows[members][nearest]) <= bandwidth
            H[np.flatnonzero(near), cols[nearest[near]]] = diff[near] / (2.0 * h[nearest[near]])
    H = 0.5 * (H + H.T)
    w, V = np.linalg.eigh(H)
    keep = w > RELATIVE_CURVATURE * max(float(w.max()), 0.0)
    return (V[:, keep] / w[keep]) @ V[:, keep].T


def propagated_variance(predict, params: Array, covariance: Array, *, step: float = STEP) -> Array:
    """Variance of ``predict(params)`` (k, c) from the parameters' covariance, to first order.

    ``predict`` maps latent parameters (k, param_dim) to predictions (k, c), each row of the
    output depending only on the same row of the input (one frame's state, one frame's
    prediction); only the frames' own blocks of ``covariance`` (k·param_dim square, frames
    in the order of ``params``) enter.

    Returns
    -------
    ndarray, shape (k, c)
        ``diag(J_t Σ_tt J_tᵀ)`` for every frame t.
    """
    params = np.asarray(params, dtype=np.float64)
    k, pd = params.shape
    base = predict(params)
    J = np.empty((k, base.shape[1], pd))
    for j in range(pd):
        h = step * np.maximum(1.0, np.abs(params[:, j]))
        up, down = params.copy(), params.copy()
        up[:, j] += h
        down[:, j] -= h
        J[:, :, j] = (predict(up) - predict(down)) / (2.0 * h[:, None])
    blocks = covariance.reshape(k, pd, k, pd)[np.arange(k), :, np.arange(k), :]  # (k, pd, pd)
    return np.einsum("tcp,tpq,tcq->tc", J, blocks, J)
