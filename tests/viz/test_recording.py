"""Recordings read back: entity paths, frame counts and values; ``rerun rrd verify`` accepts them."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm.io import Clip, load_clip
from mocap_gpdm.kinematics import joint_positions
from mocap_gpdm.predictions import mpjpe_per_frame
from mocap_gpdm.presentation import clip_scene, clipped_radii, forecast_scene, latent_frames, model_text
from mocap_gpdm.training import forecast_from_clip, result_from_model_file, save_training, train_on_clips
from mocap_gpdm.viz import write_recording
from mocap_gpdm.viz.blueprint import MODEL_CENTRE, OBSERVED_CENTRE

ROOT = Path(__file__).resolve().parents[2]

SAMPLE = ROOT / "data" / "sample_walk.bvh"


@pytest.fixture(scope="module")
def clip():
    return load_clip(SAMPLE).subsample(2, 0, 200)


@pytest.fixture(scope="module")
def result(clip):
    return train_on_clips([clip], latent="se3", holdout=0.2, iters=60)


def test_clip_recording_holds_the_skeleton_in_metres(clip, tmp_path, rrd_reader):
    path = write_recording(tmp_path / "clip.rrd", clip_scene(clip))
    data = rrd_reader(path)
    parts = ("joints", "capsules")
    assert {"/world", "/settings", *(f"/world/observed/{p}" for p in parts)} <= set(data)
    assert "/world/observed/bones" not in data  # the annotation context's connections draw them
    joints = data["/world/observed/joints"]["Points3D:positions"]
    joints = [rows for rows in joints if rows is not None and len(rows) > 1]
    assert len(joints) == clip.n_frames
    expected = joint_positions(clip) * clip.skeleton.metres_per_unit
    np.testing.assert_allclose(np.array(joints), expected, rtol=1e-6, atol=1e-6)  # float32 in the file
    # the skeleton, logged once: keypoints named after the joints, connected by the bones
    (context,) = [r for r in data["/world/observed"]["AnnotationContext:context"] if r is not None]
    (description,) = [c["class_description"] for c in context[0]]
    assert [k["label"] for k in description["keypoint_annotations"]] == list(clip.skeleton.joint_names)
    connections = {(c["keypoint0"], c["keypoint1"]) for c in description["keypoint_connections"]}
    assert connections == {(int(p), j) for j, p in enumerate(clip.skeleton.parents) if p >= 0}
    keypoints = [r for r in data["/world/observed/joints"]["Points3D:keypoint_ids"] if r is not None]
    assert [list(k) for k in keypoints] == [list(range(clip.skeleton.n_joints))]  # static: once
    from rerun.chunk import RrdReader

    (props,) = [
        c.to_record_batch().to_pylist()[0]
        for c in RrdReader(str(path)).stream().to_chunks()
        if str(c.entity_path) == "/__properties/clip"
    ]  # the clip's metadata as recording properties
    assert props["frames"] == [clip.n_frames] and props["file"][0].endswith("sample_walk.bvh")
    assert data["/__properties"]["RecordingInfo:name"] == [["sample_walk.bvh"]]
    assert data["/world"]["ViewCoordinates:xyz"]  # the file's up axis, static
    assert "frames" in data["/settings"]["TextDocument:text"][0][0]


def test_highlighted_joints_and_their_bones_get_their_own_colour(clip, tmp_path, rrd_reader):
    """What ``fill --rrd`` draws: the filled joints of every frame (and the bones to them) in FILLED."""
    from mocap_gpdm.presentation import FILLED, OBSERVED

    mark = np.zeros((clip.n_frames, clip.skeleton.n_joints), dtype=bool)
    mark[10:20, 3] = True
    data = rrd_reader(write_recording(tmp_path / "filled.rrd", clip_scene(clip, "filled", highlight=mark)))
    colors = [np.asarray(r) for r in data["/world/filled/joints"]["Points3D:colors"] if r is not None and len(r) > 1]
    assert len(colors) == clip.n_frames
    rgb = np.array(colors)  # (frames, joints) packed RGBA
    packed = {tuple(c): (c[0] << 24) | (c[1] << 16) | (c[2] << 8) | 255 for c in (FILLED, OBSERVED)}
    assert np.all(rgb[10:20, 3] == packed[FILLED]) and np.all(rgb[~mark] == packed[OBSERVED])
    bone_colors = [np.asarray(r) for r in data["/world/filled/bones"]["LineStrips3D:colors"] if r is not None]
    child = list(np.flatnonzero(clip.skeleton.parents >= 0)).index(3)  # the bone ending at joint 3
    assert np.all(np.array(bone_colors)[10:20, child] == packed[FILLED])
    with pytest.raises(ValueError, match="one flag per frame and joint"):
        clip_scene(clip, highlight=mark[:, :2])


def test_model_recording_has_every_part(result, tmp_path, rrd_reader):
    path = write_recording(tmp_path / "model.rrd", result.scene())
    data = rrd_reader(path)
    n_train, n_ahead = result.reconstructed.n_frames, result.forecast.n_frames
    for entity in (
        "/world/observed/joints", "/world/reconstructed/joints", "/world/forecast/joints", "/latent/trajectory",
        "/latent/prediction", "/latent/pose", "/latent/uncertainty/translation", "/latent/uncertainty/rotation",
        "/metrics/mpjpe_mm/reconstruction", "/metrics/mpjpe_mm/forecast", "/train/objective", "/settings",
        f"/{OBSERVED_CENTRE}", f"/{MODEL_CENTRE}",
    ):  # fmt: skip
        assert entity in data, entity

    def rows(entity, column):
        return [r for r in data[entity][column] if r is not None and len(r) > 1]

    assert len(rows("/world/observed/joints", "Points3D:positions")) == n_train + n_ahead
    assert len(rows("/world/reconstructed/joints", "Points3D:positions")) == n_train
    forecast = np.array(rows("/world/forecast/joints", "Points3D:positions"))
    expected = joint_positions(result.forecast) * result.forecast.skeleton.metres_per_unit
    np.testing.assert_allclose(forecast, expected, rtol=1e-6, atol=1e-6)
    pose = rows("/latent/pose", "Arrows3D:vectors")
    assert len(pose) == n_train + n_ahead and all(len(r) == 3 for r in pose)
    # the pose axes are rotated unit axes of the learned rotations, 0.15 long
    np.testing.assert_allclose(np.linalg.norm(np.array(pose), axis=-1), 0.15, rtol=1e-6)
    assert len(rows("/latent/uncertainty/rotation", "Points3D:positions")) == n_train + n_ahead
    objective = [v for r in data["/train/objective"]["Scalars:scalars"] if r is not None for v in r]
    np.testing.assert_allclose(objective, result.model.report_.history)
    # the model's centre: of the reconstruction, then of the forecast, one point per frame
    centres = [r for r in data[f"/{MODEL_CENTRE}"]["Points3D:positions"] if r is not None and len(r) == 1]
    centres = np.array(centres)[:, 0]
    assert centres.shape == (n_train + n_ahead, 3)
    np.testing.assert_allclose(centres[n_train:], expected.mean(axis=1), rtol=1e-5, atol=1e-5)


def test_per_frame_errors_are_mpjpe(result, tmp_path, rrd_reader):
    data = rrd_reader(write_recording(tmp_path / "model.rrd", result.scene()))
    n_train, n_ahead = result.reconstructed.n_frames, result.forecast.n_frames
    errors = [v for r in data["/metrics/mpjpe_mm/forecast"]["Scalars:scalars"] if r is not None for v in r]
    np.testing.assert_allclose(errors, mpjpe_per_frame(result.forecast, result.heldout_clips[0]), rtol=1e-6)
    recon = [v for r in data["/metrics/mpjpe_mm/reconstruction"]["Scalars:scalars"] if r is not None for v in r]
    np.testing.assert_allclose(recon, mpjpe_per_frame(result.reconstructed, result.train_clips[0]), rtol=1e-6)
    assert len(errors) == n_ahead and len(recon) == n_train


def test_forecast_errors_match_the_report(result, tmp_path, rrd_reader):
    """The mean of the plotted forecast MPJPE is the report's error of the whole forecast (``report["forecast"]``)."""
    data = rrd_reader(write_recording(tmp_path / "model.rrd", result.scene()))
    errors = [v for r in data["/metrics/mpjpe_mm/forecast"]["Scalars:scalars"] if r is not None for v in r]
    n_ahead = result.forecast.n_frames
    assert len(errors) == n_ahead
    rows = [r for r in result.report.get("forecast", []) if r["frames"] == n_ahead]
    assert rows, f"report['forecast'] has no row over the whole forecast ({n_ahead} frames)"
    assert np.mean(errors) == pytest.approx(rows[0]["mpjpe_mm"], rel=1e-6)


