"""``rerun-loader-mocap-gpdm``: rerun's external data-loader for the project's files (DESIGN.md §13).

rerun treats every executable on ``PATH`` whose name starts with ``rerun-importer-`` as a
loader (an "external importer"; before rerun 0.32 the prefix was ``rerun-loader-``, which
rerun 0.46 no longer looks for): for a file that it is asked to open (``rerun walk.bvh``, a file dropped on the
viewer, ``rr.log_file_from_path``), it runs the loader with the path and its own flags
(``--recording-id``, ``--application-id``, ``--entity-path-prefix``, times) and reads a
recording from its standard output. This one handles

* BVH, ASF/AMC (the ASF found next to the AMC as ``load_clip`` finds it) and C3D clips:
  the recording of ``mocap-gpdm view CLIP --rrd``;
* model files (``.npz`` written by ``mocap-gpdm train``): the recording of ``mocap-gpdm view
  MODEL --rrd``;

each with its blueprint, every entity and the blueprint's origins below
``--entity-path-prefix`` when it is given. For any other file (``.mcap``, which rerun
reads itself, an ``.npz`` that is not a model, a folder) it exits at once with
:data:`INCOMPATIBLE` (66) and writes nothing, before anything heavy is imported; a file
it handles that is damaged exits 1 with the one-line error on standard error.

The package installs the program under both names: ``rerun-importer-mocap-gpdm``, which
rerun runs, and ``rerun-loader-mocap-gpdm``, the name DESIGN.md §13 gives it.
"""

from __future__ import annotations

import argparse
import sys
import warnings
import zipfile
from pathlib import Path

__all__ = ["INCOMPATIBLE", "CLIP_SUFFIXES", "handles", "main"]

#: rerun's ``EXTERNAL_DATA_LOADER_INCOMPATIBLE_EXIT_CODE``: "not a file this loader reads".
INCOMPATIBLE = 66
#: The clip formats the loader opens (``.mcap`` is rerun's own): ``viz.notebook.CLIP_SUFFIXES``,
#: written out so that the loader decides before it imports the readers (a test keeps them equal).
CLIP_SUFFIXES = (".bvh", ".amc", ".c3d")
#: The members every model file holds (``mocap_gpdm.model.persistence``).
_MODEL_MEMBERS = ("meta.npy", "params.npy", "Yn.npy", "y_mean.npy", "y_std.npy", "scales.npy")


def handles(path: str | Path) -> bool:
    """Whether the loader opens ``path``: a clip file, or a zip archive with a model file's members."""
    path = Path(path)
    if not path.is_file():
        return False
    suffix = path.suffix.lower()
    if suffix in CLIP_SUFFIXES:
        return True
    if suffix != ".npz":
        return False
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    return all(m in names for m in _MODEL_MEMBERS)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rerun-loader-mocap-gpdm",
        description="rerun's data-loader for BVH, ASF/AMC and C3D clips and mocap_gpdm model files: writes a "
        "recording to standard output (exit 66: not a file it reads).",
    )
    p.add_argument("filepath", type=Path)
    p.add_argument("--application-id", help="the application id to log under (default: mocap_gpdm)")
    p.add_argument("--opened-application-id", help="the application open in the viewer (not used)")
    p.add_argument("--recording-id", help="the recording to add to (default: a new one)")
    p.add_argument("--opened-recording-id", help="the recording open in the viewer (not used)")
    p.add_argument("--entity-path-prefix", default="", help="log every entity below this path")
    p.add_argument("--static", action="store_true", help="accepted; a clip's frames are never static")
    p.add_argument("--time", action="append", default=[], help="accepted; the frames have their own timeline")
    p.add_argument("--sequence", action="append", default=[], help="accepted, as --time")
    return p


def _scene(path: Path):
    if path.suffix.lower() == ".npz":
        from .training import result_from_model_file

        return result_from_model_file(path).scene()
    from .io import load_clip
    from .presentation import clip_scene

    return clip_scene(load_clip(path))


def main(argv: list[str] | None = None) -> int:
    """Run the loader (module docstring); returns the exit code."""
    args, _ = _parser().parse_known_args(argv)  # flags of later rerun versions are not an error
    if not handles(args.filepath):
        return INCOMPATIBLE
    from .errors import InputError
    from .viz import stream_recording

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            scene = _scene(args.filepath)
    except (InputError, OSError) as exc:
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"rerun-loader-mocap-gpdm: {message}", file=sys.stderr)
        return 1
    for w in caught:
        print(f"rerun-loader-mocap-gpdm: warning: {' '.join(str(w.message).split())}", file=sys.stderr)
    stream_recording(scene, application_id=args.application_id or "mocap_gpdm", recording_id=args.recording_id,
                     prefix=args.entity_path_prefix or "")  # fmt: skip
    return 0


def entry_point() -> None:
    """The console script ``rerun-loader-mocap-gpdm``."""
    sys.exit(main())


if __name__ == "__main__":
    entry_point()
