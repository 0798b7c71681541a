"""Clips as MCAP files that round-trip exactly and that rerun shows as moving skeletons.

Layout of a file written by :func:`save_mcap` (profile ``ros2``, messages in CDR, schemas
as ROS 2 ``.msg`` text, so that no ROS installation is needed to read or write them):

* metadata record ``mocap_gpdm.clip``: ``format``, ``version``, ``skeleton`` (JSON of
  :func:`~mocap_gpdm.core.clip.skeleton_to_dict`), ``frame_time`` (seconds), ``source``,
  ``n_frames``, ``n_channels``;
* topic ``/mocap/frame``, schema ``mocap_gpdm/msg/Frame``: one message per frame with the
  frame index, its time (s), the raw channel values (float64, what the round trip reads),
  the root translation and the joint positions (file units) and the local joint rotations
  (quaternions wxyz, flattened);
* topic ``/mocap/joints``, schema ``sensor_msgs/msg/PointCloud2``: the joint positions in
  metres, float32, frame ``world`` (the roots' parent in ``/tf``, :func:`tf_frame_names`),
  turned so that z is up (ROS REP 103; a y-up file maps ``(x, y, z) → (x, -z, y)``), which
  rerun decodes into ``Points3D``;
* topic ``/tf``, schema ``tf2_msgs/msg/TFMessage`` (DESIGN.md §13): per frame one transform
  per joint, child frame the joint's name, parent frame its parent's name (a root's:
  ``world``), in metres with z up, composing to the joint positions of ``/mocap/joints``
  (float64); rerun makes it a tree of ``Transform3D`` frames, Foxglove a transform tree.

Message log and publish times, and the header stamps, are the frame times from
:data:`EPOCH_NS` (2000-01-01 00:00:00 UTC; ``start_ns`` chooses another start). ``rerun
FILE.mcap`` (or ``rerun mcap convert FILE.mcap -o FILE.rrd``) shows the joints moving as
points and as a transform tree over the ``message_log_time`` timeline, and the frames as
queryable ``mocap_gpdm.msg.Frame`` structs. Chunks are lz4-compressed (the float64
channels compress by a quarter; zstd gains 8 % more for four times the time);
the records are laid out by :mod:`~mocap_gpdm.io._mcap_writer` and the ROS 2 messages
encoded by :mod:`~mocap_gpdm.io._ros2`, for all frames at once.

A written file is covered by CRCs (chunk CRCs, the data-section CRC, which also covers the
metadata record, and the summary CRC); :func:`read_mcap` checks them all and the records
around them, so a damaged file is refused instead of loading altered values.
"""

from __future__ import annotations

import io as _io
import os
import struct
import zlib
from pathlib import Path

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message, Metadata
from mcap.stream_reader import StreamReader

from .. import __version__
from ..atomic import atomic_path
from ..core.clip import Clip, Skeleton
from ..errors import InputError
from ..geometry.quaternion import _qmul, _rotate
from ..kinematics import local_and_world_poses, local_offsets
from ._checks import check_finite_positions, check_frame_time
from ._mcap_writer import McapChannel, McapSchema, mcap_file
from ._ros2 import POINTCLOUD2_MSG, TFMESSAGE_MSG, _CdrReader, _CdrRows, pointcloud_messages, tf_messages
from ._skeleton_json import skeleton_from_json, skeleton_json
from ._text import plain_float, plain_int, read_bytes
from .errors import MocapFormatError

__all__ = [
    "save_mcap",
    "read_mcap",
    "tf_frame_names",
    "EPOCH_NS",
    "FRAME_TOPIC",
    "JOINTS_TOPIC",
    "TF_TOPIC",
    "MAX_CHUNK_BYTES",
    "WORLD_FRAME",
]

FORMAT, VERSION = "mocap_gpdm.clip", "1"
FRAME_TOPIC, JOINTS_TOPIC, TF_TOPIC = "/mocap/frame", "/mocap/joints", "/tf"
FRAME_SCHEMA = "mocap_gpdm/msg/Frame"
FRAME_MSG = """\
# One frame of a mocap clip (mocap_gpdm): raw channel values and what they mean.
uint32 index
float64 time
float64[] values
float64[] root_translation
float64[] joint_positions
float64[] local_rotations
"""


