"""Scenes of recordings, computed without rerun: positions, latent poses, bands, errors, layout numbers."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import FrozenInstanceError, replace

import numpy as np
import pytest

from mocap_gpdm.core import Clip
from mocap_gpdm.geometry import rotate_vectors
from mocap_gpdm.io import load_clip, sample_clip_path
from mocap_gpdm.kinematics import joint_positions
from mocap_gpdm.model.latent import make_latent
from mocap_gpdm.predictions import mpjpe_per_frame
from mocap_gpdm.presentation import (
    MODEL_CENTRE,
    OBSERVED_CENTRE,
    Eye,
    clip_scene,
    forecast_scene,
    latent_states,
    mesh_pose,
    model_layout,
    model_scene,
    observed_clip,
    skeleton_extent,
    spread_ellipsoids,
)
from mocap_gpdm.presentation.forecast import PREDICTED_CENTRE, forecast_layout
from mocap_gpdm.training import forecast_from_clip, train_on_clips


@pytest.fixture(scope="module")
def clip():
    return load_clip(sample_clip_path()).subsample(2, 0, 160)


@pytest.fixture(scope="module")
def trained(clip):
    """Short fits per latent space, trained once on first use."""
    cache = {}

    def get(latent):
        if latent not in cache:
            cache[latent] = train_on_clips([clip], latent=latent, every=2, holdout=0.25, iters=15)
        return cache[latent]

    return get


@pytest.fixture(params=["se3", "so3", "euclidean"])
def result(request, trained):
    return trained(request.param)


def _scene(result, **options):
    observed = observed_clip(result.train_clips[0], result.heldout_clips[0])
    return model_scene(result.model, observed, result.reconstructed, result.forecast, result.report, **options)


def test_presentation_imports_neither_rerun_nor_viz_nor_training():
    code = (
        "import sys, mocap_gpdm.presentation; "
        "print(sorted(m for m in sys.modules if m == 'rerun' or m.startswith(('rerun.', 'mocap_gpdm.viz', "
        "'mocap_gpdm.training'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_clip_scene_is_forward_kinematics_in_metres(clip):
    scene = clip_scene(clip, first_frame=7)
    expected = joint_positions(clip) * clip.skeleton.metres_per_unit
    assert scene.positions.dtype == np.float32 and scene.entity == "world/observed"
    np.testing.assert_allclose(scene.positions, expected, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(scene.frames, 7 + np.arange(clip.n_frames))
    np.testing.assert_array_equal(scene.bones[:, 1], np.flatnonzero(np.asarray(clip.skeleton.parents) >= 0))
    np.testing.assert_allclose(scene.centres, scene.positions.mean(axis=1), rtol=1e-6, atol=1e-6)
    caps = scene.capsules
    ends = caps.starts + caps.lengths[..., None] * rotate_vectors(caps.rotations, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(ends, scene.positions[:, scene.bones[:, 1]], atol=1e-6)
    assert scene.eye.tracking_entity == "world/observed/centre"
    np.testing.assert_allclose(scene.eye.look_target, scene.centres[0], atol=1e-6)
    assert scene.view_coordinates == "RIGHT_HAND_Y_UP" and "frames" in scene.text


def test_a_clip_scene_follows_the_files_up_axis_and_names(clip):
    z_up = Clip(replace(clip.skeleton, up_axis="z"), clip.values, clip.frame_time, clip.source)
    scene = clip_scene(z_up, "predicted", capsules=False)
    assert scene.view_coordinates == "RIGHT_HAND_Z_UP" and scene.capsules is None
    assert scene.eye.tracking_entity == "world/predicted/centre"
    np.testing.assert_array_equal(scene.eye.up, [0.0, 0.0, 1.0])
    assert clip_scene(z_up, centre=False).centres is None


def test_a_marker_scene_has_joints_only(clip):
    markers = Clip(replace(clip.skeleton, parents=[-1] * clip.skeleton.n_joints), clip.values, clip.frame_time)
    scene = clip_scene(markers)
    assert scene.bones.shape == (0, 2) and scene.capsules is None


def test_an_empty_clip_has_no_scene(clip):
    empty = Clip(clip.skeleton, np.zeros((0, clip.skeleton.n_channels)), clip.frame_time, "clips/empty.bvh")
    with pytest.raises(ValueError, match=r"clips/empty\.bvh: the clip has no frames"):
        clip_scene(empty)


def test_scenes_are_frozen_and_leave_the_callers_arrays_alone(result):
    scene = _scene(result)
    with pytest.raises(FrozenInstanceError):
        scene.text = ""
    with pytest.raises(ValueError, match="read-only"):
        scene.observed.positions[0, 0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        scene.latent.trajectories[0][0, 0] = 1.0
    assert result.model.latent_points.flags.writeable  # the model's own arrays stay writeable


def test_a_model_scene_has_every_part(result):
    scene, model = _scene(result), result.model
    n_train, n_ahead = result.reconstructed.n_frames, result.forecast.n_frames
    assert scene.observed.n_frames == n_train + n_ahead and scene.observed.eye.tracking_entity == OBSERVED_CENTRE
    assert scene.reconstructed.centres is None and scene.forecast.centres is None
    np.testing.assert_array_equal(scene.forecast.frames, n_train + np.arange(n_ahead))
    assert scene.clear_frame == n_train
    expected = joint_positions(result.forecast) * result.forecast.skeleton.metres_per_unit
    np.testing.assert_allclose(scene.forecast.positions, expected, rtol=1e-6, atol=1e-6)
    assert scene.model_centres.shape == (n_train + n_ahead, 3)
    np.testing.assert_allclose(scene.model_centres[n_train:], expected.mean(axis=1), rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(scene.objective, model.report_.history)
    # latent poses are the latent space's display of the learned states, then of the mean prediction
    latent = scene.latent
    X, rows = latent_states(model, n_train, n_ahead)
    shown = model.latent.display(X)
    assert latent.n_learned == rows == n_train and len(latent.frames) == n_train + n_ahead
    np.testing.assert_array_equal(latent.positions, shown.positions)
    assert (latent.rotations is None) == (shown.rotations is None)
    np.testing.assert_allclose(np.linalg.norm(latent.axes, axis=-1), 0.15, rtol=1e-9)
    np.testing.assert_array_equal(latent.prediction, shown.positions[n_train - 1 :])
    assert len(latent.trajectories) == 1 and latent.trajectories[0].shape == (model.latent_points.shape[0], 3)
    assert (latent.band is not None) == model.latent.position_uncertainty
    assert (latent.rotation_tips is not None) == model.latent.projected
    if latent.rotation_tips is not None:
        assert latent.rotation_tips.shape == (n_train + n_ahead, 24 * 3, 3)
    assert scene.layout.latent_view == model.latent.view_name


@pytest.mark.parametrize("latent", ["se3", "euclidean"])  # so3: no 2σ ball (position_uncertainty)
def test_the_band_is_clipped_and_labelled(trained, latent):
    band = _scene(trained(latent)).latent.band
    assert np.all(band.drawn_radii <= band.cap * (1 + 1e-12))
    np.testing.assert_array_equal(band.clipped, ~(band.true_radii <= band.cap))
    np.testing.assert_array_equal(band.drawn_radii, np.where(band.clipped, band.cap, band.true_radii))
    assert len(band.labels) == int(band.clipped.sum())
    assert all(label.startswith("2σ = ") and "clipped to" in label for label in band.labels)


def test_the_errors_are_mpjpe_and_set_the_plot_range(result):
    scene = _scene(result)
    errors = {e.label: e for e in scene.errors}
    assert set(errors) == {"reconstruction", "forecast"}
    np.testing.assert_array_equal(
        errors["forecast"].mpjpe_mm, mpjpe_per_frame(result.forecast, result.heldout_clips[0])
    )
    np.testing.assert_array_equal(
        errors["forecast"].frames, result.reconstructed.n_frames + np.arange(len(errors["forecast"].mpjpe_mm))
    )
    recon = mpjpe_per_frame(result.reconstructed, result.train_clips[0])
    np.testing.assert_array_equal(errors["reconstruction"].mpjpe_mm, recon)
    top = max(float(np.max(e.mpjpe_mm)) for e in scene.errors)
    assert scene.layout.error_range == (0.0, 1.1 * top)


def test_the_cameras_follow_their_own_centres(result):
    layout = _scene(result).layout
    assert layout.observed_eye.tracking_entity == OBSERVED_CENTRE
    assert layout.model_eye.tracking_entity == MODEL_CENTRE
    assert layout.latent_eye.tracking_entity is None and layout.latent_eye.position.shape == (3,)
    bare = model_layout(result.model.latent)
    assert bare.observed_eye.position is None and bare.latent_eye is None and bare.error_range is None


@pytest.mark.parametrize("latent", ["se3", "so3"])  # euclidean: no projected Gaussian
def test_the_rotation_samples_are_seeded(trained, latent):
    result = trained(latent)
    a, b, c = _scene(result).latent, _scene(result).latent, _scene(result, seed=1).latent
    np.testing.assert_array_equal(a.rotation_tips, b.rotation_tips)
    assert not np.array_equal(a.rotation_tips, c.rotation_tips)
    assert _scene(result, samples=0).latent.rotation_tips is None


def test_a_model_file_scene_has_no_errors_without_held_out_frames(result):
    scene = model_scene(result.model, result.train_clips[0], result.reconstructed, result.forecast, {})
    assert [e.label for e in scene.errors] == ["reconstruction"]
    assert "# mocap_gpdm model" in scene.text


def test_a_mesh_pose_puts_capsules_on_the_bones(clip):
    pose = mesh_pose(clip, -1)
    xyz = joint_positions(clip)[-1] * clip.skeleton.metres_per_unit  # the sample is y up: no turn
    np.testing.assert_allclose(pose.joints, xyz, atol=1e-12)
    parents = np.asarray(clip.skeleton.parents)
    bones = [(p, c) for c, p in enumerate(parents) if p >= 0 and np.linalg.norm(xyz[c] - xyz[p]) > 0]
    assert len(pose.capsule_lengths) == len(bones)
    half = np.stack(
        [np.zeros_like(pose.capsule_lengths)] * 2 + [0.5 * pose.capsule_lengths, np.ones_like(pose.capsule_lengths)],
        axis=1,
    )
    tips = np.einsum("bij,bj->bi", pose.capsule_transforms, half)[:, :3]
    np.testing.assert_allclose(tips, xyz[[c for _, c in bones]], atol=1e-9)
    with pytest.raises(ValueError, match="frames"):
        mesh_pose(clip, clip.n_frames)


def test_a_mesh_pose_is_y_up(clip):
    z_up = Clip(replace(clip.skeleton, up_axis="z"), clip.values, clip.frame_time, clip.source)
    xyz = joint_positions(clip)[0] * clip.skeleton.metres_per_unit
    np.testing.assert_allclose(mesh_pose(z_up, 0).joints[:, 1], xyz[:, 2], atol=1e-12)  # file z became y


# --- sampled forecasts ---------------------------------------------------------------------------------------


def test_spread_ellipsoids_recover_a_known_covariance(rng):
    R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    R *= np.sign(np.linalg.det(R))
    sigma = np.array([0.05, 0.2, 0.5])
    points = rng.standard_normal((40_000, 3)) * sigma @ R.T + [1.0, 2.0, 3.0]
    e = spread_ellipsoids(points[:, None, :], extent=20.0, fraction=0.1)  # shape (1,): one ellipsoid
    np.testing.assert_allclose(e.centres[0], [1.0, 2.0, 3.0], atol=0.01)
    np.testing.assert_allclose(e.true_half_sizes[0], 2 * sigma, rtol=0.02)  # ascending, like sigma
    axes = rotate_vectors(e.rotations[0], np.eye(3))  # the x, y, z axes turned onto the principal axes
    np.testing.assert_allclose(np.abs(np.sum(axes * R.T, axis=1)), 1.0, atol=1e-3)
    np.testing.assert_array_equal(e.half_sizes, e.true_half_sizes)
    assert not e.clipped.any() and e.cap == pytest.approx(2.0)
    capped = spread_ellipsoids(points[:, None, :], extent=5.0, fraction=0.1)  # cap 0.5: 2σ = 0.1, 0.4, 1.0
    np.testing.assert_allclose(capped.half_sizes[0], [0.1, 0.4, 0.5], rtol=0.02)
    assert capped.clipped[0] and np.all(capped.half_sizes <= 0.5)


def test_spread_ellipsoids_of_one_sample_and_of_missing_points():
    one = spread_ellipsoids(np.ones((1, 4, 3)), extent=1.0, fraction=0.1)
    np.testing.assert_array_equal(one.half_sizes, np.zeros((4, 3)))
    points = np.zeros((5, 2, 3))
    points[:, 1, 0] = [0.0, 1.0, np.nan, 0.0, 1.0]
    e = spread_ellipsoids(points, extent=1.0, fraction=0.1)
    assert np.isnan(e.true_half_sizes[1]).all() and list(e.clipped) == [False, True]
    with pytest.raises(ValueError, match="shape"):
        spread_ellipsoids(np.zeros((5, 2)), extent=1.0, fraction=0.1)


def test_skeleton_extent_is_the_median_largest_side():
    xyz = np.zeros((3, 2, 3))
    xyz[:, 1] = [[0.0, 1.7, 0.2], [0.1, 1.8, 0.0], [0.0, 1.6, np.nan]]  # the NaN joint is left out
    assert skeleton_extent(xyz) == pytest.approx(1.7)
    assert skeleton_extent(np.full((2, 3, 3), np.nan)) == 0.0


@pytest.fixture(scope="module")
def sampled(trained, clip):
    """The se3 fit's forecast of its held-out frames (the thinned clip's frames 30..39) with 12 samples."""
    result = trained("se3")
    forecast = forecast_from_clip(result.model, result.spec, result.encoding, clip, 60, 10, samples=12,
                                  rng=np.random.default_rng(5), variance_scale=1.0, observation_noise=30.0)  # fmt: skip
    return result.model, forecast


def _forecast_scene(model, forecast, **options):
    return forecast_scene(model, forecast.predicted, forecast.samples, forecast.latent, forecast.sample_latent,
                          context_frames=forecast.context_frames, observed=forecast.observed, **options)  # fmt: skip


def test_a_forecast_scene_has_the_forecast_a_capped_band_and_the_latent_samples(sampled):
    model, forecast = sampled
    scene = _forecast_scene(model, forecast, title="forecast of walk", notes=("**12 samples**",))
    n, J = forecast.predicted.n_frames, forecast.predicted.skeleton.n_joints
    assert scene.predicted.entity == "world/predicted" and scene.observed.n_frames == n
    assert scene.layout.skeleton_eye.tracking_entity == "world/predicted/centre"
    assert [g.entity for g in scene.ghosts] == [f"world/samples/ghost_{i}" for i in range(5)]
    samples = np.stack([joint_positions(s) * s.skeleton.metres_per_unit for s in forecast.samples])
    np.testing.assert_allclose(scene.ghosts[0].positions, samples[0], rtol=1e-6, atol=1e-6)
    band = scene.band
    assert band.half_sizes.shape == (n, J, 3)
    np.testing.assert_allclose(band.centres, samples.mean(axis=0), atol=1e-9)
    extent = skeleton_extent(scene.predicted.positions)
    assert band.extent == pytest.approx(extent) and band.cap == pytest.approx(0.1 * extent)
    assert np.all(band.half_sizes <= band.cap * (1 + 1e-12)) and band.clipped.any()  # these scales outgrow it
    assert len(scene.band_labels) == n
    for label, clipped in zip(scene.band_labels, band.clipped.sum(axis=1), strict=True):
        assert label.startswith("largest joint 2σ") and (f"on {clipped} joint" in label) == bool(clipped)
    up = scene.band_label_positions[:, 1]  # the sample walk is y up: the labels are above every joint
    assert np.all(up > np.nanmax(band.centres[..., 1], axis=1))
    lat = scene.latent
    assert lat.n_samples == 12 and len(lat.samples) == 12 and lat.sample_counts.shape == (n,)
    assert lat.sample_counts.sum() == len(lat.sample_states)
    last_context = model.latent.display(forecast.latent[forecast.context_frames - 1 : forecast.context_frames])
    for strip in lat.samples:  # every drawn sample starts at the last context state and stays in the box
        np.testing.assert_allclose(strip[0], last_context.positions[0], atol=1e-9)
        assert np.all((strip >= lat.box[0]) & (strip <= lat.box[1]))
    assert lat.forecast.shape == (n + 1, 3) and lat.states.shape == (n, 3)
    learned = model.latent.display(model.latent_points).positions
    assert lat.spread.cap == pytest.approx(0.1 * np.max(np.ptp(learned, axis=0)))
    assert np.all(lat.spread.half_sizes <= lat.spread.cap * (1 + 1e-12))
    assert len(lat.labels) == int(lat.spread.clipped.sum())
    assert {s.entity for s in scene.spreads} >= {"joint_2sigma_m/largest", "latent_2sigma/largest"}
    assert scene.text.startswith("# forecast of walk") and "**12 samples**" in scene.text and "capped on" in scene.text


@pytest.mark.parametrize("latent", ["se3", "so3", "euclidean"])
def test_a_bare_forecast_layout_follows_the_forecast_and_leaves_the_latent_camera_to_the_viewer(latent):
    """``viewers/forecast_<latent>.rbl``: no recording's numbers."""
    layout = forecast_layout(latent)
    assert layout.latent_view == make_latent(latent).view_name
    assert layout.skeleton_eye.tracking_entity == PREDICTED_CENTRE and layout.skeleton_eye.position is None
    assert layout.latent_eye is None
    assert forecast_layout(make_latent(latent)) == layout
    eye = forecast_layout(latent, latent_eye=Eye(position=np.ones(3))).latent_eye
    np.testing.assert_array_equal(eye.position, np.ones(3))


