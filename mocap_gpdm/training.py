"""Training on clips and predicting from a trained model: what ``mocap-gpdm train`` and
``predict`` do, as functions (the command line only wires these together).

Pipeline, in three steps that the command line runs separately (so that it can guard
the fit against signals and check its outputs first):

1. :func:`prepare_training`: clips → every K-th frame → the first ``1 - holdout`` of
   each clip for training → observations (Euler angles made continuous; the root as
   heading-frame velocity as in Wang's GPDM, or absolute for marker clips; uncentred:
   the GPDM standardises);
2. :func:`fit_gpdm`: the GPDM fit, with checkpoints (:func:`save_checkpoint`) and resume;
3. :func:`evaluate_fit`: reconstruction, and for every clip with held-out frames a
   forecast from its last training frame with the mean dynamics, decoded to a clip whose
   root continues from the last training pose, with its errors next to the baselines of
   :mod:`~mocap_gpdm.predictions` at the horizons of DESIGN.md §10.

:func:`train_on_clips` runs all three; :func:`save_training` writes the model file,
recording and report.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_write_text
from .io.skeleton import Clip
from .model.gpdm import GPDM, observation_kernel
from .model.latent import make_latent
from .model.linalg import min_eigenvalue
from .model.persistence import ModelFileError, load_gpdm, save_gpdm
from .observations import (
    FeatureSpec,
    Observations,
    clip_from_observations,
    observations_from_clip,
    root_trajectory,
    stack_observations,
)
from .predictions import (
    BASELINES,
    forecast_clip,
    forecast_observations,
    mpjpe_per_frame,
    observation_rmse,
    root_relative_positions,
)

__all__ = [
    "HORIZONS",
    "TrainingData",
    "TrainingResult",
    "check_training_options",
    "prepare_training",
    "make_gpdm",
    "fit_gpdm",
    "evaluate_fit",
    "train_on_clips",
    "save_training",
    "save_checkpoint",
    "load_checkpoint",
    "save_model_file",
    "load_trained",
    "predict_clip",
    "result_from_model_file",
    "estimate_fit_seconds",
]

#: Forecast horizons (s) reported for every clip with held-out frames (DESIGN.md §10),
#: where they fit; the whole held-out tail is reported too.
HORIZONS = (0.1, 0.25, 0.5, 1.0)
#: Context (s) that the nearest-neighbour baseline matches (DESIGN.md §10).
CONTEXT_SECONDS = 0.25
#: Largest forecast a model file may ask ``view`` to compute, in frames.
MAX_FORECAST_FRAMES = 100_000

_HEADING = {"root": "heading_velocity", "center": False, "drop_constant": False}
_MARKERS = {"root": "absolute", "center": False, "drop_constant": False}
_ANGLE_KINDS = ("rotation", "root_tilt")
_RATE_KINDS = ("root_velocity", "heading_velocity")


@dataclass
class TrainingData:
    """Clips prepared for training (:func:`prepare_training`).

    Attributes
    ----------
    clips : list of Clip
        The clips after ``every``-th frame thinning.
    train, held : list
        Per clip, its training frames and its held-out tail (None without one).
    obs : Observations
        The training frames of all clips, stacked (one sequence per clip).
    options : dict
        ``every``, ``holdout``, ``max_gap`` and the observation options used.
    """

    clips: list[Clip]
    train: list[Clip]
    held: list[Clip | None]
    obs: Observations
    options: dict[str, Any]

    @property
    def fingerprint(self) -> str:
        """SHA-256 of the training observations and options: what a checkpoint must match."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.obs.Y).tobytes())
        h.update(np.asarray(self.obs.sequence_starts, dtype=np.int64).tobytes())
        h.update(json.dumps(self.options, sort_keys=True).encode())
        return h.hexdigest()


@dataclass
class TrainingResult:
    """A trained model with everything needed to report on it and to predict from it.

    ``reconstructed`` and ``forecast`` are those of the first clip (what the recording
    shows); the report has every clip's forecast errors.
    """

    model: GPDM
    spec: FeatureSpec
    report: dict[str, Any]
    train_clips: list[Clip]
    heldout_clips: list[Clip | None]
    reconstructed: Clip
    forecast: Clip | None
    last_root: dict[str, Any] = field(default_factory=dict)


