"""C3D marker trajectories as a :class:`~mocap_gpdm.core.clip.Clip`.

The header and parameter section are parsed by the `c3d` package (py-c3d, pure
Python, MIT); this module decodes the point block of all frames at once with
numpy, checks the frame count against the file size, and turns the result into a
clip of parentless "joints" (one per marker) with the channels
``Xposition Yposition Zposition`` and zero offsets, so that
:func:`mocap_gpdm.kinematics.joint_positions` returns the markers themselves.

Conventions
-----------
* Values stay in the file's length unit (``POINT:UNITS``, nearly always ``mm``);
  ``Skeleton.metres_per_unit`` holds the factor to metres (0.001 for mm).
* Invalid samples (a negative residual word, as the C3D standard defines it, or
  non-finite float coordinates) are NaN in ``Clip.values``.
* Labels come from ``POINT:LABELS`` (then ``LABELS2``, ``LABELS3``... for files
  with more than 255 points), stripped; an empty or missing label becomes
  ``marker_<i>`` (0-based) and a repeated one gets a ``_2``, ``_3``... suffix.
* ``frame_time = 1 / POINT:RATE``. The C3D frame numbering (the header's first
  frame, e.g. 705) is not kept: clip frames are 0-based.
* Up axis: C3D stores no up axis. Laboratory data follow the ISB convention of
  a vertical Z axis, and ``POINT:Y_SCREEN`` (the axis a viewer should draw
  upwards) names it where present; ``up_axis`` is the letter of ``Y_SCREEN`` when it
  is ``±X``, ``±Y`` or ``±Z``, otherwise ``"z"``. (Of the six test files, five name
  ``Z``: the sign is dropped, since :class:`Skeleton` keeps an axis only: Qualisys
  writes ``-Z`` for data whose heads are at +Z. The sixth names nothing.) Pass
  ``up_axis=`` to override.

Damaged files
-------------
A file that is not C3D, or whose header or parameter section cannot be parsed,
raises :class:`~mocap_gpdm.io.errors.MocapFormatError` naming the file. A file
whose point data stop inside a frame, before the declared frame count, is taken
to be truncated and is refused the same way. Files that can be read despite
defects (``POINT:DATA_START`` = 0, missing ``DESCRIPTIONS``, a ``POINT:FRAMES``
that disagrees with the header, a declared frame count larger than the whole
frames that the file holds) load with a single :class:`C3DFormatWarning` that names the
file and lists the defects; the reader library's own warnings are silenced and
folded into that one.
"""

from __future__ import annotations

import io as _io
import os
import struct
import warnings
from pathlib import Path

import c3d as _c3d  # py-c3d, a dependency; `c3d` alone would read as this module
import numpy as np
from c3d.c3d import DEC_to_IEEE_BYTES

from ..atomic import atomic_path
from ..core.clip import LENGTH_UNITS_TO_METRES, POSITION_CHANNELS, Clip, Skeleton
from ..errors import InputError
from ._checks import check_frame_time
from ._text import read_bytes
from .errors import MocapFormatError

__all__ = ["C3DFormatWarning", "patch_c3d_points", "read_c3d"]

#: The C3D magic byte: the second byte of every C3D file.
_C3D_KEY = 0x50
_BLOCK = 512
#: Processor type byte of the parameter section (C3D standard): Intel, DEC, SGI/MIPS.
_PROCESSORS = {84: "INTEL", 85: "DEC", 86: "MIPS"}
#: What py-c3d raises on a damaged header or parameter section (it unpacks before it validates):
#: struct.error for short reads, ValueError (UnicodeDecodeError, processor types, numpy buffers and
#: reshapes), AssertionError from its magic and dimension checks, KeyError for a repeated parameter,
#: TypeError for element sizes it cannot convert, OverflowError for a parameter whose dimensions
#: multiply to more bytes than an index holds, IndexError for a header event count beyond the
#: header's event table. Anything else is a bug, and is not caught.
_PY_C3D_ERRORS = (struct.error, ValueError, AssertionError, KeyError, TypeError, OverflowError, IndexError)
#: py-c3d messages that describe nothing wrong with the marker data.
_BENIGN = ("No analog data found in file.",)


class C3DFormatWarning(UserWarning):
    """A C3D file that was read despite defects; the message names the file and the defects."""


