"""Clips to a fitted GPDM: thin, split and encode (:func:`prepare_training`), fit
(:func:`fit_gpdm`, with checkpoints and resume); :mod:`.pipeline` runs it all.

Skeletal clips (BVH, AMC) get Euler angles made continuous and the root as heading-frame
velocity, as in Wang's GPDM; marker clips (C3D) absolute marker positions with short gaps
filled; observations stay uncentred (the GPDM standardises).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..core import Clip
from ..errors import InputError
from ..model.gpdm import GPDM, check_tolerance, default_tolerance, inducing_for, observation_kernel
from ..model.latent import make_latent
from ..model.persistence import MAX_MODEL_FRAMES, MAX_SPARSE_MODEL_FRAMES
from ..observations import observations_from_clip, stack_observations
from .records import TrainingData

__all__ = [
    "check_training_options",
    "prepare_training",
    "make_gpdm",
    "fit_gpdm",
    "estimate_fit_seconds",
    "FEATURES",
    "SEED_SPREAD",
    "perturbed_start",
    "DEFAULT_ORDER",
]

_HEADING = {"root": "heading_velocity", "center": False, "drop_constant": False}

_MARKERS = {"root": "absolute", "center": False, "drop_constant": False}

#: The seed's perturbation of the PCA start, as a fraction of its RMS column spread.
SEED_SPREAD = 0.1

#: Dynamics order of training (second order: Wang, Fleet and Hertzmann 2008; chosen on the
#: forecasting benchmark, README "The GPDM, and how well it forecasts").
DEFAULT_ORDER = 2


def check_training_options(latent: str, kernel: str | None, every: int, holdout: float):
    """Validate the options of :func:`train_on_clips`; returns the latent space and observation kernel."""
    if isinstance(every, bool) or int(every) != every or every < 1:
        raise InputError(f"every: expected a positive integer, got {every}")
    if not 0.0 <= holdout < 1.0:
        raise InputError(f"holdout: expected a fraction in [0, 1), got {holdout}")
    lat = make_latent(latent)
    kern = None if kernel is None else observation_kernel(kernel, lat)
    return lat, kern


#: Rotation features of skeletal clips by name: the encoder's options (``--features``).
FEATURES = {
    "euler": {"quaternion_features": False, "euler_features": True},
    "quaternion": {"quaternion_features": True, "euler_features": False},
    "rotation_vector": {"rotation_vector_features": True, "euler_features": False},
}


def prepare_training(clips: list[Clip], *, every: int = 1, holdout: float = 0.0, max_gap: float = 0.0,
                     features: str = "euler", inducing: int | str = "auto",
                     keep_missing: bool = False) -> TrainingData:  # fmt: skip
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
    features : {"euler", "quaternion", "rotation_vector"}
        Rotation features of skeletal clips (:data:`FEATURES`): Euler angles made
        continuous (radians), one sign-continuous unit quaternion per joint, or its
        rotation vector (radians); the last two do not wrap near gimbal lock.
    keep_missing : bool
        Keep missing (NaN) samples that ``max_gap`` does not fill missing: the
        observations hold NaN where an entry is missing (the encoder's ``keep_missing``),
        for a GPDM that trains with the entries left out.
    inducing : int or "auto"
        The solver the data is for (:class:`~mocap_gpdm.model.gpdm.GPDM`'s ``inducing``):
        the exact one (0, or "auto" below :data:`~mocap_gpdm.model.gpdm.SPARSE_ABOVE`
        frames) trains on at most :data:`~mocap_gpdm.model.persistence.MAX_MODEL_FRAMES`
        frames, the sparse one on up to
        :data:`~mocap_gpdm.model.persistence.MAX_SPARSE_MODEL_FRAMES`.

    Raises
    ------
    ValueError
        For bad options, too few training frames, clips of different skeletons, or
        gaps longer than ``max_gap``.
    """
    if not clips:
        raise InputError("clips: expected at least one clip")
    if isinstance(every, bool) or int(every) != every or every < 1:
        raise InputError(f"every: expected a positive integer, got {every}")
    if not 0.0 <= holdout < 1.0:
        raise InputError(f"holdout: expected a fraction in [0, 1), got {holdout}")
    if not (np.isfinite(max_gap) and max_gap >= 0):
        raise InputError(f"max_gap: expected a duration in seconds >= 0, got {max_gap}")
    if features not in FEATURES:
        raise InputError(f"features: expected one of {', '.join(FEATURES)}, got {features!r}")
    thinned = [c.subsample(int(every)) for c in clips]
    for c in thinned:
        if c.n_frames == 0:
            raise InputError(f"{c.source or 'clip'}: the clip has no frames")
    markers = thinned[0].skeleton.is_marker_set
    options: dict[str, Any] = dict(_MARKERS) if markers else {**_HEADING, **FEATURES[features]}
    if markers:
        options["max_gap"] = int(np.floor(max_gap / thinned[0].frame_time + 1e-9))
    if keep_missing:
        options["keep_missing"] = True
    train, held = [], []
    for c in thinned:
        n_train = int(round(c.n_frames * (1.0 - holdout)))
        if n_train < 4:
            raise InputError(
                f"{c.source or 'clip'}: {c.n_frames} frames after --every {every} leave {n_train} "
                "for training; need at least 4"
            )
        train.append(c.subsample(1, 0, n_train))
        held.append(c.subsample(1, n_train) if n_train < c.n_frames else None)
    n_rows = sum(c.n_frames for c in train)
    exact = inducing_for(inducing, n_rows) == 0
    limit = MAX_MODEL_FRAMES if exact else MAX_SPARSE_MODEL_FRAMES
    if n_rows > limit:
        why = "its kernel matrices are frames × frames; --inducing M trains more" if exact else "frames × M"
        raise InputError(
            f"{n_rows} training frames: the {'exact' if exact else 'sparse'} GPDM trains and loads at most {limit} "
            f"({why}); keep fewer with --every (e.g. --every {int(np.ceil(every * n_rows / limit))}) or train on "
            "fewer clips"
        )
    try:
        obs = stack_observations(train, **options)
        # the held-out rows are encoded with the whole clip, so gaps there surface now, not after training
        held_Y = [None if h is None else observations_from_clip(c, **options).Y[t.n_frames :]
                  for c, t, h in zip(thinned, train, held, strict=True)]  # fmt: skip
    except InputError as exc:
        if markers and "gap" in str(exc):
            raise InputError(f"{exc} (train fills gaps up to --max-gap {max_gap:g} s; give a longer one)") from None
        raise
    options = {"every": int(every), "holdout": float(holdout), **options}
    return TrainingData(thinned, train, held, obs, options, held_Y)