def check_training_options(latent: str, kernel: str | None, every: int, holdout: float):
    """Validate the options of :func:`train_on_clips`; returns the latent space and observation kernel."""
    if isinstance(every, bool) or int(every) != every or every < 1:
        raise ValueError(f"every: expected a positive integer, got {every}")
    if not 0.0 <= holdout < 1.0:
        raise ValueError(f"holdout: expected a fraction in [0, 1), got {holdout}")
    lat = make_latent(latent)
    kern = None if kernel is None else observation_kernel(kernel, lat)
    return lat, kern


def prepare_training(clips: list[Clip], *, every: int = 1, holdout: float = 0.0, max_gap: float = 0.0) -> TrainingData:
    """Thin, split and encode clips of one skeleton for training.

    Parameters
    ----------
    clips : list of Clip
        Clips of one skeleton: skeletal clips (BVH, AMC) get a heading-frame root, marker
        clips (C3D) absolute marker positions.
    every : int
        Keep every ``every``-th frame.
    holdout : float
        Fraction in [0, 1) of each clip's frames kept out of training (its last frames).
    max_gap : float
        Marker clips: the longest run of missing samples (seconds) filled by linear
        interpolation in time; a longer gap is an error that says where it is.

    Raises
    ------
    ValueError
        For bad options, too few training frames, clips of different skeletons, or
        gaps longer than ``max_gap``.
    """
    if not clips:
        raise ValueError("clips: expected at least one clip")
    if isinstance(every, bool) or int(every) != every or every < 1:
        raise ValueError(f"every: expected a positive integer, got {every}")
    if not 0.0 <= holdout < 1.0:
        raise ValueError(f"holdout: expected a fraction in [0, 1), got {holdout}")
    if not (np.isfinite(max_gap) and max_gap >= 0):
        raise ValueError(f"max_gap: expected a duration in seconds >= 0, got {max_gap}")
    thinned = [c.subsample(int(every)) for c in clips]
    for c in thinned:
        if c.n_frames == 0:
            raise ValueError(f"{c.source or 'clip'}: the clip has no frames")
    markers = thinned[0].skeleton.is_marker_set
    options: dict[str, Any] = dict(_MARKERS if markers else _HEADING)
    if markers:
        options["max_gap"] = int(np.floor(max_gap / thinned[0].frame_time + 1e-9))
    train, held = [], []
    for c in thinned:
        n_train = int(round(c.n_frames * (1.0 - holdout)))
        if n_train < 4:
            raise ValueError(
                f"{c.source or 'clip'}: {c.n_frames} frames after --every {every} leave {n_train} "
                "for training; need at least 4"
            )
        train.append(c.subsample(1, 0, n_train))
        held.append(c.subsample(1, n_train) if n_train < c.n_frames else None)
    try:
        obs = stack_observations(train, **options)
        for c, h in zip(thinned, held, strict=True):
            if h is not None:  # gaps in the held-out frames surface now, not after training
                observations_from_clip(c, **options)
    except ValueError as exc:
        if markers and "gap" in str(exc):
            raise ValueError(f"{exc} (train fills gaps up to --max-gap {max_gap:g} s; give a longer one)") from None
        raise
    return TrainingData(thinned, train, held, obs, {"every": int(every), "holdout": float(holdout), **options})


def make_gpdm(latent: str = "se3", kernel: str | None = None) -> GPDM:
    """A GPDM with the named latent space and observation kernel (default: positive definite)."""
    lat, obs_kernel = check_training_options(latent, kernel, 1, 0.0)
    return GPDM(lat, observation_kernel=obs_kernel)


def fit_gpdm(
    data: TrainingData,
    model: GPDM,
    *,
    iters: int = 2000,
    seed: int = 0,
    callback=None,
    checkpoint=None,
    resume: GPDM | None = None,
    should_stop=None,
) -> float:
    """Fit ``model`` to the prepared data; returns the seconds it took.

    The start is the PCA initialisation perturbed by ``seed`` (1 % of its spread), or
    ``resume``'s state. ``callback``, ``checkpoint``, ``should_stop``: as in
    :meth:`~mocap_gpdm.model.gpdm.GPDM.fit`.
    """
    if isinstance(iters, bool) or int(iters) != iters or iters < 1:
        raise ValueError(f"iters: expected a positive number of iterations, got {iters}")
    start = time.perf_counter()
    init = model.initial_params(data.obs.Y)
    rng = np.random.default_rng(seed)
    init = init + 0.01 * np.std(init) * rng.standard_normal(init.shape)
    model.fit(
        data.obs.Y, data.obs.sequence_starts, max_iter=int(iters), init=init, callback=callback,
        checkpoint=checkpoint, resume=resume, should_stop=should_stop,
    )  # fmt: skip
    return time.perf_counter() - start


