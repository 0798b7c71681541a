"""Filling gaps in a real clip (CMU 07_01, the demo walk) with a GPDM trained on the rest of it, and in
another take (07_02) with a model of 07_01."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.errors import InputError
from mocap_gpdm.io import demo_clip_path, load_clip
from mocap_gpdm.kinematics import joint_positions
from mocap_gpdm.model.missing import interpolate_missing
from mocap_gpdm.training.fill import Gap, fill_clip, fill_with_model, parse_frame_range
from mocap_gpdm.training.fit import fit_gpdm, make_gpdm, prepare_training

RIGHT_LEG = ("rhipjoint", "rfemur", "rtibia", "rfoot", "rtoes")
#: The fits' iteration cap here: what a fill does is the same at any cap, and the errors
#: against linear interpolation hold from 300 iterations to the default 2000 (measured at
#: 300 / 400 / 500 / 2000: leg 0.23 / 0.27 / 0.34 / 0.52 of linear's error, whole frames
#: 0.48 / 0.42 / 0.77 / 0.73), in half the time; scripts/evaluate_fill.py measures the defaults.
ITERS = 400


@pytest.fixture(scope="module")
def clip():
    return load_clip(demo_clip_path()).subsample(2)  # 60 Hz, 158 frames


def _joint_error(clip, filled, joints, a, b):
    """Mean root-relative position error of ``joints`` in frames a:b (skeleton units)."""
    idx = [clip.skeleton.joint_index(j) for j in joints]
    P, Q = joint_positions(clip), joint_positions(filled)
    P, Q = P - P[:, :1], Q - Q[:, :1]
    return float(np.mean(np.linalg.norm(P[a:b, idx] - Q[a:b, idx], axis=-1)))


def _linear(clip, filled):
    values = clip.values.copy()
    values[filled] = np.nan
    return clip.with_values(interpolate_missing(values, [0]))


def test_a_lost_leg_is_filled_better_than_by_linear_interpolation(clip):
    result = fill_clip(clip, Gap(RIGHT_LEG, (60, 75)), iters=ITERS)  # 0.25 s
    assert np.array_equal(result.clip.values[~result.filled], clip.values[~result.filled])  # bit for bit
    assert result.filled.sum() == 15 * sum(len(clip.skeleton.channels[clip.skeleton.joint_index(j)]) for j in RIGHT_LEG)
    gpdm = _joint_error(clip, result.clip, RIGHT_LEG, 60, 75)
    linear = _joint_error(clip, _linear(clip, result.filled), RIGHT_LEG, 60, 75)
    assert gpdm < 0.75 * linear  # measured: 0.15 against 0.53 (9 against 30 mm)
    sd = result.std[result.filled]
    assert np.all(np.isfinite(sd)) and np.all(sd > 0)  # every filled channel of a non-root joint is a model feature
    samples = result.samples()
    assert len(samples) == result.filled.sum()
    moving = {j for j in RIGHT_LEG if clip.skeleton.channels[clip.skeleton.joint_index(j)]}  # rhipjoint has none
    assert {s["joint"] for s in samples} == moving and {s["frame"] for s in samples} == set(range(60, 75))
    assert result.report["frames"] == [60, 75] and result.report["n_filled_samples"] == len(samples)


def test_whole_frames_are_filled_and_the_root_meets_the_clip_again(clip):
    result = fill_clip(clip, Gap((), (60, 75)), iters=ITERS)
    assert np.array_equal(result.clip.values[~result.filled], clip.values[~result.filled])
    joints = [n for n, p in zip(clip.skeleton.joint_names, clip.skeleton.parents, strict=True) if p >= 0]
    gpdm = _joint_error(clip, result.clip, joints, 60, 75)
    linear = _joint_error(clip, _linear(clip, result.filled), joints, 60, 75)
    assert gpdm < linear  # measured: 0.28 against 0.66
    # the bridged root position moves on smoothly into the frame after the gap
    pos = clip.skeleton.channel_columns(0, "position")
    step_in = np.abs(result.clip.values[75, pos] - result.clip.values[74, pos])
    typical = np.abs(np.diff(clip.values[55:80, pos], axis=0)).max(axis=0)
    assert np.all(step_in <= 2 * typical + 1e-9)
    assert np.all(np.isnan(result.std[result.filled][: len(pos)]))  # root channels: decoded, not one feature


def test_bad_gaps_are_clear_errors(clip):
    with pytest.raises(InputError, match="nohand not in the clip's skeleton"):
        fill_clip(clip, Gap(("rfemur", "nohand"), (10, 20)))
    with pytest.raises(InputError, match=r"frames 150:170 are not a range inside the clip's frames 0:158"):
        fill_clip(clip, Gap(RIGHT_LEG, (150, 170)))
    with pytest.raises(InputError, match="missing in every frame.*--model"):
        fill_clip(clip, Gap(RIGHT_LEG))
    with pytest.raises(InputError, match="joints, the frames or both"):
        fill_clip(clip, Gap())
    assert parse_frame_range("3:9") == (3, 9)
    for bad in ("3", "9:3", "a:b", "-1:4", "1:2:3"):
        with pytest.raises(InputError, match="gap: expected"):
            parse_frame_range(bad)


@pytest.fixture(scope="module")
def model_of_07_01(mocap_data):
    """A GPDM of CMU 07_01 at 30 Hz (every 4th frame), its FeatureSpec and encoding; and the take 07_02."""
    data = prepare_training([load_clip(mocap_data / "asfamc" / "07_01.amc")], every=4)
    model = make_gpdm("se3")
    fit_gpdm(data, model, iters=500)
    encoding = {k: v for k, v in data.options.items() if k != "holdout"}
    return model, data.obs.spec, encoding, load_clip(mocap_data / "asfamc" / "07_02.amc")


def test_a_model_of_another_take_fills_feet_lost_in_every_frame(model_of_07_01):
    model, spec, encoding, take = model_of_07_01  # 07_02 at 120 Hz: four interleaved sequences at the model's rate
    feet = ("rfoot", "rtoes")
    result = fill_with_model(take, Gap(feet), model, spec, encoding, source="07_01.npz")
    assert np.array_equal(result.clip.values[~result.filled], take.values[~result.filled])
    assert result.filled.sum() == take.n_frames * sum(len(take.skeleton.channels[take.skeleton.joint_index(j)])
                                                      for j in feet)  # fmt: skip
    mean_pose = take.values.copy()
    mean_pose[result.filled] = np.broadcast_to(take.values.mean(axis=0), take.values.shape)[result.filled]
    model_error = _joint_error(take, result.clip, ("rtoes",), 0, take.n_frames)
    assert model_error < 0.6 * _joint_error(take, take.with_values(mean_pose), ("rtoes",), 0, take.n_frames)
    sd = result.std[result.filled]
    assert np.all(np.isfinite(sd)) and np.all(sd > 0)
    report = result.report
    assert report["model"] == "07_01.npz" and report["frames"] == [0, take.n_frames] and report["converged"]
    assert 5.0 < report["model_misfit_mm"] < 60.0  # another take: its poses are not the model's (measured 21 mm)


def test_a_model_fill_joins_the_clip_at_both_ends_of_a_gap(model_of_07_01):
    model, spec, encoding, take = model_of_07_01
    a, b = 120, 150  # 0.25 s of the right leg
    result = fill_with_model(take, Gap(RIGHT_LEG, (a, b)), model, spec, encoding)
    gpdm = _joint_error(take, result.clip, RIGHT_LEG, a, b)
    linear = _joint_error(take, _linear(take, result.filled), RIGHT_LEG, a, b)
    assert gpdm < linear
    cols = result.filled.any(axis=0)
    # the first and last filled frames are near their observed neighbours (the clip's offset is carried)
    step = np.abs(np.diff(take.values[a - 5 : b + 5][:, cols], axis=0)).max(axis=0)
    assert np.all(np.abs(result.clip.values[a, cols] - take.values[a - 1, cols]) <= 3 * step + 1e-9)
    assert np.all(np.abs(result.clip.values[b - 1, cols] - take.values[b, cols]) <= 3 * step + 1e-9)


def test_a_model_refuses_a_clip_of_another_skeleton(model_of_07_01, mocap_data):
    model, spec, encoding, _ = model_of_07_01
    other = load_clip(mocap_data / "bvh" / "cmu_131_01_walk.bvh")  # a CMU walk in BVH: other joint names
    with pytest.raises(InputError, match="not the skeleton of the model: joint names differ"):
        fill_with_model(other, Gap(("Hips",)), model, spec, encoding)
    with pytest.raises(InputError, match="joints, the frames or both"):
        fill_with_model(model_of_07_01[3], Gap(), model, spec, encoding)
