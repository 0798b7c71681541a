"""Model files of training: the model with its FeatureSpec and report, checkpoints of
unfinished fits (which ``--resume`` checks against the data), and what ``predict`` and
``view`` read back.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .. import viz
from ..atomic import atomic_write_text
from ..core.clip import Clip
from ..errors import InputError
from ..model.gpdm import GPDM
from ..model.persistence import ModelFileError, load_gpdm, save_gpdm
from ..observations import FeatureSpec, clip_from_observations
from .calibrate import SamplingScales
from .forecast import DEFAULT_CONTEXT_SECONDS, ClipForecast, context_fit, context_frames, forecast_latents
from .records import TrainingData, TrainingResult, clip_names

__all__ = [
    "MAX_FORECAST_FRAMES",
    "save_model_file",
    "save_training",
    "save_checkpoint",
    "load_checkpoint",
    "load_trained",
    "predict_clip",
    "forecast_after_training",
    "sampling_scales_of",
    "encoding_of",
    "result_from_model_file",
]

#: Largest forecast a model file may ask ``view`` to compute, in frames.
MAX_FORECAST_FRAMES = 100_000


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
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"model": out / "model.npz", "recording": out / "recording.rrd", "report": out / "report.json"}
    done = [] if written is None else written
    save_model_file(result.model, result.spec,
                    {"last_root": result.last_root, "report": result.report, "encoding": result.encoding},
                    paths["model"])  # fmt: skip
    done.append(paths["model"])
    viz.write_recording(paths["recording"], result.scene())
    done.append(paths["recording"])
    atomic_write_text(paths["report"], json.dumps(result.report, indent=2) + "\n")
    done.append(paths["report"])
    return paths


def save_checkpoint(model: GPDM, data: TrainingData, settings: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write a checkpoint of an unfinished fit: a model file that ``predict``, ``view`` and ``--resume`` read.

    Besides the model and its FeatureSpec it records the data's fingerprint and the
    options, so that :func:`load_checkpoint` can refuse to resume on other data.
    """
    n_ahead = data.held[0].n_frames if data.held[0] is not None else 0
    report = {"latent": model.latent.name, "iterations": model.report_.iterations, "checkpoint": True,
              "forecast_frames": n_ahead}  # fmt: skip
    extra = {
        "last_root": data.first_root, "report": report, "encoding": dict(data.options),
        "checkpoint": {"fingerprint": data.fingerprint, "settings": settings, "options": data.options,
                       "clips": clip_names(data.clips)},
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


def encoding_of(extra: dict[str, Any]) -> dict[str, Any]:
    """How a model file's training clips were encoded (``every`` and the observation options).

    Model files written before the encoding was stored get it from their report: ``every``
    and the root mode, with the options ``train`` has always used.
    """
    encoding = extra.get("encoding")
    if isinstance(encoding, dict) and "every" in encoding:
        return dict(encoding)
    report = extra.get("report", {}) if isinstance(extra.get("report"), dict) else {}
    every = report.get("every", 1)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ModelFileError(f"model file: report.every = {every!r} is not a positive number of frames")
    root = report.get("root", "heading_velocity")
    return {"every": every, "root": root, "center": False, "drop_constant": False}


def predict_clip(model: GPDM, spec: FeatureSpec, extra: dict[str, Any], n_frames: int) -> Clip:
    """The forecast of the ``n_frames`` frames after the first clip's last training frame, as a clip.

    As ``train`` forecasts a held-out tail: from the last 0.25 s of training frames, the
    most probable latent trajectory (:func:`~mocap_gpdm.training.forecast.forecast_latents`),
    the root continuing from the last training pose.
    """
    return _forecast_after_training(model, spec, extra, n_frames)[0]


def _forecast_after_training(model: GPDM, spec: FeatureSpec, extra: dict[str, Any], n_frames: int
                             ) -> tuple[Clip, np.ndarray]:  # fmt: skip
    """:func:`predict_clip` and the forecast's latent states (n_frames, point_dim)."""
    result = forecast_after_training(model, spec, extra, n_frames)
    return result.predicted, result.latent[result.context_frames :]


def forecast_after_training(model: GPDM, spec: FeatureSpec, extra: dict[str, Any], n_frames: int) -> ClipForecast:
    """:func:`predict_clip` as a :class:`ClipForecast` (no observed frames), e.g. for
    :func:`~mocap_gpdm.training.forecast.sample_forecast`; ``start`` is the number of
    training frames of the first clip, ``every`` 1 (the model's own rate)."""
    if isinstance(n_frames, bool) or int(n_frames) != n_frames or n_frames < 1:
        raise InputError(f"frames: expected a positive number of frames, got {n_frames}")
    last = extra.get("last_root", {})
    end = int(last.get("rows", model.latent_points.shape[0]))
    c = context_frames(DEFAULT_CONTEXT_SECONDS, 1, spec.frame_time)
    context = (model._Yn[max(0, end - c) : end] * model.y_std_) + model.y_mean_
    X_ctx, X = forecast_latents(model, spec, context, int(n_frames))
    heading = spec.root == "heading_velocity"
    root = {"initial_position": last.get("position"), "initial_heading": last.get("heading")} if heading else {}
    predicted = clip_from_observations(model.reconstruct(X), spec, sequence=0, **root)
    return ClipForecast(predicted, None, end, 1, X_ctx.shape[0], np.concatenate([X_ctx, X]), spec=spec, root=root,
                        **context_fit(model, context, X_ctx))  # fmt: skip


def sampling_scales_of(extra: dict[str, Any]) -> SamplingScales | None:
    """The sampling scales ``train`` fitted on held-out tails (``report["sampling"]``), or None.

    Raises
    ------
    ModelFileError
        For a damaged record.
    """
    report = extra.get("report", {})
    record = report.get("sampling") if isinstance(report, dict) else None
    if record is None:
        return None
    if not isinstance(record, dict):
        raise ModelFileError(f"model file: the sampling scales are {type(record).__name__}, not a record")
    try:
        return SamplingScales.from_dict(record)
    except InputError as exc:
        raise ModelFileError(f"model file: {exc}") from None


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
    forecast, forecast_latent = _forecast_after_training(model, spec, extra, n_ahead) if n_ahead else (None, None)
    return TrainingResult(model, spec, report, [observed], [None], reconstructed, forecast, extra.get("last_root", {}),
                          encoding_of(extra), forecast_latent)  # fmt: skip
