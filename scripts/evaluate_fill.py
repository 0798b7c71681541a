"""Gap-filling benchmark (issue 15, DESIGN.md §12): the GPDM fill against four baselines on real walks.

For every clip, kind of gap, gap length and gap position, the gap is removed from the clip
and filled by

* **gpdm**: ``mocap_gpdm.training.fill.fill_clip`` (an se3 GPDM, second order, trained on the
  clip with the gap left out; ``mocap-gpdm fill`` does the same);
* **gpdm_model**: ``mocap_gpdm.training.fill.fill_with_model`` with a model trained on the
  other clips of the skeleton, never on this one (leave one out: each Xia walk from the
  other five, 07_01 from 07_02 and back; ``mocap-gpdm fill --model``); n/a for the others;
* **linear**, **spline**: interpolation in time of every channel (linear; cubic spline);
* **pca**: low-rank reconstruction from the visible joints of the same frame (n/a for
  whole-frame gaps);
* **nearest**: the nearest complete frame in the visible joints, or for whole frames the
  complete stretch whose neighbouring frames match best
  (``mocap_gpdm.training.gap_baselines``).

Gaps: whole frames; the right leg (the subtree of the root's right hip child); the upper
body (the subtree of the root's back child); in the C3D gait trial, three random markers
(seeded by the gap) seen in every frame of the gap. Lengths 0.1, 0.25, 0.5 and 1 s; 5
positions per length, spread evenly over the frames where the gap leaves ``--margin``
seconds before and after it (a length that fits nowhere is n/a). Clips, thinned to about
30 Hz: CMU 07_01, 07_02, 02_01 (ASF/AMC), 131_01 (BVH), the six Xia walks (BVH) and the
c3d.org gait trial Eb015pr (26 markers, 25 Hz; Eb015pi holds the same points in integer
format). Error: MPJPE in mm over the removed joints (whole frames: every joint but the
root) and the gap frames, positions relative to the root joint of the same frame; for
markers, the mean distance in mm of the removed marker samples. The C3D file's own missing
(NaN) samples are filled too by every method and not scored. For the GPDMs also the share
of removed channel samples (rotations of non-root joints and marker coordinates, which are
single model features) inside the model's central 90 % interval.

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
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from mocap_gpdm.atomic import atomic_write_text
from mocap_gpdm.io import load_clip
from mocap_gpdm.kinematics import joint_positions
from mocap_gpdm.training import encoding_of, load_trained, save_model_file
from mocap_gpdm.training.fill import Gap, fill_clip, fill_with_model
from mocap_gpdm.training.fit import fit_gpdm, make_gpdm, prepare_training
from mocap_gpdm.training.gap_baselines import linear_fill, nearest_fill, pca_fill, spline_fill

XIA = ("depressed_13_000", "depressed_18_000", "neutral_16_000", "sexy_01_000", "sexy_01_001", "strutting_01_000")
#: clip name -> (path below --data, thinning)
CLIPS: dict[str, tuple[str, int]] = {
    "07_01": ("asfamc/07_01.amc", 4),
    "07_02": ("asfamc/07_02.amc", 4),
    "02_01": ("asfamc/02_01.amc", 4),
    "131_01": ("bvh/cmu_131_01_walk.bvh", 4),
    **{f"xia/{n}": (f"bvh/xia/{n}.bvh", 4) for n in XIA},
    "c3d/Eb015pr": ("c3d/Eb015pr.c3d", 2),
}
#: clip name -> the clips its leave-one-out model (gpdm_model) is trained on
MODEL_CLIPS: dict[str, tuple[str, ...]] = {
    "07_01": ("07_02",),
    "07_02": ("07_01",),
    **{f"xia/{n}": tuple(f"xia/{m}" for m in XIA if m != n) for n in XIA},
}
KINDS = ("frames", "right_leg", "upper_body", "markers")
LENGTHS = (0.1, 0.25, 0.5, 1.0)
METHODS = ("gpdm", "gpdm_model", "linear", "spline", "pca", "nearest")
MARKERS_PER_GAP = 3
BASELINES = {"linear": linear_fill, "spline": spline_fill, "pca": pca_fill, "nearest": nearest_fill}
Z90 = 1.6448536269514722  # the central 90 % of a normal distribution


def load_case_clip(data: str, name: str):
    """A clip of :data:`CLIPS`, thinned."""
    path, every = CLIPS[name]
    return load_clip(Path(data) / path).subsample(every)


def kinds_of(clip, kinds: list[str]) -> list[str]:
    """The gap kinds of ``kinds`` that apply to ``clip`` (markers to marker clips, the others to skeletons)."""
    return [k for k in kinds if (k == "markers") == clip.skeleton.is_marker_set]


def gap_markers(clip, start: int, length: int) -> tuple[str, ...]:
    """:data:`MARKERS_PER_GAP` random markers seen in every frame of the gap (seeded by the gap)."""
    seen = ~np.isnan(clip.values[start : start + length]).any(axis=0)
    sk = clip.skeleton
    ok = [j for j in range(sk.n_joints) if seen[sk.channel_starts[j] : sk.channel_starts[j] + 3].all()]
    rng = np.random.default_rng(1000 * start + length)
    return tuple(sk.joint_names[j] for j in sorted(rng.choice(ok, size=min(MARKERS_PER_GAP, len(ok)), replace=False)))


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


def marker_error_mm(clip, filled_values: np.ndarray, markers: list[int], a: int, b: int) -> float:
    """Mean distance (mm) of ``markers``' filled positions in frames a:b from the clip's."""
    cols = np.array([clip.skeleton.channel_starts[j] + np.arange(3) for j in markers])  # (k, 3)
    P, Q = clip.values[a:b][:, cols], filled_values[a:b][:, cols]
    return float(np.mean(np.linalg.norm(P - Q, axis=-1)) * clip.skeleton.metres_per_unit * 1e3)


def train_model(data: str, name: str, folder: str, iters: int) -> str:
    """Train the leave-one-out model of clip ``name`` (on :data:`MODEL_CLIPS`) into ``folder``; its path."""
    clips = [load_case_clip(data, other) for other in MODEL_CLIPS[name]]
    prepared = prepare_training(clips)
    model = make_gpdm("se3")
    fit_gpdm(prepared, model, iters=iters, seed=0)
    encoding = {k: v for k, v in prepared.options.items() if k != "holdout"}
    path = Path(folder) / (name.replace("/", "_") + ".npz")
    save_model_file(model, prepared.obs.spec, {"encoding": encoding}, path)
    return str(path)


def _scored(clip, result, fill_values: np.ndarray, angles: np.ndarray, score) -> dict[str, Any]:
    """Error and 90 % coverage of one GPDM fill."""
    with_sd = ~np.isnan(result.std) & result.filled
    diff = result.clip.values[with_sd] - clip.values[with_sd]
    diff = np.where(angles[np.nonzero(with_sd)[1]], (diff + 180.0) % 360.0 - 180.0, diff)
    coverage = float(np.mean(np.abs(diff) <= Z90 * result.std[with_sd])) if diff.size else None
    return {"mpjpe_mm": score(fill_values), "coverage90": coverage}


def run_case(data: str, name: str, kind: str, length_s: float, start: int, iters: int,
             model_path: str | None = None) -> list[dict[str, Any]]:  # fmt: skip
    """Remove one gap from one clip, fill it every way, and score each fill."""
    clip = load_case_clip(data, name)
    sk = clip.skeleton
    length = max(1, int(round(length_s / clip.frame_time)))
    a, b = start, start + length
    if kind == "markers":
        joints = gap_markers(clip, start, length)
        scored = [sk.joint_index(j) for j in joints]

        def score(values: np.ndarray) -> float:
            return marker_error_mm(clip, values, scored, a, b)
    else:
        joints = gap_joints(sk, kind)
        scored = (
            [sk.joint_index(j) for j in joints] if joints else [j for j in range(sk.n_joints) if sk.parents[j] >= 0]
        )

        def score(values: np.ndarray) -> float:
            return mpjpe_mm(clip, values, scored, a, b)

    gap = Gap(joints, (a, b))
    t0 = time.perf_counter()
    result = fill_clip(clip, gap, iters=iters, seed=0)
    seconds = time.perf_counter() - t0
    missing = result.filled | np.isnan(clip.values)
    angles = np.array([ch.endswith("rotation") for chans in sk.channels for ch in chans])
    base = {"clip": name, "kind": kind, "length_s": length_s, "frames": length, "start": start,
            "frame_rate": 1.0 / clip.frame_time, "joints": list(joints) if kind == "markers" else None}  # fmt: skip
    out = [{**base, "method": "gpdm", **_scored(clip, result, result.clip.values, angles, score), "seconds": seconds,
            "iterations": result.report["iterations"]}]  # fmt: skip
    if model_path is not None:
        model, spec, extra = load_trained(model_path)
        t0 = time.perf_counter()
        by_model = fill_with_model(clip, gap, model, spec, encoding_of(extra))
        out.append({**base, "method": "gpdm_model", **_scored(clip, by_model, by_model.clip.values, angles, score),
                    "seconds": time.perf_counter() - t0})  # fmt: skip
    else:
        out.append({**base, "method": "gpdm_model", "mpjpe_mm": None})
    for method, fill in BASELINES.items():
        values = fill(np.nan_to_num(clip.values), missing, angles)
        err = None if values is None else score(values)
        out.append({**base, "method": method, "mpjpe_mm": err})
    return out


def aggregate(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean ± sd over clips and positions per kind, length and method: over every clip (``"all"``, without
    gpdm_model) and over the clips with a leave-one-out model (``"loo"``, every method)."""
    rows = []
    for subset in ("all", "loo"):
        methods = [m for m in METHODS if subset == "loo" or m != "gpdm_model"]
        for kind in KINDS:
            for length in LENGTHS:
                for method in methods:
                    cell = [r for r in records if r["kind"] == kind and r["length_s"] == length
                            and r["method"] == method and (subset == "all" or r["clip"] in MODEL_CLIPS)]  # fmt: skip
                    errs = [r["mpjpe_mm"] for r in cell if r["mpjpe_mm"] is not None]
                    if not cell:
                        continue
                    cov = [r["coverage90"] for r in cell if r.get("coverage90") is not None]
                    rows.append({"subset": subset, "kind": kind, "length_s": length, "method": method,
                                 "cases": len(cell), "mean_mm": float(np.mean(errs)) if errs else None,
                                 "sd_mm": float(np.std(errs)) if errs else None,
                                 "coverage90": float(np.mean(cov)) if cov else None})  # fmt: skip
    return rows


