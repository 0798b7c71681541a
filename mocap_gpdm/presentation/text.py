"""The settings panel of a recording: the report as Markdown, with the forecast-error table first."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: Names of the forecasting baselines in the settings table.
_BASELINE_TITLES = {"freeze": "freeze", "constant_velocity": "const. velocity",
                    "nearest_neighbour": "nearest nbr.", "mean": "mean pose"}  # fmt: skip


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
