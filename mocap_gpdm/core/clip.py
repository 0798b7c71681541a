"""Skeletons and clips: the in-memory form every reader produces and every writer takes.

This module is the layer "core clip types" of DESIGN.md §2: it sits above
:mod:`mocap_gpdm.geometry` and below both :mod:`mocap_gpdm.io` (readers and writers)
and :mod:`mocap_gpdm.kinematics`, and imports nothing of the package but
:mod:`mocap_gpdm.errors`. It is a package of its own (``mocap_gpdm.core``) rather
than a top-level ``clip.py`` so that the layer has the name DESIGN.md gives it and a
module is not named like the ``clip`` variables everywhere; ``mocap_gpdm.io`` re-exports
:class:`Clip` and :class:`Skeleton`.

A :class:`Clip` keeps the channel values exactly as the file holds them (degrees
for rotation channels, the file's length unit for position channels), so that a
writer reproduces the file and the observations see the file's own Euler angles.
Derived quantities (local rotations as quaternions, world positions) are computed
from them by :mod:`mocap_gpdm.kinematics`.

Channel names use the BVH vocabulary for every format: ``Xposition``,
``Yposition``, ``Zposition``, ``Xrotation``, ``Yrotation``, ``Zrotation``. Each
joint's rotation channels form an Euler sequence in scipy's notation
(DESIGN.md §3): BVH channels are intrinsic (``"ZXY"``), ASF/AMC dofs extrinsic
(``"xyz"``).

Forward kinematics (DESIGN.md §3), with ``R_j`` the world rotation of joint j and
``L_j`` its local rotation from the channels:

* ``R_j = R_parent · C_j · L_j · C_j⁻¹`` where ``C_j`` is the ASF ``axis`` rotation
  (identity for BVH and C3D);
* ``offset_frame == "parent"`` (BVH): ``p_j = p_parent + R_parent · o_j``;
* ``offset_frame == "joint"`` (ASF, positions are bone tips):
  ``p_j = p_parent + R_j · o_j``;
* position channels replace the offset component they name;
* a root (parent ``-1``) has ``p_j = o_j`` (after the replacement) and ``R_j = C_j L_j C_j⁻¹``.

Marker clips (C3D) are skeletons of parentless "joints" with three position
channels each and zero offsets, so their "joint positions" are the markers.

:func:`skeleton_to_dict` and :func:`skeleton_from_dict` serialise a skeleton as
JSON-able values and numpy arrays (the form model files store, through
:meth:`~mocap_gpdm.observations.FeatureSpec.to_dict`).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from ..errors import InputError

__all__ = [
    "POSITION_CHANNELS",
    "ROTATION_CHANNELS",
    "LENGTH_UNITS_TO_METRES",
    "Skeleton",
    "Clip",
    "skeleton_to_dict",
    "skeleton_from_dict",
]

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_KNOWN_CHANNELS = frozenset(POSITION_CHANNELS + ROTATION_CHANNELS)

#: Factors from common length units to metres.
LENGTH_UNITS_TO_METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A kinematic tree (or a set of parentless markers) with its channel layout.

    Parameters
    ----------
    joint_names : tuple of str
        Joints in file order, end sites excluded. Unique.
    parents : ndarray of int, shape (J,)
        Index of each joint's parent, ``-1`` for a root; parents precede children.
    offsets : ndarray, shape (J, 3)
        Rest offsets in the file's length unit: BVH ``OFFSET`` (in the parent's
        frame), ASF ``direction * length`` (in the joint's own frame at rest,
        see ``offset_frame``), the ASF root ``position``; zeros for markers.
    channels : tuple of tuple of str
        Each joint's channels in the order its values appear in a frame.
    euler_sequences : tuple of str
        Each joint's rotation channels as an Euler sequence in scipy notation
        (upper case intrinsic, lower case extrinsic), ``""`` when it has none.
    axis_rotations : ndarray, shape (J, 4)
        ASF ``axis`` rotations ``C_j`` as unit quaternions (w, x, y, z);
        identity for other formats.
    offset_frame : {"parent", "joint"}
        Whether offsets are rotated by the parent's rotation (BVH) or by the
        joint's own (ASF: positions are bone tips).
    end_site_parents : ndarray of int, shape (E,)
        Joint index each end site hangs from.
    end_site_offsets : ndarray, shape (E, 3)
        End-site offsets, in the same frame convention as ``offsets``.
    length_unit : str
        The file's length unit as far as it is known (``"cm"``, ``"in"``, ...),
        or ``"unknown"``.
    metres_per_unit : float
        Factor from the file's length unit to metres (the viewer shows metres).
    up_axis : {"x", "y", "z"}
        The file's up axis.
    name : str
        A name for display (e.g. the ASF ``:name`` or the file stem).
    """

    joint_names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    euler_sequences: tuple[str, ...]
    axis_rotations: np.ndarray
    offset_frame: Literal["parent", "joint"] = "parent"
    end_site_parents: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    end_site_offsets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    length_unit: str = "unknown"
    metres_per_unit: float = 1.0
    up_axis: Literal["x", "y", "z"] = "y"
    name: str = ""

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.joint_names)
        n = len(names)
        if len(set(names)) != n:
            dup = sorted(x for x, k in Counter(names).items() if k > 1)
            raise InputError(f"joint_names: duplicate joint names {dup}")
        parents = np.asarray(self.parents, dtype=np.intp).reshape(-1)
        offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3) if n else np.zeros((0, 3))
        axis = np.asarray(self.axis_rotations, dtype=np.float64).reshape(-1, 4) if n else np.zeros((0, 4))
        channels = tuple(tuple(str(c) for c in ch) for ch in self.channels)
        seqs = tuple(str(s) for s in self.euler_sequences)
        for label, size in (("parents", parents.shape[0]), ("offsets", offsets.shape[0]),
                            ("channels", len(channels)), ("euler_sequences", len(seqs)),
                            ("axis_rotations", axis.shape[0])):  # fmt: skip
            if size != n:
                raise InputError(f"{label}: expected one entry per joint ({n}), got {size}")
        wrong = np.flatnonzero((parents != -1) & ((parents < 0) | (parents >= np.arange(n))))
        if wrong.size:
            j = int(wrong[0])
            raise InputError(
                f"parents: joint {names[j]!r} has parent index {parents[j]}; parents must precede children"
            )
        for j, ch in enumerate(channels):
            unknown = [c for c in ch if c not in _KNOWN_CHANNELS]
            if unknown:
                raise InputError(f"channels: joint {names[j]!r} has unknown channels {unknown}")
            if len(set(ch)) != len(ch):
                raise InputError(f"channels: joint {names[j]!r} lists a channel twice: {list(ch)}")
        if self.offset_frame not in ("parent", "joint"):
            raise InputError(f"offset_frame: expected 'parent' or 'joint', got {self.offset_frame!r}")
        if self.up_axis not in ("x", "y", "z"):
            raise InputError(f"up_axis: expected 'x', 'y' or 'z', got {self.up_axis!r}")
        if not (np.isfinite(self.metres_per_unit) and self.metres_per_unit > 0):
            raise InputError(f"metres_per_unit: expected a positive factor, got {self.metres_per_unit!r}")
        esp = np.asarray(self.end_site_parents, dtype=np.intp).reshape(-1)
        eso = np.asarray(self.end_site_offsets, dtype=np.float64).reshape(-1, 3)
        if esp.shape[0] != eso.shape[0]:
            raise InputError("end_site_parents and end_site_offsets must have the same length")
        if esp.size and (esp.min() < 0 or esp.max() >= n):
            raise InputError("end_site_parents: index out of range")
        for attr, value in (("joint_names", names), ("parents", parents), ("offsets", offsets),
                            ("channels", channels), ("euler_sequences", seqs), ("axis_rotations", axis),
                            ("end_site_parents", esp), ("end_site_offsets", eso)):  # fmt: skip
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, attr, value)
        # Computed once: channel_columns() is called per joint, so recomputing would be O(J²).
        sizes = np.array([len(c) for c in channels], dtype=np.intp)
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.intp) if n else sizes
        starts.setflags(write=False)
        object.__setattr__(self, "_channel_starts", starts)
        object.__setattr__(self, "_n_channels", int(sizes.sum()))

    # ------------------------------------------------------------------ layout
    @property
    def n_joints(self) -> int:
        """Number of joints (end sites excluded)."""
        return len(self.joint_names)

    @property
    def n_channels(self) -> int:
        """Number of values per frame."""
        return self._n_channels  # type: ignore[attr-defined]

    @property
    def channel_starts(self) -> np.ndarray:
        """Column of each joint's first channel in a frame, shape (J,) (read-only)."""
        return self._channel_starts  # type: ignore[attr-defined]

    def joint_index(self, name: str) -> int:
        """Index of the joint called ``name``; ``KeyError`` naming the known joints if absent."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(f"no joint {name!r}; joints are {list(self.joint_names)}") from None

    def channel_columns(self, joint: int, kind: Literal["position", "rotation"]) -> list[int]:
        """Columns of ``joint``'s position or rotation channels, in channel order."""
        names = POSITION_CHANNELS if kind == "position" else ROTATION_CHANNELS
        start = int(self._channel_starts[joint])  # type: ignore[attr-defined]
        return [start + i for i, c in enumerate(self.channels[joint]) if c in names]

    @property
    def is_marker_set(self) -> bool:
        """True for marker clips: parentless points with position channels only."""
        return (
            bool(self.n_joints)
            and bool(np.all(self.parents == -1))
            and all(set(c) == set(POSITION_CHANNELS) for c in self.channels)
        )


