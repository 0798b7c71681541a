"""``mocap-gpdm train`` under faults: signals, SIGKILL and --resume, the folder lock, failing writes.

The signal tests run the real command in a subprocess and interrupt it once its first
checkpoint (iteration 10) is on disk, so they take a few seconds each.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm.cli import main
from mocap_gpdm.io import sample_clip_path
from mocap_gpdm.runlock import LOCK_NAME
from mocap_gpdm.training import load_trained

SAMPLE = sample_clip_path()
OUTPUTS = {"model.npz", "recording.rrd", "report.json"}


def start_training(out: Path, *extra: str) -> subprocess.Popen:
    """A long fit (the whole sample walk, se3) that would run for many seconds if not stopped."""
    cmd = [sys.executable, "-m", "mocap_gpdm.cli", "train", str(SAMPLE), "--holdout", "0.2", "--out", str(out),
           *extra]  # fmt: skip
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(path: Path, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        if proc.poll() is not None:
            pytest.fail(f"the run ended before writing {path}: {proc.communicate()}")
        if time.monotonic() > end:
            proc.kill()
            pytest.fail(f"no {path} after {timeout} s")
        time.sleep(0.05)


def iterations(path: Path) -> int:
    with np.load(path, allow_pickle=False) as f:
        return int(json.loads(str(f["meta"]))["report"]["iterations"])


def test_ctrl_c_writes_every_output_exits_130_and_resume_continues(tmp_path, capsys):
    out = tmp_path / "run"
    proc = start_training(out)
    wait_for(out / "checkpoint.npz", proc)
    # a second run into the same folder is refused while the first one holds it
    assert main(["train", str(SAMPLE), "--iters", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"in use by mocap-gpdm train (pid {proc.pid})" in err and err.count("\n") == 1
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "SIGINT: stopping training" in stderr and "Traceback" not in stderr
    assert OUTPUTS <= {p.name for p in out.iterdir()} and not (out / LOCK_NAME).exists()
    report = json.loads((out / "report.json").read_text())
    assert "interrupted" in report["message"] and report["forecast"]
    stopped_at = iterations(out / "checkpoint.npz")  # kept for --resume, at the best state
    assert stopped_at >= 10
    assert main(["train", str(SAMPLE), "--holdout", "0.2", "--out", str(out), "--resume", "--iters", "12"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert stopped_at < report["iterations"] <= stopped_at + 12
    assert not (out / "checkpoint.npz").exists()  # the finished model supersedes it


def test_sigterm_then_ctrl_c_still_write_the_outputs(tmp_path):
    out = tmp_path / "run"
    proc = start_training(out)
    wait_for(out / "checkpoint.npz", proc)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.3)  # the outputs are being written now
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr
    assert OUTPUTS <= {p.name for p in out.iterdir()}
    assert json.loads((out / "report.json").read_text())["n_frames"] == 384


def test_sigkill_loses_at_most_ten_iterations_and_resume_takes_over(tmp_path):
    out = tmp_path / "run"
    proc = start_training(out)
    wait_for(out / "checkpoint.npz", proc)
    time.sleep(0.5)
    proc.kill()  # SIGKILL: nothing runs, the lock and any temporary stay behind
    proc.communicate()
    assert (out / LOCK_NAME).exists()
    checkpoint = out / "checkpoint.npz"
    saved = iterations(checkpoint)
    assert saved >= 10 and saved % 10 == 0  # written every ten iterations
    stale = out / f".model.npz.mocap-gpdm-{proc.pid}.abc.tmp"
    stale.write_text("half-written")
    # predict reads a checkpoint like a model
    assert main(["predict", str(checkpoint), "--frames", "5", "--bvh", str(tmp_path / "p.bvh")]) == 0
    code = main(["train", str(SAMPLE), "--holdout", "0.2", "--out", str(out), "--resume", "--iters", "5"])
    assert code == 0
    assert json.loads((out / "report.json").read_text())["iterations"] == saved + 5
    assert not stale.exists() and not (out / LOCK_NAME).exists()


def test_resume_refuses_other_data_and_a_missing_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", str(SAMPLE), "--every", "4", "--out", str(out), "--resume"]) == 2
    assert "no checkpoint to resume from" in capsys.readouterr().err
    from mocap_gpdm.io import load_clip
    from mocap_gpdm.training import make_gpdm, prepare_training, save_checkpoint

    data = prepare_training([load_clip(SAMPLE)], every=4)
    model = make_gpdm("se3")
    model.fit(data.obs.Y, max_iter=2)
    save_checkpoint(model, data, {"latent": "se3", "kernel": None, "seed": 0}, out / "checkpoint.npz")
    assert main(["train", str(SAMPLE), "--every", "2", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "trained on other data or options" in err and err.count("\n") == 1


@pytest.mark.parametrize("name", ["model.npz", "recording.rrd", "report.json"])
def test_an_output_that_is_a_folder_is_refused_before_training(tmp_path, capsys, name):
    (tmp_path / name).mkdir()
    assert main(["train", str(SAMPLE), "--every", "4", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / name}: cannot write this file: a folder of that name exists" in err
    assert "training" not in err  # refused before any work


def test_a_failing_model_write_keeps_the_model(tmp_path, capsys, monkeypatch):
    from mocap_gpdm.atomic import OutputError
    from mocap_gpdm.training import files as training

    real = training.save_gpdm

    def disk_full(model, path, **kwargs):
        if Path(path).name == "model.npz":
            raise OutputError(28, f"{path}: cannot write (No space left on device)")
        return real(model, path, **kwargs)

    monkeypatch.setattr(training, "save_gpdm", disk_full)
    out = tmp_path / "run"
    assert main(["train", str(SAMPLE), "--every", "4", "--iters", "15", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2  # the "training ..." line and one error line
    assert f"{out / 'model.npz'}: cannot write (No space left on device)" in err[-1]
    assert f"saved to {out / 'model.recovered.npz'}" in err[-1]
    assert main(["view", str(out / "model.recovered.npz"), "--rrd", str(tmp_path / "v.rrd")]) == 0


def test_a_failing_recording_write_says_what_was_written(tmp_path, capsys, monkeypatch):
    import mocap_gpdm.viz as viz
    from mocap_gpdm.atomic import OutputError

    def fails(path, *args, **kwargs):
        raise OutputError(28, f"{path}: cannot write (No space left on device)")

    monkeypatch.setattr(viz, "write_recording", fails)
    out = tmp_path / "run"
    assert main(["train", str(SAMPLE), "--every", "4", "--iters", "15", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"{out / 'recording.rrd'}: cannot write" in err and f"wrote {out / 'model.npz'}" in err


def test_a_long_fit_is_announced(tmp_path, capsys, monkeypatch):
    from mocap_gpdm.io import load_clip
    from mocap_gpdm.model.gpdm import GPDM
    from mocap_gpdm.training import estimate_fit_seconds, make_gpdm, prepare_training

    monkeypatch.setattr(GPDM, "evaluation_seconds", lambda self, *a, **k: 0.5)  # as if 2000 frames
    assert main(["train", str(SAMPLE), "--every", "16", "--iters", "1500", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "note: this fit may take about 10 min (500 ms per evaluation" in err and "--resume" in err
    data = prepare_training([load_clip(SAMPLE)], every=16)
    assert estimate_fit_seconds(data, make_gpdm("se3"), 200) == (0.5, pytest.approx(110.0))  # the cap bounds it
    assert estimate_fit_seconds(data, make_gpdm("se3"), 2000)[1] == pytest.approx(600.0)
    assert estimate_fit_seconds(data, make_gpdm("se3", inducing=8), 2000)[1] == pytest.approx(350.0)  # sparse
    assert estimate_fit_seconds(data, make_gpdm("se3"), 2000, tol=1e-5)[1] == pytest.approx(600.0 / 10**0.4)
    assert estimate_fit_seconds(data, make_gpdm("se3", inducing=8), 2000, tol=1e-5)[1] == pytest.approx(350.0)
    monkeypatch.setattr(GPDM, "evaluation_seconds", lambda self, *a, **k: 0.01)
    assert main(["train", str(SAMPLE), "--every", "16", "--iters", "20", "--out", str(tmp_path)]) == 0
    assert "note:" not in capsys.readouterr().err  # under a minute: no note


def test_the_tolerance_option_stops_the_fit_and_is_reported(tmp_path):
    argv = ["train", str(SAMPLE), "--every", "16", "--iters", "300"]
    assert main([*argv, "--tol", "0.01", "--out", str(tmp_path / "loose")]) == 0
    assert main([*argv, "--out", str(tmp_path / "default")]) == 0
    loose, default = (json.loads((tmp_path / run / "report.json").read_text()) for run in ("loose", "default"))
    assert loose["tolerance"] == 0.01 and default["tolerance"] == 1e-6  # the exact solver's default
    assert loose["converged"] and loose["iterations"] < default["iterations"]


def test_summary_leads_with_the_forecast_in_mm(tmp_path, capsys):
    assert (
        main(["train", str(SAMPLE), "--every", "4", "--holdout", "0.2", "--iters", "20", "--out", str(tmp_path)]) == 0
    )
    lines = capsys.readouterr().out.splitlines()
    forecast = [line for line in lines if line.startswith("forecast of sample_walk.bvh")]
    assert len(forecast) == 1
    line = forecast[0]
    for words in ("MPJPE: GPDM", "mm", "nearest-neighbour replay", "constant velocity", "freeze", "mean pose",
                  "(best)", "observation RMSE"):  # fmt: skip
        assert words in line, words
    assert line.index("GPDM") < line.index("observation RMSE")


def test_marker_clips_train_from_the_command_line(mocap_data, tmp_path, capsys):
    c3d = mocap_data / "c3d" / "Eb015pr.c3d"  # 678 missing marker samples in 450 frames
    out = tmp_path / "kept"
    assert main(["train", str(c3d), "--every", "2", "--holdout", "0.2", "--iters", "30", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "180 frames × 78 dims (222 entries missing, left out of the fit)" in captured.err
    assert "forecast of Eb015pr.c3d" in captured.out
    report = json.loads((out / "report.json").read_text())
    assert report["missing_entries"] == 222 and np.isfinite(report["reconstruction_mpjpe_mm"])
    model, _, _ = load_trained(out / "model.npz")
    assert np.isnan(model.observed_observations).sum() == 222  # the model file keeps them missing
    code = main(["train", str(c3d), "--every", "4", "--holdout", "0.2", "--max-gap", "1", "--iters", "10",
                 "--latent", "euclidean", "--out", str(tmp_path / "filled")])  # fmt: skip
    assert code == 0
    assert "entries missing" not in capsys.readouterr().err  # every gap up to 1 s interpolated first


def test_inducing_trains_the_sparse_solver_and_says_so(tmp_path, capsys):
    out = tmp_path / "sparse"
    args = ["train", str(SAMPLE), "--every", "4", "--holdout", "0.2", "--iters", "20", "--out", str(out)]
    assert main([*args, "--inducing", "16"]) == 0
    captured = capsys.readouterr()
    assert "sparse solver with 16 inducing inputs per GP" in captured.err
    assert "sparse solver, 16 inducing inputs per GP" in captured.out
    report = json.loads((out / "report.json").read_text())
    assert (report["solver"], report["inducing_points"]) == ("inducing", 16)
    assert main(["predict", str(out / "model.npz"), "--frames", "5", "--samples", "3", "--npz", str(tmp_path / "p.npz"),
                 "--rrd", str(tmp_path / "p.rrd")]) == 0  # fmt: skip
    assert main(["view", str(out / "model.npz"), "--rrd", str(tmp_path / "v.rrd")]) == 0
    from tests.viz.conftest import read_rrd

    inducing = read_rrd(tmp_path / "v.rrd")["/latent/inducing"]["Points3D:positions"][0]
    assert np.asarray(inducing).shape == (16, 3)  # the observation GP's inducing inputs in the latent view
    exact = tmp_path / "exact"
    assert main([*args[:-1], str(exact)]) == 0  # "auto": a short clip trains the exact GPs
    report = json.loads((exact / "report.json").read_text())
    assert (report["solver"], report["inducing_points"]) == ("exact", None)
    for bad in ("-3", "many"):
        with pytest.raises(SystemExit):
            main([*args, "--inducing", bad])
        assert "--inducing" in capsys.readouterr().err


def test_inducing_help_states_the_defaults():
    """The parser's help names the solver defaults literally (it is built without importing the model)."""
    from mocap_gpdm.cli import build_parser
    from mocap_gpdm.model.gpdm import DEFAULT_INDUCING, SPARSE_ABOVE

    train = build_parser()._subparsers._group_actions[0].choices["train"]
    (action,) = [a for a in train._actions if "--inducing" in a.option_strings]
    assert f"exact below {SPARSE_ABOVE} training frames, {DEFAULT_INDUCING} inducing inputs" in action.help
