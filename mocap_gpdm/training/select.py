"""Choosing the dynamics on a validation tail of the training clips, by forecast error.

The GPDM's objective does not predict how well it forecasts (on CMU 07_01 the fit with
the best objective forecast 47.5 mm, the worst 11.4), so the dynamics settings that the
objective cannot learn (their gauges are fixed, DESIGN.md errata 3) are chosen the way a
forecaster is judged: every candidate is fitted to the first part of each training clip
and forecasts the rest (its *validation tail*) from the 0.25 s before it
(:func:`~mocap_gpdm.training.forecast_from_clip`); the candidate with the lowest mean
MPJPE over the tails, up to 0.5 s, wins, and the caller fits it to all training frames.
The held-out test frames (``--holdout``) are never seen.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..predictions import mpjpe_per_frame
from .fit import fit_gpdm, make_gpdm, prepare_training
from .forecast import DEFAULT_CONTEXT_SECONDS, forecast_from_clip
from .records import TrainingData, features_name

__all__ = ["DYNAMICS_CANDIDATES", "DynamicsChoice", "select_dynamics"]

#: What ``train --select-dynamics`` tries: first order, and second order with three
#: length scales of the last step (latent units per frame).
DYNAMICS_CANDIDATES: tuple[dict[str, Any], ...] = (
    {"order": 1},
    {"order": 2, "history_length_scale": 0.3},
    {"order": 2, "history_length_scale": 1.0},
    {"order": 2, "history_length_scale": 3.0},
)

#: Longest validation horizon scored (s).
VALIDATION_HORIZON = 0.5


@dataclass
class DynamicsChoice:
    """The outcome of :func:`select_dynamics`.

    Attributes
    ----------
    options : dict
        The winning candidate (keyword arguments of :func:`make_gpdm`).
    scores : list of dict
        Every candidate with its ``validation_mpjpe_mm`` (NaN when its fit failed).
    validation : float
        Fraction of each training clip used as its validation tail.
    """

    options: dict[str, Any]
    scores: list[dict[str, Any]] = field(default_factory=list)
    validation: float = 0.2

    def to_report(self) -> dict[str, Any]:
        """JSON-able summary for ``report.json``."""
        return {"chosen": dict(self.options), "validation": self.validation, "candidates": self.scores}


def select_dynamics(
    data: TrainingData,
    latent: str = "se3",
    kernel: str | None = None,
    *,
    candidates: tuple[dict[str, Any], ...] = DYNAMICS_CANDIDATES,
    validation: float = 0.2,
    iters: int = 2000,
    seed: int = 0,
    tol: float | None = None,
    balanced: bool = False,
    mean_last_step: bool = False,
    inducing: int | str = "auto",
) -> DynamicsChoice:
    """The candidate dynamics with the lowest forecast error on the training clips' validation tails.

    Parameters
    ----------
    data : TrainingData
        The prepared training data (:func:`prepare_training`); only its training frames are used.
    latent, kernel, balanced, mean_last_step, inducing :
        As in :func:`make_gpdm`, the same for every candidate.
    candidates : tuple of dict
        Options of :func:`make_gpdm` to compare (``order``, ``history_length_scale``).
    validation : float
        Fraction of each training clip's frames forecast for validation.
    iters, seed, tol :
        As in :func:`fit_gpdm`.

    Raises
    ------
    InputError
        For no candidates, a bad fraction, or training clips too short to leave a tail of
        at least the context and one frame.
    """
    if not candidates:
        raise InputError("candidates: expected at least one set of dynamics options")
    if not 0.0 < validation < 1.0:
        raise InputError(f"validation: expected a fraction in (0, 1), got {validation}")
    features = features_name(data.options)
    max_gap = float(data.options.get("max_gap", 0) or 0) * data.train[0].frame_time
    inner = prepare_training(data.train, every=1, holdout=validation, max_gap=max_gap, features=features,
                             inducing=inducing)  # fmt: skip
    scores = []
    for options in candidates:
        model = make_gpdm(latent, kernel, balanced=balanced, mean_last_step=mean_last_step, inducing=inducing,
                          **options)  # fmt: skip
        fit_gpdm(inner, model, iters=iters, seed=seed, tol=tol)
        scores.append({**options, "validation_mpjpe_mm": _validation_error(inner, model)})
    finite = [s for s in scores if np.isfinite(s["validation_mpjpe_mm"])]
    if not finite:
        raise InputError("select_dynamics: no candidate could forecast the validation tails")
    best = min(finite, key=lambda s: s["validation_mpjpe_mm"])
    return DynamicsChoice({k: v for k, v in best.items() if k != "validation_mpjpe_mm"}, scores, validation)


def _validation_error(inner: TrainingData, model) -> float:
    """Mean MPJPE (mm) over the validation tails, forecast frames 1..min(tail, 0.5 s)."""
    errors = []
    encoding = {**inner.options, "every": 1}
    for clip, train, held in zip(inner.clips, inner.train, inner.held, strict=True):
        if held is None:
            continue
        n = min(held.n_frames, max(1, int(round(VALIDATION_HORIZON / held.frame_time))))
        try:
            result = forecast_from_clip(model, inner.obs.spec, encoding, clip, train.n_frames, n,
                                        context_seconds=DEFAULT_CONTEXT_SECONDS)  # fmt: skip
        except InputError:
            continue  # a tail without room for the context
        errors.append(float(np.nanmean(mpjpe_per_frame(result.predicted, held.subsample(1, 0, n)))))
    return float(np.mean(errors)) if errors else float("nan")
