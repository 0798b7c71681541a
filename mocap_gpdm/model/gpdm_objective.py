"""The GPDM's negative log posterior and its analytic gradient (DESIGN.md §4, seed eq. 30).

For latent states ``X`` (kernel inputs built from parameters ``P`` by a
:class:`~mocap_gpdm.model.latent.LatentSpace`), centred observations ``Y`` (N × D),
per-dimension scales ``w`` and dynamics targets ``V`` (M × m, consecutive states within
each sequence),

    L = D/2 ln|K_Y| + ½ tr(K_Y⁻¹ Y W² Yᵀ) - N Σ ln w
        + λ (m/2 ln|K_X| + ½ tr(K_X⁻¹ V Vᵀ))
        + Σ_sequences ½ ||log dq_first||²
        + Σ ln(free hyperparameters)

with ``K_Y = k_Y(X, X) + σ_Y² I`` over all states, ``K_X = k_X(X_in, X_in) + σ_X² I`` over
the states that have a successor, and ``λ = 1`` (GPDM) or ``D/m`` (balanced B-GPDM,
Wang, Fleet & Hertzmann 2008). The seed paper writes ``|K|`` for ``ln|K|`` and
``|<dq_j, dq_i>|`` for the inner product of the targets; we read it so.

Gradients (R&W eq. 5.9 for both GP terms): with ``W = α αᵀ - c K⁻¹`` (c the number of
output columns, α = K⁻¹ targets), ``∂(ln-likelihood)/∂K = ½ W``, contracted with the
kernel derivatives by :class:`~mocap_gpdm.model.kernels.Gram` — hyperparameters and
latent inputs alike, one Cholesky per kernel matrix per evaluation.

With ``inducing=M`` both GP terms are replaced by the negative of Titsias' collapsed
variational bound with M learned inducing inputs each (:mod:`~mocap_gpdm.model.gp_term`,
:mod:`~mocap_gpdm.model.inducing`): ``O(N M²)`` per evaluation instead of ``O(N³)``.
"""

from __future__ import annotations

import contextlib
import functools
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..heap import reusing_freed_memory
from .gp_term import GPTerm, gp_term, observation_term
from .kernels import Kernel
from .latent import LatentSpace
from .linalg import blas_threads_for
from .missing import ColumnGroup, column_groups
from .term_worker import TermWorker, WorkerError
from .transitions import Pullbacks, Transitions, dynamics_space

__all__ = [
    "GPDMObjective",
    "ObjectiveParts",
    "inducing_points",
    "spread_rows",
]

Array = npt.NDArray[np.float64]
_T = TypeVar("_T")


@dataclass
class ObjectiveParts:
    """The terms of one evaluation (for reports and tests)."""

    observation: float
    dynamics: float
    first_state: float
    hyperprior: float
    observation_jitter: float
    dynamics_jitter: float

    @property
    def total(self) -> float:
        return self.observation + self.dynamics + self.first_state + self.hyperprior


