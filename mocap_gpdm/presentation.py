"""What a recording shows, computed: scenes of numpy arrays and strings that :mod:`mocap_gpdm.viz` only logs.

rerun's own examples compute first and log arrays only; this module is the computing half.
It runs forward kinematics and the unit conversion to metres, the body centres the
cameras follow, the per-frame errors (:func:`~mocap_gpdm.predictions.mpjpe_per_frame`),
the latent states of a GPDM and their mean prediction (:meth:`GPDM.simulate`), the
dynamics GP's predictive and its projected-Gaussian samples, the clipped 2σ radii, the
settings text and the numbers of the layout (cameras, error range). It imports neither
rerun nor :mod:`mocap_gpdm.viz` nor :mod:`mocap_gpdm.training`.

Records (frozen dataclasses; their arrays are read-only views):

* :class:`ClipScene`: one skeleton over the ``frame`` timeline (:func:`clip_scene`);
* :class:`ModelScene`: a trained model: observed, reconstructed and forecast skeletons, the
  :class:`LatentScene`, per-frame errors (:class:`ErrorSeries`), the objective history,
  the settings text and the :class:`ModelLayout` (:func:`model_scene`);
* :class:`Eye`: a camera as numbers; :class:`MeshPose`: one frame for a triangle mesh
  (:func:`mesh_pose`).

Conventions: lengths of skeletons in metres (the file's unit times
``skeleton.metres_per_unit``) in the file's axes, whose up axis the scene names; latent
quantities in latent units (the observation kernel's length scale); quaternions (w, x, y, z)
(rerun's x, y, z, w order is the logger's business); errors in millimetres.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .core.clip import Clip
from .errors import InputError
from .geometry import matrix_from_quaternion, rotate_vectors
from .kinematics import joint_positions
from .model.gpdm import GPDM
from .model.latent import LatentSpace, make_latent
from .predictions import mpjpe_per_frame

__all__ = [
    "Eye",
    "Capsules",
    "ClipScene",
    "UncertaintyBand",
    "LatentScene",
    "ErrorSeries",
    "ModelLayout",
    "ModelScene",
    "MeshPose",
    "clip_scene",
    "model_scene",
    "model_layout",
    "latent_scene",
    "latent_states",
    "latent_frames",
    "observed_clip",
    "frame_errors",
    "mesh_pose",
    "bone_pairs",
    "bone_capsules",
    "body_centres",
    "metres",
    "clipped_radii",
    "eye_for",
    "overview_eye",
    "clip_text",
    "model_text",
    "OBSERVED",
    "RECONSTRUCTED",
    "FORECAST",
    "OBSERVED_CENTRE",
    "MODEL_CENTRE",
]

Array = npt.NDArray[np.float64]
Color = tuple[int, int, int]

#: Colours (RGB) of the observed skeleton, the reconstruction and the forecast.
OBSERVED, RECONSTRUCTED, FORECAST = (200, 200, 200), (80, 160, 255), (255, 150, 40)
#: The centre of the observed skeleton, tracked by the observed view (and the clip layout).
OBSERVED_CENTRE = "world/observed/centre"
#: The model's body centre: that of the reconstruction over the training frames, then of the forecast.
MODEL_CENTRE = "world/model/centre"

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
#: Names of the forecasting baselines in the settings table.
_BASELINE_TITLES = {"freeze": "freeze", "constant_velocity": "const. velocity",
                    "nearest_neighbour": "nearest nbr.", "mean": "mean pose"}  # fmt: skip


def _readonly(a: Any) -> Any:
    """A read-only view of an array (the caller's array stays writeable); anything else as it is."""
    if isinstance(a, np.ndarray):
        a = a.view()
        a.flags.writeable = False
    elif isinstance(a, tuple):
        a = tuple(_readonly(x) for x in a)
    return a


class _Frozen:
    """Mixin of the scene records: arrays become read-only views after construction."""

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            object.__setattr__(self, f.name, _readonly(getattr(self, f.name)))


# ----------------------------------------------------------------------------- records


@dataclass(frozen=True)
class Eye(_Frozen):
    """An orbital camera of a 3-D view, as numbers.

    Attributes
    ----------
    tracking_entity : str or None
        Entity the camera follows (orbits around as it moves); it must be in the view.
    position, look_target, up : ndarray, shape (3,), or None
        Where the camera is, what it looks at and its up direction on the first frame, in
        the view's units; None leaves them to the viewer.
    """

    tracking_entity: str | None = None
    position: Array | None = None
    look_target: Array | None = None
    up: Array | None = None


@dataclass(frozen=True)
class Capsules(_Frozen):
    """A capsule along every bone of every frame (:func:`bone_capsules`).

    Attributes
    ----------
    starts : ndarray, shape (frames, bones, 3)
        The parent joints, metres.
    lengths : ndarray, shape (frames, bones)
        Metres.
    rotations : ndarray, shape (frames, bones, 4)
        Unit quaternions (w, x, y, z) that turn +z onto each bone.
    """

    starts: Array
    lengths: Array
    rotations: Array


@dataclass(frozen=True)
class ClipScene(_Frozen):
    """One skeleton over the ``frame`` timeline, logged under ``world/<name>``.

    Attributes
    ----------
    name : str
        Entity name below ``world`` (``"observed"``, ``"predicted"``, ``"reconstructed"``, ...).
    positions : ndarray of float32, shape (frames, joints, 3)
        Joint positions, metres, the file's axes (forward kinematics of the clip).
    frames : ndarray of int64, shape (frames,)
        Timeline values of the frames (the first is ``first_frame``).
    bones : ndarray of intp, shape (bones, 2)
        ``(parent, child)`` joint indices (:func:`bone_pairs`); none for a marker set.
    capsules : Capsules or None
        A capsule along every bone of every frame, or None (no bones, or not asked for).
    radius : float
        Capsule radius, metres (joints are drawn 1.2 times as large, bones half as thin).
    color : tuple of int
        RGB of joints, bones and capsules.
    centres : ndarray, shape (frames, 3), or None
        The point a camera follows, ``world/<name>/centre``: the centroid of the finite
        joints of every frame (:func:`body_centres`), metres; None: not logged.
    up_axis : {"x", "y", "z"}
        The file's up axis.
    view_coordinates : str
        The name of rerun's ``ViewCoordinates`` for that up axis (e.g. ``"RIGHT_HAND_Y_UP"``).
    eye : Eye or None
        A camera on the first frame that follows ``world/<name>/centre`` (None without centres).
    text : str
        Markdown of the clip's panel (frames, frame rate, joints, up axis, unit).
    """

    name: str
    positions: npt.NDArray[np.float32]
    frames: npt.NDArray[np.int64]
    bones: npt.NDArray[np.intp]
    capsules: Capsules | None
    radius: float
    color: Color
    centres: Array | None
    up_axis: str
    view_coordinates: str
    eye: Eye | None
    text: str

    @property
    def entity(self) -> str:
        """``world/<name>``."""
        return f"world/{self.name}"

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])


