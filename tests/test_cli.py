"""The installed ``mocap-gpdm`` command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm import __version__
from mocap_gpdm.cli import main
from mocap_gpdm.io import sample_clip_path
from tests.conftest import installed_command


def test_help_lists_the_tool(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: mocap-gpdm" in out
    assert "dual quaternions" in out


def test_version(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert __version__ in capsys.readouterr().out


def test_unknown_option_is_a_clear_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--no-such-option"])
    assert exc.value.code == 2
    assert "unrecognized arguments" in capsys.readouterr().err


def test_console_script_is_installed():
    exe = installed_command("mocap-gpdm")
    result = subprocess.run([exe, "--help"], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert "usage: mocap-gpdm" in result.stdout


def test_module_entry_point():
    result = subprocess.run([sys.executable, "-m", "mocap_gpdm.cli", "--version"], capture_output=True, text=True)
    assert result.returncode == 0 and __version__ in result.stdout


SAMPLE = sample_clip_path()


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    code = main(["train", str(SAMPLE), "--every", "4", "--holdout", "0.2", "--iters", "60", "--out", str(out)])
    assert code == 0
    return out


def test_train_writes_model_recording_and_report(trained):
    import json

    report = json.loads((trained / "report.json").read_text())
    for key in (
        "latent",
        "kernel",
        "n_frames",
        "n_dims",
        "iterations",
        "seconds",
        "objective",
        "reconstruction_rmse",
        "forecast_rmse",
    ):
        assert key in report, key
    assert report["latent"] == "se3" and report["n_frames"] == 96
    from rerun.chunk import RrdReader

    paths = {c.entity_path for c in RrdReader(str(trained / "recording.rrd")).stream().to_chunks()}
    assert {
        "/world/observed/joints",
        "/world/reconstructed",  # its annotation context: the skeleton
        "/world/reconstructed/capsules",
        "/world/forecast/joints",
        "/train/objective",
    } <= paths


def test_predict_writes_bvh_and_recording(trained, tmp_path, capsys):
    from mocap_gpdm.io import load_clip

    code = main(
        [
            "predict",
            str(trained / "model.npz"),
            "--frames",
            "12",
            "--bvh",
            str(tmp_path / "p.bvh"),
            "--rrd",
            str(tmp_path / "p.rrd"),
        ]
    )
    assert code == 0
    clip = load_clip(tmp_path / "p.bvh")
    assert clip.n_frames == 12
    assert clip.frame_time == pytest.approx(4 / 60)
    assert "predicted 12 frames" in capsys.readouterr().out


def test_long_predictions_keep_bvh_angles_in_range(trained, tmp_path):
    """A prediction that turns and turns is written with angles in (-180°, 180°], as files have them."""
    from mocap_gpdm.io import load_clip
    from mocap_gpdm.kinematics import joint_positions

    assert main(["predict", str(trained / "model.npz"), "--frames", "400", "--bvh", str(tmp_path / "p.bvh")]) == 0
    clip = load_clip(tmp_path / "p.bvh")
    sk = clip.skeleton
    rot = [c for j in range(sk.n_joints) for c in sk.channel_columns(j, "rotation")]
    assert np.all((clip.values[:, rot] > -180.0) & (clip.values[:, rot] <= 180.0))
    assert np.all(np.isfinite(joint_positions(clip)))


def test_predict_from_another_clip_writes_bvh_npz_and_recording(trained, tmp_path, capsys):
    from mocap_gpdm.io import load_clip

    paths = {k: tmp_path / f"f.{k}" for k in ("bvh", "npz", "rrd")}
    argv = ["predict", str(trained / "model.npz"), "--from", str(SAMPLE), "--start", "420", "--frames", "10"]
    assert main(argv + [x for k, p in paths.items() for x in (f"--{k}", str(p))]) == 0
    out = capsys.readouterr().out
    assert "predicted 10 frames of sample_walk.bvh from frame 420 at 15 Hz" in out
    assert "nearest neighbour" in out and "mm" in out  # the clip has the frames: errors next to baselines
    clip = load_clip(paths["bvh"])
    sample = load_clip(SAMPLE)
    assert clip.n_frames == 10 and clip.frame_time == pytest.approx(4 / 60)
    assert clip.skeleton.joint_names == sample.skeleton.joint_names  # the model's skeleton
    with np.load(paths["npz"], allow_pickle=False) as f:
        assert f["positions"].shape == (1, 10, sample.skeleton.n_joints, 3)
        assert int(f["start"]) == 420 and float(f["frame_time"]) == pytest.approx(4 / 60)
        assert list(f["joint_names"]) == list(sample.skeleton.joint_names)
        from mocap_gpdm.kinematics import joint_positions

        metres = joint_positions(clip) * clip.skeleton.metres_per_unit
        np.testing.assert_allclose(f["positions"][0], metres, atol=1e-9)
    assert paths["rrd"].stat().st_size > 0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--from", str(SAMPLE), "--start", "4"], "no room for the context"),
        (["--from", str(SAMPLE), "--start", "100000"], "give a start from 16 to 480"),
        (["--from", str(SAMPLE)], "--start K"),
        (["--start", "40"], "go with --from"),
        (["--from", "no_such_clip.bvh", "--start", "40"], "no such file"),
    ],
)
def test_predict_from_bad_input_is_one_line_with_exit_code_2(trained, extra, message, capsys):
    code = main(["predict", str(trained / "model.npz"), "--frames", "5", *extra])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1


def test_predict_from_a_clip_of_another_skeleton_is_refused(trained, capsys):
    from mocap_gpdm.io import demo_clip_path

    code = main(["predict", str(trained / "model.npz"), "--frames", "5", "--from", str(demo_clip_path()),
                 "--start", "40"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "not the skeleton of the model: joint names differ" in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "no_such_file.bvh"], "no such file"),
        (["train", str(SAMPLE), "--holdout", "1.5"], "holdout"),
        (["train", str(SAMPLE), "--kernel", "rbf"], "works on"),
        (["predict", "no_such_model.npz", "--frames", "3"], "no such file"),
        (["predict", str(SAMPLE), "--frames", "3"], "not a mocap_gpdm model file"),
    ],
)
def test_bad_input_is_one_line_with_exit_code_2(argv, message, capsys, tmp_path):
    code = main(argv + (["--out", str(tmp_path / "o")] if argv[0] == "train" else []))
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1


def test_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["train", str(SAMPLE), "--iters", "2", "--out", str(blocker / "sub")]) == 2
    assert "cannot create the output folder" in capsys.readouterr().err


def test_paper_kernel_reports_its_smallest_eigenvalue(tmp_path):
    import json

    out = tmp_path / "mag"
    assert main(["train", str(SAMPLE), "--every", "6", "--kernel", "mag", "--iters", "20", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert "observation_kernel_min_eig" in report and "observation_jitter" in report


def test_demo_trains_on_the_bundled_clip(tmp_path, capsys):
    assert main(["demo", "--iters", "25", "--out", str(tmp_path / "demo")]) == 0
    out = capsys.readouterr().out
    assert f"rerun {tmp_path / 'demo' / 'recording.rrd'}" in out
    assert {p.name for p in (tmp_path / "demo").iterdir()} == {"model.npz", "recording.rrd", "report.json"}


def test_view_a_clip_a_model_and_a_mesh(trained, tmp_path, capsys):
    assert main(["view", str(SAMPLE), "--rrd", str(tmp_path / "clip.rrd"), "--glb", str(tmp_path / "walk.glb")]) == 0
    assert "480 frames of 22 joints at 60 Hz" in capsys.readouterr().out
    assert (tmp_path / "clip.rrd").stat().st_size > 0 and (tmp_path / "walk.glb").read_bytes()[:4] == b"glTF"
    assert main(["view", str(trained / "model.npz"), "--rrd", str(tmp_path / "model.rrd")]) == 0
    assert "a se3 model of 96 frames" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["view", "x.bvh"], "nothing to write"),
        (["view", "no_such.bvh", "--rrd", "o.rrd"], "no such file"),
        (["view", str(SAMPLE), "--glb", "o.glb", "--frame", "9999"], "frame"),
        (["convert", "no_such_folder", "--to", "mcap", "--out", "o"], "no such file or folder"),
        (["convert", str(SAMPLE), "--to", "mcap", "--out", "o", "--jobs", "0"], "--jobs"),
        (["demo", "--iters", "0"], "--iters"),
        (["demo", "--tol", "0"], "--tol: expected a relative decrease between 0 and 1"),
        (["demo", "--tol", "nan"], "--tol: expected a relative decrease"),
    ],
)
def test_more_bad_input(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_convert_reports_failures_and_exits_1(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    (src / "good.bvh").write_bytes(SAMPLE.read_bytes())
    (src / "bad.bvh").write_text("HIERARCHY\n")
    assert main(["convert", str(src), "--to", "mcap", "--out", str(tmp_path / "out"), "--jobs", "1"]) == 1
    captured = capsys.readouterr()
    assert "2 file(s) to mcap" in captured.out and "1 written, 0 up to date, 1 failed" in captured.out
    assert "failed: " in captured.err and "bad.bvh" in captured.err
    assert main(["convert", str(src / "good.bvh"), "--to", "mcap", "--out", str(tmp_path / "out")]) == 0
    assert "0 written, 1 up to date" in capsys.readouterr().out


def test_convert_and_predict_write_bvh_in_metres(trained, tmp_path, capsys):
    from mocap_gpdm.io import read_bvh

    assert main(["convert", str(SAMPLE), "--to", "bvh", "--unit", "m", "--out", str(tmp_path / "m")]) == 0
    assert read_bvh(tmp_path / "m" / "sample_walk.bvh").skeleton.length_unit == "m"
    assert main(["convert", str(SAMPLE), "--to", "mcap", "--unit", "m", "--out", str(tmp_path / "x")]) == 2
    assert "--unit: a length unit is for --to bvh, not --to mcap" in capsys.readouterr().err
    out = tmp_path / "next.bvh"
    assert main(["predict", str(trained / "model.npz"), "--frames", "5", "--bvh", str(out), "--unit", "cm"]) == 0
    assert read_bvh(out).skeleton.length_unit == "cm"
    assert main(["predict", str(trained / "model.npz"), "--frames", "5", "--unit", "cm"]) == 2
    assert "--unit is the length unit of --bvh FILE" in capsys.readouterr().err


def test_rerun_verifies_every_recording_the_cli_writes(trained, tmp_path, rerun_command):
    files = [trained / "recording.rrd", tmp_path / "p.rrd", tmp_path / "clip.rrd", tmp_path / "model.rrd"]
    assert main(["predict", str(trained / "model.npz"), "--frames", "5", "--rrd", str(files[1])]) == 0
    assert main(["view", str(SAMPLE), "--rrd", str(files[2])]) == 0
    assert main(["view", str(trained / "model.npz"), "--rrd", str(files[3])]) == 0
    assert main(["convert", str(SAMPLE), "--to", "rrd", "--out", str(tmp_path / "conv")]) == 0
    files.append(tmp_path / "conv" / "sample_walk.rrd")
    proc = subprocess.run(
        [rerun_command, "rrd", "verify", *map(str, files)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize("bug", [TypeError("unsupported operand"), ValueError("operands could not be broadcast")])
def test_a_bug_is_an_internal_error_with_its_traceback(monkeypatch, capsys, tmp_path, bug):
    """Only validation (InputError) is the user's mistake; a numpy ValueError inside is a bug."""
    import mocap_gpdm.viz as viz

    def broken(*args, **kwargs):
        raise bug

    monkeypatch.setattr(viz, "write_recording", broken)
    assert main(["view", str(SAMPLE), "--rrd", str(tmp_path / "x.rrd")]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and str(bug) in err
    assert f"internal error ({type(bug).__name__}): this is a bug in mocap_gpdm" in err


def test_validation_errors_are_input_errors():
    from mocap_gpdm import InputError
    from mocap_gpdm.geometry import quaternion_product
    from mocap_gpdm.io import MocapFormatError
    from mocap_gpdm.model.persistence import ModelFileError

    assert issubclass(MocapFormatError, InputError) and issubclass(ModelFileError, InputError)
    assert issubclass(InputError, ValueError)  # callers catching ValueError keep working
    with pytest.raises(InputError):
        quaternion_product(np.zeros(3), np.zeros(4))


def test_the_parser_knows_the_training_default_order():
    from mocap_gpdm.cli import DEFAULT_ORDER
    from mocap_gpdm.training import DEFAULT_ORDER as TRAINING_ORDER

    assert DEFAULT_ORDER == TRAINING_ORDER


# --- predict --samples -------------------------------------------------------------------------------------


def _without_sampling_scales(model: Path, out: Path) -> Path:
    """A copy of a model file whose report has no fitted sampling scales (as if trained without --holdout)."""
    import json

    with np.load(model, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["meta"]))
    del meta["extra"]["report"]["sampling"]
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(out, **arrays)
    return out


