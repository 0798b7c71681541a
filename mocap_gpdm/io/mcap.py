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
  metres, float32, frame ``world``, turned so that z is up (ROS REP 103; a y-up file maps
  ``(x, y, z) → (x, -z, y)``), which rerun decodes into ``Points3D``.

Message log times are the frame times in nanoseconds from 0. ``rerun FILE.mcap`` (or
``rerun mcap convert FILE.mcap -o FILE.rrd``) shows the joints moving as points over the
``message_log_time`` timeline and the frames as queryable ``mocap_gpdm.msg.Frame`` structs.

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
from ..kinematics import joint_positions_and_local_rotations
from ._checks import check_finite_positions, check_frame_time
from ._mcap_writer import McapChannel, McapSchema, mcap_file
from ._skeleton_json import skeleton_from_json, skeleton_json
from ._text import plain_float, plain_int, read_bytes
from .errors import MocapFormatError

__all__ = ["save_mcap", "read_mcap", "FRAME_TOPIC", "JOINTS_TOPIC", "MAX_CHUNK_BYTES"]

FORMAT, VERSION = "mocap_gpdm.clip", "1"
FRAME_TOPIC, JOINTS_TOPIC = "/mocap/frame", "/mocap/joints"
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
_SEP = "\n" + "=" * 80 + "\n"
POINTCLOUD2_MSG = _SEP.join([
    "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\n"
    "bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense",
    "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id",
    "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec",
    "MSG: sensor_msgs/PointField\nuint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\n"
    "uint8 INT32=5\nuint8 UINT32=6\nuint8 FLOAT32=7\nuint8 FLOAT64=8\n"
    "string name\nuint32 offset\nuint8 datatype\nuint32 count",
])  # fmt: skip
_CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: plain CDR, little endian


class _CdrRows:
    """The subset of XCDR1 (little endian) the two messages need, for ``n`` messages of one layout at once.

    Every field is written for all messages together (a value or a row per message), so
    the messages are the rows of one (n, bytes) array: fields of the same types and array
    lengths sit at the same offsets in every message, and alignment (counted from the
    payload, after the 4-byte encapsulation header) is the same for all of them.
    """

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self.blocks: list[np.ndarray] = [np.broadcast_to(np.frombuffer(_CDR_LE, np.uint8), (self.n, 4))]
        self.size = 4

    def _put(self, block: np.ndarray) -> None:
        block = np.ascontiguousarray(block).view(np.uint8).reshape(self.n, -1)
        self.blocks.append(block)
        self.size += block.shape[1]

    def _align(self, size: int) -> None:
        pad = (-(self.size - 4)) % size
        if pad:
            self._put(np.zeros((self.n, pad), np.uint8))

    def _scalar(self, v, dtype: str, size: int) -> None:
        self._align(size)
        self._put(np.broadcast_to(np.asarray(v, dtype=dtype), (self.n,)).astype(dtype).reshape(self.n, 1))

    def u8(self, v) -> None:
        self._scalar(v, "<u1", 1)

    def u32(self, v) -> None:
        self._scalar(v, "<u4", 4)

    def i32(self, v) -> None:
        self._scalar(v, "<i4", 4)

    def f64(self, v) -> None:
        self._scalar(v, "<f8", 8)

    def string(self, s: str) -> None:
        raw = s.encode() + b"\x00"
        self.u32(len(raw))
        self._put(np.broadcast_to(np.frombuffer(raw, np.uint8), (self.n, len(raw))))

    def f64_array(self, a: np.ndarray) -> None:
        """One float64 sequence per message: ``a`` (n, k)."""
        a = np.asarray(a, dtype="<f8").reshape(self.n, -1)
        self.u32(a.shape[1])
        if a.shape[1]:
            self._align(8)
            self._put(a)

    def u8_array(self, data: np.ndarray) -> None:
        """One byte sequence per message: ``data`` (n, m) uint8."""
        data = np.asarray(data, dtype=np.uint8).reshape(self.n, -1)
        self.u32(data.shape[1])
        self._put(data)

    def rows(self) -> np.ndarray:
        """The messages, shape (n, bytes)."""
        return np.concatenate(self.blocks, axis=1) if self.n else np.zeros((0, self.size), np.uint8)


