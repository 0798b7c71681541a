"""Report on a fitted GPDM: reconstruction, and every clip's forecast against the baselines.

For every clip with held-out frames the model forecasts them from the last
``CONTEXT_SECONDS`` of its training frames, exactly as ``predict --from`` forecasts any
clip (:func:`~mocap_gpdm.training.forecast_from_clip`: the context's latent states and
the forecast's found together); the forecast, decoded to a clip whose root continues
from the last training pose, is compared at the horizons of DESIGN.md §10 with the
baselines of :mod:`~mocap_gpdm.predictions` from the same context. The same forecasts fit
the variance scales of sampled forecasts (:func:`~mocap_gpdm.training.calibrate.fit_sampling_scales`,
``report["sampling"]``), which ``predict --samples`` uses.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.gpdm import GPDM
from ..model.linalg import min_eigenvalue
from ..observations import ANGLE_KINDS, clip_from_observations
from ..predictions import BASELINES, mpjpe_per_frame, observation_rmse
from .calibrate import fit_sampling_scales
from .forecast import DEFAULT_CONTEXT_SECONDS, forecast_from_clip
from .records import TrainingData, TrainingResult, clip_names, features_name

__all__ = ["HORIZONS", "CONTEXT_SECONDS", "evaluate_fit"]

#: Forecast horizons (s) reported for every clip with held-out frames (DESIGN.md §10),
#: where they fit; the whole held-out tail is reported too.
HORIZONS = (0.1, 0.25, 0.5, 1.0)

#: Context (s) of the forecasts and the baselines (DESIGN.md §10).
CONTEXT_SECONDS = DEFAULT_CONTEXT_SECONDS

#: The dynamics variance scales that training tries when it fits the sampling scales on
#: its held-out tails (a second or two; ``scripts/evaluate_calibration.py`` tries all of
#: :data:`~mocap_gpdm.training.calibrate.VARIANCE_SCALES`, where larger ones never won).
TRAIN_VARIANCE_SCALES = (0.001, 0.01)
#: The decays of the context's residual that training tries (on the tails' mean predictions).
TRAIN_RESIDUAL_DECAYS = (0.0, 0.5, 0.8, 0.9, 0.95, 0.98, 1.0)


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
    angles = np.isin(np.asarray(spec.kinds), ANGLE_KINDS)
    recon_Y = model.reconstruct()
    first = slice(0, data.train[0].n_frames)
    reconstructed = clip_from_observations(recon_Y[first], spec, sequence=0)
    report: dict[str, Any] = {
        "latent": settings.get("latent", model.latent.name),
        "kernel": settings.get("kernel") or model.latent.default_kernel_name,
        "dynamics_kernel": model.dynamics_kernel_.describe(),
        "solver": model.solver,
        "inducing_points": int(model.n_inducing_) if model.n_inducing_ else None,
        "n_clips": len(data.clips),
        "clips": clip_names(data.clips),
        "n_frames": int(obs.Y.shape[0]),
        "n_dims": int(obs.Y.shape[1]),
        "missing_entries": int(np.isnan(obs.Y).sum()),
        "every": data.options["every"],
        "holdout": data.options["holdout"],
        "root": data.options["root"],
        "features": features_name(data.options),
        "order": model.order,
        "balanced": model.balanced,
        "mean_last_step": model.mean_last_step,
        "seed": settings.get("seed"),
        "iterations": model.report_.iterations,
        "converged": model.report_.converged,
        "tolerance": model.tolerance_,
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
    for name, kern, points in (  # the matrices the solver factorises: over the training or the inducing inputs
        ("observation", model.observation_kernel_, model.observation_support_),
        ("dynamics", model.dynamics_kernel_, model.dynamics_support_),
    ):
        if not kern.positive_definite:  # sums and products with a paper kernel too
            report[f"{name}_kernel_min_eig"] = min_eigenvalue(kern(points))
    report["observation_jitter"] = model.report_.parts.observation_jitter if model.report_.parts else 0.0

    forecast, forecast_latent, rows_out, pooled, tails = None, None, [], [], []
    for i, held in enumerate(data.held):
        if held is None:
            continue
        result, clip_rows, residual = _forecast_one(data, model, i, angles)
        rows_out += clip_rows
        pooled.append(residual)
        tails.append(result)
        if i == 0:
            forecast, forecast_latent = result.predicted, result.latent[result.context_frames :]
    if rows_out:
        whole = [r for r in rows_out if r["whole"]]
        headline = {
            "forecast_mpjpe_mm": float(np.mean([r["mpjpe_mm"] for r in whole])),
            "forecast_best": {r["clip"]: r["best"] for r in whole},
            "forecast": rows_out,
            "forecast_rmse": float(np.sqrt(np.nanmean(np.concatenate(pooled) ** 2))),  # NaN: missing truth
            "forecast_frames": data.held[0].n_frames if data.held[0] is not None else 0,
        }
        report = {**headline, **report}  # the forecast leads (what a user reads first)
        scales = fit_sampling_scales(model, tails, n_samples=20, variance_scales=TRAIN_VARIANCE_SCALES,
                                     residual_decays=TRAIN_RESIDUAL_DECAYS,
                                     fitted_on=f"the held-out tails of {len(tails)} training clip(s)")  # fmt: skip
        report["sampling"] = scales.to_dict()
    return TrainingResult(model, spec, report, data.train, data.held, reconstructed, forecast, data.first_root,
                          dict(data.options), forecast_latent)  # fmt: skip


def _forecast_one(data: TrainingData, model: GPDM, i: int, angles: np.ndarray):
    """Clip ``i``'s forecast of its held-out frames from the last training frames (the context of
    :func:`~mocap_gpdm.training.forecast_from_clip`), against the baselines from the same context:
    the forecast (:class:`~mocap_gpdm.training.ClipForecast`), report rows, residuals in observation units."""
    train, held = data.train[i], data.held[i]
    n_train, n_ahead = train.n_frames, held.n_frames
    encoding = {**data.options, "every": 1}  # the clips in data are thinned already
    result = forecast_from_clip(model, data.obs.spec, encoding, data.clips[i], n_train, n_ahead,
                                context_seconds=CONTEXT_SECONDS, baselines=True)  # fmt: skip
    clips = {"gpdm": result.predicted, **result.baselines}
    per_frame = {name: mpjpe_per_frame(clip, held) for name, clip in clips.items()}
    truth_Y = data.held_Y[i]
    predicted_Y = result.rows
    frames = sorted({int(round(h / held.frame_time)) for h in HORIZONS} | {n_ahead})
    name = clip_names(data.clips)[i]
    rows = []
    for k in (k for k in frames if 1 <= k <= n_ahead):
        mm = {name: float(np.nanmean(e[:k])) for name, e in per_frame.items()}
        rows.append({
            "clip": name, "horizon_s": k * held.frame_time, "frames": k, "whole": k == n_ahead,
            "mpjpe_mm": mm["gpdm"], "baselines": {name: mm[name] for name in BASELINES},
            "best": min(mm, key=mm.get),
            "rmse": observation_rmse(predicted_Y[:k], truth_Y[:k], angles),
        })  # fmt: skip
    residual = predicted_Y - truth_Y
    residual[:, angles] = np.mod(residual[:, angles] + np.pi, 2 * np.pi) - np.pi
    return result, rows, residual.ravel()