@dataclass(frozen=True, eq=False)
class Clip:
    """A skeleton plus its motion: one row of channel values per frame.

    Parameters
    ----------
    skeleton : Skeleton
    values : ndarray, shape (F, skeleton.n_channels)
        Channel values per frame, in file units: degrees for rotation channels,
        the skeleton's length unit for position channels. NaN marks missing
        data (invalid C3D markers).
    frame_time : float
        Seconds between frames.
    source : str
        Where the clip came from (path), for messages; may be empty.
    """

    skeleton: Skeleton
    values: np.ndarray
    frame_time: float
    source: str = ""

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] != self.skeleton.n_channels:
            raise InputError(
                f"values: expected shape (frames, {self.skeleton.n_channels}) for this skeleton, got {values.shape}"
            )
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise InputError(f"frame_time: expected a positive number of seconds, got {self.frame_time!r}")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "frame_time", float(self.frame_time))

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.values.shape[0])

    @property
    def frame_rate(self) -> float:
        """Frames per second."""
        return 1.0 / self.frame_time

    def joint_values(self, joint: int | str) -> np.ndarray:
        """The channel values of one joint, shape (F, len(channels[joint]))."""
        j = self.skeleton.joint_index(joint) if isinstance(joint, str) else int(joint)
        start = int(self.skeleton.channel_starts[j])
        return self.values[:, start : start + len(self.skeleton.channels[j])]

    def subsample(self, every: int = 1, start: int = 0, stop: int | None = None) -> Clip:
        """Frames ``start:stop:every`` as a new clip (frame time scaled by ``every``)."""
        if every < 1:
            raise InputError(f"every: expected a positive integer, got {every}")
        return Clip(self.skeleton, self.values[start:stop:every], self.frame_time * every, self.source)

    def with_values(self, values: npt.ArrayLike) -> Clip:
        """The same skeleton and frame time with other channel values."""
        return Clip(self.skeleton, np.asarray(values, dtype=np.float64), self.frame_time, self.source)

    def in_length_unit(self, unit: str) -> Clip:
        """The clip with its lengths in ``unit`` (a key of :data:`LENGTH_UNITS_TO_METRES`, e.g. ``"m"``).

        Offsets, end-site offsets and position channels are scaled by
        ``metres_per_unit / LENGTH_UNITS_TO_METRES[unit]``; rotations stay. The joint
        positions scale by the same factor, so they are the same in metres.

        Raises
        ------
        InputError
            For an unknown target unit, or a clip whose own length unit is unknown.
        """
        if unit not in LENGTH_UNITS_TO_METRES:
            raise InputError(f"unit: expected one of {sorted(LENGTH_UNITS_TO_METRES)}, got {unit!r}")
        sk = self.skeleton
        if sk.length_unit == "unknown":
            raise InputError(f"{self.source or 'clip'}: its length unit is unknown, so it cannot be given in {unit}")
        factor = sk.metres_per_unit / LENGTH_UNITS_TO_METRES[unit]
        values = self.values.copy()
        cols = [c for j in range(sk.n_joints) for c in sk.channel_columns(j, "position")]
        values[:, cols] *= factor
        scaled = replace(sk, offsets=sk.offsets * factor, end_site_offsets=sk.end_site_offsets * factor,
                         length_unit=unit, metres_per_unit=LENGTH_UNITS_TO_METRES[unit])  # fmt: skip
        return Clip(scaled, values, self.frame_time, self.source)


