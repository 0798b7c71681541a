"""Exact Gaussian process regression with several outputs and type-II maximum likelihood.

The algorithm is Rasmussen & Williams (2006), *Gaussian Processes for Machine
Learning*, Algorithm 2.1 for prediction and the log marginal likelihood, with the
gradient of eq. 5.9,

    ∂/∂θ_p log p(Y | X, θ) = ½ Σ_ij W_ij ∂K_ij/∂θ_p,    W = α αᵀ - m K_y⁻¹,

for m outputs sharing the kernel (α = K_y⁻¹ Y, n × m). The contraction with ``W`` is
left to the kernel (:meth:`Gram.theta_gradient`), so no n×n matrix is formed per
hyperparameter: an evaluation costs one Cholesky factorisation, one inverse from it,
and a few n×n element-wise products, and works for n = 8000 on a 24 GB machine.

With ``per_output=True`` each output gets its own kernel and noise (m independent
GPs); with the default ``per_output=False`` all outputs share them.
"""

from __future__ import annotations

import copy
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from ..errors import InputError
from .conditioning import ConditionedGP
from .kernels import Kernel
from .linalg import KernelMatrixError, blas_threads_for, min_eigenvalue

__all__ = ["GaussianProcess", "FitReport"]


@dataclass
class FitReport:
    """What a fit did: optimum, iterations, jitter and definiteness of the kernel matrix.

    Attributes
    ----------
    log_marginal_likelihood : float
    theta : ndarray
        Optimal log hyperparameters (kernel θ, then log noise variance).
    n_iterations : int
        L-BFGS-B iterations of the best restart.
    n_evaluations : int
        Objective evaluations over all restarts.
    converged : bool
        Whether the best restart met L-BFGS-B's convergence test.
    message : str
    seconds : float
    jitter : float
        Diagonal jitter the factorisation at the optimum needed (0 when none).
    min_eig : float or None
        Smallest eigenvalue of the noise-free Gram matrix at the optimum (computed
        when ``check_definiteness`` is set or jitter was needed).
    restarts : list of float
        Final log marginal likelihood of every start.
    """

    log_marginal_likelihood: float = float("nan")
    theta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_iterations: int = 0
    n_evaluations: int = 0
    converged: bool = False
    message: str = ""
    seconds: float = 0.0
    jitter: float = 0.0
    min_eig: float | None = None
    restarts: list[float] = field(default_factory=list)


