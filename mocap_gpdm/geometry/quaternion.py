"""Unit quaternions: products, conversions, exp/log, interpolation, signs.

Convention (DESIGN.md §3, docs/conventions.md): a quaternion is a float64 array of
shape ``(..., 4)`` in **(w, x, y, z)** order, multiplied with the Hamilton product,
and a unit quaternion ``q`` acts on column vectors as the active rotation
``v' = q ⊗ (0, v) ⊗ q*``. ``q`` and ``-q`` are the same rotation. Scalar-last order
(scipy's default, rerun's ``Quaternion(xyzw=...)``) is converted to at the
boundary only, with :func:`quaternion_xyzw_from_wxyz`.

Every public function broadcasts over leading axes, validates its input and then
calls a private ``_`` twin that does no checking; inner loops call the twins.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ._blocked import blockwise
from ._validation import check_array, check_finite, check_quaternion, check_time_axis

__all__ = [
    "quaternion_identity",
    "quaternion_product",
    "quaternion_conjugate",
    "quaternion_inverse",
    "normalize_quaternion",
    "quaternion_exp",
    "quaternion_log",
    "quaternion_from_rotation_vector",
    "rotation_vector_from_quaternion",
    "quaternion_slerp",
    "rotate_vectors",
    "quaternion_xyzw_from_wxyz",
    "quaternion_wxyz_from_xyzw",
    "canonical_quaternion",
    "smooth_quaternion_trajectory",
    "random_quaternions",
]

Array = npt.NDArray[np.float64]

#: Below this angle (radians) exp/log use their Taylor series instead of
#: ``sin(θ)/θ``; at 1e-4 the series' truncation error is below 1e-17.
_SMALL_ANGLE = 1e-4


# --------------------------------------------------------------------------- #
# private, unchecked kernels                                                   #
# --------------------------------------------------------------------------- #
def _qmul(p: Array, q: Array, out: Array | None = None) -> Array:
    """Hamilton product ``p ⊗ q`` of (..., 4) arrays (no checks)."""
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    if out is None:
        out = np.empty(np.broadcast_shapes(p.shape, q.shape), dtype=np.float64)
    out[..., 0] = pw * qw - px * qx - py * qy - pz * qz
    out[..., 1] = pw * qx + px * qw + py * qz - pz * qy
    out[..., 2] = pw * qy - px * qz + py * qw + pz * qx
    out[..., 3] = pw * qz + px * qy - py * qx + pz * qw
    return out


def _qconj(q: Array) -> Array:
    out = -q
    out[..., 0] = q[..., 0]
    return out


def _qnormalize(q: Array) -> Array:
    return q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]


def _sinc(x: Array) -> Array:
    """``sin(x)/x`` with its series below ``_SMALL_ANGLE`` (x >= 0)."""
    small = x < _SMALL_ANGLE
    safe = np.where(small, 1.0, x)
    return np.where(small, 1.0 - x * x / 6.0, np.sin(safe) / safe)


def _qexp(v: Array) -> Array:
    """exp of the pure quaternion (0, v); v shape (..., 3)."""
    theta = np.linalg.norm(v, axis=-1)
    out = np.empty(v.shape[:-1] + (4,), dtype=np.float64)
    out[..., 0] = np.cos(theta)
    out[..., 1:] = _sinc(theta)[..., None] * v
    return out


def _qlog(q: Array) -> Array:
    """Vector part of log(q) for unit q; |result| = angle to identity in [0, π]."""
    u = q[..., 1:]
    s = np.linalg.norm(u, axis=-1)
    theta = np.arctan2(s, q[..., 0])
    w = q[..., 0]
    # theta/s -> 1/w - s²/(3w³) as s -> 0 on the identity's side (w > 0); on the
    # other side theta -> π and the direction is undefined only at s == 0 exactly.
    near_identity = (s < _SMALL_ANGLE) & (w > 0.0)
    w_safe = np.where(near_identity, w, 1.0)
    ratio = np.where(
        near_identity,
        1.0 / w_safe - s * s / (3.0 * w_safe**3),
        theta / np.where(s == 0.0, 1.0, s),
    )
    return ratio[..., None] * u


def _rotate(q: Array, v: Array) -> Array:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4): v + w t + u × t, t = 2 u × v."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    out = np.empty(np.broadcast_shapes(q.shape[:-1], v.shape[:-1]) + (3,))
    out[..., 0] = vx + w * tx + (y * tz - z * ty)
    out[..., 1] = vy + w * ty + (z * tx - x * tz)
    out[..., 2] = vz + w * tz + (x * ty - y * tx)
    return out


def _canonical(q: Array) -> Array:
    """Flip signs so that w > 0, or the first non-zero component is > 0 when w == 0."""
    w = q[..., 0]
    flip = np.array(w < 0.0)
    tie = np.array(w == 0.0)
    if np.any(tie):  # rare: half turns; decide by the first non-zero component
        sub = q[tie]
        first = np.argmax(sub != 0.0, axis=-1)
        flip[tie] = np.take_along_axis(sub, first[:, None], axis=-1)[:, 0] < 0.0
    return np.where(flip[..., None], -q, q)


def _slerp(p: Array, q: Array, t: Array, shortest: bool = True) -> Array:
    dot = np.sum(p * q, axis=-1, keepdims=True)
    if shortest:
        q = np.where(dot < 0.0, -q, q)
        dot = np.abs(dot)
    # p^{-1} q = exp(t * log(p^{-1} q)); computed as p ⊗ exp(t log(p* ⊗ q))
    rel = _qmul(_qconj(p), q)
    return _qmul(p, _qexp(t[..., None] * _qlog(rel)))


# --------------------------------------------------------------------------- #
# public API                                                                   #
# --------------------------------------------------------------------------- #
def quaternion_identity(shape: int | tuple[int, ...] = ()) -> Array:
    """Identity rotations.

    Parameters
    ----------
    shape : int or tuple of int
        Leading shape of the result.

    Returns
    -------
    q : ndarray, shape (*shape, 4)
        ``(1, 0, 0, 0)`` repeated, (w, x, y, z).
    """
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    q = np.zeros(shape + (4,))
    q[..., 0] = 1.0
    return q


def quaternion_product(p: npt.ArrayLike, q: npt.ArrayLike) -> Array:
    """Hamilton product ``p ⊗ q``.

    ``R(p ⊗ q) = R(p) R(q)``: the product applies ``q`` first, then ``p``.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Quaternions (w, x, y, z); need not be unit. Leading axes broadcast.

    Returns
    -------
    pq : ndarray, shape (..., 4)
    """
    p = check_quaternion(p, "p", unit=False)
    q = check_quaternion(q, "q", unit=False)
    return blockwise(_qmul, (p, q), (1, 1), (4,))


def quaternion_conjugate(q: npt.ArrayLike) -> Array:
    """Conjugate ``q* = (w, -x, -y, -z)``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions (w, x, y, z).

    Returns
    -------
    q_conj : ndarray, shape (..., 4)
    """
    return _qconj(check_quaternion(q, unit=False))


def quaternion_inverse(q: npt.ArrayLike) -> Array:
    """Multiplicative inverse ``q* / |q|²`` (the conjugate for unit quaternions).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions (w, x, y, z).

    Returns
    -------
    q_inv : ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        If any quaternion is zero.
    """
    q = check_quaternion(q, unit=False)
    n2 = np.sum(q * q, axis=-1, keepdims=True)
    if np.any(n2 == 0.0):
        raise InputError("q: the zero quaternion has no inverse")
    return _qconj(q) / n2


def normalize_quaternion(q: npt.ArrayLike) -> Array:
    """Scale quaternions to unit norm.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions (w, x, y, z).

    Returns
    -------
    q_unit : ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        If any quaternion has (numerically) zero norm.
    """
    q = check_quaternion(q, unit=False)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n <= np.finfo(np.float64).tiny):
        raise InputError("q: cannot normalise a zero quaternion")
    return q / n


def quaternion_exp(v: npt.ArrayLike) -> Array:
    """Exponential of the pure quaternion ``(0, v)``.

    ``exp((0, v)) = (cos|v|, sin|v| v/|v|)``, a unit quaternion that rotates by
    ``2|v|`` about ``v``. A Taylor branch keeps small ``|v|`` exact.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Vector parts of pure quaternions.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions (w, x, y, z).
    """
    return blockwise(_qexp, (check_array(v, 3, "v", what="vector"),), (1,), (4,))


def quaternion_log(q: npt.ArrayLike) -> Array:
    """Logarithm of unit quaternions, as the vector part of a pure quaternion.

    Inverse of :func:`quaternion_exp` on S3 minus ``-1``: ``|log q| = atan2(|u|, w)``
    lies in ``[0, π]``. Apply :func:`canonical_quaternion` first for the shortest
    rotation (``|log q| <= π/2``). ``log(-1)`` returns zero: its axis is undefined.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z).

    Returns
    -------
    v : ndarray, shape (..., 3)
    """
    return blockwise(_qlog, (check_quaternion(q),), (1,), (3,))


def quaternion_from_rotation_vector(rotvec: npt.ArrayLike) -> Array:
    """Unit quaternions from rotation vectors (axis times angle, radians).

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)
        Rotation axis scaled by the rotation angle in radians.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions (w, x, y, z) with ``w >= 0`` for angles up to π.
    """
    return _qexp(0.5 * check_array(rotvec, 3, "rotvec", what="rotation vector"))


def rotation_vector_from_quaternion(q: npt.ArrayLike) -> Array:
    """Rotation vectors (axis times angle in ``[0, π]``) of unit quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z); ``q`` and ``-q`` give the same result.

    Returns
    -------
    rotvec : ndarray, shape (..., 3)
    """
    q = check_quaternion(q)
    return 2.0 * _qlog(np.where(q[..., :1] < 0.0, -q, q))


def quaternion_slerp(p: npt.ArrayLike, q: npt.ArrayLike, t: npt.ArrayLike, *, shortest: bool = True) -> Array:
    """Spherical linear interpolation ``p ⊗ (p* ⊗ q)^t``.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z) at ``t = 0`` and ``t = 1``.
    t : array_like, shape (...)
        Interpolation parameters; values outside [0, 1] extrapolate.
    shortest : bool
        Flip ``q`` to the hemisphere of ``p`` first, so the path is the shorter
        of the two rotations (the result then may equal ``-q`` at ``t = 1``).

    Returns
    -------
    r : ndarray, shape broadcast(p, q, t[..., None])
        Unit quaternions (w, x, y, z).
    """
    p = check_quaternion(p, "p")
    q = check_quaternion(q, "q")
    t = check_finite(t, "t", "interpolation parameters")
    return blockwise(lambda p, q, t: _slerp(p, q, t, shortest), (p, q, t), (1, 1, 0), (4,))


def rotate_vectors(q: npt.ArrayLike, v: npt.ArrayLike) -> Array:
    """Apply the active rotations ``q`` to vectors ``v``: ``q ⊗ (0, v) ⊗ q*``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z).
    v : array_like, shape (..., 3)
        Vectors; leading axes broadcast against ``q``.

    Returns
    -------
    v_rot : ndarray, shape (..., 3)
    """
    return blockwise(_rotate, (check_quaternion(q), check_array(v, 3, "v", what="vector")), (1, 1), (3,))


def quaternion_xyzw_from_wxyz(q: npt.ArrayLike) -> Array:
    """Reorder (w, x, y, z) to scalar-last (x, y, z, w) (scipy, rerun).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions (w, x, y, z).

    Returns
    -------
    q_xyzw : ndarray, shape (..., 4)
    """
    return np.roll(check_quaternion(q, unit=False), -1, axis=-1)


def quaternion_wxyz_from_xyzw(q_xyzw: npt.ArrayLike) -> Array:
    """Reorder scalar-last (x, y, z, w) to (w, x, y, z).

    Parameters
    ----------
    q_xyzw : array_like, shape (..., 4)
        Quaternions (x, y, z, w).

    Returns
    -------
    q : ndarray, shape (..., 4)
    """
    return np.roll(check_quaternion(q_xyzw, "q_xyzw", unit=False), 1, axis=-1)


def canonical_quaternion(q: npt.ArrayLike) -> Array:
    """Pick one of ``±q``: ``w > 0``, or the first non-zero component positive.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions (w, x, y, z).

    Returns
    -------
    q_canonical : ndarray, shape (..., 4)
    """
    return _canonical(check_quaternion(q, unit=False))


def _smooth_signs(q: Array, axis: int) -> Array:
    """Cumulative signs that make ``<q_t, q_{t-1}> >= 0`` along ``axis``."""
    q = np.moveaxis(q, axis, 0)
    flips = np.ones(q.shape[:-1])
    if q.shape[0] > 1:
        dots = np.sum(q[1:] * q[:-1], axis=-1)
        flips[1:] = np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)
    return np.moveaxis(flips, 0, axis if axis >= 0 else axis + 1)


def smooth_quaternion_trajectory(q: npt.ArrayLike, axis: int = 0) -> Array:
    """Flip signs along ``axis`` so that consecutive quaternions lie in one hemisphere.

    Each element keeps its rotation; ``<q_t, q_{t-1}> >= 0`` afterwards, so the
    trajectory has no ``q → -q`` jumps. The first element is left as it is.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions (w, x, y, z); ``axis`` indexes time.
    axis : int
        Time axis (must not be the last, component, axis).

    Returns
    -------
    q_smooth : ndarray, same shape as ``q``
    """
    q = check_quaternion(q, unit=False)
    ax = check_time_axis(q, axis, "q")
    return q * _smooth_signs(q, ax)[..., None]


def random_quaternions(rng: np.random.Generator, shape: int | tuple[int, ...] = ()) -> Array:
    """Uniformly (Haar) distributed unit quaternions.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness, e.g. ``np.random.default_rng(0)``.
    shape : int or tuple of int
        Leading shape of the result.

    Returns
    -------
    q : ndarray, shape (*shape, 4)
        Unit quaternions (w, x, y, z), canonical sign.
    """
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    q = rng.standard_normal(shape + (4,))
    return _canonical(_qnormalize(q))
