"""Euler angles ⇄ unit quaternions for all twelve axis sequences.

Sequences follow scipy's notation: upper-case letters (``"ZXY"``) are intrinsic
rotations about the moving axes, lower-case letters (``"zxy"``) extrinsic rotations
about the fixed axes. Intrinsic ``"ABC"`` with angles (a, b, c) is
``R = R_A(a) R_B(b) R_C(c)``; extrinsic ``"abc"`` is ``R = R_C(c) R_B(b) R_A(a)``.
Angles are radians. Quaternions are (w, x, y, z), Hamilton (DESIGN.md §3).

The mocap readings of DESIGN.md §3 are available by name:
:func:`euler_sequence_from_bvh_channels` (BVH channels are intrinsic in the
order listed) and :func:`euler_sequence_from_asf_order` (ASF/AMC orders are
extrinsic: ``XYZ`` means ``R = Rz Ry Rx``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ._blocked import blockwise
from ._validation import check_array, check_quaternion
from .quaternion import _canonical

__all__ = [
    "quaternion_from_euler",
    "euler_from_quaternion",
    "euler_sequence_from_bvh_channels",
    "euler_sequence_from_asf_order",
]

Array = npt.NDArray[np.float64]

_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
#: Second Euler angles within this distance (radians) of their singular values
#: are treated as gimbal lock; the third angle is then set to zero (as scipy does).
_GIMBAL_EPS = 1e-7


def _parse_sequence(seq: str, *, min_len: int = 1) -> tuple[list[int], bool]:
    """Return axis indices (0, 1, 2) and whether the sequence is extrinsic."""
    if not isinstance(seq, str):
        raise InputError(f"seq: expected a string such as 'ZXY' or 'xyz', got {type(seq).__name__}")
    if not (min_len <= len(seq) <= 3):
        need = "exactly 3" if min_len == 3 else f"{min_len} to 3"
        raise InputError(f"seq: expected {need} axes, got {seq!r}")
    if seq.isupper():
        extrinsic = False
    elif seq.islower():
        extrinsic = True
    else:
        raise InputError(f"seq: use all upper case (intrinsic) or all lower case (extrinsic) axes, got {seq!r}")
    try:
        axes = [_AXIS_INDEX[c] for c in seq.lower()]
    except KeyError:
        raise InputError(f"seq: axes must be x, y or z, got {seq!r}") from None
    if any(a == b for a, b in zip(axes[:-1], axes[1:], strict=False)):
        raise InputError(f"seq: consecutive axes must differ, got {seq!r}")
    return axes, extrinsic


def _mul_axis(w: Array, v: list[Array], axis: int, c: Array, s: Array) -> tuple[Array, list[Array]]:
    """Right-multiply (w, v) by the elementary quaternion (c, s e_axis)."""
    j, k = (axis + 1) % 3, (axis + 2) % 3
    out = [None, None, None]
    out[axis] = v[axis] * c + w * s
    out[j] = v[j] * c + v[k] * s
    out[k] = v[k] * c - v[j] * s
    return w * c - v[axis] * s, out  # type: ignore[return-value]


def _quat_from_euler(angles: Array, axes: list[int], extrinsic: bool) -> Array:
    if extrinsic:
        # R_C(c) R_B(b) R_A(a) is the intrinsic sequence C, B, A with reversed angles.
        axes = axes[::-1]
        angles = angles[..., ::-1]
    half = 0.5 * angles
    cos, sin = np.cos(half), np.sin(half)
    zeros = np.zeros(angles.shape[:-1])
    w = cos[..., 0]
    v = [zeros, zeros, zeros]
    v[axes[0]] = sin[..., 0]
    for n in range(1, len(axes)):
        w, v = _mul_axis(w, v, axes[n], cos[..., n], sin[..., n])
    return np.stack([w, v[0], v[1], v[2]], axis=-1)


def _euler_from_quat(q: Array, axes: list[int], extrinsic: bool) -> Array:
    """Bernardes & Viollet (2022), "Quaternion to Euler angles conversion: a
    direct, general and computationally efficient method", PLoS ONE 17(11);
    the same algorithm and gimbal-lock choices as scipy's ``Rotation.as_euler``."""
    # One sign for q and -q, so that half turns (w = 0) give one answer, not ±π.
    q = _canonical(q)
    i, j, k = axes
    if not extrinsic:
        i, k = k, i
    symmetric = i == k
    if symmetric:
        k = 3 - i - j
    sign = (i - j) * (j - k) * (k - i) // 2  # +1 for an even permutation of (x, y, z)

    w, qi, qj, qk = q[..., 0], q[..., 1 + i], q[..., 1 + j], q[..., 1 + k]
    if symmetric:
        a, b, c, d = w, qi, qj, qk * sign
    else:
        a, b, c, d = w - qj, qi + qk * sign, qj + w, qk * sign - qi

    angles = np.empty(q.shape[:-1] + (3,))
    second = 2.0 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    half_sum = np.arctan2(b, a)
    half_diff = np.arctan2(d, c)
    first_idx, third_idx = (0, 2) if extrinsic else (2, 0)

    locked_zero = np.abs(second) <= _GIMBAL_EPS
    locked_pi = np.abs(second - np.pi) <= _GIMBAL_EPS
    locked = locked_zero | locked_pi
    angles[..., first_idx] = half_sum - half_diff
    angles[..., third_idx] = half_sum + half_diff
    # Gimbal lock: only the sum (or difference) of the outer angles is defined;
    # put all of it in angles[0] and set angles[2] = 0.
    angles[..., 2] = np.where(locked, 0.0, angles[..., 2])
    locked_value = np.where(locked_zero, 2.0 * half_sum, 2.0 * half_diff * (-1.0 if extrinsic else 1.0))
    angles[..., 0] = np.where(locked, locked_value, angles[..., 0])
    angles[..., 1] = second
    if not symmetric:
        angles[..., third_idx] *= sign
        angles[..., 1] -= np.pi / 2
    return _wrap(angles)


