"""Forecasting benchmark of DESIGN.md §10: GPDMs against four baselines on real walks.

Tasks (one model per task, clip or fold, model spec and seed):

* **continue** (a): train on the first 80 % of a clip (``holdout=0.2``) and forecast from
  origins inside the held-out 20 % (the context may reach back into the training frames).
  Clips: CMU 07_01 in Wang's setting (frames 0:260, every 2nd: 60 Hz), CMU 02_01 (every
  2nd), the demo clip (``mocap_gpdm.io.demo_clip_path()``: all 316 frames of 07_01, every
  2nd), CMU 131_01 "start walk stop" (``bvh/cmu_131_01_walk.bvh``, 994 frames: every 4th,
  30 Hz) and the six Xia walks of ``bvh/xia`` (120 Hz: every 4th, 30 Hz, to keep the fits small).
* **new** (b): a clip the model never saw, of the same skeleton: CMU 07_02 from a model of
  07_01 (Wang's setting, all 130 frames), and leave-one-out over the six Xia walks (train on
  five, forecast the sixth; all six folds).

Every forecast starts at an origin K (a frame of the un-thinned test clip) with the
``--context`` seconds before it as the only information about the test clip
(``mocap_gpdm.training.forecast_from_clip``, the semantics of ``mocap-gpdm predict --from``,
DESIGN.md §6). Per test clip and horizon, up to ``--max-origins`` origins spread evenly over
the thinned frames where the context and the horizon fit (and, for *continue*, inside the
held-out tail); a horizon that fits nowhere is n/a. By default (``--origins shared``) the
horizons are placed from the longest down and, once one has all its origins, the shorter
ones reuse them: every horizon keeps its count, and a fit forecasts from about five origins
instead of up to seventeen (inferring the context's latent states is the costly part of a
forecast). Every model and baseline sees the same origins. The baselines (freeze, constant velocity, nearest neighbour on root-relative joint
positions over the context, mean training pose) come with every forecast; they need no seed.

Errors (DESIGN.md §10): MPJPE in mm (root-relative, root excluded) averaged over forecast
frames 1..h, horizons 0.1, 0.25, 0.5 and 1 s (``round(h / (every·Δt))`` frames); the root
trajectory error in mm (distance of predicted and true root positions, both relative to the
root at the last context frame, averaged over frames 1..h). Mean ± sd over origins and
seeds, and the sd over seeds of the per-seed mean (with its ratio to the mean).

Models: ``--models`` takes comma-separated specs ``latent[:kernel][+option[=value]...]``,
e.g. ``se3``, ``euclidean``, ``so3``, ``se3:mag``, ``se3+order=2``, ``se3+balanced``,
``se3:mag+order=2+features=quaternion``; the options go to
``mocap_gpdm.training.train_on_clips`` as keyword arguments (ints, floats and
true/false are converted; a bare flag is True).

Writes ``results.json`` (every fit and every cell, the aggregated rows, the command and the
machine) and ``results.md`` (the tables) into ``--out``, atomically after every fit;
``--resume`` keeps the fits of an earlier run with the same settings (keyed on task,
test clip or fold, model spec and seed).

Examples::

    python scripts/evaluate_gpdm.py --quick                     # smoke run, ~1 min
    python scripts/evaluate_gpdm.py --jobs 2 --out data/results/gpdm
    python scripts/evaluate_gpdm.py --experiments new/07_02 --models se3,se3+order=2 --seeds 3
"""

from __future__ import annotations

import argparse
import hashlib
import inspect
import json
import math
import multiprocessing
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gpdm.atomic import atomic_write_text
from mocap_gpdm.errors import InputError
from mocap_gpdm.executors import check_scheduler, run_jobs
from mocap_gpdm.io import demo_clip_path, load_clip
from mocap_gpdm.kinematics import joint_positions
from mocap_gpdm.predictions import mpjpe_per_frame
from mocap_gpdm.training import SEED_SPREAD, forecast_from_clip, train_on_clips

#: forecast horizons (s) of the tables
HORIZONS = (0.1, 0.25, 0.5, 1.0)
CONTEXT_SECONDS = 0.25
MAX_ORIGINS = 5
HOLDOUT = 0.2
DEFAULT_MODELS = ("se3", "euclidean")
BASELINES = ("freeze", "constant_velocity", "nearest_neighbour", "mean")
REPLAY = "nearest_neighbour"
#: arguments of train_on_clips that the script sets itself (not model options)
SCRIPT_ARGUMENTS = {"clips", "latent", "kernel", "every", "holdout", "iters", "seed", "callback", "checkpoint"}
DEMO = "<demo>"  # path placeholder: mocap_gpdm.io.demo_clip_path()
XIA = ("depressed_13_000", "depressed_18_000", "neutral_16_000", "sexy_01_000", "sexy_01_001", "strutting_01_000")


@dataclass(frozen=True)
class ClipSource:
    """A clip of the benchmark: file below ``--data`` (or the demo clip), frames kept, thinning."""

    path: str
    start: int = 0
    stop: int | None = None
    every: int = 2
    note: str = ""


CLIPS: dict[str, ClipSource] = {
    "07_01": ClipSource("asfamc/07_01.amc", 0, 260, 2, "Wang's setting: frames 0:260, 60 Hz"),
    "07_02": ClipSource("asfamc/07_02.amc", 0, None, 2, "60 Hz"),
    "02_01": ClipSource("asfamc/02_01.amc", 0, None, 2, "60 Hz"),
    "demo": ClipSource(DEMO, 0, None, 2, "the package's demo clip: 07_01, all 316 frames, 60 Hz"),
    "131_01": ClipSource("bvh/cmu_131_01_walk.bvh", 0, None, 4, "start, walk, stop; 994 frames, 30 Hz"),
    **{f"xia/{n}": ClipSource(f"bvh/xia/{n}.bvh", 0, None, 4, "30 Hz") for n in XIA},
}
CONTINUE_CLIPS = ("07_01", "02_01", "demo", "131_01", *(f"xia/{n}" for n in XIA))
LOO_GROUP = "xia (leave-one-out)"


@dataclass(frozen=True)
class Experiment:
    """One training set and one test clip: a task's row (or, for leave-one-out, a fold of it)."""

    name: str  # unique, e.g. "continue/07_01", "new/xia-loo/neutral_16_000"
    task: str  # "continue" | "new"
    test: str  # clip name of CLIPS
    train: tuple[str, ...]
    holdout: float
    every: int
    group: str  # the row of the tables: the test clip, or LOO_GROUP for the folds

    def definition(self) -> dict[str, Any]:
        """What the fit depends on besides the model and seed (compared on --resume), as JSON values."""
        return json.loads(
            json.dumps({**asdict(self), "clips": {c: asdict(CLIPS[c]) for c in (*self.train, self.test)}})
        )


