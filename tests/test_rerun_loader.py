"""``rerun-loader-mocap-gpdm``, run the way rerun runs it (the path, rerun's flags, a recording on stdout)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm.cli import main
from mocap_gpdm.io import load_clip, sample_clip_path
from mocap_gpdm.rerun_loader import INCOMPATIBLE, handles
from tests.conftest import installed_command

SAMPLE = sample_clip_path()


@pytest.fixture(scope="module")
def loader() -> str:
    return installed_command("rerun-loader-mocap-gpdm")


@pytest.fixture(scope="module")
def model_file(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run")
    assert main(["train", str(SAMPLE), "--every", "4", "--iters", "40", "--out", str(out)]) == 0
    return out / "model.npz"


def _load(loader: str, path: Path, out: Path, *flags: str) -> subprocess.CompletedProcess:
    with open(out, "wb") as fh:
        return subprocess.run([loader, str(path), *flags], stdout=fh, stderr=subprocess.PIPE, text=False,
                              timeout=300, check=False)  # fmt: skip


def _entities(rrd: Path) -> tuple[set[str], dict[str, int]]:
    """Entity paths, and the rows of each ``.../joints`` entity with points."""
    from rerun.chunk import RrdReader

    entities, joint_rows = set(), {}
    for chunk in RrdReader(str(rrd)).stream().to_chunks():
        path = str(chunk.entity_path)
        entities.add(path)
        batch = chunk.to_record_batch()
        if path.endswith("/joints") and "Points3D:positions" in batch.schema.names:
            joint_rows[path] = joint_rows.get(path, 0) + sum(
                r is not None for r in batch.column("Points3D:positions").to_pylist()
            )
    return entities, joint_rows


@pytest.mark.parametrize("name", ["bvh/cmu_131_01_walk.bvh", "asfamc/07_01.amc", "c3d/Eb015pr.c3d"])
def test_every_clip_format_opens_with_its_skeleton_and_frames(loader, rerun_command, mocap_data, tmp_path, name):
    path = mocap_data / name
    clip = load_clip(path)
    out = tmp_path / "clip.rrd"
    proc = _load(loader, path, out, "--recording-id", "rec-1", "--application-id", "app", "--entity-path-prefix",
                 "files/walk", "--opened-recording-id", "other", "--a-flag-of-a-later-rerun")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    verify = subprocess.run([rerun_command, "rrd", "verify", str(out)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    entities, joint_rows = _entities(out)
    drawn = {e for e in entities if not e.startswith("/__")}
    assert drawn and all(e.startswith("/files/walk/") for e in drawn), sorted(drawn)
    assert joint_rows == {"/files/walk/world/observed/joints": clip.n_frames}


def test_a_model_file_opens_as_the_model_recording(loader, rerun_command, model_file, tmp_path):
    out = tmp_path / "model.rrd"
    proc = _load(loader, model_file, out, "--recording-id", "rec-2")
    assert proc.returncode == 0, proc.stderr
    entities, joint_rows = _entities(out)
    assert {"/world/observed/joints", "/world/reconstructed/joints", "/settings"} <= entities
    assert joint_rows["/world/reconstructed/joints"] > 0


def test_other_files_are_left_to_other_loaders_at_once(loader, tmp_path):
    other = {"notes.txt": b"not mocap", "walk.mcap": b"\x89MCAP0\r\n", "data.npz": b"PK\x05\x06" + bytes(18)}
    np.savez(tmp_path / "arrays.npz", x=np.zeros(3))  # an npz, but not a model
    for name, data in other.items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / "folder.bvh").mkdir()
    for name in [*other, "arrays.npz", "folder.bvh", "missing.bvh"]:
        out = tmp_path / f"{name}.rrd"
        proc = _load(loader, tmp_path / name, out)
        assert proc.returncode == INCOMPATIBLE, (name, proc.stderr)
        assert out.stat().st_size == 0 and not handles(tmp_path / name)


def test_a_damaged_clip_is_one_line_on_stderr_and_exit_1(loader, tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n")
    out = tmp_path / "bad.rrd"
    proc = _load(loader, bad, out)
    err = proc.stderr.decode()
    assert proc.returncode == 1 and out.stat().st_size == 0
    assert err.count("\n") == 1 and "bad.bvh" in err and err.startswith("rerun-loader-mocap-gpdm: ")


def test_log_file_from_path_finds_the_loader_on_path(tmp_path, monkeypatch):
    """rerun's own SDK runs every ``rerun-importer-*`` on PATH for a file it is asked to log."""
    import rerun as rr

    importer = installed_command("rerun-importer-mocap-gpdm")
    monkeypatch.setenv("PATH", f"{Path(importer).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    out = tmp_path / "logged.rrd"
    rec = rr.RecordingStream("mocap_gpdm")
    rec.save(str(out))
    rec.log_file_from_path(SAMPLE)
    rec.flush()
    rec.disconnect()
    entities, joint_rows = _entities(out)
    assert joint_rows.get("/world/observed/joints") == load_clip(SAMPLE).n_frames, sorted(entities)


def test_the_members_it_looks_for_are_a_model_files():
    """``handles`` checks a model file's members without importing the model package (it must exit at once)."""
    from mocap_gpdm.model.persistence import _ARRAYS
    from mocap_gpdm.rerun_loader import _MODEL_MEMBERS

    assert "meta.npy" in _MODEL_MEMBERS
    assert set(_MODEL_MEMBERS) - {"meta.npy"} <= {f"{name}.npy" for name in _ARRAYS}


def test_the_loader_opens_the_clip_formats_the_notebook_view_shows():
    from mocap_gpdm.rerun_loader import CLIP_SUFFIXES
    from mocap_gpdm.viz.notebook import CLIP_SUFFIXES as FROM_THE_FORMAT_TABLE

    assert CLIP_SUFFIXES == FROM_THE_FORMAT_TABLE == (".bvh", ".amc", ".c3d")
