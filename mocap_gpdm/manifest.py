"""What every output of a conversion was made from: ``DIR/manifest.json`` (DESIGN.md §11).

An output is up to date when the manifest has it as written, from inputs of the same
content (size and SHA-256 of every file it depends on, an AMC's ASF too), with the same
options (the target format, the skeleton file given, the clip name, the package
version), and the output file is still there with the size it was written with. Clock
skew between the machines of a shared filesystem cannot make an output look newer or
older than it is; a changed option or input redoes exactly the outputs it changes.
Hashing is skipped for an input whose size and modification time are those recorded
(the time is compared for equality only, never ordered). A conversion's worker records
its inputs before it parses them (:meth:`Manifest.record`'s ``records``), so that the
manifest holds the content that was converted, not what the file became meanwhile.

While a conversion runs, every finished file is appended to a journal next to the
manifest (``DIR/.manifest.journal``, one JSON line each, written to the file at once and
synced to disk at most every :data:`JOURNAL_SYNC_SECONDS`), so a run that is killed
(SIGKILL) loses at most the line it was writing: the next run replays the journal
(ignoring a torn last line), trusts what it records, and redoes only the files that were
unfinished. A power failure can lose the lines of the last half second too; their outputs
are then redone, never trusted unrecorded: an output is on disk before its line is
written (:func:`~mocap_gpdm.convert.convert_files` syncs the finished outputs together,
every half second, and records them after). :meth:`Manifest.save` writes ``manifest.json`` atomically and
removes the journal.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any

from . import __version__
from .atomic import atomic_write_text

__all__ = ["JOURNAL_SYNC_SECONDS", "MANIFEST_NAME", "Manifest", "file_record", "unchanged"]

MANIFEST_NAME = "manifest.json"
_JOURNAL_NAME = ".manifest.journal"
_FORMAT, _VERSION = "mocap_gpdm.manifest", 1
_CHUNK = 1 << 20
#: The journal is synced to disk when its last sync is older than this (seconds), and on save.
JOURNAL_SYNC_SECONDS = 0.5


def file_record(path: str | os.PathLike[str], known: dict[str, Any] | None = None) -> dict[str, Any]:
    """``{"path", "size", "mtime_ns", "sha256"}`` of a file; the hash is taken from ``known`` when its size
    and modification time are the same (equal, not newer or older)."""
    path = Path(path)
    st = path.stat()
    record = {"path": str(path), "size": st.st_size, "mtime_ns": st.st_mtime_ns}
    if known and _same_stat(st, known) and "sha256" in known:
        return {**record, "sha256": known["sha256"]}
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return {**record, "sha256": h.hexdigest()}


def unchanged(record: dict[str, Any]) -> bool:
    """Whether the file of a :func:`file_record` still has the size and modification time recorded."""
    try:
        return _same_stat(os.stat(record["path"]), record)
    except OSError:
        return False


def _same_stat(st: os.stat_result, record: dict[str, Any]) -> bool:
    """The size and modification time of ``st`` are the record's (equal: times are never ordered)."""
    return record.get("size") == st.st_size and record.get("mtime_ns") == st.st_mtime_ns