def read_c3d(path: str | os.PathLike[str], *, up_axis: str | None = None) -> Clip:
    """Read the marker trajectories of a C3D file.

    Parameters
    ----------
    path : str or PathLike
        The ``.c3d`` file.
    up_axis : {"x", "y", "z"}, optional
        The vertical axis of the lab; by default the letter of ``POINT:Y_SCREEN``
        when present, else ``"z"`` (see the module notes).

    Returns
    -------
    clip : Clip
        ``clip.skeleton`` has one parentless joint per marker, named by its label,
        with channels ``("Xposition", "Yposition", "Zposition")`` and zero
        offsets; ``clip.values`` has shape ``(F, 3 M)`` (marker-major: x, y, z of
        marker 0, then of marker 1, ...) in the file's length unit, NaN where a
        sample is invalid; ``clip.frame_time = 1 / POINT:RATE`` seconds.

    Raises
    ------
    MocapFormatError
        For a file that is not C3D, is truncated, or cannot be parsed; the message
        names the file.
    OSError
        When the file cannot be read (e.g. ``FileNotFoundError``).
    ValueError
        For an ``up_axis`` that is not ``"x"``, ``"y"`` or ``"z"``.

    Warns
    -----
    C3DFormatWarning
        Once, for a file that is read despite defects (the message lists them).

    Examples
    --------
    >>> clip = read_c3d("Eb015pr.c3d")  # doctest: +SKIP
    >>> clip.n_frames, clip.skeleton.n_joints, clip.frame_rate  # doctest: +SKIP
    (450, 26, 50.0)
    """
    if up_axis is not None and up_axis not in ("x", "y", "z"):
        raise InputError(f"up_axis: expected 'x', 'y' or 'z', got {up_axis!r}")
    path = Path(path)
    data = read_bytes(path)
    name = path.name
    if len(data) < _BLOCK:
        raise MocapFormatError(
            path, f"not a C3D file (or truncated): {len(data)} bytes, shorter than the 512-byte C3D header"
        )
    if data[1] != _C3D_KEY:
        raise MocapFormatError(
            path, f"not a C3D file: byte 2 is 0x{data[1]:02x}, every C3D file has 0x{_C3D_KEY:02x} there"
        )
    param_start = (data[0] - 1) * _BLOCK
    if data[0] < 1 or param_start + 4 > len(data):
        raise MocapFormatError(
            path, f"truncated or damaged: the parameter section (block {data[0]}) is not in the file"
        )
    param_end = param_start + max(int(data[param_start + 2]), 1) * _BLOCK
    if param_end > len(data):
        raise MocapFormatError(
            path, f"truncated: the parameter section ends at byte {param_end}, the file has {len(data)} bytes"
        )
    processor = data[param_start + 3]
    if processor not in _PROCESSORS:
        raise MocapFormatError(
            path, f"damaged parameter section: processor type {processor} (expected 84 Intel, 85 DEC or 86 MIPS)"
        )

    defects: list[str] = []
    reader = _open_reader(path, data, defects)
    try:
        layout = _layout(reader)
        labels = _labels(reader, layout["points"])
        length_unit, metres_per_unit = _units(reader, defects)
        axis = up_axis or _up_axis(reader)
    except _PY_C3D_ERRORS as exc:
        raise MocapFormatError(
            path, f"cannot parse the C3D parameters ({type(exc).__name__}: {_one_line(exc)})"
        ) from exc

    xyz = _decode_points(path, data, reader, layout, defects)
    n_frames, n_markers = xyz.shape[:2]
    skeleton = Skeleton(
        joint_names=tuple(labels),
        parents=np.full(n_markers, -1, dtype=np.intp),
        offsets=np.zeros((n_markers, 3)),
        channels=(POSITION_CHANNELS,) * n_markers,
        euler_sequences=("",) * n_markers,
        axis_rotations=np.tile([1.0, 0.0, 0.0, 0.0], (n_markers, 1)),
        offset_frame="parent",
        length_unit=length_unit,
        metres_per_unit=metres_per_unit,
        up_axis=axis,  # type: ignore[arg-type]
        name=path.stem,
    )
    if defects:
        warnings.warn(
            f"{name}: read despite format defects: " + "; ".join(dict.fromkeys(defects)),
            C3DFormatWarning,
            stacklevel=2,
        )
    return Clip(skeleton, xyz.reshape(n_frames, 3 * n_markers), 1.0 / layout["rate"], str(path))


