"""The sparse (inducing-point) solver's part of ``scripts/bench_gpdm.py``.

1. **Cost per evaluation against N.** The se3 objective with its gradient, as a fit runs it
   (:meth:`GPDM.fit_objective` inside ``evaluating()``: second-order dynamics, the two GP
   terms side by side, the observation term in a worker process, one BLAS thread each), at N = 1000, 2000, 5000 and 10,000 frames, for the sparse solver with
   M inducing inputs per GP and (up to ``--exact-max`` frames) the exact one. Next to it,
   in the same rounds, the BLAS floor of the bound: per GP term the inverse of the M × M
   factor, one triangular product with the N × M cross-covariances and one N × M × M product
   (what any collapsed bound needs), and
   the two numpy Choleskys of the exact solver. The fitted exponent ``t ∝ N^p`` of each.
   The shared data has no single skeleton with 10,000 frames: the rows are CMU 131_01
   (walk) and 131_03 (hop) at their full 120 Hz, repeated as separate sequences.
2. **Accuracy and training time at N = 1000.** The benchmark of DESIGN.md §10 (*continue*
   task: the last 20 % of 131_01 at 120 Hz, forecast from up to 5 origins at 0.1, 0.25,
   0.5 and 1 s, MPJPE in mm; reconstruction MPJPE of the training frames and of the context
   frames before every origin, at the states inferred for them) for the exact
   model (at its default tolerance, and at the sparse solver's) and the sparse one, trained
   on 1000 frames: 80 % of 131_01 (795 frames) and of the first 256 frames of 131_03 (205 frames).
3. **10,000 frames.** 131_01 and 131_03 at 120 Hz as five sequences each (10,480 frames),
   se3, M inducing inputs: wall time of the fit, its iterations, the peak memory of the
   fit (a fresh subprocess; the sum of its own peak and its observation term's worker's)
   and the reconstruction error.
"""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import _timing as T
import numpy as np

LONG_CLIPS = ("bvh/cmu_131_01_walk.bvh", "bvh/cmu_131_03_hop.bvh")
SIZES = (1000, 2000, 5000, 10000)


def long_rows(data: Path, n_rows: int):
    """``n_rows`` training rows of 131_01 and 131_03 at full rate, repeated as sequences: (Y, starts)."""
    from mocap_gpdm.io import load_clip
    from mocap_gpdm.training import prepare_training

    clips = [load_clip(data / p) for p in LONG_CLIPS]
    copies = math.ceil(n_rows / sum(c.n_frames for c in clips))
    obs = prepare_training(clips * copies).obs  # ≥ 2096 rows: the sparse solver's frame limit applies
    starts = [int(s) for s in obs.sequence_starts if s <= n_rows - 3]
    return obs.Y[:n_rows], starts


def _bound_floor(n: int, m: int, rng: np.random.Generator):
    """Per term: ``L⁻¹`` of an m × m factor, ``K_fu L⁻ᵀ`` by one triangular product, one n × m × m product.

    The least BLAS work of any collapsed bound: the cross-covariances must meet the inducing
    inputs' factor once, and the gradient with respect to them is one n × m × m product. (A
    triangular solve in place of the inverse and the product costs twice as much with OpenBLAS.)
    """
    from mocap_gpdm.model._lapack import trmm_lower, trtri_lower

    K = rng.normal(size=(n, m))
    R = rng.normal(size=(m, m))
    L = np.tril(R) + 2.0 * m * np.eye(m)

    def run() -> None:
        for _ in range(2):
            L_inv = L.copy()
            trtri_lower(L_inv)
            At = trmm_lower(L_inv, K.copy(), right=True, transpose=True)
            At @ R

    return run


