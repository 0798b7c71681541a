"""Skeletons for a recording: joint positions in metres, bones and capsules, body centres, cameras, meshes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..core.clip import Clip
from ..errors import InputError
from ..geometry import matrix_from_quaternion
from ..kinematics import joint_positions
from .scenes import FILLED, OBSERVED, Array, Capsules, ClipScene, Color, Eye, MeshPose

#: rerun's ``ViewCoordinates`` of a file's up axis (right-handed).
_VIEW = {"y": "RIGHT_HAND_Y_UP", "z": "RIGHT_HAND_Z_UP", "x": "RIGHT_HAND_X_UP"}

_UP = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}

#: Camera distance per metre of body size (the larger of height and horizontal extent). The
#: viewer's vertical field of view is 55°, so at 1.9 sizes a body fills about half the view's
#: height and a walking stride or a raised arm stays inside it.
_DISTANCE_PER_SIZE = 1.9

#: Rotations that take a file's up axis to +y (glTF).
_TO_Y_UP = {
    "y": np.eye(3),
    "z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),  # -90° about x
    "x": np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),  # +90° about z
}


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


def eye_for(
    xyz: npt.ArrayLike,
    up_axis: str = "y",
    tracking_entity: str | None = None,
    target: npt.ArrayLike | None = None,
) -> Eye:
    """A camera on the first frame of joint positions ``xyz``, following ``tracking_entity``.

    Parameters
    ----------
    xyz : array_like, shape (frames, joints, 3)
        Joint positions in metres; only the first frame is used (NaN joints are ignored).
    up_axis : {"x", "y", "z"}
        The file's up axis.
    tracking_entity : str, optional
        Entity the camera follows, e.g. :data:`OBSERVED_CENTRE`.
    target : array_like, shape (3,), optional
        Where the camera looks on the first frame, metres (default: the centre of the
        body's bounding box). Give the tracked entity's first position, so that the view
        does not jump once the viewer starts following it.

    Returns
    -------
    Eye
        From the front-side, a little above, at :data:`_DISTANCE_PER_SIZE` times the body's
        size (at least 2 m) from ``target``.
    """
    pts = np.asarray(xyz, dtype=np.float64)[0].reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        pts = np.zeros((1, 3))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi) if target is None else np.asarray(target, dtype=np.float64).reshape(3)
    size = float(np.max(hi - lo))
    up = np.asarray(_UP.get(up_axis, _UP["y"]))
    side = np.roll(up, 1)  # a horizontal axis: z for y-up, x for z-up
    front = np.cross(up, side)
    distance = max(2.0, _DISTANCE_PER_SIZE * size)
    direction = 0.8 * side + 0.6 * front + 0.25 * up
    position = centre + distance * direction / np.linalg.norm(direction)
    return Eye(tracking_entity, position, centre, up)


def overview_eye(points: npt.ArrayLike, up: npt.ArrayLike = (0.0, 0.0, 1.0)) -> Eye | None:
    """A fixed camera that has all of ``points`` (n, 3) in view, e.g. a latent trajectory and its prediction.

    It looks at the centre of their bounding box from 2.2 times its half diagonal (the
    viewer's vertical field of view is 55°, and a view is about as wide as it is high), from
    the front-side, a little above; ``up`` is the view's up direction (rerun's default: +z).
    None when no point is finite.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        return None
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, radius = 0.5 * (lo + hi), max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
    up = np.asarray(up, dtype=np.float64)
    side = np.roll(up, 1)
    direction = 0.8 * side + 0.6 * np.cross(up, side) + 0.5 * up
    position = centre + 2.2 * radius * direction / np.linalg.norm(direction)
    return Eye(None, position, centre, up)


def clip_scene(
    clip: Clip,
    name: str = "observed",
    *,
    color: Color = OBSERVED,
    first_frame: int = 0,
    capsules: bool = True,
    centre: bool = True,
    radius: float = 0.02,
    text: str | None = None,
    highlight: npt.ArrayLike | None = None,
    highlight_color: Color = FILLED,
) -> ClipScene:
    """The scene of ``clip`` under ``world/<name>`` (see :class:`ClipScene`).

    Parameters
    ----------
    clip : Clip
    name : str
        Entity name below ``world``.
    color : tuple of int
        RGB of joints, bones and capsules.
    first_frame : int
        Timeline value of the clip's first frame (e.g. the first forecast frame).
    capsules : bool
        Compute bone capsules.
    centre : bool
        Compute the body centres (``world/<name>/centre``) and a camera that follows them.
    radius : float
        Capsule radius, metres.
    text : str, optional
        Markdown of the clip's panel (default: :func:`clip_text`).
    highlight : array_like of bool, shape (frames, joints), optional
        Joints drawn in ``highlight_color`` in those frames (e.g. the joints a gap fill wrote).
    highlight_color : tuple of int
        Their RGB.

    Raises
    ------
    InputError
        For a clip without frames (a recording of it would be empty).
    """
    if clip.n_frames == 0:
        raise InputError(f"{clip.source or 'clip'}: the clip has no frames, so there is nothing to record")
    xyz = metres(clip).astype(np.float32)
    sk = clip.skeleton
    pairs = bone_pairs(sk.parents)
    caps = None
    if capsules and len(pairs):
        caps = Capsules(*bone_capsules(xyz, pairs))  # of the float32 positions, as logged
    centres = body_centres(xyz) if centre else None
    eye = None
    if centre:  # on the first frame, looking at the centre it will follow
        first = metres(clip.subsample(1, 0, 1))
        eye = eye_for(first, sk.up_axis, f"world/{name}/centre", target=body_centres(first)[0])
    joint_colors = None
    if highlight is not None:
        mark = np.asarray(highlight, dtype=bool)
        if mark.shape != xyz.shape[:2]:
            raise InputError(f"highlight: expected one flag per frame and joint {xyz.shape[:2]}, got {mark.shape}")
        joint_colors = np.where(mark[..., None], np.uint8(highlight_color), np.uint8(color)).astype(np.uint8)
    return ClipScene(
        name=name, positions=xyz, frames=int(first_frame) + np.arange(clip.n_frames, dtype=np.int64), bones=pairs,
        capsules=caps, radius=float(radius), color=tuple(color), centres=centres, up_axis=sk.up_axis,
        view_coordinates=_VIEW.get(sk.up_axis, "RIGHT_HAND_Y_UP"), eye=eye,
        text=clip_text(clip) if text is None else text, joint_colors=joint_colors, joint_names=tuple(sk.joint_names),
        properties=clip_properties(clip),
    )  # fmt: skip


def clip_properties(clip: Clip) -> tuple[tuple[str, str | float | int], ...]:
    """A clip's metadata as ``(name, value)`` pairs: file, frames, frame rate (Hz), duration (s), joints, unit."""
    sk = clip.skeleton
    return (("file", str(clip.source or "")), ("frames", int(clip.n_frames)), ("frame_rate_hz", float(clip.frame_rate)),
            ("duration_s", float(clip.n_frames * clip.frame_time)), ("joints", int(sk.n_joints)),
            ("length_unit", sk.length_unit), ("metres_per_unit", float(sk.metres_per_unit)), ("up_axis", sk.up_axis),
            ("skeleton", sk.name))  # fmt: skip


def mesh_pose(clip: Clip, frame: int = 0) -> MeshPose:
    """Frame ``frame`` of ``clip`` (negative counts from the end) for a mesh: metres, turned so that up is +y.

    Raises
    ------
    InputError
        For a frame the clip does not have.
    """
    if not -clip.n_frames <= frame < clip.n_frames:
        raise InputError(f"frame: the clip has {clip.n_frames} frames, got {frame}")
    xyz = metres(clip)[frame] @ _TO_Y_UP[clip.skeleton.up_axis].T
    starts, lengths, q = bone_capsules(xyz, bone_pairs(clip.skeleton.parents))
    keep = np.isfinite(lengths) & (lengths > 0)
    starts, lengths = starts[keep], lengths[keep]
    transforms = np.tile(np.eye(4), (len(lengths), 1, 1))
    if len(lengths):
        R = matrix_from_quaternion(q[keep])
        transforms[:, :3, :3] = R
        transforms[:, :3, 3] = starts + 0.5 * lengths[:, None] * R[:, :, 2]  # the bone's middle
    return MeshPose(xyz[np.all(np.isfinite(xyz), axis=1)], lengths, transforms)


def clip_text(clip: Clip) -> str:
    """Markdown of a clip's panel: its file, frames, frame rate, joints, up axis and unit."""
    sk = clip.skeleton
    return (
        f"# {Path(clip.source).name if clip.source else 'clip'}\n\n"
        f"- **frames**: {clip.n_frames} at {clip.frame_rate:g} Hz ({clip.n_frames * clip.frame_time:.2f} s)\n"
        f"- **joints**: {sk.n_joints}\n- **up axis**: {sk.up_axis}\n"
        f"- **unit**: {sk.metres_per_unit:g} m per file unit (shown in metres)\n"
    )