def test_the_reconstruction_disappears_when_the_forecast_starts(result, tmp_path, rrd_rows):
    """Latest-at at the first forecast frame finds a recursive clear of ``world/reconstructed``, newer than its data."""
    rows = rrd_rows(write_recording(tmp_path / "model.rrd", result.scene()))
    n_train = result.reconstructed.n_frames
    clears = [f for f, r in rows["/world/reconstructed"] if r.get("Clear:is_recursive") == [True]]
    assert clears == [n_train]
    for part in ("joints", "capsules"):
        frames = [f for f, r in rows[f"/world/reconstructed/{part}"] if f is not None]
        assert frames and max(frames) == n_train - 1, part
    assert min(f for f, _ in rows["/world/forecast/joints"] if f is not None) == n_train


def test_latent_uncertainty_is_drawn_bounded(result, tmp_path, rrd_reader):
    """The drawn 2σ balls are at most 0.1 of the trajectory's extent; the clipped ones say so."""
    data = rrd_reader(write_recording(tmp_path / "model.rrd", result.scene()))
    entity = data["/latent/uncertainty/translation"]
    half = np.array([r for r in entity["Ellipsoids3D:half_sizes"] if r is not None])[:, 0]
    pos = latent_frames(result.model)[0]
    cap = 0.1 * np.max(np.ptp(pos, axis=0))
    assert half.shape == (result.reconstructed.n_frames + result.forecast.n_frames, 3)
    assert np.all(half <= cap * (1 + 1e-6))
    labels = [r for r in entity["Ellipsoids3D:labels"] if r is not None]
    assert len(labels) == len(half)
    clipped = np.array([bool(r) for r in labels])
    assert clipped.any(), "the forecast's 2σ ball should outgrow the cap"
    np.testing.assert_allclose(half[clipped, 0], cap, rtol=1e-6)
    for r in filter(None, labels):
        assert "clipped" in r[0] and float(r[0].split("=")[1].split()[0]) > cap


