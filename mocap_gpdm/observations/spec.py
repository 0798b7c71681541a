"""The records of the observations package: what the columns of ``Y`` are.

:class:`FeatureColumn` describes one column, :class:`FeatureSpec` holds everything
needed to map rows of ``Y`` back to a clip (skeleton, options, kept and constant
columns, centring and scaling, per-sequence initial states) with its flat-dict form
(:meth:`FeatureSpec.to_dict` / :meth:`FeatureSpec.from_dict`), and
:class:`Observations` pairs a matrix with its spec and sequence boundaries. The
column layout (which feature blocks a skeleton gets under given options, in column
order) is computed here too, since a spec is checked against it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from ..core.clip import Skeleton, skeleton_from_dict, skeleton_to_dict
from ..errors import InputError
from ._checks import _check_matrix, _check_sequence_index
from .root import _AXES, _heading_sequence

__all__ = ["FeatureColumn", "FeatureSpec", "Observations", "RootMode", "ANGLE_KINDS", "RATE_KINDS"]

Array = npt.NDArray[np.float64]
RootMode = Literal["absolute", "heading_velocity"]

#: Feature kinds that are Euler angles (radians): differences of them wrap at 2π.
ANGLE_KINDS = ("rotation", "root_tilt")
#: Feature kinds that are rates of a heading-frame root (per frame): they move no joint
#: relative to the root, and a forecast that holds them keeps moving.
RATE_KINDS = ("root_velocity", "heading_velocity")

_ROOT_MODES = ("absolute", "heading_velocity")
_QUAT_LABELS = ("qw", "qx", "qy", "qz")
_RV_LABELS = ("rx", "ry", "rz")
_SPEC_TYPE = "mocap_gpdm.FeatureSpec"
_SPEC_VERSION = 1


# ============================================================== public records
class FeatureColumn(NamedTuple):
    """Description of one column of ``Y``.

    Attributes
    ----------
    name : str
        ``"<joint>/<channel>"``, e.g. ``"Hips/Zrotation"`` or ``"Hips/heading_velocity"``.
    joint : str
        Joint (or marker) name.
    channel : str
        Channel label: a clip channel name (``"Xrotation"``, ``"Yposition"``), a
        quaternion component (``"qw"``...), or a root feature (``"Xvelocity"``,
        ``"heading_velocity"``, ``"Ztilt"``, ``"tilt_qw"``...).
    kind : str
        ``"rotation"`` (radians), ``"position"`` (length unit), ``"quaternion"``,
        ``"root_velocity"`` (length unit per frame), ``"root_height"`` (length
        unit), ``"heading_velocity"`` (radians per frame), ``"root_tilt"``
        (radians), ``"root_tilt_quaternion"``, ``"rotation_vector"`` or
        ``"root_tilt_rotation_vector"`` (radians).
    mean : float
        Subtracted from the feature (0 without centring).
    scale : float
        The feature was divided by it after centring (1 without scaling).
    """

    name: str
    joint: str
    channel: str
    kind: str
    mean: float
    scale: float


@dataclass(frozen=True)
class _Block:
    """A run of feature columns computed together (one joint, one kind)."""

    kind: str
    joint: int
    src: tuple[int, ...]  # clip channel columns (position / rotation / quaternion blocks)
    labels: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class FeatureSpec:
    """Everything needed to map observation rows back to a clip.

    Build it with :func:`observations_from_clip` or :func:`stack_observations`;
    store it with :meth:`to_dict` and load it with :meth:`from_dict`.

    Parameters
    ----------
    skeleton : Skeleton
        The skeleton every sequence shares.
    frame_time : float
        Seconds between frames.
    root : {"absolute", "heading_velocity"}
        How the root joint is encoded (module notes).
    root_joint : int
        Index of the root joint the heading features describe; ``-1`` in
        ``"absolute"`` mode.
    euler_features, quaternion_features : bool
        Which rotation features the layout holds (at least one of them or
        ``rotation_vector_features`` when the skeleton has rotation channels).
    all_names : tuple of str
        Names of all feature columns before dropping constant ones, length D_all.
    kept : ndarray of bool, shape (D_all,)
        Which of them are columns of ``Y``.
    constants : ndarray, shape (D_all,)
        Values of the dropped columns (0 for kept ones).
    mean, scale : ndarray, shape (D,)
        ``Y = (features[:, kept] - mean) / scale``.
    initial_positions : ndarray, shape (S, 3)
        Root position of the virtual frame before each sequence (heading mode;
        the first frame's root position in absolute mode), length units.
    initial_headings : ndarray, shape (S,)
        Heading of the virtual frame before each sequence, radians (0 in absolute mode).
    reference_angles : ndarray, shape (S, R)
        First-frame values (radians) of the skeleton's R rotation channels, in
        channel order, per sequence: the branch and 2π reference for rotations
        decoded from quaternions.
    sources : tuple of str
        Where each sequence came from (``Clip.source``).
    rotation_vector_features : bool
        The layout holds each joint's rotation as a rotation vector (radians; the log
        of its sign-continuous quaternion, so continuous through 180°).
    """

    skeleton: Skeleton
    frame_time: float
    root: RootMode
    root_joint: int
    euler_features: bool
    quaternion_features: bool
    all_names: tuple[str, ...]
    kept: np.ndarray
    constants: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    initial_positions: np.ndarray
    initial_headings: np.ndarray
    reference_angles: np.ndarray
    sources: tuple[str, ...]
    rotation_vector_features: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.skeleton, Skeleton):
            raise InputError(f"skeleton: expected a Skeleton, got {type(self.skeleton).__name__}")
        if self.root not in _ROOT_MODES:
            raise InputError(f"root: expected one of {_ROOT_MODES}, got {self.root!r}")
        if not (math.isfinite(self.frame_time) and self.frame_time > 0):
            raise InputError(f"frame_time: expected a positive number of seconds, got {self.frame_time!r}")
        layout = _layout(
            self.skeleton, self.root, int(self.root_joint), bool(self.euler_features), bool(self.quaternion_features),
            bool(self.rotation_vector_features),
        )  # fmt: skip
        names = _layout_names(self.skeleton, layout)
        all_names = tuple(str(n) for n in self.all_names)
        if names != all_names:
            raise InputError(
                "all_names: the feature names do not match the skeleton and options "
                f"({len(all_names)} names given, {len(names)} expected); "
                "the spec belongs to another skeleton or version"
            )
        d_all = len(names)
        kept = np.asarray(self.kept, dtype=bool).reshape(-1)
        constants = np.asarray(self.constants, dtype=np.float64).reshape(-1)
        if kept.shape != (d_all,) or constants.shape != (d_all,):
            raise InputError(f"kept, constants: expected shape ({d_all},), got {kept.shape} and {constants.shape}")
        d = int(kept.sum())
        mean = np.asarray(self.mean, dtype=np.float64).reshape(-1)
        scale = np.asarray(self.scale, dtype=np.float64).reshape(-1)
        if mean.shape != (d,) or scale.shape != (d,):
            raise InputError(f"mean, scale: expected shape ({d},), got {mean.shape} and {scale.shape}")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(scale)) and np.all(scale > 0)):
            raise InputError("mean, scale: expected finite means and positive finite scales")
        sources = tuple(str(s) for s in self.sources)
        n_seq = len(sources)
        if n_seq < 1:
            raise InputError("sources: expected at least one sequence")
        n_rot = len(_rotation_channel_columns(self.skeleton))
        p0 = np.asarray(self.initial_positions, dtype=np.float64).reshape(n_seq, 3)
        h0 = np.asarray(self.initial_headings, dtype=np.float64).reshape(n_seq)
        ref = np.asarray(self.reference_angles, dtype=np.float64).reshape(n_seq, n_rot)
        if np.isinf(constants).any() or np.isnan(constants[kept]).any():
            raise InputError("constants: expected finite values (NaN only for dropped, never observed channels)")
        for label, value in (("initial_positions", p0), ("initial_headings", h0), ("reference_angles", ref)):
            if not np.all(np.isfinite(value)):
                raise InputError(f"{label}: expected finite values")
        for attr, value in (("all_names", all_names), ("kept", kept), ("constants", constants), ("mean", mean),
                            ("scale", scale), ("initial_positions", p0), ("initial_headings", h0),
                            ("reference_angles", ref), ("sources", sources)):  # fmt: skip
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, attr, value)
        object.__setattr__(self, "frame_time", float(self.frame_time))
        object.__setattr__(self, "root_joint", int(self.root_joint))
        object.__setattr__(self, "euler_features", bool(self.euler_features))
        object.__setattr__(self, "quaternion_features", bool(self.quaternion_features))
        object.__setattr__(self, "rotation_vector_features", bool(self.rotation_vector_features))
        object.__setattr__(self, "_blocks", layout)

    # ------------------------------------------------------------ description
    @property
    def n_features(self) -> int:
        """D, the number of columns of ``Y``."""
        return int(self.kept.sum())

    @property
    def n_sequences(self) -> int:
        """Number of sequences the spec has initial states for."""
        return len(self.sources)

    def _all_columns(self) -> list[tuple[str, str, str, str]]:
        out = []
        for block in self._blocks:  # type: ignore[attr-defined]
            joint = self.skeleton.joint_names[block.joint]
            out += [(f"{joint}/{label}", joint, label, block.kind) for label in block.labels]
        return out

    @property
    def columns(self) -> tuple[FeatureColumn, ...]:
        """One :class:`FeatureColumn` per column of ``Y``."""
        kept = [c for c, k in zip(self._all_columns(), self.kept, strict=True) if k]
        return tuple(FeatureColumn(*c, float(m), float(s)) for c, m, s in zip(kept, self.mean, self.scale, strict=True))

    @property
    def names(self) -> tuple[str, ...]:
        """Column names of ``Y``."""
        return tuple(n for n, k in zip(self.all_names, self.kept, strict=True) if k)

    @property
    def kinds(self) -> tuple[str, ...]:
        """Column kinds of ``Y``."""
        return tuple(c[3] for c, k in zip(self._all_columns(), self.kept, strict=True) if k)

    @property
    def constant_columns(self) -> dict[str, float]:
        """The dropped columns and their constant values, by name."""
        return {n: float(v) for n, v, k in zip(self.all_names, self.constants, self.kept, strict=True) if not k}

    # ------------------------------------------------------------ transforms
    def features_from_observations(self, Y: npt.ArrayLike) -> Array:
        """Undo centring and scaling and re-insert the dropped columns.

        Parameters
        ----------
        Y : array_like, shape (N, D)
            NaN where an entry is missing (it stays NaN).

        Returns
        -------
        features : ndarray, shape (N, D_all)
        """
        Y = _check_matrix(Y, self.n_features, "Y", allow_nan=True)
        full = np.empty((Y.shape[0], self.kept.size))
        full[:, self.kept] = Y * self.scale + self.mean
        full[:, ~self.kept] = self.constants[~self.kept]
        return full

    def observations_from_features(self, features: npt.ArrayLike) -> Array:
        """Select, centre and scale the kept columns.

        Parameters
        ----------
        features : array_like, shape (N, D_all)

        Returns
        -------
        Y : ndarray, shape (N, D)
        """
        full = _check_matrix(features, self.kept.size, "features")
        return (full[:, self.kept] - self.mean) / self.scale

    # --------------------------------------------------------- serialisation
    def to_dict(self) -> dict[str, Any]:
        """A flat dict of JSON-able values and numeric numpy arrays (top level only).

        Returns
        -------
        d : dict
            Keys holding ``numpy.ndarray`` values go to the ``.npz``; all other
            values are plain JSON (``json.dumps`` works on them).
        """
        sk = skeleton_to_dict(self.skeleton)
        d: dict[str, Any] = {
            "type": _SPEC_TYPE,
            "version": _SPEC_VERSION,
            "frame_time": self.frame_time,
            "root": self.root,
            "root_joint": self.root_joint,
            "euler_features": self.euler_features,
            "quaternion_features": self.quaternion_features,
            "rotation_vector_features": self.rotation_vector_features,
            "all_names": list(self.all_names),
            "sources": list(self.sources),
            "kept": self.kept.copy(),
            "constants": self.constants.copy(),
            "mean": self.mean.copy(),
            "scale": self.scale.copy(),
            "initial_positions": self.initial_positions.copy(),
            "initial_headings": self.initial_headings.copy(),
            "reference_angles": self.reference_angles.copy(),
        }
        d["skeleton"] = {k: v for k, v in sk.items() if not isinstance(v, np.ndarray)}
        d.update({f"skeleton_{k}": v for k, v in sk.items() if isinstance(v, np.ndarray)})
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FeatureSpec:
        """Rebuild a spec from :meth:`to_dict`'s dict (arrays as arrays or lists).

        Raises
        ------
        ValueError
            For a dict of another type or version, or with missing or inconsistent entries.
        """
        if not isinstance(d, dict):
            raise InputError(f"d: expected a dict from FeatureSpec.to_dict, got {type(d).__name__}")
        if d.get("type") != _SPEC_TYPE:
            raise InputError(f"d: not a FeatureSpec dict (type {d.get('type')!r}, expected {_SPEC_TYPE!r})")
        if d.get("version") != _SPEC_VERSION:
            raise InputError(f"d: FeatureSpec version {d.get('version')!r} is not supported (expected {_SPEC_VERSION})")
        try:
            sk = dict(d["skeleton"])
            sk.update({k[len("skeleton_") :]: v for k, v in d.items() if k.startswith("skeleton_")})
            return cls(
                skeleton=skeleton_from_dict(sk),
                frame_time=float(d["frame_time"]),
                root=str(d["root"]),  # type: ignore[arg-type]
                root_joint=int(d["root_joint"]),
                euler_features=bool(d["euler_features"]),
                quaternion_features=bool(d["quaternion_features"]),
                rotation_vector_features=bool(d.get("rotation_vector_features", False)),
                all_names=tuple(d["all_names"]),
                kept=np.asarray(d["kept"], dtype=bool),
                constants=np.asarray(d["constants"], dtype=np.float64),
                mean=np.asarray(d["mean"], dtype=np.float64),
                scale=np.asarray(d["scale"], dtype=np.float64),
                initial_positions=np.asarray(d["initial_positions"], dtype=np.float64),
                initial_headings=np.asarray(d["initial_headings"], dtype=np.float64),
                reference_angles=np.asarray(d["reference_angles"], dtype=np.float64),
                sources=tuple(d["sources"]),
            )
        except KeyError as exc:
            raise InputError(f"d: missing FeatureSpec entry {exc.args[0]!r}") from None


@dataclass(frozen=True, eq=False)
class Observations:
    """An observation matrix with the spec that inverts it and its sequence boundaries.

    Parameters
    ----------
    Y : ndarray, shape (N, D)
        One row per frame, sequences one after the other; NaN where an entry is
        missing (``keep_missing`` of the encoder), never ±inf.
    spec : FeatureSpec
    sequence_starts : ndarray of int, shape (S,)
        Row where each sequence starts; ``sequence_starts[0] == 0``, increasing.
    filled : ndarray of bool, shape (N, C)
        Which channel samples (``C = spec.skeleton.n_channels``, the clip's
        layout) were missing and filled by interpolation.
    """

    Y: np.ndarray
    spec: FeatureSpec
    sequence_starts: np.ndarray
    filled: np.ndarray

    def __post_init__(self) -> None:
        Y = _check_matrix(self.Y, self.spec.n_features, "Y", allow_nan=True)
        starts = np.asarray(self.sequence_starts, dtype=np.intp).reshape(-1)
        n = Y.shape[0]
        if starts.size != self.spec.n_sequences:
            raise InputError(f"sequence_starts: expected {self.spec.n_sequences} starts (one per sequence of the spec)")
        if starts[0] != 0 or np.any(np.diff(starts) <= 0) or starts[-1] >= n:
            raise InputError(f"sequence_starts: expected 0 = s_0 < s_1 < ... < {n}, got {starts.tolist()}")
        filled = np.asarray(self.filled, dtype=bool)
        if filled.shape != (n, self.spec.skeleton.n_channels):
            raise InputError(f"filled: expected shape {(n, self.spec.skeleton.n_channels)}, got {filled.shape}")
        for attr, value in (("Y", Y), ("sequence_starts", starts), ("filled", filled)):
            value.setflags(write=False)
            object.__setattr__(self, attr, value)

    @property
    def n_frames(self) -> int:
        """N, the number of rows."""
        return int(self.Y.shape[0])

    @property
    def observed(self) -> np.ndarray:
        """Which entries of ``Y`` were observed, shape (N, D): the mask a GPDM trains with (False: missing)."""
        return ~np.isnan(self.Y)

    @property
    def n_features(self) -> int:
        """D, the number of columns."""
        return int(self.Y.shape[1])

    @property
    def n_sequences(self) -> int:
        """S, the number of sequences."""
        return int(self.sequence_starts.size)

    @property
    def sequence_lengths(self) -> np.ndarray:
        """Rows per sequence, shape (S,)."""
        return np.diff(np.append(self.sequence_starts, self.n_frames))

    def sequence_slice(self, i: int) -> slice:
        """The rows of sequence ``i``."""
        i = _check_sequence_index(i, self.n_sequences)
        stop = self.sequence_starts[i + 1] if i + 1 < self.n_sequences else self.n_frames
        return slice(int(self.sequence_starts[i]), int(stop))

    def sequence(self, i: int) -> np.ndarray:
        """The rows of sequence ``i``, shape (N_i, D)."""
        return self.Y[self.sequence_slice(i)]


# ================================================================== layout
def _rotation_channel_columns(skeleton: Skeleton) -> list[int]:
    return [c for j in range(skeleton.n_joints) for c in skeleton.channel_columns(j, "rotation")]


def _layout(skeleton: Skeleton, root: str, root_joint: int, euler: bool, quat: bool, rotvec: bool = False
            ) -> tuple[_Block, ...]:  # fmt: skip
    """The feature blocks of a skeleton under the given options, in column order."""
    if root == "heading_velocity" and not (0 <= root_joint < skeleton.n_joints):
        raise InputError(f"root_joint: expected a joint index for heading mode, got {root_joint}")
    blocks: list[_Block] = []
    for j in range(skeleton.n_joints):
        chans = skeleton.channels[j]
        pos = tuple(skeleton.channel_columns(j, "position"))
        rot = tuple(skeleton.channel_columns(j, "rotation"))
        seq = skeleton.euler_sequences[j]
        if len(seq) != len(rot):
            raise InputError(
                f"skeleton: joint {skeleton.joint_names[j]!r} has {len(rot)} rotation channels but "
                f"Euler sequence {seq!r}"
            )
        if root == "heading_velocity" and j == root_joint:
            u = "xyz".index(skeleton.up_axis)
            h1, h2 = _AXES[(u + 1) % 3], _AXES[(u + 2) % 3]
            blocks.append(_Block("root_velocity", j, pos, (f"{h1}velocity", f"{h2}velocity")))
            blocks.append(_Block("root_height", j, pos, (f"{_AXES[u]}position",)))
            if rot:
                hseq = _heading_sequence(skeleton.up_axis)
                blocks.append(_Block("heading_velocity", j, rot, ("heading_velocity",)))
                if euler:
                    blocks.append(_Block("root_tilt", j, rot, (f"{hseq[1]}tilt", f"{hseq[2]}tilt")))
                if quat:
                    blocks.append(_Block("root_tilt_quaternion", j, rot, tuple(f"tilt_{q}" for q in _QUAT_LABELS)))
                if rotvec:
                    blocks.append(_Block("root_tilt_rotation_vector", j, rot, tuple(f"tilt_{r}" for r in _RV_LABELS)))
            continue
        if pos:
            blocks.append(_Block("position", j, pos, tuple(chans[c - skeleton.channel_starts[j]] for c in pos)))
        if rot:
            if euler:
                blocks.append(_Block("rotation", j, rot, tuple(chans[c - skeleton.channel_starts[j]] for c in rot)))
            if quat:
                blocks.append(_Block("quaternion", j, rot, _QUAT_LABELS))
            if rotvec:
                blocks.append(_Block("rotation_vector", j, rot, _RV_LABELS))
    return tuple(blocks)


def _layout_names(skeleton: Skeleton, layout: Sequence[_Block]) -> tuple[str, ...]:
    return tuple(f"{skeleton.joint_names[b.joint]}/{label}" for b in layout for label in b.labels)
