"""Logging the latent space of a GPDM (:class:`~mocap_gpdm.presentation.LatentScene`).

Entities (all under ``latent``, in latent units; the latent unit is the observation
kernel's length scale):

* ``latent/trajectory``: static line strips of the learned states, one per sequence;
* ``latent/prediction``: static line strip of the mean prediction after the training window;
* ``latent/inducing``: static points, the observation GP's inducing inputs of a sparse model
  (drawn where :meth:`~mocap_gpdm.model.latent.LatentSpace.display` puts a state);
* ``latent/pose``: the frame of the state at every frame (learned, then predicted): three
  :class:`rerun.Arrows3D`, its rotated x (red), y (green) and z (blue) axes;
* ``latent/uncertainty/translation``: :class:`rerun.Ellipsoids3D` per frame, the 2σ ball of
  the dynamics GP's prediction of the next position, drawn no larger than a cap (a
  fraction of the learned trajectory's extent), so that the trajectory stays visible when
  the variance of a long forecast grows; a clipped ball is labelled with its true 2σ;
* ``latent/uncertainty/rotation``: per frame, samples of the projected Gaussian of the next
  rotation (so3, se3; seed eqs. 6, 20) drawn as the tips of the rotated frame axes
  (red x, green y, blue z) around the predicted next position.

Everything is computed by :func:`~mocap_gpdm.presentation.latent_scene` (where a state
sits and how it is turned is the latent space's to say, through
:meth:`~mocap_gpdm.model.latent.LatentSpace.display`); this module only logs it. Parts
the scene does not have (a band, rotation samples, a prediction) are not logged.
"""

from __future__ import annotations

import numpy as np

from ..presentation import LatentScene

__all__ = ["log_latent"]

_AXIS_COLORS = np.array([[230, 60, 60], [60, 200, 60], [60, 110, 240]], dtype=np.uint8)
_PREDICTION = (255, 150, 40)
_INDUCING = (70, 210, 220)


def log_latent(rec, scene: LatentScene) -> None:
    """Log the latent ``scene`` (see the module docstring).

    Parameters
    ----------
    rec : rerun.RecordingStream
    scene : LatentScene
    """
    import rerun as rr

    strips = [s.astype(np.float32) for s in scene.trajectories]
    rec.log("latent/trajectory", rr.LineStrips3D(strips, radii=0.004, colors=(150, 150, 150)), static=True)
    n = len(scene.frames)
    frames = rr.TimeColumn("frame", sequence=scene.frames)
    if scene.prediction is not None:
        strip = scene.prediction.astype(np.float32)
        rec.log("latent/prediction", rr.LineStrips3D([strip], radii=0.006, colors=_PREDICTION), static=True)
    if scene.inducing is not None:
        rec.log("latent/inducing", rr.Points3D(scene.inducing.astype(np.float32), colors=_INDUCING,
                                               radii=rr.components.Radius.ui_points(4.0)), static=True)  # fmt: skip
    origins = np.repeat(scene.positions[:, None, :], 3, axis=1)  # one arrow per axis
    rec.log("latent/pose", rr.Arrows3D.from_fields(colors=_AXIS_COLORS, radii=0.004), static=True)
    rec.send_columns(
        "latent/pose",
        indexes=[frames],
        columns=rr.Arrows3D.columns(
            vectors=scene.axes.reshape(-1, 3).astype(np.float32), origins=origins.reshape(-1, 3).astype(np.float32)
        ).partition([3] * n),
    )
    band = scene.band
    if band is not None:
        rec.log("latent/uncertainty/translation", rr.Ellipsoids3D.from_fields(colors=_PREDICTION), static=True)
        half_sizes = np.repeat(band.drawn_radii[:, None], 3, axis=1)
        rec.send_columns(
            "latent/uncertainty/translation",
            indexes=[frames],
            columns=[
                *rr.Ellipsoids3D.columns(
                    centers=scene.next_positions.astype(np.float32), half_sizes=half_sizes.astype(np.float32)
                ),
                *rr.Ellipsoids3D.columns(labels=list(band.labels)).partition(band.clipped.astype(np.int64)),
            ],
        )
    tips = scene.rotation_tips
    if tips is not None:
        colors = np.tile(_AXIS_COLORS, (tips.shape[1] // 3, 1))  # x, y, z of every sample
        rec.log("latent/uncertainty/rotation", rr.Points3D.from_fields(radii=0.004, colors=colors), static=True)
        rec.send_columns(
            "latent/uncertainty/rotation",
            indexes=[frames],
            columns=rr.Points3D.columns(positions=tips.reshape(-1, 3).astype(np.float32)).partition(
                [tips.shape[1]] * n
            ),
        )
