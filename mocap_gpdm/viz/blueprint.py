"""The viewer layouts embedded in every recording (``viewers/README.md`` shows what each panel is).

* a clip: one 3-D view of the skeleton and a text panel;
* a trained model: the observed skeleton and the model's (reconstruction, then mean
  prediction) side by side, the latent space with its uncertainty, the per-frame errors,
  the training objective and the settings.

Each 3-D view of a skeleton follows an entity of its own contents, the one-point body
centre :data:`OBSERVED_CENTRE` or :data:`MODEL_CENTRE` (``world/<name>/centre`` for a clip,
see :func:`~mocap_gpdm.viz.skeleton.log_centre`), so that a walking body stays in view.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..model.latent import LatentSpace, make_latent

__all__ = [
    "clip_blueprint",
    "model_blueprint",
    "eye_for",
    "overview_eye",
    "OBSERVED_CENTRE",
    "MODEL_CENTRE",
    "MODEL_CONTENTS",
    "ERROR_VIEW_NAME",
]

#: The centre of the observed skeleton, tracked by the observed view (and the clip layout).
OBSERVED_CENTRE = "world/observed/centre"
#: The model's body centre: that of the reconstruction over the training frames, then of the forecast.
MODEL_CENTRE = "world/model/centre"
#: Contents of the model view.
MODEL_CONTENTS = ("+ world/reconstructed/**", "+ world/forecast/**", "+ world/model/**")
#: Title of the per-frame error plot.
ERROR_VIEW_NAME = "MPJPE per frame (mm, root-relative)"

_UP = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
#: Camera distance per metre of body size (the larger of height and horizontal extent). The
#: viewer's vertical field of view is 55°, so at 1.9 sizes a body fills about half the view's
#: height and a walking stride or a raised arm stays inside it.
_DISTANCE_PER_SIZE = 1.9


def eye_for(
    xyz: npt.ArrayLike,
    up_axis: str = "y",
    tracking_entity: str | None = None,
    target: npt.ArrayLike | None = None,
):
    """A camera on the first frame of joint positions ``xyz``, following ``tracking_entity``.

    Parameters
    ----------
    xyz : array_like, shape (frames, joints, 3)
        Joint positions in metres; only the first frame is used (NaN joints are ignored).
    up_axis : {"x", "y", "z"}
        The file's up axis.
    tracking_entity : str, optional
        Entity the camera follows (orbits around its centre as it moves), e.g.
        :data:`OBSERVED_CENTRE`. It must be in the view's contents.
    target : array_like, shape (3,), optional
        Where the camera looks on the first frame, metres (default: the centre of the
        body's bounding box). Give the tracked entity's first position, so that the view
        does not jump once the viewer starts following it.

    Returns
    -------
    rerun.blueprint.EyeControls3D
        An orbital eye from the front-side, a little above, at :data:`_DISTANCE_PER_SIZE`
        times the body's size (at least 2 m) from ``target``.
    """
    import rerun.blueprint as rrb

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
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital, position=position.tolist(), look_target=centre.tolist(), eye_up=up.tolist(),
        tracking_entity=tracking_entity,
    )  # fmt: skip


def overview_eye(points: npt.ArrayLike, up: npt.ArrayLike = (0.0, 0.0, 1.0)):
    """A fixed camera that has all of ``points`` (n, 3) in view, e.g. a latent trajectory and its prediction.

    It looks at the centre of their bounding box from 2.2 times its half diagonal (the
    viewer's vertical field of view is 55°, and a view is about as wide as it is high), from
    the front-side, a little above; ``up`` is the view's up direction (rerun's default: +z).
    """
    import rerun.blueprint as rrb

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
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=position.tolist(), look_target=centre.tolist(),
                             eye_up=up.tolist())  # fmt: skip


def _follow(entity: str):
    import rerun.blueprint as rrb

    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, tracking_entity=entity)


def _panels():
    import rerun.blueprint as rrb

    return [rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="collapsed", timeline="frame")]  # fmt: skip


def clip_blueprint(name: str = "observed", eye=None):
    """Blueprint of a recording of one clip logged under ``world/<name>``.

    ``eye``: :func:`eye_for` (default: an eye that follows ``world/<name>/centre``).
    """
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                name=name,
                origin="world",
                contents=["+ world/**"],
                eye_controls=eye if eye is not None else _follow(f"world/{name}/centre"),
            ),
            rrb.TextDocumentView(name="clip", origin="settings"),
            column_shares=[4, 1],
        ),
        *_panels(),
    )


def model_blueprint(
    latent: str | LatentSpace = "se3",
    observed_eye=None,
    model_eye=None,
    error_range: tuple[float, float] | None = None,
    latent_eye=None,
):
    """Blueprint of a recording of a trained model (entities of :func:`~mocap_gpdm.viz.write_recording`).

    Parameters
    ----------
    latent : str or LatentSpace
        The latent space, or its registered name; its ``view_name`` titles the latent view.
    observed_eye, model_eye : rerun.blueprint.EyeControls3D, optional
        Cameras of the observed and the model view (:func:`eye_for`); by default eyes that
        follow :data:`OBSERVED_CENTRE` and :data:`MODEL_CENTRE`.
    error_range : tuple of float, optional
        Fixes the y axis of the error plot (mm), so that the forecast's larger errors are in
        view from the start.
    latent_eye : rerun.blueprint.EyeControls3D, optional
        Camera of the latent view (:func:`overview_eye`; default: the viewer's).
    """
    import rerun.blueprint as rrb

    space = (make_latent(latent) if isinstance(latent, str) else latent).view_name
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(
                    name="observed",
                    origin="world",
                    contents=["+ world/observed/**"],
                    eye_controls=observed_eye if observed_eye is not None else _follow(OBSERVED_CENTRE),
                ),
                rrb.Spatial3DView(
                    name="model: reconstruction, then forecast",
                    origin="world",
                    contents=list(MODEL_CONTENTS),
                    eye_controls=model_eye if model_eye is not None else _follow(MODEL_CENTRE),
                ),
                rrb.Spatial3DView(name=space, origin="latent", contents=["+ latent/**"], eye_controls=latent_eye),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(
                    name=ERROR_VIEW_NAME,
                    origin="metrics",
                    axis_y=rrb.ScalarAxis(range=error_range) if error_range else None,
                ),
                rrb.BarChartView(name="training objective per iteration", origin="train/objective_curve"),
                rrb.TextDocumentView(name="settings", origin="settings"),
            ),
            row_shares=[3, 1],
        ),
        *_panels(),
    )
