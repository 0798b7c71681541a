"""The ASF (Acclaim skeleton) parser behind :func:`mocap_gpdm.io.asf_amc.read_asf`.

Reads the sections of an ASF file into a parser state (units, root, bones,
hierarchy), checking every entry and naming file and line in a
:class:`~mocap_gpdm.io.errors.MocapFormatError`, then builds the
:class:`~mocap_gpdm.core.clip.Skeleton`: bones in file order with parents first,
offsets ``direction * length``, extrinsic Euler sequences from the dofs and the
``axis`` rotations as quaternions. The format is described in
:mod:`mocap_gpdm.io.asf_amc`.
"""

from __future__ import annotations

import heapq
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.clip import LENGTH_UNITS_TO_METRES, Skeleton
from ..geometry.euler import _parse_sequence, _quat_from_euler, euler_sequence_from_asf_order
from ._text import plain_float, read_text
from .errors import MocapFormatError

__all__ = ["_read_asf"]

_ROOT = "root"
#: Accepted range of the ``:units`` ``mass`` and ``length`` factors (CMU: length 0.45).
_MIN_UNIT, _MAX_UNIT = 1e-6, 1e6
_ASF_SECTIONS = ("version", "name", "units", "documentation", "root", "bonedata", "hierarchy", "skin")
_DOF_CHANNELS = {
    "rx": "Xrotation", "ry": "Yrotation", "rz": "Zrotation",
    "tx": "Xposition", "ty": "Yposition", "tz": "Zposition",
}  # fmt: skip


@dataclass
class _Bone:
    name: str
    line: int
    name_line: int = 0
    direction: list[float] | None = None
    direction_line: int = 0
    length: float | None = None
    axis: list[float] | None = None
    axis_order: str = "xyz"
    dof: list[str] = field(default_factory=list)
    parent: str | None = None
    seen: set[str] = field(default_factory=set)


@dataclass
class _AsfState:
    """What the ASF parser has collected so far."""

    path: str
    name: str = ""
    length: float = 1.0
    angle: str = "deg"
    root_order: list[str] | None = None
    root_axis: str = "xyz"
    root_position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    root_orientation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    bones: dict[str, _Bone] = field(default_factory=dict)
    hierarchy_seen: bool = False
    root_seen: set[str] = field(default_factory=set)
    units_seen: set[str] = field(default_factory=set)

    def error(self, message: str, line: int | None = None) -> MocapFormatError:
        return MocapFormatError(self.path, message, line)


def _tokens(line: str) -> list[str]:
    """Tokens of an ASF/AMC line: comments dropped, commas and parentheses as whitespace."""
    line = line.split("#", 1)[0]
    if "," in line or "(" in line or ")" in line:
        line = line.replace(",", " ").replace("(", " ").replace(")", " ")
    return line.split()


def _floats(st: _AsfState, toks: list[str], n: int, what: str, line: int) -> list[float]:
    if len(toks) != n:
        raise st.error(f"{what}: expected {n} value{'s' if n > 1 else ''}, got {len(toks)}", line)
    out = []
    for t in toks:
        try:
            out.append(plain_float(t))
        except ValueError as exc:
            raise st.error(f"{what}: {exc}", line) from None
    return out


def _axis_order(st: _AsfState, token: str, what: str, line: int) -> str:
    try:
        seq = euler_sequence_from_asf_order(token)
    except ValueError:
        seq = ""
    if len(seq) != 3:
        raise st.error(f"{what}: expected an axis order such as XYZ, got {token!r}", line)
    return seq


def _parse_units(st: _AsfState, toks: list[str], line: int) -> None:
    key = toks[0].lower()
    if key in st.units_seen:
        raise st.error(f":units has a second {key!r} entry", line)
    st.units_seen.add(key)
    if key in ("mass", "length"):
        (value,) = _floats(st, toks[1:], 1, f":units {key}", line)
        if not _MIN_UNIT <= value <= _MAX_UNIT:
            raise st.error(
                f":units {key}: expected a positive factor in [{_MIN_UNIT:g}, {_MAX_UNIT:g}], got {value}", line
            )
        if key == "length":
            st.length = value
    elif key == "angle":
        if len(toks) != 2 or toks[1].lower() not in ("deg", "rad"):
            raise st.error(f":units angle: expected 'deg' or 'rad', got {' '.join(toks[1:])!r}", line)
        st.angle = toks[1].lower()
    else:
        raise st.error(f":units: unknown entry {toks[0]!r} (expected mass, length or angle)", line)


