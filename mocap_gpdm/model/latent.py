"""Latent spaces of the GPDM: how latent states are parametrised, become kernel inputs,
and give the dynamics targets, each with its vector-Jacobian product.

=============  =================  ==============  ===================================  =====
latent         parameters/frame   kernel input    dynamics targets (per step)          dof m
=============  =================  ==============  ===================================  =====
``euclidean``  x ∈ R^d            x (d)           next state x_{t+1} (Wang et al.)      d
``so3``        p ∈ R⁴ (any norm)  q = p/|p| (4)   Gibbs vector of q_t* q_{t+1} (eq. 6)  3
``se3``        (p ∈ R⁴, t ∈ R³)   dq(q, t) (8)    (Gibbs vector, t_{t+1} - t_t) (eq. 20) 6
=============  =================  ==============  ===================================  =====

Rotations are optimised as unconstrained 4-vectors and normalised before they reach
a kernel (DESIGN.md §4), so no retraction is needed and q/-q never matter: every
kernel and the inverse of h are blind to the sign. The first-state prior is
``½ ||log dq_1||²`` with the rotation part ``|log q̂|`` = half its angle (canonical
sign) and the translation part ``|t_1|``.

A :class:`LatentSpace` owns everything about itself that the rest of the package needs:
its PCA initialisation (:meth:`~LatentSpace.initial_params`), its default observation and
dynamics kernels (:meth:`~LatentSpace.default_kernels`), its dynamics target, how a state
is shown in a recording (:meth:`~LatentSpace.display`, :attr:`~LatentSpace.view_name`)
and its JSON description (:meth:`~LatentSpace.to_dict`). Spaces are found by name in a
registry (:func:`register_latent`, :func:`make_latent`, :func:`latent_from_dict`): a space
defined in a user's own module and registered there trains, saves, loads and records
like the built-in ones, with no edit anywhere else.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, TypeVar

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..geometry.dual_quaternion import rotation_translation_from_dual_quaternion
from ..geometry.quaternion import _qconj, _qexp, _qmul, rotation_vector_from_quaternion
from .kernels import RBF, Kernel, Linear, make_kernel
from .spaces import Euclidean, Space, UnitDualQuaternions, UnitQuaternions

__all__ = [
    "LatentSpace",
    "LatentDisplay",
    "EuclideanLatent",
    "SO3Latent",
    "SE3Latent",
    "make_latent",
    "latent_from_dict",
    "register_latent",
    "latent_names",
    "LATENT_NAMES",
]

Array = npt.NDArray[np.float64]
#: The built-in latent spaces (the command line's ``--latent`` choices).
LATENT_NAMES = ("euclidean", "so3", "se3")
_SMALL = 1e-8


class LatentDisplay(NamedTuple):
    """How latent states are drawn: a position each and, for rotation latents, an orientation.

    Attributes
    ----------
    positions : ndarray, shape (n, 3)
        Latent units.
    rotations : ndarray, shape (n, 4) or None
        Unit quaternions (w, x, y, z) of the states' frames; None for vector latents.
    """

    positions: Array
    rotations: Array | None


def _pca(Y: Array, k: int) -> tuple[Array, int]:
    """The first ``k`` principal-component scores of ``Y`` (rows centred), zero-padded; and how many exist."""
    Yc = Y - Y.mean(axis=0)
    U, S, _ = np.linalg.svd(Yc, full_matrices=False)
    m = min(k, U.shape[1])
    Z = np.zeros((Y.shape[0], k))
    Z[:, :m] = U[:, :m] * S[:m]
    return Z, m


def _rotation_scores(Y: Array) -> Array:
    """Six PCA scores scaled by one factor so that the first three reach 90° as a rotation vector."""
    Z, _ = _pca(Y, 6)
    radius = float(np.max(np.linalg.norm(Z[:, :3], axis=1)))
    return Z * ((np.pi / 2) / radius if radius > 0 else 0.0)  # one factor: keeps the PCA proportions


def _normalise(p: Array) -> tuple[Array, Array]:
    n = np.sqrt(np.einsum("ij,ij->i", p, p))
    return p / n[:, None], n


def _normalise_vjp(q: Array, n: Array, g: Array) -> Array:
    """Pull back a gradient on q = p/|p| to p: (g - q (q·g)) / |p|."""
    return (g - q * np.einsum("ij,ij->i", q, g)[:, None]) / n[:, None]


def _gibbs(a: Array, b: Array) -> tuple[Array, Array]:
    """Inverse central projection of b at a: v = vec(r)/w(r), r = a* ⊗ b. Returns (v, r)."""
    r = _qmul(_qconj(a), b)
    return r[:, 1:] / r[:, :1], r


def _gibbs_vjp(a: Array, b: Array, r: Array, gv: Array) -> tuple[Array, Array]:
    """Gradients on a and b of Σ gv·v for v = vec(r)/w(r), r = a* ⊗ b."""
    w = r[:, :1]
    gr = np.concatenate([-np.sum(gv * r[:, 1:], axis=1, keepdims=True) / w**2, gv / w], axis=1)
    # r = L(a*) b  →  g_b = L(a*)ᵀ g_r = a ⊗ g_r;   r = R(b) a*  →  g_a = conj(R(b)ᵀ g_r) = b ⊗ g_r*
    return _qmul(b, _qconj(gr)), _qmul(a, gr)


def _log_angle(q: Array) -> tuple[Array, Array]:
    """θ = |log q| ∈ [0, π/2] (half the rotation angle, sign-blind) and ∂(½θ²)/∂q."""
    w = q[:, 0]
    sign = np.where(w < 0.0, -1.0, 1.0)
    w = np.abs(w)
    u = q[:, 1:] * sign[:, None]
    s = np.sqrt(np.sum(u * u, axis=1))
    theta = np.arctan2(s, w)
    # ∂θ/∂w = -s, ∂θ/∂u = w u / s (unit q); θ/s → 1 as s → 0
    ratio = np.where(s < _SMALL, 1.0, theta / np.where(s < _SMALL, 1.0, s))
    grad = np.concatenate([(-theta * s)[:, None], (ratio * w)[:, None] * u], axis=1) * sign[:, None]
    return theta, grad


@dataclass(frozen=True)
class LatentSpace:
    """Base class of the GPDM's latent spaces; see the module docstring.

    A subclass sets ``name`` (its registry name), ``dof`` (m, the dimension of a dynamics
    target) and ``param_dim``, implements the parametrisation (:meth:`points`,
    :meth:`targets`, :meth:`step`, their vector-Jacobian products, the first-state
    penalty) and says what it is for the rest of the package: :meth:`initial_params`,
    :meth:`default_kernels`, :attr:`dynamics_target`, :meth:`display`. Register it with
    :func:`register_latent` to make it loadable from model files.
    """

    name: str = ""
    dof: int = 0
    param_dim: int = 0

    #: What the dynamics GP predicts: ``"next state"`` or ``"velocity"`` (the map h⁻¹, eq. 20).
    dynamics_target = "velocity"
    #: Whether a step's distribution is a projected Gaussian (:meth:`GPDM.step_distribution`).
    projected = False
    #: Whether the dynamics GP's 2σ ball around the next state's drawn position means something.
    position_uncertainty = True
    #: Title of the latent view of a recording.
    view_name = "latent space"
    #: Name of :meth:`default_kernels`' observation kernel (for reports).
    default_kernel_name = ""

    @property
    def kernel_space(self) -> Space:  # pragma: no cover - abstract
        raise NotImplementedError

    def initial_params(self, Y: Array) -> Array:
        """Initial parameters (N, param_dim) from the observations ``Y`` (N, D): a PCA, deterministic."""
        raise NotImplementedError

    def default_kernels(self) -> tuple[Kernel, Kernel]:
        """The observation kernel and the (fixed) dynamics kernel of a GPDM on this space."""
        raise NotImplementedError

    def display(self, X: Array) -> LatentDisplay:
        """Where the states with kernel inputs ``X`` (n, point_dim) are drawn, and their frames."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """JSON description; :func:`latent_from_dict` rebuilds the space from it."""
        return {"name": self.name, "dim": int(self.dof)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LatentSpace:
        """The space of a :meth:`to_dict` description (``name`` already matched)."""
        return cls()

    def points(self, P: Array) -> Array:
        """Kernel inputs of the parameters ``P`` (N, param_dim)."""
        raise NotImplementedError

    def points_vjp(self, P: Array, gX: Array) -> Array:
        """Pull a gradient on the kernel inputs back to the parameters."""
        raise NotImplementedError

    def targets(self, P_prev: Array, P_next: Array) -> Array:
        """Dynamics targets (N-1, dof) of consecutive states."""
        raise NotImplementedError

    def targets_vjp(self, P_prev: Array, P_next: Array, gV: Array) -> tuple[Array, Array]:
        """Gradients on ``P_prev`` and ``P_next`` of ``Σ gV ⊙ targets``."""
        raise NotImplementedError

    def history(self, P_prev: Array, P_this: Array) -> Array:
        """The last step (n, dof) that second-order dynamics see besides the state: by default
        the dynamics target that led to ``P_this`` (the velocity ``h⁻¹(x_{t-1}, x_t)``)."""
        return self.targets(P_prev, P_this)

    def history_vjp(self, P_prev: Array, P_this: Array, gH: Array) -> tuple[Array, Array]:
        """Gradients on ``P_prev`` and ``P_this`` of ``Σ gH ⊙ history``."""
        return self.targets_vjp(P_prev, P_this, gH)

    def last_step(self, P_prev: Array, P_this: Array) -> Array:
        """The dynamics target that repeats the last step (n, dof): the prior mean of the dynamics
        GP with ``mean_last_step``. By default the velocity ``h⁻¹(x_{t-1}, x_t)`` itself."""
        return self.targets(P_prev, P_this)

    def last_step_vjp(self, P_prev: Array, P_this: Array, g: Array) -> tuple[Array, Array]:
        """Gradients on ``P_prev`` and ``P_this`` of ``Σ g ⊙ last_step``."""
        return self.targets_vjp(P_prev, P_this, g)

    def first_state_penalty(self, p: Array) -> tuple[float, Array]:
        """``½ ||log dq_1||²`` of one state's parameters (param_dim,) and its gradient."""
        raise NotImplementedError

    def step(self, X: Array, V: Array) -> Array:
        """The state after dynamics targets ``V`` from kernel inputs ``X`` (the map h, or x' = v)."""
        raise NotImplementedError

    def params_from_points(self, X: Array) -> Array:
        """Parameters whose kernel inputs are ``X``."""
        raise NotImplementedError


