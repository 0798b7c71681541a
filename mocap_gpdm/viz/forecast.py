"""Logging a sampled forecast (:class:`~mocap_gpdm.presentation.ForecastScene`).

Entities (``world`` in metres, ``latent`` in latent units; frames from 0, the first forecast frame):

* ``world/predicted/...``: the forecast skeleton (:func:`~mocap_gpdm.viz.skeleton.log_clip`),
  ``world/predicted/centre`` the point the skeleton view follows;
* ``world/observed/...``: the clip's own frames, where it has them (thin, grey);
* ``world/samples/ghost_<i>/...``: a few of the samples, thin;
* ``world/samples/band``: :class:`rerun.Ellipsoids3D` per frame, every joint's 2σ ellipsoid
  over the samples along its principal axes, translucent, each half size capped at a
  fraction of the skeleton's size;
* ``world/samples/band_label``: one undrawn point per frame above the band, labelled with the
  largest joint 2σ and, where some were capped, at what and on how many joints;
* ``latent/trajectory``, ``latent/context``, ``latent/forecast``, ``latent/samples``: static
  line strips of the learned states, the context's, the forecast's and the samples' (thin, in
  screen points; each up to where it leaves a box around the learned trajectory);
* ``latent/state``, ``latent/sample_states``: points at each frame's forecast and sampled
  states (the samples' while they are in that box);
* ``latent/spread``: the 2σ ellipsoid of the samples' states per frame, capped at a fraction
  of the learned trajectory's extent; ``latent/spread_label`` an undrawn point at its centre
  on the frames where it was clipped, labelled with its true 2σ (opaque: the band is not);
* ``metrics/joint_2sigma_m/...``, ``metrics/latent_2sigma/...``: the spread per frame;
* ``settings``: the panel (written by :func:`~mocap_gpdm.viz.write_recording`).

Everything is computed by :func:`~mocap_gpdm.presentation.forecast_scene`; this module only
logs it: static styles once, per-frame data with ``send_columns``.
"""

from __future__ import annotations

import numpy as np

from ..geometry import quaternion_xyzw_from_wxyz
from ..presentation import BAND, FORECAST, SAMPLED, Ellipsoids, ForecastScene, SampledLatent
from .skeleton import log_clip

__all__ = ["log_forecast"]

_CONTEXT = (235, 235, 235)
_TRAJECTORY = (150, 150, 150)


def log_forecast(rec, scene: ForecastScene) -> None:
    """Log ``scene`` (see the module docstring), except ``world``'s view coordinates and the panel.

    Parameters
    ----------
    rec : rerun.RecordingStream
    scene : ForecastScene
    """
    import rerun as rr

    for part in (scene.observed, *scene.ghosts, scene.predicted):
        if part is not None:
            log_clip(rec, part)
    frames = scene.predicted.frames
    _log_ellipsoids(rec, "world/samples/band", scene.band, frames, BAND, fill_mode="solid")
    rec.log("world/samples/band_label", rr.Points3D.from_fields(radii=0.0, colors=BAND[:3]), static=True)
    rec.send_columns(
        "world/samples/band_label",
        indexes=[rr.TimeColumn("frame", sequence=frames)],
        columns=[
            *rr.Points3D.columns(positions=scene.band_label_positions.astype(np.float32)),
            *rr.Points3D.columns(labels=list(scene.band_labels)),
        ],
    )
    _log_latent(rec, scene.latent)
    for series in scene.spreads:
        entity = f"metrics/{series.entity}"
        rec.log(entity, rr.SeriesLines(names=series.name, colors=series.color), static=True)
        rec.send_columns(
            entity,
            indexes=[rr.TimeColumn("frame", sequence=series.frames)],
            columns=rr.Scalars.columns(scalars=series.values),
        )


def _log_ellipsoids(rec, entity: str, e: Ellipsoids, frames: np.ndarray, color, *, fill_mode: str,
                    labels: list[str] | None = None) -> None:  # fmt: skip
    """Ellipsoids of shape (frames, ...) under ``entity``, one row per frame; ``labels`` one per clipped frame."""
    import rerun as rr

    n = len(frames)
    per_frame = int(np.prod(e.centres.shape[1:-1], dtype=np.int64))
    rec.log(entity, rr.Ellipsoids3D.from_fields(colors=color, fill_mode=fill_mode, line_radii=0.0), static=True)
    columns = rr.Ellipsoids3D.columns(
        centers=e.centres.reshape(-1, 3).astype(np.float32),
        half_sizes=e.half_sizes.reshape(-1, 3).astype(np.float32),
        quaternions=quaternion_xyzw_from_wxyz(e.rotations.reshape(-1, 4)).astype(np.float32),
    ).partition([per_frame] * n)
    columns = list(columns)
    if labels is not None:
        columns += rr.Ellipsoids3D.columns(labels=labels).partition(e.clipped.reshape(n).astype(np.int64))
    rec.send_columns(entity, indexes=[rr.TimeColumn("frame", sequence=frames)], columns=columns)


def _log_latent(rec, lat: SampledLatent) -> None:
    import rerun as rr

    r = lat.line_radius
    f32 = np.float32
    rec.log("latent/trajectory", rr.LineStrips3D([s.astype(f32) for s in lat.trajectories], radii=r,
                                                 colors=_TRAJECTORY), static=True)  # fmt: skip
    rec.log("latent/context", rr.LineStrips3D([lat.context.astype(f32)], radii=1.5 * r, colors=_CONTEXT), static=True)
    thin = rr.components.Radius.ui_points(0.75)  # in screen points: no thicker where a sample nears the camera
    rec.log("latent/samples", rr.LineStrips3D([s.astype(f32) for s in lat.samples], radii=thin, colors=SAMPLED),
            static=True)  # fmt: skip
    rec.log("latent/forecast", rr.LineStrips3D([lat.forecast.astype(f32)], radii=2 * r, colors=FORECAST),
            static=True)  # fmt: skip
    frames = rr.TimeColumn("frame", sequence=lat.frames)
    n = len(lat.frames)
    rec.log("latent/state", rr.Points3D.from_fields(radii=4 * r, colors=FORECAST), static=True)
    rec.send_columns("latent/state", indexes=[frames],
                     columns=rr.Points3D.columns(positions=lat.states.astype(f32)).partition([1] * n))  # fmt: skip
    rec.log("latent/sample_states", rr.Points3D.from_fields(radii=rr.components.Radius.ui_points(2.0),
                                                            colors=SAMPLED), static=True)  # fmt: skip
    rec.send_columns(
        "latent/sample_states",
        indexes=[frames],
        columns=rr.Points3D.columns(positions=lat.sample_states.astype(f32)).partition(lat.sample_counts),
    )
    _log_ellipsoids(rec, "latent/spread", lat.spread, lat.frames, BAND, fill_mode="solid")
    # the labels of clipped frames in the band's colour, opaque (the band itself is translucent)
    clipped = lat.spread.clipped.reshape(n)
    rec.log("latent/spread_label", rr.Points3D.from_fields(radii=0.0, colors=BAND[:3]), static=True)
    if np.any(clipped):
        rec.send_columns(
            "latent/spread_label",
            indexes=[rr.TimeColumn("frame", sequence=lat.frames[clipped])],
            columns=[
                *rr.Points3D.columns(positions=lat.spread.centres.reshape(n, 3)[clipped].astype(f32)),
                *rr.Points3D.columns(labels=list(lat.labels)),
            ],
        )