class GaussianProcess:
    """GP regression ``y = f(x) + ε``, ``f ~ GP(0, k)``, ``ε ~ N(0, σ_n² I)``, for (n, m) targets.

    Parameters
    ----------
    kernel : Kernel
        Covariance function (its hyperparameters are the initial values of a fit).
    noise_variance : float
        Initial (or fixed) σ_n², in squared target units (after normalisation).
    noise_bounds : tuple of float
        Bounds of σ_n² during fitting.
    optimize_noise : bool
        Learn σ_n² with the kernel hyperparameters.
    per_output : bool
        One kernel and noise per output column instead of shared ones.
    normalize_y : bool
        Subtract each output's mean and divide by its standard deviation before fitting.
    n_restarts : int
        Extra L-BFGS-B starts, drawn uniformly within ±2 (in log) of the initial θ.
    max_iter : int
        L-BFGS-B iteration cap per start.
    seed : int
        Seed of the restart draws.
    check_definiteness : bool
        Compute the smallest eigenvalue of the noise-free Gram matrix after fitting.

    Attributes
    ----------
    kernel_, noise_variance_ : Kernel, float
        The fitted hyperparameters (the constructor's ``kernel`` and ``noise_variance``
        are kept as given, as in scikit-learn).
    posterior_ : ConditionedGP
        The GP conditioned on the (normalised) training targets.
    outputs_ : list of GaussianProcess or None
        The per-output fits.
    report_ : FitReport
    """

    def __init__(
        self,
        kernel: Kernel,
        noise_variance: float = 1e-2,
        noise_bounds: tuple[float, float] = (1e-8, 1e2),
        optimize_noise: bool = True,
        per_output: bool = False,
        normalize_y: bool = True,
        n_restarts: int = 0,
        max_iter: int = 200,
        seed: int = 0,
        check_definiteness: bool = False,
    ) -> None:
        if not isinstance(kernel, Kernel):
            raise TypeError(f"kernel: expected a Kernel, got {type(kernel).__name__}")
        if not (noise_variance > 0 and np.isfinite(noise_variance)):
            raise InputError(f"noise_variance: expected a positive number, got {noise_variance!r}")
        if not 0 < noise_bounds[0] < noise_bounds[1]:
            raise InputError(f"noise_bounds: expected 0 < low < high, got {noise_bounds}")
        self.kernel = kernel
        self.noise_variance = float(noise_variance)
        self.noise_bounds = (float(noise_bounds[0]), float(noise_bounds[1]))
        self.optimize_noise = bool(optimize_noise)
        self.per_output = bool(per_output)
        self.normalize_y = bool(normalize_y)
        self.n_restarts = int(n_restarts)
        self.max_iter = int(max_iter)
        self.seed = int(seed)
        self.check_definiteness = bool(check_definiteness)
        self._fitted = False

    # ------------------------------------------------------------------ helpers
    @property
    def theta(self) -> np.ndarray:
        """Log hyperparameters: kernel θ, then log σ_n² if it is optimised; the fitted ones after :meth:`fit`.

        The constructor's ``kernel`` and ``noise_variance`` are never changed by a fit
        (as in scikit-learn): the fitted values are ``kernel_`` and ``noise_variance_``.
        """
        fitted = getattr(self, "kernel_", None) is not None
        kernel, noise = (self.kernel_, self.noise_variance_) if fitted else (self.kernel, self.noise_variance)
        return self._theta_of(kernel, noise)

    def _theta_of(self, kernel: Kernel, noise: float) -> np.ndarray:
        extra = [np.log(noise)] if self.optimize_noise else []
        return np.concatenate([kernel.theta, extra])

    def set_theta(self, theta: npt.ArrayLike) -> None:
        """Set the hyperparameters a fit starts from (kernel θ, then log σ_n² if optimised), e.g. a warm start.

        This changes ``kernel`` and ``noise_variance`` (what the next :meth:`fit` starts
        from, or conditions on with ``optimize=False``).
        """
        theta = np.asarray(theta, dtype=np.float64).reshape(-1)
        n = self._theta_of(self.kernel, self.noise_variance).size
        if theta.size != n:
            raise InputError(f"theta: expected {n} values, got {theta.size}")
        self.kernel, self.noise_variance = self._with_theta(theta)

    @property
    def bounds(self) -> np.ndarray:
        b = self.kernel.bounds
        if self.optimize_noise:
            b = np.vstack([b, np.log(self.noise_bounds)])
        return b

    def _with_theta(self, theta: np.ndarray) -> tuple[Kernel, float]:
        nk = self.kernel.n_theta
        kernel = self.kernel.clone_with_theta(theta[:nk])
        noise = float(np.exp(theta[nk])) if self.optimize_noise else self.noise_variance
        return kernel, noise

    def _prepare_xy(self, X: npt.ArrayLike, Y: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        X = self.kernel.space.check(X, "X")
        Y = np.asarray(Y, dtype=np.float64)
        if Y.ndim == 1:
            Y = Y[:, None]
        if Y.ndim != 2 or Y.shape[0] != X.shape[0]:
            raise InputError(f"Y: expected shape ({X.shape[0]}, m) to match X, got {Y.shape}")
        if not np.all(np.isfinite(Y)):
            raise InputError("Y: expected finite targets")
        if X.shape[0] < 2:
            raise InputError(f"X: need at least two training points, got {X.shape[0]}")
        return X, Y

    # ------------------------------------------------------------------ objective
    def _nlml(self, theta: np.ndarray, X: np.ndarray, Y: np.ndarray, eval_gradient: bool = True):
        """Negative log marginal likelihood (and gradient) of normalised targets Y."""
        kernel, noise = self._with_theta(theta)
        gram = kernel._gram(X)
        gp = ConditionedGP(gram.K, Y, noise, warn=False)  # R&W Alg. 2.1 lines 2-3
        lml = gp.log_marginal_likelihood()  # line 8
        if not eval_gradient:
            return -lml
        W = gp.gradient_weights()  # eq. 5.9: W = α αᵀ - m K_y⁻¹ (summed over the m outputs)
        grad = 0.5 * gram.theta_gradient(W)
        if self.optimize_noise:
            grad = np.concatenate([grad, [0.5 * noise * np.trace(W)]])
        return -lml, -grad

    def log_marginal_likelihood(self, theta: npt.ArrayLike | None = None, eval_gradient: bool = False):
        """Log marginal likelihood of the training data (normalised as in the fit).

        Parameters
        ----------
        theta : array_like, optional
            Log hyperparameters (kernel θ, then log σ_n²); default: the fitted ones.
        eval_gradient : bool
            Also return the gradient with respect to ``theta``.
        """
        self._check_fitted()
        if self.per_output:
            raise InputError("log_marginal_likelihood of a per-output GP: call it on each of .outputs_")
        theta = self.theta if theta is None else np.asarray(theta, dtype=np.float64)
        out = self._nlml(theta, self.X_train_, self._Yn, eval_gradient)
        return (-out[0], -out[1]) if eval_gradient else -out

    # ------------------------------------------------------------------ fitting
    def fit(
        self, X: npt.ArrayLike, Y: npt.ArrayLike, *, optimize: bool = True, initial_theta: npt.ArrayLike | None = None
    ) -> GaussianProcess:
        """Fit hyperparameters by maximising the log marginal likelihood, then condition on the data.

        Parameters
        ----------
        X : array_like, shape (n, dim)
            Training inputs, points of ``kernel.space``.
        Y : array_like, shape (n,) or (n, m)
            Training targets.
        optimize : bool
            False keeps the current hyperparameters (only conditions on the data).
        initial_theta : array_like, shape (n_theta,) or (m, n_theta), optional
            Starting log hyperparameters (see :attr:`theta`); one row per output for a
            per-output fit (a single row is used for every output).

        Returns
        -------
        self
        """
        X, Y = self._prepare_xy(X, Y)
        starts = None if initial_theta is None else np.atleast_2d(np.asarray(initial_theta, dtype=np.float64))
        if self.per_output and Y.shape[1] > 1:
            if starts is not None and starts.shape[0] not in (1, Y.shape[1]):
                raise InputError(f"initial_theta: expected 1 or {Y.shape[1]} rows, got {starts.shape[0]}")
            self.outputs_ = []
            for j in range(Y.shape[1]):
                gp = copy.deepcopy(self)
                gp.per_output = False
                gp.seed = self.seed + j
                start = None if starts is None else starts[min(j, starts.shape[0] - 1)]
                self.outputs_.append(gp.fit(X, Y[:, j], optimize=optimize, initial_theta=start))
            self.X_train_ = X
            self._fitted = True
            self.report_ = FitReport(
                log_marginal_likelihood=float(sum(g.report_.log_marginal_likelihood for g in self.outputs_)),
                n_iterations=int(sum(g.report_.n_iterations for g in self.outputs_)),
                n_evaluations=int(sum(g.report_.n_evaluations for g in self.outputs_)),
                converged=all(g.report_.converged for g in self.outputs_),
                seconds=float(sum(g.report_.seconds for g in self.outputs_)),
                jitter=max(g.report_.jitter for g in self.outputs_),
                min_eig=_min_or_none([g.report_.min_eig for g in self.outputs_]),
                message="per-output fit",
            )
            return self
        self.outputs_ = None
        theta0 = self._theta_of(self.kernel, self.noise_variance)
        if starts is not None:
            theta0 = starts.mean(axis=0)
            n_theta = self._theta_of(self.kernel, self.noise_variance).size
            if theta0.size != n_theta:
                raise InputError(f"initial_theta: expected {n_theta} values per row, got {theta0.size}")
        start = time.perf_counter()
        self._y_mean = Y.mean(axis=0) if self.normalize_y else np.zeros(Y.shape[1])
        std = Y.std(axis=0) if self.normalize_y else np.ones(Y.shape[1])
        self._y_std = np.where(std > 0, std, 1.0)
        Yn = (Y - self._y_mean) / self._y_std
        report = FitReport()
        with blas_threads_for(X.shape[0]):
            if optimize and theta0.size:
                report = self._optimize(X, Yn, theta0)
                self.kernel_, self.noise_variance_ = self._with_theta(report.theta)
            elif starts is not None:
                self.kernel_, self.noise_variance_ = self._with_theta(theta0)
            else:  # exactly the constructor's values (exp(log x) need not be x)
                self.kernel_, self.noise_variance_ = copy.deepcopy(self.kernel), self.noise_variance
            self._condition(X, Yn)
        report.theta = self.theta
        # from the factor _condition just computed, not a second factorisation (R&W Alg. 2.1 line 8)
        report.log_marginal_likelihood = self.posterior_.log_marginal_likelihood()
        report.jitter = self.posterior_.jitter
        if self.check_definiteness or self.posterior_.jitter > 0:
            report.min_eig = min_eigenvalue(self.kernel_._gram(X).K)
        report.seconds = time.perf_counter() - start
        self.report_ = report
        return self

    def _optimize(self, X: np.ndarray, Yn: np.ndarray, theta_start: np.ndarray) -> FitReport:
        bounds = self.bounds
        theta0 = np.clip(theta_start, bounds[:, 0], bounds[:, 1])
        rng = np.random.default_rng(self.seed)
        starts = [theta0] + [
            np.clip(theta0 + rng.uniform(-2.0, 2.0, theta0.size), bounds[:, 0], bounds[:, 1])
            for _ in range(self.n_restarts)
        ]
        best, finals, n_eval = None, [], 0

        def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
            # An indefinite kernel matrix (the paper's kernels) is a point the optimiser
            # must not go to: a huge value sends the line search back (as sklearn's -inf).
            try:
                return self._nlml(theta, X, Yn)
            except KernelMatrixError:
                return 1e25, np.zeros_like(theta)

        for theta_start in starts:
            try:
                res = minimize(
                    objective, theta_start, jac=True, method="L-BFGS-B", bounds=bounds,
                    options={"maxiter": self.max_iter},
                )  # fmt: skip
            except np.linalg.LinAlgError as exc:
                warnings.warn(f"a GP restart failed: {exc}", RuntimeWarning, stacklevel=3)
                continue
            n_eval += int(res.nfev)
            finals.append(float(-res.fun))
            if res.fun >= 1e25:
                continue
            if best is None or res.fun < best.fun:
                best = res
        if best is None:
            start = dict(
                zip(self.kernel.theta_names, np.exp(theta0[: self.kernel.n_theta]).round(6).tolist(), strict=True)
            )
            raise KernelMatrixError(
                "every GP start gave a kernel matrix that cannot be factorised; the initial hyperparameters "
                f"{start} (noise "
                f"{np.exp(theta0[-1]) if self.optimize_noise else self.noise_variance:.3g}) make it indefinite: "
                "start from shorter length scales or more noise, "
                "or use a positive definite kernel"
            )
        return FitReport(
            theta=np.asarray(best.x), n_iterations=int(best.nit), n_evaluations=n_eval, converged=bool(best.success),
            message=str(best.message), restarts=finals,
        )  # fmt: skip

    def _condition(self, X: np.ndarray, Yn: np.ndarray) -> None:
        self.posterior_ = ConditionedGP(self.kernel_._gram(X).K, Yn, self.noise_variance_)
        self.X_train_, self._Yn = X, Yn
        self._fitted = True

    # ------------------------------------------------------------------ prediction
    def predict(self, X: npt.ArrayLike, return_var: bool = False):
        """Predictive mean (and variance of f, without noise) at ``X``.

        Parameters
        ----------
        X : array_like, shape (k, dim)
        return_var : bool

        Returns
        -------
        mean : ndarray, shape (k, m)
        var : ndarray, shape (k, m), only with ``return_var``
            Predictive variance of the latent function per output, in target units².
        """
        self._check_fitted()
        if self.outputs_:
            parts = [g.predict(X, return_var) for g in self.outputs_]
            if return_var:
                return np.hstack([p[0] for p in parts]), np.hstack([p[1] for p in parts])
            return np.hstack(parts)
        X = self.kernel_.space.check(X, "X")
        post = self.posterior_
        mean = np.empty((X.shape[0], post.m))
        var = np.empty(X.shape[0]) if return_var else None
        for s in range(0, X.shape[0], 2048):  # bounded memory for large test sets
            Ks = self.kernel_._cross(X[s : s + 2048], self.X_train_)
            mean[s : s + 2048] = post.mean(Ks)  # R&W Alg. 2.1 line 4
            if return_var:
                var[s : s + 2048] = post.variance(Ks, self.kernel_._diag(X[s : s + 2048]))  # lines 5-6
        mean = mean * self._y_std + self._y_mean
        if not return_var:
            return mean
        return mean, var[:, None] * self._y_std**2

    def _check_fitted(self) -> None:
        if not self._fitted:
            raise RuntimeError("this GaussianProcess is not fitted yet: call fit(X, Y) first")


def _min_or_none(values: list[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return min(vals) if vals else None