def estimate_fit_seconds(data: TrainingData, model: GPDM, iters: int) -> tuple[float, float]:
    """Expected seconds of a fit: ``(per_evaluation, whole_fit)``.

    One objective evaluation is timed on the data (:meth:`GPDM.evaluation_seconds`); a
    fit to convergence took 700-1500 evaluations on CMU walks of 100-1000 frames (more
    for longer clips), so the whole fit is estimated as 1200 evaluations, or the
    iteration cap (1.1 evaluations per iteration) if that is lower.
    """
    per_eval = model.evaluation_seconds(data.obs.Y, data.obs.sequence_starts, repeat=2)
    return per_eval, per_eval * min(1200.0, 1.1 * iters)


def evaluate_fit(data: TrainingData, model: GPDM, settings: dict[str, Any], seconds: float) -> TrainingResult:
    """Report on a fitted model: reconstruction, and every clip's forecast against the baselines.

    Parameters
    ----------
    data : TrainingData
    model : GPDM
        Fitted on ``data``.
    settings : dict
        ``latent``, ``kernel``, ``seed`` (and anything else) for the report.
    seconds : float
        Training time.
    """
    obs, spec = data.obs, data.obs.spec
    starts = list(obs.sequence_starts) + [obs.Y.shape[0]]
    angles = np.isin(np.asarray(spec.kinds), _ANGLE_KINDS)
    recon_Y = model.reconstruct()
    first = slice(0, data.train[0].n_frames)
    reconstructed = clip_from_observations(recon_Y[first], spec, sequence=0)
    report: dict[str, Any] = {
        "latent": settings.get("latent", model.latent.name),
        "kernel": settings.get("kernel") or {"se3": "se3", "so3": "chordal", "euclidean": "rbf"}[model.latent.name],
        "dynamics_kernel": model.dynamics_kernel.describe(),
        "solver": "exact",
        "inducing_points": None,
        "n_clips": len(data.clips),
        "clips": _clip_names(data.clips),
        "n_frames": int(obs.Y.shape[0]),
        "n_dims": int(obs.Y.shape[1]),
        "every": data.options["every"],
        "holdout": data.options["holdout"],
        "root": data.options["root"],
        "seed": settings.get("seed"),
        "iterations": model.report_.iterations,
        "converged": model.report_.converged,
        "message": model.report_.message,
        "seconds": seconds,
        "objective": model.report_.objective,
        "reconstruction_rmse": observation_rmse(recon_Y, obs.Y, angles),
    }
    recon_mm = []
    for i, clip in enumerate(data.train):
        rows = slice(starts[i], starts[i + 1])
        back = reconstructed if i == 0 else clip_from_observations(recon_Y[rows], spec, sequence=i)
        recon_mm.append(float(np.nanmean(mpjpe_per_frame(back, clip))))
    report["reconstruction_mpjpe_mm"] = float(np.mean(recon_mm))
    # the paper's kernels are indefinite (DESIGN.md errata 1): say how much, never hide it
    X = model.latent_points
    for name, kern, points in (
        ("observation", model.observation_kernel, X),
        ("dynamics", model.dynamics_kernel, X[:-1]),
    ):
        if not getattr(kern, "positive_definite", True):
            report[f"{name}_kernel_min_eig"] = min_eigenvalue(kern(points))
    report["observation_jitter"] = model.report_.parts.observation_jitter if model.report_.parts else 0.0

    last_root = _last_root(obs, 0, data.train[0].n_frames)
    forecast, rows_out, pooled = None, [], []
    features = [_match_features(data, j) for j in range(len(data.train))] if any(data.held) else []
    for i, held in enumerate(data.held):
        if held is None:
            continue
        clip_forecast, clip_rows, residual = _forecast_one(data, model, i, angles, features)
        rows_out += clip_rows
        pooled.append(residual)
        if i == 0:
            forecast = clip_forecast
    if rows_out:
        whole = [r for r in rows_out if r["whole"]]
        headline = {
            "forecast_mpjpe_mm": float(np.mean([r["mpjpe_mm"] for r in whole])),
            "forecast_best": {r["clip"]: r["best"] for r in whole},
            "forecast": rows_out,
            "forecast_rmse": float(np.sqrt(np.mean(np.concatenate(pooled) ** 2))),
            "forecast_frames": data.held[0].n_frames if data.held[0] is not None else 0,
        }
        report = {**headline, **report}  # the forecast leads (what a user reads first)
    return TrainingResult(model, spec, report, data.train, data.held, reconstructed, forecast, last_root)