@dataclass(frozen=True)
class UncertaintyBand(_Frozen):
    """The 2σ ball of the dynamics GP's prediction of the next position, per frame.

    Attributes
    ----------
    true_radii : ndarray, shape (frames,)
        2σ, latent units.
    drawn_radii : ndarray, shape (frames,)
        ``true_radii`` capped at ``cap`` (:func:`clipped_radii`).
    clipped : ndarray of bool, shape (frames,)
        Where the drawn radius is smaller than the true one (NaN and inf count as clipped).
    labels : tuple of str
        One label per clipped frame, in frame order: "2σ = *true* (clipped to *cap*)".
    cap : float
        The largest drawn radius: ``max_radius`` times the learned trajectory's extent.
    """

    true_radii: Array
    drawn_radii: Array
    clipped: npt.NDArray[np.bool_]
    labels: tuple[str, ...]
    cap: float


@dataclass(frozen=True)
class LatentScene(_Frozen):
    """The latent space of a fitted GPDM over the ``frame`` timeline (latent units).

    Attributes
    ----------
    trajectories : tuple of ndarray, shape (n_k, 3)
        The drawn positions of the learned states of every training sequence.
    frames : ndarray of int64, shape (frames,)
        ``0 .. frames - 1``: the learned states of the first sequence, then the prediction.
    n_learned : int
        How many of the frames are learned states (the rest is the mean prediction).
    positions : ndarray, shape (frames, 3)
        Where each frame's state is drawn (:meth:`LatentSpace.display`).
    rotations : ndarray, shape (frames, 4), or None
        Unit quaternions (w, x, y, z) of the states' frames; None for vector latents.
    axes : ndarray, shape (frames, 3, 3)
        The state's x, y and z axes (rotated by ``rotations``), ``axis_length`` long.
    prediction : ndarray, shape (frames - n_learned + 1, 3), or None
        The mean prediction as a line from the last learned state; None without one.
    next_positions : ndarray, shape (frames, 3)
        Drawn positions of the mean next states ``h_x(μ_v(x))``.
    band : UncertaintyBand or None
        The 2σ ball around ``next_positions``; None where the latent space says a ball
        means nothing (``position_uncertainty``).
    rotation_tips : ndarray, shape (frames, samples * 3, 3), or None
        Samples of the projected Gaussian of the next rotation (seed eqs. 6, 20) as the tips
        of the rotated x, y, z axes around ``next_positions`` (sample-major: x, y, z of the
        first sample, then of the second, ...); None for latents without a projected
        Gaussian (``projected``) or without samples.
    """

    trajectories: tuple[Array, ...]
    frames: npt.NDArray[np.int64]
    n_learned: int
    positions: Array
    rotations: Array | None
    axes: Array
    prediction: Array | None
    next_positions: Array
    band: UncertaintyBand | None
    rotation_tips: Array | None


