"""Skeletons over the ``frame`` timeline: joints, bones and bone capsules, column-wise.

A clip is logged under one entity (e.g. ``world/observed``) as

* ``<entity>/joints``: :class:`rerun.Points3D`, one point per joint and frame;
* ``<entity>/bones``: :class:`rerun.LineStrips3D`, a segment from every joint's parent;
* ``<entity>/capsules``: :class:`rerun.Capsules3D`, a capsule along every bone;
* ``<entity>/centre``: :class:`rerun.Points3D`, one point per frame at the centroid of the
  joints, of radius 0 (not drawn): the point the 3-D views follow;

all in metres (the file's unit times ``skeleton.metres_per_unit``) and sent with
``send_columns``, one row per frame. Colours and radii are static. Marker clips (no
bones) get joints only.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..io.skeleton import Clip
from ..kinematics import joint_positions

__all__ = ["bone_pairs", "bone_capsules", "log_clip", "log_centre", "metres", "body_centres"]

Array = npt.NDArray[np.float64]


def bone_pairs(parents: npt.ArrayLike) -> np.ndarray:
    """``(parent, child)`` joint indices of every bone, shape (bones, 2)."""
    parents = np.asarray(parents)
    children = np.flatnonzero(parents >= 0)
    return np.stack([parents[children], children], axis=1).astype(np.intp)


def metres(clip: Clip) -> Array:
    """Joint world positions of ``clip`` in metres, shape (frames, joints, 3)."""
    return joint_positions(clip) * clip.skeleton.metres_per_unit


def body_centres(xyz: npt.ArrayLike) -> Array:
    """The point a camera follows: the centroid of the finite joints of every frame.

    Not the root joint: some files put it on the floor or outside the body (a BVH whose root
    is a ground reference), and a marker set has none.

    Parameters
    ----------
    xyz : array_like, shape (frames, joints, 3)
        Joint positions.

    Returns
    -------
    ndarray, shape (frames, 3)
        Same unit as ``xyz``; NaN in a frame without any finite joint.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    finite = np.all(np.isfinite(xyz), axis=2)
    count = finite.sum(axis=1)[:, None]
    total = np.where(finite[..., None], xyz, 0.0).sum(axis=1)
    return np.divide(total, count, out=np.full(total.shape, np.nan), where=count > 0)