def _frame_messages(times: np.ndarray, values: np.ndarray, root: np.ndarray, positions: np.ndarray,
                    rotations: np.ndarray) -> np.ndarray:  # fmt: skip
    """The ``mocap_gpdm/msg/Frame`` messages of every frame, shape (frames, bytes)."""
    n = times.shape[0]
    w = _CdrRows(n)
    w.u32(np.arange(n))
    w.f64(times)
    for a in (values, root, positions, rotations):
        w.f64_array(np.reshape(a, (n, -1)))
    return w.rows()


def _z_up(xyz: np.ndarray, up_axis: str) -> np.ndarray:
    """Rotate positions (..., 3) so that the file's up axis becomes z (a proper rotation)."""
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    if up_axis == "y":  # +90° about x
        return np.stack([x, -z, y], axis=-1)
    if up_axis == "x":  # -90° about y
        return np.stack([-z, y, x], axis=-1)
    return xyz


#: Where the log times of a written file start: 2000-01-01 00:00:00 UTC, in ns since the Unix epoch.
EPOCH_NS = 946_684_800 * 10**9
#: The fixed frame of ``/mocap/joints`` and the parent of the roots' transforms in ``/tf``.
WORLD_FRAME = "world"
_Z_UP = {"x": np.array([np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0]), "y": np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0]),
         "z": np.array([1.0, 0.0, 0.0, 0.0])}  # fmt: skip


def tf_frame_names(skeleton: Skeleton) -> tuple[list[str], list[str]]:
    """``(parent frame ids, child frame ids)`` of the joints' transforms in ``/tf``.

    A joint's frame is its name (``joint_J`` for an empty one), a root's parent is
    :data:`WORLD_FRAME` (``world_`` and more underscores while a joint has that name).
    """
    children = [name or f"joint_{j}" for j, name in enumerate(skeleton.joint_names)]
    world = WORLD_FRAME
    while world in children:
        world += "_"
    return [world if p < 0 else children[p] for p in skeleton.parents], children


