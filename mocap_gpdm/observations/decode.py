"""Observations to clips: :func:`clip_from_observations`, :func:`clips_from_observations`, :func:`root_trajectory`.

Undoes the scaling, centring and dropping of constant columns, then rebuilds the
channel values: positions and Euler angles (degrees) directly, rotations from
quaternion features when the spec has no Euler features, and in heading mode the
root by integrating its heading and velocity from an initial state (the stored one
or one the caller gives). Decoded Euler angles are wrapped to (-180°, 180°], as in
files: the observations carry them unwrapped (continuous), so a long prediction would
otherwise drift to many turns.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..core.clip import POSITION_CHANNELS, Clip
from ..errors import InputError
from ..geometry import quaternion_from_euler, quaternion_product
from ..geometry.quaternion import _qexp
from ._checks import _check_matrix, _check_scalar, _check_sequence_index, _check_vector
from .root import (
    _axis_quaternion,
    _conjugate_by_axis,
    _continuous_euler,
    _heading_sequence,
    _root_positions,
    _rotate_horizontal,
)
from .spec import FeatureSpec, Observations, _rotation_channel_columns

__all__ = ["clip_from_observations", "clips_from_observations", "root_trajectory"]

Array = npt.NDArray[np.float64]


def clip_from_observations(
    obs_or_Y: Observations | npt.ArrayLike,
    spec: FeatureSpec | None = None,
    *,
    sequence: int | None = None,
    initial_position: npt.ArrayLike | None = None,
    initial_heading: float | None = None,
) -> Clip:
    """Decode observation rows into a clip.

    Parameters
    ----------
    obs_or_Y : Observations or array_like, shape (N, D)
        Observations (one sequence of them is decoded) or a matrix of rows in
        ``spec``'s layout, e.g. model predictions, decoded as one sequence.
    spec : FeatureSpec, optional
        Needed for a plain matrix; defaults to ``obs.spec``.
    sequence : int, optional
        Which sequence of the observations to decode (required when there are
        several); for a matrix, whose stored initial state and first-frame
        reference to use (default 0).
    initial_position : array_like, shape (3,), optional
        Heading mode: root position (length units) of the frame before the
        first row, instead of the stored one.
    initial_heading : float, optional
        Heading mode: heading (radians) of the frame before the first row.

    Returns
    -------
    clip : Clip
        ``spec.skeleton``, channel values in file units (degrees in (-180, 180],
        length unit), ``frame_time = spec.frame_time``.

    Raises
    ------
    ValueError
        For a matrix of the wrong width or with non-finite values, a missing spec,
        or an ambiguous or out-of-range ``sequence``.
    """
    rows, spec, seq = _rows_and_spec(obs_or_Y, spec, sequence)
    values, _, _ = _decode(rows, spec, seq, initial_position, initial_heading)
    rot = _rotation_channel_columns(spec.skeleton)
    values[:, rot] = _wrapped_degrees(values[:, rot])
    return Clip(spec.skeleton, values, spec.frame_time, spec.sources[seq])


def _wrapped_degrees(angles: Array) -> Array:
    """Angles (degrees) mapped to (-180, 180]: the same rotation about a channel's axis."""
    return 180.0 - np.mod(180.0 - angles, 360.0)


def clips_from_observations(obs: Observations) -> list[Clip]:
    """Decode every sequence of ``obs``, shape (N_i, C) values each."""
    if not isinstance(obs, Observations):
        raise InputError(f"obs: expected Observations, got {type(obs).__name__}")
    return [clip_from_observations(obs, sequence=i) for i in range(obs.n_sequences)]


def root_trajectory(
    obs_or_Y: Observations | npt.ArrayLike,
    spec: FeatureSpec | None = None,
    *,
    sequence: int | None = None,
    initial_position: npt.ArrayLike | None = None,
    initial_heading: float | None = None,
) -> tuple[Array, Array]:
    """Decoded root positions and headings, per row.

    Arguments as in :func:`clip_from_observations`. The last row's values are the
    ``initial_position`` / ``initial_heading`` with which to decode rows that
    continue the sequence (forecasts).

    Returns
    -------
    positions : ndarray, shape (N, 3)
        World position of the root joint (length units); in absolute mode that of
        ``spec.skeleton``'s joint 0 when it is a root, else zeros.
    headings : ndarray, shape (N,)
        Heading (radians, continuous) in heading mode; zeros in absolute mode.
    """
    rows, spec, seq = _rows_and_spec(obs_or_Y, spec, sequence)
    values, positions, headings = _decode(rows, spec, seq, initial_position, initial_heading)
    if spec.root == "absolute":
        sk = spec.skeleton
        positions = _root_positions(values, sk, 0) if sk.n_joints and sk.parents[0] == -1 else np.zeros((len(rows), 3))
    return positions, headings


