"""Variance scales of sampled forecasts, fitted on validation forecasts (never on test clips).

:meth:`GPDM.sample_trajectories` has two scales: ``s²`` on the dynamics' predictive
variance (the projected Gaussian of every step) and ``c²`` on the observation GP's
predictive variance and noise. With the model's own (``s² = 1``, ``c² = 0``) the
samples of a fitted walk are far from calibrated: the dynamics noise is a fixed
hyperparameter (about the size of a step), so the samples diffuse off the learned
trajectory within a few steps, where the observation GP returns the mean pose, while the
observation noise, learned on the training frames, is far below how much another take
differs from them. How much that is, a forecast sees in its own context: the context's
:attr:`~mocap_gpdm.training.forecast.ClipForecast.context_misfit` (the observation GP's
squared standardised residual of the context rows at their inferred states) is about
2× larger for a new take of a walk than for another stretch of the training take. So the
pose noise may be given relative to it, ``c² = κ · misfit`` (``per_context``), which carries
what validation on the training clips cannot see, how far the test clip lies from them.
:func:`fit_sampling_scales` chooses ``s²`` and ``c²`` (or κ) on forecasts of frames the
model was not trained on (held-out tails, or clips left out of a validation model), over a
grid of log-spaced values of ``s²`` and, for each, the ``c²`` (or κ) that calibrates,
with a fixed seed, by the paradigm of Gneiting, Balabdaoui and Raftery (J. R. Stat. Soc. B
69, 2007): *maximise sharpness subject to calibration*. Among the values tried whose
central 90 % intervals cover the validation coordinates (root-relative joint coordinates,
pooled over frames) within ``tolerance`` of 90 %, the one with the lowest mean energy score
(a proper score: Gneiting and Raftery 2007) wins; when none is that close, the best
calibrated one. The 50 % intervals are reported, not fitted. The energy score
alone is no guide to the spread: in the 90 or so coordinates of a pose it is dominated by
the error of the samples' centre and prefers samples far too narrow (measured on 07_02:
the energy-score optimum covers 55-80 % with its 90 % intervals).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..calibration import energy_score, interval_hits, pose_coordinates
from ..errors import InputError
from ..model.gpdm import GPDM
from ..observations import clip_from_observations
from .forecast import ClipForecast, carry_residual, sample_forecast

__all__ = [
    "SamplingScales",
    "fit_sampling_scales",
    "VARIANCE_SCALES",
    "MODEL_SCALES",
    "CALIBRATION_LEVELS",
]

#: The grid of dynamics variance scales ``s²`` searched by :func:`fit_sampling_scales`.
VARIANCE_SCALES = (0.0001, 0.0003, 0.001, 0.003, 0.01, 0.03, 0.1, 1.0)
#: Nominal levels whose validation coverage :func:`fit_sampling_scales` matches.
CALIBRATION_LEVELS = (0.5, 0.9)
#: The model's own scales: ``variance_scale = 1``, ``observation_noise = 0``.
MODEL_SCALES = {"variance_scale": 1.0, "observation_noise": 0.0}


@dataclass(frozen=True)
class SamplingScales:
    """Fitted scales of :meth:`GPDM.sample_trajectories` and what they were fitted on.

    Attributes
    ----------
    variance_scale, observation_noise : float
        ``s²`` and ``c²`` (with ``per_context``: κ, and ``c² = κ · misfit`` per forecast).
    energy_score_mm : float
        Mean energy score (mm) of the validation forecasts with them.
    model_energy_score_mm : float
        The same with the model's own scales (:data:`MODEL_SCALES`).
    n_forecasts, n_frames : int
        Validation forecasts and forecast frames scored.
    coverage : list of float
        Validation coverage of the central intervals of :data:`CALIBRATION_LEVELS` with them.
    per_context : bool
        Whether ``observation_noise`` is κ, relative to each forecast's context misfit.
    residual_decay : float
        ``ρ`` of :func:`~mocap_gpdm.training.forecast.sample_forecast`: how much of the
        context's residual the samples carry forward (fitted on the validation forecasts'
        mean prediction error, before the scales).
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
    coverage: tuple[float, ...] = ()
    per_context: bool = False
    residual_decay: float = 0.0

    def kwargs(self, forecast: ClipForecast | None = None) -> dict[str, float]:
        """The keyword arguments of :func:`sample_forecast` (:meth:`GPDM.sample_trajectories`) for ``forecast``.

        With ``per_context``, ``observation_noise = κ · forecast.context_misfit`` (a
        forecast is then needed).
        """
        c2 = self.observation_noise
        if self.per_context:
            if forecast is None:
                raise InputError("sampling scales: the pose noise is relative to a forecast's context: give it")
            c2 *= float(forecast.context_misfit)
        return {"variance_scale": self.variance_scale, "observation_noise": c2, "residual_decay": self.residual_decay}

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "coverage": list(self.coverage)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SamplingScales:
        fields = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        fields["coverage"] = tuple(float(c) for c in fields.get("coverage", ()))
        try:
            out = cls(**fields)
        except TypeError as exc:
            raise InputError(f"sampling scales: incomplete record {sorted(d)}: {exc}") from None
        if not isinstance(out.per_context, bool):
            raise InputError(f"sampling scales: per_context must be true or false, got {out.per_context!r}")
        if not (isinstance(out.residual_decay, (int, float)) and 0.0 <= out.residual_decay <= 1.0):
            raise InputError(f"sampling scales: residual_decay must be from 0 to 1, got {out.residual_decay!r}")
        for name in ("variance_scale", "observation_noise"):
            value = getattr(out, name)
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (number and np.isfinite(value) and value >= 0):
                raise InputError(f"sampling scales: {name} must be a non-negative number, got {value!r}")
        return out


