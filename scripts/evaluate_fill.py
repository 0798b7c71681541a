"""Gap-filling benchmark (issue 15, DESIGN.md §12): the GPDM fill against four baselines on real walks.

For every clip, kind of gap, gap length and gap position, the gap is removed from the clip
and filled by

* **gpdm**: ``mocap_gpdm.training.fill.fill_clip`` (an se3 GPDM, second order, trained on the
  clip with the gap left out; ``mocap-gpdm fill`` does the same);
* **linear**, **spline**: interpolation in time of every channel (linear; cubic spline);
* **pca**: low-rank reconstruction from the visible joints of the same frame (n/a for
  whole-frame gaps);
* **nearest**: the nearest complete frame in the visible joints, or for whole frames the
  complete stretch whose neighbouring frames match best
  (``mocap_gpdm.training.gap_baselines``).

Gaps: whole frames; the right leg (the subtree of the root's right hip child); the upper
body (the subtree of the root's back child). Lengths 0.1, 0.25, 0.5 and 1 s; 5 positions
per length, spread evenly over the frames where the gap leaves ``--margin`` seconds before
and after it (a length that fits nowhere is n/a). Clips, thinned to about 30 Hz: CMU 07_01,
07_02, 02_01 (ASF/AMC), 131_01 (BVH) and the six Xia walks (BVH). Error: MPJPE in mm over
the removed joints (whole frames: every joint but the root) and the gap frames, positions
relative to the root joint of the same frame. For the GPDM also the share of removed
channel samples (rotations of non-root joints, which are single model features) inside the
model's central 90 % interval.

C3D marker gaps (NaN markers) need the encoder's missing-entry mask, which is not built yet:
they are not part of this run.

Writes ``results.json`` (every case, the aggregated rows, the command) and ``results.md``
into ``--out``.

Examples::

    python scripts/evaluate_fill.py --quick                        # one clip, ~1 min
    python scripts/evaluate_fill.py --jobs 2 --out data/results/fill
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gpdm.atomic import atomic_write_text
from mocap_gpdm.io import load_clip
from mocap_gpdm.kinematics import joint_positions
from mocap_gpdm.training.fill import Gap, fill_clip
from mocap_gpdm.training.gap_baselines import linear_fill, nearest_fill, pca_fill, spline_fill

XIA = ("depressed_13_000", "depressed_18_000", "neutral_16_000", "sexy_01_000", "sexy_01_001", "strutting_01_000")
#: clip name -> (path below --data, thinning)
CLIPS: dict[str, tuple[str, int]] = {
    "07_01": ("asfamc/07_01.amc", 4),
    "07_02": ("asfamc/07_02.amc", 4),
    "02_01": ("asfamc/02_01.amc", 4),
    "131_01": ("bvh/cmu_131_01_walk.bvh", 4),
    **{f"xia/{n}": (f"bvh/xia/{n}.bvh", 4) for n in XIA},
}
KINDS = ("frames", "right_leg", "upper_body")
LENGTHS = (0.1, 0.25, 0.5, 1.0)
METHODS = ("gpdm", "linear", "spline", "pca", "nearest")
BASELINES = {"linear": linear_fill, "spline": spline_fill, "pca": pca_fill, "nearest": nearest_fill}
Z90 = 1.6448536269514722  # the central 90 % of a normal distribution


def gap_joints(skeleton, kind: str) -> tuple[str, ...]:
    """The joints a gap of ``kind`` removes: () for whole frames, else the subtree of one child of the root."""
    if kind == "frames":
        return ()
    names, parents = skeleton.joint_names, skeleton.parents
    root = int(np.flatnonzero(parents < 0)[0])
    children = [j for j in range(len(names)) if parents[j] == root]
    if kind == "right_leg":
        picks = [j for j in children if names[j].lower().startswith("r")]
    else:
        picks = [j for j in children if "back" in names[j].lower() or "spine" in names[j].lower()]
    if len(picks) != 1:
        raise ValueError(f"{kind}: cannot tell which child of the root it is among {[names[j] for j in children]}")
    subtree, frontier = [], [picks[0]]
    while frontier:
        j = frontier.pop()
        subtree.append(j)
        frontier.extend(k for k in range(len(names)) if parents[k] == j)
    return tuple(names[j] for j in sorted(subtree))


def gap_starts(n_frames: int, length: int, margin: int, count: int) -> list[int]:
    """Up to ``count`` gap starts spread evenly over ``[margin, n_frames - length - margin]``."""
    last = n_frames - length - margin
    if last < margin:
        return []
    return sorted({int(round(s)) for s in np.linspace(margin, last, count)})


def mpjpe_mm(clip, filled_values: np.ndarray, joints: list[int], a: int, b: int) -> float:
    """Mean error (mm) of ``joints``' root-relative positions in frames a:b."""
    P = joint_positions(clip)[a:b]
    Q = joint_positions(clip.with_values(filled_values))[a:b]
    P, Q = P - P[:, :1], Q - Q[:, :1]
    return float(np.mean(np.linalg.norm(P[:, joints] - Q[:, joints], axis=-1)) * clip.skeleton.metres_per_unit * 1e3)


