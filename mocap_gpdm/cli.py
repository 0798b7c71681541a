"""The ``mocap-gpdm`` command line.

Only wiring lives here (DESIGN.md §2): each subcommand parses its arguments, calls the
package, and turns bad input (:class:`~mocap_gpdm.errors.InputError`, which readers'
``MocapFormatError`` and model files' ``ModelFileError`` are, missing files, a folder in
use) into one-line messages with exit code 2, and an output that cannot be written into
one with exit code 1. Any other exception is a bug: it is reported as an internal error
with its traceback (exit code 1), never as the user's mistake. Outputs are written
atomically, so a failure or Ctrl-C never leaves half-written files.

The package is imported inside the commands, not at the top: ``mocap-gpdm --help`` and
argument errors then need no numpy, scipy or rerun. None of these imports avoids a cycle
(this is the top layer; nothing imports it).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .cli_predict import check_output_folder, parent_folder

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
  mocap-gpdm predict runs/walk/model.npz --frames 60 --samples 50 --rrd runs/walk/samples.rrd
  mocap-gpdm view runs/walk/model.npz --rrd runs/walk/view.rrd
  mocap-gpdm convert clips/ --to mcap --out converted/
  mocap-gpdm fill walk.bvh --gap 120:150 --out filled.bvh   # whole frames missing
"""


def _sub(sub, name: str, summary: str, description: str):
    return sub.add_parser(
        name, help=summary, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )


#: Dynamics order of ``train`` and ``demo`` (mocap_gpdm.training.DEFAULT_ORDER, kept here so that
#: building the parser imports no numerics).
DEFAULT_ORDER = 2