def patch_c3d_points(source: str | os.PathLike[str], path: str | os.PathLike[str], values: np.ndarray,
                     samples: np.ndarray) -> None:  # fmt: skip
    """Copy the C3D file ``source`` to ``path`` with some point samples replaced, atomically.

    Every byte of the copy is the source's except the point words of ``samples``: their
    coordinates become ``values`` (in the file's unit and point format: float, or integers
    of ``POINT:SCALE``) and their fourth word 0 (a valid sample with zero residual and no
    camera bits). So the samples that were present, the analog data and every parameter stay
    bit for bit; what a gap-filling tool is expected to do.

    Parameters
    ----------
    source : path
        A C3D file that :func:`read_c3d` reads.
    path : path
        Where the patched copy goes.
    values : ndarray, shape (F, 3 M)
        Marker coordinates as :func:`read_c3d` gives them (F frames, M markers).
    samples : ndarray of bool, shape (F, M)
        The marker samples to write (their ``values`` must be finite).

    Raises
    ------
    InputError
        For shapes that do not fit the file, non-finite values to write, integer files whose
        scale cannot hold them, or DEC-format files (not supported).
    """
    source = Path(source)
    data = read_bytes(source)
    defects: list[str] = []
    reader = _open_reader(source, data, defects)
    layout = _layout(reader)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", C3DFormatWarning)
        n_frames = read_c3d(source).n_frames
    n_points = layout["points"]
    values = np.asarray(values, dtype=np.float64)
    samples = np.asarray(samples, dtype=bool)
    if values.shape != (n_frames, 3 * n_points) or samples.shape != (n_frames, n_points):
        raise InputError(f"{source.name}: values {values.shape} and samples {samples.shape} do not fit its "
                         f"{n_frames} frames of {n_points} markers")  # fmt: skip
    if layout["processor"] == "DEC":
        raise InputError(f"{source.name}: DEC-format C3D files cannot be written; write BVH or MCAP instead")
    xyz = values.reshape(n_frames, n_points, 3)[samples]
    if not np.all(np.isfinite(xyz)):
        raise InputError(f"{source.name}: the samples to write must be finite")
    endian = ">" if layout["processor"] == "MIPS" else "<"
    if layout["is_float"]:
        words = np.concatenate([xyz, np.zeros((xyz.shape[0], 1))], axis=1).astype(f"{endian}f4")
    else:
        scaled = np.rint(xyz / layout["scale"])
        if np.any(np.abs(scaled) > np.iinfo(np.int16).max):
            raise InputError(f"{source.name}: filled coordinates exceed what POINT:SCALE {layout['scale']:g} can hold")
        words = np.concatenate([scaled, np.zeros((xyz.shape[0], 1))], axis=1).astype(f"{endian}i2")
    out = bytearray(data)
    word_bytes = 4 if layout["is_float"] else 2
    frames, points = np.nonzero(samples)
    offsets = layout["data_start"] + frames * layout["frame_bytes"] + points * 4 * word_bytes
    raw = words.tobytes()
    size = 4 * word_bytes
    for k, off in enumerate(offsets.tolist()):
        out[off : off + size] = raw[k * size : (k + 1) * size]
    with atomic_path(path) as tmp:
        tmp.write_bytes(bytes(out))


# ---------------------------------------------------------------------- helpers
def _open_reader(path: Path, data: bytes, defects: list[str]):
    """Parse header and parameters with py-c3d, its warnings collected into ``defects``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            reader = _c3d.Reader(_io.BytesIO(data))
        except _PY_C3D_ERRORS as exc:
            raise MocapFormatError(
                path, f"damaged header or parameter section ({type(exc).__name__}: {_one_line(exc)})"
            ) from exc
    for w in caught:
        text = _one_line(w.message)
        if text not in _BENIGN:
            defects.append(text)
    return reader


def _layout(reader) -> dict:
    """Sizes of one frame of the data section and where it starts."""
    n_points = int(reader.point_used)
    scale = float(reader.point_scale)
    rate = float(reader.point_rate)
    is_float = scale < 0
    word = 4 if is_float else 2
    n_analog_words = int(reader.analog_used) * int(reader.analog_per_frame)
    return {
        "points": n_points,
        "scale": abs(scale),
        "rate": rate,
        "is_float": is_float,
        "processor": str(reader.proc_type),
        "point_bytes": 4 * n_points * word,
        "frame_bytes": (4 * n_points + n_analog_words) * word,
        "data_start": (int(reader.header.data_block) - 1) * _BLOCK,
        # as Python ints: py-c3d subtracts numpy uint16 scalars, which wrap (with a warning) on damaged headers
        "declared": int(reader.last_frame) - int(reader.first_frame) + 1,
        "header_frames": int(reader.header.last_frame) - int(reader.header.first_frame) + 1,
    }


def _decode_points(path: Path, data: bytes, reader, layout: dict, defects: list[str]) -> np.ndarray:
    """All frames' points, shape (F, M, 3), file units, NaN where invalid."""
    n_points, rate = layout["points"], layout["rate"]
    if n_points <= 0:
        raise MocapFormatError(path, "the file holds no 3D points (POINT:USED is 0)")
    if layout["frame_bytes"] < layout["point_bytes"]:
        raise MocapFormatError(path, "damaged parameters: a negative number of analog samples per frame")
    if not (np.isfinite(rate) and rate > 0):
        raise MocapFormatError(path, f"POINT:RATE is {rate!r}; expected a positive frame rate")
    check_frame_time(str(path), 1.0 / rate, f"1 / POINT:RATE (POINT:RATE is {rate!r})")
    if not layout["is_float"] and layout["scale"] == 0:
        raise MocapFormatError(path, "POINT:SCALE is 0: integer point data cannot be scaled")
    start, frame_bytes, declared = layout["data_start"], layout["frame_bytes"], layout["declared"]
    if start < _BLOCK or start >= len(data):
        raise MocapFormatError(path, f"truncated or damaged: the data section (byte {start}) is not in the file")
    available, rest = divmod(len(data) - start, frame_bytes)
    if available < declared:
        if rest:
            raise MocapFormatError(
                path,
                f"truncated: {declared} frames of {frame_bytes} bytes are declared from byte {start}, "
                f"but the file ends {rest} bytes into frame {available} (0-based)",
            )
        if available == 0:
            raise MocapFormatError(path, "truncated: the data section holds no complete frame")
        if available == layout["header_frames"]:
            defects.append(
                f"the parameters declare {declared} frames but the header and the data hold {available}; "
                f"read {available}"
            )
        else:
            defects.append(
                f"{declared} frames are declared but the file ends after {available} whole frames; read those"
            )
    n_frames = min(available, declared)
    if n_frames <= 0:
        raise MocapFormatError(path, f"the header declares {declared} frames")

    block = np.frombuffer(data, dtype=np.uint8, count=n_frames * frame_bytes, offset=start)
    raw = np.ascontiguousarray(block.reshape(n_frames, frame_bytes)[:, : layout["point_bytes"]])
    endian = ">" if layout["processor"] == "MIPS" else "<"
    if layout["is_float"]:
        # Signalling NaNs in the file raise "invalid value" when widened; they are invalid samples (below).
        with np.errstate(invalid="ignore"):
            if layout["processor"] == "DEC":
                words = DEC_to_IEEE_BYTES(raw.tobytes()).astype(np.float64)
            else:
                words = raw.view(f"{endian}f4").astype(np.float64)
        words = words.reshape(n_frames, n_points, 4)
        xyz = words[..., :3].copy()
        # The fourth word is an integer stored as a float; its sign marks an invalid sample.
        with np.errstate(invalid="ignore"):
            invalid = ~(words[..., 3] >= 0)  # NaN words count as invalid too
    else:
        words = raw.view(f"{endian}i2").reshape(n_frames, n_points, 4)
        xyz = words[..., :3] * layout["scale"]
        invalid = words[..., 3] < 0
    invalid |= ~np.isfinite(xyz).all(axis=-1)
    xyz[invalid] = np.nan
    return xyz


