"""One call writes a headless ``.rrd`` recording of a scene: a clip's or a trained model's.

The scene comes computed (:mod:`mocap_gpdm.presentation`: :func:`~mocap_gpdm.presentation.clip_scene`,
:func:`~mocap_gpdm.presentation.model_scene`); this module only logs it. Entity tree
(lengths in metres, view coordinates of the file's up axis on ``world``):

* ``world/<name>``: a clip (:func:`~mocap_gpdm.viz.skeleton.log_clip`); for a model,
  ``world/observed``: its first training clip followed by its held-out frames;
  ``world/<name>/centre`` (the joints' centroid, not drawn) is the point its view follows;
* ``world/reconstructed``: the model's reconstruction of the training frames, cleared
  (:class:`rerun.Clear`) at the first forecast frame;
* ``world/forecast``: its mean prediction of the frames after the training window;
* ``world/model/centre``: the centroid of the reconstructed joints over the training frames,
  then of the forecast ones (not drawn): the point the model view follows;
* ``latent/...``: the latent trajectory, poses and uncertainty (:mod:`~mocap_gpdm.viz.latent`);
* ``metrics/mpjpe_mm/{reconstruction,forecast}``: the mean per-joint position error of every
  frame, root-relative, mm (:func:`~mocap_gpdm.presentation.frame_errors`, DESIGN.md §10);
* ``train/objective``: the training objective over the ``iteration`` timeline, and the
  same curve as a static bar chart (``train/objective_curve``) that shows on any timeline;
* ``settings``: a Markdown panel (a clip's description, or a model's forecast errors and settings).

A sampled forecast (:class:`~mocap_gpdm.presentation.ForecastScene`) has entities of its own
(``world/predicted``, ``world/samples/...``, ``latent/...``, ``metrics/...``), listed in
:mod:`~mocap_gpdm.viz.forecast`.

Static data (topology, colours, axes) is logged once; everything per frame goes in with
``send_columns``. A layout (:mod:`~mocap_gpdm.viz.blueprint`) built from the scene's
numbers is embedded. The file is written atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError
from ..presentation import MODEL_CENTRE, ClipScene, ForecastScene, ModelScene
from .blueprint import clip_blueprint, forecast_blueprint, model_blueprint, under
from .forecast import log_forecast
from .latent import log_latent
from .skeleton import log_centre, log_clip

__all__ = ["write_recording", "stream_recording"]


def _parts(scene, prefix: str):
    """The scene's world part, blueprint and text; a clear error for anything that is not a scene."""
    if scene is None:
        raise InputError("write_recording: give a clip scene or a model scene (mocap_gpdm.presentation.clip_scene, "
                         "model_scene)")  # fmt: skip
    if isinstance(scene, ClipScene):
        return scene, clip_blueprint(scene.name, scene.eye, prefix), scene.text
    if isinstance(scene, ModelScene):
        return scene.observed, model_blueprint(scene.layout, prefix), scene.text
    if isinstance(scene, ForecastScene):
        return scene.predicted, forecast_blueprint(scene.layout, prefix), scene.text
    raise InputError(
        f"write_recording: expected a ClipScene, a ModelScene or a ForecastScene, got {type(scene).__name__}; "
        "build one with mocap_gpdm.presentation.clip_scene, model_scene or forecast_scene"
    )


class _Below:
    """A recording stream that logs every entity below ``prefix`` (rerun's ``--entity-path-prefix``)."""

    def __init__(self, rec, prefix: str) -> None:
        self._rec, self._prefix = rec, prefix

    def log(self, entity: str, *args, **kwargs):
        return self._rec.log(under(self._prefix, entity), *args, **kwargs)

    def send_columns(self, entity: str, *args, **kwargs):
        return self._rec.send_columns(under(self._prefix, entity), *args, **kwargs)


