"""The viewer layouts embedded in every recording (``viewers/README.md`` shows what each panel is).

* a clip: one 3-D view of the skeleton and a text panel;
* a trained model: the observed skeleton and the model's (reconstruction, then mean
  prediction) side by side, the latent space with its uncertainty, the per-frame errors,
  the training objective and the settings;
* a sampled forecast (``predict --samples``): the forecast skeleton with its 2σ band and a few
  samples beside the latent view of the sampled trajectories, the spread per frame (joints in
  metres, latent) and the panel.

Each 3-D view of a skeleton follows an entity of its own contents, the one-point body
centre :data:`~mocap_gpdm.presentation.OBSERVED_CENTRE` or
:data:`~mocap_gpdm.presentation.MODEL_CENTRE` (``world/<name>/centre`` for a clip, see
:func:`~mocap_gpdm.viz.skeleton.log_centre`), so that a walking body stays in view. The
cameras' numbers (:class:`~mocap_gpdm.presentation.Eye`) and the rest of a model's layout
(:class:`~mocap_gpdm.presentation.ModelLayout`) come computed; this module turns them into
rerun blueprints.
"""

from __future__ import annotations

from ..presentation import MODEL_CENTRE, OBSERVED_CENTRE, Eye, ForecastLayout, ModelLayout

__all__ = [
    "clip_blueprint",
    "model_blueprint",
    "forecast_blueprint",
    "eye_controls",
    "OBSERVED_CENTRE",
    "MODEL_CENTRE",
    "MODEL_CONTENTS",
    "ERROR_VIEW_NAME",
    "FORECAST_VIEW_NAME",
    "JOINT_SPREAD_VIEW_NAME",
    "LATENT_SPREAD_VIEW_NAME",
]

#: Contents of the model view.
MODEL_CONTENTS = ("+ world/reconstructed/**", "+ world/forecast/**", "+ world/model/**")
#: Title of the per-frame error plot.
ERROR_VIEW_NAME = "MPJPE per frame (mm, root-relative)"
#: Titles of a sampled forecast's skeleton view and spread plots.
FORECAST_VIEW_NAME = "forecast, 2σ band of the samples, a few samples"
JOINT_SPREAD_VIEW_NAME = "joint 2σ per frame (m)"
LATENT_SPREAD_VIEW_NAME = "latent 2σ per frame"


def under(prefix: str, path: str) -> str:
    """``path`` below the entity ``prefix`` (``""``: the path itself), e.g. ``under("/walk", "world")``."""
    prefix = prefix.strip("/")
    return f"{prefix}/{path}" if prefix else path


def _contents(prefix: str, *expressions: str) -> list[str]:
    """Query expressions ``"+ PATH/**"`` with their paths below ``prefix``."""
    return [f"{e[:2]}{under(prefix, e[2:])}" for e in expressions]


def eye_controls(eye: Eye | None, prefix: str = ""):
    """An :class:`~mocap_gpdm.presentation.Eye` as rerun's orbital ``EyeControls3D`` (None: the viewer's)."""
    import rerun.blueprint as rrb

    if eye is None:
        return None
    numbers = {"position": eye.position, "look_target": eye.look_target, "eye_up": eye.up}
    numbers = {k: v.tolist() for k, v in numbers.items() if v is not None}
    tracking = under(prefix, eye.tracking_entity) if eye.tracking_entity else eye.tracking_entity
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, tracking_entity=tracking, **numbers)


def _panels():
    import rerun.blueprint as rrb

    return [rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="collapsed", timeline="frame")]  # fmt: skip


def clip_blueprint(name: str = "observed", eye: Eye | None = None, prefix: str = ""):
    """Blueprint of a recording of one clip logged under ``world/<name>``.

    ``eye``: the camera (:attr:`ClipScene.eye <mocap_gpdm.presentation.ClipScene>`; default:
    one that only follows ``world/<name>/centre``). ``prefix``: the entity path every
    entity was logged below (rerun's ``--entity-path-prefix``); origins follow it.
    """
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                name=name,
                origin=under(prefix, "world"),
                contents=_contents(prefix, "+ world/**"),
                eye_controls=eye_controls(eye if eye is not None else Eye(f"world/{name}/centre"), prefix),
            ),
            rrb.TextDocumentView(name="clip", origin=under(prefix, "settings")),
            column_shares=[4, 1],
        ),
        *_panels(),
    )


