"""Variance scales of sampled forecasts, fitted on validation forecasts (never on test clips).

:meth:`GPDM.sample_trajectories` has two scales: ``s²`` on the dynamics' predictive
variance (the projected Gaussian of every step) and ``c²`` on the observation GP's
predictive variance and noise. With the model's own (``s² = 1``, ``c² = 0``) the
samples of a fitted walk are far from calibrated: the dynamics noise is a fixed
hyperparameter (about the size of a step), so the samples diffuse off the learned
trajectory within a few steps, where the observation GP returns the mean pose, while the
observation noise, learned on the training frames, is far below how much another take
differs from them. :func:`fit_sampling_scales` chooses both on forecasts of frames the
model was not trained on (held-out tails, or clips left out of a validation model) by the
mean energy score of the sampled root-relative joint coordinates (a proper score:
Gneiting and Raftery 2007), over a grid of log-spaced values, with a fixed seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..calibration import energy_score, pose_coordinates
from ..errors import InputError
from ..model.gpdm import GPDM
from .forecast import ClipForecast, sample_forecast

__all__ = ["SamplingScales", "fit_sampling_scales", "VARIANCE_SCALES", "OBSERVATION_NOISES", "MODEL_SCALES"]

#: The grid of dynamics variance scales ``s²`` searched by :func:`fit_sampling_scales`.
VARIANCE_SCALES = (0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0)
#: The grid of observation variance scales ``c²``.
OBSERVATION_NOISES = (0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0)
#: The model's own scales: ``variance_scale = 1``, ``observation_noise = 0``.
MODEL_SCALES = {"variance_scale": 1.0, "observation_noise": 0.0}


@dataclass(frozen=True)
class SamplingScales:
    """Fitted scales of :meth:`GPDM.sample_trajectories` and what they were fitted on.

    Attributes
    ----------
    variance_scale, observation_noise : float
        ``s²`` and ``c²``.
    energy_score_mm : float
        Mean energy score (mm) of the validation forecasts with them.
    model_energy_score_mm : float
        The same with the model's own scales (:data:`MODEL_SCALES`).
    n_forecasts, n_frames : int
        Validation forecasts and forecast frames scored.
    fitted_on : str
        What the validation forecasts were.
    """

    variance_scale: float
    observation_noise: float
    energy_score_mm: float
    model_energy_score_mm: float
    n_forecasts: int
    n_frames: int
    fitted_on: str = ""

    def kwargs(self) -> dict[str, float]:
        """The keyword arguments of :meth:`GPDM.sample_trajectories` and :func:`forecast_from_clip`."""
        return {"variance_scale": self.variance_scale, "observation_noise": self.observation_noise}

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SamplingScales:
        fields = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        try:
            out = cls(**fields)
        except TypeError as exc:
            raise InputError(f"sampling scales: incomplete record {sorted(d)}: {exc}") from None
        for name in ("variance_scale", "observation_noise"):
            value = getattr(out, name)
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (number and np.isfinite(value) and value >= 0):
                raise InputError(f"sampling scales: {name} must be a non-negative number, got {value!r}")
        return out


def fit_sampling_scales(
    model: GPDM,
    forecasts: Sequence[ClipForecast],
    *,
    horizon: int | None = None,
    n_samples: int = 40,
    seed: int = 0,
    variance_scales: Sequence[float] = VARIANCE_SCALES,
    observation_noises: Sequence[float] = OBSERVATION_NOISES,
    fitted_on: str = "",
) -> SamplingScales:
    """The grid point of (``s²``, ``c²``) with the lowest mean energy score on ``forecasts``.

    Parameters
    ----------
    model : GPDM
        The model that made the forecasts.
    forecasts : sequence of ClipForecast
        Forecasts (:func:`forecast_from_clip`) of frames the model was not trained on,
        with their observed frames.
    horizon : int, optional
        Score forecast frames 1..horizon (default: every observed frame).
    n_samples, seed : int
        Samples per forecast and grid point; the seed of every draw.
    variance_scales, observation_noises : sequence of float
        The grid.
    fitted_on : str
        A note on what the forecasts are, kept in the result.

    Raises
    ------
    InputError
        When no forecast has observed frames.
    """
    scored = [(f, pose_coordinates(f.observed)) for f in forecasts if f.observed is not None]
    if horizon is not None:
        scored = [(f, y[: int(horizon)]) for f, y in scored]
    scored = [(f, y) for f, y in scored if y.shape[0] > 0]
    if not scored:
        raise InputError("forecasts: none has observed frames to fit the sampling scales on")
    grid = [(float(s2), float(c2)) for s2 in variance_scales for c2 in observation_noises]
    if (1.0, 0.0) not in grid:
        grid.append((1.0, 0.0))
    scores = {}
    for s2, c2 in grid:
        total = []
        for f, y in scored:
            drawn = sample_forecast(model, f, n_samples, np.random.default_rng(seed), variance_scale=s2,
                                    observation_noise=c2)  # fmt: skip
            S = np.stack([pose_coordinates(clip)[: y.shape[0]] for clip in drawn.samples])
            total.append(energy_score(S, y))
        scores[(s2, c2)] = float(np.mean(np.concatenate(total)))
    best = min(grid, key=lambda k: scores[k])
    return SamplingScales(best[0], best[1], scores[best], scores[(1.0, 0.0)], len(scored),
                          int(sum(y.shape[0] for _, y in scored)), fitted_on)  # fmt: skip
