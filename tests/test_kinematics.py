"""Forward kinematics: hand-computed poses, a naive reference, and an independent BVH reader."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocap_gpdm.geometry import quaternion_from_euler, rotation_translation_from_dual_quaternion
from mocap_gpdm.geometry.testing import assert_quaternion_equal
from mocap_gpdm.io import Clip, Skeleton, read_bvh
from mocap_gpdm.kinematics import (
    forward_kinematics,
    joint_poses,
    joint_positions,
    local_and_world_poses,
    local_offsets,
    local_rotations,
)

with warnings.catch_warnings():  # bvhio imports PyGLM as `glm`, which PyGLM announces it will deprecate
    warnings.simplefilter("ignore", PendingDeprecationWarning)
    import bvhio  # the test extra (pyproject.toml): an independent BVH reader

IDENTITY = [1.0, 0.0, 0.0, 0.0]
ROT = {"x": "Xrotation", "y": "Yrotation", "z": "Zrotation"}
POS = {"x": "Xposition", "y": "Yposition", "z": "Zposition"}


def make_clip(parents, offsets, channels, values, *, seqs=None, frame="parent", axis=None, ends=((), ())) -> Clip:
    """A clip from compact specs; ``seqs`` defaults to the intrinsic BVH reading of the channels."""
    if seqs is None:
        seqs = ["".join(c[0] for c in ch if c.endswith("rotation")) for ch in channels]
    n = len(parents)
    sk = Skeleton(
        joint_names=tuple(f"j{k}" for k in range(n)), parents=parents, offsets=offsets, channels=tuple(channels),
        euler_sequences=tuple(seqs), axis_rotations=np.tile(IDENTITY, (n, 1)) if axis is None else axis,
        offset_frame=frame, end_site_parents=list(ends[0]), end_site_offsets=np.reshape(ends[1], (-1, 3)),
    )  # fmt: skip
    return Clip(sk, np.atleast_2d(np.asarray(values, dtype=float)), 1 / 30)


# --------------------------------------------------------------------------- hand-computed poses
def test_bvh_intrinsic_order_and_end_site():
    """R = Rz(90) Rx(90): the child offset (0, 1, 0) goes to (0, 0, 1); the end site (1, 0, 0) to (0, 1, 0)."""
    clip = make_clip([-1, 0], [[0, 0, 0], [0, 1, 0]], [("Zrotation", "Xrotation", "Yrotation"), ()], [90, 90, 0],
                     ends=([1], [[1, 0, 0]]))  # fmt: skip
    p = joint_positions(clip, end_sites=True)
    np.testing.assert_allclose(p[0], [[0, 0, 0], [0, 0, 1], [0, 1, 1]], atol=1e-12)
    assert joint_positions(clip).shape == (1, 2, 3)
    # The other order, R = Rx(90) Rz(90), sends (0, 1, 0) to (-1, 0, 0).
    other = make_clip([-1, 0], [[0, 0, 0], [0, 1, 0]], [("Xrotation", "Zrotation"), ()], [90, 90])
    np.testing.assert_allclose(joint_positions(other)[0, 1], [-1, 0, 0], atol=1e-12)


def test_parent_frame_chain():
    """BVH: a joint's offset turns with its parent, not itself."""
    clip = make_clip([-1, 0, 1], [[5, 0, 0], [1, 0, 0], [1, 0, 0]], [(), ("Zrotation",), ()], [90])
    np.testing.assert_allclose(joint_positions(clip)[0], [[5, 0, 0], [6, 0, 0], [6, 1, 0]], atol=1e-12)


def test_joint_frame_chain():
    """ASF: positions are bone tips, so a bone's own rotation turns its offset."""
    clip = make_clip([-1, 0, 1], [[5, 0, 0], [1, 0, 0], [1, 0, 0]], [(), ("Zrotation",), ()], [90],
                     seqs=["", "z", ""], frame="joint")  # fmt: skip
    np.testing.assert_allclose(joint_positions(clip)[0], [[5, 0, 0], [5, 1, 0], [5, 2, 0]], atol=1e-12)