@dataclass(frozen=True)
class EuclideanLatent(LatentSpace):
    """R^d latents with next-state dynamics targets, as in Wang, Fleet and Hertzmann."""

    name: str = "euclidean"
    dof: int = 3
    param_dim: int = 3

    dynamics_target = "next state"
    view_name = "latent R^d"
    default_kernel_name = "rbf"

    def __init__(self, dim: int = 3) -> None:
        if isinstance(dim, bool) or int(dim) != dim or dim < 1:
            raise InputError(f"dim: expected a positive latent dimension, got {dim!r}")
        object.__setattr__(self, "name", "euclidean")
        object.__setattr__(self, "dof", int(dim))
        object.__setattr__(self, "param_dim", int(dim))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EuclideanLatent:
        return cls(int(d.get("dim", 3)))

    @property
    def kernel_space(self) -> Space:
        return Euclidean(self.dof)

    def initial_params(self, Y: Array) -> Array:
        """The first ``d`` principal-component scores, scaled to unit spread of the first."""
        Zd, _ = _pca(Y, self.dof)
        return Zd / max(float(np.std(Zd[:, 0])), 1e-12)

    def default_kernels(self) -> tuple[Kernel, Kernel]:
        """RBF observation kernel, RBF + linear dynamics kernel (Wang et al.)."""
        d = self.dof
        dyn = RBF(d, variance=1.0, length_scale=1.0, fixed=("variance", "length_scale")) + Linear(d, 1.0, fixed=True)
        return RBF(d, variance=1.0, length_scale=1.0), dyn

    def display(self, X: Array) -> LatentDisplay:
        """The first three coordinates (zero-padded)."""
        pos = np.zeros((X.shape[0], 3))
        pos[:, : min(3, X.shape[1])] = X[:, :3]
        return LatentDisplay(pos, None)

    def points(self, P: Array) -> Array:
        return P

    def points_vjp(self, P: Array, gX: Array) -> Array:
        return gX

    def targets(self, P_prev: Array, P_next: Array) -> Array:
        return P_next

    def targets_vjp(self, P_prev: Array, P_next: Array, gV: Array) -> tuple[Array, Array]:
        return np.zeros_like(P_prev), gV

    def history(self, P_prev: Array, P_this: Array) -> Array:
        """The last step ``x_t - x_{t-1}`` (with the state, the same information as Wang's ``[x_t, x_{t-1}]``)."""
        return P_this - P_prev

    def history_vjp(self, P_prev: Array, P_this: Array, gH: Array) -> tuple[Array, Array]:
        return -gH, gH.copy()

    def last_step(self, P_prev: Array, P_this: Array) -> Array:
        """The next state at constant velocity, ``2 x_t - x_{t-1}`` (the targets are next states)."""
        return 2.0 * P_this - P_prev

    def last_step_vjp(self, P_prev: Array, P_this: Array, g: Array) -> tuple[Array, Array]:
        return -g, 2.0 * g

    def first_state_penalty(self, p: Array) -> tuple[float, Array]:
        return 0.5 * float(p @ p), p.copy()

    def step(self, X: Array, V: Array) -> Array:
        return V

    def params_from_points(self, X: Array) -> Array:
        return np.array(X, dtype=np.float64)


