"""Dataset conversion: planning, every format, skipping up-to-date outputs, failures reported per file."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm.convert import convert_files, load_observation_set, plan_conversion
from mocap_gpdm.io import load_clip, read_dataset, read_index, sample_clip_path, write_index
from mocap_gpdm.manifest import Manifest
from mocap_gpdm.observations import clip_from_observations


@pytest.fixture
def folder(tmp_path, mocap_data):
    src = tmp_path / "clips"
    (src / "cmu").mkdir(parents=True)
    for name in ("02.asf", "02_01.amc"):
        shutil.copy(mocap_data / "asfamc" / name, src / "cmu" / name)
    shutil.copy(sample_clip_path(), src / "walk.bvh")
    shutil.copy(next((mocap_data / "c3d").glob("*.c3d")), src / "markers.c3d")
    return src


def test_plan_keeps_the_layout(folder, tmp_path):
    pairs = plan_conversion([folder], "mcap", tmp_path / "out")
    assert sorted(str(c.target.relative_to(tmp_path / "out")) for c in pairs) == [
        "cmu/02_01.mcap", "markers.mcap", "walk.mcap",
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("inputs", "message"),
    [(["missing.bvh"], "no such file"), (["notes.txt"], "not a clip file"), (["empty"], "no .bvh")],
)
def test_plan_errors(tmp_path, inputs, message):
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=message):
        plan_conversion([tmp_path / i for i in inputs], "mcap", tmp_path / "out")
    with pytest.raises(ValueError, match="expected one of"):
        plan_conversion([], "fbx", tmp_path / "out")


def test_same_output_twice_is_refused(tmp_path):
    a, b = tmp_path / "a" / "walk.bvh", tmp_path / "b" / "walk.bvh"
    for p in (a, b):
        p.parent.mkdir()
        shutil.copy(sample_clip_path(), p)
    with pytest.raises(ValueError, match="would both be written"):
        plan_conversion([a, b], "mcap", tmp_path / "out")


def test_every_format_on_two_processes(folder, tmp_path):
    for to in ("mcap", "rrd", "bvh", "npz", "parquet"):
        out = tmp_path / to
        results = convert_files(plan_conversion([folder], to, out), to, jobs=2)
        status = {c.source.name: c.status for c in results}
        if to == "bvh":  # marker clips have many roots: one failure, reported, the others written
            assert status == {"02_01.amc": "written", "markers.c3d": "failed", "walk.bvh": "written"}
            assert "one root" in next(c.message for c in results if c.status == "failed")
            assert not (out / "markers.bvh").exists()
        else:
            assert set(status.values()) == {"written"}, results
    walk = load_clip(folder / "walk.bvh")
    np.testing.assert_allclose(load_clip(tmp_path / "mcap" / "walk.mcap").values, walk.values, atol=1e-6)
    Y, spec, meta = load_observation_set(tmp_path / "npz" / "walk.npz")
    np.testing.assert_allclose(clip_from_observations(Y, spec).values, walk.values, atol=1e-9)
    assert meta["source"].endswith("walk.bvh")
    Y, _, _ = load_observation_set(tmp_path / "npz" / "markers.npz")  # its missing markers stay missing
    markers = load_clip(folder / "markers.c3d").values
    assert np.isnan(Y).sum() == np.isnan(markers).sum() and np.isnan(markers).any()
    # a Parquet dataset: the tables under clips/ (the inputs' layout), their index, one dataset view
    tables = tmp_path / "parquet"
    assert np.array_equal(load_clip(tables / "clips" / "markers.parquet").values,
                          load_clip(folder / "markers.c3d").values, equal_nan=True)  # fmt: skip
    index = read_index(tables).to_pydict()
    assert index["clip"] == ["cmu/02_01", "markers", "walk"]
    assert index["path"] == ["clips/cmu/02_01.parquet", "clips/markers.parquet", "clips/walk.parquet"]
    assert read_dataset(tables).count_rows() == sum(index["n_frames"])
    # the index came from the rows the manifest kept; read from the tables themselves it is the same file
    kept = (tables / "index.parquet").read_bytes()
    assert kept == write_index(tables).read_bytes()
    convert_files(plan_conversion([folder], "parquet", tables), "parquet", jobs=1)  # skipped: manifest rows
    assert (tables / "index.parquet").read_bytes() == kept


def test_outputs_are_synced_before_they_are_recorded(folder, tmp_path, monkeypatch):
    """Group commit: the workers leave the fsync out; their outputs are synced together, then recorded."""
    import mocap_gpdm.convert as convert_module

    events = []
    real_sync, real_record = convert_module.sync_filesystem, Manifest.record
    monkeypatch.setattr(convert_module, "sync_filesystem", lambda root: (events.append("sync"), real_sync(root)))
    monkeypatch.setattr(Manifest, "record", lambda self, *a, **k: (events.append("record"), real_record(self, *a, **k)))
    results = convert_files(plan_conversion([folder], "mcap", tmp_path / "out"), "mcap", jobs=2)
    assert {c.status for c in results} == {"written"}
    assert events.count("record") == len(results) and events[0] == "sync"
    assert Manifest.load(tmp_path / "out").entries.keys() == {"cmu/02_01.mcap", "markers.mcap", "walk.mcap"}


def test_up_to_date_outputs_are_skipped(folder, tmp_path):
    pairs = plan_conversion([folder / "walk.bvh", folder / "cmu" / "02_01.amc"], "mcap", tmp_path / "out")
    assert [c.status for c in convert_files(pairs, "mcap", jobs=1)] == ["written", "written"]
    assert [c.status for c in convert_files(pairs, "mcap", jobs=1)] == ["skipped", "skipped"]
    hour = 3600
    os.utime(folder / "walk.bvh", (time.time() + hour, time.time() + hour))  # clocks that disagree: inputs
    for output in (c.target for c in pairs):  # "newer" than their outputs, which look an hour old
        os.utime(output, (time.time() - hour, time.time() - hour))
    assert [c.status for c in convert_files(pairs, "mcap", jobs=1)] == ["skipped", "skipped"]
    with open(folder / "cmu" / "02.asf", "a") as fh:  # the skeleton changed: the AMC's output is stale
        fh.write("# edited\n")
    assert [c.status for c in convert_files(pairs, "mcap", jobs=1)] == ["skipped", "written"]
    given = folder / "cmu" / "02.asf"  # an option that only the AMC's conversion reads
    assert [c.status for c in convert_files(pairs, "mcap", jobs=1, skeleton=given)] == ["skipped", "written"]
    assert [c.status for c in convert_files(pairs, "mcap", jobs=1, skeleton=given, force=True)] == ["written"] * 2
    pairs[0].target.write_bytes(b"damaged")  # an output that is not what was written
    assert [c.status for c in convert_files(pairs, "mcap", jobs=1, skeleton=given)] == ["written", "skipped"]


@pytest.fixture
def walk_in_this_process(tmp_path, monkeypatch):
    """A BVH file and its planned MCAP conversion, whose jobs run in this process (monkeypatches apply)."""
    import mocap_gpdm.convert as convert_module

    def in_this_process(fn, jobs_args, on_done, **_):
        for k, args in enumerate(jobs_args):
            on_done(k, fn(*args), None)

    monkeypatch.setattr(convert_module, "run_jobs", in_this_process)
    src = tmp_path / "walk.bvh"
    shutil.copy(sample_clip_path(), src)
    return src, plan_conversion([src], "mcap", tmp_path / "out")


def test_the_manifest_holds_the_content_that_was_converted(walk_in_this_process, monkeypatch):
    """An input that changes after its worker read it is converted again by the next run, never trusted stale."""
    src, pairs = walk_in_this_process
    real_record = Manifest.record

    def edit_then_record(self, *args, **kwargs):  # the file is edited between the conversion and its record
        with open(src, "a") as fh:
            fh.write("\n")
        return real_record(self, *args, **kwargs)

    monkeypatch.setattr(Manifest, "record", edit_then_record)
    assert [c.status for c in convert_files(pairs, "mcap")] == ["written"]
    monkeypatch.setattr(Manifest, "record", real_record)
    assert [c.status for c in convert_files(pairs, "mcap")] == ["written"]  # the recorded content was the old one
    assert [c.status for c in convert_files(pairs, "mcap")] == ["skipped"]


def test_an_input_that_changes_while_it_is_converted_fails_and_leaves_no_output(walk_in_this_process, tmp_path,
                                                                               monkeypatch):  # fmt: skip
    import mocap_gpdm.convert as convert_module

    src, pairs = walk_in_this_process
    real_load = convert_module.load_clip

    def load_while_written(path, **kwargs):  # an exporter still appending to the file
        clip = real_load(path, **kwargs)
        with open(path, "a") as fh:
            fh.write("\n")
        return clip

    monkeypatch.setattr(convert_module, "load_clip", load_while_written)
    [result] = convert_files(pairs, "mcap")
    assert result.status == "failed" and "walk.bvh changed while it was converted" in result.message
    assert not pairs[0].target.exists()
    assert Manifest.load(tmp_path / "out").entries["walk.mcap"]["status"] == "failed"
    monkeypatch.setattr(convert_module, "load_clip", real_load)
    assert [c.status for c in convert_files(pairs, "mcap")] == ["written"]
    assert [c.status for c in convert_files(pairs, "mcap")] == ["skipped"]


def test_a_broken_file_does_not_stop_the_others(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(sample_clip_path(), src / "good.bvh")
    (src / "bad.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    results = convert_files(plan_conversion([src], "mcap", tmp_path / "out"), "mcap", jobs=2)
    status = {c.source.name: (c.status, c.message) for c in results}
    assert status["good.bvh"][0] == "written"
    assert status["bad.bvh"][0] == "failed" and "bad.bvh" in status["bad.bvh"][1]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "good.mcap",
        "manifest.json",
    ]  # nothing half-written


def _dead_pid() -> int:
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_killed_runs_temporaries_are_cleaned_on_start(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(sample_clip_path(), src / "walk.bvh")
    out = tmp_path / "out"
    out.mkdir()
    stale = out / f".walk.bvh.mocap-gpdm-{_dead_pid()}.k9.tmp"  # what SIGKILL left mid-write
    stale.write_text("half")
    live = out / f".other.bvh.mocap-gpdm-{os.getpid()}.k9.tmp"  # a running writer's: kept
    live.write_text("half")
    results = convert_files(plan_conversion([src], "bvh", out), "bvh", jobs=1)
    assert [r.status for r in results] == ["written"]
    assert not stale.exists() and live.exists()


def test_workers_exit_when_the_converting_process_dies(tmp_path):
    """SIGKILL of the parent must not leave its worker processes converting as orphans."""
    import signal
    import subprocess
    import sys
    import time

    src = tmp_path / "src"
    src.mkdir()
    for i in range(60):
        shutil.copy(sample_clip_path(), src / f"walk{i:02d}.bvh")
    script = (
        "import sys; from mocap_gpdm.convert import convert_files, plan_conversion; "
        "convert_files(plan_conversion([sys.argv[1]], 'rrd', sys.argv[2]), 'rrd', jobs=2)"
    )
    parent = subprocess.Popen([sys.executable, "-c", script, str(src), str(tmp_path / "out")])
    children_file = Path(f"/proc/{parent.pid}/task/{parent.pid}/children")
    if not children_file.exists():
        parent.kill()
        pytest.skip("needs Linux /proc to find the worker processes")
    workers: list[int] = []
    end = time.monotonic() + 60
    while len(workers) < 2 and time.monotonic() < end and parent.poll() is None:
        workers = [int(p) for p in children_file.read_text().split()]
        time.sleep(0.05)
    assert len(workers) >= 2, "the pool did not start two workers"
    time.sleep(0.5)
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    end = time.monotonic() + 10
    alive = workers
    while alive and time.monotonic() < end:
        alive = [pid for pid in workers if Path(f"/proc/{pid}").exists() and "Z" not in _state(pid)]
        time.sleep(0.1)
    assert not alive, f"workers {alive} outlived their parent"


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


@pytest.fixture(scope="module")
def dask_scheduler():
    """The address of a local Dask cluster of two single-threaded workers, shared by the module's tests."""
    distributed = pytest.importorskip("distributed", reason="the optional [dask] extra is not installed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                       silence_logs=40)  # fmt: skip
    yield cluster.scheduler_address
    cluster.close()


def test_dask_converts_to_the_same_bytes_as_the_process_pool(folder, tmp_path, dask_scheduler):
    (folder / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    for to in ("mcap", "npz", "parquet"):
        runs = {}
        for scheduler in ("processes", dask_scheduler):
            out = tmp_path / to / ("dask" if scheduler != "processes" else "pool")
            results = convert_files(plan_conversion([folder], to, out), to, jobs=2, scheduler=scheduler)
            runs[scheduler] = out
            status = {c.source.name: c.status for c in results}
            assert status.pop("broken.bvh") == "failed" and set(status.values()) == {"written"}, results
            assert "broken.bvh" in next(c.message for c in results if c.status == "failed")
        pool, dask = runs["processes"], runs[dask_scheduler]
        files = sorted(p.relative_to(pool) for p in pool.rglob("*") if p.is_file())
        assert files == sorted(p.relative_to(dask) for p in dask.rglob("*") if p.is_file()) and files
        for rel in files:
            assert (pool / rel).read_bytes() == (dask / rel).read_bytes(), rel


def test_a_killed_conversion_keeps_what_it_finished_and_the_next_run_does_the_rest(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for k in range(40):
        shutil.copy(sample_clip_path(), src / f"walk_{k:02d}.bvh")
    out = tmp_path / "out"
    journal = out / ".manifest.journal"
    cmd = [shutil.which("mocap-gpdm") or "mocap-gpdm", "convert", str(src), "--to", "rrd", "--out", str(out),
           "--jobs", "1"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 5:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the conversion ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "manifest.json").exists()  # killed before it could fold the journal in
    finished = [p for p in out.glob("*.rrd")]
    assert 5 <= len(finished) < 40
    recorded = Manifest.load(out).entries
    assert all(entry["status"] == "written" for entry in recorded.values())
    results = convert_files(plan_conversion([src], "rrd", out), "rrd", jobs=2)
    skipped = {c.target.name for c in results if c.status == "skipped"}
    assert skipped == set(recorded)  # what the manifest recorded is trusted, the rest redone
    assert {c.status for c in results} == {"skipped", "written"} and len(results) == 40
    assert not list(out.glob(".*.tmp")) and not journal.exists() and (out / "manifest.json").exists()


def test_bvh_unit_is_an_option_of_the_output(folder, tmp_path):
    """--unit m scales what is written (the joints' heights in metres) and a changed unit redoes the file."""
    from mocap_gpdm.errors import InputError
    from mocap_gpdm.io import read_bvh

    pairs = plan_conversion([folder / "cmu" / "02_01.amc"], "bvh", tmp_path / "out")
    assert [c.status for c in convert_files(pairs, "bvh", jobs=1, unit="m")] == ["written"]
    assert read_bvh(pairs[0].target).skeleton.length_unit == "m"
    assert [c.status for c in convert_files(pairs, "bvh", jobs=1, unit="m")] == ["skipped"]
    assert [c.status for c in convert_files(pairs, "bvh", jobs=1, unit="cm")] == ["written"]
    assert read_bvh(pairs[0].target).skeleton.length_unit == "cm"
    with pytest.raises(InputError, match="a length unit is for BVH outputs, not mcap"):
        convert_files(plan_conversion([folder], "mcap", tmp_path / "m"), "mcap", unit="m")