def test_a_forecast_scenes_layout_is_the_bare_one_with_the_recordings_cameras(sampled):
    model, forecast = sampled
    layout = _forecast_scene(model, forecast).layout
    bare = forecast_layout(model.latent)
    assert layout.latent_view == bare.latent_view
    assert layout.skeleton_eye.tracking_entity == bare.skeleton_eye.tracking_entity == PREDICTED_CENTRE
    assert layout.latent_eye is not None and layout.latent_eye.position.shape == (3,)


def test_a_forecast_scene_draws_at_most_max_strips_and_ghosts(sampled):
    model, forecast = sampled
    scene = _forecast_scene(model, forecast, ghosts=0, max_strips=3)
    assert scene.ghosts == () and len(scene.latent.samples) == 3 and scene.latent.n_samples == 12
    assert "3 of the samples" in scene.text
    assert scene.latent.sample_counts.max() <= 3


def test_a_forecast_scene_refuses_samples_that_do_not_fit(sampled):
    model, forecast = sampled
    with pytest.raises(ValueError, match="at least one sample"):
        forecast_scene(model, forecast.predicted, (), forecast.latent, forecast.sample_latent[:0],
                       context_frames=forecast.context_frames)  # fmt: skip
    short = tuple(s.subsample(1, 0, 3) for s in forecast.samples)
    with pytest.raises(ValueError, match="10 frames"):
        forecast_scene(model, forecast.predicted, short, forecast.latent, forecast.sample_latent,
                       context_frames=forecast.context_frames)  # fmt: skip
    with pytest.raises(ValueError, match="sample_latent"):
        forecast_scene(model, forecast.predicted, forecast.samples, forecast.latent, forecast.sample_latent[:, 1:],
                       context_frames=forecast.context_frames)  # fmt: skip
    with pytest.raises(ValueError, match="context"):
        forecast_scene(model, forecast.predicted, forecast.samples, forecast.latent, forecast.sample_latent,
                       context_frames=forecast.context_frames + 1)  # fmt: skip
