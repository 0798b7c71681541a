"""The ``mocap-gpdm`` command line.

Only wiring lives here (DESIGN.md §2): each subcommand parses its arguments, calls the
package, and turns bad input (``ValueError``, ``MocapFormatError``, missing files, model
files that are not ones) into one-line messages with exit code 2. Outputs are written
atomically, so a failure or Ctrl-C never leaves half-written files.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from . import __version__

__all__ = ["build_parser", "main"]

_DESCRIPTION = """\
Gaussian process dynamical models over dual quaternions (SE(3)) for motion capture.

mocap_gpdm turns BVH, CMU ASF/AMC and C3D clips into observation matrices,
learns a GPDM whose latent trajectory lives on SE(3), and writes rerun
recordings of latent poses, their uncertainty and reconstructed skeletons.

examples:
  mocap-gpdm demo                                  # train on the bundled walk, write runs/demo
  mocap-gpdm train walk.bvh --every 2 --holdout 0.2 --out runs/walk
  mocap-gpdm predict runs/walk/model.npz --frames 120 --bvh runs/walk/next.bvh
  mocap-gpdm view runs/walk/model.npz --rrd runs/walk/view.rrd
  mocap-gpdm convert clips/ --to mcap --out converted/
"""


def _sub(sub, name: str, summary: str, description: str):
    return sub.add_parser(
        name, help=summary, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )


def _add_training_options(p: argparse.ArgumentParser, *, every: int, holdout: float, out: str) -> None:
    from .model.kernels import KERNEL_NAMES
    from .model.latent import LATENT_NAMES

    p.add_argument("--latent", choices=LATENT_NAMES, default="se3", help="latent space (default: se3)")
    p.add_argument("--kernel", choices=KERNEL_NAMES, help="observation kernel (default: positive definite)")
    p.add_argument("--every", type=int, default=every, metavar="K", help=f"keep every K-th frame (default {every})")
    p.add_argument(
        "--holdout", type=float, default=holdout, metavar="FRACTION",
        help=f"last fraction of each clip kept out of training and forecast (default {holdout:g})",
    )  # fmt: skip
    p.add_argument("--iters", type=int, default=2000, metavar="N", help="L-BFGS-B iteration cap (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the initialisation perturbation (default 0)")
    p.add_argument("--out", type=Path, default=Path(out), metavar="DIR", help=f"output folder (default {out})")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mocap-gpdm``."""
    from .convert import FORMATS

    parser = argparse.ArgumentParser(
        prog="mocap-gpdm", description=_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    demo = _sub(
        sub, "demo", "train on the bundled CMU walk and write a recording",
        "Train an SE(3) GPDM on the CMU walk 07_01 that ships with mocap_gpdm (120 Hz, every 2nd frame,\n"
        "last 20 % forecast) and write DIR/model.npz, DIR/recording.rrd and DIR/report.json.\n"
        "(CMU data: mocap.cs.cmu.edu, created with funding from NSF EIA-0196217.)\n\n"
        "example:\n  mocap-gpdm demo && rerun runs/demo/recording.rrd",
    )  # fmt: skip
    _add_training_options(demo, every=2, holdout=0.2, out="runs/demo")

    train = _sub(
        sub, "train", "train a GPDM on clips",
        "Train a GPDM on one or more clips of one skeleton; writes DIR/model.npz (checkpointed while it\n"
        "trains), DIR/recording.rrd and DIR/report.json. Ctrl-C stops training and keeps the best state.\n\n"
        "examples:\n  mocap-gpdm train walk.bvh --every 2 --holdout 0.2 --out runs/walk\n"
        "  mocap-gpdm train 07_01.amc --skeleton 07.asf --latent euclidean --out runs/07",
    )  # fmt: skip
    train.add_argument("clips", nargs="+", type=Path, metavar="CLIP", help="BVH, AMC, C3D or mocap_gpdm MCAP files")
    train.add_argument("--skeleton", type=Path, help="ASF skeleton for AMC clips (default: found next to the AMC)")
    train.add_argument("--frame-rate", type=float, help="frame rate of AMC clips (default 120 Hz)")
    _add_training_options(train, every=1, holdout=0.0, out="runs/train")

    predict = _sub(
        sub, "predict", "predict the frames after the training window",
        "Mean prediction of the N frames after the last training frame, at the training frame rate.\n\n"
        "example:\n  mocap-gpdm predict runs/walk/model.npz --frames 120 --bvh next.bvh --rrd next.rrd",
    )  # fmt: skip
    predict.add_argument("model", type=Path, metavar="MODEL")
    predict.add_argument("--frames", type=int, required=True, metavar="N")
    predict.add_argument("--rrd", type=Path, metavar="FILE", help="write a recording of the prediction")
    predict.add_argument("--bvh", type=Path, metavar="FILE", help="write the prediction as BVH")

    view = _sub(
        sub, "view", "write a recording (or a GLB mesh) of a clip or a trained model",
        "Log a clip, or a trained model with its reconstruction, forecast and latent space, into a\n"
        "recording without training; or export one posed frame of a clip as a GLB mesh.\n\n"
        "examples:\n  mocap-gpdm view walk.bvh --rrd walk.rrd && rerun walk.rrd\n"
        "  mocap-gpdm view runs/walk/model.npz --rrd runs/walk/view.rrd\n"
        "  mocap-gpdm view walk.bvh --glb walk.glb --frame 40",
    )  # fmt: skip
    view.add_argument("input", type=Path, metavar="CLIP|MODEL", help="a clip file or a model.npz")
    view.add_argument("--rrd", type=Path, metavar="FILE", help="recording to write")
    view.add_argument("--glb", type=Path, metavar="FILE", help="GLB mesh of one frame of a clip (capsule bones)")
    view.add_argument("--frame", type=int, default=0, metavar="K", help="frame for --glb (default 0)")
    view.add_argument("--skeleton", type=Path, help="ASF skeleton for an AMC clip")

    convert = _sub(
        sub, "convert", "convert clips or folders of clips to MCAP, rrd, BVH or npz",
        "Convert BVH, ASF/AMC, C3D (and mocap_gpdm MCAP) files, or folders of them (searched recursively,\n"
        "layout kept), on all cores. Outputs newer than their inputs are skipped (--force redoes them);\n"
        "a file that fails is reported and the others go on (exit code 1 if any failed).\n\n"
        "examples:\n  mocap-gpdm convert clips/ --to mcap --out converted/\n"
        "  mocap-gpdm convert 07_01.amc 07_02.amc --to bvh --out bvh/ --jobs 2",
    )  # fmt: skip
    convert.add_argument("inputs", nargs="+", type=Path, metavar="INPUT", help="files or folders")
    convert.add_argument("--to", choices=FORMATS, required=True, help="output format")
    convert.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    convert.add_argument("--jobs", type=int, metavar="N", help="processes (default: all cores)")
    convert.add_argument("--skeleton", type=Path, help="ASF skeleton for AMC clips (default: found next to each)")
    convert.add_argument("--force", action="store_true", help="convert even when the output is up to date")
    return parser


class _UserError(Exception):
    """A problem with the user's input, reported as one line."""


def _load_clips(paths: Sequence[Path], skeleton: Path | None, frame_rate: float | None):
    from .io import load_clip

    clips = []
    for p in paths:
        if not p.exists():
            raise _UserError(f"{p}: no such file")
        clips.append(load_clip(p, skeleton=skeleton, frame_rate=frame_rate))
    return clips


def _check_writable(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _UserError(f"{folder}: cannot create the output folder ({exc.strerror})") from None
    if not folder.is_dir():
        raise _UserError(f"{folder}: not a folder")


def _progress_bar(total: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="it", file=sys.stderr, disable=None, leave=False, dynamic_ncols=True)


def _run_training(clips, args: argparse.Namespace) -> int:
    from .training import check_training_options, save_training, train_on_clips

    check_training_options(args.latent, args.kernel, args.every, args.holdout)
    if args.iters < 1:
        raise _UserError(f"--iters: expected a positive number of iterations, got {args.iters}")
    _check_writable(args.out)
    print(f"training a {args.latent} GPDM on {len(clips)} clip(s)...", file=sys.stderr, flush=True)
    with _progress_bar(args.iters, "training") as bar:

        def progress(iteration: int, value: float) -> None:
            bar.update(iteration - bar.n)
            bar.set_postfix(objective=f"{value:.6g}", refresh=False)

        options = {"latent": args.latent, "kernel": args.kernel, "every": args.every, "holdout": args.holdout}
        options.update(iters=args.iters, seed=args.seed, callback=progress, checkpoint=args.out / "model.npz")
        result = train_on_clips(clips, **options)
    paths = save_training(result, args.out)
    r = result.report
    line = f"wrote {paths['model']}, {paths['recording']}, {paths['report']}: "
    line += f"{r['n_frames']} frames × {r['n_dims']} dims, "
    line += (
        f"{r['iterations']} iterations in {r['seconds']:.1f} s ({'converged' if r['converged'] else 'not converged'}), "
    )
    line += f"reconstruction RMSE {r['reconstruction_rmse']:.4g}"
    if "forecast_rmse" in r:
        nn = r["baselines"]["nearest_neighbour"]["rmse_mm"]
        line += f", forecast RMSE {r['forecast_rmse']:.4g} ({r['forecast_rmse_mm']:.1f} mm root-relative;"
        line += f" nearest-neighbour replay {nn:.1f} mm)"
    print(line)
    print(f"open the recording with: rerun {paths['recording']}")
    return 0


def _train(args: argparse.Namespace) -> int:
    return _run_training(_load_clips(args.clips, args.skeleton, args.frame_rate), args)


def _demo(args: argparse.Namespace) -> int:
    from .io import demo_clip_path, load_clip

    return _run_training([load_clip(demo_clip_path())], args)


def _view(args: argparse.Namespace) -> int:
    if args.rrd is None and args.glb is None:
        raise _UserError("nothing to write: give --rrd FILE and/or --glb FILE")
    if not args.input.exists():
        raise _UserError(f"{args.input}: no such file")
    written = []
    if args.input.suffix.lower() == ".npz":
        if args.glb is not None:
            raise _UserError("--glb exports a clip; give a clip file, not a model")
        from .training import result_from_model_file
        from .viz import write_recording

        result = result_from_model_file(args.input)
        _check_writable(_parent(args.rrd))
        write_recording(args.rrd, result=result)
        what = f"a {result.model.latent.name} model of {result.model.params_.shape[0]} frames"
        written.append(str(args.rrd))
    else:
        clip = _load_clips([args.input], args.skeleton, None)[0]
        what = f"{clip.n_frames} frames of {clip.skeleton.n_joints} joints at {clip.frame_rate:g} Hz"
        if args.rrd is not None:
            from .viz import write_recording

            _check_writable(_parent(args.rrd))
            write_recording(args.rrd, clip)
            written.append(str(args.rrd))
        if args.glb is not None:
            from .viz import export_glb

            _check_writable(_parent(args.glb))
            export_glb(clip, args.glb, args.frame)
            written.append(f"{args.glb} (frame {args.frame})")
    print(f"{args.input}: {what}; wrote {', '.join(written)}")
    if args.rrd is not None:
        print(f"open the recording with: rerun {args.rrd}")
    return 0


def _convert(args: argparse.Namespace) -> int:
    from .convert import convert_files, plan_conversion

    if args.jobs is not None and args.jobs < 1:
        raise _UserError(f"--jobs: expected a positive number of processes, got {args.jobs}")
    pairs = plan_conversion(args.inputs, args.to, args.out)
    _check_writable(args.out)
    failed = []
    with _progress_bar(len(pairs), f"converting to {args.to}") as bar:

        def progress(c) -> None:
            bar.update(1)
            if c.status == "failed":
                failed.append(c)

        results = convert_files(pairs, args.to, jobs=args.jobs, skeleton=args.skeleton, force=args.force,
                                progress=progress)  # fmt: skip
    for c in sorted(failed, key=lambda c: str(c.source)):
        message = c.message if c.message.startswith(str(c.source)) else f"{c.source}: {c.message}"
        print(f"mocap-gpdm convert: failed: {message}", file=sys.stderr)
    counts = {s: sum(r.status == s for r in results) for s in ("written", "skipped", "failed")}
    print(f"{len(results)} file(s) to {args.to} in {args.out}: {counts['written']} written, "
          f"{counts['skipped']} up to date, {counts['failed']} failed")  # fmt: skip
    return 1 if counts["failed"] else 0


def _parent(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _predict(args: argparse.Namespace) -> int:
    from .io import save_bvh
    from .training import load_trained, predict_clip

    if not args.model.exists():
        raise _UserError(f"{args.model}: no such file")
    model, spec, extra = load_trained(args.model)
    clip = predict_clip(model, spec, extra, args.frames)
    written = []
    if args.bvh:
        _check_writable(_parent(args.bvh))
        save_bvh(clip, args.bvh)
        written.append(str(args.bvh))
    if args.rrd:
        from .viz import write_recording

        _check_writable(_parent(args.rrd))
        write_recording(args.rrd, clip, name="predicted")
        written.append(str(args.rrd))
    print(
        f"predicted {clip.n_frames} frames at {clip.frame_rate:g} Hz"
        + (f"; wrote {', '.join(written)}" if written else "")
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mocap-gpdm``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from .io.errors import MocapFormatError
    from .model.persistence import ModelFileError

    try:
        commands = {"demo": _demo, "train": _train, "predict": _predict, "view": _view, "convert": _convert}
        return commands[args.command](args)
    except (_UserError, MocapFormatError, ModelFileError, ValueError, FileNotFoundError) as exc:
        print(f"mocap-gpdm {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"mocap-gpdm {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