class _CdrReader:
    """Reads the frame message back; every read checks that the message holds the bytes it needs."""

    def __init__(self, data: bytes) -> None:
        if bytes(data[:4]) != _CDR_LE:
            raise InputError("not little-endian CDR")
        self.data, self.pos = memoryview(data), 4

    def _align(self, size: int) -> None:
        self.pos += (-(self.pos - 4)) % size

    def _take(self, size: int) -> int:
        start, self.pos = self.pos, self.pos + size
        if self.pos > len(self.data):
            raise InputError(f"message of {len(self.data)} bytes ends inside a field at byte {start}")
        return start

    def u32(self) -> int:
        self._align(4)
        (v,) = struct.unpack_from("<I", self.data, self._take(4))
        return v

    def f64(self) -> float:
        self._align(8)
        (v,) = struct.unpack_from("<d", self.data, self._take(8))
        return v

    def f64_array(self) -> np.ndarray:
        n = self.u32()
        if n:
            self._align(8)
        if self.pos + 8 * n > len(self.data):
            raise InputError(f"message of {len(self.data)} bytes is shorter than its array of {n} float64")
        start = self._take(8 * n)
        return np.frombuffer(self.data[start : self.pos], dtype="<f8").astype(np.float64)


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


def _pointcloud_messages(t_ns: np.ndarray, xyz_m: np.ndarray) -> np.ndarray:
    """The ``sensor_msgs/msg/PointCloud2`` messages of every frame's points ``xyz_m`` (frames, J, 3)."""
    n, J = xyz_m.shape[0], xyz_m.shape[1]
    w = _CdrRows(n)
    sec, nsec = np.divmod(np.asarray(t_ns, dtype=np.int64), 1_000_000_000)
    w.i32(sec)
    w.u32(nsec)
    w.string("world")
    w.u32(1)
    w.u32(J)
    w.u32(3)
    for i, name in enumerate("xyz"):
        w.string(name)
        w.u32(4 * i)
        w.u8(7)  # FLOAT32
        w.u32(1)
    w.u8(0)  # little endian
    w.u32(12)
    w.u32(12 * J)
    w.u8_array(np.ascontiguousarray(xyz_m, dtype="<f4").reshape(n, -1).view(np.uint8))
    w.u8(np.isfinite(xyz_m).reshape(n, -1).all(axis=1))  # is_dense: no NaN points (missing markers)
    return w.rows()


def _z_up(xyz: np.ndarray, up_axis: str) -> np.ndarray:
    """Rotate positions (..., 3) so that the file's up axis becomes z (a proper rotation)."""
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    if up_axis == "y":  # +90° about x
        return np.stack([x, -z, y], axis=-1)
    if up_axis == "x":  # -90° about y
        return np.stack([-z, y, x], axis=-1)
    return xyz


def save_mcap(clip: Clip, path: str | os.PathLike[str]) -> Path:
    """Write ``clip`` as an MCAP file (layout in the module docstring), atomically.

    Parameters
    ----------
    clip : Clip
    path : str or PathLike
        Destination, replaced if it exists.

    Returns
    -------
    Path
    """
    path = Path(path)
    positions, rotations = joint_positions_and_local_rotations(clip)
    roots = np.flatnonzero(np.asarray(clip.skeleton.parents) < 0)
    root = positions[:, roots[0]] if len(roots) else np.zeros((clip.n_frames, 3))
    xyz_m = _z_up(positions * clip.skeleton.metres_per_unit, clip.skeleton.up_axis).astype(np.float32)
    metadata = {
        "format": FORMAT, "version": VERSION, "skeleton": skeleton_json(clip.skeleton),
        "frame_time": repr(clip.frame_time),
        "source": str(clip.source or ""), "n_frames": str(clip.n_frames), "n_channels": str(clip.values.shape[1]),
    }  # fmt: skip
    times = np.arange(clip.n_frames) * clip.frame_time
    stamps = np.array([round(t * 1e9) for t in times.tolist()], dtype=np.int64)
    pieces = mcap_file(
        profile="ros2", library=f"mocap_gpdm {__version__}",
        schemas=[McapSchema(FRAME_SCHEMA, "ros2msg", FRAME_MSG.encode()),
                 McapSchema("sensor_msgs/msg/PointCloud2", "ros2msg", POINTCLOUD2_MSG.encode())],
        channels=[McapChannel(FRAME_TOPIC, "cdr", 1, _frame_messages(times, clip.values, root, positions, rotations)),
                  McapChannel(JOINTS_TOPIC, "cdr", 2, _pointcloud_messages(stamps, xyz_m))],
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
