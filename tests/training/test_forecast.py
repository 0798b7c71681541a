"""Forecasting a clip from a context (``forecast_from_clip``, ``predict --from``): frame
numbering, the skeleton and start checks, the baselines, the pose metric."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.io import demo_clip_path, load_clip
from mocap_gpdm.kinematics import joint_positions
from mocap_gpdm.predictions import BASELINES, mpjpe_per_frame, root_relative_positions
from mocap_gpdm.training import forecast_from_clip, pose_features, train_on_clips
from mocap_gpdm.training.forecast import DEFAULT_POSE_NOISE_MM, _align_angles, context_frames, pose_metric
from tests.training.conftest import EVERY


def test_frames_are_numbered_as_design_section_6_says(trained, walk):
    K, n = 360, 6
    f = forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, K, n, method="mean")
    c = context_frames(0.25, EVERY, walk.frame_time)
    assert f.context_frames == c == 4 and f.start == K and f.every == EVERY
    assert f.predicted.n_frames == n and f.predicted.frame_time == pytest.approx(EVERY * walk.frame_time)
    assert f.predicted.skeleton.joint_names == walk.skeleton.joint_names
    np.testing.assert_array_equal(f.observed.values, walk.values[K : K + n * EVERY : EVERY])
    assert f.latent.shape == (c + n, 8)


def test_a_forecast_past_the_end_of_the_clip_has_no_truth(trained, walk):
    f = forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, walk.n_frames, 5)
    assert f.observed is None and f.predicted.n_frames == 5
    partial = forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, walk.n_frames - 8, 5)
    assert partial.observed.n_frames == 2  # frames n-8 and n-4 exist


def test_the_forecast_beats_freezing_on_the_walk_it_continues(trained, walk):
    f = forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, 340, 15, baselines=True)
    assert set(f.baselines) == set(BASELINES)
    model_mm = np.mean(mpjpe_per_frame(f.predicted, f.observed))
    assert model_mm < np.mean(mpjpe_per_frame(f.baselines["freeze"], f.observed))
    assert model_mm < np.mean(mpjpe_per_frame(f.baselines["mean"], f.observed))


def test_the_freeze_baseline_holds_the_last_context_pose(trained, walk):
    K = 360
    f = forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, K, 3, baselines=True)
    last = root_relative_positions(walk.subsample(1, K - EVERY, K - EVERY + 1))
    frozen = root_relative_positions(f.baselines["freeze"])
    np.testing.assert_allclose(frozen, np.repeat(last, 3, axis=0), atol=1e-8)


def test_start_and_skeleton_errors_say_what_is_wrong(trained, walk):
    args = (trained.model, trained.spec, trained.encoding)
    with pytest.raises(ValueError, match="no room for the context of 4 frames"):
        forecast_from_clip(*args, walk, 8, 5)
    with pytest.raises(ValueError, match="give a start from 16 to 480"):
        forecast_from_clip(*args, walk, walk.n_frames + 1, 5)
    with pytest.raises(ValueError, match="frames"):
        forecast_from_clip(*args, walk, 100, 0)
    with pytest.raises(ValueError, match="context"):
        forecast_from_clip(*args, walk, 100, 5, context_seconds=0.0)
    with pytest.raises(ValueError, match="method"):
        forecast_from_clip(*args, walk, 100, 5, method="best")
    other = load_clip(demo_clip_path())
    with pytest.raises(ValueError, match="not the skeleton of the model: joint names differ"):
        forecast_from_clip(*args, other, 100, 5)


def test_angles_a_whole_turn_away_are_the_same_pose(trained, walk):
    spec, model = trained.spec, trained.model
    from mocap_gpdm.observations import observations_from_clip

    options = {k: v for k, v in trained.encoding.items() if k not in ("every", "holdout")}
    obs = observations_from_clip(walk.subsample(EVERY, 0, 40), **options)
    turned = obs.Y.copy()
    angles = np.isin(np.asarray(spec.kinds), ("rotation", "root_tilt"))
    turned[:, np.flatnonzero(angles)[:3]] += 2 * np.pi
    np.testing.assert_allclose(_align_angles(turned, obs.spec, model.y_mean_), _align_angles(obs.Y, obs.spec,
                               model.y_mean_), atol=1e-12)  # fmt: skip


def test_pose_features_ignore_the_heading_and_the_room(trained, walk):
    from mocap_gpdm.observations import observations_from_clip

    options = {k: v for k, v in trained.encoding.items() if k not in ("every", "holdout")}
    obs = observations_from_clip(walk.subsample(EVERY, 0, 80), **options)
    F = pose_features(obs.Y, obs.spec)
    P = root_relative_positions(walk.subsample(EVERY, 0, 80))
    # the same distances between joints, whatever the heading
    d_features = np.linalg.norm(F.reshape(len(F), -1, 3)[:, 1:] - F.reshape(len(F), -1, 3)[:, :1], axis=2)
    np.testing.assert_allclose(d_features, np.linalg.norm(P[:, 1:], axis=2), atol=1e-9)


def test_pose_metric_measures_joint_displacement(trained, rng):
    model, spec = trained.model, trained.spec
    M = pose_metric(model, spec)
    rates = np.isin(np.asarray(spec.kinds), ("root_velocity", "heading_velocity"))
    ratios = []
    for _ in range(5):
        r = 1e-3 * rng.normal(size=M.shape[0])
        r[rates] = 0.0
        rows = np.stack([model.y_mean_, model.y_mean_ + r * model.y_std_])
        F = pose_features(rows, spec)
        ratios.append(float(r @ M @ r) / float(np.sum((F[1] - F[0]) ** 2)))
    assert np.std(ratios) < 0.05 * np.mean(ratios)  # one constant: M is JᵀJ, scaled
    # σ_Y² / (joints · σ²) in mm²: a residual of 20 mm at every joint costs ½ (times σ_Y²/s²)
    mm = 1000.0 * spec.skeleton.metres_per_unit
    n_joints = spec.skeleton.n_joints
    expected = model.observation_noise_ / (n_joints * 20.0**2) * mm**2
    assert np.mean(ratios) == pytest.approx(expected, rel=1e-3)
    with pytest.raises(ValueError, match="noise_mm"):
        pose_metric(model, spec, noise_mm=0.0)


def test_pose_features_of_markers_are_absolute(mocap_data):
    clip = load_clip(mocap_data / "c3d" / "Eb015pr.c3d")  # 26 markers, a 0.94 s gap
    result = train_on_clips([clip.subsample(1, 0, 60)], latent="euclidean", every=2, iters=5, max_gap=1.0)
    Y = result.model._Yn * result.model.y_std_ + result.model.y_mean_
    F = pose_features(Y, result.spec)
    P = joint_positions(result.train_clips[0])
    seen = np.isfinite(P.reshape(P.shape[0], -1))
    np.testing.assert_allclose(F[seen], P.reshape(P.shape[0], -1)[seen], atol=1e-9)


def test_dynamics_are_chosen_on_the_training_clips_validation_tails(walk):
    from mocap_gpdm.training import select_dynamics
    from mocap_gpdm.training.fit import prepare_training

    data = prepare_training([walk.subsample(1, 0, 400)], every=EVERY, holdout=0.2)
    candidates = ({"order": 1}, {"order": 2, "history_length_scale": 1.0})
    choice = select_dynamics(data, "euclidean", candidates=candidates, iters=40)
    errors = [s["validation_mpjpe_mm"] for s in choice.scores]
    assert len(errors) == 2 and all(np.isfinite(errors))
    assert choice.options == candidates[int(np.argmin(errors))]
    assert choice.to_report()["chosen"] == choice.options
    with pytest.raises(ValueError, match="validation"):
        select_dynamics(data, "euclidean", candidates=candidates, validation=1.0)


def test_the_context_is_reconstructed_at_its_inferred_states(trained, walk):
    K = 200  # the context lies inside the 320 training frames
    f = forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, K, 3)
    c = f.context_frames
    reconstruction = f.context_reconstruction
    assert reconstruction.n_frames == c and reconstruction.skeleton.joint_names == walk.skeleton.joint_names
    truth = walk.subsample(EVERY, K - c * EVERY, K)
    mm = float(np.mean(mpjpe_per_frame(reconstruction, truth)))
    # frames the model trained on: within the pose error that inference lets a context have for free
    # (pose_metric: a new take's poses may lie that far from the model's). Not as close as the model's
    # reconstruction of them (0.35 mm): the dynamics may pull the states off the learned ones by less
    # than that, and how far depends on the optimiser's path (under 6 mm with an Intel machine's BLAS
    # kernels, 13.8 mm with an AMD one's, where a start 0.06 nats better won)
    assert mm < DEFAULT_POSE_NOISE_MM
    # frames past the training ones (the walk's end, 320-360) it represents less well
    later = forecast_from_clip(trained.model, trained.spec, trained.encoding, walk, 340, 3)
    truth = walk.subsample(EVERY, 340 - c * EVERY, 340)
    assert mm < float(np.mean(mpjpe_per_frame(later.context_reconstruction, truth)))
