"""Unit dual quaternions for rigid transforms in SE(3).

Convention (DESIGN.md §3): a dual quaternion is a float64 array of shape
``(..., 8)`` = (real w, x, y, z, dual w, x, y, z). The pose with rotation ``q``
(a unit quaternion) and translation ``t`` is ``dq = q + ε ½ t q`` (seed eq. 17),
with ``t`` the pure quaternion (0, t); it maps a point ``p`` to ``R(q) p + t``.
This is the convention of pytransform3d, dqrobotics and scipy's
``RigidTransform.as_dual_quat(scalar_first=True)``. ``dq`` and ``-dq`` are the same
transform. Products follow seed eq. 19, ``(a * b)`` applies ``b`` first.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ._blocked import blockwise
from ._validation import check_array, check_dual_quaternion, check_finite, check_quaternion, check_time_axis
from .quaternion import _SMALL_ANGLE, _canonical, _qconj, _qexp, _qlog, _qmul, _rotate, _smooth_signs
from .rotation_matrix import _matrix

__all__ = [
    "dual_quaternion_identity",
    "dual_quaternion_from_rotation_translation",
    "rotation_translation_from_dual_quaternion",
    "dual_quaternion_product",
    "dual_quaternion_quaternion_conjugate",
    "dual_quaternion_dual_conjugate",
    "dual_quaternion_inverse",
    "relative_dual_quaternion",
    "transform_points",
    "normalize_dual_quaternion",
    "dual_quaternion_from_twist",
    "twist_from_dual_quaternion",
    "dual_quaternion_power",
    "dual_quaternion_sclerp",
    "matrix_from_dual_quaternion",
    "canonical_dual_quaternion",
    "smooth_dual_quaternion_trajectory",
]

Array = npt.NDArray[np.float64]


# --------------------------------------------------------------------------- #
# private, unchecked kernels                                                   #
# --------------------------------------------------------------------------- #
def _from_rt(q: Array, t: Array) -> Array:
    shape = np.broadcast_shapes(q.shape[:-1], t.shape[:-1])
    dq = np.empty(shape + (8,))
    dq[..., :4] = q
    tq = np.zeros(t.shape[:-1] + (4,))
    tq[..., 1:] = t
    _qmul(tq, np.broadcast_to(q, shape + (4,)), out=dq[..., 4:])
    dq[..., 4:] *= 0.5
    return dq


def _translation(dq: Array) -> Array:
    """t = 2 q_d q_r* (vector part)."""
    return 2.0 * _qmul(dq[..., 4:], _qconj(dq[..., :4]))[..., 1:]


def _dqmul(a: Array, b: Array) -> Array:
    """Seed eq. 19: (a_r b_r) + ε (a_r b_d + a_d b_r)."""
    shape = np.broadcast_shapes(a.shape, b.shape)
    out = np.empty(shape)
    ar, ad = a[..., :4], a[..., 4:]
    br, bd = b[..., :4], b[..., 4:]
    _qmul(ar, br, out=out[..., :4])
    _qmul(ar, bd, out=out[..., 4:])
    out[..., 4:] += _qmul(ad, br)
    return out


def _dqconj(dq: Array) -> Array:
    """Quaternion conjugate of both parts; the inverse of a unit dual quaternion."""
    out = -dq
    out[..., 0] = dq[..., 0]
    out[..., 4] = dq[..., 4]
    return out


def _left_jacobian_coeffs(theta: Array) -> tuple[Array, Array]:
    """a = (1 - cos θ)/θ², b = (θ - sin θ)/θ³ of the SO(3) left Jacobian, with series."""
    small = theta < _SMALL_ANGLE
    th = np.where(small, 1.0, theta)
    a = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(th)) / th**2)
    b = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (th - np.sin(th)) / th**3)
    return a, b


def _from_twist(xi: Array) -> Array:
    """exp: twist (ω, ρ) ∈ R⁶ → unit dual quaternion; R = exp(ω^), t = J(ω) ρ."""
    omega, rho = xi[..., :3], xi[..., 3:]
    theta = np.linalg.norm(omega, axis=-1)
    a, b = _left_jacobian_coeffs(theta)
    wxr = np.cross(omega, rho)
    t = rho + a[..., None] * wxr + b[..., None] * np.cross(omega, wxr)
    return _from_rt(_qexp(0.5 * omega), t)


def _to_twist(dq: Array) -> Array:
    """log: unit dual quaternion → twist (ω, ρ) with |ω| <= π (shortest rotation)."""
    q = dq[..., :4]
    sign = np.where(q[..., :1] < 0.0, -1.0, 1.0)
    omega = 2.0 * _qlog(q * sign)
    t = _translation(dq)
    theta = np.linalg.norm(omega, axis=-1)
    # J⁻¹ = I - ½ ω^ + c ω^², c = (1 - (θ/2) cot(θ/2)) / θ²; finite up to θ = π.
    small = theta < _SMALL_ANGLE
    th = np.where(small, 1.0, theta)
    c = np.where(small, 1.0 / 12.0 + theta**2 / 720.0, (1.0 - 0.5 * th / np.tan(0.5 * th)) / th**2)
    wxt = np.cross(omega, t)
    rho = t - 0.5 * wxt + c[..., None] * np.cross(omega, wxt)
    return np.concatenate([omega, rho], axis=-1)


def _sclerp(a: Array, b: Array, t: Array) -> Array:
    rel = _dqmul(_dqconj(a), b)
    return _dqmul(a, _from_twist(t[..., None] * _to_twist(rel)))


def _canonical_dq(dq: Array) -> Array:
    qr = dq[..., :4]
    flip = np.any(_canonical(qr) != qr, axis=-1, keepdims=True)
    return np.where(flip, -dq, dq)


# --------------------------------------------------------------------------- #
# public API                                                                   #
# --------------------------------------------------------------------------- #
def dual_quaternion_identity(shape: int | tuple[int, ...] = ()) -> Array:
    """Identity transforms ``(1, 0, 0, 0, 0, 0, 0, 0)``.

    Parameters
    ----------
    shape : int or tuple of int
        Leading shape of the result.

    Returns
    -------
    dq : ndarray, shape (*shape, 8)
    """
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    dq = np.zeros(shape + (8,))
    dq[..., 0] = 1.0
    return dq


def dual_quaternion_from_rotation_translation(q: npt.ArrayLike, t: npt.ArrayLike) -> Array:
    """Unit dual quaternions ``q + ε ½ t q`` (seed eq. 17).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z).
    t : array_like, shape (..., 3)
        Translations (same length unit as the points transformed later).

    Returns
    -------
    dq : ndarray, shape (..., 8)
        (real wxyz, dual wxyz); leading axes of ``q`` and ``t`` broadcast.
    """
    return blockwise(_from_rt, (check_quaternion(q), check_array(t, 3, "t", what="translation")), (1, 1), (8,))


def rotation_translation_from_dual_quaternion(dq: npt.ArrayLike) -> tuple[Array, Array]:
    """Split unit dual quaternions into rotation and translation.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Unit dual quaternions (real wxyz, dual wxyz).

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions (w, x, y, z), the real parts (sign kept).
    t : ndarray, shape (..., 3)
        Translations ``2 q_d q_r*``.
    """
    dq = check_dual_quaternion(dq)
    return dq[..., :4].copy(), blockwise(_translation, (dq,), (1,), (3,))


def dual_quaternion_product(a: npt.ArrayLike, b: npt.ArrayLike) -> Array:
    """Dual quaternion product ``a * b`` (seed eq. 19); the transform applies ``b`` first.

    Parameters
    ----------
    a, b : array_like, shape (..., 8)
        Dual quaternions (real wxyz, dual wxyz); need not be unit. Leading axes broadcast.

    Returns
    -------
    ab : ndarray, shape (..., 8)
    """
    a = check_dual_quaternion(a, "a", unit=False)
    b = check_dual_quaternion(b, "b", unit=False)
    return blockwise(_dqmul, (a, b), (1, 1), (8,))


def dual_quaternion_quaternion_conjugate(dq: npt.ArrayLike) -> Array:
    """Quaternion conjugate of both parts, ``q_r* + ε q_d*``; the inverse of a unit dq.

    Parameters
    ----------
    dq : array_like, shape (..., 8)

    Returns
    -------
    dq_conj : ndarray, shape (..., 8)
    """
    return _dqconj(check_dual_quaternion(dq, unit=False))


def dual_quaternion_dual_conjugate(dq: npt.ArrayLike) -> Array:
    """Dual-number conjugate ``q_r - ε q_d``.

    Parameters
    ----------
    dq : array_like, shape (..., 8)

    Returns
    -------
    dq_conj : ndarray, shape (..., 8)
    """
    dq = check_dual_quaternion(dq, unit=False).copy()
    dq[..., 4:] *= -1.0
    return dq


def dual_quaternion_inverse(dq: npt.ArrayLike) -> Array:
    """Inverse of unit dual quaternions (the quaternion conjugate).

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Unit dual quaternions (real wxyz, dual wxyz).

    Returns
    -------
    dq_inv : ndarray, shape (..., 8)
        ``dq * dq_inv = identity``.
    """
    return _dqconj(check_dual_quaternion(dq))


def relative_dual_quaternion(dq: npt.ArrayLike, dq2: npt.ArrayLike) -> Array:
    """Relative transform ``dq⁻¹ * dq2``, which takes ``dq`` to ``dq2``: ``dq * rel = dq2``.

    Parameters
    ----------
    dq, dq2 : array_like, shape (..., 8)
        Unit dual quaternions (real wxyz, dual wxyz); leading axes broadcast.

    Returns
    -------
    rel : ndarray, shape (..., 8)
        Its rotation is ``q* q2``; its translation ``R(q)ᵀ (t2 - t)``.
    """
    a = check_dual_quaternion(dq, "dq")
    b = check_dual_quaternion(dq2, "dq2")
    return blockwise(lambda a, b: _dqmul(_dqconj(a), b), (a, b), (1, 1), (8,))


def transform_points(dq: npt.ArrayLike, points: npt.ArrayLike) -> Array:
    """Apply rigid transforms to points: ``R(q) p + t``.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Unit dual quaternions (real wxyz, dual wxyz).
    points : array_like, shape (..., 3)
        Points; leading axes broadcast against ``dq``.

    Returns
    -------
    transformed : ndarray, shape (..., 3)
    """
    dq = check_dual_quaternion(dq)
    p = check_array(points, 3, "points", what="points")
    return blockwise(lambda dq, p: _rotate(dq[..., :4], p) + _translation(dq), (dq, p), (1, 1), (3,))


def normalize_dual_quaternion(dq: npt.ArrayLike) -> Array:
    """Project dual quaternions onto unit dual quaternions.

    Divides both parts by ``|q_r|`` and removes the component of ``q_d`` along
    ``q_r``, so that ``|q_r| = 1`` and ``<q_r, q_d> = 0``. The rotation is the
    normalised real part; the translation is preserved exactly when the input
    was a scaled unit dual quaternion.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Dual quaternions with non-zero real part.

    Returns
    -------
    dq_unit : ndarray, shape (..., 8)
    """
    dq = check_dual_quaternion(dq, unit=False)
    n = np.linalg.norm(dq[..., :4], axis=-1, keepdims=True)
    if np.any(n <= np.finfo(np.float64).tiny):
        raise InputError("dq: cannot normalise a dual quaternion whose real part is zero")
    qr = dq[..., :4] / n
    qd = dq[..., 4:] / n
    qd = qd - np.sum(qr * qd, axis=-1, keepdims=True) * qr
    return np.concatenate([qr, qd], axis=-1)


def dual_quaternion_from_twist(xi: npt.ArrayLike) -> Array:
    """Exponential map se(3) → SE(3) as unit dual quaternions.

    Parameters
    ----------
    xi : array_like, shape (..., 6)
        Twists (ω, ρ): rotation vector ω (radians) and ρ with translation
        ``t = J(ω) ρ``, J the left Jacobian of SO(3).

    Returns
    -------
    dq : ndarray, shape (..., 8)
    """
    return blockwise(_from_twist, (check_array(xi, 6, "xi", what="twist (omega, rho)"),), (1,), (8,))


def twist_from_dual_quaternion(dq: npt.ArrayLike) -> Array:
    """Logarithm SE(3) → se(3), the inverse of :func:`dual_quaternion_from_twist`.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Unit dual quaternions; ``dq`` and ``-dq`` give the same twist.

    Returns
    -------
    xi : ndarray, shape (..., 6)
        Twists (ω, ρ) with ``|ω| <= π``.
    """
    return blockwise(_to_twist, (check_dual_quaternion(dq),), (1,), (6,))


def dual_quaternion_power(dq: npt.ArrayLike, t: npt.ArrayLike) -> Array:
    """Screw power ``dq^t = exp(t log dq)``: the fraction ``t`` of the screw motion.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Unit dual quaternions.
    t : array_like, shape (...)
        Exponents; broadcast against the leading axes of ``dq``.

    Returns
    -------
    dq_t : ndarray, shape (..., 8)
    """
    dq = check_dual_quaternion(dq)
    t = check_finite(t, "t", "exponents")
    return blockwise(lambda dq, t: _from_twist(t[..., None] * _to_twist(dq)), (dq, t), (1, 0), (8,))


def dual_quaternion_sclerp(a: npt.ArrayLike, b: npt.ArrayLike, t: npt.ArrayLike) -> Array:
    """Screw linear interpolation ``a * (a⁻¹ * b)^t`` (Kavan et al. 2008).

    Moves along the constant-velocity screw from ``a`` (``t = 0``) to ``b``
    (``t = 1``), the shorter way round in rotation.

    Parameters
    ----------
    a, b : array_like, shape (..., 8)
        Unit dual quaternions (real wxyz, dual wxyz).
    t : array_like, shape (...)
        Interpolation parameters.

    Returns
    -------
    dq : ndarray, shape (..., 8)
    """
    a = check_dual_quaternion(a, "a")
    b = check_dual_quaternion(b, "b")
    t = check_finite(t, "t", "interpolation parameters")
    return blockwise(_sclerp, (a, b, t), (1, 1, 0), (8,))


def matrix_from_dual_quaternion(dq: npt.ArrayLike) -> Array:
    """Homogeneous 4×4 matrices of unit dual quaternions.

    Parameters
    ----------
    dq : array_like, shape (..., 8)

    Returns
    -------
    T : ndarray, shape (..., 4, 4)
        ``[[R, t], [0, 1]]`` acting on homogeneous column vectors.
    """
    dq = check_dual_quaternion(dq)
    T = np.zeros(dq.shape[:-1] + (4, 4))
    T[..., :3, :3] = _matrix(dq[..., :4])
    T[..., :3, 3] = _translation(dq)
    T[..., 3, 3] = 1.0
    return T


def canonical_dual_quaternion(dq: npt.ArrayLike) -> Array:
    """Pick one of ``±dq`` by the canonical sign of the real part.

    Parameters
    ----------
    dq : array_like, shape (..., 8)

    Returns
    -------
    dq_canonical : ndarray, shape (..., 8)
    """
    return _canonical_dq(check_dual_quaternion(dq, unit=False))


def smooth_dual_quaternion_trajectory(dq: npt.ArrayLike, axis: int = 0) -> Array:
    """Flip signs along ``axis`` so that consecutive real parts share a hemisphere.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Dual quaternions; ``axis`` indexes time.
    axis : int
        Time axis (not the last axis).

    Returns
    -------
    dq_smooth : ndarray, same shape as ``dq``
    """
    dq = check_dual_quaternion(dq, unit=False)
    ax = check_time_axis(dq, axis, "dq")
    return dq * _smooth_signs(dq[..., :4], ax)[..., None]
