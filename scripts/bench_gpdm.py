"""Cost of the GPDM objective with its gradient, and the wall time of a real fit.

1. For N ∈ {130, 1000} frames (``--sizes``) and D = 60 observation columns, the time of
   one objective with its full gradient (latents and hyperparameters) against the time of
   the two Cholesky factorisations it needs (an N×N and an (N-1)×(N-1) numpy Cholesky, in
   the same process). Target ≤ 5. Next to it, the same ratio for the bare LAPACK work that
   any exact gradient needs: per GP term a factorisation, the solve for α, the inverse
   ``K⁻¹`` (potri) and ``W = ααᵀ - c K⁻¹`` (the "floor"); at small N that floor alone
   exceeds 5, since the inverse and the solves cost more than the factorisations.
2. The wall time to train on CMU 07_01 in Wang's setting (frames 1:2:260, 80 % for
   training) for the ``euclidean``, ``so3`` and ``se3`` latents (target: under a minute),
   read from ``--data`` (default ``$MOCAP_GPDM_DATA``).

Timing (``scripts/_timing.py``): every side is warmed up, then the sides are timed in
interleaved rounds (A, B | B, A | ...) under the same BLAS thread limits (default: what the
fit uses, one thread below 2048 frames); per side the min and the median over the rounds,
and the ratio **objective time / two-Cholesky time** (and floor / two Choleskys) as the min
and the median of the per-round ratios.

3. The sparse (inducing-point) solver (``scripts/_bench_sparse.py``): time per evaluation
   at N = 1000, 2000, 5000 and 10,000 against the BLAS floor of the bound and against the
   exact solver, with the fitted exponent; exact against sparse (M = 200) at N = 1000 on
   the benchmark of DESIGN.md §10 (interleaved rounds of seed 0, and one round of each of
   ``--sparse-fit-seeds``); and a 10,000-frame fit's wall time and peak memory.

Run ``python scripts/bench_gpdm.py`` (writes ``data/results/bench_gpdm.md``, about 20 minutes
on 2 cores; ``--no-sparse-fits`` leaves out the fits of part 3: two interleaved rounds of the exact and
the sparse fit at N = 1000, one per further seed, and the 10,000-frame fit, about 15 of them);
``--quick`` uses N = 130 only, 3 rounds and one fit round, and sparse sizes 1000 and 2000
without the fits.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import _bench_sparse as sparse
import _timing as T
import numpy as np
import scipy.linalg as sla

from mocap_gpdm.model.gpdm import GPDM
from mocap_gpdm.model.gpdm_objective import GPDMObjective


def lapack_floor(Ka: np.ndarray, Kb: np.ndarray, Ta: np.ndarray, Tb: np.ndarray) -> None:
    """Factorisation, solve, inverse and W of both GP terms: the LAPACK work of one exact gradient."""
    for K, targets in ((Ka, Ta), (Kb, Tb)):
        L = sla.cholesky(K, lower=True, check_finite=False)
        alpha = sla.cho_solve((L, True), targets, check_finite=False)
        inv, _ = sla.lapack.dpotri(L, lower=1)
        W = inv + inv.T
        W *= -targets.shape[1]
        W += alpha @ alpha.T


def objective_ratio(n: int, d: int, args) -> list[dict]:
    rng = np.random.default_rng(0)
    t = np.linspace(0, 8 * np.pi, n)
    Y = np.sin(t[:, None] * rng.uniform(0.5, 2, d) + rng.uniform(0, 6, d)) + 0.05 * rng.normal(size=(n, d))
    A, B = rng.normal(size=(n, n)), rng.normal(size=(n - 1, n - 1))
    Ka, Kb = A @ A.T / n + np.eye(n), B @ B.T / n + np.eye(n - 1)
    Yn = (Y - Y.mean(0)) / Y.std(0)
    sides = {"two Choleskys": lambda: (np.linalg.cholesky(Ka), np.linalg.cholesky(Kb))}
    for latent in ("euclidean", "se3"):
        model = GPDM(latent)
        obj = GPDMObjective(model.latent, Yn, [0], *model.initial_kernels())
        x = obj.pack(model.initial_params(Y))
        sides[f"objective {latent}"] = lambda obj=obj, x=x: obj(x)
        if latent == "euclidean":
            V = rng.normal(size=(n - 1, model.latent.dof))
            sides["LAPACK floor"] = lambda V=V: lapack_floor(Ka, Kb, Yn, V)
    threads = T.resolve_threads(args.blas_threads, n)
    with T.blas_limits(threads):  # the same BLAS setting the fit uses, for every side
        blas = T.blas_description()
        tm = T.interleaved(sides, args.rounds, args.warmup)
    floor = tm.ratio("LAPACK floor", "two Choleskys")
    print(f"N = {n}, D = {d} (BLAS: {blas}); ratios = side time / two-Cholesky time")
    print(f"  {tm.side_line('two Choleskys')}")
    print(f"  {tm.side_line('LAPACK floor')}\n    {floor.line()}")
    rows = []
    for latent in ("euclidean", "se3"):
        name = f"objective {latent}"
        r = tm.ratio(name, "two Choleskys")
        print(f"  {tm.side_line(name, name + ' + gradient')}\n    {r.line()}")
        rows.append({"n": n, "d": d, "latent": latent, "threads": threads, "blas": blas,
                     "objective": (tm.min(name), tm.median(name)),
                     "cholesky": (tm.min("two Choleskys"), tm.median("two Choleskys")),
                     "ratio": r, "floor": floor, "rounds": tm.rounds})  # fmt: skip
    return rows


def train_07_01(data: Path, args) -> tuple[list[dict], str]:
    from mocap_gpdm.io import load_clip
    from mocap_gpdm.observations import observations_from_clip

    amc = data / "asfamc" / "07_01.amc"
    if not amc.exists():
        print(f"{amc} not found: skipping the 07_01 fit (set MOCAP_GPDM_DATA or --data)")
        return [], ""
    clip = load_clip(amc).subsample(2, 0, 260)
    Y = observations_from_clip(clip, root="heading_velocity").Y
    n_train = int(0.8 * len(Y))
    models = {}

    def fit(latent):
        models[latent] = GPDM(latent).fit(Y[:n_train])

    latents = ("euclidean", "so3", "se3")
    # GPDM.fit sets its own BLAS threads (one below 2048 frames), as a user's fit does
    tm = T.interleaved({lat: (lambda lat=lat: fit(lat)) for lat in latents}, args.fit_rounds, args.warmup, number=1)
    rows = []
    for latent in latents:
        r = models[latent].report_
        rows.append({"latent": latent, "min": tm.min(latent), "median": tm.median(latent),
                     "iterations": r.iterations, "converged": r.converged})  # fmt: skip
        print(f"07_01 ({n_train} of {len(Y)} frames, D = {Y.shape[1]}), {tm.side_line(latent)}, "
              f"{r.iterations} iterations, converged {r.converged}")  # fmt: skip
    return rows, f"CMU 07_01, {n_train} training frames, D = {Y.shape[1]}"


def markdown(ratios: list[dict], fits: list[dict], fit_title: str, args, argv, load) -> list[str]:
    blas = "; ".join(sorted({f"N = {r['n']}: {r['blas']}" for r in ratios}))
    lines = T.markdown_header("GPDM objective and training time", T.command_line("bench_gpdm.py", argv), blas,
                              load, args.warmup)  # fmt: skip
    lines += [
        f"{args.rounds} rounds. Ratios = **side time / time of the two numpy Choleskys** (N×N and "
        "(N-1)×(N-1)) of the same round; target for the objective ≤ 5.",
        "",
        "| N | D | BLAS threads | latent | objective + gradient, min / median | two Choleskys, min / median "
        "| objective ÷ Choleskys, min | median | per round | LAPACK floor ÷ Choleskys, min | median |",
        "| ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | --- | ---: | ---: |",
    ]
    for r in ratios:
        lines.append(
            f"| {r['n']} | {r['d']} | {r['threads']} | {r['latent']} "
            f"| {T.fmt_seconds(r['objective'][0])} / {T.fmt_seconds(r['objective'][1])} "
            f"| {T.fmt_seconds(r['cholesky'][0])} / {T.fmt_seconds(r['cholesky'][1])} "
            f"| {r['ratio'].min:.2f} | {r['ratio'].median:.2f} | {r['ratio'].rounds_text(1)} "
            f"| {r['floor'].min:.2f} | {r['floor'].median:.2f} |"
        )
    if fits:
        lines += [
            "",
            f"Training wall time ({args.fit_rounds} interleaved round{'s' if args.fit_rounds != 1 else ''} of the three "
            "latents after a warm-up fit of each; no ratio):",
            "",
            f"| {fit_title} | seconds, min | seconds, median | iterations | converged |",
            "| --- | ---: | ---: | ---: | --- |",
        ]
        lines += [f"| {r['latent']} | {r['min']:.2f} | {r['median']:.2f} | {r['iterations']} | {r['converged']} |"
                  for r in fits]  # fmt: skip
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", default="130,1000", help="comma-separated N (default 130,1000; quick 130)")
    p.add_argument("--dims", type=int, default=60)
    p.add_argument("--fit-rounds", type=int, help="rounds of the 07_01 fits (default 3, quick 1)")
    default_data = os.environ.get(
        "MOCAP_GPDM_DATA", str(Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap")
    )
    p.add_argument("--data", type=Path, default=Path(default_data))
    p.add_argument("--inducing", type=int, default=200, metavar="M", help="inducing inputs of part 3 (default 200)")
    p.add_argument("--sparse-sizes", default=",".join(map(str, sparse.SIZES)), help="N of part 3's evaluations")
    p.add_argument("--exact-max", type=int, default=2000, help="largest N of part 3 the exact solver is timed at")
    p.add_argument("--sparse-rounds", type=int, default=5, help="rounds of part 3's evaluations (default 5)")
    p.add_argument("--no-sparse-fits", action="store_true", help="leave out part 3's fits")
    p.add_argument("--sparse-fit-rounds", type=int, default=2,
                   help="interleaved rounds of the exact and sparse fits at N = 1000 (default 2)")  # fmt: skip
    p.add_argument("--sparse-fit-seeds", default="1,2,3",
                   help="further seeds of one round each of the N = 1000 fits (default 1,2,3; '' for none)")  # fmt: skip
    T.add_timing_args(p, "gpdm", rounds=15)
    args = T.finish_args(p.parse_args(argv))
    if args.fit_rounds is None:
        args.fit_rounds = 1 if args.quick else 3
    sizes = [130] if args.quick else [int(s) for s in args.sizes.split(",")]
    T.print_header("mocap_gpdm GPDM: objective + gradient vs two Choleskys; 07_01 training time",
                   "per size, below (--blas-threads " + args.blas_threads + ")")  # fmt: skip
    ratios = []
    with T.MachineLoad() as load:
        for n in sizes:
            ratios += objective_ratio(n, args.dims, args)
        fits, fit_title = train_07_01(args.data, args)
        sizes = (1000, 2000) if args.quick else tuple(int(s) for s in args.sparse_sizes.split(","))
        scaling = sparse.evaluation_scaling(args.data, args.inducing, sizes, args.exact_max,
                                            3 if args.quick else args.sparse_rounds, args.warmup)  # fmt: skip
        accuracy, long, seeds = {}, {}, []
        if not (args.quick or args.no_sparse_fits):
            accuracy = sparse.accuracy_at_1000(args.data, args.inducing, 2000, 0, args.sparse_fit_rounds)
            extra = [int(x) for x in args.sparse_fit_seeds.split(",") if x.strip()]
            seeds = sparse.seeds_at_1000(args.data, args.inducing, 2000, extra) if extra else []
            long = sparse.long_fit(args.data, args.inducing, 5, 2000)
    print(load.note())
    lines = markdown(ratios, fits, fit_title, args, argv, load) + sparse.markdown(
        scaling, accuracy, long, args.inducing, seeds
    )
    T.write_markdown(args.markdown, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