def run_case(data: str, name: str, kind: str, length_s: float, start: int, iters: int) -> list[dict[str, Any]]:
    """Remove one gap from one clip, fill it every way, and score each fill."""
    path, every = CLIPS[name]
    clip = load_clip(Path(data) / path).subsample(every)
    sk = clip.skeleton
    length = max(1, int(round(length_s / clip.frame_time)))
    joints = gap_joints(sk, kind)
    scored = [sk.joint_index(j) for j in joints] if joints else [j for j in range(sk.n_joints) if sk.parents[j] >= 0]
    t0 = time.perf_counter()
    result = fill_clip(clip, Gap(joints, (start, start + length)), iters=iters, seed=0)
    seconds = time.perf_counter() - t0
    missing = result.filled
    angles = np.zeros(missing.shape[1], dtype=bool)
    for j in range(sk.n_joints):
        for k, ch in enumerate(sk.channels[j]):
            angles[sk.channel_starts[j] + k] = ch.endswith("rotation")
    base = {"clip": name, "kind": kind, "length_s": length_s, "frames": length, "start": start,
            "frame_rate": 1.0 / clip.frame_time}  # fmt: skip
    with_sd = ~np.isnan(result.std) & missing
    diff = result.clip.values[with_sd] - clip.values[with_sd]
    diff = np.where(angles[np.nonzero(with_sd)[1]], (diff + 180.0) % 360.0 - 180.0, diff)
    coverage = float(np.mean(np.abs(diff) <= Z90 * result.std[with_sd])) if diff.size else None
    out = [{**base, "method": "gpdm", "mpjpe_mm": mpjpe_mm(clip, result.clip.values, scored, start, start + length),
            "coverage90": coverage, "seconds": seconds, "iterations": result.report["iterations"]}]  # fmt: skip
    for method, fill in BASELINES.items():
        values = fill(clip.values, missing, angles)
        err = None if values is None else mpjpe_mm(clip, values, scored, start, start + length)
        out.append({**base, "method": method, "mpjpe_mm": err})
    return out


