"""The table of clip file formats: suffix → reader, writer, and whether ``convert`` takes it.

Every decision by file type reads :data:`CLIP_FORMATS` instead of a list or an
``if suffix == ...`` chain of its own: :func:`~mocap_gpdm.io.load_clip` picks the
reader (and :data:`~mocap_gpdm.io.SUPPORTED_SUFFIXES` is the suffixes with one), and
:mod:`mocap_gpdm.convert` takes its inputs (``convert_input``) and its ``--to``
targets from here: every format with a writer is one, and ``convert`` adds the two
outputs that live above io (rerun recordings and observation sets) as
:class:`ClipFormat` records of its own. Adding a format is one row here.

===========  =====================  ===========  =============  ==============
suffix       read                   write        convert input  skeleton file
===========  =====================  ===========  =============  ==============
``.bvh``     :func:`.read_bvh`      save_bvh     yes
``.amc``     :func:`.read_amc`                   yes            ``.asf``
``.c3d``     :func:`.read_c3d`                   yes
``.mcap``    :func:`.read_mcap`     save_mcap    yes
``.parquet`` :func:`.read_parquet`  save_parquet
``.asf``     (a skeleton only: refused with a message)
===========  =====================  ===========  =============  ==============
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..core.clip import Clip
from .asf_amc import find_asf, read_amc
from .bvh import read_bvh, save_bvh
from .c3d import read_c3d
from .mcap import read_mcap, save_mcap
from .parquet import read_parquet, save_parquet

__all__ = ["ClipFormat", "CLIP_FORMATS", "SUPPORTED_SUFFIXES", "clip_format"]


@dataclass(frozen=True)
class ClipFormat:
    """One file format: how a clip is read from it and written to it.

    Parameters
    ----------
    name : str
        Short name, also the ``--to`` value of ``mocap-gpdm convert`` (``"bvh"``).
    suffix : str
        The file suffix, lower case with its dot (``".bvh"``); matched in any case.
    description : str
        What the format is, for messages and help.
    read : callable or None
        ``read(path) -> Clip``; for a format with ``find_skeleton``,
        ``read(path, skeleton, frame_rate=None) -> Clip``. None when the file is not
        read as a clip.
    write : callable or None
        ``write(clip, path)``, atomic. None when there is no writer.
    convert_input : bool
        Whether ``mocap-gpdm convert`` takes files of this format as inputs.
    find_skeleton : callable or None
        For motion formats whose skeleton is a separate file (AMC with its ASF):
        ``find_skeleton(path) -> Path`` finds that file next to the motion file.
    refusal : str
        For a suffix that is known but not read as a clip (``.asf``): why, as
        :func:`~mocap_gpdm.io.load_clip` says it.
    """

    name: str
    suffix: str
    description: str
    read: Callable[..., Clip] | None = None
    write: Callable[[Clip, str | os.PathLike[str]], object] | None = None
    convert_input: bool = False
    find_skeleton: Callable[[Path], Path] | None = None
    refusal: str = ""


#: Every file format io knows, in the order messages list them.
CLIP_FORMATS: tuple[ClipFormat, ...] = (
    ClipFormat("bvh", ".bvh", "BVH (Biovision hierarchy)", read=read_bvh, write=save_bvh, convert_input=True),
    ClipFormat(
        "amc",
        ".amc",
        "CMU AMC motion (with its ASF skeleton)",
        read=read_amc,
        convert_input=True,
        find_skeleton=find_asf,
    ),
    ClipFormat("c3d", ".c3d", "C3D marker trajectories", read=read_c3d, convert_input=True),
    ClipFormat("mcap", ".mcap", "MCAP written by mocap_gpdm", read=read_mcap, write=save_mcap, convert_input=True),
    ClipFormat(
        "parquet",
        ".parquet",
        "Parquet clip table (channels and joint positions)",
        read=read_parquet,
        write=save_parquet,
    ),  # fmt: skip
    ClipFormat(
        "asf",
        ".asf",
        "CMU ASF skeleton",
        refusal="an .asf file holds a skeleton only; load one of its .amc motion files",
    ),
)

#: File suffixes :func:`~mocap_gpdm.io.load_clip` reads (any letter case): the formats with a reader.
SUPPORTED_SUFFIXES: tuple[str, ...] = tuple(f.suffix for f in CLIP_FORMATS if f.read is not None)

_BY_SUFFIX = {f.suffix: f for f in CLIP_FORMATS}


def clip_format(suffix: str) -> ClipFormat | None:
    """The format of a file suffix (``".bvh"``, any letter case, e.g. ``Path(p).suffix``), or None."""
    return _BY_SUFFIX.get(suffix.lower())