def _labels(reader, n_points: int) -> list[str]:
    """``n_points`` unique stripped labels from POINT:LABELS, LABELS2, ..."""
    labels: list[str] = []
    for key in ["POINT:LABELS"] + [f"POINT:LABELS{i}" for i in range(2, 100)]:
        param = reader.get(key)
        if param is None:
            break
        labels.extend(_string_array(param))
        if len(labels) >= n_points:
            break
    labels = [s.strip() for s in labels[:n_points]]
    labels += [""] * (n_points - len(labels))
    labels = [s or f"marker_{i}" for i, s in enumerate(labels)]
    seen: set[str] = set()
    taken = set(labels)
    next_suffix: dict[str, int] = {}  # per label, the suffix to try next: repeats cost O(1), not O(repeats)
    unique = []
    for s in labels:
        out = s
        k = next_suffix.get(s, 2)
        while out in seen or (out != s and out in taken):
            out = f"{s}_{k}"
            k += 1
        next_suffix[s] = k
        seen.add(out)
        unique.append(out)
    return unique


def _string_array(param) -> list[str]:
    """A C3D character parameter as a list of strings (one for a scalar string)."""
    try:
        if len(param.dimensions) >= 2:
            return [str(s) for s in param.string_array.reshape(-1)]
    except _PY_C3D_ERRORS:  # dimensions that do not fit the bytes: read it as one string
        pass
    return [param.string_value]


def _units(reader, defects: list[str]) -> tuple[str, float]:
    """POINT:UNITS as (unit, metres per unit); millimetres when missing or unknown."""
    param = reader.get("POINT:UNITS")
    units = sorted({s.strip() for s in _string_array(param)} - {""}) if param is not None else []
    unit = units[0] if len(units) == 1 else ""
    factor = LENGTH_UNITS_TO_METRES.get(unit.lower())
    if factor is None:
        found = "missing" if not units else repr(units if len(units) > 1 else unit)
        defects.append(f"POINT:UNITS is {found}; assuming millimetres")
        return "mm", 0.001
    return unit.lower(), factor


def _up_axis(reader) -> str:
    """The letter of POINT:Y_SCREEN when it names an axis, else ``"z"``."""
    param = reader.get("POINT:Y_SCREEN")
    if param is not None:
        text = param.string_value.strip().lower().lstrip("+-")
        if text in ("x", "y", "z"):
            return text
    return "z"


def _one_line(message: object) -> str:
    return " ".join(str(message).split())