@dataclass(frozen=True)
class SO3Latent(LatentSpace):
    """Rotation latents (unit quaternions from unconstrained 4-vectors), Gibbs-vector dynamics."""

    name: str = "so3"
    dof: int = 3
    param_dim: int = 4

    projected = True
    position_uncertainty = False  # a rotation vector's ball is not the next state's spread
    view_name = "latent SO(3): rotation vectors"
    default_kernel_name = "chordal"

    @property
    def kernel_space(self) -> Space:
        return UnitQuaternions()

    def initial_params(self, Y: Array) -> Array:
        """The first three PCA scores as a rotation vector, scaled to at most 90°."""
        return _qexp(0.5 * _rotation_scores(Y)[:, :3])

    def default_kernels(self) -> tuple[Kernel, Kernel]:
        """The positive definite chordal kernel for both (DESIGN.md errata 1)."""
        dyn = make_kernel("chordal", variance=1.0, length_scale=1.0, fixed=("variance", "length_scale"))
        return make_kernel("chordal", variance=1.0, length_scale=1.0), dyn

    def display(self, X: Array) -> LatentDisplay:
        """At its rotation vector (radians), with its own frame."""
        return LatentDisplay(rotation_vector_from_quaternion(X), X)

    def points(self, P: Array) -> Array:
        return _normalise(P)[0]

    def points_vjp(self, P: Array, gX: Array) -> Array:
        q, n = _normalise(P)
        return _normalise_vjp(q, n, gX)

    def targets(self, P_prev: Array, P_next: Array) -> Array:
        return _gibbs(_normalise(P_prev)[0], _normalise(P_next)[0])[0]

    def targets_vjp(self, P_prev: Array, P_next: Array, gV: Array) -> tuple[Array, Array]:
        (a, na), (b, nb) = _normalise(P_prev), _normalise(P_next)
        _, r = _gibbs(a, b)
        ga, gb = _gibbs_vjp(a, b, r, gV)
        return _normalise_vjp(a, na, ga), _normalise_vjp(b, nb, gb)

    def first_state_penalty(self, p: Array) -> tuple[float, Array]:
        q, n = _normalise(p[None, :])
        theta, g = _log_angle(q)
        return 0.5 * float(theta[0] ** 2), _normalise_vjp(q, n, g)[0]

    def step(self, X: Array, V: Array) -> Array:
        r = np.concatenate([np.ones((V.shape[0], 1)), V], axis=1)
        return _normalise(_qmul(X, r))[0]

    def params_from_points(self, X: Array) -> Array:
        return np.array(X, dtype=np.float64)