def test_asf_axis_conjugation():
    """C = Rz(90), dof rx = 90: C Rx(90) C⁻¹ is a quarter turn about y, sending (1, 0, 0) to (0, 0, -1)."""
    axis = np.array([IDENTITY, quaternion_from_euler([0, 0, np.pi / 2], "xyz")])
    clip = make_clip([-1, 0], [[0, 0, 0], [1, 0, 0]], [(), ("Xrotation",)], [90], seqs=["", "x"], frame="joint",
                     axis=axis)  # fmt: skip
    np.testing.assert_allclose(joint_positions(clip)[0, 1], [0, 0, -1], atol=1e-12)
    assert_quaternion_equal(local_rotations(clip)[0, 1], [np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0], atol=1e-12)
    plain = make_clip([-1, 0], [[0, 0, 0], [1, 0, 0]], [(), ("Xrotation",)], [90], seqs=["", "x"], frame="joint")
    np.testing.assert_allclose(joint_positions(plain)[0, 1], [1, 0, 0], atol=1e-12)


def test_asf_axis_on_the_root():
    axis = np.array([quaternion_from_euler([0, 0, np.pi / 2], "xyz")])
    clip = make_clip([-1], [[0, 0, 0]], [("Xrotation",)], [90], seqs=["x"], frame="joint", axis=axis)
    assert_quaternion_equal(local_rotations(clip)[0, 0], [np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0], atol=1e-12)


def test_position_channels_replace_offset_components():
    clip = make_clip([-1, 0], [[0, 0, 0], [1, 2, 3]], [("Zrotation",), ("Yposition",)], [[0, 5], [90, 5]])
    np.testing.assert_allclose(local_offsets(clip)[:, 1], [[1, 5, 3], [1, 5, 3]])
    np.testing.assert_allclose(joint_positions(clip)[:, 1], [[1, 5, 3], [-5, 1, 3]], atol=1e-12)
    root = make_clip([-1], [[7, 8, 9]], [("Zposition", "Xposition")], [[1, 2]])
    np.testing.assert_allclose(joint_positions(root)[0, 0], [2, 8, 1])


def test_marker_clip_gives_the_markers_and_keeps_nan():
    values = np.array([[1, 2, 3, 4, 5, 6], [np.nan, np.nan, np.nan, 7, 8, 9]])
    xyz = ("Xposition", "Yposition", "Zposition")
    clip = make_clip([-1, -1], np.zeros((2, 3)), [xyz, xyz], values)
    assert clip.skeleton.is_marker_set
    p = joint_positions(clip)
    np.testing.assert_array_equal(p.reshape(2, 6), values)


def test_zero_frames():
    clip = make_clip([-1, 0], [[0, 0, 0], [0, 1, 0]], [("Zrotation",), ()], np.zeros((0, 1)))
    assert joint_positions(clip, end_sites=True).shape == (0, 2, 3)
    assert joint_poses(clip).shape == (0, 2, 8)


def test_not_a_clip():
    with pytest.raises(TypeError, match="Clip"):
        joint_positions(np.zeros((3, 3)))  # type: ignore[arg-type]


# --------------------------------------------------------------------------- reference implementation
def random_clip(rng: np.random.Generator, frame: str, n_joints: int = 9, n_frames: int = 6) -> Clip:
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, n_joints)]
    channels, seqs = [], []
    for _ in range(n_joints):
        axes = list(rng.permutation(list("xyz"))[: rng.integers(0, 4)])
        pos = [POS[a] for a in rng.permutation(list("xyz"))[: rng.integers(0, 4)]]
        ch = pos + [ROT[a] for a in axes]
        ch = tuple(rng.permutation(ch)) if frame == "parent" else tuple(ch)  # BVH: any interleaving
        channels.append(ch)
        # BVH: intrinsic in channel order; ASF: extrinsic in dof order.
        seqs.append("".join(c[0] if frame == "parent" else c[0].lower() for c in ch if c.endswith("rotation")))
    if frame == "joint":  # ASF: position channels on the root only
        channels = [channels[0]] + [tuple(c for c in ch if c.endswith("rotation")) for ch in channels[1:]]
    axis = Rotation.random(n_joints, random_state=rng).as_quat(scalar_first=True) if frame == "joint" else None
    n_channels = sum(len(c) for c in channels)
    values = rng.uniform(-180, 180, size=(n_frames, n_channels))
    return make_clip(parents, rng.normal(size=(n_joints, 3)), channels, values, seqs=seqs, frame=frame, axis=axis)