def _add_training_options(p: argparse.ArgumentParser, *, every: int, holdout: float, out: str) -> None:
    from .cli_names import KERNEL_NAMES, LATENT_NAMES

    p.add_argument("--latent", choices=LATENT_NAMES, default="se3", help="latent space (default: se3)")
    p.add_argument("--kernel", choices=KERNEL_NAMES, help="observation kernel (default: positive definite)")
    p.add_argument("--every", type=int, default=every, metavar="K", help=f"keep every K-th frame (default {every})")
    p.add_argument(
        "--holdout", type=float, default=holdout, metavar="FRACTION",
        help=f"last fraction of each clip kept out of training and forecast (default {holdout:g})",
    )  # fmt: skip
    p.add_argument(
        "--order", type=int, choices=(1, 2), default=DEFAULT_ORDER,
        help=f"dynamics order: 2 also sees the last step (Wang et al. 2008; default {DEFAULT_ORDER})",
    )  # fmt: skip
    p.add_argument("--balanced", action="store_true", help="B-GPDM: weight the dynamics term by D/m")
    p.add_argument(
        "--select-dynamics", action="store_true",
        help="choose the dynamics order and length scale by forecast error on the last 20%% of each "
        "training clip (4 extra fits; overrides --order)",
    )  # fmt: skip
    p.add_argument(
        "--last-step-mean", action="store_true",
        help="dynamics GP with the prior mean 'repeat the last step' (keeps moving off the data)",
    )  # fmt: skip
    p.add_argument(
        "--features", choices=("euler", "quaternion", "rotation_vector"), default="euler",
        help="rotation features of skeletal clips: continuous Euler angles, unit quaternions or rotation vectors "
        "(default euler)",
    )  # fmt: skip
    p.add_argument(
        "--inducing", type=_inducing_count, default="auto", metavar="M",
        help="GP solver: M inducing inputs per GP (sparse, cost linear in the frames), 0 for the exact GPs, "
        "or 'auto' (default: exact below 1500 training frames, 200 inducing inputs from there on)",
    )  # fmt: skip
    p.add_argument("--iters", type=int, default=2000, metavar="N", help="L-BFGS-B iteration cap (default 2000)")
    p.add_argument(
        "--tol", type=float, default=None, metavar="T",
        help="stop when an iteration lowers the objective by less than this fraction of it (default 1e-6 for the "
        "exact solver, 1e-5 for the sparse one; a larger one stops sooner)",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the initialisation perturbation (default 0)")
    p.add_argument("--out", type=Path, default=Path(out), metavar="DIR", help=f"output folder (default {out})")
    p.add_argument(
        "--resume", action="store_true",
        help="continue an interrupted run from DIR/checkpoint.npz (same clips and options)",
    )  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mocap-gpdm``."""
    from .cli_names import BVH_UNITS
    from .cli_names import CONVERT_FORMATS as FORMATS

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
        "Train a GPDM on one or more clips of one skeleton; writes DIR/model.npz, DIR/recording.rrd and\n"
        "DIR/report.json. While it trains, DIR/checkpoint.npz holds the best state so far (every 10\n"
        "iterations; predict and view read it, --resume continues from it). Ctrl-C or SIGTERM stops\n"
        "training, keeps the best state and still writes every output (exit code 130 / 143).\n"
        "Marker clips (C3D) are modelled as absolute marker positions; missing (NaN) samples are left\n"
        "out of the fit (--max-gap fills short gaps by interpolation first).\n\n"
        "examples:\n  mocap-gpdm train walk.bvh --every 2 --holdout 0.2 --out runs/walk\n"
        "  mocap-gpdm train 07_01.amc 07_02.amc --every 2 --holdout 0.2 --out runs/07\n"
        "  mocap-gpdm train 07_01.amc --skeleton 07.asf --latent euclidean --out runs/07e\n"
        "  mocap-gpdm train gait.c3d --every 2 --max-gap 1 --out runs/gait\n"
        "  mocap-gpdm train walk.bvh --every 2 --out runs/walk --resume   # after an interruption",
    )  # fmt: skip
    train.add_argument("clips", nargs="+", type=Path, metavar="CLIP", help="BVH, AMC, C3D or mocap_gpdm MCAP files")
    train.add_argument("--skeleton", type=Path, help="ASF skeleton for AMC clips (default: found next to the AMC)")
    train.add_argument("--frame-rate", type=float, help="frame rate of AMC clips (default 120 Hz)")
    train.add_argument(
        "--max-gap", type=float, default=0.0, metavar="SECONDS",
        help="marker clips: fill gaps of missing samples up to this long by linear interpolation (default 0); "
        "longer ones stay missing, and the GPDM trains with them left out",
    )  # fmt: skip
    _add_training_options(train, every=1, holdout=0.0, out="runs/train")

    from .cli_predict import PREDICT_DESCRIPTION, PREDICT_SUMMARY, add_predict_arguments

    add_predict_arguments(_sub(sub, "predict", PREDICT_SUMMARY, PREDICT_DESCRIPTION))

    from .cli_fill import FILL_DESCRIPTION, FILL_SUMMARY, add_fill_arguments

    add_fill_arguments(_sub(sub, "fill", FILL_SUMMARY, FILL_DESCRIPTION))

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
        sub, "convert", "convert clips or folders of clips to MCAP, rrd, BVH, npz or a Parquet dataset",
        "Convert BVH, ASF/AMC, C3D (and mocap_gpdm MCAP) files, or folders of them (searched recursively,\n"
        "layout kept), on all cores. Outputs that DIR/manifest.json records as made from the same inputs\n"
        "(content hashes) and options are skipped (--force redoes them);\n"
        "a file that fails is reported and the others go on (exit code 1 if any failed; a worker that\n"
        "dies fails only its files). --to parquet writes a dataset: DIR/clips/ (one table per clip) and\n"
        "DIR/index.parquet, which mocap_gpdm.io.read_dataset(DIR) opens. --scheduler dask runs the files\n"
        "on a local Dask cluster of --jobs workers, --scheduler tcp://HOST:PORT on a running one\n"
        "(pip install \"mocap-gpdm[dask]\").\n\n"
        "examples:\n  mocap-gpdm convert clips/ --to mcap --out converted/\n"
        "  mocap-gpdm convert 07_01.amc 07_02.amc --to bvh --out bvh/ --jobs 2\n"
        "  mocap-gpdm convert cmu/ --to parquet --out cmu_dataset/ --scheduler tcp://head-node:8786",
    )  # fmt: skip
    convert.add_argument("inputs", nargs="+", type=Path, metavar="INPUT", help="files or folders")
    convert.add_argument("--to", choices=FORMATS, required=True, help="output format")
    convert.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    convert.add_argument("--jobs", type=int, metavar="N", help="processes (default: all cores)")
    convert.add_argument("--skeleton", type=Path, help="ASF skeleton for AMC clips (default: found next to each)")
    convert.add_argument("--force", action="store_true", help="convert even when the output is up to date")
    convert.add_argument("--unit", choices=BVH_UNITS, default="file",
                         help="length unit of --to bvh: file (the input's), m (for Blender) or cm")  # fmt: skip
    convert.add_argument(
        "--scheduler", default="processes", metavar="WHERE",
        help="processes (default), dask (a local cluster of --jobs workers) or tcp://HOST:PORT",
    )  # fmt: skip
    return parser


class _UserError(Exception):
    """A problem with the user's input, reported as one line."""


class _WriteFailed(Exception):
    """An output could not be written after training (exit code 1); the message says what was saved."""


def _load_clips(paths: Sequence[Path], skeleton: Path | None, frame_rate: float | None):
    from .io import load_clip

    clips = []
    for p in paths:
        if not p.exists():
            raise _UserError(f"{p}: no such file")
        clips.append(load_clip(p, skeleton=skeleton, frame_rate=frame_rate))
    return clips


class _TrainingProgress:
    """A progress line for L-BFGS-B: iterations, objective and its relative change, elapsed time.

    No bar towards the iteration cap: a fit stops at convergence (relative change below
    1e-6), usually long before the cap, so an estimate from the cap would be wrong.
    """

    def __init__(self, cap: int) -> None:
        from tqdm import tqdm

        self.cap = cap
        fmt = "{desc}: {n_fmt} it [{elapsed}, {rate_fmt}{postfix}]"
        self.bar = tqdm(total=None, desc="training", unit="it", file=sys.stderr, disable=None, leave=False,
                        dynamic_ncols=True, bar_format=fmt)  # fmt: skip
        self.last: float | None = None

    def __call__(self, iteration: int, value: float) -> None:
        change = abs(value - self.last) / max(abs(value), abs(self.last), 1.0) if self.last is not None else None
        self.last = value
        self.bar.update(iteration - self.bar.n)
        postfix = f"objective {value:.6g}"
        if change is not None:
            postfix += f", change {change:.1e} (stops below 1e-6 or at {self.cap} it)"
        self.bar.set_postfix_str(postfix, refresh=False)

    def close(self) -> None:
        self.bar.close()


class _Interrupts:
    """SIGINT and SIGTERM while training: stop the fit, keep the best state, write every output.

    The handler only sets a flag, which the fit checks before each objective evaluation
    (:meth:`~mocap_gpdm.model.gpdm.GPDM.fit`'s ``should_stop``), so a signal never lands in
    the middle of writing a file; further signals while the outputs are written are
    acknowledged and ignored. ``exit_code`` is 130 (SIGINT) or 143 (SIGTERM) after one.
    """

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> _Interrupts:
        import signal

        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        import signal

        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, frame) -> None:
        import signal

        name = signal.Signals(signum).name
        if self.received is None:
            self.received = signum
            print(f"\n{name}: stopping training; keeping the best state and writing the outputs", file=sys.stderr)
        else:
            print(f"\n{name}: still writing the outputs; they are kept", file=sys.stderr)

    def should_stop(self) -> bool:
        return self.received is not None

    @property
    def exit_code(self) -> int:
        return 0 if self.received is None else 128 + int(self.received)


