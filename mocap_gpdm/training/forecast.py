"""Forecasting a clip from a short context with a trained model (``mocap-gpdm predict --from``).

DESIGN.md §6: for a clip of the model's skeleton, a frame ``K`` (0-based, before the
model's ``every``-thinning) and ``c = round(context / (every·Δt))`` context frames
``K - c·every, …, K - every``, the context rows are encoded as the training clips were,
their latent states are inferred with the model fixed (:meth:`GPDM.infer`), the mean
dynamics run on from the last of them, and the predicted rows are decoded to a clip of
CLIP's skeleton whose first frame stands for frame ``K`` and whose root continues from
the last context frame. The baselines of :mod:`~mocap_gpdm.predictions` can forecast
from the same context and training frames (:func:`forecast_from_clip` with
``baselines=True``), which is how the benchmark (DESIGN.md §10) compares them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..core.clip import Clip, Skeleton
from ..errors import InputError
from ..kinematics import joint_positions
from ..model.gpdm import GPDM
from ..model.inference import nearest_windows
from ..model.missing import interpolate_missing
from ..observations import (
    ANGLE_KINDS,
    RATE_KINDS,
    FeatureSpec,
    clip_from_observations,
    observations_from_clip,
    root_trajectory,
)
from ..predictions import BASELINES, root_relative_positions

__all__ = [
    "ClipForecast",
    "DEFAULT_CONTEXT_SECONDS",
    "forecast_from_clip",
    "context_frames",
    "pose_features",
    "pose_metric",
    "training_pose_features",
    "forecast_latents",
    "sample_forecast",
]

#: Context of a forecast (s) when none is given (DESIGN.md §6, §10).
DEFAULT_CONTEXT_SECONDS = 0.25

#: How far (per-joint RMS, mm) a new clip's poses may lie from the model's for free (:func:`pose_metric`).
DEFAULT_POSE_NOISE_MM = 20.0

_ENCODING_KEYS = ("root", "center", "drop_constant", "quaternion_features", "euler_features",
                  "rotation_vector_features", "max_gap", "keep_missing")  # fmt: skip


@dataclass
class ClipForecast:
    """A forecast of a clip from a context (:func:`forecast_from_clip`).

    Attributes
    ----------
    predicted : Clip
        The mean prediction, ``n_frames`` frames at ``every·Δt``, CLIP's skeleton; frame
        0 stands for CLIP's frame ``start``. Root continuing from the last context frame.
    observed : Clip or None
        CLIP's frames ``start, start + every, …`` where they exist (up to ``n_frames``).
    start, every, context_frames : int
    latent : ndarray, shape (context_frames + n_frames, point_dim)
        The inferred context states, then the predicted ones.
    baselines : dict of str to Clip
        With ``baselines=True``: the baselines' forecasts from the same context.
    rows, observed_rows : ndarray, shape (n_frames, D) and (n_observed, D)
        The predicted observation rows and the clip's own (angle branches aligned to the
        training rows), for errors in observation units.
    samples : tuple of Clip
        With ``samples=S``: S sampled forecasts (:meth:`GPDM.sample_trajectories` from the
        last context state), each like ``predicted``.
    sample_latent : ndarray, shape (S, n_frames + 1, point_dim), or None
        Their latent states, the last context state first.
    spec, root : FeatureSpec, dict
        How the forecast rows decode (CLIP's FeatureSpec and the root's start), for
        :func:`sample_forecast`.
    context_misfit : float
        :meth:`GPDM.observation_misfit` of the context rows at their inferred states: 1
        for a context like the training frames, more the further the clip lies from them
        (what :class:`~mocap_gpdm.training.calibrate.SamplingScales` scales the pose noise by).
    context_residual : ndarray, shape (D,), or None
        The last context row minus the model's reconstruction of it (observation units):
        how this clip's pose differs from the model's, which sampled forecasts may carry
        forward (``residual_decay`` of :func:`sample_forecast`).
    context_reconstruction : Clip or None
        The model's reconstruction of the context frames at their inferred states
        (``context_frames`` frames at ``every·Δt``, CLIP's frames ``start - context_frames·every,
        …``), its root decoded from CLIP's root at the frame before the context: how well the
        model represents the clip it forecasts from (DESIGN.md §10 scores it like a forecast).
    """

    predicted: Clip
    observed: Clip | None
    start: int
    every: int
    context_frames: int
    latent: np.ndarray
    baselines: dict[str, Clip] = field(default_factory=dict)
    rows: np.ndarray | None = None
    observed_rows: np.ndarray | None = None
    samples: tuple[Clip, ...] = ()
    sample_latent: np.ndarray | None = None
    spec: FeatureSpec | None = None
    root: dict[str, Any] = field(default_factory=dict)
    context_misfit: float = 1.0
    context_residual: np.ndarray | None = None
    context_reconstruction: Clip | None = None


def context_frames(context_seconds: float, every: int, frame_time: float) -> int:
    """``c = round(SECONDS / (every·Δt))``, at least 1 (DESIGN.md §6)."""
    if not (np.isfinite(context_seconds) and context_seconds > 0):
        raise InputError(f"context: expected a positive number of seconds, got {context_seconds!r}")
    return max(1, int(round(context_seconds / (every * frame_time))))


def forecast_from_clip(
    model: GPDM,
    spec: FeatureSpec,
    encoding: dict[str, Any],
    clip: Clip,
    start: int,
    n_frames: int,
    *,
    context_seconds: float = DEFAULT_CONTEXT_SECONDS,
    baselines: bool = False,
    method: str = "map",
    samples: int = 0,
    rng: np.random.Generator | None = None,
    variance_scale: float = 1.0,
    observation_noise: float = 0.0,
) -> ClipForecast:
    """Forecast ``n_frames`` frames of ``clip`` from frame ``start`` on (see the module docstring).

    Parameters
    ----------
    model, spec : GPDM, FeatureSpec
        A trained model and the FeatureSpec of its observations (:func:`load_trained`).
    encoding : dict
        How the training clips were encoded: ``every`` and the observation options
        (``TrainingResult.encoding``, or the model file's ``encoding``).
    clip : Clip
        A clip of the model's skeleton (same joint names, hierarchy and channels; offsets
        may differ: the forecast uses the clip's).
    start : int
        ``K``: 0-based frame of ``clip`` (before thinning) that the first predicted frame
        stands for; ``c·every ≤ K ≤ clip.n_frames``.
    n_frames : int
        Frames to predict.
    context_seconds : float
        Context before ``K`` whose latent states are inferred.
    method : {"map", "mean"}
        ``"map"``: the context's states and the forecast's are found together, as the
        most probable latent trajectory given the context (:meth:`GPDM.infer` with
        ``n_future``), warm-started from the training states that follow the training
        windows nearest to the context in joint positions; ``"mean"``: the context's
        states are inferred, then the mean dynamics run from the last one
        (:meth:`GPDM.simulate`).
    baselines : bool
        Also forecast with every baseline of :data:`~mocap_gpdm.predictions.BASELINES`
        from the same context, on the training frames the model stores.
    samples : int
        Also draw this many sampled forecasts from the last context state
        (:meth:`GPDM.sample_trajectories`), with ``rng`` (default
        ``numpy.random.default_rng(0)``), ``variance_scale`` and ``observation_noise``.

    Raises
    ------
    InputError
        For a clip of another skeleton, a ``start`` without room for the context or past
        the clip, or a bad number of frames.
    """
    every = int(encoding.get("every", 1))
    _check_skeleton(spec.skeleton, clip.skeleton, clip.source)
    if isinstance(n_frames, bool) or int(n_frames) != n_frames or n_frames < 1:
        raise InputError(f"frames: expected a positive number of frames, got {n_frames!r}")
    n_frames = int(n_frames)
    if isinstance(samples, bool) or int(samples) != samples or samples < 0:
        raise InputError(f"samples: expected a number of sampled forecasts >= 0, got {samples!r}")
    samples = int(samples)
    c = context_frames(context_seconds, every, clip.frame_time)
    if method not in ("map", "mean"):
        raise InputError(f"method: expected 'map' or 'mean', got {method!r}")
    if isinstance(start, bool) or int(start) != start:
        raise InputError(f"start: expected a frame number, got {start!r}")
    start = int(start)
    label = clip.source or "the clip"
    if not c * every <= start <= clip.n_frames:
        raise InputError(
            f"start: frame {start} of {label} ({clip.n_frames} frames) leaves no room for the context of "
            f"{c} frames every {every} ({context_seconds:g} s) before it; give a start from {c * every} to "
            f"{clip.n_frames}"
        )
    first = start - c * every
    lead = 1 if first >= every else 0  # one frame before the context, so its first velocity is a real one
    piece = clip.subsample(every, first - lead * every, start + n_frames * every)
    options = {k: v for k, v in encoding.items() if k in _ENCODING_KEYS}
    obs = observations_from_clip(piece, **options)
    rows = _align_angles(obs.Y, obs.spec, model.y_mean_)
    context = rows[lead : lead + c]
    positions, headings = root_trajectory(obs)
    heading_mode = obs.spec.root == "heading_velocity"

    def root_at(i: int) -> dict[str, Any]:
        """Where decoding starts when the rows move from the root state of ``piece``'s frame ``i``."""
        return {"initial_position": positions[i], "initial_heading": float(headings[i])} if heading_mode else {}

    root = root_at(lead + c - 1)

    complete = _completed(context, model.y_mean_)  # what matches and the baselines see of a context with gaps
    features = (training_pose_features(model, spec), pose_features(complete, obs.spec))  # training, context
    X_ctx, X = forecast_latents(model, spec, context, n_frames, method=method, features=features)
    Y_pred = model.reconstruct(X)
    predicted = clip_from_observations(Y_pred, obs.spec, **root)
    # the context's first row moves from the lead frame's root state (its own without a lead frame)
    reconstruction = clip_from_observations(model.reconstruct(X_ctx), obs.spec, **root_at(max(lead - 1, 0)))
    n_true = piece.n_frames - lead - c
    observed = piece.subsample(1, lead + c) if n_true > 0 else None
    out = ClipForecast(predicted, observed, start, every, c, np.concatenate([X_ctx, X]), rows=Y_pred,
                       observed_rows=rows[lead + c :], spec=obs.spec, root=root,
                       context_reconstruction=reconstruction, **context_fit(model, context, X_ctx))  # fmt: skip
    if baselines:
        out.baselines = _baselines(model, spec, obs.spec, complete, n_frames, root, features)
    if samples:
        out = sample_forecast(model, out, samples, rng, variance_scale=variance_scale,
                              observation_noise=observation_noise)  # fmt: skip
    return out


def context_fit(model: GPDM, context: np.ndarray, X_context: np.ndarray) -> dict[str, Any]:
    """How the context rows (c, D) differ from the model at their inferred states (c, point_dim):
    :class:`ClipForecast`'s ``context_misfit`` and ``context_residual`` (of the last row)."""
    residual = context[-1] - model.reconstruct(X_context[-1:])[0]
    return {"context_misfit": model.observation_misfit(context, X_context),
            "context_residual": np.nan_to_num(residual)}  # fmt: skip  # a missing entry carries no residual


def sample_forecast(
    model: GPDM,
    forecast: ClipForecast,
    n_samples: int,
    rng: np.random.Generator | None = None,
    *,
    variance_scale: float = 1.0,
    observation_noise: float = 0.0,
    residual_decay: float = 0.0,
) -> ClipForecast:
    """``forecast`` with ``n_samples`` sampled forecasts from its last context state.

    The samples (:meth:`GPDM.sample_trajectories`, second-order dynamics starting from
    the last two context states) have the mean prediction's frames, skeleton and root
    start; the context is inferred once, so one forecast can be sampled with several
    variance scales (:func:`~mocap_gpdm.training.calibrate.fit_sampling_scales`).

    Parameters
    ----------
    model : GPDM
        The model that made ``forecast``.
    forecast : ClipForecast
        From :func:`forecast_from_clip` (or :func:`predict_clip`'s machinery).
    n_samples : int
    rng : numpy.random.Generator, optional
        Default ``numpy.random.default_rng(0)``.
    variance_scale, observation_noise : float
        As in :meth:`GPDM.sample_trajectories`.
    residual_decay : float in [0, 1]
        ``ρ``: forecast frame k (1, 2, …) of every sample gets ``ρ^k`` times the context's
        residual (:attr:`ClipForecast.context_residual`) added to its observation row, so a
        clip that differs from the model's poses keeps its difference for a while (the mean
        of an AR(1) of the residual); 0 (default) carries nothing. The pose noise stays
        independent per frame: letting it follow the same AR(1) from zero
        (``noise_correlation`` of :meth:`GPDM.sample_trajectories`) was measured on the
        calibration benchmark and scored worse (energy score 5-18 % higher on the Xia
        folds, the same coverage).

    Returns
    -------
    ClipForecast
        A copy with ``samples`` and ``sample_latent``.
    """
    if forecast.spec is None:
        raise InputError("forecast: has no FeatureSpec to decode samples with (make it with forecast_from_clip)")
    c, n = forecast.context_frames, forecast.predicted.n_frames
    X_ctx = forecast.latent[:c]
    previous = X_ctx[-2] if c > 1 else X_ctx[-1]
    residual_decay = _check_decay(residual_decay)
    drawn = model.sample_trajectories(X_ctx[-1], n, n_samples, np.random.default_rng(0) if rng is None else rng,
                                      previous=previous, observation_noise=observation_noise,
                                      variance_scale=variance_scale)  # fmt: skip
    rows = carry_residual(forecast, drawn.observations[:, 1:], residual_decay)
    clips = tuple(clip_from_observations(Y, forecast.spec, **forecast.root) for Y in rows)
    return replace(forecast, samples=clips, sample_latent=drawn.points)


def carry_residual(forecast: ClipForecast, rows: np.ndarray, decay: float) -> np.ndarray:
    """``rows`` (..., n, D) of forecast frames 1..n plus ``decay^k`` times the context's residual."""
    decay = _check_decay(decay)
    if decay == 0.0 or forecast.context_residual is None:
        return rows
    k = np.arange(1, rows.shape[-2] + 1, dtype=np.float64)
    return rows + (decay**k)[:, None] * forecast.context_residual


def _check_decay(decay: float) -> float:
    if isinstance(decay, (bool, str)) or not (np.isfinite(decay) and 0.0 <= decay <= 1.0):
        raise InputError(f"residual_decay: expected a number from 0 to 1, got {decay!r}")
    return float(decay)


def forecast_latents(
    model: GPDM,
    spec: FeatureSpec,
    context: np.ndarray,
    n_frames: int,
    *,
    method: str = "map",
    features: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Latent states of the context rows (c, D) and of the ``n_frames`` forecast after them.

    ``method`` as in :func:`forecast_from_clip`; ``features``: the training rows' and the
    context's :func:`pose_features`, if already computed (default: decoded with ``spec``).

    Returns
    -------
    X_context : ndarray, shape (c, point_dim)
    X_forecast : ndarray, shape (n_frames, point_dim)
    """
    c = context.shape[0]
    train_features, context_features = features or (training_pose_features(model, spec), pose_features(context, spec))
    follow = n_frames if method == "map" else 1
    starts = nearest_windows(train_features, model.sequence_starts_, context_features, 3, follow)
    metric = pose_metric(model, spec)
    if method == "map":
        points = model.infer(context, n_future=n_frames, metric=metric, start_rows=starts).points
        return points[:c], points[c:]
    X_ctx = model.infer(context, metric=metric, start_rows=starts).points
    return X_ctx, model.simulate(X_ctx[-1], n_frames, previous=X_ctx[-2] if c > 1 else X_ctx[-1])[1:]


def pose_features(Y: np.ndarray, spec: FeatureSpec, sequence: int = 0) -> np.ndarray:
    """Root-relative joint positions of observation rows with the heading taken out, (frames, J·3).

    What the nearest-neighbour baseline matches (DESIGN.md §10): rows are decoded with
    their root's horizontal velocity and heading velocity set to zero, so every frame
    is seen in its own heading frame and two clips walking in different directions
    still match. Marker clips (absolute positions) are used as they are.
    """
    Y = np.array(Y, dtype=np.float64)
    rates = np.isin(np.asarray(spec.kinds), RATE_KINDS)
    Y[:, rates] = 0.0
    root = {"initial_position": np.zeros(3), "initial_heading": 0.0} if spec.root == "heading_velocity" else {}
    decoded = clip_from_observations(Y, spec, sequence=sequence, **root)
    P = joint_positions(decoded) if spec.skeleton.is_marker_set else root_relative_positions(decoded)
    return np.nan_to_num(P.reshape(P.shape[0], -1))


def training_pose_features(model: GPDM, spec: FeatureSpec) -> np.ndarray:
    """:func:`pose_features` of the model's training rows, sequence by sequence, (N, J·3)."""
    Y_train = model._Yn * model.y_std_ + model.y_mean_
    bounds = [int(s) for s in model.sequence_starts_] + [Y_train.shape[0]]
    return np.concatenate(
        [pose_features(Y_train[a:b], spec, i) for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True))]
    )


