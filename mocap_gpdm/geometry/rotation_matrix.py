"""Rotation matrices ⇄ unit quaternions (w, x, y, z).

Matrices are active rotations of column vectors, shape ``(..., 3, 3)``;
``R(p ⊗ q) = R(p) R(q)``. Conversions broadcast over leading axes.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ._blocked import blockwise
from ._validation import check_array, check_quaternion
from .quaternion import _canonical, _qnormalize

__all__ = ["matrix_from_quaternion", "quaternion_from_matrix"]

Array = npt.NDArray[np.float64]


def _matrix(q: Array) -> Array:
    """Rotation matrices (..., 3, 3); entries are computed into a component-major
    scratch (9, ...) and returned as a view, which saves nine strided writes."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    x2, y2, z2 = 2.0 * x, 2.0 * y, 2.0 * z
    xx, yy, zz = x * x2, y * y2, z * z2
    xy, xz, yz = x * y2, x * z2, y * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    R = np.empty((9,) + q.shape[:-1], dtype=np.float64)
    np.subtract(1.0, yy + zz, out=R[0, ...])
    np.subtract(xy, wz, out=R[1, ...])
    np.add(xz, wy, out=R[2, ...])
    np.add(xy, wz, out=R[3, ...])
    np.subtract(1.0, xx + zz, out=R[4, ...])
    np.subtract(yz, wx, out=R[5, ...])
    np.subtract(xz, wy, out=R[6, ...])
    np.add(yz, wx, out=R[7, ...])
    np.subtract(1.0, xx + yy, out=R[8, ...])
    return np.moveaxis(R.reshape((3, 3) + q.shape[:-1]), (0, 1), (-2, -1))


def _from_matrix(R: Array) -> Array:
    """Shepperd's method: of four formulas for a multiple of q, take the one with the
    largest leading term (``1 + trace`` or ``1 + 2 m_ii - trace``), then normalise."""
    m = R
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = np.empty(R.shape[:-2] + (4, 4))
    # candidate 0: from the trace (w largest)
    cand[..., 0, 0] = 1.0 + trace
    cand[..., 0, 1] = m[..., 2, 1] - m[..., 1, 2]
    cand[..., 0, 2] = m[..., 0, 2] - m[..., 2, 0]
    cand[..., 0, 3] = m[..., 1, 0] - m[..., 0, 1]
    # candidates 1..3: x, y or z largest
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        c = cand[..., 1 + i, :]
        c[..., 0] = m[..., k, j] - m[..., j, k]
        c[..., 1 + i] = 1.0 + 2.0 * m[..., i, i] - trace
        c[..., 1 + j] = m[..., j, i] + m[..., i, j]
        c[..., 1 + k] = m[..., k, i] + m[..., i, k]
    lead = np.stack([cand[..., 0, 0], cand[..., 1, 1], cand[..., 2, 2], cand[..., 3, 3]], axis=-1)
    choice = np.argmax(lead, axis=-1)
    q = np.take_along_axis(cand, choice[..., None, None], axis=-2)[..., 0, :]
    return _canonical(_qnormalize(q))


def _rotation_matrix_error(R: Array) -> Array:
    """Per matrix: max |RᵀR - I| and det R - 1, shape (..., 2)."""
    c0, c1, c2 = R[..., :, 0], R[..., :, 1], R[..., :, 2]

    def dot(a: Array, b: Array) -> Array:
        return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]

    gram = np.stack(
        [dot(c0, c0) - 1.0, dot(c1, c1) - 1.0, dot(c2, c2) - 1.0, dot(c0, c1), dot(c0, c2), dot(c1, c2)], axis=-1
    )
    cross = np.stack(
        [
            c1[..., 1] * c2[..., 2] - c1[..., 2] * c2[..., 1],
            c1[..., 2] * c2[..., 0] - c1[..., 0] * c2[..., 2],
            c1[..., 0] * c2[..., 1] - c1[..., 1] * c2[..., 0],
        ],
        axis=-1,
    )
    return np.stack([np.abs(gram).max(axis=-1), dot(c0, cross) - 1.0], axis=-1)


def matrix_from_quaternion(q: npt.ArrayLike) -> Array:
    """Rotation matrices of unit quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z).

    Returns
    -------
    R : ndarray, shape (..., 3, 3)
        Active rotation matrices acting on column vectors.
    """
    R = blockwise(_matrix, (check_quaternion(q),), (1,), (3, 3))
    return np.ascontiguousarray(R)  # small batches come back from _matrix as a view


def quaternion_from_matrix(R: npt.ArrayLike, *, atol: float = 1e-6) -> Array:
    """Unit quaternions of rotation matrices (Shepperd's method).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (orthonormal, determinant +1, within ``atol``).
    atol : float
        Tolerance on ``|RᵀR - I|`` and ``|det R - 1|``.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Canonical unit quaternions (w, x, y, z), see :func:`canonical_quaternion`.

    Raises
    ------
    ValueError
        If a matrix is not a rotation within ``atol``.
    """
    R = check_array(R, (3, 3), "R", what="rotation matrix")
    err = blockwise(_rotation_matrix_error, (R,), (2,), (2,))
    if np.any(err[..., 0] > atol):
        raise InputError(
            f"R: expected orthonormal rotation matrices (|RᵀR - I| <= {atol:g}), got deviation {err[..., 0].max():.3g}"
        )
    if np.any(np.abs(err[..., 1]) > atol):
        worst = float(1.0 + err[..., 1].flat[np.argmax(np.abs(err[..., 1]))])
        raise InputError(f"R: expected determinant +1 (a rotation, not a reflection), got {worst:.6g}")
    return blockwise(_from_matrix, (R,), (2,), (4,))