def _table(cells: list[dict[str, Any]], methods: list[str], covered: list[str]) -> list[str]:
    """One markdown table: a row per gap length, the best mean in bold, the 90 % coverage of ``covered``."""
    lines = ["| gap | cases | " + " | ".join(methods) + "".join(f" | {m} coverage 90 %" for m in covered) + " |",
             "| ---: | ---: | " + " | ".join("---:" for _ in methods + covered) + " |"]  # fmt: skip
    for length in LENGTHS:
        row = {r["method"]: r for r in cells if r["length_s"] == length}
        if not row:
            continue
        values = {m: row[m]["mean_mm"] for m in methods if m in row and row[m]["mean_mm"] is not None}
        best = min(values, key=values.get) if values else None
        shown = []
        for m in methods:
            if m not in values:
                shown.append("n/a")
                continue
            text = f"{values[m]:.1f} ± {row[m]['sd_mm']:.1f}"
            shown.append(f"**{text}**" if m == best else text)
        cov = [row.get(m, {}).get("coverage90") for m in covered]
        lines.append(f"| {length:g} s | {row['gpdm']['cases'] if 'gpdm' in row else 0} | " + " | ".join(shown)
                     + "".join(f" | {'n/a' if c is None else f'{100 * c:.0f} %'}" for c in cov) + " |")  # fmt: skip
    return lines


