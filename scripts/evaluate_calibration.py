"""Calibration of sampled GPDM forecasts on the new-sequence task of DESIGN.md §10 (issue 13).

For every test clip of the *new sequence* task (CMU 07_02 from a model of 07_01; leave-one-out
over the six Xia walks), a GPDM is trained on the training clips and forecasts the test clip
from the same origins and 0.25 s contexts as ``scripts/evaluate_gpdm.py``; from the last
context state it draws ``--samples`` sampled forecasts (``GPDM.sample_trajectories``), decoded
to root-relative joint coordinates (mm, root excluded: the coordinates of the MPJPE).

Five sets of sampling scales (``s²`` on the dynamics' projected Gaussian, ``c²`` on the
observation GP's predictive variance) are compared:

* **model's own** (``s² = 1``, ``c² = 0``): the projected Gaussian of the seed as fitted;
* **scaled dynamics** (``s²`` fitted, ``c² = 0``): the projected Gaussian with a variance scale;
* **constant pose noise** (``s²`` and ``c²`` fitted);
* **context pose noise** (``s²`` and κ fitted, ``c² = κ · misfit`` of each forecast's own
  context);
* **fitted**: as the last, and each sample carries the context's residual (its last pose
  minus the model's reconstruction of it) forward with a decay ``ρ^k`` fitted first, on the
  validation mean predictions (what ``train`` fits too).

Scales are fitted by ``mocap_gpdm.training.fit_sampling_scales`` (for each ``s²`` of a grid
the ``c²`` or κ whose 90 % intervals cover 90 % of the validation coordinates over forecast
frames 1..0.5 s, then the lowest validation energy score among those within a point of it:
sharpness subject to calibration) on *validation* forecasts made from the training clips
only, never from the test clip:
with several training clips, leave one training clip out (a model of the others forecasts it
from up to 5 origins); with one training clip, its two halves (a model of each half forecasts
the other). The test model itself is trained on all the training clips.

Per horizon h (0.1, 0.25, 0.5, 1 s; frames 1..h), pooled over origins, forecast frames and
coordinates per test clip and then averaged over the test clips of a task: the empirical
coverage of the central intervals of levels 0.1 … 0.95 (the 50 % and 90 % ones in the tables),
the energy score (mm, per frame over the 3·(J-1) coordinates, averaged over frames 1..h), and
the MPJPE of the samples' mean next to that of the mean prediction (the MAP forecast the
benchmark reports). The baseline is a Gaussian random walk in the same coordinates, its steps'
mean and covariance fitted on the training clips at the model's rate.

Writes ``calibration.json``, ``calibration.md`` and ``calibration_reliability.png`` (needs
matplotlib: ``pip install ".[plots]"``) into ``--out``.

Examples::

    python scripts/evaluate_calibration.py --out data/results/gpdm --jobs 2
    python scripts/evaluate_calibration.py --quick --out /tmp/cal      # 07_02 only, ~1 min
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import evaluate_gpdm as bench  # noqa: E402  (the benchmark's clips, origins and horizons)

from mocap_gpdm.atomic import atomic_path, atomic_write_text  # noqa: E402
from mocap_gpdm.calibration import GaussianRandomWalk, energy_score, interval_hits, pose_coordinates  # noqa: E402
from mocap_gpdm.training import (  # noqa: E402
    SamplingScales,
    fit_sampling_scales,
    forecast_from_clip,
    sample_forecast,
    train_on_clips,
)
from mocap_gpdm.training.calibrate import MODEL_SCALES  # noqa: E402

LEVELS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
VARIANTS = ("model's own", "scaled dynamics", "constant pose noise", "context pose noise", "fitted")
RESIDUAL_DECAYS = (0.0, 0.5, 0.8, 0.9, 0.95, 0.98, 1.0)
RANDOM_WALK = "random walk"
TARGET_HORIZON = 0.5


def _folds(quick: bool) -> list[dict[str, Any]]:
    folds = [{"group": "07_02", "test": "07_02", "train": ["07_01"], "every": 2}]
    if not quick:
        for n in bench.XIA:
            train = [f"xia/{m}" for m in bench.XIA if m != n]
            folds.append({"group": bench.LOO_GROUP, "test": f"xia/{n}", "train": train, "every": 4})
    return folds


def _forecasts_of(model_result, clip, every: int, n_origins: int) -> tuple[list, dict[float, list[int]]]:
    """Forecasts of ``clip`` from up to ``n_origins`` origins, each as long as its longest horizon."""
    plan = bench.origin_plan(clip.n_frames, every, clip.frame_time, context_seconds=bench.CONTEXT_SECONDS,
                             horizons=bench.HORIZONS, max_origins=n_origins)  # fmt: skip
    longest: dict[int, int] = {}
    for h, origins in plan.items():
        for k in origins:
            longest[k] = max(longest.get(k, 0), bench.frames_for(h, every, clip.frame_time))
    out = [forecast_from_clip(model_result.model, model_result.spec, model_result.encoding, clip, k, longest[k],
                              context_seconds=bench.CONTEXT_SECONDS) for k in sorted(longest)]  # fmt: skip
    return out, plan


def _validation(train: list, every: int, seed: int, settings: dict[str, Any]) -> tuple[list, list, str]:
    """Validation models and forecasts from the training clips only (module docstring)."""
    if len(train) >= 2:  # leave one training clip out
        folds = [([c for j, c in enumerate(train) if j != i], clip) for i, clip in enumerate(train)]
        how = f"leave one of the {len(train)} training clips out"
    else:  # the two halves of the one training clip, each forecast by a model of the other
        clip = train[0]
        cut = (clip.n_frames // (2 * every)) * every
        halves = [clip.subsample(1, 0, cut), clip.subsample(1, cut, None)]
        folds = [([halves[1 - i]], halves[i]) for i in (0, 1)]
        how = "the two halves of the training clip, each forecast by a model of the other"
    models, forecasts = [], []
    for clips, held in folds:
        res = train_on_clips(clips, every=every, holdout=0.0, iters=settings["iters"], seed=seed,
                             latent=settings["latent"])  # fmt: skip
        fcs, _ = _forecasts_of(res, held, every, settings["validation_origins"])
        models += [res.model] * len(fcs)
        forecasts += fcs
    return models, forecasts, how


def run_fold(data: str, fold: dict[str, Any], seed: int, settings: dict[str, Any]) -> dict[str, Any]:
    """Train, fit the scales on validation forecasts, score the test clip's sampled forecasts."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(settings["blas_threads"]):
        return _run_fold(data, fold, seed, settings)