def _positions(path):
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def test_predict_samples_writes_every_sample_reproducibly(trained, tmp_path, capsys):
    from mocap_gpdm.io import load_clip
    from mocap_gpdm.kinematics import joint_positions

    model = str(trained / "model.npz")
    argv = ["predict", model, "--from", str(SAMPLE), "--start", "420", "--frames", "8", "--samples", "6"]
    paths = {name: tmp_path / f"{name}.npz" for name in ("a", "b", "c")}
    assert main(argv + ["--seed", "3", "--npz", str(paths["a"]), "--bvh", str(tmp_path / "m.bvh")]) == 0
    out = capsys.readouterr().out
    assert "6 sampled forecasts (seed 3) with s² = " in out and "fitted by train on the held-out tails" in out
    assert main(argv + ["--seed", "3", "--npz", str(paths["b"])]) == 0
    assert main(argv + ["--seed", "4", "--npz", str(paths["c"])]) == 0
    a, b, c = (_positions(p) for p in paths.values())
    J = load_clip(SAMPLE).skeleton.n_joints
    assert a["positions"].shape == (6, 8, J, 3) and a["mean_positions"].shape == (1, 8, J, 3)
    np.testing.assert_array_equal(a["positions"], b["positions"])  # same seed, same samples
    assert not np.allclose(a["positions"], c["positions"])
    assert np.all(np.isfinite(a["positions"])) and np.ptp(a["positions"], axis=0).max() > 0  # they differ
    assert int(a["start"]) == 420 and float(a["frame_time"]) == pytest.approx(4 / 60) and int(a["seed"]) == 3
    from mocap_gpdm.training import load_trained, sampling_scales_of

    fitted = sampling_scales_of(load_trained(trained / "model.npz")[2])
    assert float(a["variance_scale"]) == fitted.variance_scale
    kappa = fitted.observation_noise  # with per_context, c² is κ times the context's misfit
    c2 = kappa * float(a["context_misfit"]) if fitted.per_context else kappa
    assert float(a["observation_noise"]) == pytest.approx(c2, rel=1e-12)
    assert "fitted by train" in str(a["scales"])
    # --bvh still holds the forecast, which is mean_positions
    clip = load_clip(tmp_path / "m.bvh")
    np.testing.assert_allclose(a["mean_positions"][0], joint_positions(clip) * clip.skeleton.metres_per_unit,
                               atol=1e-9)  # fmt: skip


