"""Reproduce the seed paper's numerical evaluation (Figs. 2 and 3), honestly.

Experiment A (Fig. 2): n = 1000 training states, c ∈ {0.25, 0.5, 1, 2, 4}, the same
training inputs (and noise draw) for every c. Experiment B (Fig. 3): c = 1,
n ∈ {500, 1000, 2000, 4000, 8000}, nested training sets. Every cell is run for the
paper's ground truth (eq. 31 as written) and for the SE(3) version (DESIGN.md §5), for
the models ``euclidean``, ``dq_paper`` (k_mag) and ``dq_pd`` (positive definite SE(3)
kernel). Hyperparameters maximise the marginal likelihood (L-BFGS-B), **per output**
(the stronger baseline). Exact GPs get expensive at large n on this 2-core machine, so from
``--warm-from`` (4000) on each output starts from its optimum at the next smaller n for at
most ``--max-iter-warm`` iterations, and from ``--fixed-from`` (8000) on those values are
kept and the GP is only conditioned on the data; every row says which (``fit``).

Writes into ``--out`` (atomically, after every cell, so an interrupted run keeps what it
finished and ``--resume`` continues it): ``results.json`` (rows as DESIGN.md §5),
``results.md`` (tables + the Euler double-cover report) and, when matplotlib is
installed, ``fig2_<truth>.png`` / ``fig3_<truth>.png`` in the style of the paper's bars.

Examples::

    python scripts/reproduce_paper.py --quick --out runs/paper-quick
    python scripts/reproduce_paper.py --experiment A --truth se3 --c 2 --models dq_pd
    python scripts/reproduce_paper.py --out data/results/paper          # the full grid
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from mocap_gpdm import paper
from mocap_gpdm.atomic import atomic_write_text

C_VALUES = (0.25, 0.5, 1.0, 2.0, 4.0)
N_VALUES = (500, 1000, 2000, 4000, 8000)


def atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)


def append_row(results_path: Path, row: dict) -> list[dict]:
    """Add a row to results.json under a file lock, so several runs (e.g. one per truth) can share it."""
    import fcntl

    results_path.parent.mkdir(parents=True, exist_ok=True)
    with open(results_path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        rows = json.loads(results_path.read_text(encoding="utf-8")) if results_path.exists() else []
        rows = [r for r in rows if cell_key(r) != cell_key(row)] + [row]
        atomic_write(results_path, json.dumps(rows, indent=1))
    return rows


def cell_key(row: dict) -> tuple:
    return (row["experiment"], row["truth"], row["model"], float(row["c"]), int(row["n"]))


def warm_start_theta(rows: list[dict], cell: dict) -> np.ndarray | None:
    """Per-output log hyperparameters of the same model and truth at the next smaller n (experiment B)."""
    smaller = [r for r in rows if r["experiment"] == cell["experiment"] and r["truth"] == cell["truth"]
               and r["model"] == cell["model"] and r["n"] < cell["n"] and r.get("theta")]  # fmt: skip
    if not smaller:
        return None
    best = max(smaller, key=lambda r: r["n"])
    return np.asarray(best["theta"], dtype=np.float64)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--truth", choices=["paper", "se3", "both"], default="both")
    p.add_argument("--experiment", choices=["A", "B", "both"], default="both")
    p.add_argument("--n", type=int, help="run only this training size (experiment B) / override n (experiment A)")
    p.add_argument("--c", type=float, help="run only this c (experiment A)")
    p.add_argument(
        "--models", default=",".join(paper.MODELS), help="comma-separated subset of " + ", ".join(paper.MODELS)
    )
    p.add_argument("--seed", type=int, default=0, help="seed of training inputs and noise (test set: seed + 1000)")
    p.add_argument("--test-size", type=int, default=10_000)
    p.add_argument("--quick", action="store_true", help="reduced grid (small n, 1000 test states) for the test suite")
    p.add_argument(
        "--warm-from",
        type=int,
        default=4000,
        help="from this n on, start each output's fit from its hyperparameters at the next smaller n",
    )
    p.add_argument(
        "--fixed-from",
        type=int,
        default=8000,
        help="from this n on, keep the next smaller n's hyperparameters (condition only)",
    )
    p.add_argument("--restarts", type=int, default=0, help="extra L-BFGS-B starts per fit")
    p.add_argument("--max-iter", type=int, default=200, help="L-BFGS-B iterations per fit")
    p.add_argument("--max-iter-warm", type=int, default=10, help="L-BFGS-B iterations of the warm-started fits")
    p.add_argument("--resume", action="store_true", help="skip cells already in OUT/results.json")
    p.add_argument("--out", type=Path, default=Path("runs/paper"))
    args = p.parse_args(argv)
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    bad = [m for m in models if m not in paper.MODELS]
    if bad:
        p.error(f"--models: unknown {bad}; choose from {list(paper.MODELS)}")
    args.models = models
    if args.test_size < 1:
        p.error("--test-size must be positive")
    return args


def plan(args: argparse.Namespace) -> list[dict]:
    truths = paper.TRUTHS if args.truth == "both" else (args.truth,)
    exps = ("A", "B") if args.experiment == "both" else (args.experiment,)
    if args.quick:
        c_values, n_values, n_a = (0.5, 2.0), (100, 200), 150
    else:
        c_values, n_values, n_a = C_VALUES, N_VALUES, 1000
    if args.c is not None:
        c_values = (args.c,)
    if args.n is not None:
        n_values, n_a = (args.n,), args.n
    cells = []  # cheap cells first: experiment A, then B by increasing n, both truths side by side
    for exp in exps:
        grid = [(c, n_a) for c in c_values] if exp == "A" else [(1.0, n) for n in n_values]
        for c, n in grid:
            for truth in truths:
                for model in args.models:
                    cells.append({"experiment": exp, "truth": truth, "model": model, "c": float(c), "n": int(n)})
    return cells


def markdown(rows: list[dict], meta: dict) -> str:
    out = [
        "# Reproduction of the paper's numerical evaluation",
        "",
        f"Command: `{meta['command']}`  ",
        f"Machine: {meta['machine']}; fitting time summed over the {len(rows)} cells: "
        f"{sum(r['fit_seconds'] for r in rows) / 60:.0f} min.  ",
        f"Hyperparameters: maximum marginal likelihood per output (L-BFGS-B to convergence) below n = {meta['warm_from']}; "
        f"from n = {meta['warm_from']} on each output's fit starts from its hyperparameters at the next smaller n "
        f"(at most {meta['max_iter_warm']} iterations), and from n = {meta['fixed_from']} on those are kept and the GP is "
        "only conditioned on the data (an exact GP at n = 8000 costs minutes per evaluation on this machine). Test set: "
        f"{meta['test_size']} iid states. Noise σ = {paper.NOISE_STD}.",
        "",
        "## Euler double cover of the test set (DESIGN.md errata 2)",
        "",
        "Fraction of test states whose other Euler triple of the same rotation also lies in [-3, 3]³, and the RMSE",
        "floor this puts on any model whose input is the pose (half the truth's jump between the two triples):",
        "",
        "| c | aliased fraction | RMSE floor rot | RMSE floor tra |",
        "| ---: | ---: | ---: | ---: |",
    ]
    for c, rep in sorted(meta["alias"].items(), key=lambda kv: float(kv[0])):
        out.append(
            f"| {float(c):g} | {rep['alias_fraction']:.3f} | {rep['rmse_rot_floor']:.3f} | {rep['rmse_tra_floor']:.3f} |"
        )
    for exp, key, label in (("A", "c", "Fig. 2: n = 1000, varying c"), ("B", "n", "Fig. 3: c = 1, varying n")):
        sub = [r for r in rows if r["experiment"] == exp]
        if not sub:
            continue
        out += ["", f"## Experiment {exp} ({label})", ""]
        out += [
            "| truth | "
            + key
            + " | model | RMSE rot | RMSE tra | min eig (noise-free Gram) | hyperparameters | fit [s] |",
            "| --- | ---: | --- | ---: | ---: | ---: | --- | ---: |",
        ]
        for r in sorted(sub, key=lambda r: (r["truth"], r[key], paper.MODELS.index(r["model"]))):
            me = "—" if r["min_eig"] is None else f"{r['min_eig']:.3g}"
            out.append(
                f"| {r['truth']} | {r[key]:g} | {r['model']} | {r['rmse_rot']:.4f} | {r['rmse_tra']:.4f} | {me} | "
                f"{r['hyperparameters']} | {r.get('fit', 'maximum likelihood')} | {r['fit_seconds']:.0f} |"
            )
    return "\n".join(out) + "\n"


def plot(rows: list[dict], out: Path) -> list[Path]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed (pip install '.[plots]'): skipping the figures", file=sys.stderr)
        return []
    written = []
    styles = {"euclidean": dict(hatch="//", fill=False, edgecolor="tab:red"), "dq_paper": dict(color="tab:red"),
              "dq_pd": dict(color="tab:blue")}  # fmt: skip
    for exp, key, fig_name in (("A", "c", "fig2"), ("B", "n", "fig3")):
        for truth in paper.TRUTHS:
            sub = [r for r in rows if r["experiment"] == exp and r["truth"] == truth]
            if not sub:
                continue
            xs = sorted({r[key] for r in sub})
            fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
            for ax, part in zip(axes, ("rmse_rot", "rmse_tra"), strict=True):
                width = 0.8 / len(paper.MODELS)
                for i, model in enumerate(paper.MODELS):
                    vals = [next((r[part] for r in sub if r[key] == x and r["model"] == model), np.nan) for x in xs]
                    ax.bar(np.arange(len(xs)) + (i - 1) * width, vals, width, label=model, **styles[model])
                marked = {r[key] for r in sub if r.get("fit", "maximum likelihood") != "maximum likelihood"}
                ax.set_xticks(np.arange(len(xs)), [f"{x:g}*" if x in marked else f"{x:g}" for x in xs])
                ax.set_xlabel(key + ("  (* θ from the next smaller n)" if marked else ""))
                ax.set_ylabel(part.replace("rmse_", "RMSE ").replace("rot", "rotation").replace("tra", "translation"))
                ax.set_ylim(bottom=0.0)
            axes[0].legend(fontsize=8)
            fig.suptitle(f"Experiment {exp}, truth '{truth}'")
            fig.tight_layout()
            path = out / f"{fig_name}_{truth}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def describe_hyperparameters(gp) -> str:
    gps = gp.outputs_ or [gp]
    mode = "per output" if gp.outputs_ else "shared"
    first = gps[0]
    text = ", ".join(
        f"{k}={np.round(v, 3).tolist() if v.size > 1 else round(float(v[0]), 4)}"
        for k, v in first.kernel_.get_params().items()
    )
    return f"{mode}; out 1: {text}, noise={first.noise_variance_:.2g}"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out: Path = args.out
    results_path = out / "results.json"
    rows: list[dict] = []
    if args.resume and results_path.exists():
        rows = json.loads(results_path.read_text(encoding="utf-8"))
    done = {cell_key(r) for r in rows}
    cells = plan(args)
    test_size = 1000 if args.quick and args.test_size == 10_000 else args.test_size
    max_iter = min(args.max_iter, 60) if args.quick else args.max_iter

    rng = np.random.default_rng(args.seed)
    n_max = max(c["n"] for c in cells) if cells else 0
    X_pool = paper.sample_inputs(rng, n_max)  # nested training sets; A uses the first n_A
    noise_pool = paper.NOISE_STD * rng.standard_normal((n_max, 6))
    X_test = paper.sample_inputs(np.random.default_rng(args.seed + 1000), test_size)
    meta = {
        "command": "python scripts/reproduce_paper.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}",
        "warm_from": args.warm_from,
        "fixed_from": args.fixed_from,
        "max_iter_warm": args.max_iter_warm,
        "test_size": test_size,
        "alias": {str(c): paper.euler_alias_report(X_test, c) for c in sorted({cell["c"] for cell in cells})},
        "wall_seconds": 0.0,
    }
    print(f"{len(cells)} cells ({len(done)} already done); hyperparameters per output, warm-started from n = "
          f"{args.warm_from}, kept from n = {args.fixed_from}", flush=True)  # fmt: skip
    for c, rep in meta["alias"].items():
        print(f"  Euler double cover, c = {c}: {100 * rep['alias_fraction']:.1f}% of test states aliased, "
              f"RMSE floor for pose models rot {rep['rmse_rot_floor']:.3f} / tra {rep['rmse_tra_floor']:.3f}")  # fmt: skip
    start = time.perf_counter()
    for i, cell in enumerate(cells, 1):
        if cell_key(cell) in done:
            continue
        n, c = cell["n"], cell["c"]
        X_train = X_pool[:n]
        Y_train = paper.ground_truth(X_train, c, cell["truth"]) + noise_pool[:n]
        Y_test = paper.ground_truth(X_test, c, cell["truth"])
        warm = warm_start_theta(rows, cell) if n >= args.warm_from else None
        if n < args.warm_from or warm is None:
            iters = max_iter
        else:
            iters = 0 if n >= args.fixed_from else args.max_iter_warm
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = paper.run_cell(
                cell["model"], X_train, Y_train, X_test, Y_test, per_output=True, n_restarts=args.restarts,
                max_iter=iters, seed=args.seed, warm_start=warm,
            )  # fmt: skip
        for w in {str(w.message) for w in caught}:
            print(f"    warning: {w}", flush=True)
        row = dict(cell, seed=args.seed, rmse_rot=result.rmse_rot, rmse_tra=result.rmse_tra,
                   fit_seconds=result.fit_seconds, min_eig=result.min_eig)  # fmt: skip
        row["hyperparameters"] = describe_hyperparameters(result.gp)
        row["fit"] = ("maximum likelihood" if iters == max_iter else
                      f"warm start, {iters} iterations" if iters else "kept from the next smaller n")  # fmt: skip
        row["theta"] = [g.theta.tolist() for g in (result.gp.outputs_ or [result.gp])]
        row["converged"] = result.converged
        meta["wall_seconds"] = time.perf_counter() - start
        rows = append_row(results_path, row)  # other processes may be filling other cells
        atomic_write(out / "results.md", markdown(rows, meta))
        me = "" if result.min_eig is None else f", min eig {result.min_eig:.3g}"
        print(f"[{i}/{len(cells)}] {cell['experiment']} truth={cell['truth']} {cell['model']} c={c:g} n={n}: "
              f"RMSE rot {result.rmse_rot:.4f} tra {result.rmse_tra:.4f} ({result.fit_seconds:.0f} s{me})", flush=True)  # fmt: skip
    figures = plot(rows, out)
    atomic_write(out / "results.md", markdown(rows, meta))
    print(f"wrote {results_path}, {out / 'results.md'}" + "".join(f", {f}" for f in figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
