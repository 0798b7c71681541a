"""Dataset conversion: BVH, ASF/AMC, C3D (and our MCAP) files to MCAP, rerun, BVH or observation sets.

:func:`plan_conversion` turns inputs (files and folders, searched recursively) into
``(input, output)`` pairs below an output folder, keeping the folders' relative layout;
:func:`convert_files` converts them on several processes. Outputs are written
atomically, outputs newer than their inputs (and the ASF of an AMC) are skipped, and a
file that fails is reported with its error while the others go on. Temporaries that a
killed run left in the output folders are removed on start, and the worker processes
exit when the converting process dies (they are never left converting as orphans).

Formats (``to``):

* ``mcap``: :func:`~mocap_gpdm.io.save_mcap` (exact round trip, joints as points in rerun);
* ``rrd``: a rerun recording of the clip (:func:`~mocap_gpdm.viz.write_recording`);
* ``bvh``: :func:`~mocap_gpdm.io.save_bvh` (ASF/AMC converted keeping the world poses);
* ``npz``: the observation matrix ``Y`` (frames × D) of
  :func:`~mocap_gpdm.observations.observations_from_clip` with its FeatureSpec, no pickles
  (:func:`load_observation_set` reads it back).
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .errors import InputError

__all__ = ["FORMATS", "INPUT_SUFFIXES", "Conversion", "plan_conversion", "convert_files", "load_observation_set"]

FORMATS = ("mcap", "rrd", "bvh", "npz")
INPUT_SUFFIXES = (".bvh", ".amc", ".c3d", ".mcap")


@dataclass(frozen=True)
class Conversion:
    """One input file, its output, and what happened: ``written``, ``skipped`` or ``failed``."""

    source: Path
    target: Path
    status: str = "planned"
    message: str = ""


def plan_conversion(inputs: Iterable[str | os.PathLike[str]], to: str, out: str | os.PathLike[str]) -> list[Conversion]:
    """``(input, output)`` pairs: every clip file of the inputs and where its conversion goes.

    A folder contributes its clip files (recursively) with their paths relative to it; a
    file goes directly into ``out``. Raises ``ValueError`` for an unknown format, a missing
    input, a file that is not a clip, a folder without clips, or two inputs that would
    write the same output.
    """
    if to not in FORMATS:
        raise InputError(f"to: expected one of {', '.join(FORMATS)}, got {to!r}")
    out = Path(out)
    pairs: list[Conversion] = []
    for item in map(Path, inputs):
        if item.is_dir():
            found = sorted(p for p in item.rglob("*") if p.is_file() and p.suffix.lower() in INPUT_SUFFIXES)
            if not found:
                raise InputError(f"{item}: no {', '.join(INPUT_SUFFIXES)} files in this folder")
            pairs += [Conversion(p, (out / p.relative_to(item)).with_suffix(f".{to}")) for p in found]
        elif item.is_file():
            if item.suffix.lower() not in INPUT_SUFFIXES:
                raise InputError(f"{item}: not a clip file (expected {', '.join(INPUT_SUFFIXES)})")
            pairs.append(Conversion(item, (out / item.name).with_suffix(f".{to}")))
        else:
            raise InputError(f"{item}: no such file or folder")
    targets: dict[Path, Path] = {}
    for c in pairs:
        if c.target in targets:
            raise InputError(f"{c.source} and {targets[c.target]} would both be written to {c.target}")
        if c.target.resolve() == c.source.resolve():
            raise InputError(f"{c.source}: converting it to {to} in place would overwrite it; choose another --out")
        targets[c.target] = c.source
    return pairs


def _dependencies(source: Path, skeleton: Path | None) -> list[Path]:
    if source.suffix.lower() != ".amc":
        return [source]
    from .io import find_asf

    try:
        return [source, Path(skeleton) if skeleton is not None else Path(find_asf(source))]
    except (ValueError, OSError):
        return [source]


def _up_to_date(c: Conversion, skeleton: Path | None) -> bool:
    if not c.target.exists():
        return False
    newest = max(p.stat().st_mtime for p in _dependencies(c.source, skeleton) if p.exists())
    return c.target.stat().st_mtime >= newest


def _worker_init() -> None:
    """In each worker process: exit when the parent does, instead of converting on as an orphan.

    Linux delivers SIGTERM to the worker when its parent dies (``PR_SET_PDEATHSIG``);
    elsewhere, and if the parent died before this ran, a daemon thread polls the parent.
    """
    import signal
    import threading
    import time

    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, name="mocap-gpdm-parent-watch", daemon=True).start()


def _convert_one(source: str, target: str, to: str, skeleton: str | None) -> tuple[str, str]:
    """Worker: convert one file; returns ``(status, message)`` and never raises."""
    import warnings

    from .io import load_clip, save_bvh, save_mcap

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            is_amc = Path(source).suffix.lower() == ".amc"
            clip = load_clip(source, skeleton=skeleton if is_amc else None)
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        if to == "mcap":
            save_mcap(clip, target)
        elif to == "bvh":
            save_bvh(clip, target)
        elif to == "rrd":
            from .viz import write_recording

            write_recording(target, clip)
        else:
            _save_observation_set(clip, Path(target))
        note = "; ".join(str(w.message) for w in caught)
        return "written", f"{clip.n_frames} frames" + (f" (warning: {note})" if note else "")
    except Exception as exc:  # noqa: BLE001 - every failure is reported per file, the others go on
        return "failed", str(exc) or type(exc).__name__


def _save_observation_set(clip, path: Path) -> None:
    from .observations import observations_from_clip

    obs = observations_from_clip(clip)
    spec = obs.spec.to_dict()
    arrays = {f"spec/{k}": v for k, v in spec.items() if isinstance(v, np.ndarray)}
    meta = {k: v for k, v in spec.items() if not isinstance(v, np.ndarray)}
    meta = {"format": "mocap_gpdm.observations", "version": 1, "source": str(clip.source), "spec": meta}
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        starts = np.asarray(obs.sequence_starts)
        np.savez_compressed(fh, Y=obs.Y, sequence_starts=starts, meta=np.array(json.dumps(meta)), **arrays)


def load_observation_set(path: str | os.PathLike[str]):
    """Read an ``.npz`` written by ``convert --to npz``: ``(Y, FeatureSpec, metadata)``."""
    from .observations import FeatureSpec

    with np.load(path, allow_pickle=False) as files:
        meta = json.loads(str(files["meta"]))
        if meta.get("format") != "mocap_gpdm.observations":
            raise InputError(f"{path}: not a mocap_gpdm observation set")
        spec = dict(meta["spec"])
        spec.update({k.split("/", 1)[1]: files[k] for k in files.files if k.startswith("spec/")})
        return np.asarray(files["Y"]), FeatureSpec.from_dict(spec), meta


def convert_files(
    pairs: Sequence[Conversion],
    to: str,
    *,
    jobs: int | None = None,
    skeleton: str | os.PathLike[str] | None = None,
    force: bool = False,
    progress: Callable[[Conversion], None] | None = None,
) -> list[Conversion]:
    """Convert planned pairs (:func:`plan_conversion`) on ``jobs`` processes (default: all cores).

    Returns the conversions with their status in input order; ``progress`` is called
    with each one as it finishes.
    """
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    skel = Path(skeleton) if skeleton is not None else None
    from .atomic import remove_stale_temporaries

    for folder in sorted({c.target.parent for c in pairs}):  # what a killed run left behind
        remove_stale_temporaries(folder)
    done: dict[int, Conversion] = {}
    todo = []
    for i, c in enumerate(pairs):
        if not force and _up_to_date(c, skel):
            done[i] = Conversion(c.source, c.target, "skipped", "up to date")
            if progress:
                progress(done[i])
        else:
            todo.append(i)

    def finish(i: int, status: str, message: str) -> None:
        done[i] = Conversion(pairs[i].source, pairs[i].target, status, message)
        if progress:
            progress(done[i])

    args = [(str(pairs[i].source), str(pairs[i].target), to, str(skel) if skel else None) for i in todo]
    if jobs == 1 or len(todo) <= 1:
        for i, a in zip(todo, args, strict=True):
            finish(i, *_convert_one(*a))
    else:
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), initializer=_worker_init) as pool:
            futures = {pool.submit(_convert_one, *a): i for i, a in zip(todo, args, strict=True)}
            for future in as_completed(futures):
                finish(futures[future], *future.result())
    return [done[i] for i in range(len(pairs))]
