"""One writer per output folder: a lock file that names its owner's process.

``mocap-gpdm train --out DIR`` holds ``DIR/.mocap-gpdm.lock`` while it trains and writes,
so a second run into the same folder is refused instead of overwriting the first one's
model. The file holds the owner's process id and host; a lock whose process is gone (a
run killed with SIGKILL) is stale and taken over, so nothing needs cleaning by hand.
"""

from __future__ import annotations

import errno
import json
import os
import socket
from pathlib import Path
from types import TracebackType

from .atomic import OutputError, process_alive

__all__ = ["FolderLock", "FolderBusyError", "LOCK_NAME"]

LOCK_NAME = ".mocap-gpdm.lock"


class FolderBusyError(RuntimeError):
    """Another live process holds the folder's lock; the message names it."""


def _age(path: Path) -> float:
    import time

    try:
        return time.time() - path.stat().st_mtime
    except OSError:
        return float("inf")


class FolderLock:
    """Context manager holding ``folder/.mocap-gpdm.lock`` for this process.

    Parameters
    ----------
    folder : path
        An existing folder.
    what : str
        What holds the lock, for the message a second run gets (e.g. ``"mocap-gpdm train"``).

    Raises
    ------
    FolderBusyError
        On entry, when a live process (on this host) holds the lock.
    OutputError
        When the lock file cannot be created.
    """

    def __init__(self, folder: str | os.PathLike[str], what: str = "mocap-gpdm") -> None:
        self.path = Path(folder) / LOCK_NAME
        self.what = what
        self.took_over: dict | None = None

    def __enter__(self) -> FolderLock:
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                owner = self._owner()
                if owner is None and _age(self.path) < 5.0:  # being written by a run that just took it
                    raise FolderBusyError(f"{self.path.parent}: another run is just starting in this folder") from None
                if owner is not None and owner.get("host") == socket.gethostname() and process_alive(owner["pid"]):
                    raise FolderBusyError(
                        f"{self.path.parent}: in use by {owner.get('what', 'another run')} (pid {owner['pid']}); "
                        "wait for it to finish or choose another --out"
                    ) from None
                if owner is not None and owner.get("host") not in (None, socket.gethostname()):
                    raise FolderBusyError(
                        f"{self.path.parent}: locked by pid {owner['pid']} on host {owner['host']} "
                        f"({self.path}); if that run is gone, delete the lock file"
                    ) from None
                self.took_over = owner
                try:
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                continue
            except OSError as exc:
                raise OutputError(exc.errno, f"{self.path}: cannot create the lock file ({exc.strerror})") from None
            with os.fdopen(fd, "w") as f:
                json.dump({"pid": os.getpid(), "host": socket.gethostname(), "what": self.what}, f)
            return self
        raise OutputError(errno.EAGAIN, f"{self.path}: could not take the lock (another run keeps taking it)")

    def _owner(self) -> dict | None:
        """The lock's owner, or None for an unreadable (stale, half-written) lock file."""
        try:
            owner = json.loads(self.path.read_text(encoding="utf-8"))
            owner["pid"] = int(owner["pid"])
            return owner
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        owner = self._owner()
        if owner is not None and owner["pid"] == os.getpid():
            try:
                self.path.unlink()
            except OSError:
                pass