@dataclass(frozen=True)
class ErrorSeries(_Frozen):
    """Per-frame MPJPE of one part of a model's skeleton (root-relative, DESIGN.md §10).

    Attributes
    ----------
    label : str
        ``"reconstruction"`` or ``"forecast"`` (entity ``metrics/mpjpe_mm/<label>``).
    frames : ndarray of int64, shape (n,)
        Timeline values.
    mpjpe_mm : ndarray, shape (n,)
        Millimetres.
    color : tuple of int
        RGB of the line.
    """

    label: str
    frames: npt.NDArray[np.int64]
    mpjpe_mm: Array
    color: Color


@dataclass(frozen=True)
class ModelLayout(_Frozen):
    """The numbers of a model recording's layout.

    Attributes
    ----------
    latent_view : str
        Title of the latent view (:attr:`LatentSpace.view_name`).
    observed_eye, model_eye : Eye
        Cameras of the observed and the model view; they follow :data:`OBSERVED_CENTRE` and
        :data:`MODEL_CENTRE`.
    latent_eye : Eye or None
        Fixed camera on the latent trajectory and its prediction (None: the viewer's).
    error_range : tuple of float or None
        The y range of the error plot, mm (None: the viewer's).
    """

    latent_view: str
    observed_eye: Eye
    model_eye: Eye
    latent_eye: Eye | None = None
    error_range: tuple[float, float] | None = None


@dataclass(frozen=True)
class ModelScene(_Frozen):
    """Everything a recording of a trained model shows (:func:`model_scene`).

    Attributes
    ----------
    observed : ClipScene
        ``world/observed``: the first training clip, then its held-out frames.
    reconstructed : ClipScene
        ``world/reconstructed``: the observation GP's mean at the learned states, frames from 0.
    forecast : ClipScene or None
        ``world/forecast``: the mean prediction after the training window, frames from
        ``reconstructed.n_frames``.
    model_centres : ndarray, shape (frames, 3)
        ``world/model/centre``: centroids of the reconstructed joints, then of the forecast
        ones, metres, frames from 0.
    latent : LatentScene
    objective : ndarray, shape (iterations,)
        The negative log posterior after every L-BFGS-B iteration.
    errors : tuple of ErrorSeries
        Per-frame MPJPE of the reconstruction and the forecast, where observed frames exist.
    text : str
        Markdown of the settings panel.
    layout : ModelLayout
    """

    observed: ClipScene
    reconstructed: ClipScene
    forecast: ClipScene | None
    model_centres: Array
    latent: LatentScene
    objective: Array
    errors: tuple[ErrorSeries, ...]
    text: str
    layout: ModelLayout

    @property
    def clear_frame(self) -> int | None:
        """The first forecast frame, where ``world/reconstructed`` is cleared (None without a forecast)."""
        return int(self.forecast.frames[0]) if self.forecast is not None else None