def _clip_names(clips: list[Clip]) -> list[str]:
    """File names of the clips, numbered where two share one (``walk.bvh #2``)."""
    names = [Path(c.source).name if c.source else f"clip {i + 1}" for i, c in enumerate(clips)]
    return [f"{n} #{names[:i].count(n) + 1}" if names.count(n) > 1 else n for i, n in enumerate(names)]


def _last_root(obs: Observations, sequence: int, n_train: int) -> dict[str, Any]:
    positions, headings = root_trajectory(obs, sequence=sequence)
    return {"position": positions[-1].tolist(), "heading": float(headings[-1]), "rows": int(n_train)}


def _forecast_one(data: TrainingData, model: GPDM, i: int, angles: np.ndarray, features: list[np.ndarray]):
    """Clip ``i``'s forecast from its last training frame: the decoded forecast, report rows, residuals."""
    obs, spec = data.obs, data.obs.spec
    train, held, full = data.train[i], data.held[i], data.clips[i]
    starts = list(obs.sequence_starts) + [obs.Y.shape[0]]
    n_train, n_ahead = train.n_frames, held.n_frames
    heading = spec.root == "heading_velocity"
    root = _last_root(obs, i, n_train) if heading else {}
    opts = {k: data.options[k] for k in ("root", "center", "drop_constant", "max_gap") if k in data.options}
    truth_Y = observations_from_clip(full, **opts).Y[n_train:]

    def decode(Y: np.ndarray) -> Clip:
        if not heading:
            return clip_from_observations(Y, spec, sequence=i)
        return clip_from_observations(Y, spec, sequence=i, initial_position=root["position"],
                                      initial_heading=root["heading"])  # fmt: skip

    predicted = {"gpdm": forecast_observations(model, n_ahead, start_row=starts[i + 1] - 1)}
    # the baselines continue clip i from all training rows, clip i's last
    order = [j for j in range(len(data.train)) if j != i] + [i]
    Y_train = np.concatenate([obs.Y[starts[j] : starts[j + 1]] for j in order])
    seq_starts = np.cumsum([0] + [starts[j + 1] - starts[j] for j in order[:-1]])
    match = np.concatenate([features[j] for j in order])
    context = max(1, int(round(CONTEXT_SECONDS / train.frame_time)))
    rates = np.isin(np.asarray(spec.kinds), _RATE_KINDS)
    for name, baseline in BASELINES.items():
        predicted[name] = baseline(Y_train, n_ahead, seq_starts, rates=rates, features=match, context=context)
    per_frame = {name: mpjpe_per_frame(decode(Y), held) for name, Y in predicted.items()}
    forecast = decode(predicted["gpdm"])
    frames = sorted({int(round(h / held.frame_time)) for h in HORIZONS} | {n_ahead})
    rows = []
    for k in (k for k in frames if 1 <= k <= n_ahead):
        mm = {name: float(np.nanmean(e[:k])) for name, e in per_frame.items()}
        rows.append({
            "clip": _clip_names(data.clips)[i], "horizon_s": k * held.frame_time, "frames": k, "whole": k == n_ahead,
            "mpjpe_mm": mm["gpdm"], "baselines": {name: mm[name] for name in BASELINES},
            "best": min(mm, key=mm.get),
            "rmse": observation_rmse(predicted["gpdm"][:k], truth_Y[:k], angles),
        })  # fmt: skip
    residual = predicted["gpdm"] - truth_Y
    residual[:, angles] = np.mod(residual[:, angles] + np.pi, 2 * np.pi) - np.pi
    return forecast, rows, residual.ravel()


def _match_features(data: TrainingData, i: int) -> np.ndarray:
    """What the nearest-neighbour baseline matches for clip i's training frames (frames, J·3)."""
    clip = data.train[i]
    if clip.skeleton.is_marker_set:  # gaps filled as in training; markers never seen count as 0
        from .kinematics import joint_positions

        P = joint_positions(clip_from_observations(data.obs, sequence=i))
    else:
        P = root_relative_positions(clip)
    return np.nan_to_num(P.reshape(P.shape[0], -1))


