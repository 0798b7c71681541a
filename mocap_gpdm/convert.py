"""Dataset conversion: BVH, ASF/AMC, C3D (and our MCAP) files to MCAP, rerun, BVH, observation sets
or a Parquet dataset.

:func:`plan_conversion` turns inputs (files and folders, searched recursively) into
``(input, output)`` pairs below an output folder, keeping the folders' relative layout;
:func:`convert_files` converts them on several processes or on Dask
(:mod:`~mocap_gpdm.executors`). Outputs are written atomically; the output folder's
manifest (:mod:`~mocap_gpdm.manifest`: the content of every input, an AMC's ASF too, and
the options) decides which are up to date, and a killed run's finished files are kept;
a file that fails, or whose worker dies, is reported with its error while the others go
on. Temporaries that a killed run left in the output folders are removed on start, and
the worker processes exit when the converting process dies (they are never left
converting as orphans).

Inputs are the formats of :data:`~mocap_gpdm.io.formats.CLIP_FORMATS` marked
``convert_input`` (:data:`INPUT_SUFFIXES`). The outputs (``to``) are :data:`TARGETS`, the
same :class:`~mocap_gpdm.io.formats.ClipFormat` records: io's formats with a writer, and
two outputs of the layers above io:

* ``mcap``: :func:`~mocap_gpdm.io.save_mcap` (exact round trip, joints as points in rerun);
* ``rrd``: a rerun recording of the clip (:func:`~mocap_gpdm.viz.write_recording`);
* ``bvh``: :func:`~mocap_gpdm.io.save_bvh` (ASF/AMC converted keeping the world poses);
* ``npz``: the observation matrix ``Y`` (frames × D) of
  :func:`~mocap_gpdm.observations.observations_from_clip` with its FeatureSpec, no pickles,
  NaN where an entry is missing (:func:`load_observation_set` reads it back);
* ``parquet``: a dataset (DESIGN.md §11): one table per clip under ``OUT/clips/``
  (:func:`~mocap_gpdm.io.save_parquet`; its ``clip`` column is the input's path below its
  folder, without the suffix) and ``OUT/index.parquet`` over every table there
  (:func:`~mocap_gpdm.io.write_index`), which :func:`~mocap_gpdm.io.read_dataset` opens.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import sys
import threading
import time
import warnings
import zipfile
from collections.abc import Callable, Iterable, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path, can_defer_sync, deferred_sync, remove_stale_temporaries, sync_filesystem
from .core.clip import Clip
from .errors import InputError
from .executors import check_scheduler, run_jobs
from .heap import reuse_freed_memory
from .io import load_clip, save_bvh, save_parquet, write_index
from .io.bvh import BVH_UNITS
from .io.formats import CLIP_FORMATS, ClipFormat, clip_format
from .io.parquet import CLIPS_FOLDER, index_row
from .manifest import JOURNAL_SYNC_SECONDS, Manifest, file_record, unchanged
from .observations import FeatureSpec, observations_from_clip
from .presentation import clip_scene
from .viz import write_recording

__all__ = [
    "FORMATS",
    "INPUT_SUFFIXES",
    "TARGETS",
    "Conversion",
    "plan_conversion",
    "convert_files",
    "load_observation_set",
]


def _save_observation_set(clip: Clip, path: str | os.PathLike[str]) -> None:
    """``convert --to npz``: ``Y``, its FeatureSpec and the metadata, compressed, without pickles.

    Missing (NaN) samples stay missing: the entries of ``Y`` computed from them are NaN
    (``keep_missing`` of the encoder), nothing is interpolated.
    """
    obs = observations_from_clip(clip, keep_missing=True)
    spec = obs.spec.to_dict()
    arrays = {f"spec/{k}": v for k, v in spec.items() if isinstance(v, np.ndarray)}
    meta = {k: v for k, v in spec.items() if not isinstance(v, np.ndarray)}
    meta = {"format": "mocap_gpdm.observations", "version": 1, "source": str(clip.source), "spec": meta}
    members = {"Y": obs.Y, "sequence_starts": np.asarray(obs.sequence_starts), "meta": np.array(json.dumps(meta)),
               **arrays}  # fmt: skip
    with atomic_path(Path(path)) as tmp, open(tmp, "wb") as fh:
        _write_npz(fh, members)


def _write_npz(fh, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed`` with fixed member dates, so that one conversion gives the same bytes
    wherever and whenever it runs (numpy stamps members with the time of writing)."""
    with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as archive:
        for name, value in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def _write_recording(clip: Clip, path: str | os.PathLike[str]) -> None:
    """``convert --to rrd``: a recording of the clip alone."""
    write_recording(path, clip_scene(clip))


