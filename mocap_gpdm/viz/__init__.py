"""Rerun recordings (the only package that imports rerun) and trimesh exports, of computed scenes.

rerun's examples compute first and log arrays only; so does this package. The scenes come
from :mod:`mocap_gpdm.presentation` (:func:`~mocap_gpdm.presentation.clip_scene`,
:func:`~mocap_gpdm.presentation.model_scene`, :func:`~mocap_gpdm.presentation.mesh_pose`),
which runs the kinematics, the model and the errors; the modules here only log them.
:func:`write_recording` writes a scene to an ``.rrd`` with an embedded layout;
:func:`~mocap_gpdm.viz.skeleton.log_clip`, :func:`~mocap_gpdm.viz.latent.log_latent` and
:func:`~mocap_gpdm.viz.forecast.log_forecast` log the parts into a recording stream of your own;
:func:`export_glb` writes a pose as a mesh; :func:`show` puts a clip, a model or a recording
in a Jupyter notebook cell (:mod:`~mocap_gpdm.viz.notebook`).
"""

from .blueprint import clip_blueprint, forecast_blueprint, model_blueprint
from .forecast import log_forecast
from .latent import log_latent
from .meshes import export_glb, skeleton_mesh
from .notebook import WebView, show
from .recording import stream_recording, write_recording
from .skeleton import log_centre, log_clip

__all__ = [
    "write_recording",
    "stream_recording",
    "show",
    "WebView",
    "log_clip",
    "log_centre",
    "log_latent",
    "log_forecast",
    "clip_blueprint",
    "model_blueprint",
    "forecast_blueprint",
    "skeleton_mesh",
    "export_glb",
]
