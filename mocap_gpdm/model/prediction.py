"""What a fitted GPDM predicts: observations of latent states, the dynamics, forecasts
and the latent states of new frames (:class:`GPDMPredictions`, a base of
:class:`~mocap_gpdm.model.gpdm.GPDM`).

Every method reads the fitted state that :meth:`GPDM.fit` or :meth:`GPDM.from_state`
leaves: the latent parameters ``params_`` and the latent space, the standardisation
``y_mean_``/``y_std_`` and scales ``scales_``, the fitted kernels and noises, and the two
GPs conditioned on the learned states (``observation_gp_`` over all states,
``dynamics_gp_`` over the dynamics inputs). Cross-covariances are taken against each GP's
support, ``observation_support_`` and ``dynamics_support_``: the training inputs of an
exact GP (:class:`~mocap_gpdm.model.conditioning.ConditionedGP`), the inducing inputs of
a sparse one (:class:`~mocap_gpdm.model.inducing.InducingGP`), so every prediction works
the same for both solvers.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..geometry.tangent import ProjectedGaussian
from .gpdm_objective import inducing_points
from .inference import (
    InferenceResult,
    PredictiveTerm,
    _TrajectoryObjective,
    map_trajectory,
    nearest_windows,
    warm_start,
)
from .laplace import latent_covariance, propagated_variance
from .linalg import blas_threads_for
from .missing import group_gps, group_predictions
from .sampling import SampledTrajectories, sample_trajectories
from .transitions import Transitions

__all__ = ["GPDMPredictions"]

Array = npt.NDArray[np.float64]


class GPDMPredictions:
    """Predictions of a fitted GPDM (the methods :class:`~mocap_gpdm.model.gpdm.GPDM` inherits)."""

    @property
    def latent_points(self) -> Array:
        """Learned latent states as kernel inputs (N, point_dim): vectors, quaternions or dual quaternions."""
        if self.params_ is None:
            raise RuntimeError("this GPDM is not fitted yet: call fit(Y) first")
        return self.latent.points(self.params_)

    @property
    def observed_observations(self) -> Array:
        """The standardised training observations (N, D) as they were observed: NaN where missing."""
        return self._Yn if self.observed_ is None else np.where(self.observed_, self._Yn, np.nan)

    def missing_predictions(self, *, standardised: bool = False, latent_uncertainty: bool = True,
                            Yn: Array | None = None) -> tuple[Array, Array]:  # fmt: skip
        """Posterior mean and standard deviation of every training entry given its column's observed rows.

        What the model says about the entries of its training observations that were missing
        (and, as a check, about those that were not), at the learned latent states: per
        group of columns observed in the same rows, the observation GP conditioned on those
        rows (:func:`~mocap_gpdm.model.missing.group_gps`). With ``latent_uncertainty`` the
        variance of the frames with missing entries also carries the uncertainty of their
        latent states (a Laplace approximation around the fit, :mod:`~mocap_gpdm.model.laplace`:
        two objective evaluations per latent parameter of those frames).

        Parameters
        ----------
        standardised : bool
            In the standardised units of the model (default: the units of the training Y).
        latent_uncertainty : bool
            Add the latent states' uncertainty to the variance (default True).
        Yn : ndarray, shape (N, D), optional
            Standardised observations with NaN where missing (default: the model's own).

        Returns
        -------
        mean, std : ndarray, shape (N, D)
            Predictive mean and standard deviation of an observation (noise included).
        """
        Yn = self.observed_observations if Yn is None else Yn
        observed = ~np.isnan(Yn)
        Z = None if self.inducing_params_ is None else inducing_points(self.latent, *self.inducing_params_)[0]
        X = self.latent_points
        gps = group_gps(self.observation_kernel_, X, Yn, observed, self.observation_noise_, self.scales_, Z)
        D = Yn.shape[1]
        mean, var = group_predictions(gps, X, D)
        rows = np.flatnonzero((~observed).any(axis=1))
        if latent_uncertainty and rows.size:
            objective, x = self._fitted_objective()
            with blas_threads_for(X.shape[0], objective.parallel):  # many small factorisations
                covariance = latent_covariance(objective, x, rows)

            def predict(P: Array) -> Array:
                return group_predictions(gps, self.latent.points(P), D)[0]

            var[rows] += propagated_variance(predict, self.params_[rows], covariance)
        std = np.sqrt(var)
        if standardised:
            return mean, std
        return mean * self.y_std_ + self.y_mean_, std * self.y_std_

    def _fitted_objective(self):
        """The objective of the fit and its state ``x`` at the fitted model (rebuilt after loading)."""
        objective = getattr(self, "objective_", None)
        if objective is None:
            Y = self.observed_observations * self.y_std_ + self.y_mean_
            start = (self.observation_kernel_, self.dynamics_kernel_, self.observation_noise_, self.dynamics_noise_)
            *_, objective = self._objective_for(Y, self.sequence_starts_, start)
            objective.scales = self.scales_.copy()
            self.objective_ = objective
        return objective, objective.pack(self.params_, self.inducing_params_)

    def reconstruct(self, X: npt.ArrayLike | None = None) -> Array:
        """Mean observations ``μ_Y(X)`` (in the units of Y) at latent states (default: the learned ones)."""
        X = self.latent_points if X is None else np.asarray(X, dtype=np.float64)
        Ks = self.observation_kernel_(X, self.observation_support_)
        return self.observation_gp_.mean(Ks) * self.y_std_ + self.y_mean_

    def observation_misfit(self, Y: npt.ArrayLike, X: npt.ArrayLike) -> float:
        """How far rows ``Y`` (n, D) lie from what the model predicts at states ``X`` (n, point_dim).

        ``mean_{t,d} w_d² (y_td - μ_d(x_t))² / (σ_d² (var_f(x_t) + σ_Y²))``, with ``σ_d`` the
        standardisation of column d: the observation GP's squared standardised residual,
        1 on average for rows distributed as the model says, larger for rows of another
        take or style (e.g. a context and its inferred states, :meth:`infer`). The mean is
        over the entries of ``Y`` that are not missing (NaN).
        """
        Y = np.atleast_2d(np.asarray(Y, dtype=np.float64))
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if Y.shape != (X.shape[0], self.y_mean_.shape[0]):
            raise InputError(f"Y: expected one row of width {self.y_mean_.shape[0]} per state, got shape {Y.shape}")
        Ks = self.observation_kernel_(X, self.observation_support_)
        var = self.observation_gp_.variance(Ks, self.observation_kernel_.diag(X)) + self.observation_noise_
        r = ((Y - self.y_mean_) / self.y_std_ - self.observation_gp_.mean(Ks)) * self.scales_  # one kernel evaluation
        return float(np.nanmean(r**2 / var[:, None]))

    def infer(
        self,
        Y: npt.ArrayLike,
        *,
        n_future: int = 0,
        n_starts: int = 3,
        max_iter: int = 100,
        metric: npt.ArrayLike | None = None,
        start_rows: npt.ArrayLike | None = None,
        init: npt.ArrayLike | None = None,
    ) -> InferenceResult:
        """Latent states of new observation rows with the model fixed (MAP under the dynamics prior).

        See :mod:`~mocap_gpdm.model.inference` for the objective.

        Parameters
        ----------
        Y : array_like, shape (c, D)
            Consecutive frames (a context) in the units of the training observations, e.g.
            the last quarter second of a clip the model never saw. NaN entries are missing:
            a row's observation term has only its observed entries, and a row of NaN is a
            state that only the dynamics place (a gap to fill).
        n_future : int
            States to find after the context, with no observation: the MAP forecast of the
            latent trajectory (only the dynamics terms see them; their predictive variance
            keeps them where the dynamics are known).
        n_starts : int
            Training windows to warm-start from (the nearest ones in the model's weighted
            observation space); the best optimum is kept.
        max_iter : int
            L-BFGS-B iteration cap per start.
        metric : array_like, shape (D, D), optional
            A positive semi-definite metric on the residuals of standardised observation
            rows, instead of the model's column weights ``w²``, e.g. one that measures
            joint positions (:func:`~mocap_gpdm.training.forecast.pose_metric`).
        start_rows : array_like of int, optional
            First training rows of the windows to start from, instead of the nearest ones.
            A start is the window and the training states that follow it (then the mean
            prediction, where its sequence ends).
        init : array_like, shape (c + n_future, param_dim), optional
            Latent parameters to start from instead (one start), e.g. the training states
            of :func:`~mocap_gpdm.model.inference.aligned_rows`; ``start_rows`` is then
            ``()``.

        Returns
        -------
        InferenceResult
            ``points`` (c + n_future, point_dim): e.g. :meth:`simulate` from ``points[-1]``
            (with ``previous=points[-2]`` for second-order dynamics), or the forecast
            ``points[c:]``.

        Raises
        ------
        InputError
            For rows that are not a (c, D) matrix of the model's width with finite or missing
            (NaN) entries, some observed, or bad options.
        """
        return self._infer(Y, n_future, n_starts, max_iter, metric, start_rows, init)[0]

    def _infer(self, Y, n_future, n_starts, max_iter, metric, start_rows, init
               ) -> tuple[InferenceResult, _TrajectoryObjective]:  # fmt: skip
        """:meth:`infer`, and the objective it minimised (for a Laplace step around its optimum)."""
        if getattr(self, "params_", None) is None:
            raise InputError("model: infer needs a fitted GPDM (call fit or load a model file)")
        Y = np.asarray(Y, dtype=np.float64)
        D = self.y_mean_.shape[0]
        if Y.ndim != 2 or Y.shape[0] < 1 or Y.shape[1] != D or np.isinf(Y).any() or np.isnan(Y).all():
            raise InputError(f"Y: expected observation rows of shape (frames, {D}), finite or NaN where missing "
                             f"and not all missing, got shape {Y.shape}")  # fmt: skip
        for name, value, low in (("n_starts", n_starts, 1), ("n_future", n_future, 0), ("max_iter", max_iter, 1)):
            if isinstance(value, bool) or int(value) != value or value < low:
                raise InputError(f"{name}: expected an integer >= {low}, got {value!r}")
        metric = np.diag(self.scales_**2) if metric is None else np.asarray(metric, dtype=np.float64)
        if metric.shape != (D, D) or not np.all(np.isfinite(metric)):
            raise InputError(f"metric: expected a finite ({D}, {D}) matrix, got shape {metric.shape}")
        Yn = (Y - self.y_mean_) / self.y_std_
        N, c = self.params_.shape[0], Y.shape[0]
        if init is not None:
            P0 = np.asarray(init, dtype=np.float64)
            shape = (c + int(n_future), self.latent.param_dim)
            if P0.shape != shape or not np.all(np.isfinite(P0)):
                raise InputError(f"init: expected finite latent parameters of shape {shape}, got shape {P0.shape}")
            rows, starts = [], [P0]
        else:
            if start_rows is None:
                rows = nearest_windows(self._Yn * self.scales_, self.sequence_starts_,
                                       Yn * self.scales_, int(n_starts))  # fmt: skip
            else:
                rows = [int(t) for t in np.atleast_1d(np.asarray(start_rows, dtype=np.intp))]
                if not rows or any(not 0 <= t < N for t in rows):
                    raise InputError(f"start_rows: expected training rows below {N}, got {rows}")
            starts = [warm_start(self, t, c, c + int(n_future)) for t in rows]
        obs = PredictiveTerm(self.observation_kernel_, self.observation_support_, self.observation_gp_,
                             self.observation_noise_)  # fmt: skip
        dyn = PredictiveTerm(self.dynamics_kernel_, self.dynamics_support_, self.dynamics_gp_, self.dynamics_noise_)
        weight = D / self.latent.dof if self.balanced else 1.0
        transitions = Transitions.of([0], c + int(n_future), self.order, self.mean_last_step)
        objective = _TrajectoryObjective(self.latent, transitions, obs, dyn, Yn, metric, weight)
        P, value, converged = map_trajectory(objective, starts, max_iter=int(max_iter))
        return InferenceResult(P, self.latent.points(P), value, tuple(rows), converged), objective

    def predict_missing(
        self,
        Y: npt.ArrayLike,
        *,
        init: npt.ArrayLike | None = None,
        metric: npt.ArrayLike | None = None,
        max_iter: int = 500,
        latent_uncertainty: bool = True,
    ) -> tuple[Array, Array, InferenceResult]:
        """Posterior mean and standard deviation of every entry of new rows with missing entries.

        The rows' latent states are inferred with the model fixed, from their observed
        entries and the dynamics (:meth:`infer`; a row of NaN is placed by the dynamics
        alone); every entry is then predicted by the observation GP at its row's state.
        With ``latent_uncertainty`` the variance of the rows with missing entries also
        carries the uncertainty of their states: a Laplace approximation of the inference
        posterior around its MAP (:mod:`~mocap_gpdm.model.laplace`), as
        :meth:`missing_predictions` does for the training rows.

        Parameters
        ----------
        Y : array_like, shape (c, D)
            Consecutive frames in the units of the training observations, NaN where missing.
        init, metric, max_iter :
            As in :meth:`infer` (``init`` default: the nearest training windows).
        latent_uncertainty : bool
            Add the latent states' uncertainty to the variance (default True).

        Returns
        -------
        mean, std : ndarray, shape (c, D)
            Predictive mean and standard deviation of an observation (noise included), in
            the units of Y.
        inference : InferenceResult
            The rows' latent states.
        """
        result, objective = self._infer(Y, 0, 3, max_iter, metric, None, init)
        Yn = (np.asarray(Y, dtype=np.float64) - self.y_mean_) / self.y_std_
        X = result.points
        kernel, support, gp = self.observation_kernel_, self.observation_support_, self.observation_gp_
        Ks = kernel(X, support)
        mean = gp.mean(Ks)
        var = (gp.variance(Ks, kernel.diag(X))[:, None] + self.observation_noise_) / self.scales_**2
        rows = np.flatnonzero(np.isnan(Yn).any(axis=1))
        if latent_uncertainty and rows.size:
            with blas_threads_for(support.shape[0]):
                covariance = latent_covariance(objective, result.params.ravel(), rows)

            def predict(P: Array) -> Array:
                return gp.mean(kernel(self.latent.points(P), support))

            var[rows] += propagated_variance(predict, result.params[rows], covariance)
        return mean * self.y_std_ + self.y_mean_, np.sqrt(var) * self.y_std_, result

    def dynamics_inputs(self, X: npt.ArrayLike, previous: npt.ArrayLike | None = None) -> Array:
        """Dynamics GP inputs of the states ``X`` (k, point_dim) that follow ``previous`` (k, point_dim).

        Order 1: ``X`` itself. Order 2: ``[x, history(previous, x)]``
        (:meth:`~mocap_gpdm.model.latent.LatentSpace.history`); ``previous`` is needed.
        """
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if self.order == 1:
            return X
        lat = self.latent
        H = lat.history(lat.params_from_points(self._previous(X, previous)), lat.params_from_points(X))
        return np.concatenate([X, H], axis=1)

    def _previous(self, X: Array, previous: npt.ArrayLike | None) -> Array:
        if previous is None:
            raise InputError("previous: these dynamics (second order, or the last-step mean) need the state "
                             "before each one")  # fmt: skip
        P = np.atleast_2d(np.asarray(previous, dtype=np.float64))
        if P.shape != X.shape:
            raise InputError(f"previous: expected one state per state, shape {X.shape}, got {P.shape}")
        return P

    def _prior_mean(self, X: Array, previous: npt.ArrayLike | None) -> Array | float:
        """The dynamics GP's prior mean at the states ``X``: 0, or the last step (``mean_last_step``)."""
        if not self.mean_last_step:
            return 0.0
        lat = self.latent
        return lat.last_step(lat.params_from_points(self._previous(X, previous)), lat.params_from_points(X))

    def dynamics_mean(self, X: npt.ArrayLike, previous: npt.ArrayLike | None = None) -> Array:
        """Mean dynamics targets ``μ_v`` (k, m) from the states ``X`` (k, point_dim) reached from ``previous``."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        Z = self.dynamics_inputs(X, previous)
        return self.dynamics_gp_.mean(self.dynamics_kernel_(Z, self.dynamics_support_)) + self._prior_mean(X, previous)

    def dynamics_predictive(self, X: npt.ArrayLike, previous: npt.ArrayLike | None = None, *, noise: bool = False
                            ) -> tuple[Array, Array]:  # fmt: skip
        """Mean (k, m) and variance (k,) of the dynamics targets from the states ``X`` (k, point_dim).

        ``previous`` (k, point_dim): the state before each, needed by second-order dynamics
        and the last-step mean. The m target dimensions share one kernel, so their
        predictive covariance is ``var · I_m`` (R&W Alg. 2.1 lines 4-6), in the units of
        the targets: of the dynamics function, or with ``noise`` of the next target itself
        (plus the dynamics noise ``σ_X²`` of the GPDM's transition).
        """
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        Z = self.dynamics_inputs(X, previous)
        Ks = self.dynamics_kernel_(Z, self.dynamics_support_)
        mean = self.dynamics_gp_.mean(Ks) + self._prior_mean(X, previous)
        var = self.dynamics_gp_.variance(Ks, self.dynamics_kernel_.diag(Z))
        return mean, var + self.dynamics_noise_ if noise else var

    def step_distribution(self, X: npt.ArrayLike, previous: npt.ArrayLike | None = None) -> ProjectedGaussian:
        """The projected Gaussian of the next state from each of the states ``X`` (so3/se3 latents).

        Its tangent Gaussian is the dynamics GP's predictive distribution of the velocity
        (mean and ``(var_f + σ_X²) · I``, :meth:`dynamics_predictive` with ``noise``), pushed
        through the central projection (and, on SE(3), the additive translation step) of
        seed eqs. 6 and 20. ``previous``: the states before ``X`` (second-order dynamics,
        last-step mean). :meth:`sample_trajectories` draws whole trajectories of such steps.
        """
        if not self.latent.projected:
            raise InputError(f"step_distribution needs a rotation or pose latent (so3, se3), not {self.latent.name}")
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        mean, var = self.dynamics_predictive(X, previous, noise=True)
        cov = var[:, None, None] * np.eye(self.latent.dof) + 1e-12 * np.eye(self.latent.dof)
        return ProjectedGaussian(X, mean, cov)

    def sample_trajectories(
        self,
        start: npt.ArrayLike,
        n_steps: int,
        n_samples: int,
        rng: np.random.Generator,
        *,
        previous: npt.ArrayLike | None = None,
        observation_noise: float = 0.0,
        variance_scale: float = 1.0,
        noise_correlation: float = 0.0,
    ) -> SampledTrajectories:
        """Sampled latent trajectories from ``start`` and their observations.

        Each sample conditions on its own history: a step draws the next velocity from
        :meth:`dynamics_predictive` (with the dynamics noise) at the sample's own state and
        moves by the latent space's step, a draw of :meth:`step_distribution` on so3/se3.
        See :func:`~mocap_gpdm.model.sampling.sample_trajectories` for the parameters.

        Returns
        -------
        SampledTrajectories
            ``points`` (n_samples, n_steps + 1, point_dim), the start first, and
            ``observations`` (n_samples, n_steps + 1, D).
        """
        return sample_trajectories(self, start, n_steps, n_samples, rng, previous=previous,
                                   observation_noise=observation_noise, variance_scale=variance_scale,
                                   noise_correlation=noise_correlation)  # fmt: skip

    def simulate(self, start: npt.ArrayLike | None = None, n_steps: int = 100, previous: npt.ArrayLike | None = None
                 ) -> Array:  # fmt: skip
        """Mean prediction ``x_{t+1} = h_{x_t}(μ_v(x_t))`` for ``n_steps`` from ``start``.

        Parameters
        ----------
        start : array_like, shape (point_dim,), optional
            Initial latent state (default: the last learned state).
        n_steps : int
        previous : array_like, shape (point_dim,), optional
            The state before ``start`` (second-order dynamics; default: the learned state
            before the last one when ``start`` is default, else ``start`` itself, i.e. at rest).

        Returns
        -------
        X : ndarray, shape (n_steps + 1, point_dim)
            The start and the predicted states.
        """
        X_learned = self.latent_points
        if start is None:
            x, before = X_learned[-1], X_learned[-2]
        else:
            x = np.asarray(start, dtype=np.float64)
            before = x
        before = before if previous is None else np.asarray(previous, dtype=np.float64)
        out = [before, x]
        for _ in range(int(n_steps)):  # inherently sequential: each step needs the previous state
            v = self.dynamics_mean(out[-1][None, :], out[-2][None, :])
            out.append(self.latent.step(out[-1][None, :], v)[0])
        return np.stack(out[1:])