def train_on_clips(
    clips: list[Clip],
    *,
    latent: str = "se3",
    kernel: str | None = None,
    every: int = 1,
    holdout: float = 0.0,
    iters: int = 2000,
    seed: int = 0,
    max_gap: float = 0.0,
    callback=None,
    checkpoint: str | os.PathLike[str] | None = None,
) -> TrainingResult:
    """Fit a GPDM to clips of one skeleton and forecast the held-out tail of every clip.

    Parameters
    ----------
    clips : list of Clip
        Clips of one skeleton.
    latent : {"se3", "so3", "euclidean"}
    kernel : str, optional
        Observation kernel by name (:func:`~mocap_gpdm.model.kernels.make_kernel`); must
        live on the latent space. Default: the latent space's positive definite kernel.
    every, holdout, max_gap :
        As in :func:`prepare_training`.
    iters : int
        L-BFGS-B iteration cap.
    seed : int
        Seed of the perturbation of the PCA initialisation.
    callback : callable, optional
        ``callback(iteration, objective)`` after every iteration.
    checkpoint : path, optional
        Checkpoint file (:func:`save_checkpoint`), written every ten iterations.
    """
    check_training_options(latent, kernel, every, holdout)
    data = prepare_training(clips, every=every, holdout=holdout, max_gap=max_gap)
    model = make_gpdm(latent, kernel)
    settings = {"latent": latent, "kernel": kernel, "seed": seed}
    writer = None if checkpoint is None else (lambda m: save_checkpoint(m, data, settings, checkpoint))
    seconds = fit_gpdm(data, model, iters=iters, seed=seed, callback=callback, checkpoint=writer)
    return evaluate_fit(data, model, settings, seconds)