def _progress_bar(total: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="file", file=sys.stderr, disable=None, leave=False, dynamic_ncols=True)


def _run_training(clips, args: argparse.Namespace) -> int:
    from .atomic import remove_stale_temporaries
    from .model.gpdm import check_tolerance
    from .runlock import FolderLock
    from .training import (
        check_training_options,
        estimate_fit_seconds,
        evaluate_fit,
        fit_gpdm,
        load_checkpoint,
        make_gpdm,
        prepare_training,
        save_checkpoint,
    )

    check_training_options(args.latent, args.kernel, args.every, args.holdout)
    if args.iters < 1:
        raise _UserError(f"--iters: expected a positive number of iterations, got {args.iters}")
    check_tolerance(args.tol, "--tol")
    data = prepare_training(clips, every=args.every, holdout=args.holdout, max_gap=getattr(args, "max_gap", 0.0),
                            features=args.features, inducing=args.inducing, keep_missing=True)  # fmt: skip
    out: Path = args.out
    check_output_folder(out, ("model.npz", "recording.rrd", "report.json", "checkpoint.npz"))
    checkpoint = out / "checkpoint.npz"
    settings = {"latent": args.latent, "kernel": args.kernel, "seed": args.seed, "order": args.order,
                "balanced": args.balanced, "features": args.features,
                "mean_last_step": args.last_step_mean, "inducing": args.inducing}  # fmt: skip
    with FolderLock(out, f"mocap-gpdm {args.command}"):
        remove_stale_temporaries(out)
        resume = None
        if args.resume:
            if not checkpoint.is_file():
                raise _UserError(f"--resume: no checkpoint to resume from at {checkpoint}")
            resume = load_checkpoint(checkpoint, data, settings)
        dynamics = {"order": args.order}
        selection = None
        if args.select_dynamics and resume is None:
            from .training import select_dynamics

            print("choosing the dynamics on the training clips' last 20 % (4 fits)...", file=sys.stderr, flush=True)
            selection = select_dynamics(data, args.latent, args.kernel, iters=args.iters, seed=args.seed, tol=args.tol,
                                        balanced=args.balanced, mean_last_step=args.last_step_mean,
                                        inducing=args.inducing)  # fmt: skip
            dynamics = selection.options
            scores = ", ".join(_dynamics_label(c) + f": {c['validation_mpjpe_mm']:.1f} mm" for c in selection.scores)
            print(f"chose {_dynamics_label(dynamics)} ({scores})", file=sys.stderr, flush=True)
        model = make_gpdm(args.latent, args.kernel, balanced=args.balanced, mean_last_step=args.last_step_mean,
                          inducing=args.inducing, **dynamics)  # fmt: skip
        per_eval, expected = estimate_fit_seconds(data, model, args.iters, args.tol)
        n_rows = data.obs.Y.shape[0]
        m = model.inducing_for(n_rows)
        n_missing = int((~data.obs.observed).sum())
        dims = f"{n_rows} frames × {data.obs.Y.shape[1]} dims"
        dims += f" ({n_missing} entries missing, left out of the fit)" if n_missing else ""
        solver = f"sparse solver with {m} inducing inputs per GP" if m else "exact solver"
        what = f"a {args.latent} GPDM on {len(clips)} clip(s), {dims}, {solver}"
        print(f"training {what}" + (f", resuming at iteration {resume.report_.iterations}" if resume else "") + "...",
              file=sys.stderr, flush=True)  # fmt: skip
        if expected > 60.0:
            print(
                f"note: this fit may take about {_duration(expected)} ({1000 * per_eval:.0f} ms per evaluation "
                f"measured on this machine, ~{expected / per_eval:.0f} evaluations); {checkpoint} is updated every "
                "10 iterations, Ctrl-C stops and keeps the best state, --resume continues. Fewer frames "
                "(--every) or a larger --tol train faster.", file=sys.stderr, flush=True,
            )  # fmt: skip
        progress = _TrainingProgress(args.iters)
        with _Interrupts() as interrupts:
            try:
                seconds = fit_gpdm(
                    data, model, iters=args.iters, seed=args.seed, tol=args.tol, callback=progress, resume=resume,
                    checkpoint=lambda m: save_checkpoint(m, data, settings, checkpoint),
                    should_stop=interrupts.should_stop,
                )  # fmt: skip
            finally:
                progress.close()
            result = evaluate_fit(data, model, settings, seconds)
            if selection is not None:
                result.report["dynamics_selection"] = selection.to_report()
            paths = _write_training(result, out, checkpoint)
        if interrupts.received is not None:  # keep the state for --resume
            save_checkpoint(model, data, settings, checkpoint)
        else:
            try:
                checkpoint.unlink()  # the finished model supersedes it
            except OSError:
                pass
    for line in _summary(result.report, paths):
        print(line)
    if interrupts.exit_code:
        print(f"mocap-gpdm {args.command}: interrupted; wrote the outputs of the best state so far", file=sys.stderr)
    return interrupts.exit_code


