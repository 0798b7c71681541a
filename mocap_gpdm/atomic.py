"""Atomic file writes: a temporary file beside the target, then one rename.

An interrupted write (error, Ctrl-C, power loss after the rename is durable) leaves
the old file, or none, and never a half-written one; no temporary file is left
behind. Every writer of the project (BVH, MCAP, models, recordings, results) goes
through :func:`atomic_path`.

A process killed outright (SIGKILL, power loss) cannot clean up, so temporaries carry
the writer's process id in their names (``.NAME.mocap-gpdm-PID.RANDOM.tmp``) and
:func:`remove_stale_temporaries` deletes those whose process is gone; the commands that
write into a folder (``train``, ``convert``) call it on start.

A write that fails (permission, disk full, a folder where the file should be) raises
:class:`OutputError`, an ``OSError`` whose message names the target path.

Every temporary is synced (``fsync``) before its rename, so that a renamed file has its
content on disk. A caller that writes many files and syncs them together afterwards
(:func:`sync_filesystem`, as a conversion does before it records them) runs its writes
under :func:`deferred_sync`, which leaves that sync out.
"""

from __future__ import annotations

import contextvars
import ctypes
import errno
import os
import re
import stat
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = [
    "OutputError",
    "atomic_path",
    "atomic_write_text",
    "atomic_write_bytes",
    "check_writable",
    "can_defer_sync",
    "deferred_sync",
    "remove_stale_temporaries",
    "process_alive",
    "sync_filesystem",
]

#: Whether atomic_path syncs its temporaries (not within deferred_sync); per thread and task.
_SYNC_EACH = contextvars.ContextVar("mocap_gpdm_sync_each", default=True)

_TAG = "mocap-gpdm"
_TEMPORARY = re.compile(rf"^\..+\.{_TAG}-(\d+)\.[^.]+\.tmp$")


class OutputError(OSError):
    """A file could not be written; the message names it and says why."""


def _new_file_mode(path: Path) -> int:
    """The mode ``open(path, "w")`` would give: the existing file's, else 0666 less the umask."""
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is fsynced and renamed over ``path``.

    Raises
    ------
    OutputError
        When the temporary file cannot be created, written or renamed (the message
        names ``path``); the old file, if any, is left as it was.

    Examples
    --------
    >>> with atomic_path("model.npz") as tmp:          # doctest: +SKIP
    ...     np.savez(tmp, **arrays)
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(errno.EISDIR, f"{path}: cannot write this file: a folder of that name exists")
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.{_TAG}-{os.getpid()}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise OutputError(exc.errno, f"{path}: cannot write ({_reason(exc)})") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        os.chmod(tmp, _new_file_mode(path))  # mkstemp makes 0600 files; give the usual mode
        yield tmp
        if _SYNC_EACH.get():
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(exc.errno, f"{path}: cannot write ({_reason(exc)})") from exc
        raise


@contextmanager
def deferred_sync() -> Iterator[None]:
    """Within this block :func:`atomic_path` renames its temporaries without syncing them first.

    Only for a caller that then calls :func:`sync_filesystem` before it relies on the files
    (records them as written); until then a power failure may leave them empty.
    """
    token = _SYNC_EACH.set(False)
    try:
        yield
    finally:
        _SYNC_EACH.reset(token)


def can_defer_sync() -> bool:
    """Whether :func:`sync_filesystem` is available here (``syncfs`` on Linux, ``sync`` elsewhere)."""
    return sys.platform.startswith("linux") or hasattr(os, "sync")


def sync_filesystem(path: str | os.PathLike[str]) -> None:
    """Write everything written to the filesystem that holds ``path`` to disk (``syncfs(2)``; ``sync(2)`` off Linux).

    One call stands for a ``fsync`` of every file written before it (of this machine).
    """
    if sys.platform.startswith("linux"):
        fd = os.open(path, os.O_RDONLY)
        try:
            if ctypes.CDLL(None, use_errno=True).syncfs(fd) != 0:
                code = ctypes.get_errno()
                raise OutputError(code, f"{path}: cannot sync its filesystem ({os.strerror(code)})")
        finally:
            os.close(fd)
    else:
        os.sync()


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8, LF line endings) to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)


def check_writable(folder: str | os.PathLike[str], files: tuple[str, ...] = ()) -> Path:
    """Create ``folder`` if needed and check that files can be written in it, before long work.

    Parameters
    ----------
    folder : path
    files : tuple of str
        Names of the files that will be written there; none may be a folder.

    Raises
    ------
    OutputError
        Naming the folder or file and the reason (permission, read-only file system, a
        file where the folder should be, a folder where a file should be).
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(errno.ENOTDIR, f"{folder}: not a folder (a file of that name exists)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(exc.errno, f"{folder}: cannot create the output folder ({_reason(exc)})") from None
    if not folder.is_dir():
        raise OutputError(errno.ENOTDIR, f"{folder}: not a folder")
    for name in files:
        if (folder / name).is_dir():
            raise OutputError(errno.EISDIR, f"{folder / name}: cannot write this file: a folder of that name exists")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".probe.{_TAG}-{os.getpid()}.", suffix=".tmp", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(exc.errno, f"{folder}: cannot write in this folder ({_reason(exc)})") from None
    return folder


def process_alive(pid: int) -> bool:
    """Whether a process ``pid`` runs (another user's live process counts; a zombie does not).

    A killed process whose parent died too stays a zombie until init reaps it, which in a
    container may be never: it holds its PID but writes nothing (Linux: state ``Z`` in
    ``/proc/PID/stat``).
    """
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True  # no /proc (not Linux): it exists
    return stat[stat.rfind(")") + 2 :][:1] != "Z"


def remove_stale_temporaries(folder: str | os.PathLike[str], *, recursive: bool = False) -> list[Path]:
    """Delete this tool's temporaries in ``folder`` whose writing process no longer runs.

    Only files named like :func:`atomic_path`'s temporaries
    (``.NAME.mocap-gpdm-PID.RANDOM.tmp``) are touched, and only when no process ``PID``
    exists, so a concurrent writer's temporaries survive.

    Returns
    -------
    list of Path
        The files removed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    candidates = folder.rglob(".*.tmp") if recursive else folder.glob(".*.tmp")
    for path in candidates:
        match = _TEMPORARY.match(path.name)
        if match is None or not path.is_file() or process_alive(int(match.group(1))):
            continue
        try:
            path.unlink()
        except OSError:
            continue
        removed.append(path)
    return removed