@dataclass(frozen=True)
class MeshPose(_Frozen):
    """One frame of a skeleton for a triangle mesh, in glTF's frame: metres, y up.

    Attributes
    ----------
    joints : ndarray, shape (k, 3)
        The finite joint positions.
    capsule_lengths : ndarray, shape (b,)
        Lengths of the bones with a finite, positive length.
    capsule_transforms : ndarray, shape (b, 4, 4)
        Rigid transforms that take a capsule centred at the origin along +z onto each bone.
    """

    joints: Array
    capsule_lengths: Array
    capsule_transforms: Array


# ----------------------------------------------------------------------------- skeletons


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
    return ClipScene(
        name=name, positions=xyz, frames=int(first_frame) + np.arange(clip.n_frames, dtype=np.int64), bones=pairs,
        capsules=caps, radius=float(radius), color=tuple(color), centres=centres, up_axis=sk.up_axis,
        view_coordinates=_VIEW.get(sk.up_axis, "RIGHT_HAND_Y_UP"), eye=eye,
        text=clip_text(clip) if text is None else text,
    )  # fmt: skip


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


# ----------------------------------------------------------------------------- latent space


def latent_frames(model: GPDM, X: npt.ArrayLike | None = None) -> tuple[Array, Array | None]:
    """Positions (n, 3) and orientations (n, 4, wxyz, or None for vector latents) of latent states ``X``.

    ``X`` defaults to the learned states; :meth:`LatentSpace.display` says where a state is drawn.
    """
    X = model.latent_points if X is None else np.atleast_2d(np.asarray(X, dtype=np.float64))
    return tuple(model.latent.display(X))


def latent_states(model: GPDM, rows: int | None = None, n_forecast: int = 0) -> tuple[Array, int]:
    """The latent states on the ``frame`` timeline: learned ones, then the mean prediction.

    Parameters
    ----------
    model : GPDM
    rows : int, optional
        Number of learned states of the first sequence shown (default: the whole sequence).
    n_forecast : int
        Steps of mean prediction (:meth:`GPDM.simulate`) from the last of them.

    Returns
    -------
    X : ndarray, shape (rows + n_forecast, point_dim)
        Latent points (the latent space's kernel inputs).
    rows : int
        How many of them are learned.
    """
    X_all = model.latent_points
    starts = list(model.sequence_starts_) + [X_all.shape[0]]
    rows = starts[1] if rows is None else int(rows)
    X = X_all[:rows]
    if n_forecast > 0:
        X = np.concatenate([X, model.simulate(X[-1], int(n_forecast))[1:]], axis=0)
    return X, rows


def clipped_radii(radii: npt.ArrayLike, extent: float, max_radius: float = 0.1) -> tuple[Array, np.ndarray]:
    """Radii to draw: ``radii`` capped at ``max_radius * extent``.

    Parameters
    ----------
    radii : array_like, shape (n,)
        True radii (e.g. 2σ), latent units.
    extent : float
        Size of what must stay visible (the learned trajectory's largest bounding-box side).
    max_radius : float
        Largest drawn radius, as a fraction of ``extent``.

    Returns
    -------
    drawn : ndarray, shape (n,)
    clipped : ndarray of bool, shape (n,)
        Where ``drawn < radii``.
    """
    radii = np.asarray(radii, dtype=np.float64)
    cap = float(max_radius) * float(extent)
    if not (np.isfinite(cap) and cap > 0):
        return radii.copy(), np.zeros(radii.shape, dtype=bool)
    clipped = ~(radii <= cap)  # NaN and inf count as clipped
    return np.where(clipped, cap, radii), clipped