@dataclass(frozen=True)
class SE3Latent(LatentSpace):
    """Rigid-transform latents: (unconstrained 4-vector, translation) per frame; h of eq. 20."""

    name: str = "se3"
    dof: int = 6
    param_dim: int = 7

    projected = True
    view_name = "latent SE(3): translations"
    default_kernel_name = "se3"

    @property
    def kernel_space(self) -> Space:
        return UnitDualQuaternions()

    def initial_params(self, Y: Array) -> Array:
        """PCA scores 1-3 as a rotation vector (at most 90°), 4-6 with the same factor as translation."""
        Z = _rotation_scores(Y)
        return np.concatenate([_qexp(0.5 * Z[:, :3]), Z[:, 3:6]], axis=1)

    def default_kernels(self) -> tuple[Kernel, Kernel]:
        """The positive definite SE(3) kernel (chordal rotation × RBF translation) for both."""
        fixed = ("variance", "rotation_length_scale", "translation_length_scale")
        dyn = make_kernel("se3", variance=1.0, rotation_length_scale=1.0, translation_length_scale=1.0, fixed=fixed)
        return make_kernel("se3"), dyn

    def display(self, X: Array) -> LatentDisplay:
        """At its translation, with its rotation's frame."""
        q, t = rotation_translation_from_dual_quaternion(X)
        return LatentDisplay(t, q)

    @staticmethod
    def _split(P: Array) -> tuple[Array, Array, Array]:
        q, n = _normalise(P[:, :4])
        return q, n, P[:, 4:]

    def points(self, P: Array) -> Array:
        q, _, t = self._split(P)
        tq = np.concatenate([np.zeros((t.shape[0], 1)), t], axis=1)
        return np.concatenate([q, 0.5 * _qmul(tq, q)], axis=1)

    def points_vjp(self, P: Array, gX: Array) -> Array:
        q, n, t = self._split(P)
        g_real, g_dual = gX[:, :4], gX[:, 4:]
        tq = np.concatenate([np.zeros((t.shape[0], 1)), t], axis=1)
        # dual = ½ (0,t) ⊗ q = ½ L(t̃) q = ½ R(q) t̃:
        #   ∂/∂q: ½ L(t̃)ᵀ g = ½ t̃* ⊗ g = -½ t̃ ⊗ g;   ∂/∂t̃: ½ R(q)ᵀ g = ½ g ⊗ q*
        g_q = g_real - 0.5 * _qmul(tq, g_dual)
        g_t = 0.5 * _qmul(g_dual, _qconj(q))[:, 1:]
        return np.concatenate([_normalise_vjp(q, n, g_q), g_t], axis=1)

    def targets(self, P_prev: Array, P_next: Array) -> Array:
        a, _, ta = self._split(P_prev)
        b, _, tb = self._split(P_next)
        return np.concatenate([_gibbs(a, b)[0], tb - ta], axis=1)

    def targets_vjp(self, P_prev: Array, P_next: Array, gV: Array) -> tuple[Array, Array]:
        a, na, _ = self._split(P_prev)
        b, nb, _ = self._split(P_next)
        _, r = _gibbs(a, b)
        ga, gb = _gibbs_vjp(a, b, r, gV[:, :3])
        g_prev = np.concatenate([_normalise_vjp(a, na, ga), -gV[:, 3:]], axis=1)
        g_next = np.concatenate([_normalise_vjp(b, nb, gb), gV[:, 3:]], axis=1)
        return g_prev, g_next

    def first_state_penalty(self, p: Array) -> tuple[float, Array]:
        q, n = _normalise(p[None, :4])
        theta, g = _log_angle(q)
        t = p[4:]
        value = 0.5 * float(theta[0] ** 2 + t @ t)
        return value, np.concatenate([_normalise_vjp(q, n, g)[0], t])

    def step(self, X: Array, V: Array) -> Array:
        q = X[:, :4]
        t = 2.0 * _qmul(X[:, 4:], _qconj(q))[:, 1:]
        r = np.concatenate([np.ones((V.shape[0], 1)), V[:, :3]], axis=1)
        q_next = _normalise(_qmul(q, r))[0]
        return self.points(np.concatenate([q_next, t + V[:, 3:]], axis=1))

    def params_from_points(self, X: Array) -> Array:
        q = X[:, :4]
        t = 2.0 * _qmul(X[:, 4:], _qconj(q))[:, 1:]
        return np.concatenate([q, t], axis=1)


