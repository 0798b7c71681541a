"""Atomic writes leave the old file intact on failure and no temporary files behind."""

from __future__ import annotations

import os

import pytest

from mocap_gpdm.atomic import (
    OutputError,
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    deferred_sync,
    sync_filesystem,
)


def test_write_and_replace(tmp_path):
    target = tmp_path / "out.txt"
    atomic_write_text(target, "first\n")
    atomic_write_text(target, "second\n")
    assert target.read_text() == "second\n"
    atomic_write_bytes(tmp_path / "b.bin", b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.bin", "out.txt"]


def test_failure_keeps_the_old_file(tmp_path):
    target = tmp_path / "model.npz"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["model.npz"]


def test_new_files_get_the_usual_mode(tmp_path):
    target = tmp_path / "new.txt"
    atomic_write_text(target, "x")
    umask = os.umask(0)
    os.umask(umask)
    assert (target.stat().st_mode & 0o777) == (0o666 & ~umask)


def test_unwritable_folder_raises(tmp_path):
    with pytest.raises(OSError):
        atomic_write_text(tmp_path / "missing" / "x.txt", "x")


def test_failures_name_the_target(tmp_path):
    from mocap_gpdm.atomic import OutputError

    with pytest.raises(OutputError, match=r"missing[/\\]x\.txt: cannot write \(No such file"):
        atomic_write_text(tmp_path / "missing" / "x.txt", "x")
    (tmp_path / "model.npz").mkdir()
    with pytest.raises(OutputError, match="model.npz: cannot write this file: a folder of that name exists"):
        atomic_write_text(tmp_path / "model.npz", "x")


def test_a_failed_write_inside_is_an_output_error_and_leaves_nothing(tmp_path, monkeypatch):
    from mocap_gpdm import atomic
    from mocap_gpdm.atomic import OutputError

    def full(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", full)
    with pytest.raises(OutputError, match=r"out\.txt: cannot write \(No space left on device\)"):
        atomic_write_text(tmp_path / "out.txt", "x")
    assert list(tmp_path.iterdir()) == []


def test_check_writable(tmp_path):
    from mocap_gpdm.atomic import OutputError, check_writable

    assert check_writable(tmp_path / "new" / "dir") == tmp_path / "new" / "dir"
    (tmp_path / "blocker").write_text("x")
    with pytest.raises(OutputError, match="cannot create the output folder"):
        check_writable(tmp_path / "blocker" / "sub")
    with pytest.raises(OutputError, match="not a folder"):
        check_writable(tmp_path / "blocker")
    (tmp_path / "new" / "dir" / "report.json").mkdir()
    with pytest.raises(OutputError, match="report.json: cannot write this file"):
        check_writable(tmp_path / "new" / "dir", ("model.npz", "report.json"))
    assert sorted(p.name for p in (tmp_path / "new" / "dir").iterdir()) == ["report.json"]  # no probe left


def test_stale_temporaries_are_removed_and_live_ones_kept(tmp_path):
    import subprocess
    import sys

    from mocap_gpdm.atomic import remove_stale_temporaries

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    stale = tmp_path / f".model.npz.mocap-gpdm-{proc.pid}.abc_12.tmp"
    live = tmp_path / f".model.npz.mocap-gpdm-{os.getpid()}.xyz.tmp"
    foreign = tmp_path / ".something.else.tmp"  # not ours: never touched
    (tmp_path / "sub").mkdir()
    nested = tmp_path / "sub" / f".a.bvh.mocap-gpdm-{proc.pid}.q.tmp"
    for p in (stale, live, foreign, nested):
        p.write_text("half")
    assert remove_stale_temporaries(tmp_path) == [stale]
    assert remove_stale_temporaries(tmp_path, recursive=True) == [nested]
    assert live.exists() and foreign.exists()


def test_temporaries_carry_the_writers_pid(tmp_path):
    with atomic_path(tmp_path / "x.bin") as tmp:
        assert f".mocap-gpdm-{os.getpid()}." in tmp.name
        tmp.write_bytes(b"1")


def test_a_zombie_is_not_a_live_writer():
    import subprocess
    import sys
    import time

    from mocap_gpdm.atomic import process_alive

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.time() + 10
    while time.time() < deadline and process_alive(child.pid):  # exited, not reaped: a zombie
        time.sleep(0.05)
    try:
        assert not process_alive(child.pid)
        assert process_alive(os.getpid())
    finally:
        child.wait()


def test_deferred_sync_leaves_out_the_fsync_and_only_inside(tmp_path, monkeypatch):
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    atomic_write_bytes(tmp_path / "a", b"1")
    assert len(synced) == 1
    with deferred_sync():
        atomic_write_bytes(tmp_path / "b", b"2")
    assert len(synced) == 1 and (tmp_path / "b").read_bytes() == b"2"
    atomic_write_bytes(tmp_path / "c", b"3")
    assert len(synced) == 2


def test_sync_filesystem(tmp_path):
    sync_filesystem(tmp_path)
    with pytest.raises(OSError):
        sync_filesystem(tmp_path / "missing")
    assert issubclass(OutputError, OSError)
