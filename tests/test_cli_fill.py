"""``mocap-gpdm fill``: a gap in a BVH clip filled, written and reported; bad input as one-line errors."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from mocap_gpdm.cli import main
from mocap_gpdm.io import demo_clip_path, load_clip, save_bvh


@pytest.fixture(scope="module")
def walk_bvh(tmp_path_factory):
    """CMU 07_01 at 60 Hz as a BVH file."""
    path = tmp_path_factory.mktemp("fill") / "walk.bvh"
    save_bvh(load_clip(demo_clip_path()).subsample(2), path)
    return path


def test_fill_writes_the_completed_clip_and_its_report(walk_bvh, tmp_path, capsys):
    out = tmp_path / "filled.bvh"
    rrd = tmp_path / "filled.rrd"
    argv = ["fill", str(walk_bvh), "--joints", "rfemur, rtibia", "--gap", "60:75", "--iters", "300", "--out", str(out),
            "--rrd", str(rrd)]  # fmt: skip
    assert main(argv) == 0
    assert rrd.stat().st_size > 0  # the filled joints in their own colour: tests/viz/test_recording.py
    original, filled = load_clip(walk_bvh), load_clip(out)
    sk = original.skeleton
    n = 15 * sum(len(sk.channels[sk.joint_index(j)]) for j in ("rfemur", "rtibia"))
    line = capsys.readouterr().out
    assert f"filled {n} samples (rfemur, rtibia in frames 60:75 (0.25 s))" in line and str(out) in line
    report = json.loads(out.with_name("filled.bvh.report.json").read_text())
    assert report["n_filled_samples"] == len(report["samples"]) == n
    assert report["iterations"] <= 300  # --iters reaches the fit
    mask = np.zeros(original.values.shape, dtype=bool)
    for s in report["samples"]:
        j = original.skeleton.joint_index(s["joint"])
        c = original.skeleton.channel_starts[j] + original.skeleton.channels[j].index(s["channel"])
        mask[s["frame"], c] = True
        assert filled.values[s["frame"], c] == pytest.approx(s["value"], abs=1e-4)
        assert s["std"] > 0
    assert mask[60:75].sum() == n and not mask[:60].any() and not mask[75:].any()
    np.testing.assert_array_equal(filled.values[~mask], original.values[~mask])  # the file's own samples
    assert not np.allclose(filled.values[mask], original.values[mask], atol=1e-3)  # predicted, not copied


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--gap", "10:20", "--out", "{tmp}/x.txt"], "expected a .bvh, .mcap"),
        (["--gap", "10:20", "--out", "{tmp}/x.c3d"], "a C3D output is a patched copy of a C3D clip"),
        (["--out", "{tmp}/x.bvh"], "the clip has no missing samples to fill"),
        (["--joints", "rfemur", "--out", "{tmp}/x.bvh"], "missing in every frame.*--model"),
        (["--joints", "rfemur,nohand", "--gap", "10:20", "--out", "{tmp}/x.bvh"], "nohand not in the clip's skeleton"),
        (["--gap", "150:400", "--out", "{tmp}/x.bvh"], "frames 150:400 are not a range inside the clip's frames 0:158"),
        (["--gap", "20-30", "--out", "{tmp}/x.bvh"], "gap: expected A:B"),
        (["--joints", " , ", "--gap", "1:5", "--out", "{tmp}/x.bvh"], "comma-separated joint names"),
    ],
)
def test_bad_input_is_one_line_with_exit_code_2(walk_bvh, tmp_path, capsys, args, message):
    argv = ["fill", str(walk_bvh), *[a.format(tmp=tmp_path) for a in args]]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mocap-gpdm fill: error:") and "\n" not in err
    assert re.search(message, err), err
    assert not list(tmp_path.glob("x.*"))


def test_a_missing_clip_is_named(tmp_path, capsys):
    assert main(["fill", str(tmp_path / "none.bvh"), "--gap", "1:3", "--out", str(tmp_path / "o.bvh")]) == 2
    assert "none.bvh: no such file" in capsys.readouterr().err


def test_a_c3d_with_missing_markers_is_filled_in_a_patched_copy(tmp_path, capsys):
    import ezc3d

    from .io.test_c3d_patch import write_c3d

    t = np.arange(90) / 60.0
    xyz = 100.0 * np.stack([np.cos(2 * t + k)[:, None] * np.array([1.0, 0.5, 0.2]) + k for k in range(5)], axis=1)
    truth = xyz.copy()
    xyz[30:36, 1] = np.nan  # 0.1 s of one marker
    src, out = tmp_path / "gappy.c3d", tmp_path / "filled.c3d"
    write_c3d(src, xyz)
    assert main(["fill", str(src), "--out", str(out)]) == 0
    assert "18 missing (NaN) samples" in capsys.readouterr().out
    before, after = load_clip(src), load_clip(out)
    gap = np.isnan(before.values)
    assert not np.isnan(after.values).any()
    assert np.array_equal(after.values[~gap], before.values[~gap])  # present samples bit for bit
    err = np.abs(after.values[gap] - truth.reshape(90, 15)[gap])
    assert err.max() < 10.0  # mm, on a 100 mm circle: the motion is known from the other markers
    points = ezc3d.c3d(str(out))["data"]["points"][:3]
    np.testing.assert_allclose(np.transpose(points, (2, 1, 0)).reshape(90, 15), after.values, atol=1e-4)
    report = json.loads((tmp_path / "filled.c3d.report.json").read_text())
    assert report["nan_samples_filled"] == 18 and {s["joint"] for s in report["samples"]} == {"M1"}
    assert all(s["std"] is not None and s["std"] > 0 for s in report["samples"])


@pytest.fixture(scope="module")
def walk_model(walk_bvh, tmp_path_factory):
    """A model file that ``train`` wrote for the first 100 frames of the walk at 30 Hz."""
    folder = tmp_path_factory.mktemp("fill_model")
    first = folder / "first.bvh"
    save_bvh(load_clip(walk_bvh).subsample(1, 0, 100), first)
    assert main(["train", str(first), "--every", "2", "--iters", "300", "--out", str(folder / "run")]) == 0
    return folder / "run" / "model.npz"


def test_fill_with_a_model_fills_a_joint_lost_in_every_frame(walk_bvh, walk_model, tmp_path, capsys):
    capsys.readouterr()
    out = tmp_path / "feet.bvh"
    assert main(["fill", str(walk_bvh), "--model", str(walk_model), "--joints", "rfoot", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert f"with the model {walk_model} (se3, exact solver)" in lines[0]
    assert "the model reproduces the clip's observed joints to" in lines[1]
    original, filled = load_clip(walk_bvh), load_clip(out)
    report = json.loads(out.with_name("feet.bvh.report.json").read_text())
    j = original.skeleton.joint_index("rfoot")
    cols = original.skeleton.channel_starts[j] + np.arange(len(original.skeleton.channels[j]))
    assert report["model"] == str(walk_model) and report["n_filled_samples"] == original.n_frames * cols.size
    keep = np.ones(original.values.shape[1], dtype=bool)
    keep[cols] = False
    np.testing.assert_array_equal(filled.values[:, keep], original.values[:, keep])
    assert np.all(np.isfinite(filled.values[:, cols]))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--model", "{tmp}/none.npz"], "--model .*none.npz: no such file"),
        (["--model", "{model}", "--latent", "so3"], "--latent: nothing is trained with --model"),
        (["--model", "{model}", "--seed", "3"], "--seed: nothing is trained with --model"),
    ],
)
def test_bad_model_options_are_one_line_errors(walk_bvh, walk_model, tmp_path, capsys, args, message):
    argv = ["fill", str(walk_bvh), "--joints", "rfoot", "--out", str(tmp_path / "x.bvh"),
            *[a.format(tmp=tmp_path, model=walk_model) for a in args]]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mocap-gpdm fill: error:") and "\n" not in err
    assert re.search(message, err), err
