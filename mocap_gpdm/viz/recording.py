"""One call writes a headless ``.rrd`` recording of a clip, a trained model, or both.

Entity tree (lengths in metres, view coordinates of the file's up axis on ``world``):

* ``world/observed``: the clip (:func:`~mocap_gpdm.viz.skeleton.log_clip`): for a model,
  its first training clip followed by its held-out frames; ``world/observed/centre`` (the
  joints' centroid, not drawn) is the point its view follows;
* ``world/reconstructed``: the model's reconstruction of the training frames, cleared
  (:class:`rerun.Clear`) at the first forecast frame;
* ``world/forecast``: its mean prediction of the frames after the training window;
* ``world/model/centre``: the centroid of the reconstructed joints over the training frames,
  then of the forecast ones (not drawn): the point the model view follows;
* ``latent/...``: the latent trajectory, poses and uncertainty (:mod:`~mocap_gpdm.viz.latent`);
* ``metrics/mpjpe_mm/{reconstruction,forecast}``: the mean per-joint position error of every
  frame, root-relative, mm (:func:`~mocap_gpdm.predictions.mpjpe_per_frame`, DESIGN.md §10);
* ``train/objective``: the training objective over the ``iteration`` timeline, and the
  same curve as a static bar chart (``train/objective_curve``) that shows on any timeline;
* ``settings``: a Markdown panel with the forecast errors of ``report.json`` and the settings.

Static data (topology, colours, axes) is logged once; everything per frame goes in with
``send_columns``. A layout (:mod:`~mocap_gpdm.viz.blueprint`) is embedded. The file is
written atomically.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError
from ..io.skeleton import Clip
from ..predictions import mpjpe_per_frame
from .blueprint import MODEL_CENTRE, OBSERVED_CENTRE, clip_blueprint, eye_for, model_blueprint, overview_eye
from .latent import latent_frames, latent_states, log_latent
from .skeleton import body_centres, log_centre, log_clip, metres

if TYPE_CHECKING:
    from ..training import TrainingResult

__all__ = ["write_recording"]

_VIEW = {"y": "RIGHT_HAND_Y_UP", "z": "RIGHT_HAND_Z_UP", "x": "RIGHT_HAND_X_UP"}
OBSERVED, RECONSTRUCTED, FORECAST = (200, 200, 200), (80, 160, 255), (255, 150, 40)
#: Names of the forecasting baselines in the settings table.
_BASELINE_TITLES = {"freeze": "freeze", "constant_velocity": "const. velocity",
                    "nearest_neighbour": "nearest nbr.", "mean": "mean pose"}  # fmt: skip


def write_recording(
    path: str | os.PathLike[str],
    clip: Clip | None = None,
    result: TrainingResult | None = None,
    *,
    name: str = "observed",
    text: str | None = None,
    application_id: str = "mocap_gpdm",
) -> Path:
    """Write a recording of ``clip``, of a trained model (``result``), or of both.

    Parameters
    ----------
    path : str or PathLike
        Output ``.rrd`` file (written atomically).
    clip : Clip, optional
        A clip to show (``world/<name>``); with ``result``, it replaces the observed clip.
    result : TrainingResult, optional
        A trained model with its clips (:func:`~mocap_gpdm.training.train_on_clips` or
        :func:`~mocap_gpdm.training.result_from_model_file`).
    name : str
        Entity name of a clip logged without a model.
    text : str, optional
        Markdown for the ``settings`` panel (default: a description of the clip or model).

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        Without a clip and a model, or for a clip without frames (nothing is written).
    """
    import rerun as rr

    if clip is None and result is None:
        raise InputError("write_recording: give a clip, a trained model (result), or both")
    if clip is not None and clip.n_frames == 0:
        raise InputError(f"{clip.source or 'clip'}: the clip has no frames, so there is nothing to record")
    path = Path(path)
    observed = clip if clip is not None else _observed_clip(result)
    skeleton = observed.skeleton
    if result is None:
        centre = f"world/{name}/centre"
        blueprint, text = clip_blueprint(name, _eye(observed, centre)), text or _clip_text(observed)
        errors: dict[str, tuple[int, np.ndarray]] = {}
        states = None
    else:
        n_ahead = result.forecast.n_frames if result.forecast is not None else 0
        states = latent_states(result.model, result.reconstructed.n_frames, n_ahead)
        in_view = np.concatenate([latent_frames(result.model)[0], latent_frames(result.model, states[0])[0]])
        errors = _frame_errors(result, observed)
        top = max((float(np.max(e)) for _, e in errors.values() if e.size), default=0.0)
        error_range = (0.0, 1.1 * top) if np.isfinite(top) and top > 0 else None
        blueprint = model_blueprint(
            result.model.latent, observed_eye=_eye(observed, OBSERVED_CENTRE),
            model_eye=_eye(result.reconstructed, MODEL_CENTRE), error_range=error_range,
            latent_eye=overview_eye(in_view),
        )  # fmt: skip
        text = text or _model_text(result.report)
    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(application_id)
        rec.save(str(tmp), default_blueprint=blueprint)
        rec.log("world", getattr(rr.ViewCoordinates, _VIEW.get(skeleton.up_axis, "RIGHT_HAND_Y_UP")), static=True)
        log_clip(rec, f"world/{name if result is None else 'observed'}", observed, color=OBSERVED)
        if result is not None:
            _log_model(rec, result, errors, states)
        rec.log("settings", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
        rec.flush()
        rec.disconnect()
    return path


def _eye(clip: Clip, tracking_entity: str):
    """A camera on the first frame of ``clip`` that follows ``tracking_entity`` (its body centre)."""
    first = metres(clip.subsample(1, 0, 1))
    return eye_for(first, clip.skeleton.up_axis, tracking_entity, target=body_centres(first)[0])


def _observed_clip(result: TrainingResult) -> Clip:
    train, held = result.train_clips[0], result.heldout_clips[0] if result.heldout_clips else None
    if held is None:
        return train
    return Clip(train.skeleton, np.concatenate([train.values, held.values]), train.frame_time, train.source)


def _frame_errors(result: TrainingResult, observed: Clip) -> dict[str, tuple[int, np.ndarray]]:
    """MPJPE (mm, root-relative, DESIGN.md §10) of every frame of the reconstruction and the forecast.

    Returns ``{label: (first frame, errors of shape (frames,))}``, without the parts whose
    observed frames are not there (a model file stores no held-out frames).
    """
    sk = observed.skeleton
    if sk.joint_names != result.reconstructed.skeleton.joint_names or sk.n_joints < 2:
        return {}
    out = {}
    n_train = result.reconstructed.n_frames
    for label, part, first in (("reconstruction", result.reconstructed, 0), ("forecast", result.forecast, n_train)):
        if part is None or part.n_frames == 0 or first + part.n_frames > observed.n_frames:
            continue
        out[label] = (first, mpjpe_per_frame(part, observed.subsample(1, first, first + part.n_frames)))
    return out


def _log_model(rec, result: TrainingResult, errors: dict[str, tuple[int, np.ndarray]], states) -> None:
    import rerun as rr

    n_train = result.reconstructed.n_frames
    xyz = log_clip(rec, "world/reconstructed", result.reconstructed, color=RECONSTRUCTED, centre=False)
    centres = [body_centres(xyz)]
    n_forecast = 0
    if result.forecast is not None and result.forecast.n_frames:
        n_forecast = result.forecast.n_frames
        xyz = log_clip(rec, "world/forecast", result.forecast, first_frame=n_train, color=FORECAST, centre=False)
        centres.append(body_centres(xyz))
        # latest-at would keep showing the last reconstructed pose next to the forecast
        rec.send_columns(
            "world/reconstructed",
            indexes=[rr.TimeColumn("frame", sequence=[n_train])],
            columns=rr.Clear.columns(is_recursive=[True]),
        )
    log_centre(rec, MODEL_CENTRE, np.concatenate(centres))
    log_latent(rec, result.model, rows=n_train, n_forecast=n_forecast, states=states)
    history = np.asarray(result.model.report_.history, dtype=np.float64)
    if history.size:
        rec.send_columns(
            "train/objective",
            indexes=[rr.TimeColumn("iteration", sequence=np.arange(1, history.size + 1))],
            columns=rr.Scalars.columns(scalars=history),
        )
        rec.log("train/objective_curve", rr.BarChart(history), static=True)  # visible on every timeline
    colors = {"reconstruction": RECONSTRUCTED, "forecast": FORECAST}
    for label, (first, err) in errors.items():
        entity = f"metrics/mpjpe_mm/{label}"
        rec.log(entity, rr.SeriesLines(names=f"{label} MPJPE", colors=colors[label]), static=True)
        rec.send_columns(
            entity,
            indexes=[rr.TimeColumn("frame", sequence=first + np.arange(err.size))],
            columns=rr.Scalars.columns(scalars=err),
        )


def _clip_text(clip: Clip) -> str:
    sk = clip.skeleton
    return (
        f"# {Path(clip.source).name if clip.source else 'clip'}\n\n"
        f"- **frames**: {clip.n_frames} at {clip.frame_rate:g} Hz ({clip.n_frames * clip.frame_time:.2f} s)\n"
        f"- **joints**: {sk.n_joints}\n- **up axis**: {sk.up_axis}\n"
        f"- **unit**: {sk.metres_per_unit:g} m per file unit (shown in metres)\n"
    )


def _model_text(report: Mapping[str, Any]) -> str:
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


def _forecast_table(rows: list[Mapping[str, Any]]) -> list[str]:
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