def _log_scene(rec, scene, world, text: str, prefix: str) -> None:
    import rerun as rr

    if isinstance(scene, ClipScene) and scene.properties and not prefix.strip("/"):  # (not into another's recording)
        props = dict(scene.properties)
        rec.send_recording_name(Path(str(props.get("file", ""))).name or scene.name)
        rec.send_property("clip", rr.AnyValues(**props))
    rec = _Below(rec, prefix) if prefix.strip("/") else rec
    rec.log("world", getattr(rr.ViewCoordinates, world.view_coordinates), static=True)
    if isinstance(scene, ForecastScene):
        log_forecast(rec, scene)
    else:
        log_clip(rec, world)
    if isinstance(scene, ModelScene):
        _log_model(rec, scene)
    rec.log("settings", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


def write_recording(
    path: str | os.PathLike[str],
    scene: ClipScene | ModelScene | ForecastScene | None = None,
    *,
    application_id: str = "mocap_gpdm",
) -> Path:
    """Write a recording of ``scene``: a clip's, a trained model's or a sampled forecast's.

    Parameters
    ----------
    path : str or PathLike
        Output ``.rrd`` file (written atomically).
    scene : ClipScene or ModelScene
        :func:`~mocap_gpdm.presentation.clip_scene` of a clip, or
        :func:`~mocap_gpdm.presentation.model_scene` of a trained model (for a
        :class:`~mocap_gpdm.training.TrainingResult`: its ``scene()``), or
        :func:`~mocap_gpdm.presentation.forecast_scene` of a sampled forecast
        (:mod:`~mocap_gpdm.viz.forecast`).
    application_id : str
        rerun's application id (the blueprint files in ``viewers/`` are for ``mocap_gpdm``).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Without a scene, or for anything else than a scene (nothing is written).
    """
    _parts(scene, "")  # (nothing is written for what is not a scene)
    path = Path(path)
    with atomic_path(path) as tmp:
        _record(scene, lambda rec, blueprint: rec.save(str(tmp), default_blueprint=blueprint),
                application_id=application_id)  # fmt: skip
    return path


def stream_recording(
    scene: ClipScene | ModelScene | ForecastScene,
    *,
    application_id: str = "mocap_gpdm",
    recording_id: str | None = None,
    prefix: str = "",
) -> None:
    """Write a recording of ``scene`` to standard output, as a rerun data-loader does.

    ``recording_id``: the recording to add to (rerun's ``--recording-id``; default: a new
    one). ``prefix``: an entity path that every entity, and the blueprint's origins, go
    below (rerun's ``--entity-path-prefix``).
    """
    _record(scene, lambda rec, blueprint: rec.stdout(default_blueprint=blueprint), application_id=application_id,
            recording_id=recording_id, prefix=prefix)  # fmt: skip


def _record(scene, sink, *, application_id: str, recording_id: str | None = None, prefix: str = "",
            disconnect: bool = True):  # fmt: skip
    """Log ``scene`` into a new recording stream after ``sink(rec, blueprint)`` has set where it goes.

    Raises :class:`InputError` for anything that is not a scene, before the sink is set.
    Returns the stream (disconnected, flushed, unless ``disconnect=False``).
    """
    import rerun as rr

    world, blueprint, text = _parts(scene, prefix)
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    sink(rec, blueprint)
    _log_scene(rec, scene, world, text, prefix)
    rec.flush()
    if disconnect:
        rec.disconnect()
    return rec


def _log_model(rec, scene: ModelScene) -> None:
    import rerun as rr

    log_clip(rec, scene.reconstructed)
    if scene.forecast is not None:
        log_clip(rec, scene.forecast)
        # latest-at would keep showing the last reconstructed pose next to the forecast
        rec.send_columns(
            scene.reconstructed.entity,
            indexes=[rr.TimeColumn("frame", sequence=[scene.clear_frame])],
            columns=rr.Clear.columns(is_recursive=[True]),
        )
    log_centre(rec, MODEL_CENTRE, scene.model_centres, np.arange(len(scene.model_centres)))
    log_latent(rec, scene.latent)
    history = scene.objective
    if history.size:
        rec.send_columns(
            "train/objective",
            indexes=[rr.TimeColumn("iteration", sequence=np.arange(1, history.size + 1))],
            columns=rr.Scalars.columns(scalars=history),
        )
        rec.log("train/objective_curve", rr.BarChart(history), static=True)  # visible on every timeline
    for series in scene.errors:
        entity = f"metrics/mpjpe_mm/{series.label}"
        rec.log(entity, rr.SeriesLines(names=f"{series.label} MPJPE", colors=series.color), static=True)
        rec.send_columns(
            entity,
            indexes=[rr.TimeColumn("frame", sequence=series.frames)],
            columns=rr.Scalars.columns(scalars=series.mpjpe_mm),
        )
