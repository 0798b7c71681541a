"""Throughput of the geometry core against scipy's vectorised equivalents.

Each row times one batch of ``--n`` elements (default 10⁶) with mocap_gpdm and,
in the same process on the same data, with the scipy call a user would make
instead. Both sides start from plain arrays, as a user's data does: the scipy column
includes building the ``Rotation``/``RigidTransform`` from the array (which
normalises it), ours includes validating it.

Timing (``scripts/_timing.py``): both sides are warmed up, then timed in interleaved
rounds (ours, scipy | scipy, ours | ...) under the same BLAS thread limits; the table gives
per side the min and the median over the rounds, and the ratio **scipy time / ours**
(above 1: we are faster) as the min and the median of the per-round ratios.

Run ``python scripts/bench_geometry.py`` (writes ``data/results/bench_geometry.md`` and
``.json``, about 2 minutes on 2 cores); ``--quick`` uses 10⁵ elements and 3 rounds.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import _timing as T
import numpy as np
import scipy
from scipy.spatial.transform import Rotation

from mocap_gpdm.geometry import (
    central_projection,
    dual_quaternion_from_rotation_translation,
    dual_quaternion_product,
    euler_from_quaternion,
    matrix_from_quaternion,
    quaternion_from_euler,
    quaternion_from_matrix,
    quaternion_product,
    random_quaternions,
    rotate_vectors,
)

try:  # scipy >= 1.16
    from scipy.spatial.transform import RigidTransform
except ImportError:  # pragma: no cover
    RigidTransform = None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=1_000_000, help="batch size (default 10^6; --quick 10^5)")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON (default beside the Markdown table)")
    T.add_timing_args(parser, "geometry", rounds=7)
    args = T.finish_args(parser.parse_args(argv))
    n = 100_000 if args.quick else args.n
    if args.json is None and args.markdown is not None:
        args.json = args.markdown.with_suffix(".json")
    threads = T.resolve_threads(args.blas_threads)

    rng = np.random.default_rng(0)
    q1, q2 = random_quaternions(rng, (2, n))
    t1, t2 = rng.normal(size=(2, n, 3))
    dq1 = dual_quaternion_from_rotation_translation(q1, t1)
    dq2 = dual_quaternion_from_rotation_translation(q2, t2)
    angles = rng.uniform(-np.pi, np.pi, (n, 3))
    v = 0.3 * rng.normal(size=(n, 3))
    M1 = matrix_from_quaternion(q1)

    def rot(q):
        return Rotation.from_quat(q, scalar_first=True)

    def scipy_central_projection():
        # Π_q(v) = q ⊗ r(v), r the rotation by 2 atan|v| about v (v a Gibbs vector)
        norm = np.linalg.norm(v, axis=1, keepdims=True)
        rotvec = 2.0 * np.arctan(norm) * v / np.where(norm == 0.0, 1.0, norm)
        return (rot(q1) * Rotation.from_rotvec(rotvec)).as_quat(scalar_first=True)

    rows = [
        (
            "quaternion product",
            lambda: quaternion_product(q1, q2),
            lambda: (rot(q1) * rot(q2)).as_quat(scalar_first=True),
        ),
        ("rotate vectors", lambda: rotate_vectors(q1, t1), lambda: rot(q1).apply(t1)),
        ("matrix from quaternion", lambda: matrix_from_quaternion(q1), lambda: rot(q1).as_matrix()),
        (
            "quaternion from matrix",
            lambda: quaternion_from_matrix(M1),
            lambda: Rotation.from_matrix(M1).as_quat(scalar_first=True),
        ),
        (
            "quaternion from Euler ZXY",
            lambda: quaternion_from_euler(angles, "ZXY"),
            lambda: Rotation.from_euler("ZXY", angles).as_quat(scalar_first=True),
        ),
        ("Euler ZXY from quaternion", lambda: euler_from_quaternion(q1, "ZXY"), lambda: rot(q1).as_euler("ZXY")),
        (
            "quaternion from Euler xyz",
            lambda: quaternion_from_euler(angles, "xyz"),
            lambda: Rotation.from_euler("xyz", angles).as_quat(scalar_first=True),
        ),
        ("Euler xyz from quaternion", lambda: euler_from_quaternion(q1, "xyz"), lambda: rot(q1).as_euler("xyz")),
        ("central projection", lambda: central_projection(q1, v), scipy_central_projection),
    ]
    if RigidTransform is not None:

        def rigid(dq):
            return RigidTransform.from_dual_quat(dq, scalar_first=True)

        rows.insert(
            0,
            (
                "dual quaternion product",
                lambda: dual_quaternion_product(dq1, dq2),
                lambda: (rigid(dq1) * rigid(dq2)).as_dual_quat(scalar_first=True),
            ),
        )

    title = f"mocap_gpdm geometry vs scipy {scipy.__version__}, numpy {np.__version__}; n = {n:,}"
    results = []
    with T.blas_limits(threads), T.MachineLoad() as load:
        blas = T.blas_description()
        T.print_header(title, blas)
        print(f"per side: min / median over {args.rounds} interleaved rounds after {args.warmup} warm-up call(s); "
              "ratio = scipy time / ours (above 1: ours faster), min / median of the per-round ratios")  # fmt: skip
        print(f"{'operation':<28} {'ours min/med ms':>15} {'scipy min/med ms':>17} {'scipy/ours min/med':>19}")
        for name, ours, theirs in rows:
            t = T.interleaved({"ours": ours, "scipy": theirs}, args.rounds, args.warmup, number=1)
            ratio = t.ratio("scipy", "ours")
            results.append({
                "operation": name, "n": n, "rounds": t.rounds,
                "ours_min_s": t.min("ours"), "ours_median_s": t.median("ours"),
                "scipy_min_s": t.min("scipy"), "scipy_median_s": t.median("scipy"),
                "ratio_min": ratio.min, "ratio_median": ratio.median, "ratio_per_round": ratio.per_round.tolist(),
            })  # fmt: skip
            flag = "" if ratio.median >= 1.0 else "  <- slower than scipy"
            print(f"{name:<28} {1e3 * t.min('ours'):7.1f} / {1e3 * t.median('ours'):5.1f} "
                  f"{1e3 * t.min('scipy'):8.1f} / {1e3 * t.median('scipy'):6.1f} "
                  f"{ratio.min:11.2f} / {ratio.median:5.2f}{flag}")  # fmt: skip
    print(load.note())
    for r in results:
        r["ratio_meaning"] = "scipy time / mocap_gpdm time, per round (above 1: mocap_gpdm faster)"
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    if args.markdown:
        lines = T.markdown_header(title, T.command_line("bench_geometry.py", argv), blas, load, args.warmup)
        lines += [
            f"{args.rounds} rounds. Ratio = **scipy time / mocap_gpdm time** per round (above 1: mocap_gpdm faster).",
            "",
            "| operation | ours min [ms] | ours median [ms] | scipy min [ms] | scipy median [ms] "
            "| scipy / ours, min | scipy / ours, median | scipy / ours, per round |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
        ]
        lines += [
            f"| {r['operation']} | {1e3 * r['ours_min_s']:.1f} | {1e3 * r['ours_median_s']:.1f} "
            f"| {1e3 * r['scipy_min_s']:.1f} | {1e3 * r['scipy_median_s']:.1f} "
            f"| {r['ratio_min']:.2f} | {r['ratio_median']:.2f} | {', '.join(f'{v:.1f}' for v in r['ratio_per_round'])} |"
            for r in results
        ]
        T.write_markdown(args.markdown, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
