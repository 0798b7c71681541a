"""Logging a skeleton (:class:`~mocap_gpdm.presentation.ClipScene`) over the ``frame`` timeline, column-wise.

A scene is logged under ``world/<name>`` as

* ``<entity>/joints``: :class:`rerun.Points3D`, one point per joint and frame;
* ``<entity>/bones``: :class:`rerun.LineStrips3D`, a segment from every joint's parent;
* ``<entity>/capsules``: :class:`rerun.Capsules3D`, a capsule along every bone;
* ``<entity>/centre``: :class:`rerun.Points3D`, one point per frame at the centroid of the
  joints, of radius 0 (not drawn): the point the 3-D views follow;

as the scene has them (metres, computed by :func:`~mocap_gpdm.presentation.clip_scene`),
sent with ``send_columns``, one row per frame. Colours and radii are static, logged once (joint
colours per frame when the scene has ``joint_colors``).
Marker clips (no bones) get joints only.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..geometry import quaternion_xyzw_from_wxyz
from ..presentation import ClipScene

__all__ = ["log_clip", "log_centre"]


def log_clip(rec, scene: ClipScene) -> None:
    """Log ``scene`` under ``world/<scene.name>`` (see the module docstring).

    Parameters
    ----------
    rec : rerun.RecordingStream
    scene : ClipScene
    """
    import rerun as rr

    entity, xyz, radius, color = scene.entity, scene.positions, scene.radius, scene.color
    n_frames, n_joints = xyz.shape[:2]
    frames = rr.TimeColumn("frame", sequence=scene.frames)
    if scene.joint_colors is None:
        rec.log(f"{entity}/joints", rr.Points3D.from_fields(radii=1.2 * radius, colors=color), static=True)
        columns = rr.Points3D.columns(positions=xyz.reshape(-1, 3))
    else:  # a colour per joint and frame (e.g. the joints a gap fill wrote)
        rec.log(f"{entity}/joints", rr.Points3D.from_fields(radii=1.2 * radius), static=True)
        columns = rr.Points3D.columns(positions=xyz.reshape(-1, 3), colors=scene.joint_colors.reshape(-1, 3))
    rec.send_columns(f"{entity}/joints", indexes=[frames], columns=columns.partition([n_joints] * n_frames))
    if scene.centres is not None:
        log_centre(rec, f"{entity}/centre", scene.centres, scene.frames)
    pairs = scene.bones
    if not len(pairs):
        return
    n_bones = len(pairs)
    # with joint colours, a bone takes its child joint's (a filled leg is drawn in its own colour)
    bone_colors = None if scene.joint_colors is None else scene.joint_colors[:, pairs[:, 1]].reshape(-1, 3)
    static_color = color if bone_colors is None else None
    colored = {} if bone_colors is None else {"colors": bone_colors}
    rec.log(f"{entity}/bones", rr.LineStrips3D.from_fields(radii=0.5 * radius, colors=static_color),
            static=True)  # fmt: skip
    rec.send_columns(
        f"{entity}/bones",
        indexes=[frames],
        columns=rr.LineStrips3D.columns(strips=xyz[:, pairs].reshape(-1, 2, 3), **colored).partition(
            [n_bones] * n_frames
        ),
    )
    caps = scene.capsules
    if caps is not None:
        rec.log(f"{entity}/capsules", rr.Capsules3D.from_fields(radii=radius, colors=static_color),
                static=True)  # fmt: skip
        rec.send_columns(
            f"{entity}/capsules",
            indexes=[frames],
            columns=rr.Capsules3D.columns(
                lengths=caps.lengths.reshape(-1).astype(np.float32),
                translations=caps.starts.reshape(-1, 3).astype(np.float32),
                quaternions=quaternion_xyzw_from_wxyz(caps.rotations).reshape(-1, 4).astype(np.float32),
                **colored,
            ).partition([n_bones] * n_frames),
        )


def log_centre(rec, entity: str, positions: npt.ArrayLike, frames: npt.ArrayLike) -> None:
    """Log one undrawn point per frame under ``entity`` (e.g. ``world/model/centre``), for a camera to follow.

    A 3-D view whose eye tracks ``entity`` orbits around this point as it moves. Its radius
    is 0, so the viewer draws nothing, but the point still has a place (a bounding box).

    Parameters
    ----------
    rec : rerun.RecordingStream
    entity : str
    positions : array_like, shape (frames, 3)
        Metres, e.g. :attr:`ClipScene.centres <mocap_gpdm.presentation.ClipScene>`.
    frames : array_like of int, shape (frames,)
        Timeline values of the rows.
    """
    import rerun as rr

    positions = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
    rec.log(entity, rr.Points3D.from_fields(radii=0.0), static=True)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("frame", sequence=np.asarray(frames))],
        columns=rr.Points3D.columns(positions=positions).partition([1] * len(positions)),
    )
