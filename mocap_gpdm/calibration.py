"""Scores of probabilistic forecasts: interval coverage, the energy score, a random-walk baseline.

A probabilistic forecast here is a set of samples, shape (S, frames, d), e.g. sampled
forecasts of the root-relative joint coordinates of a clip (:func:`pose_coordinates`).

* **Coverage** of the central interval of level ``a``: the fraction of true values between
  the ``(1 - a)/2`` and ``(1 + a)/2`` quantiles of the samples of their own coordinate and
  frame. A calibrated forecast covers a fraction ``a`` (Gneiting, Balabdaoui, Raftery,
  J. R. Stat. Soc. B 69, 2007: marginal calibration).
* **Energy score** (Gneiting and Raftery, JASA 102, 2007, eq. 22), a proper score of a
  multivariate forecast ``F`` at the truth ``y``: ``ES = E|X - y| - ½ E|X - X'|`` with X, X'
  independent draws of F; estimated from S samples with the unbiased pair term
  ``1/(2 S (S-1)) Σ_{s≠s'} |X_s - X_s'|``. Lower is better; for one sample (a point
  forecast) it is the Euclidean error.
* :class:`GaussianRandomWalk`: ``y_{t+1} = y_t + ε``, ``ε ~ N(μ, Σ)`` with μ and Σ the mean
  and covariance of the frame-to-frame steps of training sequences: the simplest
  probabilistic forecast, whose spread grows as ``√k`` with the horizon.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .core.clip import Clip
from .errors import InputError
from .predictions import root_relative_positions

__all__ = ["interval_hits", "energy_score", "GaussianRandomWalk", "pose_coordinates"]

Array = npt.NDArray[np.float64]


def _check_samples(samples: npt.ArrayLike, truth: npt.ArrayLike) -> tuple[Array, Array]:
    X = np.asarray(samples, dtype=np.float64)
    y = np.asarray(truth, dtype=np.float64)
    if X.ndim < 2 or X.shape[1:] != y.shape:
        raise InputError(f"samples: expected shape (S, *{y.shape}) for the truth's shape {y.shape}, got {X.shape}")
    if X.shape[0] < 1 or not np.all(np.isfinite(X)) or np.any(np.isinf(y)):
        raise InputError("samples, truth: expected at least one sample, finite samples and no infinite truth")
    return X, y


def interval_hits(samples: npt.ArrayLike, truth: npt.ArrayLike, levels: Sequence[float] = (0.5, 0.9)) -> np.ndarray:
    """Whether each true value lies in the central interval of each level of its samples.

    Parameters
    ----------
    samples : array_like, shape (S, ...)
        S samples of every value.
    truth : array_like, shape (...)
        The true values.
    levels : sequence of float in (0, 1)
        Nominal coverages of the central intervals (``numpy.quantile``, linear interpolation).

    Returns
    -------
    hits : ndarray of bool, shape (len(levels), ...)
        Their means (over whatever values a table pools) are the empirical coverages.
        A missing true value (NaN, e.g. an occluded marker) is no hit: pool over
        ``numpy.isfinite(truth)``.
    """
    X, y = _check_samples(samples, truth)
    levels = np.asarray(levels, dtype=np.float64)
    if levels.ndim != 1 or not np.all((levels > 0) & (levels < 1)):
        raise InputError(f"levels: expected nominal coverages strictly between 0 and 1, got {levels}")
    q = np.quantile(X, np.concatenate([(1 - levels) / 2, (1 + levels) / 2]), axis=0)
    lower, upper = q[: len(levels)], q[len(levels) :]
    return (lower <= y) & (y <= upper)


def energy_score(samples: npt.ArrayLike, truth: npt.ArrayLike) -> Array:
    """Energy score of the samples of each vector (module docstring), in the units of the values.

    Parameters
    ----------
    samples : array_like, shape (S, ..., d)
        S samples of each d-vector (e.g. every frame's root-relative joint coordinates).
    truth : array_like, shape (..., d)
        Missing coordinates (NaN) are left out of their vector: the score of a frame with
        an occluded marker is that of the markers seen.

    Returns
    -------
    score : ndarray, shape (...)
    """
    X, y = _check_samples(samples, truth)
    if y.ndim < 1:
        raise InputError("truth: expected vectors (..., d)")
    missing = np.isnan(y)
    if np.any(missing):
        X, y = np.where(missing, 0.0, X), np.where(missing, 0.0, y)
    S = X.shape[0]
    accuracy = np.linalg.norm(X - y, axis=-1).mean(axis=0)
    if S == 1:
        return accuracy
    # pairwise distances from Gram matrices: no (S, S, ..., d) array
    Z = np.moveaxis(X, 0, -2)  # (..., S, d)
    sq = np.sum(Z * Z, axis=-1)
    d2 = sq[..., :, None] + sq[..., None, :] - 2.0 * (Z @ np.swapaxes(Z, -1, -2))
    spread = np.sqrt(np.maximum(d2, 0.0)).sum(axis=(-2, -1)) / (2.0 * S * (S - 1))
    return accuracy - spread


def pose_coordinates(clip: Clip) -> Array:
    """Root-relative joint coordinates of every frame, root excluded, in mm, shape (frames, 3·(J - 1)).

    The coordinates of DESIGN.md §10's MPJPE (marker clips: every marker's absolute position).
    """
    from .kinematics import joint_positions

    mm = 1000.0 * clip.skeleton.metres_per_unit
    P = joint_positions(clip) if clip.skeleton.is_marker_set else root_relative_positions(clip)[:, 1:]
    return P.reshape(P.shape[0], -1) * mm


@dataclass(frozen=True)
class GaussianRandomWalk:
    """``y_{t+1} = y_t + ε``, ``ε ~ N(drift, covariance)`` (module docstring).

    Attributes
    ----------
    drift : ndarray, shape (d,)
    covariance : ndarray, shape (d, d)
        Positive semi-definite (d may exceed the number of training steps).
    """

    drift: Array
    covariance: Array

    @classmethod
    def fit(cls, sequences: Sequence[npt.ArrayLike]) -> GaussianRandomWalk:
        """Maximum-likelihood drift and covariance of the steps of ``sequences`` (each (frames, d))."""
        steps = []
        for i, seq in enumerate(sequences):
            Y = np.asarray(seq, dtype=np.float64)
            if Y.ndim != 2 or not np.all(np.isfinite(Y)):
                raise InputError(f"sequences[{i}]: expected finite rows (frames, d), got shape {Y.shape}")
            steps.append(np.diff(Y, axis=0))
        if not steps or len({s.shape[1] for s in steps}) != 1:
            raise InputError("sequences: expected at least one sequence, all of the same width")
        D = np.concatenate(steps)
        if D.shape[0] < 2:
            raise InputError(f"sequences: need at least two steps to fit a random walk, got {D.shape[0]}")
        drift = D.mean(axis=0)
        return cls(drift, np.cov(D, rowvar=False, bias=True).reshape(D.shape[1], D.shape[1]))

    def sample(self, last: npt.ArrayLike, n_steps: int, n_samples: int, rng: np.random.Generator) -> Array:
        """Sampled continuations of ``last`` (d,): shape (n_samples, n_steps, d), frames 1..n_steps."""
        last = np.asarray(last, dtype=np.float64)
        if last.shape != self.drift.shape:
            raise InputError(f"last: expected shape {self.drift.shape}, got {last.shape}")
        w, U = np.linalg.eigh(self.covariance)
        root = U * np.sqrt(np.maximum(w, 0.0))  # root @ rootᵀ = covariance, also when singular
        steps = self.drift + rng.standard_normal((int(n_samples), int(n_steps), last.shape[0])) @ root.T
        return last + np.cumsum(steps, axis=1)