def _clip_format(name: str) -> ClipFormat:
    return next(f for f in CLIP_FORMATS if f.name == name)


#: What ``convert --to`` writes, in the order help and messages list them: io's formats
#: with a writer, and the rerun recording (viz) and observation set (observations) above io.
TARGETS: tuple[ClipFormat, ...] = (
    _clip_format("mcap"),
    ClipFormat("rrd", ".rrd", "rerun recording", write=_write_recording),
    _clip_format("bvh"),
    ClipFormat("npz", ".npz", "observation set (Y and its FeatureSpec)", write=_save_observation_set),
    _clip_format("parquet"),
)
#: The ``--to`` names of :data:`TARGETS`.
FORMATS: tuple[str, ...] = tuple(f.name for f in TARGETS)
#: The suffixes of the files ``convert`` takes as inputs (any letter case).
INPUT_SUFFIXES: tuple[str, ...] = tuple(f.suffix for f in CLIP_FORMATS if f.convert_input)
_TARGETS_BY_NAME = {f.name: f for f in TARGETS}


@dataclass(frozen=True)
class Conversion:
    """One input file, its output, and what happened: ``written``, ``skipped`` or ``failed``.

    ``name``: the input's path below the folder it was found in (its name for a file
    given directly), without the suffix; the ``clip`` column of a Parquet table.
    ``root``: the output folder it was planned for (its manifest's folder; a Parquet
    dataset's folder).
    """

    source: Path
    target: Path
    status: str = "planned"
    message: str = ""
    name: str = ""
    root: Path | None = None


def plan_conversion(inputs: Iterable[str | os.PathLike[str]], to: str, out: str | os.PathLike[str]) -> list[Conversion]:
    """``(input, output)`` pairs: every clip file of the inputs and where its conversion goes.

    A folder contributes its clip files (recursively) with their paths relative to it; a
    file goes directly into ``out`` (for ``parquet``: into ``out/clips/``, the dataset's
    tables). Raises ``ValueError`` for an unknown format, a missing
    input, a file that is not a clip, a folder without clips, or two inputs that would
    write the same output.
    """
    if to not in FORMATS:
        raise InputError(f"to: expected one of {', '.join(FORMATS)}, got {to!r}")
    suffix = _TARGETS_BY_NAME[to].suffix
    root = Path(out)
    out = root / CLIPS_FOLDER if to == "parquet" else root
    pairs: list[Conversion] = []
    for item in map(Path, inputs):
        if item.is_dir():
            found = sorted(p for p in item.rglob("*") if p.is_file() and p.suffix.lower() in INPUT_SUFFIXES)
            if not found:
                raise InputError(f"{item}: no {', '.join(INPUT_SUFFIXES)} files in this folder")
            for p in found:
                rel = p.relative_to(item).with_suffix("")
                pairs.append(Conversion(p, (out / rel).with_suffix(suffix), name=rel.as_posix(), root=root))
        elif item.is_file():
            if item.suffix.lower() not in INPUT_SUFFIXES:
                raise InputError(f"{item}: not a clip file (expected {', '.join(INPUT_SUFFIXES)})")
            pairs.append(Conversion(item, (out / item.name).with_suffix(suffix), name=item.stem, root=root))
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
    fmt = clip_format(source.suffix)
    if fmt is None or fmt.find_skeleton is None:
        return [source]
    try:
        return [source, Path(skeleton) if skeleton is not None else Path(fmt.find_skeleton(source))]
    except (ValueError, OSError):
        return [source]