def fit_sampling_scales(
    model: GPDM | Sequence[GPDM],
    forecasts: Sequence[ClipForecast],
    *,
    horizon: int | None = None,
    n_samples: int = 30,
    seed: int = 0,
    variance_scales: Sequence[float] = VARIANCE_SCALES,
    observation_noises: Sequence[float] | None = None,
    per_context: bool = True,
    residual_decays: Sequence[float] = (0.0,),
    tolerance: float = 0.01,
    fitted_on: str = "",
) -> SamplingScales:
    """The sharpest calibrated grid point of (``s²``, ``c²``) on ``forecasts`` (module docstring).

    Parameters
    ----------
    model : GPDM or sequence of GPDM
        The model that made the forecasts, or one per forecast (e.g. the validation
        models of a leave-one-clip-out).
    forecasts : sequence of ClipForecast
        Forecasts (:func:`forecast_from_clip`) of frames the model was not trained on,
        with their observed frames.
    horizon : int, optional
        Score forecast frames 1..horizon (default: every observed frame).
    n_samples, seed : int
        Samples per forecast and grid point; the seed of every draw.
    variance_scales : sequence of float
        The values of ``s²`` tried.
    observation_noises : sequence of float, optional
        The values of ``c²`` (or κ) tried with each; by default, for each ``s²`` the value
        whose widest interval (90 %) covers its nominal share of the validation
        coordinates, found by bisection in log space (every value tried is a candidate).
    per_context : bool
        Pose noise relative to each forecast's context misfit (module docstring).
    residual_decays : sequence of float in [0, 1]
        Values of ``ρ`` tried (:func:`~mocap_gpdm.training.forecast.sample_forecast`); the
        one whose mean prediction with the carried residual has the lowest validation
        MPJPE is kept, then the scales are fitted with it.
    tolerance : float
        Largest distance of a calibrated grid point's validation coverage of its widest
        interval (:data:`CALIBRATION_LEVELS`: 90 %) from the nominal level.
    fitted_on : str
        A note on what the forecasts are, kept in the result.

    Raises
    ------
    InputError
        When no forecast has observed frames.
    """
    models = [model] * len(forecasts) if isinstance(model, GPDM) else list(model)
    if len(models) != len(forecasts):
        raise InputError(f"model: expected one model or one per forecast ({len(forecasts)}), got {len(models)}")
    scored = [(m, f, pose_coordinates(f.observed)) for m, f in zip(models, forecasts, strict=True)
              if f.observed is not None]  # fmt: skip
    if horizon is not None:
        scored = [(m, f, y[: int(horizon)]) for m, f, y in scored]
    scored = [(m, f, y) for m, f, y in scored if y.shape[0] > 0]
    if not scored:
        raise InputError("forecasts: none has observed frames to fit the sampling scales on")
    rho = min(map(float, residual_decays), key=lambda r: _carried_error(scored, r))
    cache: dict[tuple[float, float], tuple[float, np.ndarray]] = {}

    def score(s2: float, c2: float) -> tuple[float, np.ndarray]:
        """Mean energy score and coverage of the validation forecasts with (s², c² or κ)."""
        if (s2, c2) not in cache:
            total, hits = [], []
            for m, f, y in scored:
                noise = c2 * f.context_misfit if per_context else c2
                drawn = sample_forecast(m, f, n_samples, np.random.default_rng(seed), variance_scale=s2,
                                        observation_noise=noise, residual_decay=rho)  # fmt: skip
                S = np.stack([pose_coordinates(clip)[: y.shape[0]] for clip in drawn.samples])
                total.append(energy_score(S, y))
                hits.append(interval_hits(S, y, CALIBRATION_LEVELS)[:, np.isfinite(y)])
            cache[(s2, c2)] = float(np.mean(np.concatenate(total))), np.concatenate(hits, axis=1).mean(axis=1)
        return cache[(s2, c2)]

    for s2 in map(float, variance_scales):
        if observation_noises is not None:
            for c2 in map(float, observation_noises):
                score(s2, c2)
        else:
            _match_widest_level(lambda c2, s2=s2: score(s2, c2)[1][-1], CALIBRATION_LEVELS[-1],
                                start=1.0 if per_context else 100.0)  # fmt: skip
    own_score = score(MODEL_SCALES["variance_scale"], MODEL_SCALES["observation_noise"])  # c² = κ · misfit = 0
    grid = list(cache)
    scores = {k: v[0] for k, v in cache.items()}
    coverage = {k: v[1] for k, v in cache.items()}
    miss = {k: abs(float(coverage[k][-1]) - CALIBRATION_LEVELS[-1]) for k in grid}
    calibrated = [k for k in grid if miss[k] <= tolerance]
    best = min(calibrated, key=lambda k: scores[k]) if calibrated else min(grid, key=lambda k: (miss[k], scores[k]))
    return SamplingScales(best[0], best[1], scores[best], own_score[0], len(scored),
                          int(sum(y.shape[0] for _, _, y in scored)), fitted_on,
                          tuple(float(c) for c in coverage[best]), bool(per_context), rho)  # fmt: skip