def latent_scene(
    model: GPDM,
    *,
    rows: int | None = None,
    n_forecast: int = 0,
    samples: int = 24,
    seed: int = 0,
    axis_length: float = 0.15,
    max_radius: float = 0.1,
    states: tuple[Array, int] | None = None,
) -> LatentScene:
    """The latent space of a fitted ``model`` (see :class:`LatentScene`).

    Parameters
    ----------
    model : GPDM
    rows : int, optional
        Number of learned states of the first sequence, the ones on the ``frame`` timeline
        (default: the whole first sequence).
    n_forecast : int
        Frames of mean prediction after the last of those states (frames ``rows`` on).
    samples : int
        Samples of the projected Gaussian per frame for the rotation uncertainty.
    seed : int
        Seed of those samples (``numpy.random.default_rng(seed)``).
    axis_length : float
        Length of the pose axes, latent units.
    max_radius : float
        Largest drawn 2σ radius, as a fraction of the learned trajectory's extent
        (:func:`clipped_radii`).
    states : tuple, optional
        :func:`latent_states` of ``model``, ``rows`` and ``n_forecast``, if already computed.
    """
    space = model.latent
    X_all = model.latent_points
    starts = list(model.sequence_starts_) + [X_all.shape[0]]
    pos_all, _ = latent_frames(model, X_all)
    strips = tuple(pos_all[a:b] for a, b in zip(starts[:-1], starts[1:], strict=True))

    X, rows = latent_states(model, rows, n_forecast) if states is None else states
    n = X.shape[0]
    pos, q = latent_frames(model, X)
    prediction = pos[rows - 1 :] if n > rows else None  # the prediction starts at the last learned state
    axes = np.eye(3)
    if q is None:
        vectors = np.broadcast_to(axis_length * axes, (n, 3, 3)).copy()
    else:
        vectors = axis_length * rotate_vectors(q[:, None, :], axes[None, :, :])  # (n, 3 axes, 3)

    mean, var = model.dynamics_predictive(X)
    sigma = np.sqrt(var)
    nxt = latent_frames(model, space.step(X, mean))[0]  # positions of h_x(μ_v(x))
    band = None
    if space.position_uncertainty:
        extent = float(np.max(np.ptp(pos_all, axis=0))) if len(pos_all) else 0.0
        drawn, clipped = clipped_radii(2.0 * sigma, extent, max_radius)
        labels = tuple(f"2σ = {r:.3g} (clipped to {max_radius * extent:.2g})" for r in (2.0 * sigma)[clipped])
        band = UncertaintyBand(2.0 * sigma, drawn, clipped, labels, max_radius * extent)
    tips = None
    if space.projected and samples > 0:
        draws = model.step_distribution(X).sample(np.random.default_rng(seed), int(samples))  # (S, n, 4|8)
        qs = draws[..., :4]
        tips = nxt[None, :, None, :] + axis_length * rotate_vectors(qs[:, :, None, :], axes[None, None, :, :])
        tips = np.transpose(tips, (1, 0, 2, 3)).reshape(n, -1, 3)  # (n, S·3, 3)
    return LatentScene(
        trajectories=strips, frames=np.arange(n, dtype=np.int64), n_learned=int(rows), positions=pos, rotations=q,
        axes=vectors, prediction=prediction, next_positions=nxt, band=band, rotation_tips=tips,
    )  # fmt: skip


# ----------------------------------------------------------------------------- a trained model


def observed_clip(train: Clip, held: Clip | None = None) -> Clip:
    """A training clip followed by its held-out frames (what the observed view shows)."""
    if held is None:
        return train
    return Clip(train.skeleton, np.concatenate([train.values, held.values]), train.frame_time, train.source)