def test_clipped_radii():
    drawn, clipped = clipped_radii([0.1, 0.5, np.inf, np.nan], extent=2.0, max_radius=0.2)
    np.testing.assert_array_equal(drawn, [0.1, 0.4, 0.4, 0.4])
    np.testing.assert_array_equal(clipped, [False, True, True, True])
    drawn, clipped = clipped_radii([0.1, 0.5], extent=0.0)  # nothing to compare with: drawn as they are
    np.testing.assert_array_equal(drawn, [0.1, 0.5])
    assert not clipped.any()


def test_each_3d_view_follows_an_entity_of_its_own(result, clip, tmp_path, rrd_views, rrd_rows, view_query_matches):
    """The demo's layout: every skeleton view's camera tracks an entity in its own contents, present at every frame."""
    paths = save_training(result, tmp_path / "demo")  # what mocap-gpdm demo writes
    recordings = {"model": paths["recording"], "clip": write_recording(tmp_path / "clip.rrd", clip_scene(clip))}
    n_frames = {"model": result.reconstructed.n_frames + result.forecast.n_frames, "clip": clip.n_frames}
    for kind, path in recordings.items():
        views = rrd_views(path)
        rows = rrd_rows(path)
        tracked = {n: v for n, v in views.items() if v["class"] == "3D" and v["origin"].strip("/") == "world"}
        assert len(tracked) == (2 if kind == "model" else 1), views
        for name, view in tracked.items():
            entity = view.get("tracking_entity")
            assert entity, f"{kind}: view {name!r} follows nothing"
            assert view_query_matches(view["contents"], entity, view["origin"]), (name, entity, view["contents"])
            points = [(f, r.get("Points3D:positions", [])) for f, r in rows["/" + entity.strip("/")]]
            frames = [f for f, p in points if f is not None and len(p) == 1]
            assert frames == list(range(n_frames[kind])), (name, entity)
    model = rrd_views(recordings["model"])
    assert model["observed"]["tracking_entity"] == OBSERVED_CENTRE
    assert model["model: reconstruction, then forecast"]["tracking_entity"] == MODEL_CENTRE
    assert not view_query_matches(model["observed"]["contents"], MODEL_CENTRE)
    assert not view_query_matches(model["model: reconstruction, then forecast"]["contents"], OBSERVED_CENTRE)


