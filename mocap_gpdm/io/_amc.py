"""The AMC (Acclaim motion) parser behind :func:`mocap_gpdm.io.asf_amc.read_amc`.

Splits the lines of an AMC file into frames (header keywords, consecutive frame
numbers, one line per bone with as many values as the bone has dofs, every bone
with dofs once per frame), then converts the values to a (frames, channels)
array in the skeleton's channel order, naming the first bad token's line when a
value is not a finite number. The format is described in :mod:`mocap_gpdm.io.asf_amc`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..core.clip import Skeleton
from ._text import plain_floats
from .errors import MocapFormatError

__all__ = ["_amc_frames", "_amc_values"]

#: A frame number: ASCII digits alone on a line (``str.isdigit`` also takes "²" and "٣").
_FRAME_NUMBER = re.compile(r"[0-9]+")


@dataclass
class _AmcFrames:
    """Tokens of every frame of an AMC file, per joint, with their line numbers."""

    tokens: list[list[list[str] | None]] = field(default_factory=list)
    lines: list[list[int]] = field(default_factory=list)
    start_lines: list[int] = field(default_factory=list)
    start_ids: list[int] = field(default_factory=list)
    last_id: int | None = None
    angle: str | None = None


def _close_frame(path: str, skeleton: Skeleton, fr: _AmcFrames, needed: list[int], at: int) -> None:
    """Check that the last frame read has values for every bone with dofs."""
    if not fr.tokens:
        return
    missing = [skeleton.joint_names[j] for j in needed if fr.tokens[-1][j] is None]
    if missing:
        raise MocapFormatError(path, f"frame {fr.last_id} (line {fr.start_lines[-1]}) has no values for {missing}", at)


def _amc_frames(path: str, lines: list[str], skeleton: Skeleton) -> _AmcFrames:
    """Split the AMC lines into frames, checking bone names and value counts."""
    index = {n: j for j, n in enumerate(skeleton.joint_names)}
    counts = [len(c) for c in skeleton.channels]
    needed = [j for j, c in enumerate(counts) if c]
    fr = _AmcFrames()
    for i, raw in enumerate(lines):
        n = i + 1
        toks = raw.split("#", 1)[0].split()
        if not toks:
            continue
        if toks[0].startswith(":"):
            if fr.tokens:
                raise MocapFormatError(path, f"header keyword {toks[0]!r} after the first frame", n)
            fr.angle = {":DEGREES": "deg", ":RADIANS": "rad"}.get(toks[0].upper(), fr.angle)
            continue
        if len(toks) == 1 and _FRAME_NUMBER.fullmatch(toks[0]):
            fid = int(toks[0])
            if fr.last_id is not None and fid != fr.last_id + 1:
                raise MocapFormatError(path, f"frame number {fid} follows {fr.last_id} (frames must be consecutive)", n)
            _close_frame(path, skeleton, fr, needed, n)
            fr.last_id = fid
            fr.tokens.append([None] * skeleton.n_joints)
            fr.lines.append([0] * skeleton.n_joints)
            fr.start_lines.append(n)
            fr.start_ids.append(fid)
            continue
        if not fr.tokens:
            raise MocapFormatError(path, f"expected a frame number before {toks[0]!r}", n)
        j = index.get(toks[0])
        if j is None and len(toks) == 1:  # e.g. a damaged frame number: "²" (str.isdigit() accepts it)
            raise MocapFormatError(
                path, f"{toks[0]!r} is neither a frame number (ASCII digits) nor a bone of {skeleton.name!r}", n
            )
        if j is None:
            raise MocapFormatError(path, f"bone {toks[0]!r} is not in the skeleton {skeleton.name!r}", n)
        if fr.tokens[-1][j] is not None:
            raise MocapFormatError(path, f"bone {toks[0]!r} appears twice in frame {fr.last_id}", n)
        if len(toks) - 1 != counts[j]:
            dofs = " ".join(skeleton.channels[j]) or "no dof"
            raise MocapFormatError(
                path, f"bone {toks[0]!r}: expected {counts[j]} values ({dofs}), got {len(toks) - 1}", n
            )
        fr.tokens[-1][j] = toks[1:]
        fr.lines[-1][j] = n
    if not fr.tokens:
        raise MocapFormatError(path, "no frames (missing frame data)", len(lines))
    _close_frame(path, skeleton, fr, needed, len(lines))
    return fr


def _amc_values(path: str, fr: _AmcFrames, skeleton: Skeleton) -> np.ndarray:
    """The frames' values as floats, shape (F, C), in the skeleton's channel order.

    Values must be plain finite decimal numbers (:func:`~mocap_gpdm.io._text.plain_floats`).
    """
    needed = [j for j, c in enumerate(skeleton.channels) if c]
    # Joint order is the skeleton's channel order, so the tokens can be flattened as they are.
    flat = [tok for frame in fr.tokens for j in needed for tok in frame[j]]  # type: ignore[union-attr]
    values, bad, reason = plain_floats(flat)
    if bad is None:
        return values.reshape(len(fr.tokens), skeleton.n_channels)
    f, k = divmod(bad, skeleton.n_channels)
    ends = np.cumsum([len(skeleton.channels[j]) for j in needed])
    j = needed[int(np.searchsorted(ends, k, side="right"))]
    raise MocapFormatError(path, f"frame {fr.start_ids[f]}, bone {skeleton.joint_names[j]!r}: {reason}", fr.lines[f][j])