def make_gpdm(latent: str = "se3", kernel: str | None = None, *, order: int = DEFAULT_ORDER, balanced: bool = False,
              history_length_scale: float = 1.0, mean_last_step: bool = False,
              inducing: int | str = "auto") -> GPDM:  # fmt: skip
    """A GPDM with the named latent space and observation kernel (default: positive definite).

    ``order`` (1 or 2), ``balanced`` (B-GPDM), ``history_length_scale``,
    ``mean_last_step`` and ``inducing`` (the solver): as in :class:`GPDM`.
    """
    lat, obs_kernel = check_training_options(latent, kernel, 1, 0.0)
    return GPDM(lat, observation_kernel=obs_kernel, order=order, balanced=bool(balanced),
                history_length_scale=history_length_scale, mean_last_step=bool(mean_last_step),
                inducing=inducing)  # fmt: skip


def fit_gpdm(
    data: TrainingData,
    model: GPDM,
    *,
    iters: int = 2000,
    seed: int = 0,
    tol: float | None = None,
    callback=None,
    checkpoint=None,
    resume: GPDM | None = None,
    should_stop=None,
) -> float:
    """Fit ``model`` to the prepared data; returns the seconds it took.

    The start is the PCA initialisation perturbed by ``seed``: Gaussian noise of 10 % of
    its RMS column spread, so that seeds start materially apart (DESIGN.md §10); or
    ``resume``'s state. ``tol`` (default: the solver's), ``callback``, ``checkpoint``,
    ``should_stop``: as in :meth:`~mocap_gpdm.model.gpdm.GPDM.fit`.
    """
    if isinstance(iters, bool) or int(iters) != iters or iters < 1:
        raise InputError(f"iters: expected a positive number of iterations, got {iters}")
    start = time.perf_counter()
    init = perturbed_start(model.initial_params(data.obs.Y), seed)
    model.fit(
        data.obs.Y, data.obs.sequence_starts, max_iter=int(iters), tol=tol, init=init, callback=callback,
        checkpoint=checkpoint, resume=resume, should_stop=should_stop,
    )  # fmt: skip
    return time.perf_counter() - start


def perturbed_start(init: np.ndarray, seed: int) -> np.ndarray:
    """Latent start ``init`` (N, param_dim) plus Gaussian noise of :data:`SEED_SPREAD` times its RMS column spread."""
    rng = np.random.default_rng(seed)
    spread = float(np.sqrt(np.mean(np.var(init, axis=0))))
    return init + SEED_SPREAD * spread * rng.standard_normal(init.shape)


def estimate_fit_seconds(data: TrainingData, model: GPDM, iters: int, tol: float | None = None
                         ) -> tuple[float, float]:  # fmt: skip
    """Expected seconds of a fit: ``(per_evaluation, whole_fit)``.

    One objective evaluation is timed on the data (:meth:`GPDM.evaluation_seconds`, with the
    solver the fit will use). A fit to convergence took 700-1500 evaluations with the exact
    solver on CMU walks of 100-1000 frames and 520-690 with the sparse one (its looser
    tolerance) on 1000-10,000 frames, so the whole fit is estimated as
    :data:`EXACT_EVALUATIONS` or :data:`SPARSE_EVALUATIONS` evaluations at the solver's
    default tolerance, times ``(default / tol) ** TOLERANCE_EXPONENT`` for another ``tol``,
    or the iteration cap (1.1 evaluations per iteration) if that is lower.
    """
    tol = check_tolerance(tol)
    per_eval = model.evaluation_seconds(data.obs.Y, data.obs.sequence_starts, repeat=2)
    sparse = bool(model.inducing_for(data.obs.Y.shape[0]))
    typical = SPARSE_EVALUATIONS if sparse else EXACT_EVALUATIONS
    if tol is not None:
        typical *= (default_tolerance(sparse) / tol) ** TOLERANCE_EXPONENT
    return per_eval, per_eval * min(typical, 1.1 * iters)


#: How the evaluations of a fit grow as its tolerance shrinks, ``∝ tol^-p``: at N = 1000
#: (``scripts/bench_gpdm.py``) ten times the tolerance took 2.2× fewer iterations for the
#: exact solver (1005 at 1e-6, 452 at 1e-5) and 2.5-2.8× fewer for the sparse one.
TOLERANCE_EXPONENT = 0.4
#: Evaluations of a typical exact fit to convergence (for :func:`estimate_fit_seconds`).
EXACT_EVALUATIONS = 1200.0
#: Evaluations of a typical sparse fit to convergence.
SPARSE_EVALUATIONS = 700.0
