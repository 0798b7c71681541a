"""A posed skeleton as a triangle mesh (capsule bones, sphere joints) for other 3-D tools, via trimesh.

The pose comes computed (:func:`~mocap_gpdm.presentation.mesh_pose`): glTF is y up and in
metres, so its positions are in metres and a file whose up axis is z (or x) is already
turned so that its up axis is +y. This module only builds and writes the mesh.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..atomic import atomic_path
from ..errors import InputError
from ..presentation import MeshPose

__all__ = ["skeleton_mesh", "export_glb"]


def skeleton_mesh(pose: MeshPose, *, radius: float = 0.02):
    """A :class:`trimesh.Trimesh` of ``pose``: a capsule per bone, a sphere per joint.

    Parameters
    ----------
    pose : MeshPose
        One frame (:func:`~mocap_gpdm.presentation.mesh_pose`).
    radius : float
        Capsule radius in metres (joint spheres are 1.3 times as large).
    """
    import trimesh

    parts = []
    for length, T in zip(pose.capsule_lengths, pose.capsule_transforms, strict=True):
        capsule = trimesh.creation.capsule(height=float(length), radius=radius, count=[12, 12])
        capsule.apply_translation(-capsule.bounds.mean(axis=0))  # centre it, axis along z
        capsule.apply_transform(T)
        parts.append(capsule)
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=1.3 * radius)
    for p in pose.joints:
        parts.append(sphere.copy().apply_translation(p))
    if not parts:
        raise InputError("skeleton_mesh: nothing to draw in this frame (no finite joint positions)")
    return trimesh.util.concatenate(parts)


def export_glb(pose: MeshPose, path: str | os.PathLike[str], *, radius: float = 0.02) -> Path:
    """Write :func:`skeleton_mesh` of ``pose`` as a binary glTF (``.glb``), atomically."""
    path = Path(path)
    mesh = skeleton_mesh(pose, radius=radius)
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(mesh.export(file_type="glb"))
    return path