def evaluation_scaling(data: Path, m: int, sizes, exact_max: int, rounds: int, warmup: int) -> list[dict[str, Any]]:
    from mocap_gpdm.training import make_gpdm

    rng = np.random.default_rng(0)
    rows = []
    for n in sizes:
        Y, starts = long_rows(data, n)
        sides: dict[str, Any] = {}
        parallel = False
        with contextlib.ExitStack() as running:
            for label, inducing in ((f"sparse M = {m}", m), ("exact", 0)):
                if inducing == 0 and n > exact_max:
                    continue
                obj, x0 = make_gpdm("se3", inducing=inducing).fit_objective(Y, starts)
                parallel = obj.parallel
                running.enter_context(obj.evaluating())  # as a fit runs it: BLAS threads, the term's worker
                sides[label] = lambda obj=obj, x0=x0: obj(x0)
            sides["BLAS floor of the bound"] = _bound_floor(n, m, rng)
            if n <= exact_max:
                A = rng.normal(size=(n, n))
                K = A @ A.T / n + np.eye(n)
                sides["two Choleskys"] = lambda K=K: (np.linalg.cholesky(K), np.linalg.cholesky(K[1:, 1:]))
            blas = T.blas_description()
            tm = T.interleaved(sides, rounds, warmup)
        row = {"n": n, "d": int(Y.shape[1]), "sequences": len(starts), "blas": blas, "parallel": parallel,
               "rounds": tm.rounds}  # fmt: skip
        for name in sides:
            row[name] = (tm.min(name), tm.median(name))
        row["sparse ÷ floor"] = tm.ratio(f"sparse M = {m}", "BLAS floor of the bound")
        if "exact" in sides:
            row["exact ÷ Choleskys"] = tm.ratio("exact", "two Choleskys")
            row["exact ÷ sparse"] = tm.ratio("exact", f"sparse M = {m}")
        print(f"N = {n} ({row['sequences']} sequences, D = {row['d']}; {blas})")
        for name in sides:
            print(f"  {tm.side_line(name)}")
        for key in ("sparse ÷ floor", "exact ÷ Choleskys", "exact ÷ sparse"):
            if key in row:
                print(f"    {row[key].line()}")
        rows.append(row)
    return rows


def exponent(rows: list[dict[str, Any]], side: str) -> float | None:
    """Least-squares slope of log(median time) against log N over the sizes that have ``side``."""
    pts = [(r["n"], r[side][1]) for r in rows if side in r]
    if len(pts) < 2:
        return None
    n, t = np.log(np.array(pts)).T
    return float(np.polyfit(n, t, 1)[0])


# --------------------------------------------------------------------------- accuracy at N = 1000
def _fits_at_1000(m: int, iters: int):
    """The benchmark module, experiment, settings and ``(label, model spec)`` of the three fits at N = 1000."""
    import evaluate_gpdm as bench

    from mocap_gpdm.model.gpdm import SPARSE_TOL

    bench.CLIPS["131_01@120"] = bench.ClipSource("bvh/cmu_131_01_walk.bvh", 0, None, 1, "120 Hz, all 994 frames")
    bench.CLIPS["131_03@120"] = bench.ClipSource("bvh/cmu_131_03_hop.bvh", 0, 256, 1, "120 Hz, frames 0:256")
    exp = bench.Experiment("continue/131_01@120", "continue", "131_01@120", ("131_01@120", "131_03@120"),
                           bench.HOLDOUT, 1, "131_01@120")  # fmt: skip
    settings = {"iters": iters, "horizons": list(bench.HORIZONS), "context": bench.CONTEXT_SECONDS,
                "max_origins": bench.MAX_ORIGINS, "share_origins": True}  # fmt: skip
    solvers = (("exact", "se3+inducing=0"), (f"exact at tol {SPARSE_TOL:g}", f"se3+inducing=0+tol={SPARSE_TOL!r}"),
               (f"sparse M = {m}", f"se3+inducing={m}"))  # fmt: skip
    return bench, exp, settings, solvers


