"""Rotation and heading maths shared by encoding and decoding.

The root of a skeleton clip: its world position from the channels, its world
rotation (``C q C⁻¹`` for an ASF ``axis``), the intrinsic heading sequence
``(up, a, b)``, rotations about one coordinate axis and of horizontal vectors by
the heading; and Euler angles of quaternion trajectories that are continuous over
frames (Tait-Bryan branch, unwrapping and 2π shift to a reference). These are
computations on checked arrays, without validation.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..core.clip import POSITION_CHANNELS, Skeleton
from ..geometry import euler_from_quaternion, quaternion_conjugate, quaternion_product

__all__ = [
    "_AXES",
    "_heading_sequence",
    "_root_positions",
    "_conjugate_by_axis",
    "_axis_quaternion",
    "_rotate_horizontal",
    "_continuous_euler",
]

Array = npt.NDArray[np.float64]

_AXES = "XYZ"
_TWO_PI = 2.0 * np.pi


def _heading_sequence(up_axis: str) -> str:
    """Intrinsic sequence (up, a, b), cyclic: x → XYZ, y → YZX, z → ZXY."""
    u = "xyz".index(up_axis)
    return "".join(_AXES[(u + k) % 3] for k in range(3))


def _root_positions(values: Array, skeleton: Skeleton, j: int) -> Array:
    """World position of a parentless joint: its offset with position channels substituted, (F, 3)."""
    p = np.repeat(np.asarray(skeleton.offsets[j], dtype=np.float64)[None, :], values.shape[0], axis=0)
    start = int(skeleton.channel_starts[j])
    for c in skeleton.channel_columns(j, "position"):
        p[:, POSITION_CHANNELS.index(skeleton.channels[j][c - start])] = values[:, c]
    return p


def _conjugate_by_axis(q: Array, c: Array, inverse: bool = False) -> Array:
    """``C q C⁻¹`` (or ``C⁻¹ q C``): a joint's local rotation in its parent's frame (ASF ``axis``)."""
    c = np.asarray(c, dtype=np.float64)
    if np.allclose(c, [1.0, 0.0, 0.0, 0.0], rtol=0.0, atol=0.0):
        return q
    c_inv = quaternion_conjugate(c)
    if inverse:
        c, c_inv = c_inv, c
    return quaternion_product(quaternion_product(c, q), c_inv)


def _axis_quaternion(angle: Array, axis: int) -> Array:
    """Rotations by ``angle`` (radians) about coordinate axis ``axis``, shape (..., 4)."""
    angle = np.asarray(angle, dtype=np.float64)
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(0.5 * angle)
    q[..., 1 + axis] = np.sin(0.5 * angle)
    return q


def _rotate_horizontal(v: Array, angle: Array) -> Array:
    """Rotate (h1, h2) components by ``angle`` about the up axis, with (u, h1, h2) cyclic: (N, 2)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], axis=1)


def _wrap(a: Array) -> Array:
    """Angles to [-π, π)."""
    return (a + np.pi) % _TWO_PI - np.pi


def _complete_sequence(seq: str) -> str:
    """A 1- or 2-axis sequence extended by the missing axes to a Tait-Bryan sequence."""
    axes = seq.lower()
    full = axes + "".join(a for a in "xyz" if a not in axes)[: 3 - len(axes)]
    return full.upper() if seq.isupper() else full


def _continuous_euler(q: Array, seq: str, reference: Array | None = None) -> Array:
    """Euler angles of unit quaternions (F, 4) in ``seq`` (1-3 distinct axes), continuous over frames.

    For three axes the Tait-Bryan branch ``(a, b, c) ~ (a + π, π - b, c + π)`` is
    chosen for continuity from frame to frame and, at frame 0, nearest to
    ``reference`` (radians, shape (k,)); for fewer axes the branch whose extra
    angles vanish. Angles are then unwrapped and shifted by multiples of 2π so that
    frame 0 is nearest to ``reference``. Returns shape (F, len(seq)).
    """
    k = len(seq)
    a = euler_from_quaternion(q, _complete_sequence(seq))
    alt = np.stack([a[:, 0] + np.pi, np.pi - a[:, 1], a[:, 2] + np.pi], axis=1)
    if k == 3:
        first = 0
        if reference is not None:
            first = int(np.sum(_wrap(alt[0] - reference) ** 2) < np.sum(_wrap(a[0] - reference) ** 2))
        flips = np.zeros(a.shape[0], dtype=np.intp)
        if a.shape[0] > 1:
            same = np.sum(_wrap(a[1:] - a[:-1]) ** 2, axis=1)
            switch = np.sum(_wrap(alt[1:] - a[:-1]) ** 2, axis=1)
            flips[1:] = switch < same
        branch = (first + np.cumsum(flips)) % 2 == 1
    else:
        branch = np.sum(np.abs(_wrap(alt[:, k:])), axis=1) < np.sum(np.abs(_wrap(a[:, k:])), axis=1)
    angles = np.unwrap(np.where(branch[:, None], alt, a)[:, :k], axis=0)
    if reference is not None:
        angles += _TWO_PI * np.round((np.asarray(reference) - angles[0]) / _TWO_PI)
    return angles
