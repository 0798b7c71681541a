"""Seeded mutation of real mocap files, shared by ``tests/io/test_fuzz.py`` and ``scripts/fuzz_readers.py``.

A *case* ``(format, source, kind, seed)`` names one mutant: :func:`mutant_files`
rebuilds its bytes from the real file(s) of ``source``, and :func:`run_case` writes
them to a folder, loads them with :func:`mocap_gpdm.io.load_clip`, poses the clip and
classifies what happened. The same case always gives the same mutant.

Formats and their mutations
---------------------------
* ``bvh`` (every BVH file, the Xia walks included), ``amc`` (an AMC with its ASF;
  either file is mutated): text mutations :data:`TEXT_KINDS` — truncation, byte
  flips, dropped and duplicated tokens and lines, a numeric token replaced by a
  huge or odd value (:data:`ODD_NUMBERS`), and a header edit (``Frames:``,
  ``Frame Time:``, ``CHANNELS``, ``OFFSET``; AMC frame numbers and angle keywords;
  ASF units, lengths, directions, axes, dofs and the root order).
* ``c3d``: binary mutations :data:`BINARY_KINDS` — truncation, byte and bit flips,
  dropped and duplicated byte spans, an odd 16/32-bit value at a random offset,
  and a header edit (a header word, the value of a ``POINT``/``ANALOG`` parameter, or a few
  bytes of the parameter section).
* ``mcap`` (files written by :func:`mocap_gpdm.io.save_mcap` from the real clips):
  the binary mutations of the raw file, which the CRCs must catch, and
  :data:`MCAP_REWRITE_KINDS` — an edited metadata field or frame message written
  back as a well-formed MCAP with valid CRCs, which the reader's own checks must catch.

Outcomes
--------
``loaded`` (a clip whose joint positions were computed), ``MocapFormatError``, or
``other`` (any other exception: a reader bug). A loaded clip is also checked for
non-finite joint positions (NaN is allowed only in frames with missing values).
RuntimeWarnings (overflow, invalid values) are errors, wherever numpy raises them.
"""

from __future__ import annotations

import json
import re
import struct
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "FORMATS",
    "TEXT_KINDS",
    "BINARY_KINDS",
    "MCAP_RAW_KINDS",
    "MCAP_REWRITE_KINDS",
    "ODD_NUMBERS",
    "Source",
    "Case",
    "Outcome",
    "kinds_of",
    "real_sources",
    "make_mcap_sources",
    "mutate_text",
    "mutate_binary",
    "mutant_files",
    "cases",
    "run_case",
]

FORMATS = ("bvh", "amc", "c3d", "mcap")
TEXT_KINDS = ("truncate", "flip", "drop_token", "dup_token", "drop_line", "dup_line", "number", "header")
BINARY_KINDS = ("truncate", "flip", "flip_bit", "drop_span", "dup_span", "odd_value", "header")
MCAP_RAW_KINDS = ("truncate", "flip", "flip_bit", "drop_span", "dup_span")
MCAP_REWRITE_KINDS = ("meta_field", "message")

#: Replacements for numeric tokens: huge, tiny, non-finite, and what Python parses but the formats do not.
ODD_NUMBERS = (
    "0", "-0", "1", "-1", "1e308", "-1e308", "1.7976931348623157e308", "1e309", "-1e309", "1e-320", "1e30",
    "-1e30", "1e15", "inf", "-inf", "nan", "NaN", "Infinity", "1_000", "0x1F", "99999999999999999999999",
    "-99999999999999999999", "2147483648", "4294967296", "1e", ".", "+", "--1", "1.2.3", "\u0663", "\u00b2",
    "123456789.123456789", "360000", "-720", "1e-5", "0.0000001",
)  # fmt: skip
#: Odd frame counts and times for header edits.
_ODD_COUNTS = ("0", "1", "-1", "2", "20000000", "1000000000000", "1_0", "\u00b2", "", "two", "1e3", "+5")
_ODD_TIMES = ("0", "-0.01", "1e300", "1e-300", "60", "60.0001", "1_000", "nan", "inf", "", "0.0083333 1", "1e-9")
#: Odd 16-bit and 32-bit little-endian values for binary edits.
_ODD_WORDS = (0, 1, 2, 0x7F, 0xFF, 0x100, 0x7FFF, 0x8000, 0xFFFF, 0x0101)
_ODD_FLOATS = (0.0, -1.0, 1e-45, 1e38, 3.4e38, -3.4e38, float("nan"), float("inf"), -float("inf"), 1e-30, 65536.0)