def accuracy_at_1000(data: Path, m: int, iters: int, seed: int, rounds: int = 2) -> dict[str, Any]:
    """Exact and sparse fits on 1000 frames, scored by the benchmark of DESIGN.md §10.

    Three fits: the exact solver at its default tolerance, the exact solver at the sparse
    solver's (the same stopping rule for both), the sparse solver. They run in ``rounds``
    interleaved rounds (forward | backward | ...), so that each round's ratios compare fits
    that ran next to each other: the machine's speed drifts by tens of percent over minutes.
    The scores are the first round's (a fit is deterministic for a seed; the later rounds only
    time).
    """
    bench, exp, settings, solvers = _fits_at_1000(m, iters)
    out: dict[str, Any] = {}
    for r in range(rounds):
        for label, spec in solvers if r % 2 == 0 else solvers[::-1]:
            rec = bench.run_fit(str(data), exp, spec, seed, settings)
            fit = rec["fit"]
            if label in out:
                out[label]["round_seconds"].append(fit["seconds"])
                continue
            errors = {h: float(np.mean([c["mpjpe_mm"] for c in rec["cells"] if c["horizon_s"] == h]))
                      for h in bench.HORIZONS}  # fmt: skip
            out[label] = {"round_seconds": [fit["seconds"]], "iterations": fit["iterations"],
                          "converged": fit["converged"], "n_train_frames": fit["n_train_frames"],
                          "reconstruction_mm": fit["reconstruction_mpjpe_mm"], "forecast_mm": errors,
                          "context_reconstruction_mm": fit["context_reconstruction_mm"],
                          "origins": {h: len(v) for h, v in fit["origins"].items()}}  # fmt: skip
            print(f"{label}: {fit['n_train_frames']} frames, {fit['seconds']:.1f} s, {fit['iterations']} iterations, "
                  f"reconstruction {fit['reconstruction_mpjpe_mm']:.2f} mm, forecast "
                  + ", ".join(f"{h:g} s {e:.1f}" for h, e in errors.items()) + " mm", flush=True)  # fmt: skip
    exact, same_tol, sparse = (out[label]["round_seconds"] for label, _ in solvers)
    for r in out.values():
        r["seconds"] = float(np.median(r["round_seconds"]))
    out["ratios"] = [e / s for e, s in zip(exact, sparse, strict=True)]
    out["ratios_same_tol"] = [e / s for e, s in zip(same_tol, sparse, strict=True)]
    print(f"exact ÷ sparse training time per round: {', '.join(f'{x:.2f}' for x in out['ratios'])}; at the same "
          f"tolerance: {', '.join(f'{x:.2f}' for x in out['ratios_same_tol'])}", flush=True)  # fmt: skip
    return out


def seeds_at_1000(data: Path, m: int, iters: int, seeds: list[int]) -> list[dict[str, Any]]:
    """The three fits of :func:`accuracy_at_1000` once per seed (in the order of the seed's parity).

    A seed changes the start by 10 % of the latents' spread (DESIGN.md §10), and with it the
    optimiser's path and the number of iterations of every solver; the rounds of
    :func:`accuracy_at_1000` repeat one path. Per seed: seconds and iterations of each fit,
    the exact ÷ sparse ratios, and the sparse model's 1 s forecast error over the exact one's.
    """
    bench, exp, settings, solvers = _fits_at_1000(m, iters)
    rows = []
    for k, seed in enumerate(seeds):
        fits = {}
        for label, spec in solvers if k % 2 == 0 else solvers[::-1]:
            rec = bench.run_fit(str(data), exp, spec, seed, settings)
            forecast = float(np.mean([c["mpjpe_mm"] for c in rec["cells"] if c["horizon_s"] == max(bench.HORIZONS)]))
            fits[label] = {"seconds": rec["fit"]["seconds"], "iterations": rec["fit"]["iterations"],
                           "forecast_mm": forecast}  # fmt: skip
        e, s_, sp = (fits[lab] for lab, _ in solvers)
        row = {
            "seed": seed,
            "fits": fits,
            "ratio": e["seconds"] / sp["seconds"],
            "ratio_same_tol": s_["seconds"] / sp["seconds"],
            "forecast_ratio": sp["forecast_mm"] / e["forecast_mm"],
        }
        rows.append(row)
        print(
            f"seed {seed}: "
            + ", ".join(f"{lab} {f['seconds']:.1f} s ({f['iterations']} it)" for lab, f in fits.items())
            + f"; exact ÷ sparse {row['ratio']:.2f}, at the same tolerance {row['ratio_same_tol']:.2f}",
            flush=True,
        )
    return rows


# --------------------------------------------------------------------------- 10,000 frames
def long_fit(data: Path, m: int, copies: int, iters: int) -> dict[str, Any]:
    """The 10k-frame fit in a fresh interpreter (its peak memory is the fit's own and its worker's)."""
    cmd = [sys.executable, str(Path(__file__).resolve()), str(data), str(m), str(copies), str(iters)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"the long fit failed:\n{proc.stderr[-4000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    print(f"{result['n_frames']} frames ({result['sequences']} sequences) × {result['n_dims']} dims, M = {m}: "
          f"{result['seconds']:.1f} s, {result['iterations']} iterations (converged {result['converged']}), "
          f"peak memory {result['peak_mb']:.0f} MB, reconstruction {result['reconstruction_mm']:.2f} mm", flush=True)  # fmt: skip
    return result


