"""Predictions of a trained GPDM as observations and clips, forecasting baselines, and errors.

Data flow (DESIGN.md §2): a fitted :class:`~mocap_gpdm.model.gpdm.GPDM` simulates its
mean dynamics from a latent state (:meth:`~mocap_gpdm.model.gpdm.GPDM.simulate`), the
observation GP maps the states to observation rows (:func:`forecast_observations`), and
the :class:`~mocap_gpdm.observations.FeatureSpec` decodes them to a clip whose root
continues from the last training pose (:func:`forecast_clip`).

The baselines forecast from the training rows alone, in the same observation units, so
that a forecast can be judged against what a model-free method achieves:

* :func:`freeze_forecast` repeats the last training frame;
* :func:`mean_forecast` repeats the mean training frame;
* :func:`nearest_neighbour_forecast` replays the frames that followed the training frame
  closest to the last one (DESIGN.md errata 3), a strong baseline for periodic motion.

:func:`forecast_errors` measures a forecast in observation units and in root-relative
joint-position millimetres, over all forecast frames and over the first ten.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from .io.skeleton import Clip
from .kinematics import joint_positions
from .model.gpdm import GPDM
from .observations import FeatureSpec, clip_from_observations

__all__ = [
    "BASELINES",
    "forecast_observations",
    "forecast_clip",
    "freeze_forecast",
    "mean_forecast",
    "nearest_neighbour_forecast",
    "root_relative_positions",
    "mpjpe_per_frame",
    "mpjpe",
    "forecast_errors",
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
        raise ValueError(f"start_row: the model has {X.shape[0]} latent states, got row {start_row}")
    return model.reconstruct(model.simulate(X[start_row], n_steps)[1:])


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


def freeze_forecast(Y: npt.ArrayLike, n_steps: int) -> Array:
    """The last row of ``Y`` (T, D) repeated ``n_steps`` times; shape (n_steps, D)."""
    Y = _check_rows(Y)
    return np.repeat(Y[-1:], _check_steps(n_steps), axis=0)


def mean_forecast(Y: npt.ArrayLike, n_steps: int) -> Array:
    """The mean row of ``Y`` (T, D) repeated ``n_steps`` times; shape (n_steps, D)."""
    Y = _check_rows(Y)
    return np.repeat(Y.mean(axis=0, keepdims=True), _check_steps(n_steps), axis=0)


def nearest_neighbour_forecast(Y: npt.ArrayLike, n_steps: int, sequence_starts: npt.ArrayLike = (0,)) -> Array:
    """Replay what followed the training frame closest to the last one.

    The distance is Euclidean over columns scaled to unit spread. Candidates are the
    frames (of any sequence, the last frame excepted) followed by ``n_steps`` frames of
    their own sequence; when none is, the replay is chained: it takes what follows the
    nearest frame with a successor, then searches again from the last replayed frame.

    Parameters
    ----------
    Y : array_like, shape (T, D)
        Training rows, sequences stacked; the forecast continues the last row.
    n_steps : int
    sequence_starts : array_like of int
        First row of every sequence.

    Returns
    -------
    ndarray, shape (n_steps, D)
    """
    Y = _check_rows(Y)
    n_steps = _check_steps(n_steps)
    T = Y.shape[0]
    starts = np.unique(np.asarray(sequence_starts, dtype=np.intp))
    if starts.size == 0 or starts[0] != 0 or starts[-1] >= T:
        raise ValueError(f"sequence_starts: expected increasing starts from 0 below {T}, got {list(starts)}")
    ends = np.append(starts[1:], T)
    rows = np.arange(T)
    successors = ends[np.searchsorted(starts, rows, side="right") - 1] - 1 - rows
    candidates = (successors >= 1) & (rows != T - 1)
    if not candidates.any():
        raise ValueError("nearest_neighbour_forecast: no training frame other than the last has a successor")
    std = Y.std(axis=0)
    Z = Y / np.where(std > 0, std, 1.0)
    out: list[Array] = []
    current = Z[-1]
    while len(out) < n_steps:
        need = n_steps - len(out)
        pool = candidates & (successors >= need)
        pool = pool if pool.any() else candidates
        index = np.flatnonzero(pool)
        t = int(index[np.argmin(np.sum((Z[index] - current) ** 2, axis=1))])
        take = min(need, int(successors[t]))
        out.extend(Y[t + 1 : t + 1 + take])
        current = Z[t + take]
    return np.array(out)


#: Baselines by name: ``f(Y_train, n_steps, sequence_starts) -> (n_steps, D)``.
BASELINES = {
    "freeze": lambda Y, n, starts=(0,): freeze_forecast(Y, n),
    "mean": lambda Y, n, starts=(0,): mean_forecast(Y, n),
    "nearest_neighbour": nearest_neighbour_forecast,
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
    root and is about 0.6× this on CMU walks).

    Parameters
    ----------
    predicted_clip, observed_clip : Clip
        The same frames of one skeleton (same joints; offsets may differ).

    Returns
    -------
    ndarray, shape (frames,)
        Millimetres, using the observed clip's length unit.
    """
    if predicted_clip.n_frames != observed_clip.n_frames:
        raise ValueError(
            f"mpjpe: {predicted_clip.n_frames} predicted frames against {observed_clip.n_frames} observed ones"
        )
    if predicted_clip.skeleton.joint_names != observed_clip.skeleton.joint_names:
        raise ValueError("mpjpe: the predicted and observed clips have different joints")
    if observed_clip.skeleton.n_joints < 2:
        raise ValueError("mpjpe: needs a skeleton with joints besides the root")
    mm = 1000.0 * observed_clip.skeleton.metres_per_unit
    diff = root_relative_positions(predicted_clip)[:, 1:] - root_relative_positions(observed_clip)[:, 1:]
    return np.linalg.norm(diff, axis=2).mean(axis=1) * mm


