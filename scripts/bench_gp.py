"""Cost of the GP's log marginal likelihood with its gradient, and of a full fit.

1. For n ∈ {1000, 4000} (``--sizes``): one log marginal likelihood with its full gradient
   (6 outputs) for the Euclidean ARD kernel on six inputs and for the SE(3) kernels on dual
   quaternions, against one numpy Cholesky factorisation of an n×n matrix (target ≤ 4 at
   n = 4000). Beside it, the **floor**: the bare LAPACK work any exact gradient of this
   form needs (``potrf`` + ``potrs`` for α + ``potri`` for K⁻¹, scipy's LAPACK), about 3×
   one Cholesky, in the same unit.
2. A full fit of the Euclidean baseline of the paper's evaluation (ARD squared exponential,
   one output, n = 1000 by default; ``--fit-n 1000,2000`` adds n = 2000, several minutes
   per round) against scikit-learn's ``GaussianProcessRegressor`` with the same kernel, data
   and starting point, with the test RMSE and the log marginal likelihood of both.

Timing (``scripts/_timing.py``): every side is warmed up, then all sides of a comparison are
timed in interleaved rounds (A, B | B, A | ...) under the same BLAS thread limits
(``--blas-threads``; default: what the package's fit uses at that n, one thread below
2048 points, all cores above). Per side: min and median over the rounds; ratios are
**side time / one numpy Cholesky** (part 1) and **scikit-learn time / ours** (part 2, above
1: ours faster), as the min and the median of the per-round ratios.

Run ``python scripts/bench_gp.py`` (writes ``data/results/bench_gp.md``; about 5-10 minutes
on 2 cores); ``--quick`` uses n = 500, a 300-point fit and 3 rounds (seconds).
"""

from __future__ import annotations

import argparse
import warnings

import _timing as T
import numpy as np
import scipy.linalg as sla

from mocap_gpdm import paper
from mocap_gpdm.model.gp import GaussianProcess
from mocap_gpdm.model.kernels import RBF, MagKernel, SE3Kernel

KERNELS = ("euclidean ARD (6-D)", "SE(3) chordal", "k_mag (paper)")
CHOL = "numpy Cholesky"
FLOOR = "floor: potrf + potrs + potri"


def lapack_floor(M: np.ndarray, Y: np.ndarray) -> None:
    """potrf + potrs + potri of ``M``: the LAPACK work of one exact LML gradient (R&W Alg. 2.1, eq. 5.9)."""
    L, info = sla.lapack.dpotrf(M, lower=1, clean=0)
    alpha, _ = sla.lapack.dpotrs(L, Y, lower=1)
    inv, _ = sla.lapack.dpotri(L, lower=1)
    assert info == 0


def lml_rows(n: int, args: argparse.Namespace) -> dict:
    rng = np.random.default_rng(0)
    states = paper.sample_inputs(rng, n)
    Y = paper.ground_truth(states, 1.0, "se3") + paper.NOISE_STD * rng.standard_normal((n, 6))
    A = rng.standard_normal((n, n))
    M = A @ A.T / n + np.eye(n)
    Yf = np.asfortranarray(rng.standard_normal((n, 6)))
    dq = paper.dual_quaternions_from_states(states)
    sides = {CHOL: lambda: np.linalg.cholesky(M), FLOOR: lambda: lapack_floor(M, Yf)}
    for name, kernel, X in (
        (KERNELS[0], RBF(6, length_scale=np.ones(6)), states),
        (KERNELS[1], SE3Kernel(), dq),
        (KERNELS[2], MagKernel(length_scale=0.3), dq),
    ):
        gp = GaussianProcess(kernel, noise_variance=0.05).fit(X, Y, optimize=False)
        sides[name] = lambda gp=gp, theta=gp.theta: gp.log_marginal_likelihood(theta, eval_gradient=True)
    threads = T.resolve_threads(args.blas_threads, n)
    with T.blas_limits(threads):
        blas = T.blas_description()
        t = T.interleaved(sides, args.rounds, args.warmup)
    print(f"n = {n} (BLAS: {blas}); ratio = side time / one numpy Cholesky time, min / median of the per-round ratios")
    print(f"  {t.side_line(CHOL)}")
    rows = []
    for name in (FLOOR, *KERNELS):
        r = t.ratio(name, CHOL)
        print(f"  {t.side_line(name, name + (' (LML + gradient)' if name in KERNELS else ''))}")
        print(f"    {r.line()}")
        rows.append({"side": name, "min": t.min(name), "median": t.median(name), "ratio": r})
    return {"n": n, "threads": threads, "blas": blas, "chol": (t.min(CHOL), t.median(CHOL)), "rows": rows,
            "rounds": t.rounds}  # fmt: skip


