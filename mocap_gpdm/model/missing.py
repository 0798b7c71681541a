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
    "GroupGP",
    "group_gps",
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


@dataclass(frozen=True)
class GroupGP:
    """The observation GP of one column group, conditioned on the group's observed rows.

    ``mean(X)`` and ``variance(X)`` predict the group's columns (in the units of ``Yn``) at
    latent states ``X`` (n, dim).
    """

    group: ColumnGroup
    kernel: Kernel
    gp: ConditionedGP | InducingGP
    support: Array  # the training inputs of the group's rows, or the inducing inputs
    scales: Array  # w of the group's columns
    noise: float

    def mean(self, X: Array) -> Array:
        """Predictive mean (n, c_g) of the group's columns."""
        return self.gp.mean(self.kernel(X, self.support)) / self.scales

    def variance(self, X: Array) -> Array:
        """Predictive variance of an observation (n, c_g): ``(var f + σ²) / w²``."""
        var_f = self.gp.variance(self.kernel(X, self.support), self.kernel.diag(X))
        return (var_f[:, None] + self.noise) / self.scales**2


def group_gps(kernel: Kernel, X: Array, Yn: Array, observed: np.ndarray, noise: float, scales: Array,
              Z: Array | None = None) -> list[GroupGP]:  # fmt: skip
    """The observation GP of every column group, conditioned on the group's observed rows.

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
        Observation noise variance σ² (of the scaled targets ``Yn · w``).
    scales : ndarray, shape (D,)
        Per-column scales w.
    Z : ndarray, shape (M, dim), optional
        Inducing inputs of the sparse solver.
    """
    out = []
    for g in column_groups(observed):
        T = Yn[np.ix_(g.rows, g.columns)] * scales[g.columns]
        Xg = X[g.rows]
        if Z is None:
            gp, support = ConditionedGP(kernel(Xg), T, noise), Xg
        else:
            gp, support = InducingGP(kernel(Z), kernel(Xg, Z), kernel.diag(Xg), T, noise), Z
        out.append(GroupGP(g, kernel, gp, support, scales[g.columns], float(noise)))
    return out


def group_predictions(gps: list[GroupGP], X: Array, D: int) -> tuple[Array, Array]:
    """Posterior mean and variance (N, D) of every entry at the latent states ``X`` (N, dim), from :func:`group_gps`."""
    mean = np.empty((X.shape[0], D))
    variance = np.empty((X.shape[0], D))
    for g in gps:
        mean[:, g.group.columns] = g.mean(X)
        variance[:, g.group.columns] = g.variance(X)
    return mean, variance
