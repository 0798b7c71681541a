"""Conversion of any single-root clip to a BVH-shaped one (for writing BVH)."""

from __future__ import annotations

import numpy as np

from ..core.clip import POSITION_CHANNELS, Clip, Skeleton
from ..errors import InputError
from ..geometry.euler import _euler_from_quat, euler_sequence_from_bvh_channels
from ..kinematics import local_rotations

__all__ = ["bvh_clip_from_clip", "is_bvh_skeleton"]


def is_bvh_skeleton(skeleton: Skeleton) -> bool:
    """Whether the skeleton can be written as it is (parent-frame offsets, BVH channel semantics)."""
    identity = np.allclose(skeleton.axis_rotations, [1.0, 0.0, 0.0, 0.0], atol=0.0, rtol=0.0) or not skeleton.n_joints
    return (
        skeleton.offset_frame == "parent"
        and identity
        and all(
            s == euler_sequence_from_bvh_channels(c)
            for s, c in zip(skeleton.euler_sequences, skeleton.channels, strict=True)
        )
    )


#: Rotation channels given to converted joints (the cgspeed CMU conversions' order).
_CONVERTED_ROTATION = ("Zrotation", "Yrotation", "Xrotation")


def bvh_clip_from_clip(clip: Clip) -> Clip:
    """An equivalent clip with a BVH-shaped skeleton, for :func:`write_bvh`.

    BVH-shaped clips come back unchanged. Otherwise every joint with rotation
    channels gets ``Zrotation Yrotation Xrotation`` channels holding its local
    rotation ``C L C⁻¹`` (:func:`mocap_gpdm.kinematics.local_rotations`) as
    intrinsic ZYX angles in degrees; position channels are kept.

    For ``offset_frame="joint"`` skeletons (ASF/AMC, whose joints are bone tips)
    each BVH joint sits at the *base* of its bone, as in the usual AMC→BVH
    conversions: a joint's BVH offset is its parent's bone vector (zero for
    children of the root), and every leaf bone's tip becomes an ``End Site``.
    The world rotations are unchanged, so the BVH joint ``j`` has the pose of
    ASF bone ``j`` at its base, and every ASF bone tip is a BVH child joint or
    end site.

    Parameters
    ----------
    clip : Clip
        One root. Non-root position channels are only supported with
        ``offset_frame="parent"``.

    Returns
    -------
    clip : Clip
        Same joint names and order, frame time and source; length unit, up axis
        and name kept.

    Raises
    ------
    ValueError
        For several roots, or position channels on non-root ASF joints.
    """
    sk = clip.skeleton
    if is_bvh_skeleton(sk):
        return clip
    roots = np.flatnonzero(sk.parents < 0)
    if roots.size != 1:
        raise InputError(f"bvh_clip_from_clip: a BVH file holds one root; this skeleton has {roots.size}")
    joint_frame = sk.offset_frame == "joint"
    if joint_frame and any(sk.channel_columns(j, "position") for j in range(sk.n_joints) if sk.parents[j] >= 0):
        raise InputError("bvh_clip_from_clip: position channels on non-root joints of an ASF skeleton")
    q = local_rotations(clip)
    axes = [2, 1, 0]  # Z, Y, X
    channels: list[tuple[str, ...]] = []
    columns: list[np.ndarray] = []
    for j in range(sk.n_joints):
        pos = tuple(c for c in sk.channels[j] if c in POSITION_CHANNELS)
        rot = _CONVERTED_ROTATION if sk.euler_sequences[j] else ()
        channels.append(pos + rot)
        if pos:
            columns.append(clip.values[:, sk.channel_columns(j, "position")])
        if rot:
            columns.append(np.rad2deg(_euler_from_quat(q[:, j], axes, False)))
    values = np.concatenate(columns, axis=1) if columns else np.zeros((clip.n_frames, 0))
    offsets = sk.offsets.copy()
    es_parents = list(sk.end_site_parents)
    es_offsets = list(sk.end_site_offsets)
    if joint_frame:
        offsets = np.zeros_like(sk.offsets)
        for j in range(sk.n_joints):
            p = sk.parents[j]
            offsets[j] = sk.offsets[j] if p < 0 else (sk.offsets[p] if sk.parents[p] >= 0 else 0.0)
        es_offsets = [sk.offsets[p] + o for p, o in zip(es_parents, es_offsets, strict=True)]
        has_child = np.zeros(sk.n_joints, dtype=bool)
        has_child[sk.parents[sk.parents >= 0]] = True
        for j in np.flatnonzero(~has_child):
            if sk.parents[j] >= 0 and j not in es_parents:
                es_parents.append(int(j))
                es_offsets.append(sk.offsets[j])
    skeleton = Skeleton(
        joint_names=sk.joint_names,
        parents=sk.parents,
        offsets=offsets,
        channels=tuple(channels),
        euler_sequences=tuple("ZYX" if seq else "" for seq in sk.euler_sequences),
        axis_rotations=np.tile([1.0, 0.0, 0.0, 0.0], (sk.n_joints, 1)),
        offset_frame="parent",
        end_site_parents=np.array(es_parents, dtype=np.intp),
        end_site_offsets=np.array(es_offsets, dtype=np.float64).reshape(-1, 3),
        length_unit=sk.length_unit,
        metres_per_unit=sk.metres_per_unit,
        up_axis=sk.up_axis,
        name=sk.name,
    )
    return Clip(skeleton, values, clip.frame_time, clip.source)
