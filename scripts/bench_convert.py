"""Cost of converting a collection, against reading and parsing the same files (issue 16).

A synthetic collection of ``--files`` BVH files (default 1000) is generated from the shared
clips (every BVH and ASF/AMC clip of ``--data``, cut into windows of 100 to 300 frames at
random, seeded, written with ``mocap_gpdm.io.save_bvh``), then

* **floor**: every file read and parsed by ``mocap_gpdm.io.load_clip`` and nothing else, in
  this process and on a process pool of ``--jobs`` workers, with the heap
  settings of a conversion's workers (:mod:`mocap_gpdm.heap`; parsing alone does not gain from them);
* **BVH → MCAP** and **BVH → Parquet** with ``mocap_gpdm.convert.convert_files`` on the
  process pool with 1 and ``--jobs`` workers, on a local Dask cluster of ``--jobs``
  single-threaded workers that the run starts and stops (``--scheduler dask``, its start
  included), and on such a cluster already running (``--scheduler tcp://…``, as on a
  cluster a user keeps; started and warmed up before the timing), each into a fresh
  folder (so nothing is skipped; the manifest's hashing is included).

The floor of ``k`` workers (parsing alone, on a process pool of ``k``: two workers on
this machine's two virtual cores each parse slower than one alone) is measured again
right before every conversion on ``k`` workers, after syncing the disks (a conversion's
writeback is not the next run's). Every conversion runs ``--rounds`` times (default 3),
the rounds one after the other over all conversions, so that each round of a conversion
meets the machine at another moment: the machine's speed drifts by tens of percent over
minutes (the same in-process writer measured 9.3 and 14.4 ms per file an hour apart). A
conversion's **ratio** is the median over its rounds of its per-file cost against the
floor measured right before it (paired, so that drift cancels), with the range over the
rounds; next to it, the least flattering reading: its median cost against the fastest
floor of its worker count in the whole run. In-process, the time of the writers' parts is
printed too (forward kinematics, encoding and writing), for the first 200 files.

Printed per run: wall time, frames per second, frames per second per worker, and the
**per-file cost**, ``wall · workers / files``, against the floor's time per file (target:
at most 2×). Writes ``data/results/bench_convert.md``.

Run ``python scripts/bench_convert.py`` (about 10 minutes on 2 cores; ``--files 200 --rounds 1``
for a quick look).
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import _timing as T
import numpy as np

from mocap_gpdm.atomic import atomic_write_text
from mocap_gpdm.convert import convert_files, plan_conversion
from mocap_gpdm.heap import reuse_freed_memory, reusing_freed_memory
from mocap_gpdm.io import load_clip, save_bvh


def make_collection(data: Path, folder: Path, n_files: int, seed: int = 0) -> int:
    """Write ``n_files`` BVH windows of the shared skeletal clips into ``folder``; their total frames."""
    sources = sorted(p for p in data.rglob("*") if p.suffix.lower() in (".bvh", ".amc"))
    clips = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in sources:
            clip = load_clip(path)
            if clip.n_frames >= 100 and not clip.skeleton.is_marker_set:
                clips.append(clip)
    rng = np.random.default_rng(seed)
    total = 0
    for k in range(n_files):
        clip = clips[int(rng.integers(len(clips)))]
        length = int(rng.integers(100, min(300, clip.n_frames) + 1))
        start = int(rng.integers(0, clip.n_frames - length + 1))
        path = folder / f"{k // 100:02d}" / f"clip_{k:04d}.bvh"
        path.parent.mkdir(parents=True, exist_ok=True)
        save_bvh(clip.subsample(1, start, start + length), path)
        total += length
    return total


def _frames_of(path: Path) -> int:
    return load_clip(path).n_frames


def floor(folder: Path, jobs: int = 1) -> tuple[float, int]:
    """Seconds to read and parse every file of ``folder``, and the frames read: in this process
    (``jobs=1``) or on a process pool of ``jobs`` workers (its start included, as in a conversion)."""
    files = sorted(folder.rglob("*.bvh"))
    os.sync()  # the last conversion's writeback is not this run's
    t0 = time.perf_counter()
    if jobs == 1:
        with reusing_freed_memory():  # the heap of a conversion's worker (parsing alone does not gain from it)
            frames = sum(map(_frames_of, files))
    else:
        with ProcessPoolExecutor(max_workers=jobs, initializer=reuse_freed_memory) as pool:
            frames = sum(pool.map(_frames_of, files, chunksize=8))
    return time.perf_counter() - t0, frames


def writer_parts(folder: Path, out: Path, n: int = 200) -> dict[str, float]:
    """Milliseconds per file, in this process, of parsing and of each writer's parts (first ``n`` files)."""
    from mocap_gpdm.io import save_mcap, save_parquet
    from mocap_gpdm.kinematics import joint_positions, local_and_world_poses

    files = sorted(folder.rglob("*.bvh"))[:n]
    out.mkdir(parents=True, exist_ok=True)
    clips = [load_clip(p) for p in files]
    parts = {
        "parse": lambda: [load_clip(p) for p in files],
        "forward kinematics (positions)": lambda: [joint_positions(c) for c in clips],
        "forward kinematics (local and world poses)": lambda: [local_and_world_poses(c) for c in clips],  # fmt: skip
        "save_mcap (all of it)": lambda: [save_mcap(c, out / "a.mcap") for c in clips],
        "save_parquet (all of it)": lambda: [save_parquet(c, out / "a.parquet") for c in clips],
    }
    times = {}
    with reusing_freed_memory():  # as a conversion's worker runs them
        for name, fn in parts.items():
            fn()  # warm-up
            t0 = time.perf_counter()
            fn()
            times[name] = 1e3 * (time.perf_counter() - t0) / len(files)
    return times