def model_blueprint(layout: ModelLayout, prefix: str = ""):
    """Blueprint of a recording of a trained model (entities of :func:`~mocap_gpdm.viz.write_recording`).

    ``layout``: :attr:`ModelScene.layout <mocap_gpdm.presentation.ModelScene>`, or
    :func:`~mocap_gpdm.presentation.model_layout` of a latent space for a layout without a
    recording's numbers. Its ``latent_view`` titles the latent view, its eyes are the
    cameras (the skeleton views' follow their body centres), and its ``error_range`` (mm)
    fixes the y axis of the error plot, so that the forecast's larger errors are in view
    from the start. ``prefix``: as for :func:`clip_blueprint`.
    """
    import rerun.blueprint as rrb

    error_range = layout.error_range
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(
                    name="observed",
                    origin=under(prefix, "world"),
                    contents=_contents(prefix, "+ world/observed/**"),
                    eye_controls=eye_controls(layout.observed_eye, prefix),
                ),
                rrb.Spatial3DView(
                    name="model: reconstruction, then forecast",
                    origin=under(prefix, "world"),
                    contents=_contents(prefix, *MODEL_CONTENTS),
                    eye_controls=eye_controls(layout.model_eye, prefix),
                ),
                rrb.Spatial3DView(
                    name=layout.latent_view,
                    origin=under(prefix, "latent"),
                    contents=_contents(prefix, "+ latent/**"),
                    eye_controls=eye_controls(layout.latent_eye, prefix),
                ),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(
                    name=ERROR_VIEW_NAME,
                    origin=under(prefix, "metrics"),
                    axis_y=rrb.ScalarAxis(range=error_range) if error_range else None,
                ),
                rrb.BarChartView(
                    name="training objective per iteration", origin=under(prefix, "train/objective_curve")
                ),
                rrb.TextDocumentView(name="settings", origin=under(prefix, "settings")),
            ),
            row_shares=[3, 1],
        ),
        *_panels(),
    )


def forecast_blueprint(layout: ForecastLayout, prefix: str = ""):
    """Blueprint of a recording of a sampled forecast (:func:`~mocap_gpdm.viz.forecast.log_forecast`).

    ``layout``: :attr:`ForecastScene.layout <mocap_gpdm.presentation.ForecastScene>`; the
    skeleton view follows ``world/predicted/centre``. ``prefix``: as for :func:`clip_blueprint`.
    """
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(
                    name=FORECAST_VIEW_NAME,
                    origin=under(prefix, "world"),
                    contents=_contents(prefix, "+ world/**"),
                    eye_controls=eye_controls(layout.skeleton_eye, prefix),
                ),
                rrb.Spatial3DView(
                    name=layout.latent_view,
                    origin=under(prefix, "latent"),
                    contents=_contents(prefix, "+ latent/**"),
                    eye_controls=eye_controls(layout.latent_eye, prefix),
                ),
                column_shares=[3, 2],
            ),
            rrb.Horizontal(
                # legends bottom right: the spread starts small (bottom left) and grows
                rrb.TimeSeriesView(
                    name=JOINT_SPREAD_VIEW_NAME,
                    origin=under(prefix, "metrics/joint_2sigma_m"),
                    plot_legend=rrb.PlotLegend(corner=rrb.components.Corner2D.RightBottom),
                ),
                rrb.TimeSeriesView(
                    name=LATENT_SPREAD_VIEW_NAME,
                    origin=under(prefix, "metrics/latent_2sigma"),
                    plot_legend=rrb.PlotLegend(corner=rrb.components.Corner2D.RightBottom),
                ),
                rrb.TextDocumentView(name="settings", origin=under(prefix, "settings")),
                column_shares=[2, 2, 3],
            ),
            row_shares=[3, 1],
        ),
        *_panels(),
    )