def _worker_init() -> None:
    """In each worker process: keep freed memory for the next file (:func:`~mocap_gpdm.heap.reuse_freed_memory`),
    and exit when the parent does, instead of converting on as an orphan.

    Linux delivers SIGTERM to the worker when its parent dies (``PR_SET_PDEATHSIG``);
    elsewhere, and if the parent died before this ran, a daemon thread polls the parent.
    """
    reuse_freed_memory()
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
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


def _convert_one(source: str, target: str, to: str, skeleton: str | None, name: str = "", sync: bool = True,
                 unit: str = "file", inputs: Sequence[str] = ()) -> tuple[str, str, dict[str, Any] | None,
                                                                     list[dict[str, Any]] | None]:  # fmt: skip
    """Worker: convert one file; returns ``(status, message, index row, input records)`` and never raises.

    The index row (:func:`~mocap_gpdm.io.parquet.index_row`, Parquet tables only) goes into the
    manifest, so that the dataset's index is written without reading the tables again.
    ``sync=False``: the output is not synced to disk here (the caller syncs its filesystem).
    ``unit``: the length unit of BVH outputs (:func:`~mocap_gpdm.io.save_bvh`).
    ``inputs``: the files the output depends on (the source, an AMC's ASF), recorded for the
    manifest (:func:`~mocap_gpdm.manifest.file_record`) here, before they are parsed, so that
    the manifest holds the content that was converted: an input that changes meanwhile (a
    capture still being exported to a shared folder) fails the file, its output is removed,
    and the next run converts it again. Records are None when the file failed.
    """
    with nullcontext() if sync else deferred_sync():
        try:
            records = [file_record(p) for p in inputs if os.path.exists(p)]
        except OSError as exc:
            return "failed", f"{source}: cannot read an input ({exc})", None, None
        status, message, row = _convert(source, target, to, skeleton, name, unit)
        if status != "written":
            return status, message, row, None
        changed = [r["path"] for r in records if not unchanged(r)]
        if changed:
            Path(target).unlink(missing_ok=True)
            return "failed", f"{changed[0]} changed while it was converted (run again to convert it)", None, None
        return status, message, row, records


def _convert(source: str, target: str, to: str, skeleton: str | None, name: str, unit: str
             ) -> tuple[str, str, dict[str, Any] | None]:  # fmt: skip
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            fmt = clip_format(Path(source).suffix)
            takes_skeleton = fmt is not None and fmt.find_skeleton is not None
            clip = load_clip(source, skeleton=skeleton if takes_skeleton else None)
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        row = None
        if to == "parquet":
            name = name or Path(source).stem
            save_parquet(clip, Path(target), name=name)
            row = index_row(clip, name)
        elif to == "bvh":
            save_bvh(clip, Path(target), unit=unit)
        else:
            _TARGETS_BY_NAME[to].write(clip, Path(target))
        note = "; ".join(str(w.message) for w in caught)
        return "written", f"{clip.n_frames} frames" + (f" (warning: {note})" if note else ""), row
    except Exception as exc:  # noqa: BLE001 - every failure is reported per file, the others go on
        return "failed", str(exc) or type(exc).__name__, None


