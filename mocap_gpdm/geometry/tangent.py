"""Tangent spaces of S3 and SE(3): basis, central projection, the map h, projected Gaussians.

Conventions (DESIGN.md §4): at a unit quaternion ``q`` (w, x, y, z) the tangent
basis ``B(q)`` is the 4×3 matrix with orthonormal columns ``q ⊗ (0, e_i)``,
spanning ``q⊥``. The central (gnomonic) projection of seed eq. 6 is
``Π_q(v) = (q + B v) / |q + B v| = q ⊗ (1, v) / sqrt(1 + |v|²)``, i.e. ``q``
followed by the rotation of angle ``2 atan|v|`` about ``v`` (``v`` is a Gibbs
vector). Its image is the open hemisphere ``<q, p> > 0``, which covers every
rotation except those at angle π from ``q``. The map ``h`` of seed eq. 20 moves a
dual quaternion by a velocity ``v = (v_rot, v_tra) ∈ R⁶``: rotation by ``Π``,
translation additively, ``t' = t + v_tra``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ._blocked import blockwise
from ._validation import check_array, check_dual_quaternion, check_quaternion
from .dual_quaternion import _from_rt, _translation
from .quaternion import _qconj, _qmul

__all__ = [
    "tangent_basis",
    "central_projection",
    "central_projection_inverse",
    "dual_quaternion_from_velocity",
    "velocity_from_dual_quaternions",
    "ProjectedGaussian",
]

Array = npt.NDArray[np.float64]

#: ``|<q, p>|`` below this puts ``p`` on the boundary of the chart at ``q``
#: (relative rotation angle π), where the inverse central projection is infinite.
_CHART_EDGE = 1e-12


# --------------------------------------------------------------------------- #
# private kernels                                                              #
# --------------------------------------------------------------------------- #
def _basis(q: Array) -> Array:
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    B = np.empty(q.shape[:-1] + (4, 3))
    # columns q ⊗ (0, e_x), q ⊗ (0, e_y), q ⊗ (0, e_z)
    B[..., :, 0] = np.stack([-x, w, z, -y], axis=-1)
    B[..., :, 1] = np.stack([-y, -z, w, x], axis=-1)
    B[..., :, 2] = np.stack([-z, y, -x, w], axis=-1)
    return B


def _project(q: Array, v: Array) -> Array:
    """Π_q(v) = q ⊗ (1, v) / sqrt(1 + |v|²)."""
    r = np.empty(v.shape[:-1] + (4,))
    r[..., 0] = 1.0
    r[..., 1:] = v
    r /= np.sqrt(1.0 + np.sum(v * v, axis=-1, keepdims=True))
    return _qmul(q, r)


def _project_inverse(q: Array, p: Array) -> Array:
    """v = Bᵀ p / <q, p> = vec(q* ⊗ p) / w(q* ⊗ p); the sign of p cancels."""
    r = _qmul(_qconj(q), p)
    return r[..., 1:] / r[..., :1]


def _h(dq: Array, v: Array) -> Array:
    q = _project(dq[..., :4], v[..., :3])
    t = _translation(dq) + v[..., 3:]
    return _from_rt(q, t)


def _h_inverse(dq: Array, dq_next: Array) -> Array:
    v_rot = _project_inverse(dq[..., :4], dq_next[..., :4])
    v_tra = _translation(dq_next) - _translation(dq)
    return np.concatenate([v_rot, v_tra], axis=-1)


def _check_in_chart(q: Array, p: Array, name: str) -> None:
    dot = np.abs(np.sum(q * p, axis=-1))
    if np.any(dot < _CHART_EDGE):
        n = int(np.count_nonzero(dot < _CHART_EDGE))
        raise InputError(
            f"{name}: {n} rotation(s) lie at angle π from the chart centre (<q, p> = 0), "
            "where the central projection is undefined"
        )


# --------------------------------------------------------------------------- #
# public API                                                                   #
# --------------------------------------------------------------------------- #
def tangent_basis(q: npt.ArrayLike) -> Array:
    """Orthonormal basis ``B(q)`` of the tangent space ``q⊥`` of S3.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z).

    Returns
    -------
    B : ndarray, shape (..., 4, 3)
        Columns ``q ⊗ (0, e_x)``, ``q ⊗ (0, e_y)``, ``q ⊗ (0, e_z)``:
        ``BᵀB = I₃`` and ``Bᵀq = 0``.
    """
    return _basis(check_quaternion(q))


def central_projection(q: npt.ArrayLike, v: npt.ArrayLike) -> Array:
    """Central projection ``Π_q(v) = (q + B v) / |q + B v|`` (seed eq. 6).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z), the tangent points.
    v : array_like, shape (..., 3)
        Tangent vectors in the basis ``B(q)``; leading axes broadcast.

    Returns
    -------
    p : ndarray, shape (..., 4)
        Unit quaternions with ``<q, p> > 0``; ``p = q ⊗ r(v)`` with ``r(v)`` the
        rotation by ``2 atan|v|`` about ``v``.
    """
    return blockwise(_project, (check_quaternion(q), check_array(v, 3, "v", what="tangent vector")), (1, 1), (4,))


def central_projection_inverse(q: npt.ArrayLike, p: npt.ArrayLike) -> Array:
    """Inverse central projection ``v = Bᵀ p / <q, p>``, with ``p`` sign-aligned to ``q``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z), the tangent points.
    p : array_like, shape (..., 4)
        Unit quaternions; ``p`` and ``-p`` give the same result.

    Returns
    -------
    v : ndarray, shape (..., 3)

    Raises
    ------
    ValueError
        If some ``p`` is orthogonal to its ``q`` (relative rotation angle π).
    """
    q = check_quaternion(q, "q")
    p = check_quaternion(p, "p")
    _check_in_chart(q, p, "p")
    return blockwise(_project_inverse, (q, p), (1, 1), (3,))


def dual_quaternion_from_velocity(dq: npt.ArrayLike, v: npt.ArrayLike) -> Array:
    """The map ``h_dq(v)`` of seed eq. 20: the state after a latent velocity step.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Unit dual quaternions (real wxyz, dual wxyz), the current states.
    v : array_like, shape (..., 6)
        Velocities ``(v_rot, v_tra)``: ``v_rot`` in the tangent basis ``B(q)``
        (Gibbs vector of the rotation step), ``v_tra`` added to the translation.

    Returns
    -------
    dq_next : ndarray, shape (..., 8)
        Rotation ``Π_q(v_rot)``, translation ``t + v_tra``.
    """
    return blockwise(
        _h, (check_dual_quaternion(dq), check_array(v, 6, "v", what="velocity (v_rot, v_tra)")), (1, 1), (8,)
    )


def velocity_from_dual_quaternions(dq: npt.ArrayLike, dq_next: npt.ArrayLike) -> Array:
    """Inverse of ``h``: the velocity that takes ``dq`` to ``dq_next``.

    For a trajectory ``dq`` of shape (T, 8), ``velocity_from_dual_quaternions(dq[:-1],
    dq[1:])`` gives the (T-1, 6) latent velocities of the GPDM's dynamics.

    Parameters
    ----------
    dq, dq_next : array_like, shape (..., 8)
        Unit dual quaternions (real wxyz, dual wxyz); signs do not matter.

    Returns
    -------
    v : ndarray, shape (..., 6)
        ``(v_rot, v_tra)`` with ``v_rot = Π⁻¹_q(q_next)`` and ``v_tra = t_next - t``.

    Raises
    ------
    ValueError
        If a rotation step is by angle π (outside the chart).
    """
    a = check_dual_quaternion(dq, "dq")
    b = check_dual_quaternion(dq_next, "dq_next")
    _check_in_chart(a[..., :4], b[..., :4], "dq_next")
    return blockwise(_h_inverse, (a, b), (1, 1), (6,))


@dataclass(frozen=True)
class ProjectedGaussian:
    """A Gaussian in the tangent space at ``base``, pushed through ``Π`` (or ``h``).

    With ``base`` a unit quaternion (shape (..., 4)) and a 3-D Gaussian, the
    distribution lives on rotations ``S3/±1``; with ``base`` a unit dual
    quaternion (shape (..., 8)) and a 6-D Gaussian over ``(v_rot, v_tra)`` it
    lives on SE(3) through ``h``. The density with respect to the surface measure
    of S3 (restricted to one hemisphere, total mass π²) times Lebesgue measure on
    R³ is ``N(v; mean, cov) · (1 + |v_rot|²)²`` at ``v = Π⁻¹(x)``: the Jacobian of
    the gnomonic projection of S3 is ``(1 + |v|²)⁻²``.

    Parameters
    ----------
    base : array_like, shape (..., 4) or (..., 8)
        Unit quaternions or unit dual quaternions, the tangent points.
    mean : array_like, shape (..., 3) or (..., 6)
        Tangent-space means.
    cov : array_like, shape (..., 3, 3) or (..., 6, 6)
        Symmetric positive definite tangent-space covariances.
    """

    base: Array
    mean: Array
    cov: Array

    def __post_init__(self) -> None:
        base = np.asarray(self.base, dtype=np.float64)
        if base.ndim and base.shape[-1] == 8:
            base, k = check_dual_quaternion(base, "base"), 6
        else:
            base, k = check_quaternion(base, "base"), 3
        mean = check_array(self.mean, k, "mean", what=f"{k}-D tangent mean")
        cov = check_array(self.cov, (k, k), "cov", what=f"{k}×{k} covariance")
        if not np.allclose(cov, np.swapaxes(cov, -1, -2), rtol=1e-10, atol=1e-12):
            raise InputError("cov: expected symmetric covariance matrices")
        try:
            chol = np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            min_eig = float(np.min(np.linalg.eigvalsh(cov)))
            raise InputError(
                f"cov: expected positive definite covariances, smallest eigenvalue {min_eig:.3g}"
            ) from None
        object.__setattr__(self, "base", base)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)
        object.__setattr__(self, "_chol", chol)

    @property
    def on_se3(self) -> bool:
        """True when the distribution is on SE(3) (dual quaternion base)."""
        return self.base.shape[-1] == 8

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Broadcast leading shape of ``base``, ``mean`` and ``cov``."""
        return np.broadcast_shapes(self.base.shape[:-1], self.mean.shape[:-1], self.cov.shape[:-2])

    def sample_tangent(self, rng: np.random.Generator, n: int) -> Array:
        """Draw tangent vectors ``v ~ N(mean, cov)``.

        Returns
        -------
        v : ndarray, shape (n, *batch_shape, k)
        """
        k = self.mean.shape[-1]
        z = rng.standard_normal((n,) + self.batch_shape + (k,))
        return self.mean + np.einsum("...ij,...j->...i", self._chol, z)

    def sample(self, rng: np.random.Generator, n: int) -> Array:
        """Draw points on S3 (or SE(3)).

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of randomness.
        n : int
            Number of samples.

        Returns
        -------
        x : ndarray, shape (n, *batch_shape, 4) or (n, *batch_shape, 8)
            Unit quaternions in the hemisphere of ``base`` (or unit dual quaternions).
        """
        if not isinstance(n, (int, np.integer)) or n < 0:
            raise InputError(f"n: expected a non-negative integer, got {n!r}")
        v = self.sample_tangent(rng, int(n))
        return _h(self.base, v) if self.on_se3 else _project(self.base, v)

    def logpdf(self, x: npt.ArrayLike) -> Array:
        """Log-density on ``S3/±1`` (× R³ on SE(3)); the sign of ``x`` does not matter.

        Parameters
        ----------
        x : array_like, shape (..., 4) or (..., 8)
            Unit quaternions (or unit dual quaternions); leading axes broadcast
            against the batch shape.

        Returns
        -------
        logp : ndarray, shape (...)
            ``-inf`` on the chart boundary ``<base, x> = 0`` (a null set).
        """
        if self.on_se3:
            x = check_dual_quaternion(x, "x")
            dot = np.sum(self.base[..., :4] * x[..., :4], axis=-1)
        else:
            x = check_quaternion(x, "x")
            dot = np.sum(self.base * x, axis=-1)
        edge = np.abs(dot) < _CHART_EDGE
        with np.errstate(divide="ignore", invalid="ignore"):
            v = _h_inverse(self.base, x) if self.on_se3 else _project_inverse(self.base, x)
        v = np.where(edge[..., None], 0.0, v)
        k = self.mean.shape[-1]
        d = v - self.mean
        z = np.linalg.solve(self._chol, d[..., None])[..., 0] if d.ndim else d
        log_det = 2.0 * np.sum(np.log(np.diagonal(self._chol, axis1=-2, axis2=-1)), axis=-1)
        log_gauss = -0.5 * (k * np.log(2.0 * np.pi) + log_det + np.sum(z * z, axis=-1))
        v_rot = v[..., :3]
        logp = log_gauss + 2.0 * np.log1p(np.sum(v_rot * v_rot, axis=-1))
        return np.where(edge, -np.inf, logp)
