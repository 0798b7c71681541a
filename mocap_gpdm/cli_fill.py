"""``mocap-gpdm fill``: fill a gap in a clip with a GPDM trained on the rest of it, or with a trained
model (DESIGN.md §6, §12).

Wiring only, as :mod:`mocap_gpdm.cli_predict`: :func:`~mocap_gpdm.training.fill.fill_clip`
does the work; bad input raises :class:`~mocap_gpdm.errors.InputError` (one line, exit
code 2). The package is imported inside the functions, so that building the parser needs
no numpy.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["FILL_DESCRIPTION", "FILL_SUMMARY", "add_fill_arguments", "fill"]

#: Iteration caps: of the fit to the clip, and of the inference of its states with --model.
TRAIN_ITERS, INFER_ITERS = 2000, 500

FILL_SUMMARY = "fill missing joints or frames of a clip with a GPDM trained on the rest of it (or --model)"

FILL_DESCRIPTION = (
    "Fill a gap in CLIP: the joints named by --joints in the frames --gap A:B (0-based, B\n"
    "excluded), whole frames with --gap alone, and always the missing (NaN) marker samples of a\n"
    "C3D file (with neither option, only those). A GPDM is trained on the clip with the gap\n"
    "left out (the latent states of the gap frames placed by the dynamics, the missing channels\n"
    "predicted from each channel's observed frames); FILE gets the completed clip, in the format\n"
    "of its suffix (BVH or MCAP; C3D for a C3D clip: a copy of the file with only the filled\n"
    "samples written), every sample outside the gap unchanged, and FILE.report.json\n"
    "lists every filled sample with its predictive standard deviation (null for root channels,\n"
    "which are decoded from velocities and bridged onto the clip at both ends of the gap).\n\n"
    "With --model MODEL (a model file from train, on other clips of the skeleton) nothing is\n"
    "trained: the latent states of the clip's frames are inferred with the model fixed, and the\n"
    "gap gets the model's prediction plus the clip's own offset from the model, carried across\n"
    "the gap from the frames around it. A joint missing in every frame (--joints without --gap)\n"
    "can only be filled this way.\n\n"
    "examples:\n  mocap-gpdm fill walk.bvh --joints RightUpLeg,RightLeg,RightFoot --gap 120:150 --out filled.bvh\n"
    "  mocap-gpdm fill 07_01.amc --gap 200:230 --out 07_01_filled.bvh\n"
    "  mocap-gpdm fill gait.c3d --out gait_filled.c3d\n"
    "  mocap-gpdm fill 07_02.amc --model runs/07_01/model.npz --joints rfoot,rtoes --out 07_02_feet.bvh"
)


def add_fill_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``mocap-gpdm fill``."""
    from .cli_names import LATENT_NAMES

    p.add_argument("clip", type=Path, metavar="CLIP", help="BVH, AMC, C3D or mocap_gpdm MCAP file")
    p.add_argument("--out", type=Path, required=True, metavar="FILE",
                   help="completed clip (.bvh, .mcap; .c3d for a C3D clip)")  # fmt: skip
    p.add_argument("--joints", metavar="NAME,...", help="joints missing in the --gap frames (default: all)")
    p.add_argument("--gap", metavar="A:B", help="missing frames, 0-based, B excluded")
    p.add_argument("--rrd", type=Path, metavar="FILE", help="recording of the completed clip, filled joints in magenta")
    p.add_argument(
        "--model", type=Path, metavar="MODEL",
        help="fill with this trained model (train's DIR/model.npz) instead of training on the clip",
    )  # fmt: skip
    p.add_argument("--skeleton", type=Path, help="ASF skeleton for an AMC clip (default: found next to it)")
    p.add_argument("--latent", choices=LATENT_NAMES, help="latent space of the model trained on the clip (default se3)")
    p.add_argument(
        "--iters", type=int, metavar="N",
        help=f"L-BFGS-B iteration cap (default {TRAIN_ITERS} for training, {INFER_ITERS} with --model)",
    )  # fmt: skip
    p.add_argument("--seed", type=int, help="seed of the initialisation perturbation of the training (default 0)")