def _parse_root(st: _AsfState, toks: list[str], line: int) -> None:
    key = toks[0].lower()
    if key in st.root_seen:
        raise st.error(f":root has a second {key!r} entry", line)
    st.root_seen.add(key)
    if key == "order":
        order = [t.lower() for t in toks[1:]]
        bad = [t for t in order if t not in _DOF_CHANNELS]
        if bad or not order:
            raise st.error(f":root order: expected tokens from TX TY TZ RX RY RZ, got {' '.join(toks[1:])!r}", line)
        if len(set(order)) != len(order):
            raise st.error(f":root order lists a channel twice: {' '.join(toks[1:])!r}", line)
        st.root_order = order
    elif key == "axis":
        if len(toks) != 2:
            raise st.error(f":root axis: expected one axis order such as XYZ, got {len(toks) - 1} tokens", line)
        st.root_axis = _axis_order(st, toks[1], ":root axis", line)
    elif key == "position":
        st.root_position = _floats(st, toks[1:], 3, ":root position", line)
    elif key == "orientation":
        st.root_orientation = _floats(st, toks[1:], 3, ":root orientation", line)
    else:
        raise st.error(f":root: unknown entry {toks[0]!r} (expected order, axis, position or orientation)", line)


def _parse_bone_entry(st: _AsfState, bone: _Bone, toks: list[str], line: int) -> None:
    key = toks[0].lower()
    if key in bone.seen:
        raise st.error(f"bone {bone.name or '?'!r} has a second {key!r} entry", line)
    bone.seen.add(key)
    if key == "name":
        if len(toks) != 2:
            raise st.error(f"bone name: expected one name, got {len(toks) - 1} tokens", line)
        bone.name = toks[1]
        bone.name_line = line
    elif key == "direction":
        bone.direction = _floats(st, toks[1:], 3, "bone direction", line)
        bone.direction_line = line
    elif key == "length":
        (bone.length,) = _floats(st, toks[1:], 1, "bone length", line)
    elif key == "axis":
        if len(toks) != 5:
            raise st.error(f"bone axis: expected 3 angles and an axis order, got {len(toks) - 1} tokens", line)
        bone.axis = _floats(st, toks[1:4], 3, "bone axis", line)
        bone.axis_order = _axis_order(st, toks[4], "bone axis", line)
    elif key == "dof":
        dof = [t.lower() for t in toks[1:]]
        for d in dof:
            if d not in ("rx", "ry", "rz"):
                extra = (
                    " (translation and length dofs on bones are not supported)" if d in ("tx", "ty", "tz", "l") else ""
                )
                raise st.error(f"bone {bone.name!r}: unknown dof {d!r}{extra}", line)
        if len(set(dof)) != len(dof):
            raise st.error(f"bone {bone.name!r}: dof lists an axis twice: {' '.join(toks[1:])!r}", line)
        bone.dof = dof
    elif key == "id":
        _floats(st, toks[1:], 1, "bone id", line)
    elif key in ("bodymass", "cofmass"):
        _floats(st, toks[1:], 1, f"bone {key}", line)
    elif key == "limits":
        pass  # ranges are not used; continuation lines start with a number and are skipped
    else:
        raise st.error(f"bone {bone.name!r}: unknown entry {toks[0]!r}", line)


def _is_limit(tok: str) -> bool:
    """Whether ``tok`` can be a bound of ``limits``: a plain number, or ``inf``/``-inf`` (Acclaim spec)."""
    if tok.lower() in ("inf", "-inf", "+inf"):
        return True
    try:
        plain_float(tok)
    except ValueError:
        return False
    return True