def markdown(rows: list[dict[str, Any]], command: str, n_cases: int, clips: list[str]) -> str:
    lines = ["# Gap filling: GPDM against interpolation, PCA and nearest neighbour", "",
             f"Command: `{command}`", "",
             f"{n_cases} cases; clips {', '.join(clips)} (about 30 Hz; the C3D trial 25 Hz). MPJPE in mm over the "
             "removed joints and frames (root-relative; markers: mean distance of the removed marker samples), "
             "mean ± sd over clips and gap positions; best per row in bold; n/a where the method does not apply. "
             "gpdm: trained on the clip with the gap left out; gpdm_model: trained on the other clips of the "
             "skeleton, never on this one (leave one out: each Xia walk from the other five, 07_01 from 07_02 "
             "and back), in a second table over those clips only. Coverage: share of removed rotation (marker "
             "coordinate) samples inside the 90 % interval (target 85-95 %).", ""]  # fmt: skip
    for kind in KINDS:
        title = kind.replace("_", " ")
        everything = [r for r in rows if r["kind"] == kind and r["subset"] == "all"]
        if everything:
            lines += [f"## {title}", "", *_table(everything, [m for m in METHODS if m != "gpdm_model"], ["gpdm"]), ""]
        loo = [r for r in rows if r["kind"] == kind and r["subset"] == "loo"]
        if loo:
            lines += [f"### {title}, clips with a leave-one-out model", "",
                      *_table(loo, list(METHODS), ["gpdm", "gpdm_model"]), ""]  # fmt: skip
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
        clip = load_case_clip(args.data, name)
        margin = max(3, int(round(args.margin / clip.frame_time)))
        for kind in kinds_of(clip, kinds):
            for length in lengths:
                frames = max(1, int(round(length / clip.frame_time)))
                cases += [(name, kind, length, s) for s in gap_starts(clip.n_frames, frames, margin, positions)]
    print(f"{len(cases)} gaps to fill on {args.jobs} process(es)", flush=True)
    try:  # the code that runs: the commit now, not when the run ends
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                check=False).stdout.strip()  # fmt: skip
    except OSError:
        commit = ""
    records: list[dict[str, Any]] = []
    started = time.perf_counter()
    env = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    os.environ.update(env)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool, tempfile.TemporaryDirectory() as folder:
        loo = [name for name in clips if name in MODEL_CLIPS]
        paths = pool.map(train_model, [args.data] * len(loo), loo, [folder] * len(loo), [args.iters] * len(loo))
        models = dict(zip(loo, paths, strict=True))
        print(f"trained {len(models)} leave-one-out models ({time.perf_counter() - started:.0f} s)", flush=True)
        futures = {pool.submit(run_case, args.data, *c, args.iters, models.get(c[0])): c for c in cases}
        for i, fut in enumerate(as_completed(futures), start=1):
            records += fut.result()
            name, kind, length, start = futures[fut]
            print(f"[{i}/{len(cases)}] {name} {kind} {length:g} s at {start}: "
                  + ", ".join(f"{r['method']} {r['mpjpe_mm']:.1f}" if r["mpjpe_mm"] is not None else f"{r['method']} n/a"
                              for r in records[-len(METHODS):]), flush=True)  # fmt: skip
    rows = aggregate(records)
    command = "python scripts/evaluate_fill.py " + " ".join(argv if argv is not None else sys.argv[1:])
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"command": command.strip(), "commit": commit, "machine": platform.platform(),
            "seconds": time.perf_counter() - started, "clips": clips}  # fmt: skip
    atomic_write_text(args.out / "results.json", json.dumps({**meta, "rows": rows, "cases": records}, indent=1) + "\n")
    atomic_write_text(args.out / "results.md", markdown(rows, meta["command"], len(cases), clips))
    print(f"wrote {args.out / 'results.json'} and {args.out / 'results.md'} ({meta['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
