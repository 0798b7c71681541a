"""Acclaim ASF (skeleton) and AMC (motion) reader, as written by VICON for the CMU database.

ASF
---
Sections ``:version``, ``:name``, ``:units``, ``:documentation``, ``:root``,
``:bonedata``, ``:hierarchy`` (and ``:skin``, ignored). ``#`` starts a comment;
commas and parentheses count as whitespace (Acclaim spec v1.10).

* ``:units`` — ``length L`` says that the file's numbers are inches times L (the
  spec's example: ``length 2.54`` means data in cm, local units in inches). CMU
  files have ``length 0.45``, so one file unit is 1/0.45 inch and
  ``metres_per_unit = 0.0254 / 0.45 ≈ 0.05644``; ``length_unit`` is recorded as
  ``"in/0.45"`` (``"in"`` for L = 1). ``angle deg|rad`` applies to ``axis``,
  ``orientation`` and (unless the AMC says ``:DEGREES``/``:RADIANS``) the AMC values.
* ``:root`` — ``order`` (e.g. ``TX TY TZ RX RY RZ``: the AMC value order, and the
  rotation order about fixed axes), ``axis`` (the order of ``orientation``),
  ``position``, ``orientation``.
* bones — ``direction`` (unit vector in world axes at rest), ``length``,
  ``axis a b c XYZ`` (the bone's local frame ``C``; value k is the angle about the
  k-th letter), all three required; ``dof`` (subset of ``rx ry rz`` in AMC order), ``limits``, ``id``,
  ``bodymass``, ``cofmass``. Bones may lack ``dof`` (CMU's ``lhipjoint``).
* all orders are **extrinsic**: ``XYZ`` (or dofs ``rx ry rz``) means ``R = Rz Ry Rx``
  (:func:`~mocap_gpdm.geometry.euler_sequence_from_asf_order`).

The :class:`~mocap_gpdm.core.clip.Skeleton` has the joint ``root`` first, then the
bones in ``:bonedata`` order (reordered only where a parent would otherwise follow
its child), ``offset_frame="joint"`` (offsets ``direction * length``, positions are
bone tips: ``M_j = M_parent C_j L_j C_j⁻¹``, ``tip_j = tip_parent + M_j offset_j``),
channels in the BVH vocabulary (``rx`` → ``Xrotation``, ``TX`` → ``Xposition``),
lower-case extrinsic Euler sequences, and ``axis_rotations`` ``C_j``. The root's
offset is its ``position`` and its ``C`` its ``orientation``; the root's
translation channels replace the position, as for every format. Up axis y (CMU).

AMC
---
Header keywords (``:FULLY-SPECIFIED``, ``:DEGREES``, ``:RADIANS``), then frames: a
frame number alone on a line followed by one line per bone, ``name v1 v2 ...``,
with as many values as the bone has dofs. Frame numbers must run consecutively.
Every bone with dofs must appear exactly once per frame. AMC files carry no frame
rate: the caller gives it (default 120 Hz, CMU's usual rate).

The parsers themselves are in :mod:`mocap_gpdm.io._asf` and :mod:`mocap_gpdm.io._amc`;
this module holds the public readers.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..core.clip import Clip, Skeleton
from ..errors import InputError
from ._amc import _amc_frames, _amc_values
from ._asf import _read_asf
from ._checks import check_finite_positions
from ._text import read_text
from .errors import MocapFormatError

__all__ = ["read_asf", "read_amc", "find_asf", "DEFAULT_AMC_FRAME_RATE"]

#: Frame rate assumed for AMC files when the caller gives none (CMU captured at 120 Hz).
DEFAULT_AMC_FRAME_RATE = 120.0


def read_asf(path: str | os.PathLike[str]) -> Skeleton:
    """Read an Acclaim skeleton file.

    Parameters
    ----------
    path : str or PathLike
        The ``.asf`` file.

    Returns
    -------
    skeleton : Skeleton
        ``offset_frame="joint"``; joint ``root`` first; offsets in file length units
        (``direction * length``); extrinsic Euler sequences; ASF axis rotations
        ``C_j`` as unit quaternions (w, x, y, z). See the module docstring.

    Raises
    ------
    MocapFormatError
        For a malformed file, naming file, line and problem.
    """
    return _read_asf(path)[0]


def read_amc(
    path: str | os.PathLike[str],
    skeleton: Skeleton | str | os.PathLike[str],
    *,
    frame_rate: float | None = None,
    angle_unit: str | None = None,
) -> Clip:
    """Read an Acclaim motion file against its skeleton.

    Parameters
    ----------
    path : str or PathLike
        The ``.amc`` file.
    skeleton : Skeleton or str or PathLike
        The skeleton (from :func:`read_asf`) or the path of its ``.asf`` file.
    frame_rate : float, optional
        Frames per second; AMC files do not store it. Default
        :data:`DEFAULT_AMC_FRAME_RATE` (120 Hz).
    angle_unit : {"deg", "rad"}, optional
        Unit of the AMC's rotation values. Default: the AMC's ``:DEGREES`` /
        ``:RADIANS`` keyword, else the ASF's ``angle`` (when ``skeleton`` is a
        path), else degrees.

    Returns
    -------
    clip : Clip
        ``values`` of shape (frames, channels): per joint, its dof values in the
        ASF's dof order (root: ``order``), rotations converted to degrees, lengths
        in the ASF's unit; ``frame_time = 1 / frame_rate``.

    Raises
    ------
    MocapFormatError
        For a malformed AMC or one that does not match the skeleton (unknown bone,
        wrong number of values, missing bones or frames).
    """
    spath = str(path)
    asf_angle = None
    if not isinstance(skeleton, Skeleton):
        skeleton, asf_angle = _read_asf(skeleton)
    rate = DEFAULT_AMC_FRAME_RATE if frame_rate is None else float(frame_rate)
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"frame_rate: expected a positive number of frames per second, got {frame_rate!r}")
    if angle_unit not in (None, "deg", "rad"):
        raise InputError(f"angle_unit: expected 'deg' or 'rad', got {angle_unit!r}")
    lines = read_text(spath).split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    frames = _amc_frames(spath, lines, skeleton)
    values = _amc_values(spath, frames, skeleton)
    unit = angle_unit or frames.angle or asf_angle or "deg"
    if unit == "rad":
        rot = np.concatenate([skeleton.channel_columns(j, "rotation") for j in range(skeleton.n_joints)])
        values[:, rot.astype(np.intp)] = np.rad2deg(values[:, rot.astype(np.intp)])
    clip = Clip(skeleton, values, 1.0 / rate, source=spath)
    check_finite_positions(clip, spath, frames.start_lines)
    return clip


def find_asf(amc_path: str | os.PathLike[str]) -> Path:
    """The skeleton file of an AMC file, by the rules of DESIGN.md §6.

    Tried in turn: the ASF with the same stem (``07_01.asf``), the one named by the
    part before the first underscore (``07_01.amc`` → ``07.asf``), the only ASF in
    the AMC's folder. Suffixes match in any letter case.

    Raises
    ------
    MocapFormatError
        When none is found, saying what was tried.
    """
    amc = Path(amc_path)
    folder = amc.parent
    asfs = sorted(p for p in folder.glob("*") if p.suffix.lower() == ".asf" and p.is_file())
    by_stem = {p.stem: p for p in asfs}
    tried = [f"{amc.stem}.asf"]
    if amc.stem in by_stem:
        return by_stem[amc.stem]
    if "_" in amc.stem:
        prefix = amc.stem.split("_", 1)[0]
        tried.append(f"{prefix}.asf")
        if prefix in by_stem:
            return by_stem[prefix]
    if len(asfs) == 1:
        return asfs[0]
    tried.append(f"the only .asf in {str(folder)!r} (found {len(asfs)})")
    hint = " (name the .asf: --skeleton on the command line, skeleton= in Python)"
    raise MocapFormatError(str(amc), "no skeleton file found; tried " + ", ".join(tried) + hint)