def test_the_demo_recordings_cameras_follow_their_own_skeletons(tmp_path, rrd_views, rrd_rows, view_query_matches):
    """`mocap-gpdm demo` itself (CMU 07_01): both skeleton views track a one-point entity of their own contents."""
    from mocap_gpdm.cli import main

    assert main(["demo", "--iters", "20", "--out", str(tmp_path / "demo")]) == 0
    path = tmp_path / "demo" / "recording.rrd"
    views = rrd_views(path)
    rows = rrd_rows(path)
    n_frames = 158  # 316 frames of 07_01 at --every 2: 126 reconstructed, then 32 forecast
    for name in ("observed", "model: reconstruction, then forecast"):
        view = views[name]
        entity = view["tracking_entity"]
        assert view_query_matches(view["contents"], entity, view["origin"]), (name, entity)
        frames = [
            f for f, r in rows["/" + entity.strip("/")] if f is not None and len(r.get("Points3D:positions", [])) == 1
        ]
        assert frames == list(range(n_frames)), name
    assert views["observed"]["tracking_entity"] != views["model: reconstruction, then forecast"]["tracking_entity"]


@pytest.mark.parametrize(
    "name",
    ["clip.rbl", *(f"{kind}_{latent}.rbl" for kind in ("model", "forecast") for latent in ("se3", "so3", "euclidean"))],
)
def test_committed_layouts_follow_their_skeletons(name, rrd_views, view_query_matches):
    views = rrd_views(ROOT / "viewers" / name)
    skeleton_views = [v for v in views.values() if v["class"] == "3D" and v["origin"].strip("/") == "world"]
    assert skeleton_views
    for view in skeleton_views:
        assert view_query_matches(view["contents"], view["tracking_entity"], view["origin"]), view


def test_query_matching(view_query_matches):
    rules = ["+ world/reconstructed/**", "+ world/model/**", "- world/model/hidden"]
    assert view_query_matches(rules, "world/model/centre")
    assert view_query_matches(rules, "/world/reconstructed")
    assert not view_query_matches(rules, "world/model/hidden")
    assert not view_query_matches(rules, "world/observed/centre")
    assert view_query_matches(["$origin/**"], "world/a", origin="/world")


def _forecast_row(clip, horizon, frames, gpdm, baselines, best, **extra):
    names = ("freeze", "constant_velocity", "nearest_neighbour", "mean")
    return {"clip": clip, "horizon_s": horizon, "frames": frames, "mpjpe_mm": gpdm,
            "baselines": dict(zip(names, baselines, strict=True)), "best": best, **extra}  # fmt: skip


