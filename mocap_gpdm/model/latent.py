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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..geometry.quaternion import _qconj, _qmul
from .spaces import Euclidean, Space, UnitDualQuaternions, UnitQuaternions

__all__ = ["LatentSpace", "EuclideanLatent", "SO3Latent", "SE3Latent", "make_latent", "LATENT_NAMES"]

Array = npt.NDArray[np.float64]
LATENT_NAMES = ("euclidean", "so3", "se3")
_SMALL = 1e-8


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
    """Base class; see the module docstring for the three spaces."""

    name: str = ""
    dof: int = 0
    param_dim: int = 0

    @property
    def kernel_space(self) -> Space:  # pragma: no cover - abstract
        raise NotImplementedError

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

    def __init__(self, dim: int = 3) -> None:
        object.__setattr__(self, "name", "euclidean")
        object.__setattr__(self, "dof", int(dim))
        object.__setattr__(self, "param_dim", int(dim))

    @property
    def kernel_space(self) -> Space:
        return Euclidean(self.dof)

    def points(self, P: Array) -> Array:
        return P

    def points_vjp(self, P: Array, gX: Array) -> Array:
        return gX

    def targets(self, P_prev: Array, P_next: Array) -> Array:
        return P_next

    def targets_vjp(self, P_prev: Array, P_next: Array, gV: Array) -> tuple[Array, Array]:
        return np.zeros_like(P_prev), gV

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

    @property
    def kernel_space(self) -> Space:
        return UnitQuaternions()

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

    @property
    def kernel_space(self) -> Space:
        return UnitDualQuaternions()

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


def make_latent(name: str, dim: int = 3) -> LatentSpace:
    """``"euclidean"`` (R^dim), ``"so3"`` or ``"se3"``."""
    if name == "euclidean":
        return EuclideanLatent(dim)
    if name == "so3":
        return SO3Latent()
    if name == "se3":
        return SE3Latent()
    raise InputError(f"latent: expected one of {LATENT_NAMES}, got {name!r}")