def all_experiments() -> list[Experiment]:
    out = [Experiment(f"continue/{c}", "continue", c, (c,), HOLDOUT, CLIPS[c].every, c) for c in CONTINUE_CLIPS]
    out.append(Experiment("new/07_02", "new", "07_02", ("07_01",), 0.0, 2, "07_02"))
    for n in XIA:
        train = tuple(f"xia/{m}" for m in XIA if m != n)
        out.append(Experiment(f"new/xia-loo/{n}", "new", f"xia/{n}", train, 0.0, 4, LOO_GROUP))
    return out


QUICK_EXPERIMENTS = ("continue/07_01", "new/07_02")


def select_experiments(patterns: list[str] | None, quick: bool = False) -> list[Experiment]:
    """Experiments whose name equals or starts with one of ``patterns`` (``name/``); all if None."""
    every = all_experiments()
    if patterns is None:
        patterns = list(QUICK_EXPERIMENTS) if quick else [e.name for e in every]
    chosen = [e for e in every if any(e.name == p or e.name.startswith(p.rstrip("/") + "/") for p in patterns)]
    unknown = [p for p in patterns if not any(e.name == p or e.name.startswith(p.rstrip("/") + "/") for e in every)]
    if unknown:
        raise ValueError(f"unknown experiments {unknown}; choose from {[e.name for e in every]} (or a prefix)")
    return chosen


# --------------------------------------------------------------------------- model specs


@dataclass(frozen=True)
class ModelSpec:
    """``latent[:kernel][+key=value...]`` parsed: the arguments of ``train_on_clips``."""

    latent: str
    kernel: str | None = None
    options: tuple[tuple[str, Any], ...] = field(default_factory=tuple)

    @property
    def name(self) -> str:
        """Canonical spelling (options sorted; a bare ``+flag`` for True)."""
        text = self.latent + (f":{self.kernel}" if self.kernel else "")
        for key, value in self.options:
            text += f"+{key}" if value is True else f"+{key}={_format_value(value)}"
        return text

    def train_kwargs(self) -> dict[str, Any]:
        return {"latent": self.latent, "kernel": self.kernel, **dict(self.options)}


def _format_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def parse_value(text: str) -> Any:
    """``"2"`` → 2, ``"0.5"`` → 0.5, ``"true"``/``"false"`` → bool, anything else stays a string."""
    low = text.strip().lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()


def parse_model_spec(text: str) -> ModelSpec:
    """Parse ``latent[:kernel][+key=value|+flag...]``; raises ValueError on a malformed spec."""
    head, *opts = text.strip().split("+")
    latent, _, kernel = head.partition(":")
    if not latent or (":" in head and not kernel):
        raise ValueError(f"model spec {text!r}: expected latent[:kernel][+option...]")
    options: dict[str, Any] = {}
    for opt in opts:
        key, eq, value = opt.partition("=")
        key = key.strip()
        if not key or (eq and not value.strip()):
            raise ValueError(f"model spec {text!r}: bad option {opt!r} (key=value or a bare flag)")
        if key in options:
            raise ValueError(f"model spec {text!r}: option {key!r} given twice")
        options[key] = parse_value(value) if eq else True
    return ModelSpec(latent.strip(), kernel.strip() or None, tuple(sorted(options.items())))


# --------------------------------------------------------------------------- origins and errors


def frames_for(seconds: float, every: int, frame_time: float) -> int:
    """Seconds as frames at the model's rate: ``round(seconds / (every·Δt))``, at least 1."""
    return max(1, int(round(seconds / (every * frame_time))))