def load_observation_set(path: str | os.PathLike[str]):
    """Read an ``.npz`` written by ``convert --to npz``: ``(Y, FeatureSpec, metadata)``."""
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
    scheduler: str = "processes",
    unit: str = "file",
) -> list[Conversion]:
    """Convert planned pairs (:func:`plan_conversion`) on ``jobs`` workers (default: all cores).

    ``unit``: the length unit of BVH outputs, ``"file"`` (the input's), ``"m"`` or ``"cm"``
    (:func:`~mocap_gpdm.io.save_bvh`; Blender imports ``"m"`` at the right size).

    ``scheduler``: where the per-file conversions run (:func:`~mocap_gpdm.executors.run_jobs`):
    ``"processes"`` (this machine's), ``"dask"`` (a local Dask cluster) or a Dask scheduler's
    address. A worker that dies fails only the files it held. What is up to date is
    decided by the output folder's manifest (:mod:`~mocap_gpdm.manifest`: the inputs'
    content and the options, never file times); ``force`` redoes everything. Returns the
    conversions with their status in input order; ``progress`` is called with each one as
    it finishes.
    """
    check_scheduler(scheduler)
    if unit not in BVH_UNITS:
        raise InputError(f"unit: expected one of {', '.join(BVH_UNITS)}, got {unit!r}")
    if unit != "file" and to != "bvh":
        raise InputError(f"unit: a length unit is for BVH outputs, not {to}")
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    skel = Path(skeleton) if skeleton is not None else None
    for folder in sorted({c.target.parent for c in pairs}):  # what a killed run left behind
        remove_stale_temporaries(folder)

    def root_of(c: Conversion) -> Path:
        return c.root if c.root is not None else c.target.parent

    roots = {root_of(c) for c in pairs}
    manifests = {root: Manifest.load(root) for root in roots}
    done: dict[int, Conversion] = {}
    todo = []

    skel_path = str(skel.resolve()) if skel is not None else None
    planned: dict[int, tuple[Manifest, list[Path], dict[str, Any]]] = {}

    def of(i: int) -> tuple[Manifest, list[Path], dict[str, Any]]:
        if i not in planned:
            c = pairs[i]
            fmt = clip_format(c.source.suffix)
            reads_skeleton = skel is not None and fmt is not None and fmt.find_skeleton is not None
            options = {"to": to, "skeleton": skel_path if reads_skeleton else None, "name": c.name}
            if to == "bvh":
                options["unit"] = unit
            planned[i] = manifests[root_of(c)], _dependencies(c.source, skel), options
        return planned[i]

    for i, c in enumerate(pairs):
        manifest, inputs, options = of(i)
        if not force and manifest.up_to_date(c.target, inputs, options) is not None:
            done[i] = replace(c, status="skipped", message="up to date")
            if progress:
                progress(done[i])
        else:
            todo.append(i)

    # Group commit: on this machine's workers the outputs are not synced one by one; every half second
    # the finished ones are synced together (one syncfs per output folder) and only then recorded.
    grouped = scheduler in ("processes", "dask") and can_defer_sync()
    pending: list[tuple[int, str, str, dict[str, Any] | None, list[dict[str, Any]] | None]] = []
    committed = time.monotonic()

    def commit() -> None:
        nonlocal committed
        if grouped and any(status == "written" for _, status, *_ in pending):
            for root in sorted({root_of(pairs[i]) for i, *_ in pending}):
                sync_filesystem(root)
        for i, status, message, row, records in pending:
            manifest, inputs, options = of(i)
            manifest.record(pairs[i].target, inputs, options, status, message, index_row=row, records=records)
        pending.clear()
        committed = time.monotonic()

    def finish(i: int, status: str, message: str, row: dict[str, Any] | None = None,
               records: list[dict[str, Any]] | None = None) -> None:  # fmt: skip
        done[i] = replace(pairs[i], status=status, message=message)
        pending.append((i, status, message, row, records))
        if not grouped or time.monotonic() - committed > JOURNAL_SYNC_SECONDS:
            commit()
        if progress:
            progress(done[i])

    args = [(str(pairs[i].source), str(pairs[i].target), to, str(skel) if skel else None, pairs[i].name,
             not grouped, unit, tuple(str(p) for p in of(i)[1])) for i in todo]  # fmt: skip

    def done_one(k: int, result: tuple | None, error: BaseException | None) -> None:
        i = todo[k]
        if error is not None:  # the worker died with the file (a file's own errors come back as results)
            remove_stale_temporaries(pairs[i].target.parent)  # what the dead worker was writing
            finish(i, "failed", f"{type(error).__name__}: {error}")
        else:
            finish(i, *result)

    try:
        run_jobs(_convert_one, args, done_one, scheduler=scheduler, jobs=jobs, initializer=_worker_init)
    finally:  # also after Ctrl-C: what finished is recorded (and a failed start does not hide its error)
        commit()
        for manifest in manifests.values():
            if manifest.recorded:
                manifest.save()
    if to == "parquet":
        for root in sorted(roots):
            write_index(root, known=manifests[root].index_rows())
    return [done[i] for i in range(len(pairs))]