def _rows_and_spec(obs_or_Y, spec, sequence):
    if isinstance(obs_or_Y, Observations):
        spec = obs_or_Y.spec if spec is None else spec
        if not isinstance(spec, FeatureSpec):
            raise InputError(f"spec: expected a FeatureSpec, got {type(spec).__name__}")
        if sequence is None:
            if obs_or_Y.n_sequences > 1:
                raise InputError(
                    f"sequence: the observations hold {obs_or_Y.n_sequences} sequences; pass sequence=i "
                    "or use clips_from_observations"
                )
            sequence = 0
        rows = obs_or_Y.sequence(sequence)
    else:
        if spec is None:
            raise InputError("spec: a FeatureSpec is needed to decode a plain matrix")
        if not isinstance(spec, FeatureSpec):
            raise InputError(f"spec: expected a FeatureSpec, got {type(spec).__name__}")
        rows = _check_matrix(obs_or_Y, spec.n_features, "Y", allow_nan=True)  # NaN: missing, decoded as missing
        sequence = 0 if sequence is None else sequence
    seq = _check_sequence_index(sequence, spec.n_sequences)
    if rows.shape[0] < 1:
        raise InputError("Y: expected at least one row")
    return rows, spec, seq


def _decode(rows: Array, spec: FeatureSpec, seq: int, initial_position, initial_heading):
    """Channel values (N, C) in file units, root positions (N, 3) and headings (N,)."""
    sk = spec.skeleton
    full = spec.features_from_observations(rows)
    n = full.shape[0]
    values = np.zeros((n, sk.n_channels))
    rot_cols = _rotation_channel_columns(sk)
    ref = dict(zip(rot_cols, spec.reference_angles[seq], strict=True))
    blocks: dict[tuple[int, str], Array] = {}
    start = 0
    for block in spec._blocks:  # type: ignore[attr-defined]
        blocks[(block.joint, block.kind)] = full[:, start : start + len(block.labels)]
        start += len(block.labels)
    positions = np.zeros((n, 3))
    headings = np.zeros(n)
    for block in spec._blocks:  # type: ignore[attr-defined]
        data = blocks[(block.joint, block.kind)]
        if block.kind == "position":
            values[:, block.src] = data
        elif block.kind == "rotation":
            values[:, block.src] = np.degrees(data)
        elif block.kind == "quaternion" and not spec.euler_features:
            q = _normalised(data, f"quaternion features of joint {sk.joint_names[block.joint]!r}")
            angles = _continuous_euler(q, sk.euler_sequences[block.joint], np.array([ref[c] for c in block.src]))
            values[:, block.src] = np.degrees(angles)
        elif block.kind == "rotation_vector" and not (spec.euler_features or spec.quaternion_features):
            angles = _continuous_euler(_qexp(0.5 * data), sk.euler_sequences[block.joint],
                                       np.array([ref[c] for c in block.src]))  # fmt: skip
            values[:, block.src] = np.degrees(angles)
    if spec.root != "heading_velocity":
        if initial_position is not None or initial_heading is not None:
            raise InputError("initial_position / initial_heading apply to root='heading_velocity' observations only")
        return values, positions, headings
    p0 = spec.initial_positions[seq]
    if initial_position is not None:
        p0 = _check_vector(initial_position, 3, "initial_position")
    h0 = spec.initial_headings[seq] if initial_heading is None else _check_scalar(initial_heading, "initial_heading")
    positions, headings = _decode_root(values, blocks, spec, p0, h0, ref)
    return values, positions, headings


def _decode_root(values: Array, blocks, spec: FeatureSpec, p0: Array, h0: float, ref: dict[int, float]):
    sk = spec.skeleton
    j = spec.root_joint
    n = values.shape[0]
    u = "xyz".index(sk.up_axis)
    h = [(u + 1) % 3, (u + 2) % 3]
    rot = sk.channel_columns(j, "rotation")
    if rot:
        psi = h0 + np.cumsum(blocks[(j, "heading_velocity")][:, 0])
        if spec.euler_features:
            q_tilt = quaternion_from_euler(blocks[(j, "root_tilt")], _heading_sequence(sk.up_axis)[1:])
        elif spec.quaternion_features:
            q_tilt = _normalised(blocks[(j, "root_tilt_quaternion")], "root tilt quaternion features")
        else:
            q_tilt = _qexp(0.5 * blocks[(j, "root_tilt_rotation_vector")])
        q_world = quaternion_product(_axis_quaternion(psi, u), q_tilt)
        q_local = _conjugate_by_axis(q_world, sk.axis_rotations[j], inverse=True)
        angles = _continuous_euler(q_local, sk.euler_sequences[j], np.array([ref[c] for c in rot]))
        values[:, rot] = np.degrees(angles)
    else:
        psi = np.zeros(n)
    p = np.empty((n, 3))
    p[:, h] = p0[h] + np.cumsum(_rotate_horizontal(blocks[(j, "root_velocity")], psi), axis=0)
    p[:, u] = blocks[(j, "root_height")][:, 0]
    start = int(sk.channel_starts[j])
    for c in sk.channel_columns(j, "position"):
        values[:, c] = p[:, POSITION_CHANNELS.index(sk.channels[j][c - start])]
    return p, psi


def _normalised(q: Array, what: str) -> Array:
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise InputError(f"Y: the {what} have (near) zero norm in some rows; cannot decode a rotation")
    return q / norm
