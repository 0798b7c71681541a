"""Logging a skeleton (:class:`~mocap_gpdm.presentation.ClipScene`) over the ``frame`` timeline, column-wise.

A scene is logged under ``world/<name>`` as

* ``<entity>``: a static :class:`rerun.AnnotationContext` of one class (the scene's name and
  colour) whose keypoints are the joints (ids in joint order, labelled with their names) and
  whose keypoint connections are the bones, so that the viewer draws the skeleton from the
  joints alone;
* ``<entity>/joints``: :class:`rerun.Points3D`, one point per joint and frame, with the class
  and keypoint ids logged once (static);
* ``<entity>/bones``: only for a scene with ``joint_colors`` (a gap fill's highlighted joints):
  :class:`rerun.LineStrips3D`, a segment from every joint's parent in its child's colour, which
  a connection of the annotation context cannot take;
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
    pairs = scene.bones
    highlighted = scene.joint_colors is not None
    keypoints = [rr.AnnotationInfo(id=j, label=n) for j, n in enumerate(scene.joint_names)]
    connections = [] if highlighted else [(int(a), int(b)) for a, b in pairs]
    rec.log(entity, rr.AnnotationContext([rr.ClassDescription(
        info=rr.AnnotationInfo(id=0, label=scene.name, color=color), keypoint_annotations=keypoints,
        keypoint_connections=connections,
    )]), static=True)  # fmt: skip
    static_color = None if highlighted else color  # else a colour per joint and frame (e.g. a gap fill's joints)
    rec.log(f"{entity}/joints", rr.Points3D.from_fields(
        radii=1.2 * radius, colors=static_color, class_ids=np.zeros(n_joints, dtype=np.uint16),
        keypoint_ids=np.arange(n_joints, dtype=np.uint16),
        show_labels=False,  # the names show on hover; drawn, they hide the figure
    ), static=True)  # fmt: skip
    colored = {"colors": scene.joint_colors.reshape(-1, 3)} if highlighted else {}
    columns = rr.Points3D.columns(positions=xyz.reshape(-1, 3), **colored)
    rec.send_columns(f"{entity}/joints", indexes=[frames], columns=columns.partition([n_joints] * n_frames))
    if scene.centres is not None:
        log_centre(rec, f"{entity}/centre", scene.centres, scene.frames)
    if not len(pairs):
        return
    n_bones = len(pairs)
    colored = {}
    if highlighted:  # a bone takes its child joint's colour (a filled leg is drawn in its own colour)
        colored = {"colors": scene.joint_colors[:, pairs[:, 1]].reshape(-1, 3)}
        rec.log(f"{entity}/bones", rr.LineStrips3D.from_fields(radii=0.5 * radius), static=True)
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
