"""ROS 2 messages for the MCAP files: the CDR encoding of every frame at once, and the definitions.

Only what :func:`~mocap_gpdm.io.save_mcap` writes is here: ``sensor_msgs/msg/PointCloud2``
(the joints as points), ``tf2_msgs/msg/TFMessage`` (the joints as a transform tree), and the
XCDR1 little-endian encoding (``_CdrRows``, ``_CdrReader``) that the project's own frame
message uses too. A message of one layout is encoded for all frames together: its fields sit
at the same offsets in every frame's message, so the messages are the rows of one array.

The ``.msg`` texts are those of ROS 2 Humble, with their dependencies appended in the
``ros2msg`` schema encoding of MCAP (``tests/io/test_ros2.py`` checks them against the
``rosbags`` typestore, and every written message against ``mcap_ros2``'s decoder).
"""

from __future__ import annotations

import struct

import numpy as np

from ..errors import InputError

__all__ = ["POINTCLOUD2_MSG", "TFMESSAGE_MSG", "pointcloud_messages", "tf_messages"]

# The ``.msg`` text of each type, and a type's definition with its dependencies as MCAP's
# ``ros2msg`` encoding joins them (each dependency once, after a line of 80 "="): what
# ``rosbags``' ROS 2 Humble typestore's ``generate_msgdef`` gives, verbatim (tested).
_MSG = {
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "sensor_msgs/PointField": "uint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\n"
    "uint8 UINT32=6\nuint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n",
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/Transform transform\n",
    "geometry_msgs/Transform": "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
}


def _definition(text: str, dependencies: list[str]) -> str:
    return "".join([text, *(f"{'=' * 80}\nMSG: {name}\n{_MSG[name]}" for name in dependencies)])


POINTCLOUD2_MSG = _definition(
    "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\nbool is_bigendian\n"
    "uint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n",
    ["std_msgs/Header", "builtin_interfaces/Time", "sensor_msgs/PointField"],
)
TFMESSAGE_MSG = _definition(
    "geometry_msgs/TransformStamped[] transforms\n",
    ["geometry_msgs/TransformStamped", "std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Transform",
     "geometry_msgs/Vector3", "geometry_msgs/Quaternion"],
)  # fmt: skip
CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: plain CDR, little endian


class _CdrRows:
    """The subset of XCDR1 (little endian) the messages need, for ``n`` messages of one layout at once.

    Every field is written for all messages together (a value or a row per message), so
    the messages are the rows of one (n, bytes) array: fields of the same types and array
    lengths sit at the same offsets in every message, and alignment (counted from the
    payload, after the 4-byte encapsulation header) is the same for all of them.
    """

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self.blocks: list[np.ndarray] = [np.broadcast_to(np.frombuffer(CDR_LE, np.uint8), (self.n, 4))]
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
    """Reads a message back; every read checks that the message holds the bytes it needs."""

    def __init__(self, data: bytes) -> None:
        if bytes(data[:4]) != CDR_LE:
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


def _stamps(t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``builtin_interfaces/Time`` (sec, nanosec) of times in ns."""
    return np.divmod(np.asarray(t_ns, dtype=np.int64), 1_000_000_000)


def pointcloud_messages(t_ns: np.ndarray, xyz_m: np.ndarray, frame_id: str) -> np.ndarray:
    """``sensor_msgs/msg/PointCloud2`` messages of the points ``xyz_m`` (frames, P, 3) in m; rows (frames, bytes)."""
    n, P = xyz_m.shape[0], xyz_m.shape[1]
    w = _CdrRows(n)
    sec, nsec = _stamps(t_ns)
    w.i32(sec)
    w.u32(nsec)
    w.string(frame_id)
    w.u32(1)
    w.u32(P)
    w.u32(3)
    for i, name in enumerate("xyz"):
        w.string(name)
        w.u32(4 * i)
        w.u8(7)  # FLOAT32
        w.u32(1)
    w.u8(0)  # little endian
    w.u32(12)
    w.u32(12 * P)
    w.u8_array(np.ascontiguousarray(xyz_m, dtype="<f4").reshape(n, -1).view(np.uint8))
    w.u8(np.isfinite(xyz_m).reshape(n, -1).all(axis=1))  # is_dense: no NaN points (missing markers)
    return w.rows()


def tf_messages(t_ns: np.ndarray, parent_frames: list[str], child_frames: list[str], translations: np.ndarray,
                rotations: np.ndarray) -> np.ndarray:  # fmt: skip
    """``tf2_msgs/msg/TFMessage`` messages, one per frame with one transform per joint; rows (frames, bytes).

    Parameters
    ----------
    t_ns : ndarray, shape (frames,)
        Header stamps, ns.
    parent_frames, child_frames : list of str, length J
        ``header.frame_id`` and ``child_frame_id`` of each transform.
    translations : ndarray, shape (frames, J, 3)
        The child frame's origin in the parent frame (m).
    rotations : ndarray, shape (frames, J, 4)
        The child frame's orientation in the parent frame, unit quaternions (w, x, y, z); written
        in ROS order (x, y, z, w).
    """
    n, J = translations.shape[0], translations.shape[1]
    template, stamp_at, pose_at = _tf_template(parent_frames, child_frames)
    rows = np.tile(template, (n, 1))
    sec, nsec = _stamps(t_ns)
    stamp = np.empty(n, dtype="<i4,<u4")
    stamp["f0"], stamp["f1"] = sec, nsec
    stamp_bytes = stamp.view(np.uint8).reshape(n, 8)
    rows[:, (np.asarray(stamp_at)[:, None] + np.arange(8)).ravel()] = np.tile(stamp_bytes, J)
    pose = np.concatenate([translations, rotations[..., 1:], rotations[..., :1]], axis=-1)  # x y z, qx qy qz qw
    pose_bytes = np.ascontiguousarray(pose, dtype="<f8").view(np.uint8).reshape(n, J * 56)
    rows[:, (np.asarray(pose_at)[:, None] + np.arange(56)).ravel()] = pose_bytes
    return rows


def _tf_template(parent_frames: list[str], child_frames: list[str]) -> tuple[np.ndarray, list[int], list[int]]:
    """One ``TFMessage`` with zero stamps and poses (bytes,), and where each transform's stamp and pose start.

    The layout is the same in every frame, so :func:`tf_messages` fills all frames by two
    indexed assignments. Packed with :mod:`struct` (a few µs a transform): per-field
    :class:`_CdrRows` calls cost 2 ms for a 31-joint skeleton, a fifth of writing its MCAP.
    Offsets and alignment count from the payload, after the 4-byte encapsulation header.
    """
    out = bytearray(CDR_LE)
    out += struct.pack("<I", len(child_frames))
    stamp_at, pose_at = [], []

    def align(size: int) -> None:
        out.extend(b"\x00" * ((-(len(out) - 4)) % size))

    def string(s: str) -> None:
        raw = s.encode() + b"\x00"
        align(4)
        out.extend(struct.pack("<I", len(raw)) + raw)

    for parent, child in zip(parent_frames, child_frames, strict=True):
        align(4)
        stamp_at.append(len(out))
        out.extend(bytes(8))  # builtin_interfaces/Time: int32 sec, uint32 nanosec
        string(parent)
        string(child)
        align(8)
        pose_at.append(len(out))
        out.extend(bytes(56))  # translation x y z, rotation x y z w: float64
    return np.frombuffer(bytes(out), dtype=np.uint8), stamp_at, pose_at