def test_settings_panel_shows_the_forecast_table():
    report = {
        "forecast_mpjpe_mm": 50.0, "forecast_best": {"07_01.amc": "gpdm"}, "clips": ["07_01.amc"],
        "forecast": [
            _forecast_row("data/07_01.amc", 0.5, 30, 41.25, (55.0, 61.5, 38.75, 90.0), "nearest_neighbour"),
            _forecast_row("data/07_01.amc", 1 / 3, 20, 50.0, (70.0, 80.0, 52.0, 90.0), "gpdm", whole=True),
        ],
        "latent": "se3", "iterations": 12, "converged": True, "seconds": None,
    }  # fmt: skip
    text = model_text(report)
    assert "forecast error (MPJPE, mm) of 07_01.amc" in text
    header = next(line for line in text.splitlines() if line.startswith("| horizon"))
    assert header.index("GPDM") < header.index("freeze") < header.index("nearest")
    assert "| 0.5 s (30 fr.) | 41.2 | 55.0 | 61.5 | **38.8** | 90.0 |" in text
    assert "| 0.333 s (20 fr.), all | **50.0** | 70.0 | 80.0 | 52.0 | 90.0 |" in text
    assert text.index("forecast error") < text.index("## settings")
    assert "| iterations | 12 |" in text and "| seconds | n/a |" in text and "| forecast_mpjpe_mm | 50 |" in text
    assert "forecast_best" not in text and "| clips |" not in text


def test_settings_panel_names_the_clips_of_several():
    rows = [_forecast_row(c, 0.5, 30, 40.0, (50.0, 60.0, 30.0, 90.0), "nearest_neighbour") for c in ("a.bvh", "b.bvh")]
    text = model_text({"forecast": rows})
    assert "| clip | horizon | GPDM |" in text and "| a.bvh | 0.5 s (30 fr.) |" in text and "| b.bvh |" in text


def test_settings_panel_of_an_old_model_file():
    baselines = {"freeze": {"rmse": 0.28, "rmse_mm": 102.9}, "mean": {"rmse": 0.18, "rmse_mm": 71.3}}
    text = model_text({"latent": "se3", "forecast_rmse_mm": 92.0, "baselines": baselines})
    assert "forecast baselines" in text and "| freeze | 0.28 | 102.9 |" in text
    assert "| mean pose | 0.18 | 71.3 |" in text
    assert "| forecast_rmse_mm | 92 |" in text and "MPJPE" not in text


def test_a_clip_without_frames_is_refused(clip, tmp_path):
    empty = Clip(clip.skeleton, np.zeros((0, clip.skeleton.n_channels)), clip.frame_time, "clips/empty.bvh")
    with pytest.raises(ValueError, match=r"clips/empty\.bvh: the clip has no frames"):
        write_recording(tmp_path / "x.rrd", clip_scene(empty))
    assert not any(tmp_path.iterdir())


def test_recording_from_a_model_file(result, tmp_path, rrd_reader):
    paths = save_training(result, tmp_path / "run")
    again = result_from_model_file(paths["model"])
    assert again.reconstructed.n_frames == result.reconstructed.n_frames
    np.testing.assert_allclose(again.reconstructed.values, result.reconstructed.values, atol=1e-9)
    assert again.model.report_.history == result.model.report_.history
    data = rrd_reader(write_recording(tmp_path / "view.rrd", again.scene()))
    assert "/world/forecast/joints" in data and "/latent/pose" in data


def test_recording_needs_something(tmp_path):
    with pytest.raises(ValueError, match="give a clip"):
        write_recording(tmp_path / "x.rrd")
    assert not (tmp_path / "x.rrd").exists()