def fit_rows(n: int, args: argparse.Namespace) -> dict | None:
    try:
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF as skRBF
        from sklearn.gaussian_process.kernels import ConstantKernel, WhiteKernel
    except ImportError:
        print("scikit-learn is not installed: skipping the fit comparison")
        return None
    rng = np.random.default_rng(1)
    X = paper.sample_inputs(rng, n)
    y = paper.ground_truth(X, 1.0, "paper")[:, 3] + paper.NOISE_STD * rng.standard_normal(n)
    Xs = paper.sample_inputs(np.random.default_rng(2), 5000)
    ys = paper.ground_truth(Xs, 1.0, "paper")[:, 3]
    fitted = {}

    def ours():
        fitted["ours"] = GaussianProcess(RBF(6, length_scale=np.ones(6)), noise_variance=1e-2, normalize_y=True).fit(
            X, y
        )

    def sklearn():
        kernel = ConstantKernel(1.0, (1e-5, 1e5)) * skRBF(np.ones(6), (1e-2, 1e3)) + WhiteKernel(1e-2, (1e-8, 1e2))
        gpr = GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=0, random_state=0)
        with warnings.catch_warnings():  # hyperparameters at their bounds: the same optimum as ours
            warnings.simplefilter("ignore", ConvergenceWarning)
            fitted["sklearn"] = gpr.fit(X, y)

    threads = T.resolve_threads(args.blas_threads, n)
    with T.blas_limits(threads):
        blas = T.blas_description()
        t = T.interleaved({"mocap_gpdm": ours, "scikit-learn": sklearn}, args.fit_rounds, args.warmup, number=1)
    rmse_ours = float(np.sqrt(np.mean((fitted["ours"].predict(Xs)[:, 0] - ys) ** 2)))
    rmse_ref = float(np.sqrt(np.mean((fitted["sklearn"].predict(Xs) - ys) ** 2)))
    lml_ours = fitted["ours"].report_.log_marginal_likelihood
    lml_ref = fitted["sklearn"].log_marginal_likelihood_value_
    r = t.ratio("scikit-learn", "mocap_gpdm")
    print(f"full fit, Euclidean ARD baseline, n = {n}, one output (paper truth, output 4); BLAS: {blas}")
    print(f"  {t.side_line('mocap_gpdm')}; test RMSE {rmse_ours:.4f}, LML {lml_ours:.2f}")
    print(f"  {t.side_line('scikit-learn')}; test RMSE {rmse_ref:.4f}, LML {lml_ref:.2f}")
    print(f"  {r.line()}  (above 1: ours faster)")
    return {"n": n, "threads": threads, "blas": blas, "t": t, "ratio": r, "rmse": (rmse_ours, rmse_ref),
            "lml": (lml_ours, lml_ref)}  # fmt: skip


