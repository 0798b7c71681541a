"""How fast a whole clip goes into a recording: ``send_columns`` against logging frame by frame.

A 2000-frame clip (the bundled sample walk repeated, 22 joints) is written to an ``.rrd``
by :func:`mocap_gpdm.viz.write_recording` of its :func:`mocap_gpdm.presentation.clip_scene`
(joints, bones and bone capsules, column-wise; the scene is built inside the timing, so
both sides include the forward kinematics), and the same joints and bones by the
per-frame loop a user would write with ``rr.set_time`` + ``rr.log``, in the same process
(target: the clip in about a second).

Timing (``scripts/_timing.py``): warm, not cold. Each side first writes one untimed
recording (rerun's start-up, the first ``RecordingStream`` and its file sink), then the two
sides are timed in interleaved rounds (columns, per-frame | per-frame, columns | ...); per
side the min and the median over the rounds, and the ratio **per-frame loop time /
write_recording time** (above 1: ``write_recording`` faster) as the min and the median of
the per-round ratios. Every recording is flushed and closed inside its timing. The
cold cost of the first recording in a process is printed too (one call, not a comparison).

Run ``python scripts/bench_viz.py`` (writes ``data/results/bench_viz.md``, under a minute on
2 cores); ``--quick`` uses 500 frames and 3 rounds.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import _timing as T
import numpy as np

from mocap_gpdm.io import Clip, load_clip, sample_clip_path
from mocap_gpdm.presentation import bone_pairs, clip_scene, metres
from mocap_gpdm.viz import write_recording


def per_frame(clip: Clip, path: Path) -> None:
    import rerun as rr

    rec = rr.RecordingStream("bench")
    rec.save(str(path))
    xyz = metres(clip).astype(np.float32)
    pairs = bone_pairs(clip.skeleton.parents)
    for i in range(clip.n_frames):
        rec.set_time("frame", sequence=i)
        rec.log("world/observed/joints", rr.Points3D(xyz[i]))
        rec.log("world/observed/bones", rr.LineStrips3D(xyz[i][pairs]))
    rec.flush()
    rec.disconnect()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, help="frames of the clip (default 2000, quick 500)")
    T.add_timing_args(p, "viz", rounds=15)
    args = T.finish_args(p.parse_args(argv))
    frames = args.frames or (500 if args.quick else 2000)
    sample = load_clip(sample_clip_path())
    reps = -(-frames // sample.n_frames)
    clip = Clip(sample.skeleton, np.tile(sample.values, (reps, 1))[:frames], sample.frame_time, "bench")
    threads = T.resolve_threads(args.blas_threads)
    title = (f"{clip.n_frames} frames × {clip.skeleton.n_joints} joints into a recording: write_recording "
             "(joints, bones, capsules, send_columns) vs a per-frame rr.log loop (joints, bones)")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp, T.blas_limits(threads), T.MachineLoad() as load:
        blas = T.blas_description()
        T.print_header(title, blas)
        tmp = Path(tmp)
        start = time.perf_counter()
        write_recording(tmp / "cold.rrd", clip_scene(clip))
        cold = time.perf_counter() - start
        sides = {
            "write_recording": lambda: write_recording(tmp / "columns.rrd", clip_scene(clip)),
            "per-frame rr.log": lambda: per_frame(clip, tmp / "frames.rrd"),
        }
        t = T.interleaved(sides, args.rounds, args.warmup, number=1)
        ratio = t.ratio("per-frame rr.log", "write_recording")
        size = {name: (tmp / f).stat().st_size for name, f in (("columns", "columns.rrd"), ("frames", "frames.rrd"))}
    import rerun

    print(f"cold: the first write_recording of the process took {T.fmt_seconds(cold)} (rerun {rerun.__version__})")
    print(f"warm, after {args.warmup} untimed recording(s) per side:")
    for name in sides:
        print(f"  {t.side_line(name)}")
    print(f"  {ratio.line()}  (above 1: write_recording faster)")
    print(f"files: {size['columns'] / 1e6:.1f} MB (write_recording), {size['frames'] / 1e6:.1f} MB (per frame)")
    print(load.note())
    if args.markdown:
        lines = T.markdown_header(f"Recordings (rerun {rerun.__version__}): {title}",
                                  T.command_line("bench_viz.py", argv), blas, load, args.warmup)  # fmt: skip
        lines += [
            f"{args.rounds} rounds, warm (after an untimed recording per side). Ratio = **per-frame loop time / "
            "write_recording time** per round (above 1: write_recording faster). write_recording logs more "
            "(bone capsules as well as joints and bones).",
            "",
            "| side | min | median |",
            "| --- | ---: | ---: |",
        ]
        lines += [f"| {name} | {T.fmt_seconds(t.min(name))} | {T.fmt_seconds(t.median(name))} |" for name in sides]
        lines += [
            "",
            "| ratio | min | median | per round |",
            "| --- | ---: | ---: | --- |",
            f"| per-frame rr.log / write_recording | {ratio.min:.2f} | {ratio.median:.2f} "
            f"| {', '.join(f'{r:.2f}' for r in ratio.per_round)} |",
            "",
            f"Cold (not a comparison): the first `write_recording` of the process, rerun's start-up included, "
            f"took {T.fmt_seconds(cold)}.",
        ]
        T.write_markdown(args.markdown, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