@pytest.fixture(scope="module")
def sampled_scene(clip, result):
    """The scene of the fit's forecast of its held-out frames with 8 samples."""
    n_train = result.train_clips[0].n_frames
    f = forecast_from_clip(result.model, result.spec, result.encoding, clip, n_train, 15, samples=8,
                           variance_scale=0.3, observation_noise=10.0)  # fmt: skip
    return forecast_scene(result.model, f.predicted, f.samples, f.latent, f.sample_latent,
                          context_frames=f.context_frames, observed=f.observed, title="held-out frames")  # fmt: skip


def test_a_sampled_forecast_recording(sampled_scene, tmp_path, rrd_reader, rrd_views, view_query_matches):
    """Every part of :func:`forecast_scene` is logged, per frame where it changes, in a layout of its own."""
    path = write_recording(tmp_path / "sampled.rrd", sampled_scene)
    data = rrd_reader(path)
    n, J = sampled_scene.predicted.positions.shape[:2]

    def rows(entity, column):
        return [r for r in data[entity][column] if r is not None]

    joints = np.array([r for r in rows("/world/predicted/joints", "Points3D:positions") if len(r) > 1])
    np.testing.assert_allclose(joints, sampled_scene.predicted.positions, atol=1e-6)
    assert len([r for r in rows("/world/observed/joints", "Points3D:positions") if len(r) > 1]) == n
    assert len([r for r in rows("/world/samples/ghost_4/joints", "Points3D:positions") if len(r) > 1]) == n
    half = np.array(rows("/world/samples/band", "Ellipsoids3D:half_sizes"))
    np.testing.assert_allclose(half, sampled_scene.band.half_sizes, rtol=1e-6)
    quaternions = np.array(rows("/world/samples/band", "Ellipsoids3D:quaternions"))  # x, y, z, w
    np.testing.assert_allclose(quaternions[..., 3], sampled_scene.band.rotations[..., 0], atol=1e-6)
    assert rows("/world/samples/band", "Ellipsoids3D:colors")[0][0] & 0xFF < 255  # translucent
    labels = [r[0] for r in rows("/world/samples/band_label", "Points3D:labels")]
    assert labels == list(sampled_scene.band_labels)
    strips = rows("/latent/samples", "LineStrips3D:strips")[0]
    assert len(strips) == 8
    counts = [len(r) for r in rows("/latent/sample_states", "Points3D:positions")]
    assert counts == list(sampled_scene.latent.sample_counts)
    for entity in ("/latent/trajectory", "/latent/context", "/latent/forecast", "/latent/state", "/latent/spread",
                   "/metrics/joint_2sigma_m/largest", "/metrics/latent_2sigma/drawn", "/settings"):  # fmt: skip
        assert entity in data, entity
    largest = [v for r in rows("/metrics/joint_2sigma_m/largest", "Scalars:scalars") for v in r]
    np.testing.assert_allclose(largest, np.nanmax(sampled_scene.band.true_half_sizes, axis=(1, 2)), rtol=1e-6)
    views = rrd_views(path)
    spatial = {name: v for name, v in views.items() if v["class"] == "3D"}
    assert len(spatial) == 2
    skeleton = next(v for v in spatial.values() if v["origin"].strip("/") == "world")
    assert skeleton["tracking_entity"] == "world/predicted/centre"
    assert view_query_matches(skeleton["contents"], "world/samples/band", skeleton["origin"])
    latent = next(v for v in spatial.values() if v["origin"].strip("/") == "latent")
    assert view_query_matches(latent["contents"], "latent/samples", latent["origin"])
    assert {v["class"] for v in views.values()} >= {"TimeSeries", "TextDocument"}


def test_rerun_verifies_every_recording(clip, result, sampled_scene, tmp_path, rerun_command):
    files = [
        write_recording(tmp_path / "clip.rrd", clip_scene(clip)),
        write_recording(tmp_path / "model.rrd", result.scene()),
        write_recording(tmp_path / "sampled.rrd", sampled_scene),
    ]
    proc = subprocess.run(
        [rerun_command, "rrd", "verify", *map(str, files)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