class GPDMObjective:
    """``x ↦ (L(x), ∂L/∂x)`` over one flat vector ``x`` of everything that is learned.

    ``x`` holds, in this order: the latent parameters (N × param_dim, row-major), the
    free log hyperparameters of ``k_Y``, ``log σ_Y²`` (if learned), ``log w`` (D, if
    learned), the free log hyperparameters of ``k_X``, ``log σ_X²`` (if learned).
    Fixed values stay in the objective's attributes.

    Parameters
    ----------
    latent : LatentSpace
    Y : array_like, shape (N, D)
        Centred observations, sequences stacked.
    sequence_starts : sequence of int
        First row of every sequence (starting with 0).
    observation_kernel, dynamics_kernel : Kernel
        On ``latent.kernel_space``; their ``fixed`` hyperparameters are not learned.
    observation_noise, dynamics_noise : float
        σ_Y², σ_X² (initial or fixed values).
    learn_observation_noise, learn_dynamics_noise, learn_scales : bool
    balanced : bool
        Weight the dynamics term by D/m (B-GPDM).
    order : {1, 2}
        First-order dynamics map ``x_t`` to its target; second-order dynamics (Wang et al.
        2008) map ``[x_t, history(x_{t-1}, x_t)]`` (:class:`Transitions`), so the first
        transition of every sequence has no dynamics term and every sequence needs three
        frames.
    mean_last_step : bool
        Give the dynamics GP the prior mean ``last_step(x_{t-1}, x_t)`` (see :class:`Transitions`);
        it, too, leaves out every sequence's first transition.
    inducing : int
        0 (default): the exact GP terms. M > 0: both terms are the negative of Titsias'
        bound (:mod:`~mocap_gpdm.model.gp_term`) with M learned inducing inputs each (at
        most as many as the term has rows): ``x`` then holds, after the latents, the
        observation GP's inducing parameters (M_Y × param_dim, in the latents'
        parametrisation) and the dynamics GP's (M_X × (param_dim + h), h = dof for the
        history part of second-order inputs, else 0).
    observed : array_like of bool, shape (N, D), optional
        Which entries of ``Y`` are observed (default: all). The observation term is then
        the log likelihood of every column's observed rows, one GP term per group of
        columns observed in the same rows (:func:`~mocap_gpdm.model.missing.column_groups`;
        frames missing whole add no group). Unobserved entries of ``Y`` are never read.
    """

    def __init__(
        self,
        latent: LatentSpace,
        Y: npt.ArrayLike,
        sequence_starts,
        observation_kernel: Kernel,
        dynamics_kernel: Kernel,
        *,
        observation_noise: float = 1e-2,
        dynamics_noise: float = 1e-2,
        learn_observation_noise: bool = True,
        learn_dynamics_noise: bool = False,
        learn_scales: bool = True,
        balanced: bool = False,
        order: int = 1,
        mean_last_step: bool = False,
        inducing: int = 0,
        observed: npt.ArrayLike | None = None,
    ) -> None:
        self.latent = latent
        Y = np.asarray(Y, dtype=np.float64)
        if Y.ndim != 2:
            raise InputError(f"Y: expected an (N, D) matrix, got shape {Y.shape}")
        self.N, self.D = Y.shape
        #: Groups of columns observed in the same rows (None: every entry is observed).
        self.groups: list[ColumnGroup] | None = None
        self.n_observed = np.full(self.D, float(self.N))  # observed rows per column
        if observed is not None:
            observed = np.asarray(observed, dtype=bool)
            if observed.shape != Y.shape:
                raise InputError(f"observed: expected a mask of Y's shape {Y.shape}, got {observed.shape}")
            if not observed.any(axis=0).all():
                raise InputError(f"observed: column {int(np.argmin(observed.any(axis=0)))} has no observed entry")
            if not observed.all():
                self.groups = column_groups(observed)
                self.n_observed = observed.sum(axis=0).astype(np.float64)
                Y = np.where(observed, Y, 0.0)  # never read; keeps the products finite
        if not np.all(np.isfinite(Y)):
            raise InputError("Y: expected finite observations (mark missing entries with the observed mask)")
        self.Y = Y
        starts = np.asarray(sorted(set(int(s) for s in sequence_starts)), dtype=np.intp)
        if starts.size == 0 or starts[0] != 0 or starts[-1] >= self.N:
            raise InputError(
                f"sequence_starts: expected increasing starts from 0 below {self.N}, got {list(sequence_starts)}"
            )
        if order not in (1, 2):
            raise InputError(f"order: expected 1 or 2 (first- or second-order dynamics), got {order!r}")
        ends = np.append(starts[1:], self.N)
        needed = 3 if order == 2 or mean_last_step else 2
        if np.any(ends - starts < needed):
            raise InputError(f"every sequence needs at least {needed} frames for these dynamics")
        self.starts = starts
        self.order = int(order)
        self.transitions = Transitions.of(starts, self.N, self.order, bool(mean_last_step))
        for k, name, space in ((observation_kernel, "observation_kernel", latent.kernel_space),
                               (dynamics_kernel, "dynamics_kernel", dynamics_space(latent, order))):  # fmt: skip
            if k.space != space:
                raise InputError(f"{name}: works on {k.space}, but the {latent.name} latent gives {space}")
        self.k_Y, self.k_X = observation_kernel, dynamics_kernel
        self.noise_Y, self.noise_X = float(observation_noise), float(dynamics_noise)
        self.learn_noise_Y, self.learn_noise_X = bool(learn_observation_noise), bool(learn_dynamics_noise)
        self.learn_scales = bool(learn_scales)
        self.scales = np.ones(self.D)
        self.weight = self.D / latent.dof if balanced else 1.0
        if isinstance(inducing, bool) or int(inducing) != inducing or inducing < 0:
            raise InputError(f"inducing: expected a number of inducing inputs ≥ 0 (0: exact), got {inducing!r}")
        self.n_inducing_Y = min(int(inducing), self.N)
        self.n_inducing_X = min(int(inducing), self.transitions.this.size)
        self._history_dim = latent.dof if self.transitions.history else 0
        #: Evaluate the two GP terms side by side (set by GPDM.fit on machines with ≥ 2 cores): the
        #: observation term in a worker process inside :meth:`evaluating`, else on a second thread.
        self.parallel = False
        self._term_worker: TermWorker | None = None

    # ------------------------------------------------------------------ inducing inputs
    @property
    def sparse(self) -> bool:
        """Whether the terms are inducing-point bounds (``inducing > 0``)."""
        return self.n_inducing_Y > 0

    def initial_inducing(self, P: Array) -> tuple[Array, Array]:
        """Inducing parameters from the latents ``P``: spread-out rows of the observation term's
        inputs (M_Y, param_dim) and of the dynamics term's (M_X, param_dim + h).

        The rows are chosen by farthest-point sampling of the kernel inputs
        (:func:`spread_rows`), so that repeated takes of a motion (whose latents nearly
        coincide) do not give nearly equal inducing inputs and a singular ``K_uu``.
        """
        P = np.asarray(P, dtype=np.float64)
        X = self.latent.points(P)
        rows_Y = spread_rows(X, self.n_inducing_Y)
        tr = self.transitions
        X_in, _ = tr.inputs(self.latent, P, X)
        rows_X = spread_rows(X_in, self.n_inducing_X)
        U_X = P[tr.this[rows_X]]
        if tr.history:
            U_X = np.concatenate([U_X, self.latent.history(P[tr.before[rows_X]], U_X)], axis=1)
        return P[rows_Y].copy(), U_X

    def _inducing_X_vjp(self, U_X: Array, g_X: Array) -> Array:
        """Pull a gradient on the dynamics GP's inducing inputs (M_X, dim + h) back to their parameters."""
        pd, d = self.latent.param_dim, self.latent.kernel_space.dim
        g_UX = self.latent.points_vjp(U_X[:, :pd], g_X[:, :d])
        return np.concatenate([g_UX, g_X[:, d:]], axis=1) if self._history_dim else g_UX

    # ------------------------------------------------------------------ layout
    @property
    def n_latent(self) -> int:
        return self.N * self.latent.param_dim

    def sizes(self) -> list[tuple[str, int]]:
        return [
            ("latent", self.n_latent),
            ("inducing_Y", self.n_inducing_Y * self.latent.param_dim),
            ("inducing_X", self.n_inducing_X * (self.latent.param_dim + self._history_dim)),
            ("theta_Y", self.k_Y.n_theta),
            ("log_noise_Y", int(self.learn_noise_Y)),
            ("log_scales", self.D if self.learn_scales else 0),
            ("theta_X", self.k_X.n_theta),
            ("log_noise_X", int(self.learn_noise_X)),
        ]

    def bounds(self, noise_floor: float = 1e-4) -> list[tuple[float | None, float | None]]:
        """L-BFGS-B bounds of ``x``: none on the latents, the kernels' log bounds on their θ,
        ``log noise_floor`` as the lower bound of the log noise variances, ±log 1e3 on log w."""
        n_free = self.n_latent + self.n_inducing_Y * self.latent.param_dim
        n_free += self.n_inducing_X * (self.latent.param_dim + self._history_dim)
        out: list[tuple[float | None, float | None]] = [(None, None)] * n_free
        out += [tuple(b) for b in self.k_Y.bounds]
        out += [(float(np.log(noise_floor)), None)] if self.learn_noise_Y else []
        out += [(-np.log(1e3), np.log(1e3))] * (self.D if self.learn_scales else 0)
        out += [tuple(b) for b in self.k_X.bounds]
        out += [(float(np.log(noise_floor)), None)] if self.learn_noise_X else []
        return out

    def pack(self, P: Array, inducing: tuple[Array, Array] | None = None) -> Array:
        """The flat vector of latent parameters ``P``, the inducing parameters (default:
        :meth:`initial_inducing` of ``P``) and the current hyperparameters."""
        parts = [np.asarray(P, dtype=np.float64).reshape(-1)]
        if self.sparse:
            U_Y, U_X = self.initial_inducing(P) if inducing is None else inducing
            if np.shape(U_Y) != (self.n_inducing_Y, self.latent.param_dim) or np.shape(U_X) != (
                self.n_inducing_X, self.latent.param_dim + self._history_dim):  # fmt: skip
                raise InputError(
                    f"inducing: expected parameters of shapes ({self.n_inducing_Y}, {self.latent.param_dim}) and "
                    f"({self.n_inducing_X}, {self.latent.param_dim + self._history_dim}), got "
                    f"{np.shape(U_Y)} and {np.shape(U_X)}"
                )
            parts += [np.ravel(U_Y), np.ravel(U_X)]
        parts += [self.k_Y.theta]
        parts += [[np.log(self.noise_Y)]] if self.learn_noise_Y else []
        parts += [np.log(self.scales)] if self.learn_scales else []
        parts += [self.k_X.theta]
        parts += [[np.log(self.noise_X)]] if self.learn_noise_X else []
        return np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1) for p in parts])

    def unpack(self, x: Array) -> dict:
        """Split ``x`` into its named parts (views)."""
        out, i = {}, 0
        for name, size in self.sizes():
            out[name] = x[i : i + size]
            i += size
        if i != x.size:
            raise InputError(f"x: expected {i} values, got {x.size}")
        out["latent"] = out["latent"].reshape(self.N, self.latent.param_dim)
        out["inducing_Y"] = out["inducing_Y"].reshape(self.n_inducing_Y, self.latent.param_dim)
        out["inducing_X"] = out["inducing_X"].reshape(self.n_inducing_X, self.latent.param_dim + self._history_dim)
        return out

    def apply(self, x: Array) -> None:
        """Store the hyperparameters of ``x`` in the objective (its kernels, noises, scales)."""
        u = self.unpack(np.asarray(x, dtype=np.float64))
        self.k_Y = self.k_Y.clone_with_theta(u["theta_Y"])
        self.k_X = self.k_X.clone_with_theta(u["theta_X"])
        if self.learn_noise_Y:
            self.noise_Y = float(np.exp(u["log_noise_Y"][0]))
        if self.learn_noise_X:
            self.noise_X = float(np.exp(u["log_noise_X"][0]))
        if self.learn_scales:
            self.scales = np.exp(u["log_scales"])

    # ------------------------------------------------------------------ evaluation
    def __call__(self, x: npt.ArrayLike) -> tuple[float, Array]:
        value, grad, _ = self.evaluate(np.asarray(x, dtype=np.float64))
        return value, grad

    def evaluate(self, x: Array) -> tuple[float, Array, ObjectiveParts]:
        """Value, gradient and the separate terms at ``x``."""
        u = self.unpack(x)
        P = u["latent"]
        k_Y = self.k_Y.clone_with_theta(u["theta_Y"])
        k_X = self.k_X.clone_with_theta(u["theta_X"])
        noise_Y = float(np.exp(u["log_noise_Y"][0])) if self.learn_noise_Y else self.noise_Y
        noise_X = float(np.exp(u["log_noise_X"][0])) if self.learn_noise_X else self.noise_X
        w = np.exp(u["log_scales"]) if self.learn_scales else self.scales
        grads = {name: np.zeros(size) for name, size in self.sizes()}
        Z_Y, Z_X = inducing_points(self.latent, u["inducing_Y"], u["inducing_X"]) if self.sparse else (None, None)
        X = self.latent.points(P)
        tr, lam = self.transitions, self.weight

        def dynamics() -> tuple[GPTerm, Pullbacks]:
            """The dynamics term and what can be pulled back of its gradient before the observation term's is known
            (with inducing inputs, their gradient goes into ``grads`` here too)."""
            X_in, V = tr.inputs(self.latent, P, X)
            dyn = gp_term(k_X, X_in, V, noise_X, Z_X)
            if self.sparse:
                grads["inducing_X"] = self._inducing_X_vjp(u["inducing_X"], lam * dyn.inducing).reshape(-1)
            return dyn, tr.pullbacks(self.latent, P, lam * dyn.inputs, lam * dyn.targets)

        # The two GP terms are independent until their gradients meet on the latents: with
        # `parallel`, the observation term runs in the worker process of `evaluating`, or on a
        # second thread (numpy's products and model._lapack's calls release the GIL there),
        # while this thread does the dynamics term and pulls its gradient back.
        if self.parallel:
            obs, (dyn, pullbacks) = self._observation_term_beside(k_Y, X, w, noise_Y, Z_Y, dynamics)
        else:
            obs = self._observation_term(k_Y, X, self.Y * w, noise_Y, Z_Y)
            dyn, pullbacks = dynamics()

        # observation term: D/2 ln|K_Y| + ½ tr(K_Y⁻¹ Y W² Yᵀ) - N Σ ln w (or its inducing-point bound);
        # with missing entries a sum over the column groups, and each w_d counted once per observed row
        L_obs = obs.value - float(np.sum(self.n_observed * np.log(w)))
        grads["theta_Y"] = obs.theta
        if self.learn_noise_Y:
            grads["log_noise_Y"] = np.array([obs.log_noise])
        if self.learn_scales:
            grads["log_scales"] = obs.target_products - self.n_observed
        gP = pullbacks.apply(self.latent, P, np.array(obs.inputs))  # both terms on the kernel inputs, and the rest
        if self.sparse:
            grads["inducing_Y"] = self.latent.points_vjp(u["inducing_Y"], obs.inducing).reshape(-1)

        # dynamics term: λ (m/2 ln|K_X| + ½ tr(K_X⁻¹ V Vᵀ)) (or its inducing-point bound)
        L_dyn = dyn.value
        grads["theta_X"] = lam * dyn.theta
        if self.learn_noise_X:
            grads["log_noise_X"] = np.array([lam * dyn.log_noise])

        # prior on the first state of every sequence
        L_first = 0.0
        for s in self.starts:
            value, g = self.latent.first_state_penalty(P[s])
            L_first += value
            gP[s] += g

        # improper priors p(θ) ∝ 1/θ on every learned hyperparameter: Σ ln θ = Σ log-values
        L_hyper = 0.0
        for name in ("theta_Y", "log_noise_Y", "theta_X", "log_noise_X"):
            L_hyper += float(np.sum(u[name]))
            grads[name] = grads[name] + 1.0
        grads["latent"] = gP.reshape(-1)

        parts = ObjectiveParts(L_obs, lam * L_dyn, L_first, L_hyper, obs.jitter, dyn.jitter)
        grad = np.concatenate([grads[name].reshape(-1) for name, _ in self.sizes()])
        return parts.total, grad, parts

    def _observation_term(self, k_Y: Kernel, X: Array, Yw: Array, noise: float, Z: Array | None) -> GPTerm:
        return observation_term(k_Y, X, Yw, noise, Z, self.groups)

    @contextlib.contextmanager
    def evaluating(self) -> Iterator[GPDMObjective]:
        """The setting for a run of evaluations (a fit, a benchmark): use as ``with objective.evaluating():``.

        BLAS runs on one thread while the matrices are small or the terms run side by side
        (:func:`~mocap_gpdm.model.linalg.blas_threads_for`), and the C heap keeps the memory
        an evaluation frees for the next one (:func:`~mocap_gpdm.heap.reusing_freed_memory`:
        a sparse fit at N = 1000 ran a fifth faster so); with :attr:`parallel` the
        observation term runs in a worker process (:mod:`~mocap_gpdm.model.term_worker`)
        until the context ends: on a thread while the worker starts (about half a second),
        and where it cannot start or dies (said once, as a ``RuntimeWarning``). Outside the
        context, :attr:`parallel` uses a thread.
        """
        with blas_threads_for(self.N, self.parallel), reusing_freed_memory():
            if not self.parallel:
                yield self
                return
            try:
                self._term_worker = TermWorker(self.Y, self.groups)
            except WorkerError as exc:
                _warn_thread(exc)
            try:
                yield self
            finally:
                self._drop_worker()

    def _observation_term_beside(self, k_Y: Kernel, X: Array, w: Array, noise: float, Z: Array | None,
                                 dynamics: Callable[[], _T]) -> tuple[GPTerm, _T]:  # fmt: skip
        """The observation term in the worker process (or on a thread) while ``dynamics()`` runs here."""
        worker, dyn = self._term_worker, None
        if worker is not None and worker.failure is not None:  # it could not start
            self._drop_worker()
            _warn_thread(worker.failure)
        elif worker is not None and worker.ready:  # while it starts, a thread
            try:
                worker.submit(k_Y, X, w, noise, Z)
                dyn = dynamics()
                return worker.result(), dyn
            except WorkerError as exc:  # the dynamics term, if done, stands
                self._drop_worker()
                _warn_thread(exc)
            except BaseException:
                self._drop_worker()  # a result may be pending: the worker cannot be trusted any more
                raise
        if dyn is not None:  # only the observation term is left
            return self._observation_term(k_Y, X, self.Y * w, noise, Z), dyn
        pending = _worker().submit(self._observation_term, k_Y, X, self.Y * w, noise, Z)
        dyn = dynamics()
        return pending.result(), dyn

    def _drop_worker(self) -> None:
        worker, self._term_worker = self._term_worker, None
        if worker is not None:
            worker.close()


