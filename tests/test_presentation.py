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
from mocap_gpdm.predictions import mpjpe_per_frame
from mocap_gpdm.presentation import (
    MODEL_CENTRE,
    OBSERVED_CENTRE,
    clip_scene,
    latent_states,
    mesh_pose,
    model_layout,
    model_scene,
    observed_clip,
)
from mocap_gpdm.training import train_on_clips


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