def _dynamics_label(options: dict) -> str:
    """``order 1`` or ``order 2 (history 1)``: a dynamics candidate of ``--select-dynamics``."""
    if options.get("order", 1) == 1:
        return "order 1"
    return f"order 2 (history {options.get('history_length_scale', 1.0):g})"


def _write_training(result, out: Path, checkpoint: Path) -> dict[str, Path]:
    """Write the outputs; if one fails, keep the model (model.recovered.npz or a temporary folder)."""
    import tempfile

    from .atomic import OutputError
    from .training import save_model_file, save_training

    written: list[Path] = []
    try:
        return save_training(result, out, written)
    except OutputError as exc:
        if written:
            raise _WriteFailed(
                f"{exc}; wrote {', '.join(map(str, written))} (predict and view read the model)"
            ) from None
        extra = {"last_root": result.last_root, "report": result.report}
        fallbacks = [out / "model.recovered.npz", Path(tempfile.gettempdir()) / f"mocap-gpdm-{os.getpid()}-model.npz"]
        for target in fallbacks:
            try:
                save_model_file(result.model, result.spec, extra, target)
            except OutputError:
                continue
            raise _WriteFailed(f"{exc}; the trained model was saved to {target} (predict and view read it)") from None
        kept = f"; the last checkpoint is {checkpoint}" if checkpoint.is_file() else ""
        raise _WriteFailed(f"{exc}; the model could not be saved anywhere else either{kept}") from None


