"""Observations: features, exact round trips, heading-frame root, stacking, serialisation, real clips."""

from __future__ import annotations

import itertools
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm.core import POSITION_CHANNELS, Clip, Skeleton
from mocap_gpdm.geometry import (
    euler_from_quaternion,
    quaternion_from_euler,
    quaternion_product,
    random_quaternions,
)
from mocap_gpdm.geometry.testing import assert_quaternion_equal
from mocap_gpdm.io import load_clip
from mocap_gpdm.kinematics import joint_positions
from mocap_gpdm.observations import (
    FeatureSpec,
    Observations,
    _continuous_euler,
    clip_from_observations,
    clips_from_observations,
    observations_from_clip,
    root_trajectory,
    skeleton_from_dict,
    skeleton_to_dict,
    stack_observations,
)

ID4 = [1.0, 0.0, 0.0, 0.0]
FEATURE_OPTIONS = [  # (quaternion_features, euler_features)
    (False, True),
    (True, True),
    (True, False),
]


# ------------------------------------------------------------------ clips built by hand
def smooth_walk(rng: np.random.Generator, n: int, k: int, amplitude: float = 60.0) -> np.ndarray:
    """k smooth random channels over n frames: sums of sines with random phases and offsets."""
    t = np.linspace(0.0, 3.0 * np.pi, n)[:, None]
    freq = rng.uniform(0.5, 2.0, k)
    return amplitude * np.sin(t * freq + rng.uniform(0, 2 * np.pi, k)) + rng.uniform(-150.0, 150.0, k)


def bvh_like(rng: np.random.Generator, n: int = 80, up: str = "y") -> Clip:
    """A BVH-shaped clip: 6-channel root (ZYX), ZXY joints, a 6-channel joint, one without channels.

    The root's yaw wraps through ±180° and one joint's middle angle passes beyond 90°.
    """
    names = ("Hips", "Spine", "Head", "LArm", "LHand", "RLeg")
    parents = [-1, 0, 1, 1, 3, 0]
    channels = (
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"),
        ("Zrotation", "Xrotation", "Yrotation"),
        ("Xrotation", "Yrotation", "Zrotation"),
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
        (),
        ("Yrotation", "Xrotation", "Zrotation"),
    )
    seqs = ("ZYX", "ZXY", "XYZ", "ZXY", "", "YXZ")
    offsets = rng.normal(size=(6, 3)) * 10.0
    sk = Skeleton(
        names, parents, offsets, channels, seqs, np.tile(ID4, (6, 1)), up_axis=up, length_unit="cm",
        metres_per_unit=0.01, end_site_parents=[2, 4], end_site_offsets=rng.normal(size=(2, 3)),
    )  # fmt: skip
    values = np.zeros((n, sk.n_channels))
    values[:, :3] = np.cumsum(rng.normal(size=(n, 3)), axis=0) * 2.0 + [0.0, 90.0, 0.0]
    values[:, 3:] = smooth_walk(rng, n, sk.n_channels - 3)
    values[:, 3] = np.linspace(150.0, 560.0, n) % 360.0 - 180.0  # the yaw wraps at ±180°
    values[:, 7] = np.linspace(40.0, 130.0, n)  # Spine's middle angle leaves [-90°, 90°]
    arm = sk.channel_starts[3]
    values[:, arm : arm + 3] = offsets[3]
    values[:, arm + 1] += np.sin(np.linspace(0, 5, n))  # one position channel of LArm moves
    return Clip(sk, values, 1.0 / 60.0, "bvh_like.bvh")


def asf_like(rng: np.random.Generator, n: int = 70) -> Clip:
    """An ASF-shaped clip: extrinsic sequences, axis rotations, 1-, 2- and 3-dof bones, a dof-less bone."""
    names = ("root", "lfemur", "ltibia", "lfoot", "lhipjoint", "thorax")
    parents = [-1, 0, 1, 2, 0, 0]
    channels = (
        ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"),
        ("Xrotation", "Yrotation", "Zrotation"),
        ("Xrotation",),
        ("Xrotation", "Zrotation"),
        (),
        ("Xrotation", "Yrotation", "Zrotation"),
    )
    seqs = ("xyz", "xyz", "x", "xz", "", "xyz")
    axis = random_quaternions(rng, 6)
    axis[0] = ID4
    sk = Skeleton(
        names, parents, rng.normal(size=(6, 3)) * 5.0, channels, seqs, axis, offset_frame="joint",
        up_axis="y", length_unit="in", metres_per_unit=0.0254 / 0.45,
    )  # fmt: skip
    values = smooth_walk(rng, n, sk.n_channels)
    values[:, :3] = np.cumsum(rng.normal(size=(n, 3)), axis=0) + [0.0, 17.0, 0.0]
    values[:, 9] = np.linspace(-170.0, 170.0, n)  # the 2-dof foot: middle angle beyond ±90°
    return Clip(sk, values, 1.0 / 120.0, "asf_like.amc")