def bone_capsules(xyz: npt.ArrayLike, pairs: npt.ArrayLike) -> tuple[Array, Array, Array]:
    """Capsules along bones: start points, lengths and the rotations that turn +z onto each bone.

    Parameters
    ----------
    xyz : array_like, shape (..., joints, 3)
        Joint positions.
    pairs : array_like, shape (bones, 2)
        ``(parent, child)`` indices (:func:`bone_pairs`).

    Returns
    -------
    starts : ndarray, shape (..., bones, 3)
    lengths : ndarray, shape (..., bones)
    quaternions : ndarray, shape (..., bones, 4)
        Unit quaternions **wxyz** with ``R(q) e_z = bone / |bone|`` (identity for bones of
        zero length).
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    pairs = np.asarray(pairs, dtype=np.intp)
    starts = xyz[..., pairs[:, 0], :]
    vec = xyz[..., pairs[:, 1], :] - starts
    lengths = np.linalg.norm(vec, axis=-1)
    d = vec / np.where(lengths > 0, lengths, 1.0)[..., None]
    # half-way quaternion between e_z and d, (1 + d_z, e_z × d) normalised; below the
    # equator it loses precision, so there turn e_z to -e_z first (a half turn about x)
    # and take the half-way quaternion between -e_z and d: (1 - d_z, d_y, -d_x, 0) ⊗ i
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    zero = np.zeros_like(dz)
    upper = np.stack([1.0 + dz, -dy, dx, zero], axis=-1)
    lower = np.stack([-dy, 1.0 - dz, zero, dx], axis=-1)
    q = np.where((dz >= 0)[..., None], upper, lower)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where((lengths > 0)[..., None], q, [1.0, 0.0, 0.0, 0.0])
    return starts, lengths, q


def log_clip(
    rec,
    entity: str,
    clip: Clip,
    *,
    first_frame: int = 0,
    color: tuple[int, int, int] = (200, 200, 200),
    capsules: bool = True,
    centre: bool = True,
    radius: float = 0.02,
) -> npt.NDArray[np.float32]:
    """Log ``clip`` under ``entity`` over the ``frame`` timeline (see the module docstring).

    Parameters
    ----------
    rec : rerun.RecordingStream
    entity : str
        Entity path, e.g. ``"world/observed"``.
    clip : Clip
    first_frame : int
        Timeline value of the clip's first frame (e.g. the first forecast frame).
    color : tuple of int
        RGB of joints, bones and capsules.
    capsules : bool
        Also log bone capsules.
    centre : bool
        Also log ``<entity>/centre`` (:func:`log_centre`).
    radius : float
        Capsule radius in metres (joints are drawn 1.2 times as large, bones half as thin).

    Returns
    -------
    ndarray, shape (frames, joints, 3), float32
        The joint positions logged, metres.
    """
    import rerun as rr

    xyz = metres(clip).astype(np.float32)
    n_frames, n_joints = xyz.shape[:2]
    frames = rr.TimeColumn("frame", sequence=first_frame + np.arange(n_frames))
    rec.log(f"{entity}/joints", rr.Points3D.from_fields(radii=1.2 * radius, colors=color), static=True)
    rec.send_columns(
        f"{entity}/joints",
        indexes=[frames],
        columns=rr.Points3D.columns(positions=xyz.reshape(-1, 3)).partition([n_joints] * n_frames),
    )
    if centre:
        log_centre(rec, f"{entity}/centre", body_centres(xyz), first_frame=first_frame)
    pairs = bone_pairs(clip.skeleton.parents)
    if not len(pairs):
        return xyz
    n_bones = len(pairs)
    rec.log(f"{entity}/bones", rr.LineStrips3D.from_fields(radii=0.5 * radius, colors=color), static=True)
    rec.send_columns(
        f"{entity}/bones",
        indexes=[frames],
        columns=rr.LineStrips3D.columns(strips=xyz[:, pairs].reshape(-1, 2, 3)).partition([n_bones] * n_frames),
    )
    if capsules:
        starts, lengths, q = bone_capsules(xyz, pairs)
        xyzw = np.concatenate([q[..., 1:], q[..., :1]], axis=-1).reshape(-1, 4)  # rerun wants xyzw
        rec.log(f"{entity}/capsules", rr.Capsules3D.from_fields(radii=radius, colors=color), static=True)
        rec.send_columns(
            f"{entity}/capsules",
            indexes=[frames],
            columns=rr.Capsules3D.columns(
                lengths=lengths.reshape(-1).astype(np.float32),
                translations=starts.reshape(-1, 3).astype(np.float32),
                quaternions=xyzw.astype(np.float32),
            ).partition([n_bones] * n_frames),
        )
    return xyz


def log_centre(rec, entity: str, positions: npt.ArrayLike, *, first_frame: int = 0) -> None:
    """Log one undrawn point per frame under ``entity`` (e.g. ``world/model/centre``), for a camera to follow.

    A 3-D view whose eye tracks ``entity`` orbits around this point as it moves. Its radius
    is 0, so the viewer draws nothing, but the point still has a place (a bounding box).

    Parameters
    ----------
    rec : rerun.RecordingStream
    entity : str
    positions : array_like, shape (frames, 3)
        Metres, e.g. :func:`body_centres` of a clip's joint positions.
    first_frame : int
        Timeline value of the first row.
    """
    import rerun as rr

    positions = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
    rec.log(entity, rr.Points3D.from_fields(radii=0.0), static=True)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("frame", sequence=first_frame + np.arange(len(positions)))],
        columns=rr.Points3D.columns(positions=positions).partition([1] * len(positions)),
    )