def pose_metric(model: GPDM, spec: FeatureSpec, noise_mm: float = DEFAULT_POSE_NOISE_MM, step: float = 1e-4
                ) -> np.ndarray:  # fmt: skip
    """The metric of a new clip's context rows in inference: joint-position error, (D, D).

    ``M = σ_Y² Jᵀ J / (J_n σ²)``, with ``J`` the Jacobian of :func:`pose_features` (root-relative
    joint positions in the heading frame, in mm) at the mean training row with respect to
    the standardised columns (central differences, one decoded row per column), ``J_n``
    the number of joints and ``σ = noise_mm``. In the predictive density of
    :meth:`GPDM.infer`, whose variance is ``s² ≈ σ_Y²`` at the learned states, a context
    row then costs ``½ (per-joint RMS position error / σ)²`` per joint there: the model
    accepts a new clip's poses ``σ`` away from its own (another take, another style)
    instead of the training frames' noise, which is far smaller and would pull the
    context's states off the learned path. The rate columns (root and heading velocity),
    which move no joint relative to the root, keep their weights ``w²``, scaled by the
    same factor as the pose columns.
    """
    if not (np.isfinite(noise_mm) and noise_mm > 0):
        raise InputError(f"noise_mm: expected a positive distance in mm, got {noise_mm!r}")
    D = model.y_mean_.shape[0]
    delta = step * np.diag(model.y_std_)
    F = pose_features(np.concatenate([model.y_mean_ + delta, model.y_mean_ - delta]), spec)
    mm = 1000.0 * spec.skeleton.metres_per_unit
    J = (F[:D] - F[D:]) * (mm / (2.0 * step))  # (D, J·3), mm per standardised unit
    n_joints = max(1, F.shape[1] // 3)
    M = (model.observation_noise_ / (n_joints * noise_mm**2)) * (J @ J.T)
    rates = np.isin(np.asarray(spec.kinds), RATE_KINDS)
    w2 = model.scales_**2
    pose_weight = float(np.sum(w2[~rates]))
    scale = float(np.trace(M)) / pose_weight if pose_weight > 0 else 1.0
    M[np.flatnonzero(rates), np.flatnonzero(rates)] += scale * w2[rates]
    return M


def _baselines(model: GPDM, spec: FeatureSpec, clip_spec: FeatureSpec, context: np.ndarray, n: int,
               root: dict[str, Any], features: tuple[np.ndarray, np.ndarray]) -> dict[str, Clip]:  # fmt: skip
    """Every baseline's forecast of ``n`` rows after ``context``, from the model's training rows
    (``features``: the training rows' and the context's :func:`pose_features`)."""
    Y_train = model._Yn * model.y_std_ + model.y_mean_
    starts = [int(s) for s in model.sequence_starts_]
    # the context is the last sequence: the baselines continue it
    Y_all = np.concatenate([Y_train, context])
    F_all = np.concatenate(features)
    seq_starts = starts + [Y_train.shape[0]]
    rates = np.isin(np.asarray(spec.kinds), RATE_KINDS)
    out = {}
    for name, baseline in BASELINES.items():
        Y_pred = baseline(Y_all, n, seq_starts, rates=rates, features=F_all, context=context.shape[0])
        if name == "mean":  # the mean training pose, not the mean of training and context
            Y_pred = np.repeat(Y_train.mean(axis=0, keepdims=True), n, axis=0)
        out[name] = clip_from_observations(Y_pred, clip_spec, **root)
    return out


def _completed(rows: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """``rows`` (c, D) with missing (NaN) entries interpolated linearly in time; ``fallback`` (D,) in a column
    with none."""
    rows = np.where(np.isnan(rows).all(axis=0), fallback, rows)
    return interpolate_missing(rows, [0]) if np.isnan(rows).any() else rows


def _align_angles(Y: np.ndarray, spec: FeatureSpec, reference: np.ndarray) -> np.ndarray:
    """Shift angle columns by whole turns so that their mean is nearest the training mean.

    Encoded Euler angles are continuous within a clip but their branch (a multiple of
    2π) depends on the clip's first frame; another clip of the same motion may sit a
    turn away from the training rows, which the model would read as a different pose.
    """
    return np.asarray(Y, dtype=np.float64) - _angle_shift(Y, spec, reference)


def _angle_shift(Y: np.ndarray, spec: FeatureSpec, reference: np.ndarray) -> np.ndarray:
    """What :func:`_align_angles` subtracts from every column (D,): whole turns of the angle columns.

    The mean of a column is over its observed (not NaN) rows; a column without any is not shifted.
    """
    Y = np.asarray(Y, dtype=np.float64)
    angles = np.isin(np.asarray(spec.kinds), ANGLE_KINDS)
    seen = ~np.isnan(Y[:, angles])
    means = np.where(seen, Y[:, angles], 0.0).sum(axis=0) / np.maximum(seen.sum(axis=0), 1)
    shift = np.zeros(Y.shape[1])
    shift[angles] = np.where(seen.any(axis=0), 2.0 * np.pi * np.round((means - reference[angles]) / (2.0 * np.pi)), 0.0)
    return shift


def _check_skeleton(model_skeleton: Skeleton, clip_skeleton: Skeleton, source: str | None) -> None:
    """Refuse a clip whose skeleton the model's observation layout does not fit."""
    a, b = model_skeleton, clip_skeleton
    label = source or "the clip"
    why = ""
    if a.joint_names != b.joint_names:
        only_a = [n for n in a.joint_names if n not in b.joint_names][:5]
        only_b = [n for n in b.joint_names if n not in a.joint_names][:5]
        why = (f"joint names differ ({a.n_joints} joints in the model, {b.n_joints} in the clip; only in the "
               f"model: {only_a}, only in the clip: {only_b})")  # fmt: skip
    elif not np.array_equal(a.parents, b.parents):
        why = "the joint hierarchy differs"
    elif a.channels != b.channels or a.euler_sequences != b.euler_sequences:
        why = "the joints' channels differ"
    elif a.is_marker_set != b.is_marker_set or a.up_axis != b.up_axis:
        why = "one is a marker set or the up axis differs"
    if why:
        raise InputError(f"{label}: not the skeleton of the model: {why}")