def markdown(lml: list[dict], fits: list[dict], args, argv, load: T.MachineLoad) -> list[str]:
    blas = "; ".join(sorted({f"n = {r['n']}: {r['blas']}" for r in lml + fits}))
    lines = T.markdown_header("GP: log marginal likelihood + gradient, and a full fit",
                              T.command_line("bench_gp.py", argv), blas, load, args.warmup)  # fmt: skip
    lines += [
        "## LML + gradient against one numpy Cholesky",
        "",
        f"{args.rounds} rounds. Ratio = **side time / one numpy Cholesky time** (same n, same round, same "
        "BLAS threads); the floor (potrf + potrs + potri) is what any exact gradient needs. Target: "
        "LML + gradient ≤ 4 × Cholesky at n = 4000.",
        "",
        "| n | BLAS threads | side | min | median | ÷ Cholesky, min | ÷ Cholesky, median | ÷ Cholesky, per round |",
        "| ---: | ---: | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for block in lml:
        c = block["chol"]
        lines.append(
            f"| {block['n']} | {block['threads']} | {CHOL} | {T.fmt_seconds(c[0])} | {T.fmt_seconds(c[1])} | 1 | 1 | |"
        )
        for row in block["rows"]:
            label = row["side"] + (" (LML + gradient)" if row["side"] in KERNELS else "")
            lines.append(f"| {block['n']} | {block['threads']} | {label} | {T.fmt_seconds(row['min'])} "
                         f"| {T.fmt_seconds(row['median'])} | {row['ratio'].min:.2f} | {row['ratio'].median:.2f} "
                         f"| {row['ratio'].rounds_text()} |")  # fmt: skip
    if fits:
        lines += [
            "",
            "## Full fit against scikit-learn's GaussianProcessRegressor",
            "",
            f"{args.fit_rounds} rounds. Euclidean ARD baseline, one output (paper truth, output 4), same kernel, "
            "data and start. Ratio = **scikit-learn time / mocap_gpdm time** (above 1: mocap_gpdm faster).",
            "",
            "| n | BLAS threads | mocap_gpdm min / median | scikit-learn min / median | sklearn / ours, min "
            "| sklearn / ours, median | sklearn / ours, per round | test RMSE ours / sklearn | LML ours / sklearn |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: |",
        ]
        for f in fits:
            t = f["t"]
            lines.append(
                f"| {f['n']} | {f['threads']} | {T.fmt_seconds(t.min('mocap_gpdm'))} / {T.fmt_seconds(t.median('mocap_gpdm'))} "
                f"| {T.fmt_seconds(t.min('scikit-learn'))} / {T.fmt_seconds(t.median('scikit-learn'))} "
                f"| {f['ratio'].min:.2f} | {f['ratio'].median:.2f} | {f['ratio'].rounds_text()} "
                f"| {f['rmse'][0]:.4f} / {f['rmse'][1]:.4f} "
                f"| {f['lml'][0]:.2f} / {f['lml'][1]:.2f} |"
            )
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", default="1000,4000", help="comma-separated n for the LML timing (default 1000,4000)")
    p.add_argument("--fit-n", default="1000", help="comma-separated training sizes of the fit comparison "
                   "(default 1000; 2000 takes minutes per fit)")  # fmt: skip
    p.add_argument("--fit-rounds", type=int, help="rounds of the fit comparison (default 3, quick 2)")
    T.add_timing_args(p, "gp", rounds=5)
    args = T.finish_args(p.parse_args(argv))
    if args.fit_rounds is None:
        args.fit_rounds = 2 if args.quick else 3
    sizes = [500] if args.quick else [int(s) for s in args.sizes.split(",")]
    fit_sizes = [300] if args.quick else [int(s) for s in args.fit_n.split(",") if s]
    T.print_header("mocap_gpdm GP: LML + gradient vs numpy Cholesky; full fit vs scikit-learn",
                   "per comparison, below (--blas-threads " + args.blas_threads + ")")  # fmt: skip
    with T.MachineLoad() as load:
        lml = [lml_rows(n, args) for n in sizes]
        fits = [f for f in (fit_rows(n, args) for n in fit_sizes) if f is not None]
    print(load.note())
    T.write_markdown(args.markdown, markdown(lml, fits, args, argv, load))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