def markers(rng: np.random.Generator, n: int = 50, m: int = 5) -> Clip:
    sk = Skeleton(
        tuple(f"M{i}" for i in range(m)), np.full(m, -1), np.zeros((m, 3)), (POSITION_CHANNELS,) * m, ("",) * m,
        np.tile(ID4, (m, 1)), up_axis="z", length_unit="mm", metres_per_unit=0.001,
    )  # fmt: skip
    values = np.cumsum(rng.normal(size=(n, 3 * m)), axis=0) * 10.0 + 500.0
    return Clip(sk, values, 0.01, "markers.c3d")


CLIP_MAKERS = {"bvh": bvh_like, "asf": asf_like}


def rotation_columns(sk: Skeleton) -> list[int]:
    return [c for j in range(sk.n_joints) for c in sk.channel_columns(j, "rotation")]


def position_columns(sk: Skeleton) -> list[int]:
    return [c for j in range(sk.n_joints) for c in sk.channel_columns(j, "position")]


def angle_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference of angles in degrees, modulo 360°."""
    return float(np.max(np.abs((a - b + 180.0) % 360.0 - 180.0), initial=0.0))


def assert_same_motion(
    clip: Clip, back: Clip, *, euler_exact: bool = True, atol: float = 1e-9, root_branch_free: bool = False
) -> None:
    """Same forward kinematics (the contract), same positions; same angles mod 360° where asked.

    ``root_branch_free``: the root's Euler triple may be the other branch of the same
    rotation (a heading-frame root is re-expressed and decoded continuously, which near
    gimbal lock need not follow the file's own jump between branches).
    """
    np.testing.assert_allclose(
        joint_positions(back, end_sites=True), joint_positions(clip, end_sites=True), rtol=0, atol=atol
    )
    pos = position_columns(clip.skeleton)
    np.testing.assert_allclose(back.values[:, pos], clip.values[:, pos], rtol=0, atol=atol)
    if euler_exact:
        sk = clip.skeleton
        skip = set(sk.channel_columns(0, "rotation")) if root_branch_free else set()
        rot = [c for c in rotation_columns(sk) if c not in skip]
        assert angle_error(back.values[:, rot], clip.values[:, rot]) < 1e-9


# ------------------------------------------------------------------ round trips
@pytest.mark.parametrize("kind", sorted(CLIP_MAKERS))
@pytest.mark.parametrize("root", ["absolute", "heading_velocity"])
@pytest.mark.parametrize("quaternion_features, euler_features", FEATURE_OPTIONS)
@pytest.mark.parametrize("scale", [False, True])
def test_round_trip_is_exact(rng, kind, root, quaternion_features, euler_features, scale):
    clip = CLIP_MAKERS[kind](rng)
    obs = observations_from_clip(
        clip, root=root, quaternion_features=quaternion_features, euler_features=euler_features, scale=scale
    )
    assert obs.Y.shape[0] == clip.n_frames and obs.n_sequences == 1
    back = clip_from_observations(obs)
    assert back.skeleton is clip.skeleton and back.frame_time == clip.frame_time and back.source == clip.source
    # Decoding through Euler columns reproduces the angles; through quaternions the
    # continuity-chosen branch matches these smooth test clips too.
    assert_same_motion(clip, back)


def test_rows_decode_without_the_observations_object(rng):
    clip = bvh_like(rng)
    obs = observations_from_clip(clip, root="heading_velocity")
    back = clip_from_observations(np.array(obs.Y), obs.spec)
    assert_same_motion(clip, back)


def test_rotation_features_are_unwrapped_radians(rng):
    clip = bvh_like(rng)
    obs = observations_from_clip(clip, drop_constant=False, center=False)
    column = obs.spec.names.index("Hips/Zrotation")
    yaw = obs.Y[:, column]
    assert np.abs(np.diff(clip.values[:, 3])).max() > 300.0  # the file wraps ...
    assert np.abs(np.diff(yaw)).max() < 0.2  # ... the feature does not
    np.testing.assert_allclose(yaw[0], np.radians(clip.values[0, 3]))
    back = clip_from_observations(obs)
    # decoded angles are wrapped again to (-180, 180], like the file's: the same values
    assert np.all((back.values[:, 3] > -180.0) & (back.values[:, 3] <= 180.0))
    assert np.all((clip.values[:, 3] > -180.0) & (clip.values[:, 3] <= 180.0))
    np.testing.assert_allclose(back.values[:, 3], clip.values[:, 3], rtol=0, atol=1e-9)


def test_decoded_angles_are_wrapped(rng):
    """A prediction that keeps turning (unwrapped features of many turns) decodes to (-180°, 180°]."""
    clip = bvh_like(rng)
    obs = observations_from_clip(clip, drop_constant=False, center=False)
    rot = rotation_columns(clip.skeleton)
    Y = obs.Y.copy()
    turns = np.linspace(0.0, 8 * np.pi, Y.shape[0])  # up to four extra turns on every angle feature
    rot_features = [i for i, k in enumerate(obs.spec.kinds) if k == "rotation"]
    Y[:, rot_features] += turns[:, None]
    back = clip_from_observations(Y, obs.spec)
    assert np.all((back.values[:, rot] > -180.0) & (back.values[:, rot] <= 180.0))
    assert angle_error(back.values[:, rot], clip.values[:, rot] + np.degrees(turns)[:, None]) < 1e-9


def test_rotation_vectors_are_continuous_through_half_a_turn(rng):
    clip = bvh_like(rng)
    values = np.array(clip.values)
    j = clip.skeleton.joint_index("Spine")
    rot = clip.skeleton.channel_columns(j, "rotation")
    values[:, rot[0]] = np.linspace(0.0, 350.0, clip.n_frames)  # one axis turns past 180°
    clip = clip.with_values(values)
    obs = observations_from_clip(clip, euler_features=False, rotation_vector_features=True, center=False)
    cols = [obs.spec.names.index(f"Spine/{c}") for c in ("rx", "ry", "rz")]
    r = obs.Y[:, cols]
    assert np.max(np.linalg.norm(np.diff(r, axis=0), axis=1)) < 1.0  # smooth steps, no jump of ~2π at 180°
    assert np.max(np.linalg.norm(r, axis=1)) > np.pi  # past half a turn, not wrapped back
    assert_same_motion(clip, clip_from_observations(obs), euler_exact=False)
    d = obs.spec.to_dict()
    assert FeatureSpec.from_dict(d).rotation_vector_features and d["rotation_vector_features"]


def test_quaternion_features_are_sign_continuous(rng):
    clip = bvh_like(rng)
    obs = observations_from_clip(clip, quaternion_features=True, drop_constant=False, center=False)
    names = obs.spec.names
    for joint in ("Hips", "Spine", "LArm"):
        cols = [names.index(f"{joint}/{c}") for c in ("qw", "qx", "qy", "qz")]
        q = obs.Y[:, cols]
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
        assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0)
        assert q[0, 0] >= 0
        j = clip.skeleton.joint_index(joint)
        rot = clip.skeleton.channel_columns(j, "rotation")
        assert_quaternion_equal(
            q, quaternion_from_euler(np.radians(clip.values[:, rot]), clip.skeleton.euler_sequences[j])
        )


def test_constant_columns_are_dropped_and_restored(rng):
    clip = bvh_like(rng)
    obs = observations_from_clip(clip)
    spec = obs.spec
    dropped = spec.constant_columns
    assert set(dropped) == {"LArm/Xposition", "LArm/Zposition"}
    arm = clip.skeleton.channel_starts[3]
    assert dropped["LArm/Xposition"] == clip.values[0, arm]
    assert obs.n_features == len(spec.all_names) - 2 == len(spec.columns)
    full = observations_from_clip(clip, drop_constant=False)
    assert full.n_features == len(spec.all_names) and full.spec.constant_columns == {}
    assert_same_motion(clip, clip_from_observations(obs))


def test_centring_and_scaling_are_recorded(rng):
    clip = asf_like(rng)
    raw = observations_from_clip(clip, center=False)
    centred = observations_from_clip(clip)
    scaled = observations_from_clip(clip, scale=True)
    np.testing.assert_allclose(centred.Y.mean(axis=0), 0.0, atol=1e-10)
    np.testing.assert_allclose(scaled.Y.std(axis=0), 1.0, rtol=1e-10)
    np.testing.assert_allclose(centred.spec.mean, raw.Y.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(scaled.spec.scale, raw.Y.std(axis=0), rtol=1e-12)
    np.testing.assert_array_equal(raw.spec.mean, 0.0)
    np.testing.assert_array_equal(raw.spec.scale, 1.0)
    np.testing.assert_allclose(scaled.spec.features_from_observations(scaled.Y)[:, scaled.spec.kept], raw.Y)


def test_feature_columns_describe_every_column(rng):
    obs = observations_from_clip(bvh_like(rng), root="heading_velocity", quaternion_features=True, scale=True)
    cols = obs.spec.columns
    assert len(cols) == obs.n_features
    assert [c.name for c in cols] == list(obs.spec.names)
    assert [c.kind for c in cols] == list(obs.spec.kinds)
    by_name = {c.name: c for c in cols}
    assert by_name["Hips/Zvelocity"].kind == "root_velocity" and by_name["Hips/Zvelocity"].joint == "Hips"
    assert by_name["Hips/Yposition"].kind == "root_height"
    assert by_name["Hips/heading_velocity"].kind == "heading_velocity"
    assert {by_name["Hips/Ztilt"].kind, by_name["Hips/Xtilt"].kind} == {"root_tilt"}
    assert by_name["Hips/tilt_qw"].kind == "root_tilt_quaternion"
    assert by_name["Spine/Xrotation"].channel == "Xrotation" and by_name["Spine/qx"].kind == "quaternion"
    assert "Hips/Zrotation" not in by_name  # heading mode replaces the root's Euler angles
    assert all(c.scale > 0 for c in cols)


# ------------------------------------------------------------------ heading-frame root
def test_heading_features_of_a_turning_walk():
    """A root walking forward at 2 units/frame while turning 0.01 rad/frame: constant features."""
    n, speed, turn = 40, 2.0, 0.01
    psi = 0.3 + turn * np.arange(n)
    step = np.stack([speed * np.cos(psi), speed * np.sin(psi)], axis=1)  # (z, x) components for Y up
    zx = np.cumsum(step, axis=0)
    tilt = np.radians(np.stack([10 * np.sin(np.arange(n) / 5), 5 * np.cos(np.arange(n) / 7)], axis=1))
    q = quaternion_product(quaternion_from_euler(psi[:, None], "Y"), quaternion_from_euler(tilt, "ZX"))
    sk = Skeleton(("Hips",), [-1], [[0, 0, 0]], (POSITION_CHANNELS + ("Yrotation", "Xrotation", "Zrotation"),),
                  ("YXZ",), [ID4], up_axis="y")  # fmt: skip
    values = np.zeros((n, 6))
    values[:, 0], values[:, 1], values[:, 2] = zx[:, 1], 90.0 + np.sin(np.arange(n)), zx[:, 0]
    values[:, 3:] = np.degrees(euler_from_quaternion(q, "YXZ"))
    clip = Clip(sk, values, 1 / 30)
    obs = observations_from_clip(clip, root="heading_velocity", drop_constant=False, center=False)
    names = obs.spec.names
    Y = obs.Y
    np.testing.assert_allclose(Y[:, names.index("Hips/Zvelocity")], speed, atol=1e-12)
    np.testing.assert_allclose(Y[:, names.index("Hips/Xvelocity")], 0.0, atol=1e-12)
    np.testing.assert_allclose(Y[:, names.index("Hips/heading_velocity")], turn, atol=1e-12)
    np.testing.assert_allclose(Y[:, names.index("Hips/Yposition")], values[:, 1])
    np.testing.assert_allclose(Y[:, [names.index("Hips/Ztilt"), names.index("Hips/Xtilt")]], tilt, atol=1e-12)
    positions, headings = root_trajectory(obs)
    np.testing.assert_allclose(headings, psi, atol=1e-12)
    np.testing.assert_allclose(positions[:, [2, 0]], zx, atol=1e-10)
    assert_same_motion(clip, clip_from_observations(obs))


@pytest.mark.parametrize("up", ["x", "y", "z"])
def test_heading_features_ignore_where_and_which_way(rng, up):
    """Turning the whole motion about the up axis and moving it leaves the heading-mode Y unchanged."""
    clip = bvh_like(rng, up=up)
    u = "xyz".index(up)
    alpha = 2.1
    turn = quaternion_from_euler([alpha], up.upper())
    c, s = np.cos(alpha), np.sin(alpha)
    R = np.eye(3)
    h1, h2 = (u + 1) % 3, (u + 2) % 3
    R[h1, h1], R[h1, h2], R[h2, h1], R[h2, h2] = c, -s, s, c
    values = np.array(clip.values)
    values[:, :3] = clip.values[:, :3] @ R.T + rng.normal(size=3) * 100.0 * (np.arange(3) != u)
    q_root = quaternion_from_euler(np.radians(clip.values[:, 3:6]), "ZYX")
    values[:, 3:6] = np.degrees(euler_from_quaternion(quaternion_product(turn, q_root), "ZYX"))
    moved = clip.with_values(values)
    np.testing.assert_allclose(
        joint_positions(moved) - moved.values[:, None, :3],
        (joint_positions(clip) - clip.values[:, None, :3]) @ R.T,
        atol=1e-9,
    )
    a = observations_from_clip(clip, root="heading_velocity", drop_constant=False, center=False)
    b = observations_from_clip(moved, root="heading_velocity", drop_constant=False, center=False)
    np.testing.assert_allclose(b.Y, a.Y, atol=1e-9)
    turned = b.spec.initial_headings[0] - a.spec.initial_headings[0] - alpha
    assert abs((turned + np.pi) % (2 * np.pi) - np.pi) < 1e-9  # the heading turned by alpha
    # moved's root angles are principal-branch per frame; the decoder picks a continuous branch
    assert_same_motion(moved, clip_from_observations(b), euler_exact=False)


def test_decoding_continues_from_a_given_state(rng):
    clip = asf_like(rng)
    obs = observations_from_clip(clip, root="heading_velocity")
    positions, headings = root_trajectory(obs)
    k = 30
    tail = clip_from_observations(
        obs.Y[k:], obs.spec, initial_position=positions[k - 1], initial_heading=headings[k - 1]
    )
    np.testing.assert_allclose(joint_positions(tail), joint_positions(clip)[k:], atol=1e-9)
    np.testing.assert_allclose(positions, joint_positions(clip)[:, 0], atol=1e-9)


def test_absolute_root_trajectory(rng):
    clip = bvh_like(rng)
    obs = observations_from_clip(clip)
    positions, headings = root_trajectory(obs)
    np.testing.assert_allclose(positions, clip.values[:, :3], atol=1e-12)
    np.testing.assert_array_equal(headings, 0.0)


# ------------------------------------------------------------------ rotations from quaternions
@pytest.mark.parametrize("seq", ["".join(p) for p in itertools.permutations("xyz")] + ["XYZ", "ZXY", "YZX", "ZYX"])
def test_continuous_euler_crosses_the_middle_limit(rng, seq):
    """A middle angle that goes past 90°: the decoded angles stay continuous and name the same rotation."""
    n = 200
    angles = np.stack([np.linspace(-3, 9, n), np.linspace(0.2, 2.8, n), np.linspace(2, -5, n)], axis=1)
    q = quaternion_from_euler(angles, seq)
    out = _continuous_euler(q, seq, reference=angles[0])
    assert np.abs(np.diff(out, axis=0)).max() < 0.1
    np.testing.assert_allclose(out, angles, atol=1e-9)
    assert_quaternion_equal(quaternion_from_euler(out, seq), q, atol=1e-12)


@pytest.mark.parametrize("seq", ["x", "Y", "xz", "ZX", "yx"])
def test_continuous_euler_of_short_sequences(seq):
    n = 100
    angles = np.stack([np.linspace(-4, 4, n), np.linspace(3, -3, n)], axis=1)[:, : len(seq)]
    q = quaternion_from_euler(angles, seq)
    out = _continuous_euler(q, seq, reference=angles[0])
    np.testing.assert_allclose(out, angles, atol=1e-9)


# ------------------------------------------------------------------ stacking
def test_stack_two_clips_of_one_skeleton(rng):
    clip = bvh_like(rng, n=90)
    a, b = clip.subsample(1, 0, 50), Clip(clip.skeleton, clip.values[50:], clip.frame_time, "second.bvh")
    obs = stack_observations([a, b], root="heading_velocity", quaternion_features=True)
    assert obs.n_sequences == 2
    np.testing.assert_array_equal(obs.sequence_starts, [0, 50])
    np.testing.assert_array_equal(obs.sequence_lengths, [50, 40])
    assert obs.spec.sources == (a.source, "second.bvh")
    np.testing.assert_allclose(obs.Y.mean(axis=0), 0.0, atol=1e-10)  # one mean for all rows
    for original, back in zip([a, b], clips_from_observations(obs), strict=True):
        assert_same_motion(original, back)
    single = observations_from_clip(b, root="heading_velocity", quaternion_features=True, drop_constant=False)
    # per-sequence features: the second sequence alone has the same (uncentred) rows
    full_b = obs.spec.features_from_observations(obs.sequence(1))
    np.testing.assert_allclose(full_b, single.spec.features_from_observations(single.Y), atol=1e-10)
    with pytest.raises(ValueError, match="2 sequences; pass sequence"):
        clip_from_observations(obs)


def test_stack_refuses_other_skeletons_and_rates(rng):
    a = bvh_like(rng)
    b = bvh_like(np.random.default_rng(1))  # other offsets
    b = Clip(b.skeleton, b.values, b.frame_time, "other.bvh")
    with pytest.raises(ValueError, match=r"clip 1 \(other\.bvh\).*clip 0 \(bvh_like\.bvh\).*offsets"):
        stack_observations([a, b])
    c = Clip(a.skeleton, a.values, 1 / 30, "slow.bvh")
    with pytest.raises(ValueError, match=r"slow\.bvh.*frame time"):
        stack_observations([a, c])
    with pytest.raises(ValueError, match="joint names"):
        stack_observations([a, markers(rng)])
    with pytest.raises(ValueError, match="at least one clip"):
        stack_observations([])


# ------------------------------------------------------------------ markers and missing data
def test_marker_clips_give_position_features(rng):
    clip = markers(rng)
    obs = observations_from_clip(clip)
    assert set(obs.spec.kinds) == {"position"} and obs.n_features == 15
    assert_same_motion(clip, clip_from_observations(obs))
    with pytest.raises(ValueError, match="marker clip has none"):
        observations_from_clip(clip, root="heading_velocity")


def test_missing_markers_are_refused_or_filled(rng):
    clip = markers(rng)
    values = np.array(clip.values)
    values[10:14, 3:6] = np.nan  # M1 missing for 4 frames
    values[0:2, 6] = np.nan  # M2 x missing at the start
    values[:, 12:15] = np.nan  # M4 never seen
    gappy = clip.with_values(values)
    with pytest.raises(ValueError, match=r"M1/Xposition, 4 frames from frame 10.*max_gap=4"):
        observations_from_clip(gappy)
    with pytest.raises(ValueError, match="max_gap=4"):
        observations_from_clip(gappy, max_gap=3)
    obs = observations_from_clip(gappy, max_gap=4)
    assert obs.n_features == 12 and "M4/Xposition" in obs.spec.constant_columns
    filled = np.isnan(values) & ~np.isnan(values).all(axis=0)
    np.testing.assert_array_equal(obs.filled, filled)
    back = clip_from_observations(obs)
    valid = ~np.isnan(values)
    np.testing.assert_allclose(back.values[valid], values[valid], atol=1e-9)
    assert np.isnan(back.values[:, 12:15]).all()  # never seen, still missing
    expected = values[9, 3] + (values[14, 3] - values[9, 3]) * np.arange(1, 5) / 5  # linear in the gap
    np.testing.assert_allclose(back.values[10:14, 3], expected, atol=1e-9)
    np.testing.assert_allclose(back.values[0:2, 6], values[2, 6], atol=1e-9)  # held at the start
    assert observations_from_clip(gappy, max_gap=None).n_features == 12


def test_nan_rotations_are_refused(rng):
    clip = bvh_like(rng)
    values = np.array(clip.values)
    values[5, 8] = np.nan
    with pytest.raises(ValueError, match="rotation channel Spine/Yrotation holds NaN.*keep_missing"):
        observations_from_clip(clip.with_values(values), max_gap=None)


def test_missing_markers_can_stay_missing(rng):
    clip = markers(rng)
    values = np.array(clip.values)
    values[10:14, 3:6] = np.nan  # M1 missing for 4 frames
    values[0:2, 6] = np.nan  # M2 x missing at the start: 2 frames, filled with max_gap=2
    values[:, 12:15] = np.nan  # M4 never seen: a column of NaN, not dropped
    obs = observations_from_clip(clip.with_values(values), keep_missing=True, max_gap=2, center=False)
    assert obs.n_features == 15
    expected = np.isnan(values)
    expected[0:2, 6] = False
    np.testing.assert_array_equal(~obs.observed, expected)
    assert obs.filled[0:2, 6].all() and obs.filled.sum() == 2  # the short gap, interpolated
    seen = ~np.isnan(values)
    np.testing.assert_array_equal(obs.Y[seen], values[seen])
    np.testing.assert_allclose(obs.Y[0:2, 6], values[2, 6])  # held at the start
    centred = observations_from_clip(clip.with_values(values), keep_missing=True, drop_constant=True)
    np.testing.assert_allclose(np.nanmean(centred.Y[:, :12], axis=0), 0.0, atol=1e-9)  # means of observed entries
    assert np.isnan(centred.Y[:, 12:]).all()


@pytest.mark.parametrize("root", ["absolute", "heading_velocity"])
def test_features_of_missing_rotations_are_missing(rng, root):
    clip = bvh_like(rng)
    sk = clip.skeleton
    values = np.array(clip.values)
    spine = sk.joint_index("Spine")
    values[5:8, sk.channel_starts[spine] + 1] = np.nan  # one Euler channel of the spine
    root_joint = int(np.flatnonzero(sk.parents < 0)[0])
    values[12, sk.channel_columns(root_joint, "rotation")] = np.nan  # the root's rotation in one frame
    obs = observations_from_clip(clip.with_values(values), root=root, keep_missing=True, quaternion_features=True,
                                 drop_constant=False, center=False)  # fmt: skip
    complete = observations_from_clip(clip, root=root, quaternion_features=True, drop_constant=False, center=False)
    missing = ~obs.observed
    names = np.array(obs.spec.names)
    for col in np.flatnonzero(missing.any(axis=0)):
        rows = np.flatnonzero(missing[:, col])
        name = names[col]
        if name.startswith("Spine/"):
            assert set(rows) == {5, 6, 7}, name
            own = f"Spine/{sk.channels[spine][1]}"
            assert name == own or name.startswith("Spine/q"), name  # its own Euler column, the quaternion
        else:
            assert name.startswith(f"{sk.joint_names[root_joint]}/"), name
            rate = obs.spec.kinds[col] in ("root_velocity", "heading_velocity")
            assert set(rows) == ({12, 13} if rate else {12}), name  # a rate needs the frame before too
    quaternion = [i for i, n in enumerate(names) if n.startswith("Spine/q")]
    assert quaternion and missing[5:8][:, quaternion].all()
    np.testing.assert_allclose(obs.Y[~missing], complete.Y[~missing], atol=1e-9)  # the rest is as if complete


# ------------------------------------------------------------------ serialisation
@pytest.mark.parametrize("root", ["absolute", "heading_velocity"])
def test_spec_round_trips_through_npz_and_json(rng, tmp_path, root):
    clip = asf_like(rng)
    obs = observations_from_clip(clip, root=root, quaternion_features=True, scale=True)
    d = obs.spec.to_dict()
    arrays = {k: v for k, v in d.items() if isinstance(v, np.ndarray)}
    meta = {k: v for k, v in d.items() if not isinstance(v, np.ndarray)}
    assert all(a.dtype != object for a in arrays.values())
    np.savez(tmp_path / "spec.npz", **arrays)
    (tmp_path / "spec.json").write_text(json.dumps(meta))
    with np.load(tmp_path / "spec.npz", allow_pickle=False) as z:
        loaded = {k: z[k] for k in z.files}
    loaded.update(json.loads((tmp_path / "spec.json").read_text()))
    spec = FeatureSpec.from_dict(loaded)
    assert spec.names == obs.spec.names and spec.root == root
    assert_same_motion(clip, clip_from_observations(obs.Y, spec))
    # all-JSON (arrays as lists) works too
    as_lists = json.loads(json.dumps({k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in d.items()}))
    assert_same_motion(clip, clip_from_observations(obs.Y, FeatureSpec.from_dict(as_lists)))


def test_spec_from_dict_refuses_other_things(rng):
    d = observations_from_clip(bvh_like(rng)).spec.to_dict()
    with pytest.raises(ValueError, match="not a FeatureSpec"):
        FeatureSpec.from_dict({**d, "type": "something else"})
    with pytest.raises(ValueError, match="version"):
        FeatureSpec.from_dict({**d, "version": 99})
    with pytest.raises(ValueError, match="missing FeatureSpec entry 'mean'"):
        FeatureSpec.from_dict({k: v for k, v in d.items() if k != "mean"})
    with pytest.raises(ValueError, match="do not match the skeleton"):
        FeatureSpec.from_dict({**d, "all_names": d["all_names"][:-1]})


def test_skeleton_dict_round_trip(rng):
    sk = asf_like(rng).skeleton
    back = skeleton_from_dict(json.loads(json.dumps({k: v.tolist() if isinstance(v, np.ndarray) else v
                                                      for k, v in skeleton_to_dict(sk).items()})))  # fmt: skip
    for attr in ("joint_names", "channels", "euler_sequences", "offset_frame", "length_unit", "up_axis", "name",
                 "metres_per_unit"):  # fmt: skip
        assert getattr(back, attr) == getattr(sk, attr)
    for attr in ("parents", "offsets", "axis_rotations", "end_site_parents", "end_site_offsets"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(sk, attr))


# ------------------------------------------------------------------ validation
def test_bad_options_and_inputs(rng):
    clip = bvh_like(rng)
    with pytest.raises(ValueError, match="root"):
        observations_from_clip(clip, root="relative")
    with pytest.raises(ValueError, match="max_gap"):
        observations_from_clip(clip, max_gap=-1)
    with pytest.raises(ValueError, match="quaternion_features or rotation_vector_features"):
        observations_from_clip(clip, euler_features=False)
    with pytest.raises(ValueError, match="Clip"):
        stack_observations([clip, clip.values])
    obs = observations_from_clip(clip, quaternion_features=True, euler_features=False, center=False)
    with pytest.raises(ValueError, match=r"expected shape \(frames, "):
        clip_from_observations(obs.Y[:, :-1], obs.spec)
    with pytest.raises(ValueError, match="finite"):
        clip_from_observations(np.full_like(obs.Y, np.nan), obs.spec)
    with pytest.raises(ValueError, match="spec"):
        clip_from_observations(obs.Y)
    with pytest.raises(ValueError, match="zero norm"):
        clip_from_observations(np.zeros_like(obs.Y), obs.spec)
    with pytest.raises(ValueError, match="sequence"):
        clip_from_observations(obs, sequence=3)
    with pytest.raises(ValueError, match="heading_velocity' observations only"):
        clip_from_observations(obs.Y, obs.spec, initial_position=[1.0, 2.0, 3.0])
    heading = observations_from_clip(clip, root="heading_velocity")
    with pytest.raises(ValueError, match="initial_position"):
        clip_from_observations(heading, initial_position=[1.0, 2.0])
    with pytest.raises(ValueError, match="initial_heading"):
        clip_from_observations(heading, initial_heading=float("nan"))
    with pytest.raises(ValueError, match="sequence_starts"):
        Observations(obs.Y, obs.spec, [1], obs.filled)


# ------------------------------------------------------------------ real clips
REAL_BVH = [
    "bandai1_run_normal_001.bvh",
    "bandai1_walk_normal_002.bvh",
    "bandai2_run_normal_001.bvh",
    "bvhtoolbox_walk01.bvh",
    "cmu_131_01_walk.bvh",
    "cmu_131_03_hop.bvh",
    "cmu_derived_iclone_002_03_run.bvh",
    "xia/depressed_13_000.bvh",
    "xia/depressed_18_000.bvh",
    "xia/neutral_16_000.bvh",
    "xia/sexy_01_000.bvh",
    "xia/sexy_01_001.bvh",
    "xia/strutting_01_000.bvh",
]
REAL_AMC = ["02_01.amc", "07_01.amc", "07_02.amc", "backflip.amc", "pirouette.amc"]
REAL_C3D = ["Dance.c3d", "Eb015pi.c3d", "Eb015pr.c3d", "ezc3d_Optotrak.c3d", "ezc3d_Qualisys.c3d", "golfswing.c3d"]
REAL_SKELETAL = [f"bvh/{n}" for n in REAL_BVH] + [f"asfamc/{n}" for n in REAL_AMC]
REAL = REAL_SKELETAL + [f"c3d/{n}" for n in REAL_C3D]


@pytest.fixture(scope="module")
def real_clips(mocap_data: Path) -> dict[str, Clip]:
    clips = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the deliberately malformed C3D files
        for name in REAL:
            clips[name] = load_clip(mocap_data / name)
    return clips


def test_every_real_clip_is_listed(mocap_data):
    found = sorted(
        str(p.relative_to(mocap_data)) for ext in ("bvh", "amc", "c3d") for p in mocap_data.rglob(f"*.{ext}")
    )
    assert found == sorted(REAL)


@pytest.mark.parametrize("name", REAL_SKELETAL)
@pytest.mark.parametrize("root", ["absolute", "heading_velocity"])
def test_real_round_trip(real_clips, name, root):
    """Observations → FeatureSpec → clip → FK gives the original joint positions within 1e-9 (file units)."""
    clip = real_clips[name]
    for quaternion_features, euler_features in FEATURE_OPTIONS:
        obs = observations_from_clip(
            clip, root=root, quaternion_features=quaternion_features, euler_features=euler_features
        )
        back = clip_from_observations(obs)
        # From quaternions the Euler triple may be the other branch of the same rotation (CMU BVH files);
        # a heading-frame root near gimbal lock too (Xia walks: the file jumps branch at pitch 90°).
        assert_same_motion(clip, back, euler_exact=euler_features, root_branch_free=root == "heading_velocity")


@pytest.mark.parametrize("name", REAL_SKELETAL)
@pytest.mark.parametrize("root", ["absolute", "heading_velocity"])
def test_real_round_trip_from_rotation_vectors(real_clips, name, root):
    clip = real_clips[name]
    obs = observations_from_clip(clip, root=root, euler_features=False, rotation_vector_features=True)
    assert "rotation" not in obs.spec.kinds and "rotation_vector" in obs.spec.kinds
    heading = root == "heading_velocity"
    assert_same_motion(clip, clip_from_observations(obs), euler_exact=False, root_branch_free=heading)


@pytest.mark.parametrize("name", [f"c3d/{n}" for n in REAL_C3D])
def test_real_marker_round_trip(real_clips, name):
    clip = real_clips[name]
    with pytest.raises(ValueError, match="marker clip"):
        observations_from_clip(clip, root="heading_velocity")
    obs = observations_from_clip(clip, max_gap=None)  # Eb015 has a 47-frame gap, Optotrak unseen markers
    back = clip_from_observations(obs)
    valid = ~np.isnan(clip.values)
    np.testing.assert_allclose(back.values[valid], clip.values[valid], rtol=0, atol=1e-9)
    p0, p1 = joint_positions(clip), joint_positions(back)
    np.testing.assert_allclose(p1[~np.isnan(p0)], p0[~np.isnan(p0)], rtol=0, atol=1e-9)
    never_seen = np.isnan(clip.values).all(axis=0)
    assert np.array_equal(np.isnan(back.values), np.broadcast_to(never_seen, clip.values.shape))
    np.testing.assert_array_equal(obs.filled, np.isnan(clip.values) & ~never_seen)


def test_real_wang_walks_stack(real_clips):
    a, b = real_clips["asfamc/07_01.amc"], real_clips["asfamc/07_02.amc"]
    obs = stack_observations([a, b], root="heading_velocity")
    np.testing.assert_array_equal(obs.sequence_lengths, [316, 329])
    for clip, back in zip([a, b], clips_from_observations(obs), strict=True):
        assert_same_motion(clip, back)
    with pytest.raises(ValueError, match=r"02_01\.amc.*07_01\.amc.*offsets"):
        stack_observations([a, real_clips["asfamc/02_01.amc"]])


@pytest.mark.parametrize("root", ["absolute", "heading_velocity"])
@pytest.mark.parametrize("quaternion_features, euler_features", FEATURE_OPTIONS)
def test_perturbed_rows_still_decode(rng, root, quaternion_features, euler_features):
    """Rows that no clip produced (model predictions) decode to a finite clip of the same skeleton."""
    clip = asf_like(rng)
    obs = observations_from_clip(
        clip, root=root, quaternion_features=quaternion_features, euler_features=euler_features, scale=True
    )
    noisy = obs.Y + 0.3 * rng.standard_normal(obs.Y.shape)
    back = clip_from_observations(noisy, obs.spec)
    assert back.n_frames == clip.n_frames and np.all(np.isfinite(back.values))
    assert np.all(np.isfinite(joint_positions(back)))
