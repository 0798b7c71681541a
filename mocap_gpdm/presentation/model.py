"""A trained model for a recording: observed, reconstructed and forecast skeletons, errors, layout."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from ..core.clip import Clip
from ..errors import InputError
from ..model.gpdm import GPDM
from ..model.latent import LatentSpace, make_latent
from ..predictions import mpjpe_per_frame
from .latent import latent_frames, latent_scene, latent_states
from .scenes import (
    FORECAST,
    MODEL_CENTRE,
    OBSERVED,
    OBSERVED_CENTRE,
    RECONSTRUCTED,
    ErrorSeries,
    Eye,
    ModelLayout,
    ModelScene,
)
from .skeleton import body_centres, clip_scene, eye_for, metres, overview_eye
from .text import model_text


def observed_clip(train: Clip, held: Clip | None = None) -> Clip:
    """A training clip followed by its held-out frames (what the observed view shows)."""
    if held is None:
        return train
    return Clip(train.skeleton, np.concatenate([train.values, held.values]), train.frame_time, train.source)


def frame_errors(observed: Clip, reconstructed: Clip, forecast: Clip | None = None) -> tuple[ErrorSeries, ...]:
    """MPJPE (mm, root-relative, DESIGN.md §10) of every frame of the reconstruction and the forecast.

    The reconstruction is compared with the first frames of ``observed``, the forecast with
    the frames after them. A part whose observed frames are not there (a model file stores
    no held-out frames) is left out, and so is everything when the joints differ or the
    skeleton has a root only.
    """
    sk = observed.skeleton
    if sk.joint_names != reconstructed.skeleton.joint_names or sk.n_joints < 2:
        return ()
    out = []
    n_train = reconstructed.n_frames
    parts = (("reconstruction", reconstructed, 0, RECONSTRUCTED), ("forecast", forecast, n_train, FORECAST))
    for label, part, first, color in parts:
        if part is None or part.n_frames == 0 or first + part.n_frames > observed.n_frames:
            continue
        err = mpjpe_per_frame(part, observed.subsample(1, first, first + part.n_frames))
        out.append(ErrorSeries(label, first + np.arange(err.size, dtype=np.int64), err, color))
    return tuple(out)


def model_layout(latent: str | LatentSpace = "se3", **numbers: Any) -> ModelLayout:
    """A model layout for a latent space (a :class:`LatentSpace` or its registered name).

    Without ``numbers`` (:class:`ModelLayout`'s other fields) the skeleton cameras only
    follow :data:`OBSERVED_CENTRE` and :data:`MODEL_CENTRE` and the rest is the viewer's:
    the layout of ``viewers/model_<latent>.rbl``.
    """
    space = make_latent(latent) if isinstance(latent, str) else latent
    numbers.setdefault("observed_eye", Eye(OBSERVED_CENTRE))
    numbers.setdefault("model_eye", Eye(MODEL_CENTRE))
    return ModelLayout(latent_view=space.view_name, **numbers)


def model_scene(
    model: GPDM,
    observed: Clip,
    reconstructed: Clip,
    forecast: Clip | None = None,
    report: Mapping[str, Any] | None = None,
    *,
    text: str | None = None,
    samples: int = 24,
    seed: int = 0,
    forecast_latent: npt.ArrayLike | None = None,
) -> ModelScene:
    """The scene of a trained model (see :class:`ModelScene`).

    Parameters
    ----------
    model : GPDM
        The fitted model.
    observed : Clip
        The first training clip, followed by its held-out frames if any (:func:`observed_clip`).
    reconstructed : Clip
        The reconstruction of the first training clip's frames.
    forecast : Clip, optional
        The mean prediction of the frames after them.
    report : mapping, optional
        ``report.json`` of the fit, for the settings panel (:func:`model_text`).
    text : str, optional
        Markdown of the settings panel instead.
    samples, seed : int
        Projected-Gaussian samples per frame and their seed (:func:`latent_scene`).
    forecast_latent : array_like, shape (forecast frames, point_dim), optional
        The latent states of ``forecast`` (e.g. a MAP forecast's,
        :func:`~mocap_gpdm.training.forecast_from_clip`); default: the mean prediction from
        the last learned state (:func:`latent_states`).
    """
    n_train = reconstructed.n_frames
    n_ahead = forecast.n_frames if forecast is not None else 0
    obs = clip_scene(observed, "observed", color=OBSERVED)
    rec = clip_scene(reconstructed, "reconstructed", color=RECONSTRUCTED, centre=False)
    centres = [body_centres(rec.positions)]
    fc = None
    if forecast is not None and forecast.n_frames:
        fc = clip_scene(forecast, "forecast", color=FORECAST, first_frame=n_train, centre=False)
        centres.append(body_centres(fc.positions))
    if forecast_latent is not None and n_ahead:
        X_future = np.asarray(forecast_latent, dtype=np.float64)
        if X_future.shape != (n_ahead, model.latent_points.shape[1]):
            raise InputError(f"forecast_latent: expected {n_ahead} latent states, one per forecast frame, "
                             f"got shape {X_future.shape}")  # fmt: skip
        states = (np.concatenate([model.latent_points[:n_train], X_future]), n_train)
    else:
        states = latent_states(model, n_train, n_ahead)
    latent = latent_scene(model, samples=samples, seed=seed, states=states)
    in_view = np.concatenate([latent_frames(model)[0], latent_frames(model, states[0])[0]])
    errors = frame_errors(observed, reconstructed, forecast)
    top = max((float(np.max(e.mpjpe_mm)) for e in errors if e.mpjpe_mm.size), default=0.0)
    first = metres(reconstructed.subsample(1, 0, 1))
    layout = model_layout(
        model.latent, observed_eye=obs.eye,
        model_eye=eye_for(first, reconstructed.skeleton.up_axis, MODEL_CENTRE, target=body_centres(first)[0]),
        latent_eye=overview_eye(in_view), error_range=(0.0, 1.1 * top) if np.isfinite(top) and top > 0 else None,
    )  # fmt: skip
    return ModelScene(
        observed=obs, reconstructed=rec, forecast=fc, model_centres=np.concatenate(centres), latent=latent,
        objective=np.asarray(model.report_.history, dtype=np.float64), errors=errors,
        text=model_text(report or {}) if text is None else text, layout=layout,
    )  # fmt: skip