def _run_fold(data: str, fold: dict[str, Any], seed: int, settings: dict[str, Any]) -> dict[str, Any]:
    t0 = time.perf_counter()
    every = fold["every"]
    train = [bench.load_source(Path(data), c) for c in fold["train"]]
    test = bench.load_source(Path(data), fold["test"])
    result = train_on_clips(train, every=every, holdout=0.0, iters=settings["iters"], seed=seed,
                            latent=settings["latent"])  # fmt: skip
    models, val, how = _validation(train, every, seed, settings)
    fit = {"fitted_on": how, "seed": seed, "horizon": bench.frames_for(TARGET_HORIZON, every, test.frame_time)}
    scales = {
        "model's own": SamplingScales(**MODEL_SCALES, energy_score_mm=float("nan"),
                                      model_energy_score_mm=float("nan"), n_forecasts=0, n_frames=0),
        "scaled dynamics": fit_sampling_scales(models, val, observation_noises=(0.0,), per_context=False, **fit),
        "constant pose noise": fit_sampling_scales(models, val, per_context=False, **fit),
        "context pose noise": fit_sampling_scales(models, val, **fit),
        "fitted": fit_sampling_scales(models, val, residual_decays=RESIDUAL_DECAYS, **fit),
    }  # fmt: skip
    walk = GaussianRandomWalk.fit([pose_coordinates(c.subsample(every)) for c in train])
    forecasts, plan = _forecasts_of(result, test, every, bench.MAX_ORIGINS)
    hframes = {h: bench.frames_for(h, every, test.frame_time) for h in bench.HORIZONS}
    rng = np.random.default_rng(seed)
    cells = []
    for fc in forecasts:
        truth = pose_coordinates(fc.observed)
        n = truth.shape[0]
        last = pose_coordinates(test.subsample(1, fc.start - every, fc.start - every + 1))[0]
        draws = {RANDOM_WALK: walk.sample(last, n, settings["samples"], rng)}
        for name in VARIANTS:
            sampled = sample_forecast(result.model, fc, settings["samples"], np.random.default_rng([seed, fc.start]),
                                      **scales[name].kwargs(fc))  # fmt: skip
            draws[name] = np.stack([pose_coordinates(c) for c in sampled.samples])
        point = pose_coordinates(fc.predicted)
        for h, origins in plan.items():
            k = hframes[h]
            if fc.start not in origins or k > n:
                continue
            y = truth[:k]
            for name, S in draws.items():
                hits = interval_hits(S[:, :k], y, LEVELS)  # (levels, k, d)
                cells.append({
                    "group": fold["group"], "test": fold["test"], "seed": seed, "origin": fc.start,
                    "horizon_s": h, "frames": k, "forecast": name,
                    "coverage": hits.reshape(len(LEVELS), -1).mean(axis=1).tolist(),
                    "energy_score_mm": float(energy_score(S[:, :k], y).mean()),
                    "sample_mean_mpjpe_mm": _mpjpe(S[:, :k].mean(axis=0), y),
                    "mean_prediction_mpjpe_mm": _mpjpe(point[:k], y),
                })  # fmt: skip
    return {
        "fold": fold, "seed": seed, "seconds": time.perf_counter() - t0, "validation": how,
        "scales": {name: s.to_dict() for name, s in scales.items()},
        "n_validation_forecasts": len(val), "cells": cells,
        "context_misfit": float(np.mean([f.context_misfit for f in forecasts])),
        "validation_context_misfit": float(np.mean([f.context_misfit for f in val])),
    }  # fmt: skip


