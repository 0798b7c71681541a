"""Observations with missing entries: which rows each column has, and how a fit starts from them.

A GPDM learns from an observation matrix ``Y`` (N × D) whose missing entries are NaN
(DESIGN.md §12): a frame may be missing whole (a dropped stretch), or only in some
columns (a joint or marker lost for a while). The observation term of the objective is
then a sum over the columns of the log likelihood of each column's observed rows. Columns
that miss the same rows share one kernel matrix, so the term is evaluated once per
*pattern* (:func:`column_groups`): one factorisation for a clip without gaps or with whole
frames missing, one more for every joint that is lost in frames of its own.

The latent states of frames without any observation stay in the objective: the dynamics
place them between their neighbours, and the observation GP predicts the missing entries
there (:func:`group_predictions`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from .conditioning import ConditionedGP
from .inducing import InducingGP
from .kernels import Kernel

__all__ = [
    "ColumnGroup",
    "column_groups",
    "group_predictions",
    "interpolate_missing",
    "nan_standardise",
    "observed_mask",
]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ColumnGroup:
    """Columns of ``Y`` that are observed in exactly the same rows.

    Attributes
    ----------
    rows : ndarray of int, shape (n_g,)
        The rows (frames) where these columns are observed, increasing.
    columns : ndarray of int, shape (c_g,)
        The columns, increasing.
    """

    rows: np.ndarray
    columns: np.ndarray


def observed_mask(Y: npt.ArrayLike) -> np.ndarray | None:
    """Where ``Y`` (N, D) is observed (finite), or None when every entry is.

    Raises
    ------
    InputError
        For infinite entries (missing is NaN), or a column without a single observed entry.
    """
    Y = np.asarray(Y, dtype=np.float64)
    if np.any(np.isinf(Y)):
        row, col = np.argwhere(np.isinf(Y))[0]
        raise InputError(f"Y: entry ({row}, {col}) is infinite; mark missing entries with NaN")
    observed = ~np.isnan(Y)
    if observed.all():
        return None
    empty = np.flatnonzero(~observed.any(axis=0))
    if empty.size:
        raise InputError(
            f"Y: column {int(empty[0])} has no observed entry ({empty.size} such columns): nothing to learn it from"
        )
    return observed


def column_groups(observed: np.ndarray) -> list[ColumnGroup]:
    """The columns of the mask ``observed`` (N, D) grouped by their observed rows, in column order."""
    observed = np.asarray(observed, dtype=bool)
    patterns, first, inverse = np.unique(observed.T, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(first)  # groups in the order of their first column
    return [ColumnGroup(np.flatnonzero(patterns[g]), np.flatnonzero(inverse == g)) for g in order]


def nan_standardise(Y: Array) -> tuple[Array, Array, Array]:
    """Mean, standard deviation (1 for constant columns) and ``(Y - mean) / std`` over the observed entries."""
    mean = np.nanmean(Y, axis=0)
    std = np.nanstd(Y, axis=0)
    std = np.where(std > 0, std, 1.0)
    return mean, std, (Y - mean) / std


def interpolate_missing(Y: Array, sequence_starts) -> Array:
    """``Y`` (N, D) with its NaN entries filled linearly in time within each sequence.

    Constant before the first and after the last observed frame of a sequence; the column's
    mean over all sequences where a sequence has none. Only for a starting point (the PCA
    initialisation of the latents), never as data.
    """
    Y = np.array(Y, dtype=np.float64)
    n = Y.shape[0]
    bounds = [*sorted(int(s) for s in sequence_starts), n]
    means = np.nanmean(Y, axis=0)
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        block = Y[a:b]
        t = np.arange(b - a)
        for d in np.flatnonzero(np.isnan(block).any(axis=0)):
            seen = ~np.isnan(block[:, d])
            block[:, d] = np.interp(t, t[seen], block[seen, d]) if seen.any() else means[d]
    return Y


def group_predictions(kernel: Kernel, X: Array, Yn: Array, observed: np.ndarray, noise: float, scales: Array,
                      Z: Array | None = None) -> tuple[Array, Array]:  # fmt: skip
    """Posterior mean and variance of every entry of ``Yn`` given each column's observed rows.

    For every column group (:func:`column_groups`) the observation GP on the scaled targets
    ``Yn[rows, columns] · w`` is conditioned on the group's observed rows (exactly, or
    through the inducing inputs ``Z``) and predicts at all N latent states.

    Parameters
    ----------
    kernel : Kernel
        The fitted observation kernel.
    X : ndarray, shape (N, dim)
        Latent states (kernel inputs) of the frames.
    Yn : ndarray, shape (N, D)
        Standardised observations; unobserved entries are not read.
    observed : ndarray of bool, shape (N, D)
    noise : float
        Observation noise variance σ² (of the scaled targets).
    scales : ndarray, shape (D,)
        Per-column scales w.
    Z : ndarray, shape (M, dim), optional
        Inducing inputs of the sparse solver.

    Returns
    -------
    mean : ndarray, shape (N, D)
        Predictive mean in the units of ``Yn``.
    variance : ndarray, shape (N, D)
        Predictive variance of an observation, ``(var f + σ²) / w²``, in the units of ``Yn``².
    """
    mean = np.empty(Yn.shape)
    variance = np.empty(Yn.shape)
    k_diag = kernel.diag(X)
    for g in column_groups(observed):
        T = Yn[np.ix_(g.rows, g.columns)] * scales[g.columns]
        Xg = X[g.rows]
        if Z is None:
            gp = ConditionedGP(kernel(Xg), T, noise)
            K_cross = kernel(X, Xg)
        else:
            gp = InducingGP(kernel(Z), kernel(Xg, Z), kernel.diag(Xg), T, noise)
            K_cross = kernel(X, Z)
        mean[:, g.columns] = gp.mean(K_cross) / scales[g.columns]
        var_f = gp.variance(K_cross, k_diag)
        variance[:, g.columns] = (var_f[:, None] + noise) / scales[g.columns] ** 2
    return mean, variance
