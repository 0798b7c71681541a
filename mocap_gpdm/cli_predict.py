"""``mocap-gpdm predict``: the forecast, sampled forecasts, and what they write (BVH, npz, recording).

Wiring only, as in :mod:`mocap_gpdm.cli` (which builds the parser with
:func:`add_predict_arguments` and runs :func:`predict`): bad input raises
:class:`~mocap_gpdm.errors.InputError`, which the command line reports as one line with
exit code 2. The package is imported inside the functions, so that building the parser
needs no numpy. This module does not import :mod:`mocap_gpdm.cli` (``python -m
mocap_gpdm.cli`` runs that module as ``__main__``; importing it again here would make a
second copy of its exception classes).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .cli_names import BVH_UNITS

__all__ = ["PREDICT_SUMMARY", "PREDICT_DESCRIPTION", "MAX_SAMPLES", "MAX_SAMPLE_FRAMES", "add_predict_arguments",
           "predict"]  # fmt: skip

#: Most sampled forecasts of one ``predict --samples``.
MAX_SAMPLES = 1000
#: Most sampled frames (``--samples`` times ``--frames``): each is a decoded pose in memory and in the npz.
MAX_SAMPLE_FRAMES = 500_000

PREDICT_SUMMARY = "predict the frames after the training window, or forecast another clip"

PREDICT_DESCRIPTION = (
    "Without --from: forecast of the N frames after the first clip's last training frame (from\n"
    "its last 0.25 s, as train forecasts), at the training frame rate. With --from CLIP\n"
    "--start K: forecast CLIP (a clip of the model's skeleton the model need not have seen)\n"
    "from its frame K on, at the model's rate (every --every-th frame): the latent states of\n"
    "the --context seconds before K are inferred, then the most probable continuation is\n"
    "decoded; the first predicted frame stands for frame K (0-based, before thinning), and K may\n"
    "be the clip's frame count (a forecast past its end). Where CLIP has the frames, the\n"
    "forecast's error (MPJPE, mm) is printed next to the nearest-neighbour and freeze baselines.\n\n"
    "--samples S also draws S forecasts from the dynamics' predictive distribution, each step\n"
    "from the sample's own state. How widely they spread is set by two scales that train fits on\n"
    "the held-out tails of its clips (--holdout) and stores in the model file: s² multiplies the\n"
    "dynamics' predictive variance, c² adds that many times the observation GP's variance to each\n"
    "pose (fitted relative to how far the forecast's context lies from the training frames);\n"
    "the samples also carry the context's difference from the model's poses forward, fading by\n"
    "a fitted factor per frame. A model trained without --holdout has none, and the model's own\n"
    "scales (s² = 1, c² = 0) usually spread the samples badly; --variance-scale and --pose-noise\n"
    "set either one. --npz then holds every sample (--bvh still the forecast), and --rrd shows\n"
    "the forecast with a band of every joint's 2σ ellipsoid over the samples, a few samples as\n"
    "thin skeletons, the sampled latent trajectories and the spread per frame; no drawn size\n"
    "exceeds a tenth of the skeleton's size or of the latent trajectory's extent, and the labels\n"
    "say where one was capped.\n\n"
    "examples:\n  mocap-gpdm predict runs/walk/model.npz --frames 120 --bvh next.bvh --rrd next.rrd\n"
    "  mocap-gpdm predict runs/07/model.npz --from 07_02.amc --start 100 --frames 60 --bvh f.bvh --npz f.npz\n"
    "  mocap-gpdm predict runs/07/model.npz --from 07_02.amc --start 100 --frames 60 --samples 50 --rrd s.rrd"
)


def add_predict_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``mocap-gpdm predict``."""
    p.add_argument("model", type=Path, metavar="MODEL")
    p.add_argument("--frames", type=int, required=True, metavar="N", help="frames to predict")
    p.add_argument("--from", dest="source", type=Path, metavar="CLIP", help="forecast this clip (BVH, AMC, C3D)")
    p.add_argument("--start", type=int, metavar="K", help="with --from: frame the forecast starts at")
    p.add_argument(
        "--context", type=float, default=0.25, metavar="SECONDS",
        help="with --from: seconds before K whose latent states are inferred (default 0.25)",
    )  # fmt: skip
    p.add_argument("--skeleton", type=Path, help="with --from: ASF skeleton of an AMC clip")
    p.add_argument(
        "--samples", type=int, metavar="S",
        help=f"also draw S sampled forecasts (1 to {MAX_SAMPLES}) with the model file's sampling scales",
    )  # fmt: skip
    p.add_argument("--seed", type=int, metavar="N", help="with --samples: seed of the samples (default 0)")
    p.add_argument(
        "--variance-scale", type=float, metavar="S2",
        help="with --samples: s², the factor on the dynamics' predictive variance at every step "
        "(default: the one train fitted on held-out tails, else 1)",
    )  # fmt: skip
    p.add_argument(
        "--pose-noise", type=float, metavar="C2",
        help="with --samples: c², how many times the observation GP's predictive variance is added to "
        "each sampled pose (default: the one train fitted on held-out tails, times the context's misfit, "
        "else 0)",
    )  # fmt: skip
    p.add_argument("--rrd", type=Path, metavar="FILE", help="write a recording of the prediction (and its samples)")
    p.add_argument("--bvh", type=Path, metavar="FILE", help="write the prediction (the most probable one) as BVH")
    p.add_argument("--unit", choices=BVH_UNITS, default="file",
                   help="length unit of --bvh: file (the clip's, default), m (Blender's scale) or cm")  # fmt: skip
    p.add_argument(
        "--npz", type=Path, metavar="FILE",
        help="write joint positions (samples, frames, joints, 3) in metres (S = 1: the prediction) with "
        "mean_positions, frame_time, joint_names, start",
    )  # fmt: skip