def _warn_thread(exc: Exception) -> None:
    warnings.warn(f"{exc}; the observation term runs on a thread instead", RuntimeWarning, stacklevel=3)


@functools.cache
def _worker() -> ThreadPoolExecutor:
    """The one thread that evaluates the observation term next to the dynamics term."""
    return ThreadPoolExecutor(max_workers=1, thread_name_prefix="mocap-gpdm-term")


def inducing_points(latent: LatentSpace, U_Y: Array, U_X: Array) -> tuple[Array, Array]:
    """Inducing inputs of the observation GP (M_Y, dim) and of the dynamics GP from their parameters.

    ``U_Y`` (M_Y, param_dim) are latent parameters; ``U_X`` (M_X, param_dim + h) are latent
    parameters followed, for second-order dynamics (h = dof), by the free history part.
    """
    pd = latent.param_dim
    Z_X = latent.points(U_X[:, :pd])
    if U_X.shape[1] > pd:
        Z_X = np.concatenate([Z_X, U_X[:, pd:]], axis=1)
    return latent.points(U_Y), Z_X


def spread_rows(points: Array, m: int) -> np.ndarray:
    """``m`` rows of ``points`` (n, dim) chosen by farthest-point sampling, in row order.

    Starts at the row farthest from the mean and adds, one at a time, the row farthest from
    those chosen (Euclidean distance of the coordinates): ``O(n m dim)``, deterministic.
    """
    points = np.asarray(points, dtype=np.float64)
    n = points.shape[0]
    m = min(int(m), n)
    if m == n:
        return np.arange(n)
    chosen = np.empty(m, dtype=np.intp)
    chosen[0] = int(np.argmax(np.sum((points - points.mean(axis=0)) ** 2, axis=1)))
    nearest = np.sum((points - points[chosen[0]]) ** 2, axis=1)  # squared distance to the chosen set
    for i in range(1, m):
        chosen[i] = int(np.argmax(nearest))
        np.minimum(nearest, np.sum((points - points[chosen[i]]) ** 2, axis=1), out=nearest)
    return np.sort(chosen)
