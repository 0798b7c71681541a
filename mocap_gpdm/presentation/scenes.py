"""The records of a recording: frozen dataclasses of read-only numpy arrays and strings.

Conventions as in :mod:`mocap_gpdm.presentation`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

Color = tuple[int, int, int]

#: Colours (RGB) of the observed skeleton, the reconstruction and the forecast.
OBSERVED, RECONSTRUCTED, FORECAST = (200, 200, 200), (80, 160, 255), (255, 150, 40)
#: Joints a gap-filling model filled (``mocap-gpdm fill --rrd``).
FILLED = (230, 60, 200)

#: The centre of the observed skeleton, tracked by the observed view (and the clip layout).
OBSERVED_CENTRE = "world/observed/centre"

#: The model's body centre: that of the reconstruction over the training frames, then of the forecast.
MODEL_CENTRE = "world/model/centre"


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
    joint_colors : ndarray of uint8, shape (frames, joints, 3), or None
        RGB of every joint in every frame, instead of ``color`` for the joints (e.g. filled
        joints in their own colour); None: ``color``.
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
    joint_names : tuple of str
        The joints' names, in ``positions`` order (the keypoints' labels); may be empty.
    properties : tuple of (str, value)
        The clip's metadata (its file, frames, frame rate, joints, unit, up axis), which a
        recording of the clip carries as its recording properties; may be empty.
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
    joint_colors: npt.NDArray[np.uint8] | None = None
    joint_names: tuple[str, ...] = ()
    properties: tuple[tuple[str, str | float | int], ...] = ()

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
    inducing : ndarray, shape (M, 3), or None
        Drawn positions of the observation GP's inducing inputs (a sparse model); None for an
        exact one.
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
    inducing: Array | None = None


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


#: Colours of a sampled forecast: the band of per-joint 2σ ellipsoids (RGBA: translucent), the
#: thin skeletons of a few samples, and the sampled latent trajectories.
BAND, GHOST, SAMPLED = (80, 170, 255, 60), (175, 135, 100), (80, 115, 170)


@dataclass(frozen=True)
class Ellipsoids(_Frozen):
    """2σ ellipsoids of a spread of points along its principal axes, capped (:func:`spread_ellipsoids`).

    Attributes
    ----------
    centres : ndarray, shape (..., 3)
        The points' mean.
    half_sizes : ndarray, shape (..., 3)
        Drawn half sizes: ``true_half_sizes``, each capped at ``cap``.
    true_half_sizes : ndarray, shape (..., 3)
        Twice the standard deviation along each principal axis (NaN where the points are not finite).
    rotations : ndarray, shape (..., 4)
        Unit quaternions (w, x, y, z) that turn the x, y, z axes onto the principal axes.
    clipped : ndarray of bool, shape (...)
        Where a drawn half size is smaller than its true one (NaN and inf count as clipped).
    cap : float
        The largest drawn half size: ``fraction`` times ``extent``.
    extent : float
        The size of what the ellipsoids belong to (a skeleton's, a latent trajectory's).
    fraction : float
    """

    centres: Array
    half_sizes: Array
    true_half_sizes: Array
    rotations: Array
    clipped: npt.NDArray[np.bool_]
    cap: float
    extent: float
    fraction: float


@dataclass(frozen=True)
class SampledLatent(_Frozen):
    """The latent states of a forecast and of its samples, drawn (latent units, :meth:`LatentSpace.display`).

    Samples may wander far off the learned trajectory (the dynamics GP's variance grows away
    from it); a drawn sample ends where it first leaves ``box``, the learned trajectory's
    bounding box grown by half its extent on every side, so that the trajectory stays in
    view and readable.

    Attributes
    ----------
    trajectories : tuple of ndarray, shape (n_k, 3)
        The learned states of every training sequence.
    context : ndarray, shape (c, 3)
        The context's inferred states.
    forecast : ndarray, shape (frames + 1, 3)
        The forecast's states, from the last context state on.
    samples : tuple of ndarray, shape (n_i, 3)
        The drawn sampled trajectories (the first ``max_strips`` of them), from the last
        context state up to where each first leaves ``box`` (``n_i <= frames + 1``).
    n_left : int
        How many of the drawn samples leave ``box`` (and are cut there).
    box : ndarray, shape (2, 3)
        Its lower and upper corner.
    frames : ndarray of int64, shape (frames,)
    states : ndarray, shape (frames, 3)
        The forecast's state at each frame.
    sample_states : ndarray, shape (k, 3)
        The drawn samples' states that are still in ``box``, frame after frame.
    sample_counts : ndarray of int64, shape (frames,)
        How many of ``sample_states`` belong to each frame.
    spread : Ellipsoids
        Shape (frames,): the 2σ ellipsoid of all samples' states at each frame, capped at a
        fraction of the learned trajectory's extent.
    labels : tuple of str
        One per clipped frame of ``spread``, in frame order: "2σ = *true* (clipped to *cap*)".
    n_samples : int
        All samples (fewer may be drawn).
    line_radius : float
        Radius of the trajectories' lines, latent units (a fraction of the extent).
    """

    trajectories: tuple[Array, ...]
    context: Array
    forecast: Array
    samples: tuple[Array, ...]
    n_left: int
    box: Array
    frames: npt.NDArray[np.int64]
    states: Array
    sample_states: Array
    sample_counts: npt.NDArray[np.int64]
    spread: Ellipsoids
    labels: tuple[str, ...]
    n_samples: int
    line_radius: float


@dataclass(frozen=True)
class SpreadSeries(_Frozen):
    """A per-frame line of a sampled forecast's spread (entity ``metrics/<entity>``).

    Attributes
    ----------
    entity : str
        Below ``metrics``, e.g. ``"joint_2sigma_m/largest"``.
    name : str
        The line's name in the plot.
    frames : ndarray of int64, shape (n,)
    values : ndarray, shape (n,)
    color : tuple of int
    """

    entity: str
    name: str
    frames: npt.NDArray[np.int64]
    values: Array
    color: Color


@dataclass(frozen=True)
class ForecastLayout(_Frozen):
    """The numbers of a sampled forecast's layout: view titles and cameras."""

    latent_view: str
    skeleton_eye: Eye
    latent_eye: Eye | None = None