def skeleton_to_dict(skeleton: Skeleton) -> dict[str, Any]:
    """A skeleton as a dict of JSON-able values and numpy arrays.

    Returns
    -------
    d : dict
        ``joint_names``, ``channels``, ``euler_sequences`` (lists), ``offset_frame``,
        ``length_unit``, ``up_axis``, ``name`` (str), ``metres_per_unit`` (float), and
        the arrays ``parents`` (J,), ``offsets`` (J, 3), ``axis_rotations`` (J, 4),
        ``end_site_parents`` (E,), ``end_site_offsets`` (E, 3).
    """
    return {
        "joint_names": list(skeleton.joint_names),
        "channels": [list(c) for c in skeleton.channels],
        "euler_sequences": list(skeleton.euler_sequences),
        "offset_frame": skeleton.offset_frame,
        "length_unit": skeleton.length_unit,
        "metres_per_unit": float(skeleton.metres_per_unit),
        "up_axis": skeleton.up_axis,
        "name": skeleton.name,
        "parents": np.asarray(skeleton.parents, dtype=np.int64),
        "offsets": np.array(skeleton.offsets, dtype=np.float64),
        "axis_rotations": np.array(skeleton.axis_rotations, dtype=np.float64),
        "end_site_parents": np.asarray(skeleton.end_site_parents, dtype=np.int64),
        "end_site_offsets": np.array(skeleton.end_site_offsets, dtype=np.float64),
    }


def skeleton_from_dict(d: dict[str, Any]) -> Skeleton:
    """Inverse of :func:`skeleton_to_dict` (arrays may be nested lists)."""
    n = len(d["joint_names"])
    return Skeleton(
        joint_names=tuple(d["joint_names"]),
        parents=np.asarray(d["parents"], dtype=np.intp).reshape(n),
        offsets=np.asarray(d["offsets"], dtype=np.float64).reshape(n, 3),
        channels=tuple(tuple(c) for c in d["channels"]),
        euler_sequences=tuple(d["euler_sequences"]),
        axis_rotations=np.asarray(d["axis_rotations"], dtype=np.float64).reshape(n, 4),
        offset_frame=d["offset_frame"],
        end_site_parents=np.asarray(d["end_site_parents"], dtype=np.intp).reshape(-1),
        end_site_offsets=np.asarray(d["end_site_offsets"], dtype=np.float64).reshape(-1, 3),
        length_unit=str(d["length_unit"]),
        metres_per_unit=float(d["metres_per_unit"]),
        up_axis=d["up_axis"],
        name=str(d["name"]),
    )