def frame_errors(observed: Clip, reconstructed: Clip, forecast: Clip | None = None) -> tuple[ErrorSeries, ...]:
    """MPJPE (mm, root-relative, DESIGN.md §10) of every frame of the reconstruction and the forecast.

    The reconstruction is compared with the first frames of ``observed``, the forecast with
    the frames after them. A part whose observed frames are not there (a model file stores
    no held-out frames) is left out, and so is everything when the joints differ or the
    skeleton has a root only.
    """
    sk = observed.skeleton
    if sk.joint_names != reconstructed.skeleton.joint_names or sk.n_joints < 2:
        return ()
    out = []
    n_train = reconstructed.n_frames
    parts = (("reconstruction", reconstructed, 0, RECONSTRUCTED), ("forecast", forecast, n_train, FORECAST))
    for label, part, first, color in parts:
        if part is None or part.n_frames == 0 or first + part.n_frames > observed.n_frames:
            continue
        err = mpjpe_per_frame(part, observed.subsample(1, first, first + part.n_frames))
        out.append(ErrorSeries(label, first + np.arange(err.size, dtype=np.int64), err, color))
    return tuple(out)


def model_layout(latent: str | LatentSpace = "se3", **numbers: Any) -> ModelLayout:
    """A model layout for a latent space (a :class:`LatentSpace` or its registered name).

    Without ``numbers`` (:class:`ModelLayout`'s other fields) the skeleton cameras only
    follow :data:`OBSERVED_CENTRE` and :data:`MODEL_CENTRE` and the rest is the viewer's:
    the layout of ``viewers/model_<latent>.rbl``.
    """
    space = make_latent(latent) if isinstance(latent, str) else latent
    numbers.setdefault("observed_eye", Eye(OBSERVED_CENTRE))
    numbers.setdefault("model_eye", Eye(MODEL_CENTRE))
    return ModelLayout(latent_view=space.view_name, **numbers)


def model_scene(
    model: GPDM,
    observed: Clip,
    reconstructed: Clip,
    forecast: Clip | None = None,
    report: Mapping[str, Any] | None = None,
    *,
    text: str | None = None,
    samples: int = 24,
    seed: int = 0,
) -> ModelScene:
    """The scene of a trained model (see :class:`ModelScene`).

    Parameters
    ----------
    model : GPDM
        The fitted model.
    observed : Clip
        The first training clip, followed by its held-out frames if any (:func:`observed_clip`).
    reconstructed : Clip
        The reconstruction of the first training clip's frames.
    forecast : Clip, optional
        The mean prediction of the frames after them.
    report : mapping, optional
        ``report.json`` of the fit, for the settings panel (:func:`model_text`).
    text : str, optional
        Markdown of the settings panel instead.
    samples, seed : int
        Projected-Gaussian samples per frame and their seed (:func:`latent_scene`).
    """
    n_train = reconstructed.n_frames
    n_ahead = forecast.n_frames if forecast is not None else 0
    obs = clip_scene(observed, "observed", color=OBSERVED)
    rec = clip_scene(reconstructed, "reconstructed", color=RECONSTRUCTED, centre=False)
    centres = [body_centres(rec.positions)]
    fc = None
    if forecast is not None and forecast.n_frames:
        fc = clip_scene(forecast, "forecast", color=FORECAST, first_frame=n_train, centre=False)
        centres.append(body_centres(fc.positions))
    states = latent_states(model, n_train, n_ahead)
    latent = latent_scene(model, samples=samples, seed=seed, states=states)
    in_view = np.concatenate([latent_frames(model)[0], latent_frames(model, states[0])[0]])
    errors = frame_errors(observed, reconstructed, forecast)
    top = max((float(np.max(e.mpjpe_mm)) for e in errors if e.mpjpe_mm.size), default=0.0)
    first = metres(reconstructed.subsample(1, 0, 1))
    layout = model_layout(
        model.latent, observed_eye=obs.eye,
        model_eye=eye_for(first, reconstructed.skeleton.up_axis, MODEL_CENTRE, target=body_centres(first)[0]),
        latent_eye=overview_eye(in_view), error_range=(0.0, 1.1 * top) if np.isfinite(top) and top > 0 else None,
    )  # fmt: skip
    return ModelScene(
        observed=obs, reconstructed=rec, forecast=fc, model_centres=np.concatenate(centres), latent=latent,
        objective=np.asarray(model.report_.history, dtype=np.float64), errors=errors,
        text=model_text(report or {}) if text is None else text, layout=layout,
    )  # fmt: skip


