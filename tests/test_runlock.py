"""One writer per output folder: the lock refuses a live owner and takes over a dead one's."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import pytest

from mocap_gpdm.runlock import LOCK_NAME, FolderBusyError, FolderLock


def dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def write_lock(folder, pid: int, host: str | None = None) -> None:
    (folder / LOCK_NAME).write_text(json.dumps({"pid": pid, "host": host or socket.gethostname(), "what": "x"}))
    old = time.time() - 60
    os.utime(folder / LOCK_NAME, (old, old))


def test_lock_is_held_and_released(tmp_path):
    with FolderLock(tmp_path, "test") as lock:
        owner = json.loads((tmp_path / LOCK_NAME).read_text())
        assert owner["pid"] == os.getpid() and lock.took_over is None
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_live_owner_is_refused(tmp_path):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        write_lock(tmp_path, sleeper.pid)
        with pytest.raises(FolderBusyError, match=rf"pid {sleeper.pid}.*another --out"):
            FolderLock(tmp_path).__enter__()
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == sleeper.pid  # untouched
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_dead_owners_lock_is_taken_over(tmp_path):
    pid = dead_pid()
    write_lock(tmp_path, pid)
    with FolderLock(tmp_path) as lock:
        assert lock.took_over["pid"] == pid
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()


def test_another_hosts_lock_is_refused_and_a_damaged_one_taken_over(tmp_path):
    write_lock(tmp_path, 1, host="elsewhere.invalid")
    with pytest.raises(FolderBusyError, match="elsewhere.invalid"):
        FolderLock(tmp_path).__enter__()
    (tmp_path / LOCK_NAME).write_text("{not json")
    old = time.time() - 60
    os.utime(tmp_path / LOCK_NAME, (old, old))
    with FolderLock(tmp_path):
        pass
    (tmp_path / LOCK_NAME).write_text("")  # just created by a run that is writing its pid
    with pytest.raises(FolderBusyError, match="just starting"):
        FolderLock(tmp_path).__enter__()