class Manifest:
    """The manifest of one output folder: an entry per output, keyed by its path below the folder.

    An entry: ``inputs`` (:func:`file_record` of every file the output depends on),
    ``options``, ``status`` (``written`` or ``failed``), ``message``, ``output_size`` and,
    for a dataset's tables, the ``index_row`` of the dataset's index.
    """

    def __init__(self, folder: str | os.PathLike[str], entries: dict[str, dict[str, Any]] | None = None) -> None:
        self.folder = Path(folder)
        self.entries: dict[str, dict[str, Any]] = dict(entries or {})
        self._resolved: Path | None = None
        self._journal: Any = None  # the open journal file while records are written
        self._synced = 0.0
        self.recorded = False  # whether record() was called since loading

    @property
    def path(self) -> Path:
        return self.folder / MANIFEST_NAME

    @property
    def journal(self) -> Path:
        return self.folder / _JOURNAL_NAME

    @classmethod
    def load(cls, folder: str | os.PathLike[str]) -> Manifest:
        """The folder's manifest with its journal replayed; empty when there is none (or it is unreadable)."""
        manifest = cls(folder)
        try:
            data = json.loads(manifest.path.read_text(encoding="utf-8"))
            if isinstance(data, dict) and data.get("format") == _FORMAT and isinstance(data.get("outputs"), dict):
                manifest.entries = {str(k): v for k, v in data["outputs"].items() if isinstance(v, dict)}
        except (OSError, ValueError):
            pass  # no manifest, or a damaged one: nothing is trusted, everything is redone
        try:
            lines = manifest.journal.read_text(encoding="utf-8").splitlines()
        except OSError:
            lines = []
        for line in lines:
            try:
                key, entry = json.loads(line)
            except (ValueError, TypeError):
                continue  # the line a killed run was writing
            if isinstance(entry, dict):
                manifest.entries[str(key)] = entry
        return manifest

    def key(self, target: str | os.PathLike[str]) -> str:
        """An output's key: its path below the folder (POSIX), or its absolute path outside it."""
        target = Path(target)
        if self._resolved is None:
            self._resolved = self.folder.resolve()
        try:
            return target.resolve().relative_to(self._resolved).as_posix()
        except ValueError:
            return str(target.resolve())

    def up_to_date(self, target: str | os.PathLike[str], inputs: list[Path], options: dict[str, Any]
                   ) -> list[dict[str, Any]] | None:  # fmt: skip
        """The input records when ``target`` is up to date (module docstring), else None."""
        entry = self.entries.get(self.key(target))
        target = Path(target)
        if not entry or entry.get("status") != "written" or entry.get("options") != _with_version(options):
            return None
        try:
            if target.stat().st_size != entry.get("output_size"):
                return None
            known = {r.get("path"): r for r in entry.get("inputs", []) if isinstance(r, dict)}
            records = [file_record(p, known.get(str(p))) for p in inputs]
        except OSError:
            return None
        recorded = [(r.get("path"), r.get("size"), r.get("sha256")) for r in entry.get("inputs", [])]
        if [(r["path"], r["size"], r["sha256"]) for r in records] != recorded:
            return None
        return records

    def record(self, target: str | os.PathLike[str], inputs: list[Path], options: dict[str, Any], status: str,
               message: str = "", *, index_row: dict[str, Any] | None = None,
               records: list[dict[str, Any]] | None = None) -> None:  # fmt: skip
        """Note what happened to ``target`` (in memory and, synced, in the journal).

        ``index_row``: what a dataset index says of the output (Parquet tables), kept with it.
        ``records``: the :func:`file_record` of every input as it was converted (taken by the
        worker before it parsed them); by default the inputs are recorded now.
        """
        target = Path(target)
        entry: dict[str, Any] = {"status": status, "message": message, "options": _with_version(options)}
        if index_row is not None:
            entry["index_row"] = index_row
        try:
            entry["inputs"] = records if records is not None else [file_record(p) for p in inputs if Path(p).exists()]
            entry["output_size"] = target.stat().st_size if status == "written" else None
        except OSError:
            entry["status"] = "failed"
        key = self.key(target)
        self.entries[key] = entry
        self.recorded = True
        if self._journal is None:
            self.folder.mkdir(parents=True, exist_ok=True)
            self._journal = open(self.journal, "a", encoding="utf-8")  # noqa: SIM115 - closed by save()
        self._journal.write(json.dumps([key, entry]) + "\n")
        self._journal.flush()  # in the kernel's hands: survives the death of this process
        now = time.monotonic()
        if now - self._synced > JOURNAL_SYNC_SECONDS:
            os.fsync(self._journal.fileno())
            self._synced = now

    def index_rows(self) -> dict[str, dict[str, Any]]:
        """The recorded index rows of the written outputs that are still there with their recorded size."""
        rows = {}
        for key, entry in self.entries.items():
            row = entry.get("index_row")
            if entry.get("status") != "written" or not isinstance(row, dict):
                continue
            try:
                if (self.folder / key).stat().st_size == entry.get("output_size"):
                    rows[key] = row
            except OSError:
                continue
        return rows

    def save(self) -> Path:
        """Write ``manifest.json`` atomically (the journal folded in) and remove the journal."""
        data = {"format": _FORMAT, "version": _VERSION, "outputs": dict(sorted(self.entries.items()))}
        atomic_write_text(self.path, json.dumps(data, indent=1) + "\n")
        if self._journal is not None:
            self._journal.close()
            self._journal = None
        self.journal.unlink(missing_ok=True)
        return self.path


def _with_version(options: dict[str, Any]) -> dict[str, Any]:
    return {**options, "mocap_gpdm": __version__}