def model_text(report: Mapping[str, Any]) -> str:
    """Markdown of a ``report.json``: forecast errors first, then the scalar settings.

    ``report["forecast"]`` (rows ``{"clip", "horizon_s", "frames", "mpjpe_mm", "baselines":
    {name: mm}, "best"}``) becomes the table "forecast error (MPJPE, mm)", the model first and
    the lowest error of each row in bold. Reports of older model files, with a ``"baselines"``
    dict of ``{name: {"rmse": ..., "rmse_mm": ...}}`` instead, get that as a table. Lists and
    dicts are left out of the settings table.
    """
    lines = ["# mocap_gpdm model", ""]
    rows = report.get("forecast")
    if isinstance(rows, list) and rows:
        lines += _forecast_table([r for r in rows if isinstance(r, Mapping)])
    baselines = report.get("baselines")
    if isinstance(baselines, Mapping) and baselines and not (isinstance(rows, list) and rows):
        lines += _old_baseline_table(baselines)
    settings = [(k, v) for k, v in report.items() if not isinstance(v, (list, tuple, dict, Mapping))]
    lines += ["## settings", "", "| setting | value |", "| --- | --- |"]
    lines += [f"| {_cell(k)} | {_fmt(v)} |" for k, v in settings]
    return "\n".join(lines) + "\n"


def _forecast_table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """``report["forecast"]`` rows as Markdown: a row per clip and horizon, the GPDM first, the best in bold."""
    names: list[str] = []
    for row in rows:
        names += [n for n in (row.get("baselines") or {}) if n not in names]
    clips = list(dict.fromkeys(Path(str(r.get("clip", ""))).name for r in rows))
    one_clip = len(clips) == 1
    title = "## forecast error (MPJPE, mm)" + (f" of {_cell(clips[0])}" if one_clip and clips[0] else "")
    header = ([] if one_clip else ["clip"]) + ["horizon", "GPDM", *(_BASELINE_TITLES.get(n, n) for n in names)]
    align = ["---:"] * len(header)
    if not one_clip:
        align[0] = "---"
    lines = [title, "", "| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    for row in rows:
        errors = {"gpdm": row.get("mpjpe_mm"), **{n: (row.get("baselines") or {}).get(n) for n in names}}
        best = row.get("best")
        if best not in errors:
            finite = {k: v for k, v in errors.items() if isinstance(v, (int, float)) and np.isfinite(v)}
            best = min(finite, key=finite.get) if finite else None
        horizon, frames = row.get("horizon_s"), row.get("frames")
        horizon = f"{horizon:.3g} s" if isinstance(horizon, (int, float)) else _fmt(horizon)
        horizon += f" ({_fmt(frames)} fr.)" if frames is not None else ""
        horizon += ", all" if row.get("whole") else ""
        cells = ([] if one_clip else [_cell(Path(str(row.get("clip", ""))).name)]) + [horizon]
        cells += [f"**{_fmt(v, 1)}**" if k == best and v is not None else _fmt(v, 1) for k, v in errors.items()]
        lines.append("| " + " | ".join(cells) + " |")
    note = ("The GPDM's mean prediction against the baselines, from the same training frames; fr.: forecast frames, "
            "all: the whole held-out part; the lowest error of each row in bold.")  # fmt: skip
    lines += ["", note, ""]
    return lines


def _old_baseline_table(baselines: Mapping[str, Any]) -> list[str]:
    """The ``"baselines"`` dict of reports written before the MPJPE rows (``{name: {key: value}}``)."""
    keys: list[str] = []
    for b in baselines.values():
        keys += [k for k in (b if isinstance(b, Mapping) else {}) if k not in keys]
    lines = ["## forecast baselines", "", "| baseline | " + " | ".join(keys) + " |", "| --- |" + " ---: |" * len(keys)]
    for name, b in baselines.items():
        b = b if isinstance(b, Mapping) else {}
        cells = [_cell(_BASELINE_TITLES.get(name, name)), *(_fmt(b.get(k)) for k in keys)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def _fmt(v: Any, decimals: int | None = None) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{decimals}f}" if decimals is not None and np.isfinite(v) else f"{v:.4g}"
    return _cell(v)


def _cell(v: Any) -> str:
    return str(v).replace("|", "\\|").replace("\n", " ")