@dataclass(frozen=True)
class ForecastScene(_Frozen):
    """A forecast and its samples (:func:`forecast_scene`).

    Attributes
    ----------
    predicted : ClipScene
        ``world/predicted``: the forecast (its most probable continuation), frames from 0.
    observed : ClipScene or None
        ``world/observed``: the clip's own frames where it has them (thin, grey).
    ghosts : tuple of ClipScene
        ``world/samples/ghost_<i>``: a few of the samples, thin.
    band : Ellipsoids
        ``world/samples/band``, shape (frames, joints): every joint's 2σ ellipsoid over all
        samples, capped at a fraction of the skeleton's size.
    band_labels : tuple of str
        One per frame: the largest 2σ and, where some were capped, at what and on how many joints.
    band_label_positions : ndarray, shape (frames, 3)
        Where those labels are drawn: above the band.
    latent : SampledLatent
    spreads : tuple of SpreadSeries
        The largest and the mean joint 2σ per frame (true and drawn, m), and the latent 2σ.
    text : str
        Markdown of the panel: what was sampled with which scales, and what was capped.
    layout : ForecastLayout
    """

    predicted: ClipScene
    observed: ClipScene | None
    ghosts: tuple[ClipScene, ...]
    band: Ellipsoids
    band_labels: tuple[str, ...]
    band_label_positions: Array
    latent: SampledLatent
    spreads: tuple[SpreadSeries, ...]
    text: str
    layout: ForecastLayout

    @property
    def n_samples(self) -> int:
        return self.latent.n_samples