def predict(args: argparse.Namespace) -> int:
    """Run ``mocap-gpdm predict`` (see :data:`PREDICT_DESCRIPTION`); returns the exit code."""
    import numpy as np

    from .errors import InputError
    from .io import save_bvh
    from .training import forecast_after_training, load_trained, sample_forecast

    if not args.model.exists():
        raise InputError(f"{args.model}: no such file")
    if args.source is None and (args.start is not None or args.skeleton is not None):
        raise InputError("--start and --skeleton go with --from CLIP")
    if args.source is not None and args.start is None:
        raise InputError("--from: give the frame to forecast from with --start K")
    if args.unit != "file" and args.bvh is None:
        raise InputError("--unit is the length unit of --bvh FILE")
    n_samples = _check_samples(args)
    for path in (args.bvh, args.rrd, args.npz):
        if path is not None:
            check_output_folder(parent_folder(path))
    model, spec, extra = load_trained(args.model)
    errors = ""
    if args.source is None:
        forecast = forecast_after_training(model, spec, extra, args.frames)
        start = None
    else:
        forecast, errors = _forecast_other_clip(model, spec, extra, args)
        start = forecast.start
    scales, scales_note = {}, ""
    if n_samples:  # the pose noise may be relative to the forecast's context, so the samples come after it
        scales, scales_note = _sampling_scales(extra, args, forecast)
        rng = np.random.default_rng(0 if args.seed is None else args.seed)
        forecast = sample_forecast(model, forecast, n_samples, rng, **scales)
    clip = forecast.predicted
    written = []
    if args.bvh:
        save_bvh(clip, args.bvh, unit=args.unit)
        written.append(str(args.bvh))
    if args.npz:
        record = {}
        if n_samples:
            record = {"seed": 0 if args.seed is None else args.seed, **scales, "scales": scales_note,
                      "context_misfit": float(forecast.context_misfit)}  # fmt: skip
        _save_positions(args.npz, clip, start, forecast.samples, record)
        written.append(str(args.npz))
    if args.rrd:
        _write_recording(args, model, forecast, n_samples, scales, scales_note)
        written.append(str(args.rrd))
    where = "" if start is None else f" of {args.source.name} from frame {start}"
    sampled = ""
    if n_samples:
        sampled = (f"; {n_samples} sampled forecasts (seed {0 if args.seed is None else args.seed}) with "
                   f"{_scales_text(scales)}, {scales_note}")  # fmt: skip
    print(
        f"predicted {clip.n_frames} frames{where} at {clip.frame_rate:g} Hz{errors}{sampled}"
        + (f"; wrote {', '.join(written)}" if written else "")
    )
    return 0