def warm_cluster(jobs: int):
    """A running local Dask cluster of ``jobs`` single-threaded workers that have imported the converter."""
    import distributed

    cluster = distributed.LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=":0",
                                       silence_logs=40)  # fmt: skip
    with distributed.Client(cluster) as client:
        client.run(__import__, "mocap_gpdm.convert")
    return cluster


def convert_run(folder: Path, out: Path, to: str, scheduler: str, jobs: int) -> tuple[float, int]:
    """Wall seconds of converting ``folder`` to ``to`` in a fresh ``out``, and the files that failed."""
    shutil.rmtree(out, ignore_errors=True)
    pairs = plan_conversion([folder], to, out)
    os.sync()
    t0 = time.perf_counter()
    results = convert_files(pairs, to, jobs=jobs, scheduler=scheduler)
    return time.perf_counter() - t0, sum(r.status == "failed" for r in results)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=os.environ.get("MOCAP_GPDM_DATA"), help="shared mocap folder")
    p.add_argument("--files", type=int, default=1000, help="files in the synthetic collection (default 1000)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="workers of the parallel runs")
    p.add_argument(
        "--rounds", type=int, default=3, help="runs of every conversion, each after its own floor (default 3)"
    )
    p.add_argument("--no-dask", action="store_true", help="leave out the Dask runs")
    p.add_argument("--out", type=Path, default=Path("data/results/bench_convert.md"), help="results file")
    args = p.parse_args(argv)
    if args.data is None or not Path(args.data).is_dir():
        p.error("--data: the shared mocap folder is needed (or set MOCAP_GPDM_DATA)")
    if args.rounds < 1 or args.files < 1:
        p.error(f"--rounds and --files: expected at least 1, got {args.rounds} and {args.files}")
    try:
        import distributed  # noqa: F401
    except ImportError:
        args.no_dask = True
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        collection = tmp / "collection"
        t0 = time.perf_counter()
        frames = make_collection(Path(args.data), collection, args.files)
        print(f"{args.files} BVH files, {frames} frames, generated in {time.perf_counter() - t0:.1f} s", flush=True)
        floor_s, _ = floor(collection)
        print(f"floor (read and parse): {floor_s:.2f} s, {frames / floor_s:,.0f} frames/s, "
              f"{1e3 * floor_s / args.files:.2f} ms per file", flush=True)  # fmt: skip
        parts = writer_parts(collection, tmp / "parts")
        print("in-process ms per file: " + ", ".join(f"{k} {v:.2f}" for k, v in parts.items()), flush=True)
        runs = [("processes", 1), ("processes", args.jobs)]
        runs += [] if args.no_dask else [("dask", args.jobs), ("running dask", args.jobs)]
        cluster = None if args.no_dask else warm_cluster(args.jobs)
        floors: dict[int, list[float]] = {1: [floor_s]}
        samples: dict[tuple[str, str, int], list[tuple[float, float, int]]] = {}  # (wall, floor, failed)
        try:
            for rnd in range(args.rounds):
                for to in ("mcap", "parquet"):
                    for label, jobs in runs:
                        scheduler = cluster.scheduler_address if label == "running dask" else label
                        before = floor(collection, jobs)[0]
                        floors.setdefault(jobs, []).append(before)
                        wall, failed = convert_run(collection, tmp / f"{to}-{label}-{jobs}", to, scheduler, jobs)
                        samples.setdefault((to, label, jobs), []).append((wall, before, failed))
                        ms = 1e3 * wall * jobs / args.files
                        print(f"round {rnd + 1}: BVH → {to:7s} {label:12s} × {jobs}: {wall:6.2f} s, {frames / wall:9,.0f} "
                              f"frames/s, {ms:.2f} ms per file per worker, parsing alone right before "
                              f"{1e3 * before * jobs / args.files:.2f} ms: {wall / before:.2f}×"
                              + (f", {failed} failed" if failed else ""), flush=True)  # fmt: skip
        finally:
            if cluster is not None:
                cluster.close()
    best = {jobs: 1e3 * min(f) * jobs / args.files for jobs, f in floors.items()}  # ms per file per worker
    rows = []
    for (to, label, jobs), runs_of in samples.items():
        walls = np.array([w for w, _, _ in runs_of])
        paired = np.array([w / f for w, f, _ in runs_of])  # the same files, so per-file ratios are wall ratios
        wall = float(np.median(walls))
        rows.append({"to": to, "scheduler": label, "jobs": jobs, "wall_s": wall, "frames_per_s": frames / wall,
                     "frames_per_s_per_worker": frames / wall / jobs, "per_file_ms": 1e3 * wall * jobs / args.files,
                     "floor_ms": 1e3 * float(np.median([f for _, f, _ in runs_of])) * jobs / args.files,
                     "ratio": float(np.median(paired)), "ratio_min": float(paired.min()),
                     "ratio_max": float(paired.max()), "ratio_fastest": 1e3 * wall * jobs / args.files / best[jobs],
                     "failed": max(f for _, _, f in runs_of)})  # fmt: skip
    for r in rows:
        print(f"BVH → {r['to']:7s} {r['scheduler']:12s} × {r['jobs']}: {r['ratio']:.2f} × the floor (rounds "
              f"{r['ratio_min']:.2f}-{r['ratio_max']:.2f}), {r['ratio_fastest']:.2f} × the fastest floor of "
              f"{best[r['jobs']]:.2f} ms per file per worker")  # fmt: skip
    lines = ["# Converting a collection against reading it", "",
             f"`python scripts/bench_convert.py {' '.join(argv if argv is not None else sys.argv[1:])}` on "
             f"{platform.platform()}: {T.machine_description()}. Code: {T.code_description()}.", "",
             f"{args.files} BVH files generated from the shared clips ({frames} frames, 100-300 per file), "
             f"{args.rounds} round(s) of every conversion. Floor: read and parse every file ({floor_s:.2f} s in one "
             f"process at the start, {frames / floor_s:,.0f} frames/s), on as many worker processes as the "
             "conversion, measured right before each conversion after a sync of the disks ("
             + ", ".join(f"{len(f)} floors of {j} worker{'s' * (j > 1)}: "
                         + " / ".join(f"{1e3 * x * j / args.files:.2f}" for x in f) + " ms per file per worker"
                         for j, f in sorted(floors.items()))
             + "). Per-file cost: wall time × workers / files (target ≤ 2× the floor's). **× floor**: the median "
             "over the rounds of the cost against the floor measured right before it (the range over the rounds "
             "in brackets); *× fastest floor*: the median cost against the fastest floor of its worker count in "
             "the run (the least flattering reading). *running dask*: a local cluster started, and its workers' "
             "imports done, before the timing (a user's own cluster, `--scheduler tcp://…`, with Dask's own worker "
             "settings); *dask*: the run starts "
             "and stops its cluster.", "",
             "| conversion | scheduler | workers | wall s (median) | frames/s | frames/s per worker | ms per file per "
             "worker | floor ms per file | × floor | × fastest floor |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]  # fmt: skip
    for r in rows:
        lines.append(f"| BVH → {r['to']} | {r['scheduler']} | {r['jobs']} | {r['wall_s']:.2f} | "
                     f"{r['frames_per_s']:,.0f} | {r['frames_per_s_per_worker']:,.0f} | {r['per_file_ms']:.2f} | "
                     f"{r['floor_ms']:.2f} | **{r['ratio']:.2f}** ({r['ratio_min']:.2f}-{r['ratio_max']:.2f}) | "
                     f"{r['ratio_fastest']:.2f} |" + (f" {r['failed']} failed" if r["failed"] else ""))  # fmt: skip
    lines += ["", "In one process, ms per file (first 200 files):", "", "| part | ms per file |", "| --- | ---: |"]
    lines += [f"| {k} | {v:.2f} |" for k, v in parts.items()]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