def fill(args: argparse.Namespace) -> int:
    """Run ``mocap-gpdm fill``; returns the exit code."""
    from .atomic import atomic_write_text
    from .cli_predict import check_output_folder, parent_folder
    from .errors import InputError
    from .io import clip_format, load_clip
    from .io.c3d import patch_c3d_points
    from .training.fill import Gap, fill_clip, parse_frame_range

    c3d_out = args.out.suffix.lower() == ".c3d"
    target = clip_format(args.out.suffix)
    if c3d_out and args.clip.suffix.lower() != ".c3d":
        raise InputError(f"--out {args.out}: a C3D output is a patched copy of a C3D clip; {args.clip} is not one")
    if not c3d_out and (target is None or target.write is None):
        raise InputError(f"--out {args.out}: expected a .bvh, .mcap (or, for a C3D clip, .c3d) file to write to")
    if not args.clip.exists():
        raise InputError(f"{args.clip}: no such file")
    if args.iters is not None and args.iters < 1:
        raise InputError(f"--iters: expected a positive number of iterations, got {args.iters}")
    if args.model is not None:
        if not args.model.exists():
            raise InputError(f"--model {args.model}: no such file")
        for name in ("latent", "seed"):
            if getattr(args, name) is not None:
                raise InputError(f"--{name}: nothing is trained with --model (the model file fixes the model)")
    report_path = args.out.with_name(args.out.name + ".report.json")
    check_output_folder(parent_folder(args.out), (args.out.name, report_path.name))
    if args.rrd is not None:
        check_output_folder(parent_folder(args.rrd), (args.rrd.name,))
    clip = load_clip(args.clip, skeleton=args.skeleton)
    joints = tuple(j.strip() for j in args.joints.split(",") if j.strip()) if args.joints else ()
    if args.joints is not None and not joints:
        raise InputError(f"--joints: expected comma-separated joint names, got {args.joints!r}")
    frames = parse_frame_range(args.gap) if args.gap is not None else None
    if args.model is not None:
        from .training import encoding_of, load_trained
        from .training.fill import fill_with_model

        model, spec, extra = load_trained(args.model)
        result = fill_with_model(clip, Gap(joints, frames), model, spec, encoding_of(extra),
                                 iters=args.iters or INFER_ITERS, source=str(args.model))  # fmt: skip
        how = f"the model {args.model} ({result.report['latent']}, {result.report['solver']} solver)"
    else:
        result = fill_clip(clip, Gap(joints, frames), latent=args.latent or "se3", iters=args.iters or TRAIN_ITERS,
                           seed=args.seed or 0)  # fmt: skip
        rep = result.report
        how = f"a {rep['latent']} GPDM ({rep['solver']} solver, {rep['iterations']} iterations)"
    if c3d_out:
        patch_c3d_points(args.clip, args.out, result.clip.values, result.filled_joints)
    else:
        target.write(result.clip, args.out)
    report = {**result.report, "output": str(args.out), "samples": result.samples()}
    atomic_write_text(report_path, json.dumps(report, indent=1) + "\n")
    written = [str(args.out), str(report_path)]
    if args.rrd is not None:
        from .presentation import clip_scene
        from .viz import write_recording

        write_recording(args.rrd, clip_scene(result.clip, "filled", highlight=result.filled_joints))
        written.append(str(args.rrd))
    rep = result.report
    parts = []
    if rep["frames"] is not None:
        a, b = rep["frames"]
        what = ", ".join(rep["joints"]) if joints else "every joint"
        parts.append(f"{what} in frames {a}:{b} ({(b - a) * clip.frame_time:.2f} s)")
    if rep["nan_samples_filled"]:
        parts.append(f"{rep['nan_samples_filled']} missing (NaN) samples")
    print(f"{args.clip}: filled {rep['n_filled_samples']} samples ({'; '.join(parts)}) with {how}; "
          f"wrote {', '.join(written)}")  # fmt: skip
    if "model_misfit_mm" in rep:
        print(f"{args.clip}: the model reproduces the clip's observed joints to {rep['model_misfit_mm']:.1f} mm "
              "(mean position error; a fill is rarely better)")  # fmt: skip
    if rep["not_filled"]:
        print(f"{args.clip}: not filled, missing in every frame (a model trained on other clips would be needed): "
              f"{', '.join(rep['not_filled'])}")  # fmt: skip
    return 0