def _check_samples(args: argparse.Namespace) -> int:
    """``--samples`` (0 without it), and the options that need it."""
    import math

    from .errors import InputError

    S = args.samples
    if S is None:
        given = [name for name, value in (("--seed", args.seed), ("--variance-scale", args.variance_scale),
                                          ("--pose-noise", args.pose_noise)) if value is not None]  # fmt: skip
        if given:
            raise InputError(f"{' and '.join(given)} go{'es' if len(given) == 1 else ''} with --samples S")
        return 0
    if S < 1:
        raise InputError(f"--samples: expected a positive number of sampled forecasts, got {S}")
    if S > MAX_SAMPLES:
        raise InputError(f"--samples: at most {MAX_SAMPLES} sampled forecasts, got {S}")
    if args.frames >= 1 and S * args.frames > MAX_SAMPLE_FRAMES:
        raise InputError(
            f"--samples {S} × --frames {args.frames} = {S * args.frames} sampled frames, more than the "
            f"{MAX_SAMPLE_FRAMES} kept in memory at once; give fewer samples or frames"
        )
    for flag, value in (("--variance-scale", args.variance_scale), ("--pose-noise", args.pose_noise)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise InputError(f"{flag}: expected a non-negative number, got {value:g}")
    return int(S)


def _sampling_scales(extra: dict, args: argparse.Namespace, forecast) -> tuple[dict[str, float], str]:
    """The scales of the samples (the model file's, the model's own, or the flags') and where they come from."""
    from .training import sampling_scales_of
    from .training.calibrate import MODEL_SCALES

    fitted = sampling_scales_of(extra)
    scales = dict(MODEL_SCALES) if fitted is None else fitted.kwargs(forecast)
    if fitted is None:
        note = ("the model's own scales: this model file has none fitted (train with --holdout fits them on "
                "held-out tails), and the model's own usually spread the samples badly")  # fmt: skip
    else:
        note = f"fitted by train on {fitted.fitted_on or 'held-out frames'}"
        if fitted.per_context:
            note += (f" (c² = {fitted.observation_noise:g} × the context's misfit "
                     f"{float(forecast.context_misfit):.3g})")  # fmt: skip
    given = []
    for flag, key, value in (("--variance-scale", "variance_scale", args.variance_scale),
                             ("--pose-noise", "observation_noise", args.pose_noise)):  # fmt: skip
        if value is not None:
            scales[key] = float(value)
            given.append(flag)
    if len(given) == 2:
        note = "given with --variance-scale and --pose-noise"
    elif given:
        note = f"{given[0]} given, the other {note}"
    return scales, note


def _scales_text(scales: dict[str, float]) -> str:
    text = f"s² = {scales['variance_scale']:.3g}, c² = {scales['observation_noise']:.3g}"
    decay = scales.get("residual_decay", 0.0)
    return text + (f", the context's residual carried with decay ρ = {decay:.3g} per frame" if decay else "")


def _forecast_other_clip(model, spec, extra, args: argparse.Namespace):
    """``predict --from``: the forecast (:class:`~mocap_gpdm.training.ClipForecast`) and a note on its errors
    where the clip has the frames."""
    import numpy as np

    from .errors import InputError
    from .io import load_clip
    from .predictions import mpjpe_per_frame
    from .training import encoding_of, forecast_from_clip

    if not args.source.exists():
        raise InputError(f"{args.source}: no such file")
    clip = load_clip(args.source, skeleton=args.skeleton)
    result = forecast_from_clip(model, spec, encoding_of(extra), clip, args.start, args.frames,
                                context_seconds=args.context, baselines=True)  # fmt: skip
    errors = ""
    if result.observed is not None:
        k = result.observed.n_frames
        mm = {"model": mpjpe_per_frame(result.predicted.subsample(1, 0, k), result.observed)}
        for name in ("nearest_neighbour", "freeze"):
            mm[name] = mpjpe_per_frame(result.baselines[name].subsample(1, 0, k), result.observed)
        errors = (
            f" (MPJPE over the {k} frames the clip has: "
            + ", ".join(f"{name.replace('_', ' ')} {float(np.nanmean(e)):.1f} mm" for name, e in mm.items())
            + ")"
        )
    return result, errors


def _save_positions(path: Path, clip, start: int | None, samples=(), record: dict | None = None) -> None:
    """``--npz``: world joint positions in metres, (S, frames, joints, 3), as DESIGN.md §6 specifies.

    ``positions`` holds the samples (S = 1 and the prediction without them), ``mean_positions``
    (1, frames, joints, 3) the prediction; ``record`` (the samples' seed, scales, where the
    scales come from and the context's misfit) is added as scalars.
    """
    import io

    import numpy as np

    from .atomic import atomic_path
    from .presentation import metres

    mean = metres(clip)[None]
    positions = np.stack([metres(s) for s in samples]) if samples else mean
    buffer = io.BytesIO()
    names = np.asarray(clip.skeleton.joint_names, dtype=str)
    extra = {k: np.asarray(v) for k, v in (record or {}).items()}
    np.savez(buffer, positions=positions, mean_positions=mean, frame_time=np.float64(clip.frame_time),
             joint_names=names, start=np.int64(-1 if start is None else start), **extra)  # fmt: skip
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(buffer.getvalue())


def _write_recording(args: argparse.Namespace, model, forecast, n_samples: int, scales: dict, scales_note: str
                     ) -> None:  # fmt: skip
    """``--rrd``: the forecast skeleton; with samples also their band, ghosts and latent trajectories."""
    from .presentation import clip_scene, forecast_scene
    from .viz import write_recording

    if not n_samples:
        write_recording(args.rrd, clip_scene(forecast.predicted, name="predicted"))
        return
    if args.source is None:
        title = f"forecast after the training frames of {args.model.name}"
    else:
        title = f"forecast of {args.source.name} from frame {forecast.start}"
    seed = 0 if args.seed is None else args.seed
    notes = (f"**{n_samples} samples** (seed {seed}), {_scales_text(scales)}: {scales_note}",)
    scene = forecast_scene(model, forecast.predicted, forecast.samples, forecast.latent, forecast.sample_latent,
                           context_frames=forecast.context_frames, observed=forecast.observed, title=title,
                           notes=notes)  # fmt: skip
    write_recording(args.rrd, scene)


def check_output_folder(folder: Path, files: tuple[str, ...] = ()) -> None:
    """Refuse, as bad input, an output folder (and the named files in it) that cannot be written.

    Shared with :mod:`mocap_gpdm.cli` (which imports this module, never the other way round).
    """
    from .atomic import OutputError, check_writable
    from .errors import InputError

    try:
        check_writable(folder, files)
    except OutputError as exc:
        raise InputError(str(exc)) from None


def parent_folder(path: Path) -> Path:
    """The folder ``path`` is written into (``.`` for a bare file name)."""
    return path.parent if str(path.parent) else Path(".")