def _tf_poses(local_q: np.ndarray, world_q: np.ndarray, xyz_m: np.ndarray, offsets_m: np.ndarray,
              skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Every joint's pose in its parent's frame (a root's in the z-up world): translations (F, J, 3) m, rotations.

    A child's pose relative to its parent is what the forward kinematics composed: its local
    rotation, and its offset (metres), in the parent's frame already or, for offsets in the
    joint's own frame (ASF), turned by the local rotation. Only the roots need the z-up world.
    """
    t, r = offsets_m.copy(), local_q.copy()
    if skeleton.offset_frame == "joint":
        t = _rotate(local_q, t)
    roots = np.flatnonzero(np.asarray(skeleton.parents) < 0)
    t[:, roots] = xyz_m[:, roots]
    r[:, roots] = _qmul(np.broadcast_to(_Z_UP[skeleton.up_axis], world_q[:, roots].shape), world_q[:, roots])
    return t, r


def save_mcap(clip: Clip, path: str | os.PathLike[str], *, start_ns: int = EPOCH_NS) -> Path:
    """Write ``clip`` as an MCAP file (layout in the module docstring), atomically.

    Parameters
    ----------
    clip : Clip
    path : str or PathLike
        Destination, replaced if it exists.
    start_ns : int
        Log time of the first frame, ns since the Unix epoch (default :data:`EPOCH_NS`,
        2000-01-01 UTC); frame ``i`` is at ``start_ns + round(i · frame_time · 1e9)``.

    Returns
    -------
    Path
    """
    path = Path(path)
    start_ns = int(start_ns)
    if not 0 <= start_ns <= 2**62:
        raise InputError(f"start_ns: expected ns since 1970 in [0, 2^62], got {start_ns}")
    sk = clip.skeleton
    rotations, world_q, positions = local_and_world_poses(clip)
    roots = np.flatnonzero(np.asarray(sk.parents) < 0)
    root = positions[:, roots[0]] if len(roots) else np.zeros((clip.n_frames, 3))
    xyz = _z_up(positions * sk.metres_per_unit, sk.up_axis)
    metadata = {
        "format": FORMAT, "version": VERSION, "skeleton": skeleton_json(sk),
        "frame_time": repr(clip.frame_time),
        "source": str(clip.source or ""), "n_frames": str(clip.n_frames), "n_channels": str(clip.values.shape[1]),
    }  # fmt: skip
    times = np.arange(clip.n_frames) * clip.frame_time
    stamps = start_ns + np.rint(times * 1e9).astype(np.int64)  # round half to even, as round() does
    parent_frames, child_frames = tf_frame_names(sk)
    world = parent_frames[roots[0]] if len(roots) else WORLD_FRAME  # (another name if a joint is "world")
    offsets = local_offsets(clip) * sk.metres_per_unit
    translations, tf_rotations = _tf_poses(rotations, world_q, xyz, offsets, sk)
    pieces = mcap_file(
        profile="ros2", library=f"mocap_gpdm {__version__}",
        schemas=[McapSchema(FRAME_SCHEMA, "ros2msg", FRAME_MSG.encode()),
                 McapSchema("sensor_msgs/msg/PointCloud2", "ros2msg", POINTCLOUD2_MSG.encode()),
                 McapSchema("tf2_msgs/msg/TFMessage", "ros2msg", TFMESSAGE_MSG.encode())],
        channels=[McapChannel(FRAME_TOPIC, "cdr", 1, _frame_messages(times, clip.values, root, positions, rotations)),
                  McapChannel(JOINTS_TOPIC, "cdr", 2, pointcloud_messages(stamps, xyz.astype(np.float32), world)),
                  McapChannel(TF_TOPIC, "cdr", 3, tf_messages(stamps, parent_frames, child_frames, translations,
                                                              tf_rotations))],
        metadata=[(FORMAT, metadata)], log_times=stamps, compression="lz4",
    )  # fmt: skip
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.writelines(pieces)
    return path


def read_mcap(path: str | os.PathLike[str]) -> Clip:
    """Read a clip from an MCAP file written by :func:`save_mcap`.

    The whole file is checked before its data are trusted: the MCAP magic at both
    ends, the summary CRC of the footer, the data-section CRC (files written since
    data CRCs were enabled) and every chunk's CRC, as the MCAP specification
    defines them (a stored CRC of 0 means "not computed"). Chunks are decompressed
    only up to the size their header declares (at most :data:`MAX_CHUNK_BYTES`),
    and the clip is allocated from the frame messages the file holds, never from
    the frame count its metadata claims.

    Raises
    ------
    MocapFormatError
        For a file that is not MCAP, is truncated or damaged (a CRC mismatch), an
        MCAP without the ``mocap_gpdm.clip`` metadata, or frames that do not match it.
    OSError
        When the file cannot be read.
    """
    spath = str(path)
    data = read_bytes(path)
    _check_envelope(spath, data)
    meta, rows = _read_data_section(spath, data)
    if meta is None:
        raise MocapFormatError(spath, f"an MCAP file without {FORMAT!r} metadata (not written by mocap_gpdm)")
    skeleton, n_frames, n_channels, frame_time = _clip_header(spath, meta)
    wrong = [k for k, row in rows.items() if k >= n_frames or row.size != n_channels]
    if wrong:
        k = min(wrong)
        raise MocapFormatError(
            spath, f"frame message {k} with {rows[k].size} values does not fit a clip of {n_frames} frames "
            f"of {n_channels} values"
        )  # fmt: skip
    if len(rows) != n_frames:
        raise MocapFormatError(spath, f"{n_frames - len(rows)} of {n_frames} frames are missing")
    values = np.stack([rows[k] for k in range(n_frames)]) if n_frames else np.zeros((0, n_channels))
    if np.isinf(values).any():
        k = int(np.argwhere(np.isinf(values))[0, 0])
        raise MocapFormatError(spath, f"frame {k} holds an infinite value")
    clip = Clip(skeleton, values, frame_time, spath)
    check_finite_positions(clip, spath)
    return clip


# ------------------------------------------------------------------ reading helpers
#: The MCAP magic, at the start and the end of every file.
_MAGIC = b"\x89MCAP0\r\n"
#: A footer record: opcode, length, summary_start, summary_offset_start, summary_crc.
_FOOTER = struct.Struct("<BQQQI")
_OP_MESSAGE, _OP_CHANNEL, _OP_CHUNK, _OP_METADATA, _OP_DATA_END = 0x05, 0x04, 0x06, 0x0C, 0x0F
#: Largest uncompressed chunk accepted (the writer's chunks hold about 1 MiB).
MAX_CHUNK_BYTES = 256 * 2**20


def _check_envelope(path: str, data: bytes) -> None:
    """Magic at both ends, a footer record before the closing magic, and its summary CRC."""
    least = 2 * len(_MAGIC) + _FOOTER.size
    if data[: len(_MAGIC)] != _MAGIC:
        raise MocapFormatError(path, "not an MCAP file: it does not begin with the MCAP magic bytes")
    if len(data) < least:
        raise MocapFormatError(path, f"truncated MCAP file: {len(data)} bytes, a complete one has at least {least}")
    if data[-len(_MAGIC) :] != _MAGIC:
        raise MocapFormatError(path, "truncated or damaged MCAP file: it does not end with the MCAP magic")
    footer_at = len(data) - len(_MAGIC) - _FOOTER.size
    opcode, length, summary_start, summary_offset_start, summary_crc = _FOOTER.unpack_from(data, footer_at)
    if opcode != 0x02 or length != _FOOTER.size - 9:
        raise MocapFormatError(path, "truncated or damaged MCAP file: no footer record before the closing magic")
    if summary_start > footer_at or summary_offset_start > footer_at:
        raise MocapFormatError(
            path, f"damaged MCAP footer: the summary starts at byte {summary_start}, past the footer"
        )
    if summary_crc != 0:
        covered = data[summary_start or footer_at : footer_at + _FOOTER.size - 4]
        if zlib.crc32(covered) != summary_crc:
            raise MocapFormatError(path, "damaged MCAP file: the summary CRC does not match")


def _read_data_section(path: str, data: bytes) -> tuple[dict[str, str] | None, dict[int, np.ndarray]]:
    """The clip metadata and the frame rows by index, from one pass over the records.

    The mcap library's :class:`~mcap.stream_reader.StreamReader` walks the records and
    checks the data-section CRC; chunks are emitted whole and opened by
    :func:`_chunk_content`, which bounds the decompression.
    """
    meta: dict[str, str] | None = None
    rows: dict[int, np.ndarray] = {}
    frame_channels: set[int] = set()
    reader = StreamReader(_io.BytesIO(data), emit_chunks=True, validate_crcs=True, record_size_limit=len(data))
    try:
        for record in reader.records:
            if isinstance(record, Metadata) and record.name == FORMAT:
                if meta is not None:
                    raise MocapFormatError(path, f"two {FORMAT!r} metadata records")
                meta = record.metadata
            elif isinstance(record, Channel) and record.topic == FRAME_TOPIC:
                frame_channels.add(record.id)
            elif isinstance(record, Message) and record.channel_id in frame_channels:
                _add_frame(path, rows, record.data)
            elif isinstance(record, Chunk):
                _read_chunk(path, _chunk_content(path, record), frame_channels, rows)
    except (McapError, ValueError, struct.error) as exc:  # ValueError: CRC mismatch, UTF-8 decoding
        raise MocapFormatError(path, f"not a readable MCAP file ({_one_line(exc)})") from None
    return meta, rows


def _chunk_content(path: str, chunk) -> bytes:
    """A chunk's records, decompressed no further than its declared size, CRC checked."""
    size = int(chunk.uncompressed_size)
    if size > MAX_CHUNK_BYTES:
        raise MocapFormatError(path, f"a chunk declares {size} uncompressed bytes (at most {MAX_CHUNK_BYTES} accepted)")
    if chunk.compression == "":
        content = bytes(chunk.data)
    elif chunk.compression == "zstd":
        try:
            with zstandard.ZstdDecompressor().stream_reader(chunk.data) as stream:
                content = _read_at_most(stream, size + 1)
        except zstandard.ZstdError as exc:
            raise MocapFormatError(path, f"a zstd chunk cannot be decompressed ({_one_line(exc)})") from None
    elif chunk.compression == "lz4":
        try:
            content = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
        except RuntimeError as exc:  # lz4.frame reports damaged data as RuntimeError
            raise MocapFormatError(path, f"an lz4 chunk cannot be decompressed ({_one_line(exc)})") from None
    else:
        raise MocapFormatError(path, f"a chunk with unsupported compression {chunk.compression!r}")
    if len(content) != size:
        raise MocapFormatError(
            path, f"damaged chunk: it decompresses to {'more than ' if len(content) > size else ''}"
            f"{min(len(content), size)} bytes, its header declares {size}"
        )  # fmt: skip
    if chunk.uncompressed_crc != 0 and zlib.crc32(content) != chunk.uncompressed_crc:
        raise MocapFormatError(path, "damaged chunk: its CRC does not match its content")
    return content


def _read_at_most(stream, limit: int) -> bytes:
    """Up to ``limit`` bytes of a stream, in pieces, so that no more is ever held."""
    parts: list[bytes] = []
    total = 0
    while total < limit:
        piece = stream.read(min(limit - total, 2**20))
        if not piece:
            break
        parts.append(piece)
        total += len(piece)
    return b"".join(parts)


def _read_chunk(path: str, content: bytes, frame_channels: set[int], rows: dict[int, np.ndarray]) -> None:
    """Walk the records of a decompressed chunk: channels, and frame messages into ``rows``."""
    pos, end = 0, len(content)
    while pos < end:
        if pos + 9 > end:
            raise MocapFormatError(path, "damaged chunk: a record header is cut off")
        opcode, length = content[pos], int.from_bytes(content[pos + 1 : pos + 9], "little")
        body = pos + 9
        pos = body + length
        if pos > end:
            raise MocapFormatError(path, f"damaged chunk: a record of {length} bytes overruns the chunk")
        if opcode == _OP_CHANNEL:
            channel = Channel.read(ReadDataStream(_io.BytesIO(content[body:pos])))
            if channel.topic == FRAME_TOPIC:
                frame_channels.add(channel.id)
        elif opcode == _OP_MESSAGE:
            if length < 22:
                raise MocapFormatError(path, f"damaged chunk: a message record of {length} bytes (at least 22)")
            if int.from_bytes(content[body : body + 2], "little") in frame_channels:
                _add_frame(path, rows, content[body + 22 : pos])


def _add_frame(path: str, rows: dict[int, np.ndarray], message: bytes) -> None:
    """Decode one frame message into ``rows[index]``."""
    try:
        r = _CdrReader(message)
        index, _ = r.u32(), r.f64()
        row = r.f64_array()
    except ValueError as exc:
        raise MocapFormatError(path, f"a damaged frame message ({exc})") from None
    if index in rows:
        raise MocapFormatError(path, f"frame message {index} appears twice")
    rows[index] = row


def _clip_header(path: str, meta: dict[str, str]) -> tuple[Skeleton, int, int, float]:
    """Skeleton, frame count, channel count and frame time from the clip metadata, validated."""
    if meta.get("version") != VERSION:
        raise MocapFormatError(path, f"{FORMAT} version {meta.get('version')!r}; this reader knows {VERSION}")
    missing = [k for k in ("skeleton", "frame_time", "n_frames", "n_channels") if k not in meta]
    if missing:
        raise MocapFormatError(path, f"the {FORMAT!r} metadata has no {', '.join(missing)}")
    try:
        n_frames, n_channels = plain_int(meta["n_frames"]), plain_int(meta["n_channels"])
        frame_time = plain_float(meta["frame_time"])
    except ValueError as exc:
        raise MocapFormatError(path, f"damaged {FORMAT!r} metadata ({exc})") from None
    check_frame_time(path, frame_time, "the metadata's frame_time")
    skeleton = skeleton_from_json(path, meta["skeleton"])
    if n_channels != skeleton.n_channels:
        raise MocapFormatError(path, f"the metadata says {n_channels} channels, its skeleton has {skeleton.n_channels}")
    return skeleton, n_frames, n_channels, frame_time


def _one_line(message: object) -> str:
    return " ".join(str(message).split())
