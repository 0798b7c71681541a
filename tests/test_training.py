"""Training on clips: the report's forecast rows, several clips, checkpoints, marker clips, model-file limits."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from mocap_gpdm.errors import InputError
from mocap_gpdm.io import load_clip, sample_clip_path
from mocap_gpdm.model.persistence import ModelFileError
from mocap_gpdm.predictions import BASELINES
from mocap_gpdm.training import (
    HORIZONS,
    estimate_fit_seconds,
    evaluate_fit,
    fit_gpdm,
    load_checkpoint,
    make_gpdm,
    prepare_training,
    result_from_model_file,
    save_checkpoint,
    save_training,
    train_on_clips,
)


@pytest.fixture(scope="module")
def two_clips():
    """The sample walk cut into two clips of one skeleton (frames 0-239 and 240-479)."""
    clip = load_clip(sample_clip_path())
    return [clip.subsample(1, 0, 240), clip.subsample(1, 240)]


@pytest.fixture(scope="module")
def two_clip_result(two_clips):
    return train_on_clips(two_clips, latent="euclidean", every=2, holdout=0.25, iters=40)


def test_every_clip_gets_forecast_rows_at_the_horizons(two_clip_result):
    report = two_clip_result.report
    assert list(report)[:3] == ["forecast_mpjpe_mm", "forecast_best", "forecast"]  # the forecast leads
    rows = report["forecast"]
    assert report["clips"] == ["sample_walk.bvh #1", "sample_walk.bvh #2"]  # one file, two clips
    assert [r["clip"] for r in rows if r["whole"]] == report["clips"]
    assert set(report["forecast_best"]) == set(report["clips"])
    frame_time = 2 / 60
    n_ahead = 30  # 120 thinned frames per clip, the last quarter held out
    expected = sorted({round(h / frame_time) for h in HORIZONS if round(h / frame_time) <= n_ahead} | {n_ahead})
    assert [r["frames"] for r in rows] == expected * 2  # both clips, each at every horizon that fits
    for r in rows:
        assert set(r["baselines"]) == set(BASELINES)
        values = {"gpdm": r["mpjpe_mm"], **r["baselines"]}
        assert all(np.isfinite(v) for v in values.values())
        assert r["best"] == min(values, key=values.get)
        assert r["horizon_s"] == pytest.approx(r["frames"] * frame_time)
    whole = [r for r in rows if r["whole"]]
    assert len(whole) == 2 and all(r["frames"] == n_ahead for r in whole)
    assert report["forecast_mpjpe_mm"] == pytest.approx(np.mean([r["mpjpe_mm"] for r in whole]))
    assert report["solver"] == "exact" and report["n_clips"] == 2


def test_the_two_clips_are_forecast_from_their_own_ends(two_clip_result):
    """Clip 1's forecast differs from clip 0's: each continues its own last training state."""
    whole = [r for r in two_clip_result.report["forecast"] if r["whole"]]
    assert whole[0]["mpjpe_mm"] != whole[1]["mpjpe_mm"]
    assert whole[0]["baselines"]["freeze"] != whole[1]["baselines"]["freeze"]


def test_report_is_json_and_the_recording_forecast_is_the_first_clip(two_clip_result, tmp_path):
    paths = save_training(two_clip_result, tmp_path)
    back = json.loads(paths["report"].read_text())
    assert back["forecast"] == json.loads(json.dumps(two_clip_result.report["forecast"]))
    assert two_clip_result.forecast.n_frames == 30


def test_prepare_validates(two_clips):
    with pytest.raises(ValueError, match="every"):
        prepare_training(two_clips, every=0)
    with pytest.raises(ValueError, match="holdout"):
        prepare_training(two_clips, holdout=1.0)
    with pytest.raises(ValueError, match="need at least 4"):
        prepare_training([two_clips[0].subsample(1, 0, 6)], every=2, holdout=0.5)
    with pytest.raises(ValueError, match="no frames"):
        prepare_training([two_clips[0].subsample(1, 0, 0)])


def test_more_frames_than_a_model_file_holds_are_refused_before_training(two_clips, monkeypatch):
    from mocap_gpdm.training import fit

    monkeypatch.setattr(fit, "MAX_MODEL_FRAMES", 100)
    with pytest.raises(ValueError, match=r"480 training frames.*at most 100 .*--every 5\)"):
        prepare_training(two_clips, every=1)
    assert prepare_training(two_clips, every=5).obs.Y.shape[0] == 96
    with pytest.raises(ValueError, match="--inducing M trains more"):
        prepare_training(two_clips, every=1, inducing=0)
    assert prepare_training(two_clips, every=1, inducing=8).obs.Y.shape[0] == 480  # the sparse solver's limit
    monkeypatch.setattr(fit, "MAX_SPARSE_MODEL_FRAMES", 200)
    with pytest.raises(ValueError, match=r"the sparse GPDM trains and loads at most 200"):
        prepare_training(two_clips, every=1, inducing=8)


def test_checkpoint_round_trip_and_refusals(two_clips, tmp_path):
    data = prepare_training(two_clips[:1], every=4, holdout=0.2)
    settings = {"latent": "euclidean", "kernel": None, "seed": 0}
    model = make_gpdm("euclidean")
    saved = []
    fit_gpdm(
        data, model, iters=25, checkpoint=lambda m: saved.append(save_checkpoint(m, data, settings, tmp_path / "c.npz"))
    )
    assert len(saved) == 2  # iterations 10 and 20
    resumed = load_checkpoint(tmp_path / "c.npz", data, settings)
    assert resumed.report_.iterations == 20
    other = prepare_training(two_clips[1:], every=4, holdout=0.2)
    with pytest.raises(ModelFileError, match="other data"):
        load_checkpoint(tmp_path / "c.npz", other, settings)
    with pytest.raises(ModelFileError, match="--latent"):
        load_checkpoint(tmp_path / "c.npz", data, {**settings, "latent": "se3"})
    # a checkpoint is a model file that view reads, forecasting as many frames as were held out
    result = result_from_model_file(tmp_path / "c.npz")
    assert result.forecast.n_frames == data.held[0].n_frames
    # resuming continues the iteration count and the objective history
    again = make_gpdm("euclidean")
    fit_gpdm(data, again, iters=5, resume=resumed)
    assert again.report_.iterations == 25 and len(again.report_.history) == 25
    finished = train_on_clips(two_clips[:1], latent="euclidean", every=4, holdout=0.2, iters=5)
    save_training(finished, tmp_path / "done")
    with pytest.raises(ModelFileError, match="not a checkpoint"):
        load_checkpoint(tmp_path / "done" / "model.npz", data, settings)


def _rewrite_report(path, **changes):
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["meta"]))
    meta["extra"]["report"].update(changes)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


@pytest.mark.parametrize("frames", [10**8, -1, 2.5, "many", True])
def test_a_model_file_cannot_ask_for_an_absurd_forecast(two_clips, tmp_path, frames):
    result = train_on_clips(two_clips[:1], latent="euclidean", every=4, holdout=0.2, iters=3)
    path = save_training(result, tmp_path)["model"]
    _rewrite_report(path, forecast_frames=frames)
    with pytest.raises(ModelFileError, match="forecast_frames"):
        result_from_model_file(path)


def test_marker_clips_train_with_an_absolute_root(mocap_data):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        clip = load_clip(mocap_data / "c3d" / "Eb015pr.c3d")  # 26 markers, a 47-frame (0.94 s) gap
    with pytest.raises(ValueError, match="--max-gap"):
        prepare_training([clip], every=2, holdout=0.2)
    data = prepare_training([clip], every=2, holdout=0.2, max_gap=1.0)
    assert data.options["root"] == "absolute"
    model = make_gpdm("euclidean")
    seconds = fit_gpdm(data, model, iters=15)
    result = evaluate_fit(data, model, {"latent": "euclidean"}, seconds)
    whole = [r for r in result.report["forecast"] if r["whole"]][0]
    assert np.isfinite(whole["mpjpe_mm"]) and all(np.isfinite(v) for v in whole["baselines"].values())
    assert result.forecast.skeleton.is_marker_set


def test_the_tolerance_reaches_the_fit_and_the_report(two_clips, two_clip_result):
    assert two_clip_result.report["tolerance"] == 1e-6  # the exact solver's default
    loose = train_on_clips(two_clips, latent="euclidean", every=2, holdout=0.25, iters=40, tol=0.5)
    assert loose.report["tolerance"] == 0.5
    assert loose.report["iterations"] < two_clip_result.report["iterations"]  # stops at the first small decrease
    data = prepare_training(two_clips, every=2, holdout=0.25)
    for bad in (0.0, 1.0, -1e-3, float("nan"), True, "1e-5"):
        with pytest.raises(InputError, match="tol: expected a relative decrease"):
            fit_gpdm(data, make_gpdm("euclidean"), iters=5, tol=bad)
        with pytest.raises(InputError, match="tol: expected a relative decrease"):
            estimate_fit_seconds(data, make_gpdm("euclidean"), 5, tol=bad)