_REGISTRY: dict[str, type[LatentSpace]] = {}
_L = TypeVar("_L", bound=type[LatentSpace])


def register_latent(cls: _L) -> _L:
    """Register a :class:`LatentSpace` subclass under its ``name`` (usable as a class decorator).

    The class must be constructible without arguments (its name is read from an
    instance) and rebuild itself with :meth:`LatentSpace.from_dict`. Registering a name
    again replaces the earlier class (e.g. when a module is reloaded).
    """
    if not (isinstance(cls, type) and issubclass(cls, LatentSpace)):
        raise InputError(f"register_latent: expected a LatentSpace subclass, got {cls!r}")
    name = cls().name
    if not isinstance(name, str) or not name:
        raise InputError(f"register_latent: {cls.__name__} has no name")
    _REGISTRY[name] = cls
    return cls


def latent_names() -> tuple[str, ...]:
    """Names of the registered latent spaces (the built-in ones first)."""
    return tuple(_REGISTRY)


def latent_from_dict(d: dict[str, Any]) -> LatentSpace:
    """The latent space of a :meth:`LatentSpace.to_dict` description, found by name in the registry."""
    if not isinstance(d, dict) or not isinstance(d.get("name"), str):
        raise InputError(f"latent: expected a description with a name, got {d!r}")
    cls = _REGISTRY.get(d["name"])
    if cls is None:
        raise InputError(
            f"latent: no latent space named {d['name']!r} is registered (known: {', '.join(_REGISTRY)}); "
            "import the module that registers it first"
        )
    return cls.from_dict(d)


def make_latent(name: str, dim: int = 3) -> LatentSpace:
    """A registered latent space by name: ``"euclidean"`` (R^dim), ``"so3"``, ``"se3"`` or a user's."""
    if name not in _REGISTRY:
        raise InputError(f"latent: expected one of {latent_names()}, got {name!r}")
    return latent_from_dict({"name": name, "dim": dim})


for _cls in (EuclideanLatent, SO3Latent, SE3Latent):
    register_latent(_cls)