def test_predict_after_training_without_and_with_samples(trained, tmp_path, capsys):
    model = str(trained / "model.npz")
    assert main(["predict", model, "--frames", "7", "--npz", str(tmp_path / "m.npz")]) == 0
    assert "sampled" not in capsys.readouterr().out
    mean = _positions(tmp_path / "m.npz")
    assert mean["positions"].shape[:2] == (1, 7) and int(mean["start"]) == -1 and "seed" not in mean
    np.testing.assert_array_equal(mean["positions"], mean["mean_positions"])
    assert main(["predict", model, "--frames", "7", "--samples", "4", "--npz", str(tmp_path / "s.npz")]) == 0
    sampled = _positions(tmp_path / "s.npz")
    assert sampled["positions"].shape == (4, *mean["positions"].shape[1:]) and int(sampled["seed"]) == 0
    np.testing.assert_allclose(sampled["mean_positions"], mean["positions"])  # the same forecast


def test_predict_samples_scales_come_from_the_model_file_or_the_flags(trained, tmp_path, capsys):
    bare = _without_sampling_scales(trained / "model.npz", tmp_path / "bare.npz")
    argv = ["--frames", "5", "--samples", "3", "--npz", str(tmp_path / "s.npz")]
    assert main(["predict", str(bare), *argv]) == 0
    out = capsys.readouterr().out
    assert "with s² = 1, c² = 0, the model's own scales: this model file has none fitted" in out
    assert "spread the samples badly" in out and "--holdout" in out
    s = _positions(tmp_path / "s.npz")
    assert float(s["variance_scale"]) == 1.0 and float(s["observation_noise"]) == 0.0
    assert main(["predict", str(trained / "model.npz"), *argv, "--variance-scale", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "s² = 0.5, c² = " in out and "--variance-scale given, the other fitted by train" in out
    assert main(["predict", str(bare), *argv, "--variance-scale", "0", "--pose-noise", "2"]) == 0
    assert "s² = 0, c² = 2, given with --variance-scale and --pose-noise" in capsys.readouterr().out
    s = _positions(tmp_path / "s.npz")
    assert float(s["variance_scale"]) == 0.0 and float(s["observation_noise"]) == 2.0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--samples", "0"], "--samples: expected a positive number of sampled forecasts, got 0"),
        (["--samples", "-3"], "--samples: expected a positive number"),
        (["--samples", "1001"], "--samples: at most 1000 sampled forecasts, got 1001"),
        (["--samples", "1000", "--frames", "501"], "sampled frames, more than the 500000"),
        (["--seed", "2"], "--seed goes with --samples S"),
        (["--variance-scale", "1", "--pose-noise", "1"], "--variance-scale and --pose-noise go with --samples"),
        (["--samples", "2", "--variance-scale", "-1"], "--variance-scale: expected a non-negative number"),
        (["--samples", "2", "--pose-noise", "nan"], "--pose-noise: expected a non-negative number, got nan"),
    ],
)
def test_predict_samples_bad_input_is_one_line_with_exit_code_2(trained, extra, message, capsys, tmp_path):
    frames = [] if "--frames" in extra else ["--frames", "5"]
    code = main(["predict", str(trained / "model.npz"), *frames, *extra, "--npz", str(tmp_path / "x.npz")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "x.npz").exists()


def test_predict_samples_recording_draws_bounded_sizes(trained, tmp_path, capsys, rerun_command):
    """The band's half sizes stay within a fraction of the skeleton's size, the latent ones of the
    trajectory's extent, every radius too, and the labels say where they were capped."""
    from tests.viz.conftest import read_rrd

    rrd = tmp_path / "s.rrd"
    argv = ["predict", str(trained / "model.npz"), "--from", str(SAMPLE), "--start", "420", "--frames", "12",
            "--samples", "20", "--variance-scale", "1", "--pose-noise", "30", "--rrd", str(rrd)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    data = read_rrd(rrd)
    joints = np.array([r for r in data["/world/predicted/joints"]["Points3D:positions"] if r and len(r) > 1])
    assert joints.shape[0] == 12
    size = np.median(np.ptp(joints, axis=1).max(axis=-1))  # the skeleton's size, m
    band = data["/world/samples/band"]
    half = np.array([r for r in band["Ellipsoids3D:half_sizes"] if r is not None])
    assert half.shape == (12, joints.shape[1], 3)
    assert np.all(half <= 0.1 * size * (1 + 1e-4))
    labels = [r[0] for r in data["/world/samples/band_label"]["Points3D:labels"] if r]
    assert len(labels) == 12 and all(label.startswith("largest joint 2σ") for label in labels)
    capped = np.isclose(half.max(axis=(1, 2)), 0.1 * size, rtol=1e-3)
    assert capped.any(), "these scales should outgrow the cap"
    assert [("capped at" in label) for label in labels] == list(capped)
    strips = data["/latent/trajectory"]["LineStrips3D:strips"][0]
    extent = np.max(np.ptp(np.concatenate([np.asarray(s) for s in strips]), axis=0))
    spread = np.array([r for r in data["/latent/spread"]["Ellipsoids3D:half_sizes"] if r is not None])[:, 0]
    assert spread.shape == (12, 3) and np.all(spread <= 0.1 * extent * (1 + 1e-4))
    latent_labels = [r[0] for r in data["/latent/spread_label"]["Points3D:labels"] if r]  # clipped frames only
    clipped = np.isclose(spread.max(axis=1), 0.1 * extent, rtol=1e-3)
    assert clipped.any() and len(latent_labels) == int(clipped.sum())
    assert all(label.startswith("2σ = ") and "clipped to" in label for label in latent_labels)
    for entity, columns in data.items():  # every drawn radius is small next to what it belongs to
        bound = 0.05 * (extent if entity.startswith("/latent") else size)
        for name, rows in columns.items():
            if name.endswith(":radii") or name.endswith(":line_radii"):
                values = [v for r in rows if r for v in (r if isinstance(r, list) else [r])]
                assert all(v <= bound for v in values), (entity, name, max(values), bound)
    text = data["/settings"]["TextDocument:text"][0][0]
    assert "20 samples" in text and "capped on" in text and "s² = 1, c² = 30" in text
    proc = subprocess.run([rerun_command, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_parsers_choices_are_the_registries_and_building_it_stays_light():
    import subprocess
    import sys

    from mocap_gpdm import cli_names
    from mocap_gpdm.convert import FORMATS
    from mocap_gpdm.io.bvh import BVH_UNITS
    from mocap_gpdm.model.kernels import KERNEL_NAMES
    from mocap_gpdm.model.latent import LATENT_NAMES

    assert (cli_names.LATENT_NAMES, cli_names.KERNEL_NAMES, cli_names.CONVERT_FORMATS, cli_names.BVH_UNITS) == (
        LATENT_NAMES, KERNEL_NAMES, FORMATS, BVH_UNITS,
    )  # fmt: skip
    heavy = "('scipy.optimize', 'pyarrow', 'rerun', 'mocap_gpdm.model')"
    code = ("import sys; from mocap_gpdm.cli import build_parser; build_parser(); "
            f"print(sorted(m for m in {heavy} if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"  # --help and every error of the arguments answer at once