def _inducing_count(text: str) -> int | str:
    """``--inducing``: ``auto`` or a number of inducing inputs ≥ 0."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'auto' or a number of inducing inputs, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected 0 (exact) or a positive number of inducing inputs, got {value}")
    return value


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def _summary(report: dict, paths: dict[str, Path]) -> list[str]:
    """The lines ``train`` prints: outputs, fit, and every clip's forecast error next to the baselines."""
    names = {"nearest_neighbour": "nearest-neighbour replay", "constant_velocity": "constant velocity",
             "freeze": "freeze", "mean": "mean pose", "gpdm": "GPDM"}  # fmt: skip
    status = "converged" if report["converged"] else "not converged"
    m = report.get("inducing_points", 0)
    solver = f"sparse solver, {m} inducing inputs per GP" if m else "exact solver"
    lines = [
        f"wrote {paths['model']}, {paths['recording']}, {paths['report']}",
        f"{report['n_frames']} frames × {report['n_dims']} dims, {solver}, {report['iterations']} iterations in "
        f"{report['seconds']:.1f} s ({status}); reconstruction {report['reconstruction_mpjpe_mm']:.1f} mm MPJPE",
    ]
    for row in report.get("forecast", []):
        if not row["whole"]:
            continue
        ranked = sorted(row["baselines"].items(), key=lambda kv: kv[1])
        best = row["best"]
        parts = [f"{names[k]} {v:.1f}" + (" (best)" if k == best else "") for k, v in ranked]
        gpdm = f"GPDM {row['mpjpe_mm']:.1f} mm" + (" (best)" if best == "gpdm" else "")
        lines.append(
            f"forecast of {row['clip']}, {row['frames']} frames ({row['horizon_s']:.2f} s), MPJPE: {gpdm}; "
            + ", ".join(parts) + f" [observation RMSE {row['rmse']:.3g}, angles wrapped]"
        )  # fmt: skip
    lines.append(f"open the recording with: rerun {paths['recording']}")
    return lines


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
        check_output_folder(parent_folder(args.rrd))
        write_recording(args.rrd, result.scene())
        what = f"a {result.model.latent.name} model of {result.model.params_.shape[0]} frames"
        written.append(str(args.rrd))
    else:
        clip = _load_clips([args.input], args.skeleton, None)[0]
        what = f"{clip.n_frames} frames of {clip.skeleton.n_joints} joints at {clip.frame_rate:g} Hz"
        if args.rrd is not None:
            from .presentation import clip_scene
            from .viz import write_recording

            check_output_folder(parent_folder(args.rrd))
            write_recording(args.rrd, clip_scene(clip))
            written.append(str(args.rrd))
        if args.glb is not None:
            from .presentation import mesh_pose
            from .viz import export_glb

            check_output_folder(parent_folder(args.glb))
            export_glb(mesh_pose(clip, args.frame), args.glb)
            written.append(f"{args.glb} (frame {args.frame})")
    print(f"{args.input}: {what}; wrote {', '.join(written)}")
    if args.rrd is not None:
        print(f"open the recording with: rerun {args.rrd}")
    return 0


