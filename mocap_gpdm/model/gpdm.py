"""The Gaussian process dynamical model over dual quaternions, and its Euclidean baseline.

A :class:`GPDM` learns latent states (one per frame: R^d, a rotation, or a rigid
transform, see :mod:`~mocap_gpdm.model.latent`) and the hyperparameters of two GPs by
minimising the negative log posterior of :mod:`~mocap_gpdm.model.gpdm_objective` with
L-BFGS-B:

* the observation GP maps a latent state to the D observation columns (per-dimension
  scales ``w`` as in Wang's GPDM);
* the dynamics GP maps a latent state to its dynamics target: the next state
  (Euclidean) or the velocity ``h⁻¹(dq_t, dq_{t+1})`` (rotations and poses, seed eq. 20).

MAP learning of a GPDM is ill-posed as usually written (DESIGN.md errata 3). Two
exact symmetries of the observation term make it so: scaling the latents and the
observation length scale together, ``(X, ℓ_Y) → (sX, sℓ_Y)``, leaves the observation
term unchanged (exactly on R^d and on SE(3) translations), while the dynamics term and
the prior ``Σ ln θ`` fall as ``s → 0``; and ``(σ_f², σ_Y², w) → (c²σ_f², c²σ_Y², c w)``
leaves it unchanged too, with ``Σ ln θ`` falling as ``c → 0``. Fixing the dynamics
hyperparameters (Lawrence's FGPLVM) is therefore not enough: with a learned ``ℓ_Y`` the
latents still shrink without bound (``tests/model/test_gpdm.py`` shows it). We fix both
gauges: the observation kernel's hyperparameters are fixed (variance 1 on standardised
data, length scales 1, so the latent unit *is* the observation length scale), the
per-dimension scales ``w`` and ``σ_Y²`` are learned (the latter above a noise floor), and
the dynamics hyperparameters stay fixed. The objective is then bounded below, and the
fit runs to the convergence criterion of L-BFGS-B rather than to an iteration cap.

Initialisation is deterministic given the data: PCA of Y, with the leading components
mapped into the latent space (Euclidean: the first d, scaled to unit spread; so3: the
first three as a rotation vector, scaled to at most 90°; se3: the same for the rotation
and the next three, with the same factor, for the translation, so that the weaker
components start smaller).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from ..errors import InputError
from .conditioning import ConditionedGP
from .gpdm_objective import GPDMObjective, ObjectiveParts, inducing_points
from .inducing import InducingGP
from .kernels import RBF, Kernel, StateHistoryKernel, kernel_from_dict, make_kernel
from .latent import LatentSpace, latent_from_dict, make_latent
from .linalg import available_cores, blas_threads_for
from .missing import interpolate_missing, nan_standardise, observed_mask
from .prediction import GPDMPredictions
from .transitions import Transitions

__all__ = [
    "GPDM",
    "GPDMReport",
    "observation_kernel",
    "ARC_LENGTH_SCALE",
    "SPARSE_ABOVE",
    "DEFAULT_INDUCING",
    "EXACT_TOL",
    "SPARSE_TOL",
    "check_tolerance",
    "default_tolerance",
    "inducing_for",
]

Array = npt.NDArray[np.float64]


#: Arc-distance length scale equivalent to a chordal length scale of 1: for a small
#: rotation angle φ, ||R - R'||²_F ≈ 2φ² and d_arc² = φ²/4, so exp(-||R - R'||²_F / 2)
#: and exp(-d_arc² / 2λ²) agree for λ = 1 / (2√2).
ARC_LENGTH_SCALE = 1.0 / (2.0 * np.sqrt(2.0))
#: ``inducing="auto"`` fits exact GPs below this many training frames, sparse ones from it on.
SPARSE_ABOVE = 1500
#: Inducing inputs per GP of ``inducing="auto"`` from :data:`SPARSE_ABOVE` frames on.
DEFAULT_INDUCING = 200
#: Default convergence tolerance (relative decrease per L-BFGS-B iteration) of an exact fit.
EXACT_TOL = 1e-6
#: Default convergence tolerance of a sparse fit (see :meth:`GPDM.fit`).
SPARSE_TOL = 1e-5
#: From this many frames on (and with two cores or more) a fit evaluates its two GP terms side by
#: side, the observation term in a worker process (:meth:`GPDMObjective.evaluating`); below,
#: handing a term over costs more than it saves (se3 objective on two threads, two cores: 3.0
#: against 2.9 ms at 130 frames, 22 against 25 ms at 500, 45 against 64 ms at 750).
PARALLEL_TERMS_FROM = 500


def inducing_for(inducing: int | str, n_frames: int) -> int:
    """Inducing inputs per GP of the setting ``inducing`` (``"auto"`` or M) for ``n_frames`` frames (0: exact)."""
    if inducing != "auto":
        return int(inducing)
    return DEFAULT_INDUCING if n_frames >= SPARSE_ABOVE else 0


def check_tolerance(tol: float | None, name: str = "tol") -> float | None:
    """``tol`` as a float (None stays None, the solver's default), or an ``InputError`` naming ``name``.

    A fit's stopping rule is a relative decrease of its objective per iteration: strictly
    between 0 and 1 (NaN, booleans and non-numbers are refused).
    """
    if tol is None:
        return None
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating)) or not 0 < tol < 1:
        raise InputError(f"{name}: expected a relative decrease between 0 and 1 (e.g. 1e-5), got {tol!r}")
    return float(tol)


def default_tolerance(sparse: bool) -> float:
    """The stopping rule of a fit without ``tol``: :data:`SPARSE_TOL` for the sparse solver, else :data:`EXACT_TOL`."""
    return SPARSE_TOL if sparse else EXACT_TOL


def observation_kernel(name: str, latent: str | LatentSpace) -> Kernel:
    """The observation kernel ``name`` of a GPDM with ``latent``, in the latent unit.

    A GPDM fixes its observation kernel (see the module docstring): variance 1 and length
    scales 1 in the latent unit; kernels of the arc distance (the paper's ``arc``, ``mag``
    and ``se3_arc``) get the equivalent :data:`ARC_LENGTH_SCALE` on rotations.

    Raises
    ------
    ValueError
        For an unknown name or a kernel that does not live on the latent space.
    """
    lat = make_latent(latent) if isinstance(latent, str) else latent
    arc = {"arc": {"length_scale": ARC_LENGTH_SCALE}, "mag": {"length_scale": ARC_LENGTH_SCALE},
           "se3_arc": {"rotation_length_scale": ARC_LENGTH_SCALE}}  # fmt: skip
    kernel = make_kernel(name, dim=lat.dof, **arc.get(name, {}))
    if kernel.space != lat.kernel_space:
        raise InputError(f"kernel {name!r} works on {kernel.space.name}, not on the {lat.name} latent space")
    return kernel


@dataclass
class GPDMReport:
    """What a fit did."""

    objective: float = float("nan")
    parts: ObjectiveParts | None = None
    iterations: int = 0
    evaluations: int = 0
    converged: bool = False
    message: str = ""
    seconds: float = 0.0
    history: list[float] = field(default_factory=list)


class GPDM(GPDMPredictions):
    """GPDM with latent states in R^d, SO(3) or SE(3).

    Parameters
    ----------
    latent : {"se3", "so3", "euclidean"} or LatentSpace
    latent_dim : int
        Dimension of the Euclidean latent space (ignored otherwise).
    observation_kernel, dynamics_kernel : Kernel, optional
        Default: the latent space's (:meth:`~mocap_gpdm.model.latent.LatentSpace.default_kernels`).
    observation_noise, dynamics_noise : float
        Initial σ_Y² (learned) and fixed σ_X² (learned with ``learn_dynamics``), in units
        of the standardised observations and of the dynamics targets.
    learn_dynamics : bool
        Also learn the dynamics noise (the kernel's own ``fixed`` flags still apply);
        reintroduces the degeneracy of DESIGN.md errata 3, for experiments only.
    balanced : bool
        B-GPDM weighting D/m of the dynamics term.
    noise_floor : float
        Lower bound of the learned noise variances (standardised units). Without it the
        observation noise of a six-dimensional (se3) latent collapses and the fit
        interpolates the training frames instead of generalising; 1e-3 is below the noise
        that the 3-dof latents learn on CMU walks (≈1.3e-3), so it binds only for se3.
    learn_observation_kernel : bool
        Learn the observation kernel's hyperparameters too (each one a gauge of the latent
        scale or of ``w``, see the module docstring): reintroduces the degeneracy, for
        experiments only.
    order : {1, 2}
        First-order dynamics ``x_t → x_{t+1}``, or second-order dynamics that also see the
        last step (Wang, Fleet and Hertzmann, PAMI 2008; on rotations and poses the last
        velocity ``h⁻¹(x_{t-1}, x_t)``): the default dynamics kernel is then multiplied by
        an RBF on the last step (:class:`~mocap_gpdm.model.kernels.StateHistoryKernel`).
    history_length_scale : float
        Length scale of that RBF, in latent units per frame (order 2, default kernels).
    mean_last_step : bool
        Give the dynamics GP the prior mean "repeat the last step" (on rotations and poses
        the last velocity, on R^d the constant-velocity next state): the GP learns how the
        step changes, and off the data a prediction keeps moving instead of stalling.
    inducing : int or "auto"
        The GP solver. 0: exact GPs (``O(N³)`` per evaluation). M > 0: both GPs through M
        learned inducing inputs each (Titsias' variational bound, ``O(N M²)``; see
        :mod:`~mocap_gpdm.model.inducing`). ``"auto"`` (default): exact below
        :data:`SPARSE_ABOVE` training frames, :data:`DEFAULT_INDUCING` inducing inputs from
        there on. The fitted choice is ``n_inducing_`` (0 for exact).
    """

    def __init__(
        self,
        latent: str | LatentSpace = "se3",
        *,
        latent_dim: int = 3,
        observation_kernel: Kernel | None = None,
        dynamics_kernel: Kernel | None = None,
        observation_noise: float = 1e-2,
        dynamics_noise: float = 1e-2,
        learn_dynamics: bool = False,
        balanced: bool = False,
        noise_floor: float = 1e-3,
        learn_observation_kernel: bool = False,
        order: int = 1,
        history_length_scale: float = 1.0,
        mean_last_step: bool = False,
        inducing: int | str = "auto",
    ) -> None:
        if inducing != "auto" and (isinstance(inducing, bool) or not isinstance(inducing, (int, np.integer))
                                   or inducing < 0):  # fmt: skip
            raise InputError(
                f"inducing: expected 'auto' or a number of inducing inputs ≥ 0 (0: exact), got {inducing!r}"
            )
        if order not in (1, 2):
            raise InputError(f"order: expected 1 or 2 (first- or second-order dynamics), got {order!r}")
        if not (np.isfinite(history_length_scale) and history_length_scale > 0):
            raise InputError(f"history_length_scale: expected a positive length, got {history_length_scale!r}")
        self.latent = make_latent(latent, latent_dim) if isinstance(latent, str) else latent
        self.observation_kernel = observation_kernel
        self.dynamics_kernel = dynamics_kernel
        self.learn_observation_kernel = bool(learn_observation_kernel)
        self.observation_noise = float(observation_noise)
        self.dynamics_noise = float(dynamics_noise)
        self.learn_dynamics = bool(learn_dynamics)
        self.balanced = bool(balanced)
        self.noise_floor = float(noise_floor)
        self.order = int(order)
        self.history_length_scale = float(history_length_scale)
        self.mean_last_step = bool(mean_last_step)
        self.inducing = inducing if inducing == "auto" else int(inducing)
        self.params_: Array | None = None
        #: The relative decrease at which the last fit stopped (its ``tol``, or the solver's default).
        self.tolerance_: float | None = None
        self.n_inducing_ = 0
        self.inducing_params_: tuple[Array, Array] | None = None
        #: Which entries of the training observations were observed (N, D); None when all were.
        self.observed_: np.ndarray | None = None

    def inducing_for(self, n_frames: int) -> int:
        """Inducing inputs per GP that a fit of ``n_frames`` training frames uses (0: the exact solver)."""
        return inducing_for(self.inducing, n_frames)

    @property
    def solver(self) -> str:
        """The fitted model's GP solver: ``"exact"`` or ``"inducing"``."""
        return "inducing" if self.n_inducing_ else "exact"

    def initial_kernels(self) -> tuple[Kernel, Kernel]:
        """The observation and dynamics kernels a fit starts from.

        The constructor's, or the latent space's defaults
        (:meth:`~mocap_gpdm.model.latent.LatentSpace.default_kernels`), with the observation
        kernel's hyperparameters fixed unless ``learn_observation_kernel`` (the gauges of
        the module docstring). The constructor's arguments are never changed: a fit stores
        what it learned in ``observation_kernel_``, ``dynamics_kernel_``,
        ``observation_noise_`` and ``dynamics_noise_``.
        """
        ky, kx = self.latent.default_kernels()
        if self.order == 2:
            history = RBF(self.latent.dof, variance=1.0, length_scale=self.history_length_scale,
                          fixed=("variance", "length_scale"))  # fmt: skip
            kx = StateHistoryKernel(kx, history)
        k_Y = self.observation_kernel if self.observation_kernel is not None else ky
        if not self.learn_observation_kernel:
            k_Y = k_Y.with_fixed(lambda name: True)
        return k_Y, self.dynamics_kernel if self.dynamics_kernel is not None else kx

    # ------------------------------------------------------------------ initialisation
    def initial_params(self, Y: Array, sequence_starts=(0,)) -> Array:
        """PCA of the (centred) observations mapped into the latent space (:meth:`LatentSpace.initial_params`).

        Missing (NaN) entries are interpolated in time within their sequence for this start only
        (:func:`~mocap_gpdm.model.missing.interpolate_missing`).
        """
        Y = np.asarray(Y, dtype=np.float64)
        if np.isnan(Y).any():
            Y = interpolate_missing(Y, sequence_starts)
        return self.latent.initial_params(Y)

    # ------------------------------------------------------------------ fitting
    def fit(
        self,
        Y: npt.ArrayLike,
        sequence_starts=(0,),
        *,
        max_iter: int = 2000,
        tol: float | None = None,
        init: Array | None = None,
        callback=None,
        checkpoint: str | os.PathLike[str] | Callable[[GPDM], object] | None = None,
        checkpoint_every: int = 10,
        resume: str | os.PathLike[str] | GPDM | None = None,
        should_stop: Callable[[], bool] | None = None,
    ) -> GPDM:
        """Learn latents and hyperparameters by MAP (L-BFGS-B) to convergence.

        Parameters
        ----------
        Y : array_like, shape (N, D)
            Observations (sequences stacked); centred and standardised internally. NaN marks
            a missing entry (DESIGN.md §12): the observation term then uses every column's
            observed rows (:mod:`~mocap_gpdm.model.missing`), the latent states of frames
            without observations are placed by the dynamics, and the fitted model predicts
            the missing entries (:meth:`missing_predictions`).
        sequence_starts : sequence of int
            First row of every sequence.
        max_iter : int
            Safety cap on L-BFGS-B iterations (the report says whether it converged).
        tol : float, optional
            Relative decrease of the objective below which L-BFGS-B stops (``ftol``). Default
            :data:`EXACT_TOL` for the exact solver, :data:`SPARSE_TOL` for the sparse one,
            whose bound is itself an approximation: on the benchmark of DESIGN.md §10 at
            N = 1000 its forecasts at 1e-5 and 1e-6 differ by less than 1 %, in a third of
            the iterations.
        init : ndarray, optional
            Initial latent parameters (N, param_dim); default :meth:`initial_params`.
        callback : callable, optional
            Called as ``callback(iteration, objective)`` after every iteration (counted
            on from the resumed fit's iterations).
        checkpoint : path or callable, optional
            Every ``checkpoint_every`` iterations the model takes the best state so far
            (latents, hyperparameters, report; the GPs are not re-factorised) and is
            written atomically to this model file
            (:func:`~mocap_gpdm.model.persistence.save_gpdm`), or passed to this callable,
            which may write it with whatever else it needs (e.g. a FeatureSpec).
        checkpoint_every : int
            Iterations between checkpoints (default 10: a killed fit loses at most ten).
        resume : path or GPDM, optional
            Start from the latents and hyperparameters of a model (file), e.g. a
            checkpoint of an interrupted fit on the same data; its objective history
            and iteration count are continued.

        should_stop : callable, optional
            Asked before every objective evaluation; when it returns True the fit stops
            as on Ctrl-C (a signal handler can set a flag instead of raising anywhere).

        Ctrl-C (``KeyboardInterrupt``) stops the optimisation and keeps the best state seen:
        the model is fitted to it and ``report_.message`` says it was interrupted.
        """
        Y = _check_observations(Y)
        tol = check_tolerance(tol)
        start_params = start_inducing = None
        previous_history: list[float] = []
        start = (*self.initial_kernels(), self.observation_noise, self.dynamics_noise)
        if resume is not None:
            if not isinstance(resume, GPDM) or resume.params_ is None:
                raise InputError("resume: expected a fitted GPDM to continue from (load a model file with load_gpdm)")
            previous = resume
            if previous.latent != self.latent or previous.params_.shape[0] != Y.shape[0]:
                raise InputError(
                    f"resume: the model holds a {previous.latent.name} fit of {previous.params_.shape[0]} frames, "
                    f"not one for these {Y.shape[0]} frames"
                )
            start = (previous.observation_kernel_, previous.dynamics_kernel_, previous.observation_noise_,
                     previous.dynamics_noise_)  # fmt: skip
            start_params, start_scales = previous.params_, previous.scales_
            start_inducing = previous.inducing_params_
            previous_history = list(previous.report_.history)
        self.y_mean_, self.y_std_, Yn, self.sequence_starts_, obj = self._objective_for(Y, sequence_starts, start)
        if start_params is not None:
            obj.scales = start_scales.copy()
            P0 = start_params
        else:
            P0 = self.initial_params(Y, self.sequence_starts_) if init is None else np.asarray(init, dtype=np.float64)
        if start_inducing is not None and (start_inducing[0].shape[0], start_inducing[1].shape[0]) != (
                obj.n_inducing_Y, obj.n_inducing_X):  # fmt: skip
            start_inducing = None  # another number of inducing inputs: start them from the resumed latents
        x0 = obj.pack(P0, start_inducing)
        history: list[float] = list(previous_history)
        resumed_at = len(history)
        best = {"value": np.inf, "x": x0.copy()}
        last = {"x": None, "value": np.nan}
        started = time.perf_counter()

        def fun(x: Array) -> tuple[float, Array]:
            if should_stop is not None and should_stop():
                raise KeyboardInterrupt
            value, grad = obj(x)
            last["x"], last["value"] = x.copy(), value
            if value < best["value"]:
                best["value"], best["x"] = value, x.copy()
            return value, grad

        def cb(xk: Array) -> None:
            value = float(last["value"]) if np.array_equal(xk, last["x"]) else float(obj(xk)[0])
            history.append(value)
            if callback is not None:
                callback(len(history), value)
            if checkpoint is not None and (len(history) - resumed_at) % max(1, int(checkpoint_every)) == 0:
                self._store(obj, Yn, best["x"], best["value"], None, history, started,
                            "checkpoint of an unfinished fit", len(history), 0, False)  # fmt: skip
                checkpoint(self)

        message, nit, nfev, success = "", 0, 0, False
        try:
            bounds = obj.bounds(self.noise_floor)
            x0 = np.array([x if lo is None else max(x, lo) for x, (lo, _) in zip(x0, bounds, strict=True)])
            self.tolerance_ = tol if tol is not None else default_tolerance(obj.sparse)
            options = {"maxiter": max_iter, "ftol": self.tolerance_}
            with obj.evaluating():
                res = minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=bounds, callback=cb, options=options)
            message, nit, nfev, success = str(res.message), int(res.nit), int(res.nfev), bool(res.success)
            nit += resumed_at
            x_final = res.x if res.fun <= best["value"] else best["x"]
        except KeyboardInterrupt:
            message, nit, x_final = "interrupted by the user; kept the best state so far", len(history), best["x"]
        self._finish(obj, Yn, x_final, history, started, message, nit, nfev, success)
        return self

    def _objective_for(self, Y: Array, sequence_starts, start: tuple | None = None
                       ) -> tuple[Array, Array, Array, npt.NDArray[np.intp], GPDMObjective]:  # fmt: skip
        """Standardise ``Y`` and build the objective: mean, std, Yn, sequence starts, objective.

        ``start``: the kernels and noises to start from (default: :meth:`initial_kernels`
        and the constructor's noises).
        """
        k_Y, k_X, noise_Y, noise_X = start or (*self.initial_kernels(), self.observation_noise, self.dynamics_noise)
        mean, std, Yn = nan_standardise(Y)
        starts = np.asarray(sorted(set(int(s) for s in sequence_starts)), dtype=np.intp)
        obj = GPDMObjective(
            self.latent, Yn, starts, k_Y, k_X, observation_noise=noise_Y, dynamics_noise=noise_X,
            learn_dynamics_noise=self.learn_dynamics, balanced=self.balanced, order=self.order,
            mean_last_step=self.mean_last_step, inducing=self.inducing_for(Y.shape[0]), observed=observed_mask(Y),
        )  # fmt: skip
        obj.parallel = Y.shape[0] >= PARALLEL_TERMS_FROM and available_cores() >= 2
        return mean, std, Yn, starts, obj

    def fit_objective(self, Y: npt.ArrayLike, sequence_starts=(0,)) -> tuple[GPDMObjective, Array]:
        """The objective a fit of ``Y`` minimises, set up as the fit runs it, and its start ``x0``.

        A fit evaluates it inside :meth:`GPDMObjective.evaluating` (BLAS threads, and the
        observation term's worker process with ``objective.parallel``); benchmarks time it so.
        Does not change the model.
        """
        Y = _check_observations(Y)
        *_, starts, obj = self._objective_for(Y, sequence_starts)
        return obj, obj.pack(self.initial_params(Y, starts))

    def evaluation_seconds(self, Y: npt.ArrayLike, sequence_starts=(0,), *, repeat: int = 3) -> float:
        """Wall time (s) of one objective-and-gradient evaluation on ``Y``, as a fit would run it.

        The least of ``repeat`` evaluations at the initial state, on the BLAS threads a fit
        of this size uses, with the two terms on two threads (a fit runs the observation term
        in a worker process, about 10-20 % faster); a fit costs about this times its number of
        evaluations (L-BFGS-B needs 1-1.2 per iteration). Does not change the model.
        """
        obj, x0 = self.fit_objective(Y, sequence_starts)
        best = np.inf
        with blas_threads_for(Y.shape[0], obj.parallel):  # the terms on threads: no worker to start
            for _ in range(max(1, int(repeat))):
                start = time.perf_counter()
                obj(x0)
                best = min(best, time.perf_counter() - start)
        return float(best)

    def _finish(self, obj: GPDMObjective, Yn: Array, x: Array, history: list[float], started: float,
                message: str, nit: int, nfev: int, success: bool) -> None:  # fmt: skip
        """Store the state ``x`` in the model, condition the GPs on it and write the report."""
        value, _, parts = obj.evaluate(x)
        self._store(obj, Yn, x, value, parts, history, started, message, nit, nfev, success)
        self._condition(Yn)

    def _store(self, obj: GPDMObjective, Yn: Array, x: Array, value: float, parts: ObjectiveParts | None,
               history: list[float], started: float, message: str, nit: int, nfev: int,
               success: bool) -> None:  # fmt: skip
        """Take the state ``x`` (latents, hyperparameters, report) without factorising the GPs."""
        obj.apply(x)
        self.objective_ = obj
        self._Yn, self.observed_ = Yn, None  # NaN where missing, until _condition completes it
        u = obj.unpack(x)
        self.params_ = u["latent"].copy()
        self.n_inducing_ = obj.n_inducing_Y
        self.inducing_params_ = (u["inducing_Y"].copy(), u["inducing_X"].copy()) if obj.sparse else None
        self.observation_kernel_, self.dynamics_kernel_ = obj.k_Y, obj.k_X
        self.observation_noise_, self.dynamics_noise_ = obj.noise_Y, obj.noise_X
        self.scales_ = obj.scales.copy()
        self.report_ = GPDMReport(
            objective=float(value), parts=parts, iterations=nit, evaluations=nfev, converged=success,
            message=message, seconds=time.perf_counter() - started, history=list(history),
        )  # fmt: skip

    def _condition(self, Yn: Array) -> None:
        """Condition both GPs on the learned state, for predictions (after fit or load).

        With missing (NaN) entries in ``Yn`` the observation GP is conditioned on ``Yn``
        completed by :meth:`missing_predictions` (each missing entry
        its posterior mean given its column's observed rows), so that every prediction of
        the model works as without gaps; :attr:`observed_` remembers which entries were data.
        """
        X = self.latent_points
        self.observed_ = observed_mask(Yn)
        if self.observed_ is not None:
            mean, _ = self.missing_predictions(standardised=True, latent_uncertainty=False, Yn=Yn)
            Yn = np.where(self.observed_, Yn, mean)
        self._Yn = Yn
        self.transitions_ = Transitions.of(self.sequence_starts_, X.shape[0], self.order, self.mean_last_step)
        X_in, V = self.transitions_.inputs(self.latent, self.params_, X)
        if self.inducing_params_ is None:
            self.observation_gp_ = ConditionedGP(self.observation_kernel_(X), Yn, self.observation_noise_)
            self.dynamics_gp_ = ConditionedGP(self.dynamics_kernel_(X_in), V, self.dynamics_noise_)
            self.observation_support_, self.dynamics_support_ = X, X_in
            return
        Z_Y, Z_X = inducing_points(self.latent, *self.inducing_params_)
        self.observation_gp_ = _inducing_gp(self.observation_kernel_, X, Z_Y, Yn, self.observation_noise_)
        self.dynamics_gp_ = _inducing_gp(self.dynamics_kernel_, X_in, Z_X, V, self.dynamics_noise_)
        self.observation_support_, self.dynamics_support_ = Z_Y, Z_X

    # ------------------------------------------------------------------ state
    def get_state(self) -> tuple[dict[str, Array], dict[str, Any]]:
        """The fitted model as numeric arrays and JSON-able metadata (what a model file holds).

        Returns
        -------
        arrays : dict of str to ndarray
            ``params`` (N, param_dim), ``Yn`` (N, D) standardised observations, ``y_mean``
            and ``y_std`` (D,), ``scales`` (D,), ``sequence_starts``, ``history``.
        meta : dict
            The latent space (:meth:`LatentSpace.to_dict`), the fitted kernels
            (:meth:`Kernel.to_dict`) and noises, the options and the fit report.
        """
        if self.params_ is None:
            raise InputError("model: only a fitted GPDM has a state to save")
        r = self.report_
        arrays = {
            "params": self.params_, "Yn": self.observed_observations, "y_mean": self.y_mean_, "y_std": self.y_std_,
            "scales": self.scales_, "sequence_starts": self.sequence_starts_,
            "history": np.asarray(r.history, dtype=np.float64),
        }  # fmt: skip
        if self.inducing_params_ is not None:
            arrays["inducing_observation"], arrays["inducing_dynamics"] = self.inducing_params_
        meta = {
            "latent": self.latent.to_dict(),
            "observation_kernel": self.observation_kernel_.to_dict(),
            "dynamics_kernel": self.dynamics_kernel_.to_dict(),
            "observation_noise": self.observation_noise_,
            "dynamics_noise": self.dynamics_noise_,
            "learn_dynamics": self.learn_dynamics,
            "balanced": self.balanced,
            "learn_observation_kernel": self.learn_observation_kernel,
            "noise_floor": self.noise_floor,
            "order": self.order,
            "history_length_scale": self.history_length_scale,
            "mean_last_step": self.mean_last_step,
            "inducing": self.inducing,
            "solver": self.solver,
            "report": {k: getattr(r, k) for k in ("objective", "iterations", "evaluations", "converged", "message",
                                                    "seconds")},
        }  # fmt: skip
        return arrays, meta

    @classmethod
    def from_state(cls, arrays: dict[str, npt.ArrayLike], meta: dict[str, Any]) -> GPDM:
        """A fitted model from :meth:`get_state`'s arrays and metadata, conditioned and ready to predict.

        Raises
        ------
        InputError, KeyError, TypeError
            For metadata or arrays that do not describe a fitted GPDM.
        """
        latent = latent_from_dict(meta["latent"])
        k_Y, k_X = kernel_from_dict(meta["observation_kernel"]), kernel_from_dict(meta["dynamics_kernel"])
        model = cls(
            latent, observation_kernel=k_Y, dynamics_kernel=k_X, observation_noise=float(meta["observation_noise"]),
            dynamics_noise=float(meta["dynamics_noise"]), learn_dynamics=bool(meta["learn_dynamics"]),
            balanced=bool(meta["balanced"]), learn_observation_kernel=bool(meta.get("learn_observation_kernel", False)),
            noise_floor=float(meta.get("noise_floor", 1e-3)), order=int(meta.get("order", 1)),
            history_length_scale=float(meta.get("history_length_scale", 1.0)),
            mean_last_step=bool(meta.get("mean_last_step", False)), inducing=meta.get("inducing", 0),
        )  # fmt: skip
        model.observation_kernel_, model.dynamics_kernel_ = k_Y, k_X
        model.observation_noise_, model.dynamics_noise_ = model.observation_noise, model.dynamics_noise
        params = np.asarray(arrays["params"], dtype=np.float64)
        Yn = np.asarray(arrays["Yn"], dtype=np.float64)
        if Yn.ndim != 2 or params.shape != (Yn.shape[0], latent.param_dim):
            raise InputError(f"latent parameters of shape {params.shape} do not fit observations of shape {Yn.shape}")
        model.params_ = params
        model.y_mean_ = np.asarray(arrays["y_mean"], dtype=np.float64)
        model.y_std_ = np.asarray(arrays["y_std"], dtype=np.float64)
        model.scales_ = np.asarray(arrays["scales"], dtype=np.float64)
        model.sequence_starts_ = np.asarray(arrays["sequence_starts"], dtype=np.intp)
        if meta.get("solver", "exact") == "inducing":
            U_Y = np.asarray(arrays["inducing_observation"], dtype=np.float64)
            U_X = np.asarray(arrays["inducing_dynamics"], dtype=np.float64)
            if U_Y.ndim != 2 or U_X.ndim != 2 or U_Y.shape[1] != latent.param_dim or U_X.shape[1] < latent.param_dim:
                raise InputError(f"inducing parameters of shapes {U_Y.shape} and {U_X.shape} do not fit the latent")
            model.inducing_params_, model.n_inducing_ = (U_Y, U_X), int(U_Y.shape[0])
        history = np.asarray(arrays["history"], dtype=np.float64).tolist() if "history" in arrays else []
        report = meta["report"]
        model.report_ = GPDMReport(
            **{k: report[k] for k in ("objective", "iterations", "evaluations", "converged", "message", "seconds")},
            history=history,
        )
        model._condition(Yn)
        return model


def _check_observations(Y: npt.ArrayLike) -> Array:
    """``Y`` as a float (frames, D) matrix of at least 3 frames, NaN (missing) allowed, never ±inf."""
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim != 2 or Y.shape[0] < 3:
        raise InputError(f"Y: expected a (frames, D) matrix with at least 3 frames, got shape {Y.shape}")
    observed_mask(Y)  # infinite entries, columns without any observation
    return Y


def _inducing_gp(kernel: Kernel, X: Array, Z: Array, T: Array, noise: float) -> InducingGP:
    """The GP on targets ``T`` at inputs ``X`` conditioned through the inducing inputs ``Z``."""
    return InducingGP(kernel(Z), kernel(X, Z), kernel.diag(X), T, noise)