def place_origins(
    n_frames: int, every: int, context: int, horizon: int, first: int = 0, max_origins: int = MAX_ORIGINS
) -> list[int]:
    """Origins K (frames of the un-thinned clip, multiples of ``every``) for one horizon.

    The clip has ``n_frames`` frames before thinning, ``T = ceil(n_frames / every)`` after.
    A thinned origin i needs its ``context`` frames before it (i ≥ context), the ``horizon``
    forecast frames i, …, i + horizon − 1 inside the clip (i ≤ T − horizon) and i ≥ ``first``
    (the first held-out thinned frame of a *continue* task). Up to ``max_origins`` of them,
    spread evenly from the first to the last valid one; [] when none is valid.
    """
    if horizon < 1 or every < 1 or max_origins < 1:
        raise ValueError("horizon, every and max_origins must be positive")
    n_thin = -(-n_frames // every)
    lo, hi = max(context, first, 0), n_thin - horizon
    if hi < lo:
        return []
    count = min(max_origins, hi - lo + 1)
    spots = np.floor(np.linspace(lo, hi, count) + 0.5).astype(int)
    return [int(i) * every for i in np.unique(spots)]


def origin_plan(
    n_frames: int, every: int, frame_time: float, *, first: int = 0, context_seconds: float = CONTEXT_SECONDS,
    horizons: tuple[float, ...] = HORIZONS, max_origins: int = MAX_ORIGINS, share: bool = True,
) -> dict[float, list[int]]:  # fmt: skip
    """Origins K of every horizon (seconds → origins), :func:`place_origins` per horizon.

    With ``share`` (the default), horizons are placed from the longest to the shortest, and
    once a horizon has its full ``max_origins`` origins every shorter horizon reuses them
    (they fit it too): each horizon still gets ``min(max_origins, valid frames)`` origins,
    spread evenly from the first valid frame to the last one of the longest horizon that has
    them all, and a fit forecasts from about ``max_origins`` origins instead of up to four
    times as many (each forecast infers its context's latent states: the costly part).
    Without ``share`` every horizon spreads its own origins over all its valid frames.
    """
    context = frames_for(context_seconds, every, frame_time)
    plan: dict[float, list[int]] = {}
    full: list[int] | None = None
    for h in sorted(horizons, key=lambda h: -frames_for(h, every, frame_time)):
        if share and full is not None:
            plan[h] = list(full)
            continue
        plan[h] = place_origins(n_frames, every, context, frames_for(h, every, frame_time), first, max_origins)
        if len(plan[h]) == max_origins:
            full = plan[h]
    return {h: plan[h] for h in horizons}


def root_error_per_frame(predicted, observed, reference) -> np.ndarray:
    """Distance (mm) of predicted and true root positions, both relative to ``reference``.

    ``reference`` (3,) is the true root at the last context frame in the observed clip's
    units; the forecast's root continues from there, so this is the error after aligning
    the start.
    """
    mm = 1000.0 * observed.skeleton.metres_per_unit
    p = joint_positions(predicted)[:, 0] - reference
    o = joint_positions(observed)[:, 0] - reference
    return np.linalg.norm(p - o, axis=1) * mm


def prefix_means(per_frame: np.ndarray, horizon: int) -> float:
    """Mean of the first ``horizon`` per-frame errors (frames 1..h)."""
    if horizon > per_frame.shape[0]:
        raise ValueError(f"horizon {horizon} longer than the {per_frame.shape[0]} forecast frames")
    return float(np.mean(per_frame[:horizon]))


# --------------------------------------------------------------------------- one fit (worker)


def load_source(data: Path, name: str):
    src = CLIPS[name]
    clip = load_clip(demo_clip_path() if src.path == DEMO else data / src.path)
    return clip.subsample(1, src.start, src.stop)


def fit_key(task: str, test: str, model: str, seed: int) -> tuple:
    return (task, test, model, int(seed))


def run_fit(data: str, exp: Experiment, model: str, seed: int, settings: dict[str, Any]) -> dict[str, Any]:
    """Train one model and forecast from every origin of its test clip; returns its records."""
    spec = parse_model_spec(model)
    train = [load_source(Path(data), c) for c in exp.train]
    test = load_source(Path(data), exp.test)
    horizons = tuple(settings["horizons"])
    t0 = time.perf_counter()
    result = train_on_clips(
        train, every=exp.every, holdout=exp.holdout, iters=settings["iters"], seed=seed, **spec.train_kwargs()
    )
    fit_seconds = time.perf_counter() - t0
    rep = result.report
    n_thin = -(-test.n_frames // exp.every)
    first = int(round(n_thin * (1.0 - exp.holdout))) if exp.task == "continue" else 0
    plan = origin_plan(
        test.n_frames, exp.every, test.frame_time, first=first, context_seconds=settings["context"],
        horizons=horizons, max_origins=settings["max_origins"], share=settings.get("share_origins", True),
    )  # fmt: skip
    hframes = {h: frames_for(h, exp.every, test.frame_time) for h in horizons}
    longest: dict[int, int] = {}
    for h, origins in plan.items():
        for k in origins:
            longest[k] = max(longest.get(k, 0), hframes[h])
    encoding = dict(result.encoding)
    if int(encoding.get("every", 0)) != exp.every:
        raise RuntimeError(f"{exp.name}: the model's encoding says every {encoding.get('every')}, not {exp.every}")
    enc_key = encoding_key(encoding)
    base = {"task": exp.task, "test": exp.test, "group": exp.group}
    stats = {
        "seconds": float(rep.get("seconds", fit_seconds)),
        "iterations": int(rep.get("iterations", -1)),
        "converged": bool(rep.get("converged", False)),
        "objective": float(rep["objective"]) if rep.get("objective") is not None else None,
    }
    cells: list[dict[str, Any]] = []
    baselines: list[dict[str, Any]] = []
    context_frames = None
    context_mm: list[float] = []
    t1 = time.perf_counter()
    for k in sorted(longest):
        n = longest[k]
        fc = forecast_from_clip(
            result.model, result.spec, encoding, test, k, n, context_seconds=settings["context"], baselines=True
        )
        if fc.observed is None or fc.observed.n_frames < n:
            raise RuntimeError(f"{exp.name}: origin {k}: the forecast has no {n} observed frames")
        context_frames = int(fc.context_frames)
        if context_frames != frames_for(settings["context"], exp.every, test.frame_time):
            raise RuntimeError(f"{exp.name}: forecast_from_clip used {context_frames} context frames")
        observed = fc.observed
        # the context frames the forecast saw, reconstructed at their inferred states (not trained on)
        context_true = test.subsample(exp.every, k - context_frames * exp.every, k)
        context_mm.append(float(np.mean(mpjpe_per_frame(fc.context_reconstruction, context_true))))
        ref = joint_positions(test.subsample(1, k - exp.every, k - exp.every + 1))[0, 0]
        curves = {model: fc.predicted, **{f"baseline:{b}": c for b, c in (fc.baselines or {}).items()}}
        for name, clip in curves.items():
            mp = mpjpe_per_frame(clip, observed)
            root = root_error_per_frame(clip, observed, ref)
            for h in horizons:
                if k not in plan[h]:
                    continue
                cell = {**base, "model": name, "seed": None if name.startswith("baseline:") else seed,
                        "origin": k, "horizon_s": h, "frames": hframes[h],
                        "mpjpe_mm": prefix_means(mp, hframes[h]), "root_mm": prefix_means(root, hframes[h])}  # fmt: skip
                if name.startswith("baseline:"):
                    baselines.append({**cell, "encoding": enc_key})
                else:
                    cells.append({**cell, **stats})
    fit = {
        **base, "experiment": exp.name, "model": model, "seed": seed, "train": list(exp.train),
        "every": exp.every, "holdout": exp.holdout, **stats,
        "wall_seconds": fit_seconds, "forecast_seconds": time.perf_counter() - t1,
        "reconstruction_mpjpe_mm": rep.get("reconstruction_mpjpe_mm"), "n_train_frames": rep.get("n_frames"),
        "context_reconstruction_mm": float(np.mean(context_mm)) if context_mm else None,
        "message": rep.get("message"), "encoding": encoding, "context_frames": context_frames,
        "origins": {f"{h:g}": plan[h] for h in horizons}, "settings": settings_hash(settings),
        "definition": settings_hash(exp.definition()),
    }  # fmt: skip
    return {"fit": fit, "cells": cells, "baselines": baselines}


# --------------------------------------------------------------------------- aggregation


def mean_sd(values) -> tuple[float | None, float | None]:
    """Mean and sample sd (ddof 1; None for fewer than two values); (None, None) for none."""
    v = np.asarray([x for x in values if x is not None], dtype=np.float64)
    if v.size == 0:
        return None, None
    return float(v.mean()), (float(v.std(ddof=1)) if v.size > 1 else None)


def summarise(cells: list[dict[str, Any]], metric: str = "mpjpe_mm") -> dict[str, Any]:
    """Aggregate the cells of one (task, row, model, horizon).

    The cells may come from several folds (their ``test``), seeds and origins. The mean is
    the mean over folds of each fold's mean over seeds and origins (one fold: the mean of
    all cells); ``sd`` the sd over all cells; ``seed_sd`` the sd over seeds of the per-seed
    mean (for each seed, the mean over folds of its mean over origins), ``seed_ratio`` its
    ratio to the mean (None with fewer than two seeds).
    """
    if not cells:
        return {"mean": None, "sd": None, "n_cells": 0, "n_origins": 0, "n_seeds": 0, "n_folds": 0,
                "seed_sd": None, "seed_ratio": None}  # fmt: skip
    by_fold: dict[str, list[float]] = defaultdict(list)
    by_fold_seed: dict[tuple, list[float]] = defaultdict(list)
    for c in cells:
        by_fold[c["test"]].append(c[metric])
        by_fold_seed[(c["seed"], c["test"])].append(c[metric])
    mean = float(np.mean([np.mean(v) for v in by_fold.values()]))
    _, sd = mean_sd(c[metric] for c in cells)
    seeds = sorted({c["seed"] for c in cells}, key=lambda s: (s is None, s))
    per_seed = []
    for s in seeds:
        folds = [np.mean(v) for (seed, _), v in by_fold_seed.items() if seed == s]
        per_seed.append(float(np.mean(folds)))
    seed_sd = float(np.std(per_seed, ddof=1)) if len(per_seed) > 1 else None
    return {
        "mean": mean, "sd": sd, "n_cells": len(cells),
        "n_origins": len({(c["test"], c["origin"]) for c in cells}), "n_seeds": len(seeds),
        "n_folds": len(by_fold), "seed_means": per_seed, "seed_sd": seed_sd,
        "seed_ratio": (seed_sd / mean) if seed_sd is not None and mean else None,
    }  # fmt: skip


def aggregate(cells: list[dict[str, Any]], horizons: tuple[float, ...] = HORIZONS) -> list[dict[str, Any]]:
    """Rows of the tables: one per task × row (clip or leave-one-out group, and every fold) × model × horizon."""
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for c in cells:
        groups[(c["task"], c["group"], c["model"])].append(c)
        if c["group"] != c["test"]:  # a fold of a group: its own detail row too
            groups[(c["task"], c["test"], c["model"], "fold")].append(c)
    rows = []
    for key, members in groups.items():
        task, row, model = key[:3]
        for h in horizons:
            at = [c for c in members if c["horizon_s"] == h]
            mp, root = summarise(at, "mpjpe_mm"), summarise(at, "root_mm")
            frames = at[0]["frames"] if at else None
            rows.append({
                "task": task, "row": row, "fold_of": members[0]["group"] if len(key) == 4 else None,
                "model": model, "horizon_s": h, "frames": frames,
                **{f"mpjpe_{k}": v for k, v in mp.items()},
                "root_mean": root["mean"], "root_sd": root["sd"],
            })  # fmt: skip
    return rows


# --------------------------------------------------------------------------- markdown


def _num(v: float | None, digits: int = 1) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def _cell(row: dict[str, Any] | None, prefix: str = "mpjpe", bold: bool = False) -> str:
    if row is None or row[f"{prefix}_mean"] is None:
        return "n/a"
    sd = row[f"{prefix}_sd"]
    text = _num(row[f"{prefix}_mean"]) + (f" ± {_num(sd)}" if sd is not None else "")
    return f"**{text}**" if bold else text


def _label(model: str) -> str:
    return f"baseline: {model.removeprefix('baseline:').replace('_', ' ')}" if model.startswith("baseline:") else model


def _ordered_models(rows: list[dict[str, Any]], models: list[str]) -> list[str]:
    present = {r["model"] for r in rows}
    extra = sorted(m for m in present if m not in models and not m.startswith("baseline:"))
    return [m for m in (*models, *extra) if m in present] + [
        f"baseline:{b}" for b in BASELINES if f"baseline:{b}" in present
    ]


def _row_order(task_rows: list[dict[str, Any]], folds: bool) -> list[str]:
    order = list(dict.fromkeys([*CONTINUE_CLIPS, "07_02", LOO_GROUP, *(f"xia/{n}" for n in XIA)]))
    names = {r["row"] for r in task_rows if (r["fold_of"] is not None) == folds}
    return [n for n in order if n in names] + sorted(names - set(order))


def _index(rows: list[dict[str, Any]]) -> dict[tuple, dict[str, Any]]:
    return {(r["task"], r["row"], r["fold_of"] is not None, r["model"], r["horizon_s"]): r for r in rows}


def _row_title(name: str, rows: list[dict[str, Any]]) -> str:
    if name == LOO_GROUP:
        folds = max((r["mpjpe_n_folds"] for r in rows if r["row"] == name), default=0)
        return f"{name}, {folds} fold{'s' if folds != 1 else ''}"
    return name


def comparison_table(rows, task, models, horizons, prefix="mpjpe", folds=False) -> list[str]:
    """One table of a task: rows clip × model/baseline, columns horizons (best mean bold)."""
    task_rows = [r for r in rows if r["task"] == task]
    idx = _index(task_rows)
    head = "| test clip | model | " + " | ".join(f"{h:g} s" for h in horizons) + " | origins |"
    out = [head, "|" + " --- |" * (len(horizons) + 3)]
    for name in _row_order(task_rows, folds):
        mine = [r for r in task_rows if r["row"] == name and (r["fold_of"] is not None) == folds]
        names = _ordered_models(mine, models)
        best = {}
        for h in horizons:
            means = [idx[k][f"{prefix}_mean"] for m in names if (k := (task, name, folds, m, h)) in idx]
            means = [v for v in means if v is not None]
            best[h] = min(means) if means else None
        for i, m in enumerate(names):
            cells = []
            for h in horizons:
                r = idx.get((task, name, folds, m, h))
                is_best = r is not None and r[f"{prefix}_mean"] is not None and r[f"{prefix}_mean"] == best[h]
                cells.append(_cell(r, prefix, bold=is_best and len(names) > 1))
            origins = " · ".join(str(idx[(task, name, folds, m, h)]["mpjpe_n_origins"])
                                 if (task, name, folds, m, h) in idx else "0" for h in horizons)  # fmt: skip
            title = _row_title(name, task_rows) if i == 0 else ""
            out.append(f"| {title} | {_label(m)} | " + " | ".join(cells) + f" | {origins} |")
    return out + [""]


def seed_table(rows, models, horizons) -> list[str]:
    head = "| task | test clip | model | " + " | ".join(f"{h:g} s" for h in horizons) + " |"
    out = [head, "|" + " --- |" * (len(horizons) + 3)]
    idx = _index(rows)
    for task in ("continue", "new"):
        task_rows = [r for r in rows if r["task"] == task]
        for name in _row_order(task_rows, False):
            for m in [m for m in _ordered_models(task_rows, models) if not m.startswith("baseline:")]:
                cells = []
                for h in horizons:
                    r = idx.get((task, name, False, m, h))
                    if r is None or r["mpjpe_seed_sd"] is None:
                        cells.append("n/a")
                    else:
                        cells.append(f"{_num(r['mpjpe_seed_sd'])} ({100 * r['mpjpe_seed_ratio']:.0f} %)")
                out.append(f"| {task} | {name} | {m} | " + " | ".join(cells) + " |")
    return out + [""]


def detail_table(rows, models, horizons) -> list[str]:
    out = ["| task | test clip | model | horizon | frames | MPJPE mm | origins | seeds | sd over seeds | "
           "ratio | root mm |", "|" + " --- |" * 11]  # fmt: skip
    idx = _index(rows)
    for task in ("continue", "new"):
        task_rows = [r for r in rows if r["task"] == task]
        for folds in (False, True):
            for name in _row_order(task_rows, folds):
                mine = [r for r in task_rows if r["row"] == name and (r["fold_of"] is not None) == folds]
                for m in _ordered_models(mine, models):
                    for h in horizons:
                        r = idx.get((task, name, folds, m, h))
                        if r is None:
                            continue
                        ratio = "" if r["mpjpe_seed_ratio"] is None else f"{100 * r['mpjpe_seed_ratio']:.0f} %"
                        seed_sd = "" if r["mpjpe_seed_sd"] is None else _num(r["mpjpe_seed_sd"])
                        label = f"{name} (fold)" if folds else name
                        out.append(
                            f"| {task} | {label} | {_label(m)} | {h:g} s | {r['frames'] or ''} | {_cell(r)} "
                            f"| {r['mpjpe_n_origins']} | {r['mpjpe_n_seeds'] if not m.startswith('baseline:') else '—'} "
                            f"| {seed_sd} | {ratio} | {_cell(r, 'root')} |"
                        )
    return out + [""]


def replay_statement(rows, models, horizons) -> list[str]:
    """Plain sentences: where the nearest-neighbour replay still beats every model."""
    idx = _index(rows)
    wins: dict[str, list[str]] = defaultdict(list)
    total = lost = 0
    for task in ("continue", "new"):
        task_rows = [r for r in rows if r["task"] == task]
        gp = [m for m in _ordered_models(task_rows, models) if not m.startswith("baseline:")]
        for name in _row_order(task_rows, False):
            at = []
            for h in horizons:
                nn = idx.get((task, name, False, f"baseline:{REPLAY}", h))
                ms = [idx.get((task, name, False, m, h)) for m in gp]
                ms = [r["mpjpe_mean"] for r in ms if r is not None and r["mpjpe_mean"] is not None]
                if nn is None or nn["mpjpe_mean"] is None or not ms:
                    continue
                total += 1
                if nn["mpjpe_mean"] < min(ms):
                    lost += 1
                    at.append(f"{h:g} s ({_num(nn['mpjpe_mean'])} vs {_num(min(ms))} mm)")
            if at:
                wins[task].append(f"{name} at " + ", ".join(at))
    if not total:
        return ["No comparison with the nearest-neighbour replay yet.", ""]
    if not lost:
        return [f"**Replay no longer wins anywhere**: in all {total} (clip, horizon) cells some model "
                "forecasts better than the nearest-neighbour replay.", ""]  # fmt: skip
    out = [f"**Where replay still wins**: the nearest-neighbour replay has a lower MPJPE than every model in "
           f"{lost} of {total} (test clip, horizon) cells (replay vs the best model):"]  # fmt: skip
    for task, items in wins.items():
        out.append(f"- {'continue a clip' if task == 'continue' else 'new sequence'}: " + "; ".join(items) + ".")
    return out + [""]


def target_statement(rows, horizons) -> list[str]:
    """The targets of issue 12 for the default se3 GPDM, met or missed, with the numbers."""
    idx = _index(rows)
    lines = []

    def mean(row, model, h):
        r = idx.get(("new", row, False, model, h))
        return None if r is None else r["mpjpe_mean"]

    for row in ("07_02", LOO_GROUP):
        for h, factor in ((0.25, 1.0), (0.5, 1.0), (1.0, 1.2)):
            if h not in horizons:
                continue
            se3, nn, euc = mean(row, "se3", h), mean(row, f"baseline:{REPLAY}", h), mean(row, "euclidean", h)
            if se3 is None or nn is None:
                continue
            ok = se3 <= factor * nn
            bound = "≤ replay" if factor == 1.0 else f"≤ {factor:g} × replay"
            verdict = "met" if ok else "**missed**"
            text = f"new sequence {row}, {h:g} s: se3 {_num(se3)} mm vs replay {_num(nn)} mm ({bound}: {verdict})"
            if euc is not None:
                verdict = "met" if se3 <= euc else "**missed**"
                text += f"; vs euclidean {_num(euc)} mm (≤ euclidean: {verdict})"
            lines.append("- " + text)
    for r in rows:
        if r["model"] == "se3" and r["horizon_s"] == 0.5 and r["fold_of"] is None and r["mpjpe_seed_ratio"] is not None:
            ok = r["mpjpe_seed_ratio"] <= 0.2
            lines.append(f"- seeds, {r['task']} {r['row']}, 0.5 s: sd over seeds {_num(r['mpjpe_seed_sd'])} mm = "
                         f"{100 * r['mpjpe_seed_ratio']:.0f} % of the mean (≤ 20 %): " + ("met" if ok else "**missed**"))  # fmt: skip
    if not lines:
        return []
    return ["Targets of issue 12 (the default `se3` GPDM; new sequence: at most the replay's MPJPE at 0.25 "
            "and 0.5 s, within 1.2× at 1 s, at least as good as `euclidean`; sd over seeds ≤ 20 % of the "
            "mean at 0.5 s):", "", *lines, ""]  # fmt: skip


def fit_table(fits: list[dict[str, Any]], models: list[str]) -> list[str]:
    out = ["| model | task | fits | converged | iterations (mean) | fit seconds (mean) | forecast seconds (mean) |",
           "| --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    names = [m for m in models if any(f["model"] == m for f in fits)]
    names += sorted({f["model"] for f in fits} - set(names))
    for m in names:
        for task in ("continue", "new"):
            fs = [f for f in fits if f["model"] == m and f["task"] == task]
            if not fs:
                continue
            out.append(
                f"| {m} | {task} | {len(fs)} | {sum(f['converged'] for f in fs)}/{len(fs)} "
                f"| {np.mean([f['iterations'] for f in fs]):.0f} | {np.mean([f['seconds'] for f in fs]):.1f} "
                f"| {np.mean([f['forecast_seconds'] for f in fs]):.1f} |"
            )
    return out + [""]


def markdown(rows: list[dict[str, Any]], fits: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    s = meta["settings"]
    horizons = tuple(s["horizons"])
    models = meta["models"]
    out = ["# GPDM forecasts of real walks (DESIGN.md §10)", ""]
    out += [f"Command: `{meta['command']}`", ""]
    if meta.get("earlier_commands"):
        out += ["With the fits kept (`--resume`) of: " + "; ".join(f"`{c}`" for c in meta["earlier_commands"]), ""]
    out += [f"Machine: {meta['machine']}; commit {meta['commit']}; "
            f"{meta.get('fits_done', len(fits))} fits, {meta.get('elapsed_s', 0):.0f} s wall clock in this run.", ""]  # fmt: skip
    out += replay_statement(rows, models, horizons)
    out += target_statement(rows, horizons)
    hz = ", ".join(f"{h:g} s" for h in horizons)
    out += [
        "## How it is measured",
        "",
        f"MPJPE: mean per-joint position error in mm (root-relative, root excluded) averaged over the forecast "
        f"frames 1..h, at the horizons {hz} (converted to frames at the model's rate: 60 Hz clips "
        f"{', '.join(str(frames_for(h, 2, 1 / 120)) for h in horizons)} frames, 30 Hz clips "
        f"{', '.join(str(frames_for(h, 4, 1 / 120)) for h in horizons)}). Each forecast starts at an origin with the "
        f"{s['context']:g} s before it ({frames_for(s['context'], 2, 1 / 120)} frames at 60 Hz, "
        f"{frames_for(s['context'], 4, 1 / 120)} at 30 Hz) as its only information about the test clip; "
        f"up to {s['max_origins']} origins per test clip and horizon, spread evenly over the frames where the "
        "context and the horizon fit (n/a: the horizon fits nowhere; the origins column gives their number per "
        "horizon)"
        + (
            "; horizons are placed from the longest down, and once one has all its origins the shorter ones "
            "reuse them (they fit there too)"
            if s.get("share_origins", True)
            else ""
        )
        + ". Every model and baseline sees the same origins. Cells: mean ± sd over origins and "
        f"{s['seeds']} seed(s) (the seed perturbs the PCA start by {100 * SEED_SPREAD:.0f} % of its spread); the best mean of a "
        f"row group is bold. L-BFGS-B iteration cap {s['iters']}.",
        "",
        "Clips: CMU 07_01 in Wang's setting (frames 0:260, every 2nd frame: 60 Hz), CMU 02_01 (every 2nd, 60 Hz), "
        "the demo clip (the package's copy of 07_01, all 316 frames, every 2nd), CMU 131_01 start-walk-stop (994 "
        "frames at 120 Hz: every 4th, 30 Hz), CMU 07_02 (every 2nd), and the six Xia walks (120 Hz: every 4th, "
        "30 Hz, to keep the fits small). *Continue*: trained on the first 80 % of the clip, origins in the held-out "
        "20 % (the context may reach back into the training frames). *New sequence*: 07_02 from a model of 07_01 "
        "(all 130 frames), and leave-one-out over the Xia walks (train on five, forecast the sixth; the row is the "
        "mean over folds, the per-fold detail is below).",
        "",
        "Baselines (no seed): freeze the last context frame; constant velocity of the last two context frames; "
        "nearest-neighbour replay (what followed the training window closest to the context, matched on "
        "root-relative joint positions over all context frames); the mean training pose.",
        "",
    ]
    for task, title in (("continue", "(a) Continue a clip"), ("new", "(b) New sequence")):
        if not any(r["task"] == task for r in rows):
            continue
        out += [f"## {title}: MPJPE (mm)", ""]
        out += comparison_table(rows, task, models, horizons)
        out += [f"### {title}: root trajectory error (mm, start aligned)", ""]
        out += comparison_table(rows, task, models, horizons, prefix="root")
    if any(r["fold_of"] for r in rows):
        out += ["## Xia leave-one-out, per fold: MPJPE (mm)", ""]
        out += comparison_table(rows, "new", models, horizons, folds=True)
    out += ["## Seed agreement", "",
            "sd over seeds of the per-seed mean MPJPE (mm), and its ratio to the mean; the leave-one-out row "
            "takes each seed's mean over the folds.", ""]  # fmt: skip
    out += seed_table(rows, models, horizons)
    out += ["## Fits", ""] + fit_table(fits, models)
    spread, between = meta.get("baseline_spread_mm"), meta.get("baseline_encoding_difference_mm")
    if spread:
        out += [f"The baselines of fits with the same observation encoding agree to {spread:.2g} mm.", ""]
    if between:
        out += [f"Some models encode the observations differently (e.g. `features=quaternion`); the baselines that "
                "work in observation units (constant velocity, mean) then differ by up to "
                f"{between:.1f} mm. The tables show the baselines of the first model's encoding; `results.json` "
                "(`baseline_cells`, by `encoding`) has all.", ""]  # fmt: skip
    out += ["## Detail: one row per model × task × test clip × horizon", ""]
    out += detail_table(rows, models, horizons)
    return "\n".join(out)


# --------------------------------------------------------------------------- results state


def settings_hash(settings: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()[:16]


def encoding_key(encoding: dict[str, Any]) -> str:
    """A short name of an observation encoding (the baselines of one test clip depend on it)."""
    return settings_hash(encoding)[:10]


def dump_json(doc: dict[str, Any]) -> str:
    """``doc`` as JSON with every element of its top-level lists on one line (small, diffable)."""
    parts = []
    for key, value in doc.items():
        if isinstance(value, list):
            items = ",\n".join("  " + json.dumps(v, default=_json_default) for v in value)
            parts.append(f"{json.dumps(key)}: [\n{items}\n ]" if value else f"{json.dumps(key)}: []")
        else:
            parts.append(f"{json.dumps(key)}: {json.dumps(value, indent=1, default=_json_default)}")
    return "{\n " + ",\n ".join(parts) + "\n}\n"


class Results:
    """Fits, their cells and the baselines, keyed for --resume; writes the two result files."""

    def __init__(self, out: Path, meta: dict[str, Any]):
        self.out, self.meta = out, meta
        self.fits: dict[tuple, dict[str, Any]] = {}
        self.cells: dict[tuple, list[dict[str, Any]]] = {}
        self.baselines: dict[tuple, list[dict[str, Any]]] = {}  # (task, test, encoding) → cells
        self.spread = 0.0

    def add(self, record: dict[str, Any]) -> None:
        fit = record["fit"]
        key = fit_key(fit["task"], fit["test"], fit["model"], fit["seed"])
        self.fits[key], self.cells[key] = fit, record["cells"]
        if not record["baselines"]:
            return
        bkey = (fit["task"], fit["test"], record["baselines"][0]["encoding"])
        if bkey not in self.baselines:
            self.baselines[bkey] = record["baselines"]
            return
        old = {(c["model"], c["origin"], c["horizon_s"]): c for c in self.baselines[bkey]}
        for c in record["baselines"]:
            o = old.get((c["model"], c["origin"], c["horizon_s"]))
            if o is not None:
                self.spread = max(self.spread, abs(o["mpjpe_mm"] - c["mpjpe_mm"]), abs(o["root_mm"] - c["root_mm"]))

    def load(self, path: Path, settings: str, definitions: dict[str, dict]) -> int:
        """Keep an earlier run's fits of the same settings; returns how many."""
        old = json.loads(path.read_text(encoding="utf-8"))
        cells: dict[tuple, list] = defaultdict(list)
        for c in old.get("cells", []):
            cells[fit_key(c["task"], c["test"], c["model"], c["seed"])].append(c)
        base: dict[tuple, list] = defaultdict(list)
        for c in old.get("baseline_cells", []):
            base[(c["task"], c["test"], c["encoding"])].append(c)
        kept = 0
        earlier = old.get("meta", {}).get("earlier_commands", []) + [old.get("meta", {}).get("command")]
        for fit in old.get("fits", []):
            if fit.get("settings") != settings or definitions.get(fit["experiment"]) != fit.get("definition"):
                continue
            key = fit_key(fit["task"], fit["test"], fit["model"], fit["seed"])
            enc = encoding_key(fit.get("encoding") or {})
            self.add({"fit": fit, "cells": cells[key], "baselines": base.get((fit["task"], fit["test"], enc), [])})
            kept += 1
        if kept:
            models = [m for m in old.get("meta", {}).get("models", []) if m not in self.meta["models"]]
            self.meta["models"] = self.meta["models"] + [
                m for m in models if any(f["model"] == m for f in self.fits.values())
            ]
            kept_names = {f["experiment"] for f in self.fits.values()}
            old_exps = {k: v for k, v in old.get("meta", {}).get("experiments", {}).items() if k in kept_names}
            self.meta["experiments"] = {**old_exps, **self.meta["experiments"]}
            self.meta["earlier_commands"] = list(dict.fromkeys(c for c in earlier if c and c != self.meta["command"]))
        return kept

    def baseline_cells(self) -> list[dict[str, Any]]:
        """One encoding per (task, test): that of the first model (in --models order) with a fit there."""
        order = {m: i for i, m in enumerate(self.meta["models"])}
        chosen = []
        for task, test in sorted({(k[0], k[1]) for k in self.baselines}):
            fits = sorted((f for f in self.fits.values() if f["task"] == task and f["test"] == test),
                          key=lambda f: (order.get(f["model"], len(order)), f["model"], f["seed"]))  # fmt: skip
            encs = [encoding_key(f.get("encoding") or {}) for f in fits]
            enc = next((e for e in encs if (task, test, e) in self.baselines), None)
            if enc is None:
                enc = next(k[2] for k in self.baselines if k[:2] == (task, test))
            chosen += self.baselines[(task, test, enc)]
        return chosen

    def encoding_difference(self) -> float:
        """Largest difference (mm) of one baseline cell between observation encodings."""
        values: dict[tuple, list[float]] = defaultdict(list)
        for (task, test, _), cells in self.baselines.items():
            for c in cells:
                values[(task, test, c["model"], c["origin"], c["horizon_s"])].append(c["mpjpe_mm"])
        return max((max(v) - min(v) for v in values.values()), default=0.0)

    def save(self) -> None:
        fits = sorted(self.fits.values(), key=lambda f: (f["experiment"], f["model"], f["seed"]))
        cells = [c for k in sorted(self.cells) for c in self.cells[k]]
        shown = self.baseline_cells()
        rows = aggregate(cells + shown, tuple(self.meta["settings"]["horizons"]))
        self.meta["baseline_spread_mm"] = self.spread
        self.meta["baseline_encoding_difference_mm"] = self.encoding_difference()
        self.meta["fits_done"] = len(fits)
        all_base = [c for k in sorted(self.baselines, key=str) for c in self.baselines[k]]
        doc = {"meta": self.meta, "rows": rows, "fits": fits, "cells": cells, "baseline_cells": all_base}
        self.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.out / "results.json", dump_json(doc))
        atomic_write_text(self.out / "results.md", markdown(rows, fits, self.meta))


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


# --------------------------------------------------------------------------- command line


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    default_data = os.environ.get(
        "MOCAP_GPDM_DATA", str(Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap")
    )
    p.add_argument(
        "--data", type=Path, default=Path(default_data), help="folder with asfamc/, bvh/xia/ (default $MOCAP_GPDM_DATA)"
    )
    p.add_argument(
        "--out", type=Path, default=None, help="output folder (default data/results/gpdm; --quick: a temporary folder)"
    )
    p.add_argument("--models", default=None, help=f"comma-separated model specs (default {','.join(DEFAULT_MODELS)})")
    p.add_argument("--experiments", default=None,
                   help="comma-separated experiments or prefixes (e.g. continue/07_01,new/xia-loo; default all): "
                   + ", ".join(e.name for e in all_experiments()))  # fmt: skip
    p.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default 5; --quick 1)")
    p.add_argument("--iters", type=int, default=None, help="L-BFGS-B iteration cap (default 2000; --quick 200)")
    p.add_argument("--context", type=float, default=CONTEXT_SECONDS, help="context seconds before each origin")
    p.add_argument("--max-origins", type=int, default=MAX_ORIGINS, help="origins per test clip and horizon")
    p.add_argument(
        "--origins",
        choices=("shared", "per-horizon"),
        default="shared",
        help="shared (default): once a horizon has all its origins, the shorter ones reuse them (about a quarter "
        "of the forecasts); per-horizon: every horizon spreads its own over all frames where it fits",
    )
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    p.add_argument(
        "--scheduler", default="processes",
        help="where the fits run: processes (default), dask (a local Dask cluster of --jobs workers) or "
        "tcp://HOST:PORT (a running Dask scheduler; pip install \"mocap-gpdm[dask]\")",
    )  # fmt: skip
    p.add_argument(
        "--resume", action="store_true", help="keep the fits of an earlier run with the same settings in --out"
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="smoke run: 1 seed, two models, continue/07_01 and new/07_02, 200 iterations",
    )
    args = p.parse_args(argv)
    try:
        models = [parse_model_spec(m) for m in (args.models or ",".join(DEFAULT_MODELS)).split(",") if m.strip()]
        pats = None if args.experiments is None else [e.strip() for e in args.experiments.split(",") if e.strip()]
        args.experiments = select_experiments(pats, quick=args.quick)
    except ValueError as exc:
        p.error(str(exc))
    if args.quick:
        models = models[:2]
    args.models = list(dict.fromkeys(m.name for m in models))
    accepted = inspect.signature(train_on_clips).parameters
    if not any(a.kind is inspect.Parameter.VAR_KEYWORD for a in accepted.values()):
        options = sorted(set(accepted) - SCRIPT_ARGUMENTS)
        for m in models:
            bad = [k for k, _ in m.options if k not in options]
            if bad:
                p.error(
                    f"--models {m.name}: train_on_clips takes no option {', '.join(bad)}; it takes {', '.join(options)}"
                )
    args.seeds = args.seeds if args.seeds is not None else (1 if args.quick else 5)
    args.iters = args.iters if args.iters is not None else (200 if args.quick else 2000)
    if args.out is None:
        args.out = Path(tempfile.gettempdir()) / "evaluate_gpdm_quick" if args.quick else Path("data/results/gpdm")
    if (
        not args.models
        or args.seeds < 1
        or args.jobs < 1
        or args.iters < 1
        or args.max_origins < 1
        or args.context <= 0
    ):
        p.error("--models, --seeds, --jobs, --iters, --max-origins and --context must be positive")
    try:
        check_scheduler(args.scheduler)
    except InputError as exc:
        p.error(f"--{exc}")
    needed = {c for e in args.experiments for c in (*e.train, e.test)}
    for name in sorted(needed):
        src = CLIPS[name]
        if src.path != DEMO and not (args.data / src.path).exists():
            p.error(f"{args.data / src.path} not found: set MOCAP_GPDM_DATA or --data")
    return args


def _commit() -> str:
    try:
        root = Path(__file__).resolve().parents[1]
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "mocap_gpdm"],
                               capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
        return head + (" (mocap_gpdm modified)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    settings = {
        "iters": args.iters,
        "context": args.context,
        "horizons": list(HORIZONS),
        "max_origins": args.max_origins,
        "share_origins": args.origins == "shared",
    }
    meta = {
        "command": "python scripts/evaluate_gpdm.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}",
        "commit": _commit(),
        "models": args.models,
        "experiments": {e.name: e.definition() for e in args.experiments},
        "settings": {**settings, "seeds": args.seeds},
    }
    results = Results(args.out, meta)
    definitions = {e.name: settings_hash(e.definition()) for e in all_experiments()}
    if args.resume and (args.out / "results.json").exists():
        kept = results.load(args.out / "results.json", settings_hash(settings), definitions)
        print(f"--resume: kept {kept} fits of {args.out / 'results.json'}", flush=True)
    todo = [(e, m, s) for e in args.experiments for m in args.models for s in range(args.seeds)
            if fit_key(e.task, e.test, m, s) not in results.fits]  # fmt: skip
    # the biggest training sets first, so that the pool ends on small fits
    todo.sort(key=lambda t: -sum(-(-load_frames(args.data, c) // t[0].every) for c in t[0].train))
    started = time.perf_counter()
    meta["elapsed_s"] = 0.0

    def finished(i: int, record: dict[str, Any]) -> None:
        results.add(record)
        meta["elapsed_s"] = time.perf_counter() - started
        results.save()
        fit = record["fit"]
        at = {
            c["horizon_s"]: c["mpjpe_mm"]
            for c in record["cells"]
            if c["origin"] == min(c["origin"] for c in record["cells"])
        }
        first = ", ".join(f"{h:g} s {v:.1f}" for h, v in sorted(at.items()))
        print(f"[{i}/{len(todo)}] {fit['experiment']} {fit['model']} seed {fit['seed']}: {fit['iterations']} iterations "
              f"({'converged' if fit['converged'] else 'not converged'}), fit {fit['seconds']:.1f} s, forecasts "
              f"{fit['forecast_seconds']:.1f} s; MPJPE mm at the first origin: {first}", flush=True)  # fmt: skip

    failures: list[str] = []
    if args.scheduler != "processes":  # Dask: the same fits, on its workers (one thread each)
        count = iter(range(1, len(todo) + 1))

        def on_done(k: int, record: dict[str, Any] | None, error: BaseException | None) -> None:
            if error is not None:
                e, m, s = todo[k]
                failures.append(f"{e.name} {m} seed {s}: {type(error).__name__}: {error}")
                print(f"failed: {failures[-1]}", file=sys.stderr, flush=True)
            else:
                finished(next(count), record)

        run_jobs(run_fit, [(str(args.data), e, m, s, settings) for e, m, s in todo], on_done,
                 scheduler=args.scheduler, jobs=args.jobs)  # fmt: skip
    elif args.jobs == 1 or len(todo) <= 1:
        for i, (e, m, s) in enumerate(todo, 1):
            finished(i, run_fit(str(args.data), e, m, s, settings))
    else:
        # one BLAS thread per worker: the pool is the parallelism (spawned workers read these at import)
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=args.jobs, mp_context=ctx) as pool:
            futures = {pool.submit(run_fit, str(args.data), e, m, s, settings): (e, m, s) for e, m, s in todo}
            for i, future in enumerate(as_completed(futures), 1):
                finished(i, future.result())
    meta["elapsed_s"] = time.perf_counter() - started
    results.save()
    print(f"wrote {args.out / 'results.json'} and {args.out / 'results.md'} in {meta['elapsed_s']:.0f} s")
    return 1 if failures else 0


_FRAMES: dict[str, int] = {}


def load_frames(data: Path, name: str) -> int:
    """Frames of a benchmark clip before thinning (for ordering the work; cached)."""
    if name not in _FRAMES:
        _FRAMES[name] = load_source(data, name).n_frames
    return _FRAMES[name]


if __name__ == "__main__":
    raise SystemExit(main())