def aggregate(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean ± sd over clips and positions per kind, length and method."""
    rows = []
    for kind in KINDS:
        for length in LENGTHS:
            for method in METHODS:
                cell = [r for r in records if r["kind"] == kind and r["length_s"] == length and r["method"] == method]
                errs = [r["mpjpe_mm"] for r in cell if r["mpjpe_mm"] is not None]
                if not cell:
                    continue
                cov = [r["coverage90"] for r in cell if r.get("coverage90") is not None]
                rows.append({"kind": kind, "length_s": length, "method": method, "cases": len(cell),
                             "mean_mm": float(np.mean(errs)) if errs else None,
                             "sd_mm": float(np.std(errs)) if errs else None,
                             "coverage90": float(np.mean(cov)) if cov else None})  # fmt: skip
    return rows


def markdown(rows: list[dict[str, Any]], command: str, n_cases: int, clips: list[str]) -> str:
    lines = ["# Gap filling: GPDM against interpolation, PCA and nearest neighbour", "",
             f"Command: `{command}`", "",
             f"{n_cases} cases; clips {', '.join(clips)} (about 30 Hz). MPJPE in mm over the removed joints and "
             "frames (root-relative), mean ± sd over clips and gap positions; best per row in bold; n/a where the "
             "method does not apply. Coverage: share of removed rotation samples inside the GPDM's 90 % interval "
             "(target 85-95 %).", ""]  # fmt: skip
    for kind in KINDS:
        cells = [r for r in rows if r["kind"] == kind]
        if not cells:
            continue
        lines += [f"## {kind.replace('_', ' ')}", "", "| gap | cases | " + " | ".join(METHODS) + " | GPDM coverage 90 % |",
                  "| ---: | ---: | " + " | ".join("---:" for _ in METHODS) + " | ---: |"]  # fmt: skip
        for length in LENGTHS:
            row = {r["method"]: r for r in cells if r["length_s"] == length}
            if not row:
                continue
            values = {m: row[m]["mean_mm"] for m in METHODS if m in row and row[m]["mean_mm"] is not None}
            best = min(values, key=values.get) if values else None
            shown = []
            for m in METHODS:
                if m not in values:
                    shown.append("n/a")
                    continue
                text = f"{values[m]:.1f} ± {row[m]['sd_mm']:.1f}"
                shown.append(f"**{text}**" if m == best else text)
            cov = row.get("gpdm", {}).get("coverage90")
            lines.append(f"| {length:g} s | {row['gpdm']['cases'] if 'gpdm' in row else 0} | " + " | ".join(shown)
                         + f" | {'n/a' if cov is None else f'{100 * cov:.0f} %'} |")  # fmt: skip
        lines.append("")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", default=os.environ.get("MOCAP_GPDM_DATA"), help="shared mocap folder ($MOCAP_GPDM_DATA)")
    p.add_argument("--out", type=Path, default=Path("data/results/fill"), help="results folder")
    p.add_argument("--clips", default=None, help=f"comma-separated clip names (default: all of {', '.join(CLIPS)})")
    p.add_argument("--kinds", default=",".join(KINDS), help="comma-separated gap kinds")
    p.add_argument("--lengths", default=",".join(f"{x:g}" for x in LENGTHS), help="comma-separated gap lengths (s)")
    p.add_argument("--positions", type=int, default=5, help="gap positions per clip and length (default 5)")
    p.add_argument("--margin", type=float, default=0.25, help="seconds kept before and after every gap")
    p.add_argument("--iters", type=int, default=2000, help="L-BFGS-B iteration cap of each fit")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    p.add_argument("--quick", action="store_true", help="07_01 only, 0.25 and 0.5 s, 2 positions")
    args = p.parse_args(argv)
    if not args.data or not Path(args.data).is_dir():
        p.error("--data: the shared mocap folder is needed (or set MOCAP_GPDM_DATA)")
    clips = args.clips.split(",") if args.clips else (["07_01"] if args.quick else list(CLIPS))
    unknown = [c for c in clips if c not in CLIPS]
    if unknown:
        p.error(f"--clips: unknown {unknown}; known: {', '.join(CLIPS)}")
    kinds = args.kinds.split(",")
    if any(k not in KINDS for k in kinds):
        p.error(f"--kinds: expected some of {', '.join(KINDS)}")
    lengths = [0.25, 0.5] if args.quick else [float(x) for x in args.lengths.split(",")]
    positions = 2 if args.quick else args.positions
    cases = []
    for name in clips:
        path, every = CLIPS[name]
        clip = load_clip(Path(args.data) / path).subsample(every)
        margin = max(3, int(round(args.margin / clip.frame_time)))
        for kind in kinds:
            for length in lengths:
                frames = max(1, int(round(length / clip.frame_time)))
                cases += [(name, kind, length, s) for s in gap_starts(clip.n_frames, frames, margin, positions)]
    print(f"{len(cases)} gaps to fill on {args.jobs} process(es)", flush=True)
    records: list[dict[str, Any]] = []
    started = time.perf_counter()
    env = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    os.environ.update(env)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = {pool.submit(run_case, args.data, *c, args.iters): c for c in cases}
        for i, fut in enumerate(as_completed(futures), start=1):
            records += fut.result()
            name, kind, length, start = futures[fut]
            print(f"[{i}/{len(cases)}] {name} {kind} {length:g} s at {start}: "
                  + ", ".join(f"{r['method']} {r['mpjpe_mm']:.1f}" if r["mpjpe_mm"] is not None else f"{r['method']} n/a"
                              for r in records[-len(METHODS):]), flush=True)  # fmt: skip
    rows = aggregate(records)
    command = "python scripts/evaluate_fill.py " + " ".join(argv if argv is not None else sys.argv[1:])
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                check=False).stdout.strip()  # fmt: skip
    except OSError:
        commit = ""
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"command": command.strip(), "commit": commit, "machine": platform.platform(),
            "seconds": time.perf_counter() - started, "clips": clips}  # fmt: skip
    atomic_write_text(args.out / "results.json", json.dumps({**meta, "rows": rows, "cases": records}, indent=1) + "\n")
    atomic_write_text(args.out / "results.md", markdown(rows, meta["command"], len(cases), clips))
    print(f"wrote {args.out / 'results.json'} and {args.out / 'results.md'} ({meta['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