def _mpjpe(P: np.ndarray, Y: np.ndarray) -> float:
    """MPJPE (mm) of coordinates (frames, 3·(J-1))."""
    return float(np.linalg.norm((P - Y).reshape(P.shape[0], -1, 3), axis=2).mean())


# --------------------------------------------------------------------------- aggregation


def aggregate(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per task group × forecast × horizon: per test clip pooled, then averaged over clips."""
    cells = [c for r in runs for c in r["cells"]]
    rows = []
    for group in dict.fromkeys(c["group"] for c in cells):
        for name in (*VARIANTS, RANDOM_WALK):
            for h in bench.HORIZONS:
                mine = [c for c in cells if c["group"] == group and c["forecast"] == name and c["horizon_s"] == h]
                if not mine:
                    continue
                tests = sorted({c["test"] for c in mine})
                per_test = {t: [c for c in mine if c["test"] == t] for t in tests}
                coverage = np.mean([np.mean([c["coverage"] for c in cs], axis=0) for cs in per_test.values()], axis=0)
                rows.append({
                    "group": group, "forecast": name, "horizon_s": h, "test_clips": len(tests),
                    "forecasts": len(mine), "levels": list(LEVELS), "coverage": coverage.tolist(),
                    **{key: float(np.mean([np.mean([c[key] for c in cs]) for cs in per_test.values()]))
                       for key in ("energy_score_mm", "sample_mean_mpjpe_mm", "mean_prediction_mpjpe_mm")},
                })  # fmt: skip
    return rows


def _row(rows, group, name, h):
    return next((r for r in rows if r["group"] == group and r["forecast"] == name and r["horizon_s"] == h), None)


def targets(rows: list[dict[str, Any]]) -> list[str]:
    """The issue's targets for the fitted scales, met or missed."""
    out = []
    i50, i90 = LEVELS.index(0.5), LEVELS.index(0.9)
    for group in dict.fromkeys(r["group"] for r in rows):
        r = _row(rows, group, "fitted", TARGET_HORIZON)
        if r is not None:
            c50, c90 = r["coverage"][i50], r["coverage"][i90]
            out.append(f"- {group}, {TARGET_HORIZON:g} s: 90 % intervals cover {100 * c90:.1f} % (target 85-95 %: "
                       f"{'met' if 0.85 <= c90 <= 0.95 else '**missed**'}); 50 % intervals cover {100 * c50:.1f} % "
                       f"(target 40-60 %: {'met' if 0.40 <= c50 <= 0.60 else '**missed**'})")  # fmt: skip
        for h in bench.HORIZONS:
            a, b = _row(rows, group, "fitted", h), _row(rows, group, RANDOM_WALK, h)
            if a is None or b is None:
                continue
            ok = a["energy_score_mm"] < b["energy_score_mm"]
            out.append(f"- {group}, {h:g} s: energy score {a['energy_score_mm']:.0f} mm vs random walk "
                       f"{b['energy_score_mm']:.0f} mm ({'met' if ok else '**missed**'})")  # fmt: skip
    return out


def markdown(rows: list[dict[str, Any]], runs: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    i50, i90 = LEVELS.index(0.5), LEVELS.index(0.9)
    lines = [
        "# Calibration of sampled GPDM forecasts: new sequences (issue 13)",
        "",
        f"Command: `{meta['command']}`",
        "",
        f"Machine: {meta['machine']}; commit {meta['commit']}; {len(runs)} fold × seed run(s), "
        f"{meta['wall_seconds']:.0f} s wall clock.",
        "",
        "Targets (fitted scales; coverage of root-relative joint coordinates pooled over forecast frames "
        "1..h, averaged over the test clips; energy score against a Gaussian random walk fitted on the "
        "training clips):",
        "",
        *targets(rows),
        "",
        "## How it is measured",
        "",
        (__doc__ or "").split("Writes ``calibration.json``")[0].strip().replace("``", "`"),
        "",
        "## Coverage, energy score and point error",
        "",
        "| task | forecast | horizon | 50 % covers | 90 % covers | energy score (mm) | MPJPE of the sample "
        "mean (mm) | MPJPE of the mean prediction (mm) | forecasts |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['group']} | {r['forecast']} | {r['horizon_s']:g} s | {100 * r['coverage'][i50]:.1f} % | "
            f"{100 * r['coverage'][i90]:.1f} % | {r['energy_score_mm']:.1f} | {r['sample_mean_mpjpe_mm']:.1f} | "
            f"{r['mean_prediction_mpjpe_mm'] if r['forecast'] != RANDOM_WALK else float('nan'):.1f} | "
            f"{r['forecasts']} |"
        )
    lines += ["", "## Fitted scales per fold", "",
              "Validation coverage is that of the 50 % / 90 % intervals on the validation forecasts; the "
              "context misfit is the mean over the test clip's forecasts (1: a context like the training frames).",
              "", "| test clip | seed | validation | scaled dynamics s² (val. coverage) | constant pose noise s², c² "
              "(val. coverage) | fitted s², κ, ρ (val. coverage) | test context misfit | validation ES fitted / "
              "model's own (mm) | validation forecasts |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for run in runs:
        d, c, s = (run["scales"][k] for k in ("scaled dynamics", "constant pose noise", "fitted"))
        rho = s.get("residual_decay", 0.0)

        def cov(x):
            return " / ".join(f"{100 * v:.0f} %" for v in x["coverage"])

        lines.append(f"| {run['fold']['test']} | {run['seed']} | {run['validation']} | {d['variance_scale']:g} "
                     f"({cov(d)}) | {c['variance_scale']:g}, {c['observation_noise']:g} ({cov(c)}) | "
                     f"{s['variance_scale']:g}, {s['observation_noise']:.3g}, {rho:g} ({cov(s)}) | "
                     f"{run['context_misfit']:.0f} | "
                     f"{s['energy_score_mm']:.0f} / {s['model_energy_score_mm']:.0f} | "
                     f"{run['n_validation_forecasts']} |")  # fmt: skip
    lines += ["", "Reliability diagram (coverage against nominal level at 0.5 s): `calibration_reliability.png`.", ""]
    return "\n".join(lines)


def reliability_png(rows: list[dict[str, Any]], path: Path) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed (pip install '.[plots]'): no reliability diagram", file=sys.stderr)
        return False
    groups = list(dict.fromkeys(r["group"] for r in rows))
    fig, axes = plt.subplots(1, len(groups), figsize=(5 * len(groups), 4.6), squeeze=False)
    styles = {"model's own": ("tab:red", "o"), "scaled dynamics": ("tab:orange", "s"),
              "constant pose noise": ("tab:purple", "v"), "context pose noise": ("tab:cyan", "P"),
              "fitted": ("tab:blue", "D"),
              RANDOM_WALK: ("tab:gray", "^")}  # fmt: skip
    for ax, group in zip(axes[0], groups, strict=True):
        ax.plot([0, 1], [0, 1], color="black", lw=0.8, ls="--", label="calibrated")
        for name, (color, marker) in styles.items():
            r = _row(rows, group, name, TARGET_HORIZON)
            if r is not None:
                ax.plot(r["levels"], r["coverage"], color=color, marker=marker, ms=4, label=name)
        ax.set(xlim=(0, 1), ylim=(0, 1), xlabel="nominal level of the central interval", ylabel="empirical coverage",
               title=f"new sequence: {group}, frames 1..{TARGET_HORIZON:g} s")  # fmt: skip
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return True


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--data", default=os.environ.get("MOCAP_GPDM_DATA", "../shared/data/mocap"),
                   help="folder of the shared clips (default $MOCAP_GPDM_DATA)")  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("data/results/gpdm"))
    p.add_argument("--latent", default="se3")
    p.add_argument("--seeds", type=int, default=1)
    p.add_argument("--samples", type=int, default=100)
    p.add_argument("--validation-origins", type=int, default=3, help="origins per validation clip (default 3)")
    p.add_argument("--iters", type=int, default=2000)
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--quick", action="store_true", help="07_02 only")
    args = p.parse_args(argv)
    for name in ("seeds", "samples", "validation_origins", "iters", "jobs"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be at least 1")
    if not Path(args.data).is_dir():
        p.error(f"--data: no folder {args.data} (set MOCAP_GPDM_DATA to the shared clips)")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    settings = {"latent": args.latent, "samples": args.samples, "iters": args.iters,
                "validation_origins": args.validation_origins, "blas_threads": 1 if args.jobs > 1 else None}  # fmt: skip
    jobs = [(fold, seed) for fold in _folds(args.quick) for seed in range(args.seeds)]
    t0 = time.perf_counter()
    runs = []
    if args.jobs == 1:
        for fold, seed in jobs:
            runs.append(run_fold(args.data, fold, seed, settings))
            print(f"{fold['test']} seed {seed}: {runs[-1]['seconds']:.0f} s", flush=True)
    else:
        with ProcessPoolExecutor(args.jobs) as pool:
            futures = [pool.submit(run_fold, args.data, fold, seed, settings) for fold, seed in jobs]
            for f in futures:
                runs.append(f.result())
                print(f"{runs[-1]['fold']['test']} seed {runs[-1]['seed']}: {runs[-1]['seconds']:.0f} s", flush=True)
    rows = aggregate(runs)
    meta = {
        "command": "python scripts/evaluate_calibration.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}",
        "commit": bench._commit(), "wall_seconds": time.perf_counter() - t0, "settings": settings,
        "levels": list(LEVELS),
    }  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"meta": meta, "rows": rows, "runs": runs, "targets": targets(rows)}
    atomic_write_text(args.out / "calibration.json", json.dumps(doc, indent=1, default=float) + "\n")
    atomic_write_text(args.out / "calibration.md", markdown(rows, runs, meta))
    reliability_png(rows, args.out / "calibration_reliability.png")
    print("\n".join(targets(rows)))
    print(f"wrote {args.out / 'calibration.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