def _carried_error(scored, decay: float) -> float:
    """Mean per-joint error (mm) of the validation forecasts' mean predictions carrying the residual."""
    errors = []
    for _, f, y in scored:
        rows = carry_residual(f, f.rows[: y.shape[0]], decay)
        P = pose_coordinates(clip_from_observations(rows, f.spec, **f.root))
        errors.append(np.nanmean(np.linalg.norm((P - y).reshape(y.shape[0], -1, 3), axis=2)))
    return float(np.mean(errors))


def _match_widest_level(coverage_of, level: float, *, start: float, steps: int = 6, limit: float = 1e6) -> None:
    """Bisect ``x ≥ 0`` (log space) for ``coverage_of(x) ≈ level``; coverage grows with x.

    Evaluates ``coverage_of`` at 0, then at ``start`` times powers of 10 until the level is
    bracketed (within ``1e-6`` and ``limit``), then ``steps`` bisections; the caller keeps
    every value tried.
    """
    if coverage_of(0.0) >= level:
        return
    lo, hi = float(start), float(start)
    if coverage_of(hi) >= level:  # wide enough already: the level is reached further down
        while coverage_of(lo) >= level:
            lo, hi = lo / 10.0, lo
            if lo < 1e-6:
                return
    else:
        while coverage_of(hi) < level:
            lo, hi = hi, 10.0 * hi
            if hi > limit:
                return
    for _ in range(steps):
        mid = float(np.sqrt(lo * hi))
        if coverage_of(mid) < level:
            lo = mid
        else:
            hi = mid