def mpjpe(predicted_clip: Clip, observed_clip: Clip) -> float:
    """:func:`mpjpe_per_frame` averaged over the frames, millimetres."""
    return float(np.mean(mpjpe_per_frame(predicted_clip, observed_clip)))


def forecast_errors(
    predicted: npt.ArrayLike,
    observed: npt.ArrayLike,
    predicted_clip: Clip | None = None,
    observed_clip: Clip | None = None,
) -> dict[str, Any]:
    """RMSE of a forecast in observation units and root-relative millimetres.

    Parameters
    ----------
    predicted, observed : array_like, shape (n, D)
        Forecast and true observation rows.
    predicted_clip, observed_clip : Clip, optional
        The same frames decoded; with them the joint-position errors are reported too.

    Returns
    -------
    dict
        ``rmse`` and ``rmse_first10`` (observation units), and with clips ``rmse_mm`` and
        ``rmse_mm_first10`` (root-relative joint positions, millimetres).
    """
    predicted, observed = _check_rows(predicted), _check_rows(observed)
    if predicted.shape != observed.shape:
        raise ValueError(f"predicted {predicted.shape} and observed {observed.shape} rows differ in shape")
    k = min(FIRST_FRAMES, predicted.shape[0])
    out: dict[str, Any] = {"rmse": rmse(predicted, observed), "rmse_first10": rmse(predicted[:k], observed[:k])}
    if predicted_clip is not None and observed_clip is not None:
        mm = 1000.0 * observed_clip.skeleton.metres_per_unit
        a, b = root_relative_positions(predicted_clip), root_relative_positions(observed_clip)
        out["rmse_mm"] = rmse(a, b) * mm
        out["rmse_mm_first10"] = rmse(a[:k], b[:k]) * mm
    return out


def rmse(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """Root mean square of ``a - b`` over all elements."""
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def _check_steps(n_steps: int) -> int:
    if isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 1:
        raise ValueError(f"n_steps: expected a positive number of frames, got {n_steps!r}")
    return int(n_steps)


def _check_rows(Y: npt.ArrayLike) -> Array:
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim != 2 or Y.shape[0] < 1 or not np.all(np.isfinite(Y)):
        raise ValueError(f"expected a finite (frames, D) matrix with at least one row, got shape {Y.shape}")
    return Y