def naive_positions(clip: Clip) -> np.ndarray:
    """One frame and one joint at a time with scipy rotations: the rules of core/clip.py read literally."""
    sk = clip.skeleton
    out = np.empty((clip.n_frames, sk.n_joints, 3))
    for f in range(clip.n_frames):
        world: list[Rotation] = []
        for j in range(sk.n_joints):
            vals = dict(zip(sk.channels[j], clip.joint_values(j)[f], strict=True))
            seq = sk.euler_sequences[j]
            local = (
                Rotation.from_euler(seq, [vals[ROT[a.lower()]] for a in seq], degrees=True)
                if seq
                else Rotation.identity()
            )
            c = Rotation.from_quat(sk.axis_rotations[j], scalar_first=True)
            local = c * local * c.inv()
            offset = np.array([vals.get(POS[a], sk.offsets[j, k]) for k, a in enumerate("xyz")])
            p = sk.parents[j]
            if p < 0:
                world.append(local)
                out[f, j] = offset
            else:
                world.append(world[p] * local)
                turn = world[j] if sk.offset_frame == "joint" else world[p]
                out[f, j] = out[f, p] + turn.apply(offset)
    return out


@pytest.mark.parametrize("frame", ["parent", "joint"])
@pytest.mark.parametrize("case", range(5))
def test_matches_naive_per_frame_reference(frame, case):
    rng = np.random.default_rng([20261212, case])
    clip = random_clip(rng, frame)
    np.testing.assert_allclose(joint_positions(clip), naive_positions(clip), atol=1e-10)


def test_poses_agree_with_positions_and_rotations(rng):
    clip = random_clip(rng, "joint")
    q, p = forward_kinematics(clip)
    dq = joint_poses(clip)
    q2, t2 = rotation_translation_from_dual_quaternion(dq)
    assert_quaternion_equal(q2, q, atol=1e-12)
    np.testing.assert_allclose(t2, p, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(local_rotations(clip), axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("...i,...i->...", dq[..., :4], dq[..., 4:]), 0.0, atol=1e-12)
    local_q, world_q, world_p = local_and_world_poses(clip)  # the same numbers, the rotations computed once
    np.testing.assert_array_equal(world_p, p)
    np.testing.assert_array_equal(world_q, q)
    np.testing.assert_array_equal(local_q, local_rotations(clip))


# --------------------------------------------------------------------------- an independent published reader
def bvhio_positions(path, names, every: int) -> np.ndarray:
    root = bvhio.readAsHierarchy(str(path))
    layout = [joint for joint, _, _ in root.layout()]
    by_name = {joint.Name: joint for joint in layout}
    frames = range(0, len(root.Keyframes), every)
    out = np.empty((len(frames), len(names), 3))
    for i, f in enumerate(frames):
        root.loadPose(f)
        out[i] = [tuple(by_name[n].PositionWorld) for n in names]
    return out


@pytest.mark.parametrize(
    ("name", "every"),
    [("cmu_131_01_walk.bvh", 25), ("bandai1_walk_normal_002.bvh", 1), ("bandai2_run_normal_001.bvh", 1),
     ("bvhtoolbox_walk01.bvh", 5), ("xia/neutral_16_000.bvh", 10)],
)  # fmt: skip
def test_positions_match_bvhio(mocap_data, name, every):
    """bvhio (PyPI) computes in float32 (PyGLM): agreement to ~1e-6 of the figure's size."""
    path = mocap_data / "bvh" / name
    clip = read_bvh(path).subsample(every)
    ours = joint_positions(clip)
    ref = bvhio_positions(path, clip.skeleton.joint_names, every)
    scale = np.abs(ours).max()
    assert np.abs(ours - ref).max() < 2e-6 * scale