def _convert(args: argparse.Namespace) -> int:
    from .convert import convert_files, plan_conversion
    from .executors import check_scheduler

    if args.jobs is not None and args.jobs < 1:
        raise _UserError(f"--jobs: expected a positive number of processes, got {args.jobs}")
    check_scheduler(args.scheduler)
    if args.unit != "file" and args.to != "bvh":
        raise _UserError(f"--unit: a length unit is for --to bvh, not --to {args.to}")
    pairs = plan_conversion(args.inputs, args.to, args.out)
    check_output_folder(args.out)
    failed = []
    with _progress_bar(len(pairs), f"converting to {args.to}") as bar:

        def progress(c) -> None:
            bar.update(1)
            if c.status == "failed":
                failed.append(c)

        results = convert_files(pairs, args.to, jobs=args.jobs, skeleton=args.skeleton, force=args.force,
                                progress=progress, scheduler=args.scheduler, unit=args.unit)  # fmt: skip
    for c in sorted(failed, key=lambda c: str(c.source)):
        message = c.message if c.message.startswith(str(c.source)) else f"{c.source}: {c.message}"
        print(f"mocap-gpdm convert: failed: {message}", file=sys.stderr)
    counts = {s: sum(r.status == s for r in results) for s in ("written", "skipped", "failed")}
    print(f"{len(results)} file(s) to {args.to} in {args.out}: {counts['written']} written, "
          f"{counts['skipped']} up to date, {counts['failed']} failed")  # fmt: skip
    return 1 if counts["failed"] else 0


def _predict(args: argparse.Namespace) -> int:
    from .cli_predict import predict

    return predict(args)


def _fill(args: argparse.Namespace) -> int:
    from .cli_fill import fill

    return fill(args)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mocap-gpdm``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from .atomic import OutputError
    from .errors import InputError
    from .runlock import FolderBusyError

    try:
        commands = {"demo": _demo, "train": _train, "predict": _predict, "fill": _fill, "view": _view,
                    "convert": _convert}  # fmt: skip
        return commands[args.command](args)
    except (_WriteFailed, OutputError) as exc:  # the environment, after the input was accepted
        print(f"mocap-gpdm {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except (_UserError, InputError, FolderBusyError, FileNotFoundError) as exc:  # the user's input
        print(f"mocap-gpdm {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"mocap-gpdm {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - anything else is a bug: say so, with the traceback
        import traceback

        traceback.print_exc(file=sys.stderr)
        print(
            f"mocap-gpdm {args.command}: internal error ({type(exc).__name__}): this is a bug in mocap_gpdm "
            f"{__version__}, not a problem with your input; please report it with the traceback above",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
