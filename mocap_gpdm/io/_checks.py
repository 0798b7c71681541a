"""Checks every reader applies to what it read: a sane frame time, finite joint positions.

A file can hold values that are each a valid number and still describe nonsense:
``Frame Time: 1e300``, or offsets and root positions near ``1e308`` whose sums
overflow in forward kinematics. The readers refuse both with a
:class:`~mocap_gpdm.io.errors.MocapFormatError` naming the file.

Missing data is not nonsense: NaN values (invalid C3D markers, and MCAP files made
from them) give NaN positions in their frames, which is allowed; an infinite
position, or a NaN position in a frame without missing values, is not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..core.clip import Clip
from ..kinematics import joint_positions
from .errors import MocapFormatError

__all__ = ["MAX_FRAME_TIME", "check_frame_time", "check_finite_positions"]

#: Longest accepted time between frames, in seconds (one frame a minute).
MAX_FRAME_TIME = 60.0
#: Below this bound on every coordinate, forward kinematics cannot overflow.
_SAFE_MAGNITUDE = 1e300
#: Frames posed at once when forward kinematics has to be run (bounds memory).
_BLOCK_FRAMES = 4096


def check_frame_time(path: str, frame_time: float, what: str, line: int | None = None) -> float:
    """``frame_time`` if it lies in (0, :data:`MAX_FRAME_TIME`] seconds.

    Parameters
    ----------
    path : str
        The file, for the message.
    frame_time : float
        Seconds between frames.
    what : str
        Where the value came from, e.g. ``"'Frame Time:'"`` or ``"1 / POINT:RATE"``.
    line : int, optional
        1-based line of the value.

    Raises
    ------
    MocapFormatError
        For a frame time that is not a number of seconds in (0, 60].
    """
    if not (math.isfinite(frame_time) and 0.0 < frame_time <= MAX_FRAME_TIME):
        raise MocapFormatError(
            path, f"{what}: expected a frame time in (0, {MAX_FRAME_TIME:g}] seconds, got {frame_time!r}", line
        )
    return float(frame_time)


def _magnitudes(clip: Clip) -> np.ndarray:
    """The largest |component| of every offset, end-site offset and position channel (NaN counts 0)."""
    sk = clip.skeleton
    parts = [np.abs(sk.offsets).reshape(-1), np.abs(sk.end_site_offsets).reshape(-1)]
    cols = [c for j in range(sk.n_joints) for c in sk.channel_columns(j, "position")]
    if cols and clip.n_frames:
        parts.append(np.nan_to_num(np.abs(clip.values[:, cols]), nan=0.0, posinf=np.inf).max(axis=0))
    return np.nan_to_num(np.concatenate(parts), nan=np.inf)


def _magnitude_bound(clip: Clip) -> float:
    """An upper bound on |coordinate| of every joint and end-site position (file units).

    Rotations keep lengths, so a position is at most the sum of the lengths of the
    offsets (after the position channels replaced their components) on its chain;
    the sum over all joints bounds every chain.
    """
    with np.errstate(over="ignore"):
        return float(_magnitudes(clip).sum())


def check_finite_positions(clip: Clip, path: str, frame_lines: Sequence[int] | None = None) -> None:
    """Refuse a clip whose forward kinematics gives non-finite joint positions.

    Cheap in the usual case: when every offset and position value is small enough
    that no sum can overflow (see :func:`_magnitude_bound`) nothing is posed;
    otherwise the clip is posed in blocks of frames.

    Parameters
    ----------
    clip : Clip
    path : str
        The file, for the message.
    frame_lines : sequence of int, optional
        1-based line of each frame, named in the message when given (text formats).

    Raises
    ------
    MocapFormatError
        Naming the first frame and joint whose position is infinite, or NaN in a
        frame that has no missing (NaN) values.
    """
    if not np.isinf(clip.values).any() and _magnitude_bound(clip) < _SAFE_MAGNITUDE:
        return
    sk = clip.skeleton
    names = list(sk.joint_names) + [f"{sk.joint_names[p]} End Site" for p in sk.end_site_parents]
    for start in range(0, clip.n_frames, _BLOCK_FRAMES):
        part = clip.subsample(1, start, start + _BLOCK_FRAMES)
        with np.errstate(all="ignore"):
            pos = joint_positions(part, end_sites=True)
        missing = np.isnan(part.values).any(axis=1)
        bad = np.isinf(pos).any(axis=2) | (np.isnan(pos).any(axis=2) & ~missing[:, None])
        if bad.any():
            f, j = (int(i) for i in np.argwhere(bad)[0])
            frame = start + f
            line = frame_lines[frame] if frame_lines is not None else None
            raise MocapFormatError(
                path,
                f"frame {frame}: the position of {names[j]!r} is not finite (forward kinematics overflows: "
                f"offsets or position values up to {float(_magnitudes(clip).max(initial=0.0)):.3g} file units)",
                line,
            )