def _add_bone(st: _AsfState, bone: _Bone, line: int) -> None:
    if not bone.name:
        raise st.error(f"bone that begins on line {bone.line} has no name", line)
    if bone.name == _ROOT:
        raise st.error("a bone named 'root': the root is defined by the :root section (two roots)", bone.name_line)
    if bone.name in st.bones:
        raise st.error(f"bone name {bone.name!r} is used twice", bone.name_line)
    missing = [k for k in ("direction", "length", "axis") if k not in bone.seen]
    if missing:
        raise st.error(f"bone {bone.name!r} has no {' and '.join(missing)}", bone.line)
    st.bones[bone.name] = bone


def _parse_hierarchy_line(st: _AsfState, toks: list[str], line: int) -> None:
    parent, children = toks[0], toks[1:]
    if parent != _ROOT and parent not in st.bones:
        raise st.error(f":hierarchy: unknown bone {parent!r}", line)
    if not children:
        raise st.error(f":hierarchy: {parent!r} is listed without children", line)
    for child in children:
        if child == _ROOT:
            raise st.error(":hierarchy: 'root' cannot be a child", line)
        if child not in st.bones:
            raise st.error(f":hierarchy: unknown bone {child!r}", line)
        bone = st.bones[child]
        if bone.parent == parent:
            raise st.error(f":hierarchy: bone {child!r} is listed twice under {parent!r}", line)
        if bone.parent is not None:
            raise st.error(f":hierarchy: bone {child!r} has two parents ({bone.parent!r} and {parent!r})", line)
        bone.parent = parent


def _parse_asf_text(path: str, text: str) -> _AsfState:
    st = _AsfState(path)
    section = ""
    bone: _Bone | None = None
    in_block = False  # inside begin ... end of :hierarchy
    last_key = ""
    seen_sections: set[str] = set()
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()
    for i, raw in enumerate(lines):
        n = i + 1
        if raw.lstrip().startswith(":"):
            if bone is not None:
                raise st.error(f"bone {bone.name or '?'!r} (line {bone.line}) has no 'end'", n)
            if in_block:
                raise st.error(":hierarchy has no 'end'", n)
            words = raw.split("#", 1)[0].split()
            section = words[0][1:].lower()
            if section not in _ASF_SECTIONS:
                raise st.error(f"unknown section ':{words[0][1:]}' (known: {', '.join(_ASF_SECTIONS)})", n)
            if section in seen_sections and section != "documentation":
                what = "a second :root section (two roots)" if section == "root" else f"a second :{section} section"
                raise st.error(what, n)
            seen_sections.add(section)
            if section == "name":
                st.name = " ".join(words[1:])
            if section == "hierarchy":
                st.hierarchy_seen = True
            if section in ("version", "name", "documentation", "skin"):
                continue
            rest = words[1:]
            if rest:  # e.g. ':units' followed by an entry on the same line is not valid
                raise st.error(f":{section} takes its entries on the following lines", n)
            continue
        if section in ("documentation", "skin", "version", "name"):
            continue
        toks = _tokens(raw)
        if not toks:
            continue
        if not section:
            raise st.error(f"expected a ':' section keyword, got {toks[0]!r}", n)
        if section == "units":
            _parse_units(st, toks, n)
        elif section == "root":
            _parse_root(st, toks, n)
        elif section == "bonedata":
            key = toks[0].lower()
            if bone is None:
                if key != "begin" or len(toks) != 1:
                    raise st.error(f"expected 'begin' of a bone, got {' '.join(toks)!r}", n)
                bone = _Bone(name="", line=n)
                last_key = ""
            elif key == "end" and len(toks) == 1:
                _add_bone(st, bone, n)
                bone = None
            elif key == "begin":
                raise st.error(f"'begin' inside bone {bone.name or '?'!r} (missing 'end'?)", n)
            elif last_key == "limits" and _is_limit(toks[0]):
                continue
            else:
                _parse_bone_entry(st, bone, toks, n)
                last_key = key
        elif section == "hierarchy":
            key = toks[0].lower()
            if not in_block:
                if key != "begin" or len(toks) != 1:
                    raise st.error(f":hierarchy: expected 'begin', got {' '.join(toks)!r}", n)
                in_block = True
            elif key == "end" and len(toks) == 1:
                in_block = False
                section = "hierarchy-done"
            else:
                _parse_hierarchy_line(st, toks, n)
        else:  # after the hierarchy's end
            raise st.error(f"unexpected {' '.join(toks)!r} after the end of :hierarchy", n)
    end = len(lines)
    if bone is not None:
        raise st.error(f"bone {bone.name or '?'!r} (line {bone.line}) has no 'end' (truncated file?)", end)
    if in_block:
        raise st.error(":hierarchy has no 'end' (truncated file?)", end)
    if "root" not in seen_sections:
        raise st.error("no :root section")
    if not st.hierarchy_seen and st.bones:
        raise st.error("no :hierarchy section (truncated file?)", end)
    orphans = [b.name for b in st.bones.values() if b.parent is None]
    if orphans:
        raise st.error(f"bones not attached to the hierarchy: {orphans}", end)
    return st