def _long_fit_worker(data: Path, m: int, copies: int, iters: int) -> None:
    import resource

    from mocap_gpdm.io import load_clip
    from mocap_gpdm.training import evaluate_fit, fit_gpdm, make_gpdm, prepare_training

    clips = [load_clip(data / p) for p in LONG_CLIPS] * copies
    train = prepare_training(clips, inducing=m)
    model = make_gpdm("se3", inducing=m)
    seconds = fit_gpdm(train, model, iters=iters)
    report = evaluate_fit(train, model, {"latent": "se3", "seed": 0}, seconds).report
    print(json.dumps({
        "n_frames": int(train.obs.Y.shape[0]), "n_dims": int(train.obs.Y.shape[1]), "sequences": len(clips),
        "seconds": seconds, "iterations": model.report_.iterations, "evaluations": model.report_.evaluations,
        "converged": model.report_.converged, "message": model.report_.message,
        # the fit's process and its observation term's worker (the sum of their peaks: an upper bound)
        "peak_mb": sum(resource.getrusage(who).ru_maxrss for who in (resource.RUSAGE_SELF,
                                                                      resource.RUSAGE_CHILDREN)) / 1024,
        "reconstruction_mm": report["reconstruction_mpjpe_mm"], "solver": report["solver"],
        "inducing_points": report["inducing_points"],
    }))  # fmt: skip