def _wrap(angles: Array) -> Array:
    """Map angles in [-2π, 2π] to [-π, π] (values already inside stay bit-identical)."""
    out = np.where(angles < -np.pi, angles + 2.0 * np.pi, angles)
    return np.where(out > np.pi, out - 2.0 * np.pi, out)


def quaternion_from_euler(angles: npt.ArrayLike, seq: str) -> Array:
    """Unit quaternions from Euler angles.

    Parameters
    ----------
    angles : array_like, shape (..., len(seq))
        Angles in radians, in the order of ``seq``.
    seq : str
        One to three axes from ``{x, y, z}``, consecutive axes distinct: upper case
        for intrinsic (``"ZXY"``: ``R = Rz Rx Ry``), lower case for extrinsic
        (``"xyz"``: ``R = Rz Ry Rx``), as in scipy's ``Rotation.from_euler``.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Unit quaternions (w, x, y, z).

    Examples
    --------
    >>> quaternion_from_euler([np.pi / 2, 0.0, 0.0], "ZXY").round(6)
    array([0.707107, 0.      , 0.      , 0.707107])
    """
    axes, extrinsic = _parse_sequence(seq)
    angles = check_array(angles, len(axes), "angles", what=f"Euler angles for sequence {seq!r}")
    return blockwise(lambda a: _quat_from_euler(a, axes, extrinsic), (angles,), (1,), (4,))


def euler_from_quaternion(q: npt.ArrayLike, seq: str) -> Array:
    """Euler angles of unit quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z); ``q`` and ``-q`` give the same angles.
    seq : str
        Three axes, consecutive ones distinct (Tait-Bryan ``"XYZ"`` or proper
        ``"ZXZ"``), upper case intrinsic, lower case extrinsic.

    Returns
    -------
    angles : ndarray, shape (..., 3)
        Radians in the order of ``seq``. The first and third angle lie in
        ``[-π, π]``; the second in ``[-π/2, π/2]`` (Tait-Bryan) or ``[0, π]``
        (proper Euler). At gimbal lock the third angle is set to zero.
    """
    axes, extrinsic = _parse_sequence(seq, min_len=3)
    q = check_quaternion(q)
    return blockwise(lambda q: _euler_from_quat(q, axes, extrinsic), (q,), (1,), (3,))


_BVH_ROTATION_CHANNELS = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_BVH_POSITION_CHANNELS = {"Xposition", "Yposition", "Zposition"}


def euler_sequence_from_bvh_channels(channels: Sequence[str]) -> str:
    """Intrinsic Euler sequence of a BVH joint's rotation channels.

    BVH rotation channels are intrinsic rotations in the order they are listed
    (DESIGN.md §3): ``Zrotation Xrotation Yrotation`` gives ``"ZXY"``, i.e.
    ``R = Rz Rx Ry``. Position channels are skipped.

    Parameters
    ----------
    channels : sequence of str
        The joint's CHANNELS names, e.g. ``["Xposition", ..., "Zrotation", ...]``.

    Returns
    -------
    seq : str
        Upper-case sequence for :func:`quaternion_from_euler`; empty when the
        joint has no rotation channel.

    Raises
    ------
    ValueError
        For an unknown channel name or a rotation channel listed twice in a row.
    """
    seq = []
    for name in channels:
        if name in _BVH_ROTATION_CHANNELS:
            seq.append(_BVH_ROTATION_CHANNELS[name])
        elif name not in _BVH_POSITION_CHANNELS:
            known = ", ".join(sorted(_BVH_ROTATION_CHANNELS) + sorted(_BVH_POSITION_CHANNELS))
            raise InputError(f"channels: unknown BVH channel {name!r} (known: {known})")
    result = "".join(seq)
    if result:
        _parse_sequence(result)
    return result


def euler_sequence_from_asf_order(order: str | Sequence[str]) -> str:
    """Extrinsic Euler sequence of an ASF ``axis``/``order`` or a ``dof`` list.

    In the Acclaim/CMU convention an order ``XYZ`` (or dofs ``rx ry rz``) rotates
    about the fixed x axis first, then y, then z: ``R = Rz Ry Rx``, which is the
    extrinsic sequence ``"xyz"``.

    Parameters
    ----------
    order : str or sequence of str
        ``"XYZ"``-style axis order (case-insensitive), or dof names such as
        ``["rx", "ry", "rz"]``; translation dofs (``tx``..., ``l``) are skipped.

    Returns
    -------
    seq : str
        Lower-case sequence for :func:`quaternion_from_euler` (may be empty).

    Raises
    ------
    ValueError
        For characters or dof names that are not axes.
    """
    if isinstance(order, str):
        seq = order.strip().lower()
        if any(c not in _AXIS_INDEX for c in seq):
            raise InputError(f"order: expected ASF axis letters such as 'XYZ', got {order!r}")
    else:
        parts = []
        for dof in order:
            d = dof.strip().lower()
            if d in ("rx", "ry", "rz"):
                parts.append(d[1])
            elif d not in ("tx", "ty", "tz", "l"):
                raise InputError(f"order: unknown ASF dof {dof!r} (expected rx, ry, rz, tx, ty, tz or l)")
        seq = "".join(parts)
    if seq:
        _parse_sequence(seq)
    return seq