_NUMBER = re.compile(rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_TOKEN = re.compile(rb"\S+")


# ----------------------------------------------------------------------------- sources
@dataclass(frozen=True)
class Source:
    """One real file (or file pair) to mutate.

    Attributes
    ----------
    format : str
        One of :data:`FORMATS`.
    name : str
        Display id, e.g. ``"bvh/xia/neutral_16_000.bvh"``.
    files : tuple of (str, str)
        ``(name in the case folder, path of the original)``.
    mutable : tuple of str
        Names (of ``files``) that may be mutated.
    load : str
        The name given to ``load_clip``.
    """

    format: str
    name: str
    files: tuple[tuple[str, str], ...]
    mutable: tuple[str, ...]
    load: str


@dataclass(frozen=True)
class Case:
    """One mutant: the ``index``-th source of ``format``, mutated by ``kind`` with ``seed``."""

    format: str
    index: int
    kind: str
    seed: int


def kinds_of(fmt: str) -> tuple[str, ...]:
    """The mutation kinds of a format."""
    if fmt in ("bvh", "amc"):
        return TEXT_KINDS
    if fmt == "c3d":
        return BINARY_KINDS
    return MCAP_RAW_KINDS + MCAP_REWRITE_KINDS


def real_sources(data: Path) -> dict[str, list[Source]]:
    """The real files of the shared data folder as sources, per text/binary format (``mcap`` not included)."""
    out: dict[str, list[Source]] = {"bvh": [], "amc": [], "c3d": []}
    for p in sorted((data / "bvh").rglob("*")):
        if p.suffix.lower() == ".bvh":
            rel = str(p.relative_to(data))
            out["bvh"].append(Source("bvh", rel, ((p.name, str(p)),), (p.name,), p.name))
    folder = data / "asfamc"
    for p in sorted(folder.glob("*.amc")):
        asf = folder / f"{p.stem}.asf"
        if not asf.is_file():
            asf = folder / f"{p.stem.split('_', 1)[0]}.asf"
        files = ((p.name, str(p)), (f"{p.stem}.asf", str(asf)))
        out["amc"].append(Source("amc", f"asfamc/{p.name}+{asf.name}", files, (p.name, f"{p.stem}.asf"), p.name))
    for p in sorted((data / "c3d").glob("*.c3d")):
        out["c3d"].append(Source("c3d", f"c3d/{p.name}", ((p.name, str(p)),), (p.name,), p.name))
    return out


def make_mcap_sources(data: Path, folder: Path, only: tuple[str, ...] | None = None) -> list[Source]:
    """MCAP files written by :func:`~mocap_gpdm.io.save_mcap` from the real clips, in ``folder``.

    Parameters
    ----------
    data : Path
        The shared data folder.
    folder : Path
        Where the MCAP files are written (existing ones are reused).
    only : tuple of str, optional
        Source names (``Source.name``) to convert; default every real clip.
    """
    from mocap_gpdm.io import load_clip, save_mcap

    folder.mkdir(parents=True, exist_ok=True)
    sources = []
    for fmt, items in real_sources(data).items():
        for src in items:
            if only is not None and src.name not in only:
                continue
            name = re.sub(r"[^A-Za-z0-9_.]+", "_", src.name) + ".mcap"
            out = folder / name
            if not out.is_file():
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the malformed real C3D files warn
                    clip = load_clip(Path(dict(src.files)[src.load]))
                save_mcap(clip, out)
            sources.append(Source("mcap", f"mcap/{name} ({fmt})", ((name, str(out)),), (name,), name))
    return sources


# ----------------------------------------------------------------------------- text mutations
def _line_spans(data: bytes) -> list[tuple[int, int]]:
    starts = [0] + [m.end() for m in re.finditer(rb"\n", data)]
    return [(s, e) for s, e in zip(starts, starts[1:] + [len(data)], strict=True) if e > s]


def _pick(rng: np.random.Generator, items):
    return items[int(rng.integers(0, len(items)))]


def _replace_match(data: bytes, matches: list[re.Match], rng: np.random.Generator, values) -> bytes:
    if not matches:
        return data
    m = _pick(rng, matches)
    new = _pick(rng, values)
    new = new.encode("utf-8") if isinstance(new, str) else new
    return data[: m.start()] + new + data[m.end() :]


def _header_edit_text(name: str, data: bytes, rng: np.random.Generator) -> bytes:
    """Edit a header-like field of a BVH, AMC or ASF file."""
    suffix = name.rsplit(".", 1)[-1].lower()
    if suffix == "bvh":
        targets = [
            (rb"(?<=Frames:)[ \t]*\S*", _ODD_COUNTS),
            (rb"(?<=Frame Time:)[ \t]*\S*", _ODD_TIMES),
            (rb"(?<=CHANNELS )\S+", ("0", "1", "2", "5", "6", "7", "99", "-1", "3_0")),
            (rb"(?<=OFFSET )[^\n]*", ("0 0", "0 0 0 0", "1e308 1e308 1e308", "nan 0 0", "1e309 0 0")),
            (rb"\bJOINT\b", ("ROOT", "End", "JOINT JOINT", "")),
        ]
    elif suffix == "amc":
        targets = [
            (rb"(?m)^\d+(?=\s*$)", _ODD_COUNTS),
            (rb":DEGREES|:FULLY-SPECIFIED", (":RADIANS", ":DEGREES", ":UNKNOWN", "")),
            (rb"(?m)^root\b", ("", "root root", "lfemur")),
        ]
    else:  # asf
        targets = [
            (rb"(?<=length )\S+", ODD_NUMBERS),
            (rb"(?<=mass )\S+", ODD_NUMBERS),
            (rb"(?<=angle )\S+", ("rad", "deg", "grad", "")),
            (rb"(?<=direction )[^\n]*", ("0 0", "1e308 1e308 1e308", "nan 0 0", "1 2 3 4")),
            (rb"(?<=axis )[^\n]*", ("0 0 0 XYQ", "0 0 0", "1e309 0 0 XYZ", "XYZ")),
            (rb"(?<=dof )[^\n]*", ("rx rx", "tx", "", "rx ry rz rx", "l")),
            (rb"(?<=order )[^\n]*", ("TX TY", "RX RX", "", "TX TY TZ RX RY RZ RX")),
        ]
    for k in rng.permutation(len(targets)):  # the first target (in random order) the file has
        pattern, values = targets[int(k)]
        matches = list(re.finditer(pattern, data))
        if matches:
            return _replace_match(data, matches, rng, values)
    return data


def _truncate_or_flip(data: bytes, kind: str, rng: np.random.Generator) -> bytes:
    """A random prefix of ``data``, or 1-3 random bytes replaced (any format)."""
    n = len(data)
    if kind == "truncate":
        return data[: int(rng.integers(0, n))]
    out = bytearray(data)
    for pos in rng.integers(0, n, size=int(rng.integers(1, 4))):
        out[pos] = int(rng.integers(0, 256))
    return bytes(out)


def mutate_text(name: str, data: bytes, kind: str, rng: np.random.Generator) -> bytes:
    """One seeded mutation of a text file's bytes (``kind`` from :data:`TEXT_KINDS`)."""
    n = len(data)
    if not n:
        return data
    if kind in ("truncate", "flip"):
        return _truncate_or_flip(data, kind, rng)
    if kind in ("drop_token", "dup_token"):
        pos = int(rng.integers(0, n))
        while pos > 0 and not data[pos - 1 : pos].isspace():  # back to the start of the token
            pos -= 1
        m = _TOKEN.search(data, pos) or _TOKEN.search(data)
        if m is None:
            return data
        return (
            data[: m.start()] + data[m.end() :] if kind == "drop_token" else data[: m.end()] + b" " + data[m.start() :]
        )
    if kind in ("drop_line", "dup_line"):
        s, e = _pick(rng, _line_spans(data))
        return data[:s] + data[e:] if kind == "drop_line" else data[:e] + data[s:e] + data[e:]
    if kind == "number":
        return _replace_match(data, list(_NUMBER.finditer(data)), rng, ODD_NUMBERS)
    if kind == "header":
        return _header_edit_text(name, data, rng)
    raise ValueError(f"unknown text mutation {kind!r}")


# ----------------------------------------------------------------------------- binary mutations
def _odd_bytes(rng: np.random.Generator) -> bytes:
    if rng.random() < 0.5:
        return struct.pack("<H", _pick(rng, _ODD_WORDS))
    return struct.pack("<f", _pick(rng, _ODD_FLOATS))


#: C3D header fields (byte offset, size): parameter block, points, analog, first/last frame, gap, scale,
#: data block, analog per frame, rate.
_C3D_HEADER_FIELDS = ((0, 1), (2, 2), (4, 2), (6, 2), (8, 2), (10, 2), (12, 4), (16, 2), (18, 2), (20, 4))
_C3D_PARAMS = (b"USED", b"FRAMES", b"RATE", b"SCALE", b"DATA_START", b"LABELS", b"UNITS", b"X_SCREEN",
               b"Y_SCREEN", b"DESCRIPTIONS", b"GEN_SCALE", b"OFFSET", b"FORMAT")  # fmt: skip


def _c3d_header_edit(data: bytes, rng: np.random.Generator) -> bytes:
    """An odd value in a C3D header word, or in the data of a POINT/ANALOG parameter."""
    out = bytearray(data)
    if rng.random() < 0.4 or len(data) < 1024:
        at, size = _pick(rng, _C3D_HEADER_FIELDS)
        value = struct.pack("<f", _pick(rng, _ODD_FLOATS)) if size == 4 else struct.pack("<H", _pick(rng, _ODD_WORDS))
        value = bytes([int(_pick(rng, _ODD_WORDS)) & 0xFF]) if size == 1 else value
        out[at : at + size] = value[:size]
        return bytes(out[: len(data)])
    param_start = (data[0] - 1) * 512 if data[0] >= 1 else 512
    if rng.random() < 0.3:  # a few bytes anywhere in the parameter section's first blocks
        for at in rng.integers(param_start, min(len(data), param_start + 2048), size=int(rng.integers(2, 7))):
            out[int(at)] = int(rng.integers(0, 256))
        return bytes(out)
    found = [m.start() for p in _C3D_PARAMS for m in re.finditer(re.escape(p), data[param_start : param_start + 20000])]
    if not found:
        return data
    name_at = param_start + _pick(rng, found)
    # after the name: 2-byte offset to the next parameter, type, number of dimensions, dimensions, data
    name_len = data[name_at - 2] if name_at >= 2 else 0
    head = name_at + (name_len if 0 < name_len < 128 else 4) + 2
    if head + 2 > len(data):
        return data
    ndim = data[head + 1]
    target = head + 2 + (ndim if ndim < 8 else 0) + int(rng.integers(0, 4)) * 2
    if rng.random() < 0.25:  # the type or a dimension instead of the value
        target = head + int(rng.integers(0, 3))
    value = _odd_bytes(rng)
    out[target : target + len(value)] = value
    return bytes(out[: len(data)])


def mutate_binary(name: str, data: bytes, kind: str, rng: np.random.Generator) -> bytes:
    """One seeded mutation of a binary file's bytes (``kind`` from :data:`BINARY_KINDS`)."""
    n = len(data)
    if not n:
        return data
    if kind in ("truncate", "flip"):
        return _truncate_or_flip(data, kind, rng)
    if kind == "flip_bit":
        out = bytearray(data)
        bit = int(rng.integers(0, 8 * n))
        out[bit // 8] ^= 1 << (bit % 8)
        return bytes(out)
    if kind in ("drop_span", "dup_span"):
        start = int(rng.integers(0, n))
        end = min(n, start + int(rng.integers(1, 65)))
        return data[:start] + data[end:] if kind == "drop_span" else data[:end] + data[start:end] + data[end:]
    if kind == "odd_value":
        out = bytearray(data)
        value = _odd_bytes(rng)
        at = int(rng.integers(0, max(1, n - len(value))))
        out[at : at + len(value)] = value
        return bytes(out[:n])
    if kind == "header":
        return _c3d_header_edit(data, rng)
    raise ValueError(f"unknown binary mutation {kind!r}")


# ----------------------------------------------------------------------------- MCAP rewrites
_MCAP_PARTS: dict[str, tuple[dict[str, str], list[bytes]]] = {}


def _mcap_parts(path: str) -> tuple[dict[str, str], list[bytes]]:
    """The clip metadata and the frame messages of an MCAP file (cached per process)."""
    if path not in _MCAP_PARTS:
        from mcap.reader import make_reader

        from mocap_gpdm.io.mcap import FORMAT, FRAME_TOPIC

        with open(path, "rb") as fh:
            reader = make_reader(fh)
            meta = next(m.metadata for m in reader.iter_metadata() if m.name == FORMAT)
            frames = [m.data for _, _, m in reader.iter_messages(topics=[FRAME_TOPIC])]
        _MCAP_PARTS[path] = (dict(meta), frames)
    return _MCAP_PARTS[path]


def write_raw_mcap(meta: dict[str, str], frames: list[bytes], **writer_options) -> bytes:
    """A well-formed MCAP (its CRCs valid) with this clip metadata and these frame messages.

    ``writer_options`` go to :class:`mcap.writer.Writer` (e.g. ``enable_crcs=False``).
    """
    import io

    from mcap.writer import CompressionType, Writer

    from mocap_gpdm.io.mcap import FORMAT, FRAME_MSG, FRAME_SCHEMA, FRAME_TOPIC

    buf = io.BytesIO()
    w = Writer(buf, compression=CompressionType.ZSTD, **writer_options)
    w.start(profile="ros2", library="mocap_gpdm tests")
    schema = w.register_schema(name=FRAME_SCHEMA, encoding="ros2msg", data=FRAME_MSG.encode())
    channel = w.register_channel(FRAME_TOPIC, message_encoding="cdr", schema_id=schema)
    w.add_metadata(FORMAT, meta)
    for i, data in enumerate(frames):
        w.add_message(channel, log_time=i, publish_time=i, sequence=i, data=data)
    w.finish()
    return buf.getvalue()


def _mutate_skeleton_json(text: str, rng: np.random.Generator) -> str:
    data = text.encode()
    choice = rng.random()
    if choice < 0.5:
        numbers = list(re.finditer(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", data))
        odd = ("1e400", "-1e400", "1e308", "-1e308", "Infinity", "NaN", "-1", "99999", "0.5", "[]", "null", '"x"')
        return _replace_match(data, numbers, rng, odd).decode("utf-8", "replace")
    if choice < 0.7:
        return "[" * int(rng.integers(10, 100000)) + text
    if choice < 0.85:
        kind = _pick(rng, ("drop_token", "dup_token", "flip"))
        return mutate_text("skeleton.json", data, kind, rng).decode("utf-8", "replace")
    d = json.loads(text)
    key = _pick(rng, sorted(d))
    d[key] = _pick(rng, ([], {}, None, 1, "x", [[1e308] * 3], d["joint_names"] * 2))
    return json.dumps(d)


def _mutate_frame_message(frames: list[bytes], rng: np.random.Generator) -> list[bytes]:
    frames = list(frames)
    if not frames:
        return [b"\x00\x01\x00\x00" + bytes(12)]
    k = int(rng.integers(0, len(frames)))
    choice = rng.random()
    if choice < 0.15:
        del frames[k]
    elif choice < 0.3:
        frames.insert(k, frames[k])
    elif choice < 0.45:
        frames[k] = frames[k][: int(rng.integers(0, len(frames[k])))]
    elif choice < 0.6:  # the frame index
        msg = bytearray(frames[k])
        msg[4:8] = struct.pack("<I", _pick(rng, (0, 1, len(frames), len(frames) + 1, 2**31, 2**32 - 1)))
        frames[k] = bytes(msg)
    elif choice < 0.75:  # the length of the values array
        msg = bytearray(frames[k])
        msg[16:20] = struct.pack("<I", _pick(rng, (0, 1, 2**20, 2**32 - 1, struct.unpack_from("<I", msg, 16)[0] + 1)))
        frames[k] = bytes(msg)
    else:  # one value: huge, non-finite
        msg = bytearray(frames[k])
        n_values = struct.unpack_from("<I", msg, 16)[0] if len(msg) >= 20 else 0
        if n_values:
            at = 24 + 8 * int(rng.integers(0, n_values))
            value = _pick(rng, (1e308, -1e308, 1.7976931348623157e308, float("inf"), float("nan"), 1e300, -0.0))
            msg[at : at + 8] = struct.pack("<d", value)
        frames[k] = bytes(msg)
    return frames


def _mutate_mcap_rewrite(path: str, kind: str, rng: np.random.Generator) -> bytes:
    meta, frames = _mcap_parts(path)
    meta = dict(meta)
    if kind == "meta_field":
        key = _pick(rng, ("n_frames", "n_channels", "frame_time", "skeleton", "skeleton", "skeleton", "version"))
        if key == "skeleton":
            meta[key] = _mutate_skeleton_json(meta[key], rng)
        elif key == "frame_time":
            meta[key] = _pick(rng, _ODD_TIMES)
        elif key == "version":
            meta[key] = _pick(rng, ("2", "", "1.0"))
        else:
            meta[key] = _pick(rng, (*_ODD_COUNTS, "4470000", str(int(meta[key]) + 1), str(max(0, int(meta[key]) - 1))))
        return write_raw_mcap(meta, frames, enable_data_crcs=True)
    return write_raw_mcap(meta, _mutate_frame_message(frames, rng), enable_data_crcs=True)


# ----------------------------------------------------------------------------- cases
def mutant_files(source: Source, kind: str, seed: int) -> dict[str, bytes]:
    """The files of one mutant, by name: the mutated one and its unchanged companions."""
    rng = np.random.default_rng(seed)
    originals = {name: Path(path).read_bytes() for name, path in source.files}
    target = _pick(rng, source.mutable)
    if source.format == "mcap" and kind in MCAP_REWRITE_KINDS:
        originals[target] = _mutate_mcap_rewrite(dict(source.files)[target], kind, rng)
    elif source.format in ("c3d", "mcap"):
        originals[target] = mutate_binary(target, originals[target], kind, rng)
    else:
        originals[target] = mutate_text(target, originals[target], kind, rng)
    return originals


def cases(fmt: str, n_sources: int, count: int, seed: int) -> list[Case]:
    """``count`` cases of ``fmt``, spread evenly over sources and kinds, each with its own seed.

    Case ``k`` mutates source ``k % n_sources`` by kind ``k % n_kinds``: every source and every
    kind comes up once ``count`` reaches the larger of the two numbers, and every pair once it
    reaches their least common multiple.
    """
    kinds = kinds_of(fmt)
    out = []
    for k in range(count):
        index, kind = k % n_sources, kinds[k % len(kinds)]
        case_seed = int(np.random.SeedSequence([seed, FORMATS.index(fmt), k]).generate_state(1)[0])
        out.append(Case(fmt, index, kind, case_seed))
    return out


@dataclass
class Outcome:
    """What loading one mutant did."""

    outcome: str  # "loaded", "MocapFormatError" or "other"
    error: str = ""  # "Type: message" of an exception
    non_finite: bool = False
    seconds: float = 0.0


def _non_finite(clip) -> bool:
    """Infinite joint positions, or NaN ones in a frame without missing (NaN) values."""
    from mocap_gpdm.kinematics import joint_positions

    pos = joint_positions(clip, end_sites=True)
    missing = np.isnan(clip.values).any(axis=1)
    return bool(np.isinf(pos).any() or (np.isnan(pos).any(axis=(1, 2)) & ~missing).any())


def run_case(source: Source, case: Case, folder: Path, guard: Callable | None = None) -> Outcome:
    """Write the mutant of ``case`` into ``folder``, load and pose it, and classify the result.

    Parameters
    ----------
    source : Source
    case : Case
    folder : Path
        An empty folder (the mutant's files are written there, and left).
    guard : callable, optional
        A context-manager factory wrapped around the load (e.g. a time limit).
    """
    from mocap_gpdm.io import MocapFormatError, load_clip
    from mocap_gpdm.io.c3d import C3DFormatWarning

    for name, data in mutant_files(source, case.kind, case.seed).items():
        (folder / name).write_bytes(data)
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", C3DFormatWarning)
            warnings.simplefilter("error", RuntimeWarning)  # overflow etc., in our code or what it calls
            if guard is None:
                clip = load_clip(folder / source.load)
                bad = _non_finite(clip)
            else:
                with guard():
                    clip = load_clip(folder / source.load)
                    bad = _non_finite(clip)
    except MocapFormatError as exc:
        ok = bool(exc.path and exc.reason)
        return Outcome("MocapFormatError" if ok else "other", "" if ok else repr(exc), False, _since(start))
    except Exception as exc:  # noqa: BLE001 - classifying: any other exception is what the fuzz looks for
        return Outcome("other", f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}", False, _since(start))
    return Outcome("loaded", "", bad, _since(start))


def _since(start: float) -> float:
    return time.perf_counter() - start
