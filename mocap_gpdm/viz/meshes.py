"""A posed skeleton as a triangle mesh (capsule bones, sphere joints) for other 3-D tools, via trimesh.

glTF is y up and in metres, so positions are converted to metres and a file whose up
axis is z (or x) is turned so that its up axis becomes +y.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError
from ..geometry import matrix_from_quaternion
from ..io.skeleton import Clip
from .skeleton import bone_capsules, bone_pairs, metres

__all__ = ["skeleton_mesh", "export_glb"]

#: Rotations that take the file's up axis to +y (glTF).
_TO_Y_UP = {
    "y": np.eye(3),
    "z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),  # -90° about x
    "x": np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),  # +90° about z
}


def skeleton_mesh(clip: Clip, frame: int = 0, *, radius: float = 0.02):
    """One frame of ``clip`` as a :class:`trimesh.Trimesh`: a capsule per bone, a sphere per joint.

    Parameters
    ----------
    clip : Clip
    frame : int
        Frame index (negative counts from the end).
    radius : float
        Capsule radius in metres (joint spheres are 1.3 times as large).
    """
    import trimesh

    if not -clip.n_frames <= frame < clip.n_frames:
        raise InputError(f"frame: the clip has {clip.n_frames} frames, got {frame}")
    xyz = metres(clip)[frame] @ _TO_Y_UP[clip.skeleton.up_axis].T
    parts = []
    pairs = bone_pairs(clip.skeleton.parents)
    if len(pairs):
        starts, lengths, q = bone_capsules(xyz, pairs)
        rotations = matrix_from_quaternion(q)
        for start, length, R in zip(starts, lengths, rotations, strict=True):
            if not np.isfinite(length) or length <= 0:
                continue
            capsule = trimesh.creation.capsule(height=float(length), radius=radius, count=[12, 12])
            capsule.apply_translation(-capsule.bounds.mean(axis=0))  # centre it, axis along z
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = start + 0.5 * length * R[:, 2]
            capsule.apply_transform(T)
            parts.append(capsule)
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=1.3 * radius)
    for p in xyz[np.all(np.isfinite(xyz), axis=1)]:
        parts.append(sphere.copy().apply_translation(p))
    if not parts:
        raise InputError("skeleton_mesh: nothing to draw in this frame (no finite joint positions)")
    return trimesh.util.concatenate(parts)


def export_glb(clip: Clip, path: str | os.PathLike[str], frame: int = 0, *, radius: float = 0.02) -> Path:
    """Write :func:`skeleton_mesh` of one frame as a binary glTF (``.glb``), atomically."""
    path = Path(path)
    mesh = skeleton_mesh(clip, frame, radius=radius)
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(mesh.export(file_type="glb"))
    return path
