"""Parse + forward-kinematics time of mocap_gpdm's readers against bvhio (PyPI), in one process.

Rows:

* ``cmu_131_01_walk.bvh`` (994 frames x 31 joints): ``read_bvh`` + ``joint_positions``
  against ``bvhio.readAsHierarchy`` + ``loadPose``/``PositionWorld`` for every frame
  and joint (the way bvhio gives world positions).
* the same clip made longer: its frame lines repeated to ``--long-frames`` frames
  (default 2752) in a temporary BVH file, read by both sides. Per-file costs weigh less
  there, so the ratio grows with the clip.
* ``02_01.amc`` with ``02.asf`` (343 frames x 31 joints): ``read_amc`` +
  ``joint_positions``. bvhio reads no AMC, so its column is the same motion
  written as BVH by ``save_bvh`` (31 joints + end sites), read the same way.

Timing (``scripts/_timing.py``): both sides are warmed up, then timed in interleaved
rounds (ours, bvhio | bvhio, ours | ...) under the same BLAS thread limits (one thread);
per side the min and the median over the rounds, and the ratio **bvhio time / ours**
(above 1: we are faster) as the min and the median of the per-round ratios. When bvhio
is not installed (it is a test extra: ``pip install -e .[test]`` or ``pip install bvhio``)
only our side is timed. The real files are read from ``--data`` (default
``$MOCAP_GPDM_DATA``, else ``../shared/data/mocap`` beside the repository).

Run ``python scripts/bench_io.py`` (writes ``data/results/bench_io.md``, about a minute on
2 cores); ``--quick`` uses 2 rounds and a 1200-frame long clip.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import tempfile
from pathlib import Path

import _timing as T
import numpy as np

from mocap_gpdm.io import read_amc, read_bvh, save_bvh
from mocap_gpdm.kinematics import joint_positions

try:
    import bvhio
except ImportError:  # pragma: no cover - depends on the environment
    bvhio = None


def bvhio_positions(path: Path) -> np.ndarray:
    """World positions of every joint in every frame with bvhio, shape (F, J, 3)."""
    root = bvhio.readAsHierarchy(str(path))
    joints = [joint for joint, _, _ in root.layout()]
    n_frames = len(root.Keyframes)
    out = np.empty((n_frames, len(joints), 3))
    for f in range(n_frames):
        root.loadPose(f)
        for k, joint in enumerate(joints):
            out[f, k] = tuple(joint.PositionWorld)
    return out


def default_data() -> Path:
    env = os.environ.get("MOCAP_GPDM_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "data" / "mocap"


def longer_bvh(src: Path, dst: Path, n_frames: int) -> int:
    """Write ``src`` with its frame lines repeated (cyclically) to ``n_frames`` frames; returns ``n_frames``."""
    text = src.read_text(encoding="utf-8")
    head, motion = text.split("MOTION", 1)
    lines = motion.strip("\n").splitlines()
    frames_line, time_line, data = lines[0], lines[1], [ln for ln in lines[2:] if ln.strip()]
    assert frames_line.startswith("Frames:") and time_line.startswith("Frame Time:")
    out = [data[i % len(data)] for i in range(n_frames)]
    dst.write_text(head + "MOTION\n" + f"Frames: {n_frames}\n{time_line}\n" + "\n".join(out) + "\n", encoding="utf-8")
    return n_frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=default_data(), help="folder of the real clips")
    parser.add_argument("--long-frames", type=int, help="frames of the longer clip (default 2752, quick 1200)")
    T.add_timing_args(parser, "io", rounds=7, quick_rounds=2)
    args = T.finish_args(parser.parse_args(argv))
    long_frames = args.long_frames or (1200 if args.quick else 2752)
    bvh = args.data / "bvh" / "cmu_131_01_walk.bvh"
    asf, amc = args.data / "asfamc" / "02.asf", args.data / "asfamc" / "02_01.amc"
    for path in (bvh, asf, amc):
        if not path.is_file():
            parser.error(f"missing {path} (set --data or MOCAP_GPDM_DATA)")
    other = f"bvhio {importlib.metadata.version('bvhio')}" if bvhio is not None else None
    if bvhio is None:
        print("bvhio is not installed (pip install bvhio): timing mocap_gpdm only, no comparison")
    threads = T.resolve_threads(args.blas_threads)
    rows = []
    with tempfile.TemporaryDirectory() as tmp, T.blas_limits(threads), T.MachineLoad() as load:
        blas = T.blas_description()
        T.print_header(f"mocap_gpdm readers vs {other or 'nothing (bvhio missing)'}: parse + forward kinematics", blas)
        print(f"per side: min / median over {args.rounds} interleaved rounds after {args.warmup} warm-up call(s); "
              "ratio = bvhio time / ours (above 1: ours faster), min / median of the per-round ratios")  # fmt: skip
        amc_as_bvh, long_bvh = Path(tmp) / "02_01.bvh", Path(tmp) / f"cmu_131_01_walk_x{long_frames}.bvh"
        save_bvh(read_amc(amc, asf), amc_as_bvh)
        longer_bvh(bvh, long_bvh, long_frames)
        cases = [
            ("cmu_131_01_walk.bvh", lambda: joint_positions(read_bvh(bvh)), bvh),
            (f"cmu_131_01_walk.bvh frames repeated to {long_frames}", lambda: joint_positions(read_bvh(long_bvh)),
             long_bvh),
            ("02_01.amc + 02.asf (bvhio: as BVH)", lambda: joint_positions(read_amc(amc, asf)), amc_as_bvh),
        ]  # fmt: skip
        for label, ours, other_file in cases:
            shape = ours().shape
            sides = {"mocap_gpdm": ours}
            if bvhio is not None:
                sides["bvhio"] = lambda f=other_file: bvhio_positions(f)
            t = T.interleaved(sides, args.rounds, args.warmup)
            ratio = t.ratio("bvhio", "mocap_gpdm") if bvhio is not None else None
            rows.append({"clip": label, "frames": shape[0], "joints": shape[1], "t": t, "ratio": ratio})
            print(f"{label} ({shape[0]} frames x {shape[1]} joints)")
            for name in sides:
                print(f"  {t.side_line(name)}")
            if ratio is not None:
                print(f"  {ratio.line(1)}")
    print(load.note())
    if other is not None:
        print(f"{other}; the AMC row's bvhio column reads the same motion converted to BVH (bvhio has no AMC reader)")
    if args.markdown:
        lines = T.markdown_header(
            f"Readers: parse + forward kinematics, mocap_gpdm vs {other or '(bvhio missing)'}",
            T.command_line("bench_io.py", argv),
            blas,
            load,
            args.warmup,
        )
        lines += [
            f"{args.rounds} rounds. Ratio = **bvhio time / mocap_gpdm time** per round (above 1: mocap_gpdm "
            "faster). bvhio: `readAsHierarchy` + `loadPose` + `PositionWorld` of every joint in every frame; "
            "ours: `read_bvh`/`read_amc` + `joint_positions`. The AMC row's bvhio column reads the same motion "
            "written as BVH (bvhio has no AMC reader).",
            "",
            "| clip | frames | joints | mocap_gpdm min / median | bvhio min / median | bvhio / ours, min "
            "| bvhio / ours, median | bvhio / ours, per round |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
        ]
        for r in rows:
            t, ratio = r["t"], r["ratio"]
            theirs = "-" if ratio is None else f"{T.fmt_seconds(t.min('bvhio'))} / {T.fmt_seconds(t.median('bvhio'))}"
            lines.append(
                f"| {r['clip']} | {r['frames']} | {r['joints']} "
                f"| {T.fmt_seconds(t.min('mocap_gpdm'))} / {T.fmt_seconds(t.median('mocap_gpdm'))} | {theirs} "
                f"| {'-' if ratio is None else f'{ratio.min:.1f}'} | {'-' if ratio is None else f'{ratio.median:.1f}'} "
                f"| {'-' if ratio is None else ratio.rounds_text(1)} |"
            )
        T.write_markdown(args.markdown, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
