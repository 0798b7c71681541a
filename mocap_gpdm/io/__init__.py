"""Mocap readers and writers: every format becomes a :class:`Clip` (DESIGN.md §2).

:class:`Clip` and :class:`Skeleton` live in :mod:`mocap_gpdm.core` (the layer below io
and kinematics) and are re-exported here; the readers and writers sit above them and
use :mod:`mocap_gpdm.kinematics` where they need positions.

* :func:`load_clip` picks the reader by suffix from the table of formats
  (:data:`~mocap_gpdm.io.formats.CLIP_FORMATS`): ``.bvh`` (:mod:`.bvh`), ``.amc`` with
  its ASF skeleton (:mod:`.asf_amc`), ``.c3d`` marker files (:mod:`.c3d`), and the
  ``.mcap`` files :func:`save_mcap` writes (:mod:`.mcap`).
* :func:`save_bvh` writes any single-root clip as BVH (ASF/AMC clips are converted
  with :func:`~mocap_gpdm.io.bvh.bvh_clip_from_clip`).
* Bad files raise :class:`MocapFormatError` naming file, line and problem.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

from ..core.clip import Clip, Skeleton
from ..errors import InputError
from .asf_amc import DEFAULT_AMC_FRAME_RATE, find_asf, read_amc, read_asf
from .bvh import bvh_clip_from_clip, read_bvh, save_bvh, write_bvh
from .errors import MocapFormatError
from .formats import CLIP_FORMATS, SUPPORTED_SUFFIXES, clip_format
from .mcap import read_mcap, save_mcap
from .parquet import read_dataset, read_index, read_parquet, save_parquet, write_index

__all__ = [
    "load_clip",
    "save_bvh",
    "save_mcap",
    "read_mcap",
    "save_parquet",
    "read_parquet",
    "read_dataset",
    "read_index",
    "write_index",
    "Clip",
    "Skeleton",
    "MocapFormatError",
    "read_bvh",
    "write_bvh",
    "bvh_clip_from_clip",
    "read_asf",
    "read_amc",
    "find_asf",
    "SUPPORTED_SUFFIXES",
    "sample_clip_path",
    "demo_clip_path",
    "DEFAULT_AMC_FRAME_RATE",
]


def load_clip(
    path: str | os.PathLike[str],
    skeleton: Skeleton | str | os.PathLike[str] | None = None,
    *,
    frame_rate: float | None = None,
) -> Clip:
    """Read a mocap clip, choosing the reader by the file's suffix.

    Parameters
    ----------
    path : str or PathLike
        A ``.bvh``, ``.amc``, ``.c3d`` file, or an ``.mcap`` or ``.parquet`` written by
        :func:`save_mcap` or :func:`save_parquet`.
    skeleton : Skeleton or str or PathLike, optional
        For ``.amc`` only: the skeleton, or the path of its ``.asf``. Without it
        the ASF is found by :func:`~mocap_gpdm.io.asf_amc.find_asf`: the ASF with
        the same stem, else the one named by the part before the first underscore
        (``07_01.amc`` → ``07.asf``), else the only ASF in the folder.
    frame_rate : float, optional
        Frames per second. AMC files store none: default 120 Hz. For BVH and C3D
        the file's own rate is used unless this is given.

    Returns
    -------
    clip : Clip

    Raises
    ------
    MocapFormatError
        For an unsupported suffix, a folder, a malformed file (including one whose
        joint positions are not finite), or an AMC without a skeleton.
    OSError
        When a file cannot be read (e.g. ``FileNotFoundError``).
    ValueError
        For a non-positive ``frame_rate``, or ``skeleton=`` with a non-AMC file.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    fmt = clip_format(suffix)
    if frame_rate is not None and not (float(frame_rate) > 0 and float(frame_rate) < float("inf")):
        raise InputError(f"frame_rate: expected a positive number of frames per second, got {frame_rate!r}")
    if skeleton is not None and (fmt is None or fmt.find_skeleton is None):
        with_skeleton = ", ".join(f.suffix for f in CLIP_FORMATS if f.find_skeleton is not None)
        raise InputError(f"skeleton= applies to {with_skeleton} files only, not {suffix or 'a file without suffix'}")
    if p.is_dir():
        raise MocapFormatError(str(p), f"is a folder, not a {suffix or 'mocap'} file")
    if fmt is not None and fmt.refusal:
        raise MocapFormatError(str(p), fmt.refusal)
    if fmt is None or fmt.read is None:
        raise MocapFormatError(
            str(p), f"unsupported file type {suffix or '(no suffix)'!r}; supported: {', '.join(SUPPORTED_SUFFIXES)}"
        )
    if fmt.find_skeleton is not None:  # a motion file whose skeleton is another file (AMC + ASF)
        return fmt.read(p, skeleton if skeleton is not None else fmt.find_skeleton(p), frame_rate=frame_rate)
    clip = fmt.read(p)
    if frame_rate is not None:
        clip = Clip(clip.skeleton, clip.values, 1.0 / float(frame_rate), clip.source)
    return clip


def demo_clip_path() -> Path:
    """The real walk shipped with the package for ``mocap-gpdm demo``: CMU 07_01 (AMC, with ``07.asf``).

    316 frames at 120 Hz of CMU subject 7 walking (Wang's GPDM example data); CMU's
    acknowledgement is in ``mocap_gpdm/data/CMU_ACKNOWLEDGEMENT.txt`` beside it.
    """
    return _package_data("07_01.amc", "the demo clip")


def sample_clip_path() -> Path:
    """The procedural BVH walk shipped with the package, for tests and examples.

    480 frames at 60 Hz of a 22-joint skeleton, generated by ``scripts/make_sample_data.py``.
    """
    return _package_data("sample_walk.bvh", "the sample clip")


def _package_data(name: str, what: str) -> Path:
    path = Path(str(files("mocap_gpdm") / "data" / name))
    if not path.is_file():  # pragma: no cover - a broken installation
        raise FileNotFoundError(f"{path}: {what} is missing from this installation of mocap_gpdm")
    return path
