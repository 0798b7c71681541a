"""All of training in one call: clips to a fitted model with its report (:func:`train_on_clips`)."""

from __future__ import annotations

import os

from ..core import Clip
from .evaluate import evaluate_fit
from .files import save_checkpoint
from .fit import DEFAULT_ORDER, check_training_options, fit_gpdm, make_gpdm, prepare_training
from .records import TrainingResult
from .select import select_dynamics as choose_dynamics

__all__ = ["train_on_clips"]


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
    features: str = "euler",
    order: int = DEFAULT_ORDER,
    balanced: bool = False,
    history_length_scale: float = 1.0,
    mean_last_step: bool = False,
    select_dynamics: bool = False,
    inducing: int | str = "auto",
    tol: float | None = None,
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
    every, holdout, max_gap, features :
        As in :func:`prepare_training`.
    order, balanced, history_length_scale, mean_last_step :
        As in :class:`~mocap_gpdm.model.gpdm.GPDM`.
    inducing : int or "auto"
        The GP solver (:class:`~mocap_gpdm.model.gpdm.GPDM`): 0 exact, M inducing inputs per
        GP, or by the number of training frames.
    select_dynamics : bool
        Choose ``order`` and ``history_length_scale`` by forecast error on the last 20 % of
        each training clip (:func:`~mocap_gpdm.training.select.select_dynamics`; the
        report's ``dynamics_selection`` gives every candidate's error).
    iters : int
        L-BFGS-B iteration cap.
    seed : int
        Seed of the perturbation of the PCA initialisation.
    tol : float, optional
        Relative decrease of the objective at which the fit stops (default: the solver's,
        :data:`~mocap_gpdm.model.gpdm.EXACT_TOL` or :data:`~mocap_gpdm.model.gpdm.SPARSE_TOL`).
    callback : callable, optional
        ``callback(iteration, objective)`` after every iteration.
    checkpoint : path, optional
        Checkpoint file (:func:`save_checkpoint`), written every ten iterations.
    """
    check_training_options(latent, kernel, every, holdout)
    data = prepare_training(clips, every=every, holdout=holdout, max_gap=max_gap, features=features,
                            inducing=inducing)  # fmt: skip
    dynamics = {"order": order, "history_length_scale": history_length_scale}
    choice = None
    if select_dynamics:
        choice = choose_dynamics(data, latent, kernel, iters=iters, seed=seed, tol=tol, balanced=balanced,
                                 mean_last_step=mean_last_step, inducing=inducing)  # fmt: skip
        dynamics = {"history_length_scale": history_length_scale, **choice.options}
    model = make_gpdm(latent, kernel, balanced=balanced, mean_last_step=mean_last_step, inducing=inducing, **dynamics)
    settings = {"latent": latent, "kernel": kernel, "seed": seed, "order": model.order, "balanced": bool(balanced),
                "features": features, "mean_last_step": bool(mean_last_step)}  # fmt: skip
    writer = None if checkpoint is None else (lambda m: save_checkpoint(m, data, settings, checkpoint))
    seconds = fit_gpdm(data, model, iters=iters, seed=seed, tol=tol, callback=callback, checkpoint=writer)
    result = evaluate_fit(data, model, settings, seconds)
    if choice is not None:
        result.report["dynamics_selection"] = choice.to_report()
    return result
