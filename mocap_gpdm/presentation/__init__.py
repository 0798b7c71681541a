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
* :class:`ForecastScene`: a forecast and its samples: the forecast skeleton, a capped 2σ band
  per joint (:class:`Ellipsoids`), a few samples, the sampled latent trajectories
  (:class:`SampledLatent`) and their spread per frame (:func:`forecast_scene`);
* :class:`Eye`: a camera as numbers; :class:`MeshPose`: one frame for a triangle mesh
  (:func:`mesh_pose`).

Conventions: lengths of skeletons in metres (the file's unit times
``skeleton.metres_per_unit``) in the file's axes, whose up axis the scene names; latent
quantities in latent units (the observation kernel's length scale); quaternions (w, x, y, z)
(rerun's x, y, z, w order is the logger's business); errors in millimetres.

The package: :mod:`.scenes` (the records), :mod:`.skeleton` (clips: positions in metres,
bones, capsules, centres, cameras, meshes), :mod:`.latent` (the latent space), :mod:`.text`
(the settings panel), :mod:`.model` (a trained model), :mod:`.forecast` (a sampled forecast).
"""

from .forecast import forecast_scene, skeleton_extent, spread_ellipsoids
from .latent import clipped_radii, latent_frames, latent_scene, latent_states
from .model import frame_errors, model_layout, model_scene, observed_clip
from .scenes import (
    BAND,
    FILLED,
    FORECAST,
    GHOST,
    MODEL_CENTRE,
    OBSERVED,
    OBSERVED_CENTRE,
    RECONSTRUCTED,
    SAMPLED,
    Capsules,
    ClipScene,
    Ellipsoids,
    ErrorSeries,
    Eye,
    ForecastLayout,
    ForecastScene,
    LatentScene,
    MeshPose,
    ModelLayout,
    ModelScene,
    SampledLatent,
    SpreadSeries,
    UncertaintyBand,
)
from .skeleton import (
    body_centres,
    bone_capsules,
    bone_pairs,
    clip_properties,
    clip_scene,
    clip_text,
    eye_for,
    mesh_pose,
    metres,
    overview_eye,
)
from .text import model_text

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
    "Ellipsoids",
    "SampledLatent",
    "SpreadSeries",
    "ForecastLayout",
    "ForecastScene",
    "clip_scene",
    "forecast_scene",
    "spread_ellipsoids",
    "skeleton_extent",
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
    "clip_properties",
    "clip_text",
    "model_text",
    "OBSERVED",
    "RECONSTRUCTED",
    "FILLED",
    "FORECAST",
    "BAND",
    "GHOST",
    "SAMPLED",
    "OBSERVED_CENTRE",
    "MODEL_CENTRE",
]
