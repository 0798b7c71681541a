"""Forecasting real walks with the GPDM over dual quaternions, its Euclidean baseline, and three baselines.

Clips (from ``--data``, default ``$MOCAP_GPDM_DATA``): CMU 07_01 in Wang's setting
(frames 1:2:260, i.e. 130 frames at 60 Hz) and CMU 02_01 (every second frame, 172 frames
at 60 Hz). Each model trains on the first 80 % of the frames and forecasts the rest with
its mean dynamics, from the last training state (``mocap_gpdm.training.train_on_clips``,
the pipeline of ``mocap-gpdm train --every 2 --holdout 0.2``):

* ``euclidean/rbf``: Wang, Fleet and Hertzmann's GPDM, 3-D latent, RBF observation and
  RBF + linear dynamics kernels;
* ``so3/chordal`` and ``so3/arc``: rotation latents with the positive definite chordal
  kernel and the paper's arc kernel (eq. 10);
* ``se3/se3`` and ``se3/mag``: pose latents (dual quaternions) with the positive definite
  SE(3) kernel and the paper's k_mag (eq. 22);

each for ``--seeds`` seeds (the seed perturbs the PCA initialisation by 1 % of its
spread), next to the baselines of ``mocap_gpdm.predictions`` (freeze the last training
frame, constant velocity, nearest-neighbour continuation matched on root-relative joint
positions over 0.25 s, the mean frame), which need no seed. Errors are MPJPE in mm at the
horizons 0.1, 0.25 and 0.5 s and over the whole held-out tail (DESIGN.md §10).

Writes ``results.json`` (every fit, the baselines and the machine) and ``results.md``
(mean ± sd over seeds) into ``--out``. ``--resume`` keeps the fits an earlier run of the
same settings finished.

Run ``OPENBLAS_NUM_THREADS=1 python scripts/evaluate_gpdm.py --out data/results/gpdm``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from mocap_gpdm.atomic import atomic_write_text

MODELS = (("euclidean", "rbf"), ("so3", "chordal"), ("so3", "arc"), ("se3", "se3"), ("se3", "mag"))
PAPER_KERNELS = {"arc", "mag"}
#: clip name → (AMC file below --data, frames kept before --every 2)
CLIPS = {"07_01": ("asfamc/07_01.amc", slice(0, 260)), "02_01": ("asfamc/02_01.amc", slice(None))}
#: forecast horizons (s) of the table; "whole" is the whole held-out tail
HORIZONS = ("0.1", "0.25", "0.5", "whole")
METRICS = (
    ("reconstruction_mpjpe_mm", "recon. mm"),
    ("forecast_rmse", "forecast RMSE (obs.)"),
    *((f"mpjpe_{h}", f"MPJPE {h}{' s' if h != 'whole' else ''}") for h in HORIZONS),
)
EVERY, HOLDOUT = 2, 0.2


def load(data: Path, name: str):
    from mocap_gpdm.io import load_clip

    path, rows = CLIPS[name]
    clip = load_clip(data / path)
    return clip.subsample(1, rows.start or 0, rows.stop)


def fit_cell(data: str, clip_name: str, latent: str, kernel: str, seed: int, iters: int) -> dict:
    """One fit; returns its row (metrics, fit statistics and the baselines of its clip)."""
    from mocap_gpdm.training import train_on_clips

    clip = load(Path(data), clip_name)
    r = train_on_clips([clip], latent=latent, kernel=kernel, every=EVERY, holdout=HOLDOUT, seed=seed, iters=iters)
    rep = r.report
    row = {"clip": clip_name, "latent": latent, "kernel": kernel, "seed": seed}
    keys = ["reconstruction_mpjpe_mm", "forecast_rmse", "reconstruction_rmse", "objective", "iterations",
            "converged", "seconds"]  # fmt: skip
    row.update({k: rep[k] for k in keys})
    row.update(n_train=rep["n_frames"], n_forecast=rep["forecast_frames"], n_dims=rep["n_dims"], message=rep["message"])
    row["min_eig"] = rep.get("observation_kernel_min_eig")
    row["baselines"] = {}
    for h in HORIZONS:
        match = [f for f in rep["forecast"] if (f["whole"] if h == "whole" else f["frames"] == round(float(h) * 60))]
        row[f"mpjpe_{h}"] = match[0]["mpjpe_mm"] if match else None
        for name, value in (match[0]["baselines"] if match else {}).items():
            row["baselines"].setdefault(name, {})[f"mpjpe_{h}"] = value
    return row


def _key(row: dict) -> tuple:
    return (row["clip"], row["latent"], row["kernel"], int(row["seed"]))


def _mean_sd(values: list[float | None]) -> str:
    if any(v is None for v in values):
        return "n/a"
    v = np.asarray(values, dtype=np.float64)
    return f"{v.mean():.3g} ± {v.std(ddof=1) if v.size > 1 else 0.0:.2g}"


def markdown(rows: list[dict], meta: dict) -> str:
    out = ["# GPDM forecasts of real walks", ""]
    out += [f"Command: `{meta['command']}`", "", f"Machine: {meta['machine']}", ""]
    out += [
        f"Training on the first {100 * (1 - HOLDOUT):.0f} % of each clip (every {EVERY}nd frame, 60 Hz), "
        "forecasting the rest with the mean dynamics from the last training frame. MPJPE: mean per-joint "
        "position error (mm, root-relative, root excluded; DESIGN.md §10) over the forecast frames up to each "
        "horizon (n/a: the held-out tail is shorter); RMSE in observation units (radians for joint angles, "
        "differences wrapped; file units per frame for the root velocity). "
        f"Mean ± sd over {meta['seeds']} seeds (the seed perturbs the PCA start by 1 %: a weak test of "
        "stability). The baselines are deterministic; the nearest neighbour is matched on root-relative "
        "joint positions over the last 0.25 s of training frames.",
        "",
    ]
    for clip in CLIPS:
        cells = [r for r in rows if r["clip"] == clip]
        if not cells:
            continue
        first = cells[0]
        out += [f"## {clip} ({first['n_train']} training and {first['n_forecast']} forecast frames, "
                f"D = {first['n_dims']})", ""]  # fmt: skip
        head = "| model | " + " | ".join(label for _, label in METRICS)
        out += [head + " | objective | iterations | converged | seconds | min. eigenvalue |"]
        out += ["|" + " --- |" * (len(METRICS) + 6)]
        for latent, kernel in MODELS:
            group = [r for r in cells if r["latent"] == latent and r["kernel"] == kernel]
            if not group:
                continue
            name = f"{latent}/{kernel}" + (" (paper)" if kernel in PAPER_KERNELS else "")
            vals = [_mean_sd([r[k] for r in group]) for k, _ in METRICS]
            eig = [r["min_eig"] for r in group if r["min_eig"] is not None]
            out += [
                f"| {name} | " + " | ".join(vals) + f" | {_mean_sd([r['objective'] for r in group])} "
                f"| {np.mean([r['iterations'] for r in group]):.0f} | {sum(r['converged'] for r in group)}/{len(group)} "
                f"| {np.mean([r['seconds'] for r in group]):.1f} | {f'{min(eig):.2g}' if eig else '(PD)'} |"
            ]
        for name, b in first["baselines"].items():
            vals = ["—", "—"] + [f"{b[k]:.3g}" if k in b else "n/a" for k, _ in METRICS[2:]]
            out += [f"| baseline: {name.replace('_', ' ')} | " + " | ".join(vals) + " | | | | | |"]
        out += [""]
    out += [
        "min. eigenvalue: the smallest eigenvalue of the paper kernel's Gram matrix at the learned latents "
        "(the lowest over seeds; negative: indefinite, DESIGN.md errata 1); (PD): a positive definite kernel.",
        "",
    ]
    return "\n".join(out)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    default_data = os.environ.get(
        "MOCAP_GPDM_DATA", str(Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap")
    )
    p.add_argument("--data", type=Path, default=Path(default_data), help="folder with asfamc/07_01.amc etc.")
    p.add_argument("--out", type=Path, default=Path("data/results/gpdm"))
    p.add_argument("--clips", default=",".join(CLIPS), help="comma-separated subset of " + ", ".join(CLIPS))
    p.add_argument("--models", default=",".join(f"{a}/{b}" for a, b in MODELS), help="latent/kernel pairs")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--iters", type=int, default=5000, help="L-BFGS-B iteration cap (a safety net)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--resume", action="store_true", help="keep the fits of an earlier run in --out")
    args = p.parse_args(argv)
    args.clips = [c for c in args.clips.split(",") if c]
    unknown = [c for c in args.clips if c not in CLIPS]
    if unknown:
        p.error(f"--clips: unknown {unknown}; choose from {list(CLIPS)}")
    args.models = [tuple(m.split("/")) for m in args.models.split(",") if m]
    bad = [m for m in args.models if m not in MODELS]
    if bad:
        p.error(f"--models: unknown {bad}; choose from {[f'{a}/{b}' for a, b in MODELS]}")
    if args.seeds < 1 or args.jobs < 1:
        p.error("--seeds and --jobs must be positive")
    for name in args.clips:
        if not (args.data / CLIPS[name][0]).exists():
            p.error(f"{args.data / CLIPS[name][0]} not found: set MOCAP_GPDM_DATA or --data")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    results = args.out / "results.json"
    meta = {
        "command": "python scripts/evaluate_gpdm.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}",
        "seeds": args.seeds,
        "iters": args.iters,
    }
    rows: list[dict] = []
    if args.resume and results.exists():
        rows = json.loads(results.read_text(encoding="utf-8"))["fits"]
    done = {_key(r) for r in rows}
    todo = [(c, lat, k, s) for c in args.clips for lat, k in args.models for s in range(args.seeds)]
    todo = [t for t in todo if t not in done]
    args.out.mkdir(parents=True, exist_ok=True)

    def save() -> None:
        atomic_write_text(results, json.dumps({"meta": meta, "fits": rows}, indent=1) + "\n")
        atomic_write_text(args.out / "results.md", markdown(rows, meta))

    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {pool.submit(fit_cell, str(args.data), *t, args.iters): t for t in todo}
        for i, future in enumerate(as_completed(futures), 1):
            row = future.result()
            rows.append(row)
            rows.sort(key=_key)
            save()
            print(
                f"[{i}/{len(todo)}] {row['clip']} {row['latent']}/{row['kernel']} seed {row['seed']}: "
                f"forecast MPJPE {row['mpjpe_whole']:.1f} mm, {row['iterations']} iterations "
                f"({'converged' if row['converged'] else 'not converged'}), {row['seconds']:.1f} s",
                flush=True,
            )
    save()
    print(f"wrote {results} and {args.out / 'results.md'} in {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