def _topological(st: _AsfState) -> list[str]:
    """Bone names in bonedata order, moved only where needed so parents come first.

    Kahn's algorithm with a heap of file positions: each step places the earliest
    bone (in the file) whose parent is placed, in O(n log n) for n bones.
    """
    names = list(st.bones)
    children: dict[str, list[int]] = {}
    for k, name in enumerate(names):
        children.setdefault(st.bones[name].parent or "", []).append(k)
    ready = list(children.get(_ROOT, []))
    heapq.heapify(ready)
    order: list[str] = []
    while ready:
        name = names[heapq.heappop(ready)]
        order.append(name)
        for k in children.get(name, []):
            heapq.heappush(ready, k)
    if len(order) < len(names):
        placed = set(order)
        rest = [b for b in names if b not in placed]
        raise st.error(f":hierarchy has a cycle through bones {rest}")
    return order


def _rotation(angles: list[float], seq: str, angle: str) -> np.ndarray:
    a = np.asarray(angles, dtype=np.float64)
    if angle == "deg":
        a = np.deg2rad(a)
    axes, extrinsic = _parse_sequence(seq)
    return _quat_from_euler(a, axes, extrinsic)


def _skeleton_from_state(st: _AsfState, path: str) -> Skeleton:
    order = _topological(st)
    names = [_ROOT, *order]
    index = {n: k for k, n in enumerate(names)}
    root_order = st.root_order if st.root_order is not None else ["tx", "ty", "tz", "rx", "ry", "rz"]
    channels = [tuple(_DOF_CHANNELS[t] for t in root_order)]
    seqs = [euler_sequence_from_asf_order(root_order)]
    parents = [-1]
    offsets = [st.root_position]
    axis = [_rotation(st.root_orientation, st.root_axis, st.angle)]
    for name in order:
        b = st.bones[name]
        assert b.direction is not None and b.length is not None and b.axis is not None and b.parent is not None
        parents.append(index[b.parent])
        offset = [d * b.length for d in b.direction]
        if not all(math.isfinite(x) for x in offset):
            raise st.error(
                f"bone {name!r}: direction times length overflows ({b.direction} * {b.length})", b.direction_line
            )
        offsets.append(offset)
        channels.append(tuple(_DOF_CHANNELS[d] for d in b.dof))
        seqs.append(euler_sequence_from_asf_order(b.dof))
        axis.append(_rotation(b.axis, b.axis_order, st.angle))
    unit = "in" if st.length == 1.0 else f"in/{st.length:g}"
    return Skeleton(
        joint_names=tuple(names),
        parents=np.array(parents, dtype=np.intp),
        offsets=np.array(offsets, dtype=np.float64),
        channels=tuple(channels),
        euler_sequences=tuple(seqs),
        axis_rotations=np.array(axis),
        offset_frame="joint",
        length_unit=unit,
        metres_per_unit=LENGTH_UNITS_TO_METRES["in"] / st.length,
        up_axis="y",
        name=Path(path).stem,
    )


def _read_asf(path: str | os.PathLike[str]) -> tuple[Skeleton, str]:
    spath = str(path)
    st = _parse_asf_text(spath, read_text(spath))
    return _skeleton_from_state(st, spath), st.angle
