"""BVH (Biovision hierarchy) reader and writer.

A BVH file is a ``HIERARCHY`` of joints (``ROOT``, ``JOINT``, ``End Site``, each
with an ``OFFSET`` and, for joints, ``CHANNELS``) followed by a ``MOTION`` block
(``Frames:``, ``Frame Time:`` and one line of channel values per frame). What this
reader accepts (DESIGN.md §3):

* per-joint channel lists: any subset of the six channels in any order, so per-joint
  rotation orders (CMU files mix ``Zrotation Yrotation Xrotation`` and
  ``Zrotation Xrotation Yrotation``) and position channels on any joint (Bandai
  Namco files have six channels on every joint);
* rotation channels are intrinsic rotations in the order listed
  (``Zrotation Xrotation Yrotation`` → ``"ZXY"``, ``R = Rz Rx Ry``), in degrees;
* position channels replace the ``OFFSET`` component they name;
* ``End Site`` blocks (kept as :attr:`Skeleton.end_site_offsets`);
* tabs or spaces, LF, CRLF or CR line endings, a UTF-8 byte-order mark, channel
  names in any letter case, joint names with spaces, blank lines in the motion block.

Anything else raises :class:`~mocap_gpdm.io.errors.MocapFormatError` naming the
file, the line and the problem.

Length unit and up axis
-----------------------
BVH has no unit or up-axis field; :func:`read_bvh` infers both from the posed
figure (its height against a human's 1.7 m, and whether it is taller along z than
along y); see :mod:`mocap_gpdm.io._bvh_units` for the heuristic. Pass
``length_unit=`` / ``up_axis=`` to override it.

Writing
-------
:func:`write_bvh` writes BVH-shaped clips exactly (shortest round-trip ``repr`` of
every float) and atomically; :func:`bvh_clip_from_clip` first turns ASF/AMC clips
(and others with extrinsic orders or axis rotations) into BVH-shaped ones, and
:func:`save_bvh` (``mocap_gpdm.io.save_bvh``) does both.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text
from ..core.clip import LENGTH_UNITS_TO_METRES, POSITION_CHANNELS, ROTATION_CHANNELS, Clip, Skeleton
from ..errors import InputError
from ..geometry.euler import euler_sequence_from_bvh_channels
from ._bvh_convert import bvh_clip_from_clip, is_bvh_skeleton
from ._bvh_units import figure_extent, infer_length_unit, infer_up_axis
from ._checks import check_finite_positions, check_frame_time
from ._text import plain_float, plain_floats, plain_int, read_text
from .errors import MocapFormatError

__all__ = ["BVH_UNITS", "read_bvh", "write_bvh", "save_bvh", "bvh_clip_from_clip", "infer_length_unit", "infer_up_axis"]

_CHANNEL_NAMES = {c.lower(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}


# --------------------------------------------------------------------------- #
# hierarchy                                                                    #
# --------------------------------------------------------------------------- #
@dataclass
class _Node:
    """A joint or end site while the hierarchy is parsed."""

    name: str
    parent: int
    line: int
    end_site: bool = False
    offset: list[float] | None = None
    channels: list[str] | None = None
    children: list[int] = field(default_factory=list)


class _Tokens:
    """Whitespace tokens of the hierarchy, each with its 1-based line number."""

    def __init__(self, path: str, lines: Sequence[str], start: int, stop: int) -> None:
        self.path = path
        self.items: list[tuple[str, int]] = []
        for i in range(start, stop):
            self.items.extend((t, i + 1) for t in lines[i].split())
        self.pos = 0
        self.last_line = stop if stop > start else start + 1

    def error(self, message: str, line: int | None = None) -> MocapFormatError:
        return MocapFormatError(self.path, message, line if line is not None else self.last_line)

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(f"file ends inside the HIERARCHY section, expected {what} (truncated file?)")
        tok = self.items[self.pos]
        self.pos += 1
        return tok

    def rest_of_line(self, line: int) -> list[str]:
        """The remaining tokens on ``line`` (consumed)."""
        out = []
        while self.pos < len(self.items) and self.items[self.pos][1] == line:
            out.append(self.items[self.pos][0])
            self.pos += 1
        return out

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok != word:
            raise self.error(f"expected {word!r}, got {tok!r}", line)
        return line

    def number(self, tok: str, what: str, line: int) -> float:
        try:
            return plain_float(tok)
        except ValueError as exc:
            raise self.error(f"{what}: {exc}", line) from None


def _parse_offset(tokens: _Tokens, node: _Node, line: int) -> None:
    if node.offset is not None:
        raise tokens.error(f"{node.name!r} has a second OFFSET", line)
    words = tokens.rest_of_line(line)
    if len(words) != 3:
        raise tokens.error(f"expected 3 OFFSET values, got {len(words)}", line)
    node.offset = [tokens.number(w, f"OFFSET {axis}", line) for w, axis in zip(words, "xyz", strict=True)]


def _parse_channels(tokens: _Tokens, node: _Node, line: int) -> None:
    if node.end_site:
        raise tokens.error("an End Site cannot have CHANNELS", line)
    if node.channels is not None:
        raise tokens.error(f"joint {node.name!r} has a second CHANNELS line", line)
    count_tok, count_line = tokens.next("the channel count")
    try:
        count = plain_int(count_tok)
    except ValueError:
        raise tokens.error(f"CHANNELS: the channel count {count_tok!r} is not an integer", count_line) from None
    if not 0 <= count <= 6:
        raise tokens.error(f"CHANNELS: expected 0 to 6 channels, got {count}", count_line)
    names = tokens.rest_of_line(count_line) if count_line == line else []
    if len(names) != count:
        raise tokens.error(f"CHANNELS {count}: expected {count} channel names, got {len(names)}", line)
    channels = []
    for name in names:
        canonical = _CHANNEL_NAMES.get(name.lower())
        if canonical is None:
            known = " ".join(POSITION_CHANNELS + ROTATION_CHANNELS)
            raise tokens.error(f"unknown channel {name!r} (known: {known})", line)
        if canonical in channels:
            raise tokens.error(f"channel {canonical} listed twice for joint {node.name!r}", line)
        channels.append(canonical)
    node.channels = channels


def _parse_hierarchy(tokens: _Tokens) -> list[_Node]:
    """Parse ROOT ... } into nodes in file order (joints and end sites mixed)."""
    nodes: list[_Node] = []
    stack: list[int] = []
    tok, line = tokens.next("'HIERARCHY'")
    if tok != "HIERARCHY":
        raise tokens.error(f"expected 'HIERARCHY' at the start of a BVH file, got {tok!r}", line)
    while True:
        tok, line = tokens.next("'ROOT'" if not nodes else "'JOINT', 'End Site', OFFSET, CHANNELS or '}'")
        if tok in ("ROOT", "JOINT", "End"):
            if tok == "ROOT" and nodes:
                raise tokens.error("a second ROOT: only one skeleton per file is supported", line)
            if tok != "ROOT" and not nodes:
                raise tokens.error(f"expected 'ROOT' before {tok!r}", line)
            if tok != "ROOT" and nodes[stack[-1]].end_site:
                raise tokens.error(f"an End Site cannot contain {tok!r}", line)
            if tok != "ROOT" and nodes[stack[-1]].offset is None:
                raise tokens.error(f"{nodes[stack[-1]].name!r} has no OFFSET before its children", line)
            words = tokens.rest_of_line(line)
            brace = bool(words) and words[-1] == "{"
            if brace:
                words = words[:-1]
            if tok == "End":
                if words != ["Site"]:
                    raise tokens.error(f"expected 'End Site', got {' '.join(['End', *words])!r}", line)
                name = f"{nodes[stack[-1]].name} End Site"
            else:
                if not words:
                    raise tokens.error(f"{tok} without a name", line)
                name = " ".join(words)
            if not brace:
                tokens.expect("{")
            parent = stack[-1] if stack else -1
            node = _Node(name=name, parent=parent, line=line, end_site=tok == "End")
            if parent >= 0:
                nodes[parent].children.append(len(nodes))
            stack.append(len(nodes))
            nodes.append(node)
        elif tok == "OFFSET" and stack:
            _parse_offset(tokens, nodes[stack[-1]], line)
        elif tok == "CHANNELS" and stack:
            _parse_channels(tokens, nodes[stack[-1]], line)
        elif tok == "}" and stack:
            node = nodes[stack.pop()]
            if node.offset is None:
                raise tokens.error(f"{node.name!r} (line {node.line}) has no OFFSET", line)
            if not stack:
                return nodes
        else:
            where = f"inside {nodes[stack[-1]].name!r}" if stack else "in the HIERARCHY section"
            raise tokens.error(f"unexpected {tok!r} {where}", line)


def _skeleton_parts(path: str, nodes: list[_Node]) -> dict:
    """Joint and end-site arrays of the parsed nodes, for :class:`Skeleton`."""
    joint_of_node: dict[int, int] = {}
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    seqs: list[str] = []
    es_parents: list[int] = []
    es_offsets: list[list[float]] = []
    seen: set[str] = set()
    for i, node in enumerate(nodes):
        assert node.offset is not None
        if node.end_site:
            es_parents.append(joint_of_node[node.parent])
            es_offsets.append(node.offset)
            continue
        if node.name in seen:
            raise MocapFormatError(path, f"joint name {node.name!r} is used twice", node.line)
        joint_of_node[i] = len(names)
        names.append(node.name)
        seen.add(node.name)
        parents.append(joint_of_node[node.parent] if node.parent >= 0 else -1)
        offsets.append(node.offset)
        ch = tuple(node.channels or ())
        channels.append(ch)
        seqs.append(euler_sequence_from_bvh_channels(ch))
    return {
        "joint_names": tuple(names),
        "parents": np.array(parents, dtype=np.intp),
        "offsets": np.array(offsets, dtype=np.float64).reshape(-1, 3),
        "channels": tuple(channels),
        "euler_sequences": tuple(seqs),
        "axis_rotations": np.tile([1.0, 0.0, 0.0, 0.0], (len(names), 1)),
        "end_site_parents": np.array(es_parents, dtype=np.intp),
        "end_site_offsets": np.array(es_offsets, dtype=np.float64).reshape(-1, 3),
    }


# --------------------------------------------------------------------------- #
# motion                                                                       #
# --------------------------------------------------------------------------- #
def _next_content_line(lines: Sequence[str], i: int) -> int:
    while i < len(lines) and not lines[i].strip():
        i += 1
    return i


def _parse_motion_header(path: str, lines: Sequence[str], i: int) -> tuple[int, float, int]:
    """Parse ``Frames:`` and ``Frame Time:`` after the MOTION line; return (frames, frame_time, next line)."""
    i = _next_content_line(lines, i)
    if i >= len(lines):
        raise MocapFormatError(path, "file ends after MOTION, expected 'Frames:' (truncated file?)", len(lines))
    words = lines[i].split()
    if not words[0].startswith("Frames:"):
        raise MocapFormatError(path, f"expected 'Frames: <count>' after MOTION, got {lines[i].strip()!r}", i + 1)
    rest = [words[0][len("Frames:") :]] if words[0] != "Frames:" else []
    rest += words[1:]
    try:
        if len(rest) != 1:
            raise ValueError
        n_frames = plain_int(rest[0])
    except ValueError:
        raise MocapFormatError(
            path, f"expected one non-negative integer after 'Frames:', got {lines[i].strip()!r}", i + 1
        ) from None
    i = _next_content_line(lines, i + 1)
    if i >= len(lines):
        raise MocapFormatError(path, "file ends after 'Frames:', expected 'Frame Time:' (truncated file?)", len(lines))
    text = lines[i].strip()
    if not text.startswith("Frame Time:"):
        raise MocapFormatError(path, f"expected 'Frame Time: <seconds>' after 'Frames:', got {text!r}", i + 1)
    words = text[len("Frame Time:") :].split()
    try:
        if len(words) != 1:
            raise InputError(f"expected one number, got {len(words)} tokens")
        frame_time = plain_float(words[0])
    except ValueError as exc:
        raise MocapFormatError(path, f"'Frame Time:' is not followed by a number of seconds ({exc})", i + 1) from None
    check_frame_time(path, frame_time, "'Frame Time:'", i + 1)
    return n_frames, frame_time, i + 1


def _parse_values(
    path: str, lines: Sequence[str], start: int, n_frames: int, n_channels: int
) -> tuple[np.ndarray, list[int]]:
    """Channel values of the motion lines from ``start``, shape (n_frames, n_channels), and each frame's line.

    Nothing is allocated from the ``Frames:`` count: the frames are the lines the
    file holds, and their number must match it. A skeleton without channels has
    an empty line per frame, so the count cannot exceed the lines that follow.
    """
    if n_channels == 0:
        if n_frames > len(lines) - start:
            raise MocapFormatError(
                path,
                f"'Frames: {n_frames}' but only {len(lines) - start} motion lines follow "
                "(a skeleton without channels has one empty line per frame)",
                len(lines),
            )
        for i in range(start, len(lines)):
            if lines[i].split():
                raise MocapFormatError(path, "expected no values (the skeleton has no channels)", i + 1)
        return np.zeros((n_frames, 0)), list(range(start + 1, start + 1 + n_frames))
    flat: list[str] = []
    rows = 0
    line_of_row: list[int] = []
    for i in range(start, len(lines)):
        toks = lines[i].split()
        if not toks:
            continue
        if rows == n_frames:
            raise MocapFormatError(
                path, f"more motion lines than the {n_frames} frames the 'Frames:' line declares", i + 1
            )
        if len(toks) != n_channels:
            raise MocapFormatError(
                path, f"frame {rows}: expected {n_channels} values (one per channel), got {len(toks)}", i + 1
            )
        flat.extend(toks)
        line_of_row.append(i + 1)
        rows += 1
    if rows < n_frames:
        raise MocapFormatError(
            path, f"'Frames: {n_frames}' but the file has only {rows} motion lines (truncated file?)", len(lines)
        )
    values, bad, reason = plain_floats(flat)
    if bad is not None:
        row, col = divmod(bad, n_channels)
        raise MocapFormatError(path, f"frame {row}, value {col + 1}: {reason}", line_of_row[row])
    return values.reshape(n_frames, n_channels), line_of_row


# --------------------------------------------------------------------------- #
# public                                                                       #
# --------------------------------------------------------------------------- #
def read_bvh(
    path: str | os.PathLike[str],
    *,
    length_unit: str | None = None,
    up_axis: str | None = None,
) -> Clip:
    """Read a BVH file.

    Parameters
    ----------
    path : str or PathLike
        The ``.bvh`` file.
    length_unit : str, optional
        The file's length unit, a key of
        :data:`~mocap_gpdm.core.clip.LENGTH_UNITS_TO_METRES`; inferred from the
        figure's height when omitted (see the module docstring).
    up_axis : {"x", "y", "z"}, optional
        The file's up axis; inferred (y or z) when omitted.

    Returns
    -------
    clip : Clip
        Skeleton with ``offset_frame="parent"``, intrinsic Euler sequences
        (``"ZXY"``...), identity axis rotations; ``values`` of shape
        (frames, channels) in degrees and file length units, as in the file;
        ``frame_time`` in seconds from ``Frame Time``.

    Raises
    ------
    MocapFormatError
        For anything that is not a well-formed BVH file, naming file and line.
    OSError
        When the file cannot be read.
    """
    spath = str(path)
    if length_unit is not None and length_unit not in LENGTH_UNITS_TO_METRES:
        raise InputError(f"length_unit: expected one of {sorted(LENGTH_UNITS_TO_METRES)}, got {length_unit!r}")
    if up_axis is not None and up_axis not in ("x", "y", "z"):
        raise InputError(f"up_axis: expected 'x', 'y' or 'z', got {up_axis!r}")
    text = read_text(spath)
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()  # the newline that ends the last line
    motion = next((i for i, line in enumerate(lines) if line.split()[:1] == ["MOTION"]), None)
    tokens = _Tokens(spath, lines, 0, len(lines) if motion is None else motion)
    nodes = _parse_hierarchy(tokens)
    if tokens.pos != len(tokens.items):
        tok, line = tokens.items[tokens.pos]
        what = (
            "a second ROOT: only one skeleton per file is supported"
            if tok == "ROOT"
            else f"unexpected {tok!r} after the end of the hierarchy"
        )
        raise MocapFormatError(spath, what, line)
    if motion is None:
        raise MocapFormatError(spath, "no MOTION section (truncated file?)", len(lines))
    if len(lines[motion].split()) != 1:
        raise MocapFormatError(spath, f"expected 'MOTION' alone on its line, got {lines[motion].strip()!r}", motion + 1)
    parts = _skeleton_parts(spath, nodes)
    n_channels = sum(len(c) for c in parts["channels"])
    n_frames, frame_time, start = _parse_motion_header(spath, lines, motion + 1)
    values, frame_lines = _parse_values(spath, lines, start, n_frames, n_channels)

    skeleton = Skeleton(**parts, offset_frame="parent", name=Path(spath).stem)
    if length_unit is None or up_axis is None:
        extent = figure_extent(skeleton, values)
        up = up_axis or infer_up_axis(extent)
        unit, factor = (
            infer_length_unit(float(extent["xyz".index(up)]))
            if length_unit is None
            else (length_unit, LENGTH_UNITS_TO_METRES[length_unit])
        )
    else:
        up, unit, factor = up_axis, length_unit, LENGTH_UNITS_TO_METRES[length_unit]
    skeleton = Skeleton(
        **parts, offset_frame="parent", length_unit=unit, metres_per_unit=factor, up_axis=up, name=skeleton.name
    )
    clip = Clip(skeleton, values, frame_time, source=spath)
    check_finite_positions(clip, spath, frame_lines)
    return clip


# --------------------------------------------------------------------------- #
# writer                                                                       #
# --------------------------------------------------------------------------- #
def _preorder(skeleton: Skeleton) -> list[int]:
    """Joints in depth-first pre-order (children in index order): the order a BVH file lists them."""
    children: list[list[int]] = [[] for _ in range(skeleton.n_joints)]
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            children[p].append(j)
    order: list[int] = []
    stack = [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children[j]))
    return order


def _fmt(x: float) -> str:
    """Shortest text that reads back to the same float64."""
    return repr(float(x)) if x != 0 else "0"


def _hierarchy_text(skeleton: Skeleton, order: list[int]) -> list[str]:
    children: list[list[int]] = [[] for _ in range(skeleton.n_joints)]
    for j in order:
        p = skeleton.parents[j]
        if p >= 0:
            children[p].append(j)
    sites: list[list[int]] = [[] for _ in range(skeleton.n_joints)]
    for e, p in enumerate(skeleton.end_site_parents):
        sites[p].append(e)
    out = ["HIERARCHY"]

    def offset(v: np.ndarray) -> str:
        return "OFFSET " + " ".join(_fmt(x) for x in v)

    # Explicit stack of (joint, depth, closing) so deep skeletons need no recursion.
    stack: list[tuple[int, int, bool]] = [(order[0], 0, False)]
    while stack:
        j, depth, closing = stack.pop()
        tab = "\t" * depth
        if closing:
            for e in sites[j]:
                out += [
                    f"{tab}\tEnd Site",
                    f"{tab}\t{{",
                    f"{tab}\t\t{offset(skeleton.end_site_offsets[e])}",
                    f"{tab}\t}}",
                ]
            out.append(f"{tab}}}")
            continue
        kind = "ROOT" if skeleton.parents[j] < 0 else "JOINT"
        ch = skeleton.channels[j]
        out += [f"{tab}{kind} {skeleton.joint_names[j]}", f"{tab}{{", f"{tab}\t{offset(skeleton.offsets[j])}"]
        out.append(f"{tab}\tCHANNELS {len(ch)}" + "".join(" " + c for c in ch))
        stack.append((j, depth, True))
        stack.extend((c, depth + 1, False) for c in reversed(children[j]))
    return out


def write_bvh(clip: Clip, path: str | os.PathLike[str]) -> None:
    """Write a clip as a BVH file, atomically.

    The text is written to a temporary file in the same folder, then renamed over
    ``path``, so that an interrupted write never leaves a half-written file.
    Values are written with Python's shortest round-trip ``repr``, so reading the
    file back gives the same clip bit for bit (joints in depth-first order).

    Parameters
    ----------
    clip : Clip
        A clip whose skeleton is BVH-shaped: one root, ``offset_frame="parent"``,
        identity axis rotations and intrinsic Euler sequences matching the
        channels (what :func:`read_bvh` produces). Convert other clips (ASF/AMC)
        with :func:`bvh_clip_from_clip` first; :func:`save_bvh` does that for you.
    path : str or PathLike
        Destination ``.bvh`` file; replaced if it exists.

    Raises
    ------
    ValueError
        For a skeleton that BVH cannot hold as it is, or non-finite values.
    """
    sk = clip.skeleton
    if sk.n_joints == 0 or int(np.sum(sk.parents < 0)) != 1:
        raise InputError(f"write_bvh: a BVH file holds one skeleton with one root; this clip has "
                         f"{int(np.sum(sk.parents < 0))} roots")  # fmt: skip
    if not is_bvh_skeleton(sk):
        raise InputError(
            "write_bvh: the skeleton is not BVH-shaped (ASF offsets, axis rotations or extrinsic Euler "
            "sequences); convert it first, e.g. with mocap_gpdm.io.save_bvh"
        )
    if not np.all(np.isfinite(clip.values)):
        raise InputError("write_bvh: BVH cannot hold missing (NaN) or infinite values")
    for name in sk.joint_names:
        words = name.split()
        if not words or name != " ".join(words) or "{" in words or "}" in words:
            raise InputError(f"write_bvh: joint name {name!r} would not read back (empty, odd whitespace or braces)")
    order = _preorder(sk)
    starts = sk.channel_starts
    cols = np.concatenate([np.arange(starts[j], starts[j] + len(sk.channels[j])) for j in order]).astype(np.intp)
    lines = _hierarchy_text(sk, order)
    lines += ["MOTION", f"Frames: {clip.n_frames}", f"Frame Time: {_fmt(clip.frame_time)}"]
    values = clip.values[:, cols] + 0.0  # + 0.0 turns -0.0 into 0.0
    lines += [" ".join(map(repr, row)) for row in values.tolist()]
    atomic_write_text(path, "\n".join(lines) + "\n")


#: What ``save_bvh(unit=...)`` takes: metres, centimetres, or the file's own unit.
BVH_UNITS = ("m", "cm", "file")


def save_bvh(clip: Clip, path: str | os.PathLike[str], *, unit: str = "file") -> None:
    """Write a clip as a BVH file, atomically (temporary file, then rename).

    BVH-shaped clips (from :func:`read_bvh`) are written as they are and read back
    identically. Others (ASF/AMC) are first converted by :func:`bvh_clip_from_clip`,
    which keeps every joint's world pose. Marker clips (several roots) cannot be
    written as BVH.

    Parameters
    ----------
    clip : Clip
    path : str or PathLike
        Destination; replaced if it exists.
    unit : {"file", "m", "cm"}
        The length unit of the written offsets and root positions: the clip's own
        (``"file"``), or metres or centimetres (:meth:`Clip.in_length_unit`). BVH has no
        unit field; Blender's importer reads one unit as one metre at its default scale,
        so ``"m"`` imports at the right size (``"cm"``: import with scale 0.01).

    Raises
    ------
    ValueError
        For clips BVH cannot hold (several roots, missing values), an unknown ``unit``,
        or ``"m"``/``"cm"`` for a clip whose length unit is unknown.
    """
    if unit not in BVH_UNITS:
        raise InputError(f"unit: expected one of {', '.join(BVH_UNITS)}, got {unit!r}")
    clip = bvh_clip_from_clip(clip)
    write_bvh(clip if unit == "file" else clip.in_length_unit(unit), path)