def save_model_file(model: GPDM, spec: FeatureSpec, extra: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write a model with its FeatureSpec and metadata (what ``predict`` and ``view`` read)."""
    d = spec.to_dict()
    arrays = {f"spec/{k}": v for k, v in d.items() if isinstance(v, np.ndarray)}
    meta = {k: v for k, v in d.items() if not isinstance(v, np.ndarray)}
    return save_gpdm(model, path, extra={"spec": meta, **extra}, extra_arrays=arrays)


def save_training(result: TrainingResult, out: str | os.PathLike[str], written: list[Path] | None = None
                  ) -> dict[str, Path]:  # fmt: skip
    """Write ``model.npz``, ``recording.rrd`` and ``report.json`` into ``out`` (atomically, in this order).

    ``written``, if given, receives each path as soon as it is written, so that a caller
    whose later write fails knows what was saved.
    """
    from .viz import write_recording

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"model": out / "model.npz", "recording": out / "recording.rrd", "report": out / "report.json"}
    done = [] if written is None else written
    save_model_file(result.model, result.spec, {"last_root": result.last_root, "report": result.report},
                    paths["model"])  # fmt: skip
    done.append(paths["model"])
    write_recording(paths["recording"], result=result)
    done.append(paths["recording"])
    atomic_write_text(paths["report"], json.dumps(result.report, indent=2) + "\n")
    done.append(paths["report"])
    return paths


def save_checkpoint(model: GPDM, data: TrainingData, settings: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write a checkpoint of an unfinished fit: a model file that ``predict``, ``view`` and ``--resume`` read.

    Besides the model and its FeatureSpec it records the data's fingerprint and the
    options, so that :func:`load_checkpoint` can refuse to resume on other data.
    """
    n_train = data.train[0].n_frames
    last_root = _last_root(data.obs, 0, n_train)
    n_ahead = data.held[0].n_frames if data.held[0] is not None else 0
    report = {"latent": model.latent.name, "iterations": model.report_.iterations, "checkpoint": True,
              "forecast_frames": n_ahead}  # fmt: skip
    extra = {
        "last_root": last_root, "report": report,
        "checkpoint": {"fingerprint": data.fingerprint, "settings": settings, "options": data.options,
                       "clips": _clip_names(data.clips)},
    }  # fmt: skip
    return save_model_file(model, data.obs.spec, extra, path)


def load_checkpoint(path: str | os.PathLike[str], data: TrainingData, settings: dict[str, Any]) -> GPDM:
    """The model of a checkpoint written for the same data and settings, to resume from.

    Raises
    ------
    ModelFileError
        For a file that is not a checkpoint, or one of another fit (other clips,
        options, latent space or kernel): the message says which.
    """
    model, extra, _ = load_gpdm(path)
    info = extra.get("checkpoint")
    if not isinstance(info, dict):
        raise ModelFileError(f"{path}: not a checkpoint of mocap-gpdm train (a finished model?)")
    saved = info.get("settings", {})
    for key in ("latent", "kernel"):
        if saved.get(key) != settings.get(key):
            raise ModelFileError(
                f"{path}: the checkpoint was trained with --{key} {saved.get(key)}, not {settings.get(key)}; "
                "resume with the same options"
            )
    if info.get("fingerprint") != data.fingerprint:
        raise ModelFileError(
            f"{path}: the checkpoint was trained on other data or options (clips {', '.join(info.get('clips', []))}, "
            f"options {info.get('options')}); resume with the same clips, --every and --holdout"
        )
    return model


def load_trained(path: str | os.PathLike[str]) -> tuple[GPDM, FeatureSpec, dict[str, Any]]:
    """A model file written by :func:`save_training`: the GPDM, its FeatureSpec and metadata."""
    model, extra, arrays = load_gpdm(path)
    if "spec" not in extra:
        raise ModelFileError(f"{path}: a GPDM model file without a FeatureSpec (not written by mocap-gpdm train)")
    spec_dict = dict(extra["spec"])
    spec_dict.update({k.split("/", 1)[1]: v for k, v in arrays.items() if k.startswith("spec/")})
    try:
        spec = FeatureSpec.from_dict(spec_dict)
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{path}: damaged FeatureSpec ({exc})") from None
    if spec.n_features != model.y_mean_.shape[0]:
        raise ModelFileError(
            f"{path}: the FeatureSpec has {spec.n_features} columns, the model {model.y_mean_.shape[0]}"
        )
    return model, spec, extra


def predict_clip(model: GPDM, spec: FeatureSpec, extra: dict[str, Any], n_frames: int) -> Clip:
    """Mean prediction of the ``n_frames`` frames after the last training frame, as a clip."""
    if isinstance(n_frames, bool) or int(n_frames) != n_frames or n_frames < 1:
        raise ValueError(f"frames: expected a positive number of frames, got {n_frames}")
    last = extra.get("last_root", {})
    row = int(last.get("rows", model.latent_points.shape[0])) - 1
    heading = spec.root == "heading_velocity"
    return forecast_clip(
        model, spec, int(n_frames), start_row=row, initial_position=last.get("position") if heading else None,
        initial_heading=last.get("heading") if heading else None,
    )  # fmt: skip


def result_from_model_file(path: str | os.PathLike[str]) -> TrainingResult:
    """A :class:`TrainingResult` rebuilt from a model file, for recordings (``mocap-gpdm view``).

    The observed clip is the first training sequence decoded from the stored
    observations (root from the origin), the reconstruction and the forecast (as many
    frames as the training held out, if any) come from the model; the held-out frames
    themselves are not stored, so forecast errors are not available.

    Raises
    ------
    ModelFileError
        For a damaged model file, including a report that asks for an absurd forecast.
    """
    model, spec, extra = load_trained(path)
    starts = list(model.sequence_starts_) + [model.params_.shape[0]]
    rows = slice(0, starts[1])
    Y = model._Yn * model.y_std_ + model.y_mean_
    observed = clip_from_observations(Y[rows], spec, sequence=0)
    reconstructed = clip_from_observations(model.reconstruct()[rows], spec, sequence=0)
    report = extra.get("report", {})
    report = dict(report) if isinstance(report, dict) else {}
    n_ahead = report.get("forecast_frames", 0) or 0
    limit = min(MAX_FORECAST_FRAMES, 100 * model.params_.shape[0])
    if isinstance(n_ahead, bool) or not isinstance(n_ahead, int) or not 0 <= n_ahead <= limit:
        raise ModelFileError(
            f"{path}: report.forecast_frames = {n_ahead!r} is not a number of frames between 0 and {limit} "
            f"for a model of {model.params_.shape[0]} frames (damaged model file)"
        )
    forecast = predict_clip(model, spec, extra, n_ahead) if n_ahead else None
    return TrainingResult(model, spec, report, [observed], [None], reconstructed, forecast, extra.get("last_root", {}))
