"""Predictions of a trained GPDM as observations and clips, forecasting baselines, and errors.

:func:`forecast_observations` and :func:`forecast_clip` are the plain mean prediction of
a fitted :class:`~mocap_gpdm.model.gpdm.GPDM` from one of its learned states
(:meth:`~mocap_gpdm.model.gpdm.GPDM.simulate`, then the observation GP's mean, decoded by
the :class:`~mocap_gpdm.observations.FeatureSpec` with the root continuing from a given
pose). What ``train`` and ``predict`` report is the forecast from a context of frames
(:func:`mocap_gpdm.training.forecast_from_clip`), which infers the latent trajectory
instead and, on walks, stays on the learned cycle where the mean prediction stalls.

The baselines forecast from the training rows alone, in the same observation units, so
that a forecast can be judged against what a model-free method achieves:

* :func:`freeze_forecast` repeats the last training frame;
* :func:`constant_velocity_forecast` continues the last step of every channel;
* :func:`mean_forecast` repeats the mean training frame;
* :func:`nearest_neighbour_forecast` replays the frames that followed the training
  window closest to the last one (DESIGN.md errata 3 and §10: matched on root-relative
  joint positions over a context window), a strong baseline for periodic motion.

:func:`mpjpe` is the error papers report (DESIGN.md §10): mean per-joint position error
in millimetres, root-relative. :func:`observation_rmse` is the RMSE in observation units
with angle differences wrapped, and :func:`forecast_errors` gives both.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from .core.clip import Clip
from .errors import InputError
from .kinematics import joint_positions
from .model.gpdm import GPDM
from .observations import FeatureSpec, clip_from_observations

__all__ = [
    "BASELINES",
    "forecast_observations",
    "forecast_clip",
    "freeze_forecast",
    "constant_velocity_forecast",
    "mean_forecast",
    "nearest_neighbour_forecast",
    "root_relative_positions",
    "mpjpe_per_frame",
    "mpjpe",
    "forecast_errors",
    "observation_rmse",
    "rmse",
]

Array = npt.NDArray[np.float64]

#: Frames at the start of a forecast that :func:`forecast_errors` also reports on.
FIRST_FRAMES = 10


def forecast_observations(model: GPDM, n_steps: int, start_row: int = -1) -> Array:
    """Mean prediction of the ``n_steps`` observation rows after latent state ``start_row``.

    Parameters
    ----------
    model : GPDM
        A fitted model.
    n_steps : int
        Number of frames to predict (positive).
    start_row : int
        Row of the learned latent trajectory to continue (default: the last one; for
        several sequences, the last row of the sequence to continue).

    Returns
    -------
    Y : ndarray, shape (n_steps, D)
        ``μ_Y(x_{t+1}), …, μ_Y(x_{t+n})`` in the units of the training observations.
    """
    n_steps = _check_steps(n_steps)
    X = model.latent_points
    if not -X.shape[0] <= start_row < X.shape[0]:
        raise InputError(f"start_row: the model has {X.shape[0]} latent states, got row {start_row}")
    row = start_row % X.shape[0]
    first = row in set(int(s) for s in model.sequence_starts_)
    previous = X[row] if first else X[row - 1]  # a sequence's first state has no predecessor: at rest
    return model.reconstruct(model.simulate(X[row], n_steps, previous=previous)[1:])


def forecast_clip(
    model: GPDM,
    spec: FeatureSpec,
    n_steps: int,
    *,
    start_row: int = -1,
    initial_position: npt.ArrayLike | None = None,
    initial_heading: float | None = None,
) -> Clip:
    """:func:`forecast_observations` decoded to a clip of ``n_steps`` frames.

    ``initial_position`` (3,) and ``initial_heading`` (radians) are the root position and
    heading of the frame the forecast continues (see
    :func:`~mocap_gpdm.observations.root_trajectory`); without them a heading-velocity
    root starts at the origin.
    """
    Y = forecast_observations(model, n_steps, start_row)
    return clip_from_observations(
        Y, spec, sequence=0, initial_position=initial_position, initial_heading=initial_heading
    )


def freeze_forecast(Y: npt.ArrayLike, n_steps: int, rates: npt.ArrayLike | None = None) -> Array:
    """The last row of ``Y`` (T, D) repeated ``n_steps`` times; shape (n_steps, D).

    ``rates`` (D,) flags columns that are rates (a heading-frame root's velocities): those
    are 0, so the body stands still in the last pose instead of turning on at the last
    heading velocity.
    """
    Y = _check_rows(Y)
    out = np.repeat(Y[-1:], _check_steps(n_steps), axis=0)
    if rates is not None:
        out[:, _check_flags(rates, Y.shape[1])] = 0.0
    return out


def constant_velocity_forecast(Y: npt.ArrayLike, n_steps: int, rates: npt.ArrayLike | None = None) -> Array:
    """Continue the last step of every column: ``y_{T+k} = y_T + k (y_T - y_{T-1})``.

    Parameters
    ----------
    Y : array_like, shape (T, D)
        Training rows; the forecast continues the last one (one row: freezes it).
    n_steps : int
    rates : array_like of bool, shape (D,), optional
        Columns that already are rates (e.g. a heading-frame root's velocity features):
        those are held at their last value, which is constant velocity of the channel
        they integrate to.

    Returns
    -------
    ndarray, shape (n_steps, D)
    """
    Y = _check_rows(Y)
    n_steps = _check_steps(n_steps)
    step = Y[-1] - Y[-2] if Y.shape[0] > 1 else np.zeros(Y.shape[1])
    if rates is not None:
        step = np.where(_check_flags(rates, Y.shape[1]), 0.0, step)
    return Y[-1] + np.arange(1, n_steps + 1)[:, None] * step


def mean_forecast(Y: npt.ArrayLike, n_steps: int) -> Array:
    """The mean row of ``Y`` (T, D) repeated ``n_steps`` times; shape (n_steps, D)."""
    Y = _check_rows(Y)
    return np.repeat(Y.mean(axis=0, keepdims=True), _check_steps(n_steps), axis=0)


def nearest_neighbour_forecast(
    Y: npt.ArrayLike,
    n_steps: int,
    sequence_starts: npt.ArrayLike = (0,),
    *,
    features: npt.ArrayLike | None = None,
    context: int = 1,
) -> Array:
    """Replay what followed the training window closest to the last one.

    The last ``context`` rows (of the last sequence) are matched against every window of
    ``context`` consecutive rows inside one sequence, by the summed squared Euclidean
    distance of ``features`` (DESIGN.md §10: root-relative joint positions; default: the
    columns of ``Y`` scaled to unit spread). Candidates are windows whose last row is
    followed by ``n_steps`` rows of its own sequence; when none is, the replay is
    chained: it takes what follows the nearest window with a successor, then searches
    again from the window that ends at the last replayed row.

    Parameters
    ----------
    Y : array_like, shape (T, D)
        Training rows, sequences stacked; the forecast continues the last row.
    n_steps : int
    sequence_starts : array_like of int
        First row of every sequence.
    features : array_like, shape (T, F), optional
        What the match compares, one row per row of ``Y``.
    context : int
        Rows in a window (shortened to the last sequence's length if longer).

    Returns
    -------
    ndarray, shape (n_steps, D)
    """
    Y = _check_rows(Y)
    n_steps = _check_steps(n_steps)
    T = Y.shape[0]
    starts = np.unique(np.asarray(sequence_starts, dtype=np.intp))
    if starts.size == 0 or starts[0] != 0 or starts[-1] >= T:
        raise InputError(f"sequence_starts: expected increasing starts from 0 below {T}, got {list(starts)}")
    if isinstance(context, bool) or int(context) != context or context < 1:
        raise InputError(f"context: expected a positive number of rows, got {context!r}")
    if features is None:
        std = Y.std(axis=0)
        Z = Y / np.where(std > 0, std, 1.0)
    else:
        Z = np.asarray(features, dtype=np.float64)
        if Z.ndim < 2 or Z.shape[0] != T or not np.all(np.isfinite(Z)):
            raise InputError(f"features: expected finite rows, one per row of Y ({T}), got shape {Z.shape}")
        Z = Z.reshape(T, -1)
    ends = np.append(starts[1:], T)
    rows = np.arange(T)
    seq = np.searchsorted(starts, rows, side="right") - 1
    successors = ends[seq] - 1 - rows
    before = rows - starts[seq]  # rows of the same sequence before each row
    c = int(min(context, before[-1] + 1))
    candidates = (successors >= 1) & (before >= c - 1)
    if not candidates.any():
        raise InputError("nearest_neighbour_forecast: no training window other than the last has a successor")
    # squared distance of every window ending at row t to the window ending at row q:
    # sum over lags k < c of |Z[t-k] - Z[q-k]|², from one matrix of row-to-row distances
    out: list[Array] = []
    query = T - 1
    while len(out) < n_steps:
        need = n_steps - len(out)
        pool = candidates & (successors >= need)
        pool = pool if pool.any() else candidates
        index = np.flatnonzero(pool)
        lag = np.arange(c)
        d = np.sum((Z[index[:, None] - lag] - Z[query - lag]) ** 2, axis=(1, 2))
        t = int(index[np.argmin(d)])
        take = min(need, int(successors[t]))
        out.extend(Y[t + 1 : t + 1 + take])
        query = t + take
    return np.array(out)


#: Baselines by name: ``f(Y_train, n_steps, sequence_starts, **options) -> (n_steps, D)``;
#: ``options`` are ``rates`` (constant velocity), ``features`` and ``context`` (nearest
#: neighbour); each baseline ignores the others.
BASELINES = {
    "freeze": lambda Y, n, starts=(0,), rates=None, **_: freeze_forecast(Y, n, rates),
    "constant_velocity": lambda Y, n, starts=(0,), rates=None, **_: constant_velocity_forecast(Y, n, rates),
    "nearest_neighbour": lambda Y, n, starts=(0,), features=None, context=1, **_: nearest_neighbour_forecast(
        Y, n, starts, features=features, context=context
    ),
    "mean": lambda Y, n, starts=(0,), **_: mean_forecast(Y, n),
}


def root_relative_positions(clip: Clip) -> Array:
    """Joint world positions minus the root joint's, shape (frames, joints, 3), file length unit.

    The body's shape and orientation without its place in the room: a forecast whose
    root drifts is not charged for the drift in every joint.
    """
    P = joint_positions(clip)
    return P - P[:, :1]


def mpjpe_per_frame(predicted_clip: Clip, observed_clip: Clip) -> Array:
    """Mean per-joint position error of every frame, millimetres (DESIGN.md §10).

    For each frame, the Euclidean distance between predicted and true positions of
    every joint except the root, both relative to the root joint of their own frame,
    averaged over the joints. Not a per-coordinate RMSE (which counts the always-zero
    root and is about 0.6× this on CMU walks). Marker clips (C3D) have no root: there
    every marker counts, at its absolute position, and markers missing (NaN) in the
    observed clip are left out of a frame's mean.

    Parameters
    ----------
    predicted_clip, observed_clip : Clip
        The same frames of one skeleton (same joints; offsets may differ).

    Returns
    -------
    ndarray, shape (frames,)
        Millimetres, using the observed clip's length unit; NaN for a frame of a marker
        clip with no observed marker.
    """
    if predicted_clip.n_frames != observed_clip.n_frames:
        raise InputError(
            f"mpjpe: {predicted_clip.n_frames} predicted frames against {observed_clip.n_frames} observed ones"
        )
    if predicted_clip.skeleton.joint_names != observed_clip.skeleton.joint_names:
        raise InputError("mpjpe: the predicted and observed clips have different joints")
    mm = 1000.0 * observed_clip.skeleton.metres_per_unit
    if observed_clip.skeleton.is_marker_set:
        dist = np.linalg.norm(joint_positions(predicted_clip) - joint_positions(observed_clip), axis=2)
        seen = np.isfinite(dist)
        total = np.where(seen, dist, 0.0).sum(axis=1)
        count = seen.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count > 0, total / np.maximum(count, 1), np.nan) * mm
    if observed_clip.skeleton.n_joints < 2:
        raise InputError("mpjpe: needs a skeleton with joints besides the root")
    diff = root_relative_positions(predicted_clip)[:, 1:] - root_relative_positions(observed_clip)[:, 1:]
    return np.linalg.norm(diff, axis=2).mean(axis=1) * mm


def mpjpe(predicted_clip: Clip, observed_clip: Clip) -> float:
    """:func:`mpjpe_per_frame` averaged over the frames, millimetres."""
    return float(np.nanmean(mpjpe_per_frame(predicted_clip, observed_clip)))


def observation_rmse(
    predicted: npt.ArrayLike, observed: npt.ArrayLike, angle_columns: npt.ArrayLike | None = None
) -> float:
    """RMSE over all elements of observation rows, angle differences wrapped to [-π, π).

    Parameters
    ----------
    predicted, observed : array_like, shape (n, D)
        ``observed`` may hold NaN where an entry is missing; those are left out.
    angle_columns : array_like of bool, shape (D,), or of int, optional
        Columns that hold angles in radians (e.g. Euler-angle features): 350° against
        10° is an error of 20°, not 340°.
    """
    a, b = _check_rows(predicted), _check_rows(observed, allow_nan=True)
    if a.shape != b.shape:
        raise InputError(f"predicted {a.shape} and observed {b.shape} rows differ in shape")
    diff = a - b
    if angle_columns is not None:
        cols = np.asarray(angle_columns)
        cols = np.flatnonzero(cols) if cols.dtype == bool else cols.astype(np.intp)
        diff[:, cols] = np.mod(diff[:, cols] + np.pi, 2.0 * np.pi) - np.pi
    seen = ~np.isnan(diff)
    return float(np.sqrt(np.mean(diff[seen] ** 2))) if seen.any() else float("nan")


def forecast_errors(
    predicted: npt.ArrayLike,
    observed: npt.ArrayLike,
    predicted_clip: Clip | None = None,
    observed_clip: Clip | None = None,
    *,
    angle_columns: npt.ArrayLike | None = None,
) -> dict[str, Any]:
    """A forecast's errors in observation units and, given the clips, in millimetres.

    Parameters
    ----------
    predicted, observed : array_like, shape (n, D)
        Forecast and true observation rows.
    predicted_clip, observed_clip : Clip, optional
        The same frames decoded; with them the joint-position errors are reported too.
    angle_columns : array_like, optional
        Columns holding angles (radians), wrapped (:func:`observation_rmse`).

    Returns
    -------
    dict
        ``rmse`` and ``rmse_first10`` (observation units, angles wrapped), and with clips
        ``mpjpe_mm`` and ``mpjpe_mm_first10`` (:func:`mpjpe`).
    """
    predicted, observed = _check_rows(predicted), _check_rows(observed)
    if predicted.shape != observed.shape:
        raise InputError(f"predicted {predicted.shape} and observed {observed.shape} rows differ in shape")
    k = min(FIRST_FRAMES, predicted.shape[0])
    out: dict[str, Any] = {
        "rmse": observation_rmse(predicted, observed, angle_columns),
        "rmse_first10": observation_rmse(predicted[:k], observed[:k], angle_columns),
    }
    if predicted_clip is not None and observed_clip is not None:
        per_frame = mpjpe_per_frame(predicted_clip, observed_clip)
        out["mpjpe_mm"] = float(np.nanmean(per_frame))
        out["mpjpe_mm_first10"] = float(np.nanmean(per_frame[:k]))
    return out


def rmse(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """Root mean square of ``a - b`` over all elements."""
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def _check_steps(n_steps: int) -> int:
    if isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 1:
        raise InputError(f"n_steps: expected a positive number of frames, got {n_steps!r}")
    return int(n_steps)


def _check_flags(rates: npt.ArrayLike, width: int) -> np.ndarray:
    rates = np.asarray(rates, dtype=bool)
    if rates.shape != (width,):
        raise InputError(f"rates: expected {width} flags, one per column, got shape {rates.shape}")
    return rates


def _check_rows(Y: npt.ArrayLike, allow_nan: bool = False) -> Array:
    Y = np.asarray(Y, dtype=np.float64)
    bad = np.isinf(Y).any() if allow_nan else not np.all(np.isfinite(Y))
    if Y.ndim != 2 or Y.shape[0] < 1 or bad:
        what = "matrix (NaN where missing)" if allow_nan else "finite (frames, D) matrix"
        raise InputError(f"expected a {what} with at least one row, got shape {Y.shape}")
    return Y
