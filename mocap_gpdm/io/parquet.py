"""Clips as Parquet tables, and a folder of them as one dataset (DESIGN.md §11).

Layout of a table written by :func:`save_parquet` (one row per frame):

* ``clip`` (string, dictionary-encoded): the clip's name, e.g. its path below the dataset's
  ``clips/`` folder without the suffix (``xia/neutral_16_000``);
* ``frame`` (int64): the 0-based row of the clip; ``time`` (float64): ``frame · Δt`` in s;
* one float64 column per channel, ``JOINT.CHANNEL`` (``lfemur.Xrotation``), in the file's
  units (rotations in degrees, positions in the skeleton's length unit), NaN where a
  sample is missing;
* joint positions ``JOINT.x``, ``JOINT.y``, ``JOINT.z`` (float64) in metres, in the file's
  axes (forward kinematics; NaN where a marker is missing);
* schema metadata ``mocap_gpdm.clip``: JSON with ``format``, ``version``, ``skeleton`` (the
  JSON of :func:`~mocap_gpdm.core.clip.skeleton_to_dict`), ``frame_time`` (s, exact),
  ``source``, ``n_frames`` and ``first_frame`` (a C3D's own number of its first frame; 0
  otherwise);
* Snappy compression, statistics for the three fixed columns (filters on ``clip``,
  ``frame`` and ``time`` skip row groups).

:func:`read_parquet` reads the channels back exactly (the skeleton from the metadata, the
columns in its channel order; the file's claims are checked against what it holds).
:func:`write_index` writes ``DIR/index.parquet``, one row per table below ``DIR/clips/``,
and :func:`read_dataset` opens ``DIR/clips/`` as one :class:`pyarrow.dataset.Dataset`
(``.to_table()``, filters, ``.to_table().to_pandas()`` with pandas installed), the
columns of clips of different skeletons unified (absent ones null).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from ..atomic import atomic_path, atomic_write_bytes
from ..core.clip import Clip, Skeleton
from ..kinematics import joint_positions
from ._checks import check_frame_time
from ._skeleton_json import skeleton_from_json, skeleton_json
from ._text import plain_float, plain_int
from .errors import MocapFormatError

__all__ = [
    "CLIPS_FOLDER",
    "INDEX_NAME",
    "channel_column_names",
    "index_row",
    "read_dataset",
    "read_index",
    "read_parquet",
    "save_parquet",
    "write_index",
]

#: The schema metadata key of a clip table, and the format and version it holds.
METADATA_KEY = b"mocap_gpdm.clip"
FORMAT, VERSION = "mocap_gpdm.clip.parquet", 1
#: Where a dataset keeps its clip tables, and its index, below the dataset folder.
CLIPS_FOLDER, INDEX_NAME = "clips", "index.parquet"
_FIXED = ("clip", "frame", "time")


def channel_column_names(sk: Skeleton) -> list[str]:
    """``JOINT.CHANNEL`` for every channel of the skeleton ``sk``, in channel order."""
    return [f"{sk.joint_names[j]}.{c}" for j in range(sk.n_joints) for c in sk.channels[j]]


def save_parquet(clip: Clip, path: str | os.PathLike[str], *, name: str | None = None, first_frame: int = 0) -> Path:
    """Write ``clip`` as a Parquet table (layout in the module docstring), atomically.

    Parameters
    ----------
    clip : Clip
    path : str or PathLike
        Destination, replaced if it exists.
    name : str, optional
        The ``clip`` column (default: the stem of ``clip.source``, else of ``path``).
    first_frame : int
        The file's own number of its first frame (C3D), kept in the metadata.

    Returns
    -------
    Path
    """
    path = Path(path)
    sk = clip.skeleton
    n = clip.n_frames
    name = name if name is not None else Path(clip.source).stem if clip.source else path.stem
    names = [*_FIXED, *channel_column_names(sk), *(f"{j}.{a}" for j in sk.joint_names for a in "xyz")]
    if len(set(names)) != len(names):
        raise MocapFormatError(path, "joint and channel names give repeated column names; cannot write a table")
    channels = np.ascontiguousarray(clip.values.T)  # (C, n): every column contiguous
    metres = np.ascontiguousarray((joint_positions(clip) * sk.metres_per_unit).transpose(1, 2, 0)).reshape(-1, n)
    arrays = [pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, dtype=np.int32)), pa.array([name])),
              pa.array(np.arange(n, dtype=np.int64)), pa.array(np.arange(n) * clip.frame_time),
              *map(pa.array, channels), *map(pa.array, metres)]  # fmt: skip
    meta = {"format": FORMAT, "version": VERSION, "skeleton": skeleton_json(sk), "frame_time": repr(clip.frame_time),
            "source": str(clip.source or ""), "n_frames": n, "first_frame": int(first_frame)}  # fmt: skip
    table = pa.Table.from_arrays(arrays, names=names).replace_schema_metadata({METADATA_KEY: json.dumps(meta).encode()})
    sink = pa.BufferOutputStream()  # in memory, then one write: pyarrow's own file output costs a millisecond more
    # snappy and statistics of the fixed columns only: zstd and per-column statistics cost 10× the writing
    # of a few hundred float columns, for files a tenth smaller
    pq.write_table(table, sink, compression="snappy", write_statistics=list(_FIXED), use_dictionary=["clip"])
    atomic_write_bytes(path, sink.getvalue())
    return path


def index_row(clip: Clip, name: str, first_frame: int = 0) -> dict[str, Any]:
    """The row of :func:`write_index` for ``clip`` saved as table ``name`` (without its ``path``)."""
    sk = clip.skeleton
    return {"clip": name, "source": str(clip.source or ""), **_index_fields(sk, clip.n_frames, clip.frame_time),
            "first_frame": int(first_frame)}  # fmt: skip


def _index_fields(sk: Skeleton, n: int, frame_time: float) -> dict[str, Any]:
    return {"n_frames": int(n), "frame_time": float(frame_time), "frame_rate": 1.0 / frame_time,
            "duration": n * frame_time, "n_joints": sk.n_joints, "n_channels": sk.n_channels, "skeleton": sk.name,
            "length_unit": sk.length_unit, "markers": bool(sk.is_marker_set)}  # fmt: skip


def read_parquet(path: str | os.PathLike[str]) -> Clip:
    """Read a table written by :func:`save_parquet` back as the clip (channels exactly).

    Raises
    ------
    MocapFormatError
        For a file that is not Parquet, a table without the metadata, or one whose
        columns, rows or metadata do not agree.
    """
    path = str(path)
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise MocapFormatError(path, f"not a readable Parquet file ({_one_line(exc)})") from None
    meta = _metadata(path, table.schema)
    skeleton = skeleton_from_json(path, meta["skeleton"])
    frame_time = check_frame_time(path, plain_float(meta["frame_time"]), "the metadata's frame_time")
    n = table.num_rows
    if plain_int(str(meta["n_frames"])) != n:
        raise MocapFormatError(path, f"the metadata says {meta['n_frames']} frames, the table has {n} rows")
    frames = table.column("frame").to_numpy() if "frame" in table.column_names else None
    if frames is None or not np.array_equal(frames, np.arange(n)):
        raise MocapFormatError(path, "the frame column is not 0, 1, 2, ... (rows missing or out of order?)")
    values = np.empty((n, skeleton.n_channels))
    for col, label in enumerate(channel_column_names(skeleton)):
        if label not in table.column_names:
            raise MocapFormatError(path, f"no column {label!r} for channel {col} of the metadata's skeleton")
        column = table.column(label)
        if not pa.types.is_float64(column.type):
            raise MocapFormatError(path, f"column {label!r} holds {column.type}, not float64 channel values")
        values[:, col] = column.to_numpy(zero_copy_only=False)
    return Clip(skeleton, values, frame_time, path)


def _metadata(path: str, schema: pa.Schema) -> dict[str, Any]:
    raw = (schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise MocapFormatError(path, f"a Parquet table without {METADATA_KEY.decode()!r} metadata (not a clip table)")
    try:
        meta = json.loads(raw)
    except ValueError as exc:
        raise MocapFormatError(path, f"the {METADATA_KEY.decode()!r} metadata is not JSON ({exc})") from None
    keys = ("format", "version", "skeleton", "frame_time", "n_frames")
    if not isinstance(meta, dict) or any(k not in meta for k in keys) or meta["format"] != FORMAT:
        raise MocapFormatError(path, f"the {METADATA_KEY.decode()!r} metadata is not a {FORMAT} record")
    if meta["version"] != VERSION:
        raise MocapFormatError(path, f"version {meta['version']!r} of {FORMAT}; this mocap_gpdm reads {VERSION}")
    return meta


def _tables(folder: Path) -> list[Path]:
    clips = folder / CLIPS_FOLDER
    if not clips.is_dir():
        raise MocapFormatError(folder, f"not a dataset folder: no {CLIPS_FOLDER}/ folder of clip tables in it")
    return sorted(p for p in clips.rglob("*.parquet") if p.is_file() and not p.name.startswith("."))


def write_index(folder: str | os.PathLike[str], known: Mapping[str, Mapping[str, Any]] | None = None) -> Path:
    """Write ``folder/index.parquet``: one row per clip table below ``folder/clips/`` (from their metadata).

    Columns: ``clip``, ``path`` (below ``folder``), ``source``, ``n_frames``, ``frame_time``
    (s), ``frame_rate`` (Hz), ``duration`` (s), ``n_joints``, ``n_channels``, ``skeleton``
    (its name), ``length_unit``, ``markers`` (a marker set), ``first_frame``.

    ``known`` maps a table's ``path`` to its row as :func:`index_row` gave it when the table
    was written (a conversion keeps them in its manifest); those tables are not read again.
    """
    folder = Path(folder)
    rows: dict[str, list[Any]] = {k: [] for k in _INDEX_COLUMNS}
    for table_path in _tables(folder):
        rel = table_path.relative_to(folder).as_posix()
        row = dict(known[rel]) if known and rel in known else _read_index_row(table_path)
        row["path"] = rel
        for key in _INDEX_COLUMNS:
            rows[key].append(row[key])
    path = folder / INDEX_NAME
    with atomic_path(path) as tmp:
        pq.write_table(pa.table(rows), tmp, compression="zstd")
    return path


_INDEX_COLUMNS = ("clip", "path", "source", "n_frames", "frame_time", "frame_rate", "duration", "n_joints",
                  "n_channels", "skeleton", "length_unit", "markers", "first_frame")  # fmt: skip


def _read_index_row(table_path: Path) -> dict[str, Any]:
    meta = _metadata(str(table_path), pq.read_schema(table_path))
    sk = skeleton_from_json(str(table_path), meta["skeleton"])
    n = int(meta["n_frames"])
    name = pq.read_table(table_path, columns=["clip"]).column("clip")
    fields = _index_fields(sk, n, plain_float(meta["frame_time"]))
    return {"clip": name[0].as_py() if n else table_path.stem, "source": meta.get("source", ""), **fields,
            "first_frame": int(meta.get("first_frame", 0))}  # fmt: skip


def read_index(folder: str | os.PathLike[str]) -> pa.Table:
    """The index of a dataset folder (:func:`write_index`) as a table."""
    path = Path(folder) / INDEX_NAME
    if not path.is_file():
        raise MocapFormatError(folder, f"no {INDEX_NAME} in this folder (write it with write_index)")
    return pq.read_table(path)


def read_dataset(folder: str | os.PathLike[str]) -> pads.Dataset:
    """Every clip table below ``folder/clips/`` as one :class:`pyarrow.dataset.Dataset`.

    Its schema is the union of the tables' columns (the fixed ones, then each skeleton's
    channels and joint positions; a clip without a column reads it as null), without
    the per-clip metadata (:func:`read_parquet` reads one clip with its skeleton).
    """
    folder = Path(folder)
    tables = _tables(folder)
    if not tables:
        raise MocapFormatError(folder, f"no clip tables below {CLIPS_FOLDER}/")
    schema = pa.unify_schemas([pq.read_schema(p).remove_metadata() for p in tables])
    return pads.dataset([str(p) for p in tables], schema=schema, format="parquet")


def _one_line(message: object) -> str:
    return " ".join(str(message).split())