# --------------------------------------------------------------------------- markdown
def markdown(scaling, accuracy, long, m: int, seeds: list[dict[str, Any]] | None = None) -> list[str]:
    lines = ["", "## Sparse solver (inducing points)", ""]
    if scaling:
        lines += [
            f"Objective + gradient of the se3 GPDM (second order, D = {scaling[0]['d']}) as a fit runs it (the two GP "
            f"terms side by side, the observation term in a worker process: {scaling[0]['parallel']}), rows of CMU 131_01 and 131_03 at 120 Hz repeated as "
            "sequences (the shared data has no single skeleton with 10,000 frames). Floor = per GP term the "
            f"inverse of the {m} × {m} factor, one triangular product with the N × {m} cross-covariances and one "
            f"N × {m} × {m} product. "
            f"{scaling[0]['rounds']} interleaved rounds; min / median.",
            "",
            f"| N | sequences | sparse M = {m} | BLAS floor of the bound | sparse ÷ floor, median | exact "
            "| two Choleskys | exact ÷ Choleskys, median | exact ÷ sparse, median |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for r in scaling:
            sp, fl = r[f"sparse M = {m}"], r["BLAS floor of the bound"]

            def cell(key, r=r):
                return f"{T.fmt_seconds(r[key][0])} / {T.fmt_seconds(r[key][1])}" if key in r else "n/a"

            ratio = {k: (f"{r[k].median:.2f}" if k in r else "n/a")
                     for k in ("sparse ÷ floor", "exact ÷ Choleskys", "exact ÷ sparse")}  # fmt: skip
            lines.append(
                f"| {r['n']} | {r['sequences']} | {T.fmt_seconds(sp[0])} / {T.fmt_seconds(sp[1])} "
                f"| {T.fmt_seconds(fl[0])} / {T.fmt_seconds(fl[1])} | {ratio['sparse ÷ floor']} | {cell('exact')} "
                f"| {cell('two Choleskys')} | {ratio['exact ÷ Choleskys']} | {ratio['exact ÷ sparse']} |"
            )
        p_sparse, p_exact = exponent(scaling, f"sparse M = {m}"), exponent(scaling, "exact")
        lines += ["", f"Fitted exponent of the median time, t ∝ N^p: sparse p = {p_sparse:.2f}"
                  + (f", exact p = {p_exact:.2f} (over the sizes it ran)" if p_exact is not None else "") + "."]  # fmt: skip
    if accuracy:
        from mocap_gpdm.model.gpdm import EXACT_TOL, SPARSE_TOL

        exact, sparse = accuracy["exact"], accuracy[f"sparse M = {m}"]
        per_round, same_tol = accuracy["ratios"], accuracy["ratios_same_tol"]
        horizons = list(exact["forecast_mm"])
        lines += [
            "",
            f"Accuracy and training time at N = {exact['n_train_frames']} (DESIGN.md §10, *continue* task on the last "
            "20 % of 131_01 at 120 Hz; trained on 80 % of 131_01 and of 131_03 frames 0:256; seed 0). The fits ran in "
            f"{len(per_round)} interleaved rounds (forward | backward | ...); training s is the median over the "
            "rounds, and each round's exact ÷ sparse ratio compares fits that ran next to each other. Each solver at "
            f"its default tolerance (exact {EXACT_TOL:g}, sparse {SPARSE_TOL:g}): "
            + ", ".join(f"{x:.2f}" for x in per_round) + f" (median {float(np.median(per_round)):.2f}); both at "
            f"{SPARSE_TOL:g}: " + ", ".join(f"{x:.2f}" for x in same_tol)
            + f" (median {float(np.median(same_tol)):.2f}).",
            "",
            "Reconstruction: MPJPE of the model's mean at the learned states of its training frames; context "
            "reconstruction: of the test clip's context frames (the 0.25 s before every origin, which the forecast "
            "sees) at the states inferred for them, as in DESIGN.md §10.",
            "",
            "| solver | training s (rounds) | iterations | reconstruction mm | context reconstruction mm | "
            + " | ".join(f"forecast {h:g} s mm" for h in horizons) + " |",
            "| --- | ---: | ---: | ---: | ---: | " + " | ".join("---:" for _ in horizons) + " |",
        ]  # fmt: skip
        for label, r in ((k, v) for k, v in accuracy.items() if not k.startswith("ratios")):
            rounds = ", ".join(f"{x:.1f}" for x in r["round_seconds"])
            lines.append(f"| {label} | {r['seconds']:.1f} ({rounds}) | {r['iterations']} | {r['reconstruction_mm']:.2f} | "
                         f"{r['context_reconstruction_mm']:.1f} | " + " | ".join(f"{r['forecast_mm'][h]:.1f}" for h in horizons) + " |")  # fmt: skip
        ratios = [sparse["reconstruction_mm"] / exact["reconstruction_mm"],
                  sparse["context_reconstruction_mm"] / exact["context_reconstruction_mm"]]  # fmt: skip
        ratios += [sparse["forecast_mm"][h] / exact["forecast_mm"][h] for h in horizons]
        lines.append(
            f"| sparse ÷ exact | {1 / float(np.median(per_round)):.2f} (exact is "
            f"{float(np.median(per_round)):.1f}× slower, median of the rounds) | | "
            + " | ".join(f"{x:.3f}" for x in ratios)
            + " |"
        )
    if seeds:
        labels = list(seeds[0]["fits"])
        lines += [
            "",
            "The same three fits once per seed (the seed moves the start by 10 % of the latents' spread, and with it "
            "every solver's path and iteration count; the rounds above repeat seed 0's path):",
            "",
            "| seed | " + " | ".join(f"{lab} s (iterations)" for lab in labels)
            + " | exact ÷ sparse | at the same tolerance | sparse ÷ exact, 1 s forecast |",
            "| ---: | " + " | ".join("---:" for _ in labels) + " | ---: | ---: | ---: |",
        ]  # fmt: skip
        for r in seeds:
            lines.append(f"| {r['seed']} | " + " | ".join(f"{r['fits'][lab]['seconds']:.1f} ({r['fits'][lab]['iterations']})"
                                                      for lab in labels)
                         + f" | {r['ratio']:.2f} | {r['ratio_same_tol']:.2f} | {r['forecast_ratio']:.3f} |")  # fmt: skip
    if long:
        lines += [
            "",
            f"{long['n_frames']} training frames (131_01 and 131_03 at 120 Hz, five sequences each), se3, "
            f"M = {m}, in a fresh process: **{long['seconds']:.1f} s** to train ({long['iterations']} iterations, "
            f"{long['evaluations']} evaluations, converged: {long['converged']}), peak memory "
            f"**{long['peak_mb']:.0f} MB** (the fit's process and its observation term's worker, their peaks "
            f"added), reconstruction {long['reconstruction_mm']:.2f} mm MPJPE.",
        ]
    return lines


if __name__ == "__main__":  # the long fit's worker process
    _long_fit_worker(Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]))
