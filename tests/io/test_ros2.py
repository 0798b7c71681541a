"""The ROS 2 channels of the MCAP files, decoded by mcap_ros2 (independent of the project's reader):
the /tf transform tree composes to the forward kinematics, the message times, and the definitions."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocap_gpdm.io import load_clip, save_mcap
from mocap_gpdm.io._ros2 import POINTCLOUD2_MSG, TFMESSAGE_MSG
from mocap_gpdm.io.mcap import EPOCH_NS, FRAME_TOPIC, JOINTS_TOPIC, TF_TOPIC, WORLD_FRAME, tf_frame_names
from mocap_gpdm.kinematics import forward_kinematics, joint_positions
from tests.io.clips import mcap_through_rerun, real_clips

SAMPLE = Path(__file__).resolve().parents[2] / "data" / "sample_walk.bvh"
read_ros2_messages = pytest.importorskip("mcap_ros2.reader", reason="mcap-ros2-support (test extra)").read_ros2_messages


def _z_up_positions(clip) -> np.ndarray:
    xyz = joint_positions(clip) * clip.skeleton.metres_per_unit
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    return {"y": np.stack([x, -z, y], -1), "x": np.stack([-z, y, x], -1), "z": xyz}[clip.skeleton.up_axis]


def _z_up_rotations(clip) -> Rotation:
    """The forward kinematics' world rotations (frames × J), turned so that the file's up axis is z."""
    q = forward_kinematics(clip)[0].reshape(-1, 4)
    up = {"y": Rotation.from_euler("x", 90, degrees=True), "x": Rotation.from_euler("y", -90, degrees=True),
          "z": Rotation.identity()}[clip.skeleton.up_axis]  # fmt: skip
    return up * Rotation.from_quat(q[:, [1, 2, 3, 0]])


def _composed(messages, skeleton, rotations: list | None = None) -> np.ndarray:
    """World positions (frames, J, 3) composed from the transforms, by scipy's rotations (and the
    rotations, frame by frame and joint by joint, appended to ``rotations``)."""
    names = {f: j for j, f in enumerate(tf_frame_names(skeleton)[1])}
    out = np.empty((len(messages), skeleton.n_joints, 3))
    for k, msg in enumerate(messages):
        world: dict[str, tuple[Rotation, np.ndarray]] = {}
        for t in msg.transforms:  # parents precede children
            q, v = t.transform.rotation, t.transform.translation
            r, p = Rotation.from_quat([q.x, q.y, q.z, q.w]), np.array([v.x, v.y, v.z])
            if t.header.frame_id in world:
                rp, pp = world[t.header.frame_id]
                r, p = rp * r, pp + rp.apply(p)
            world[t.child_frame_id] = (r, p)
            out[k, names[t.child_frame_id]] = p
        if rotations is not None:
            rotations += [world[f][0] for f in tf_frame_names(skeleton)[1]]
    return out


def test_every_channel_decodes_and_the_transform_tree_is_the_forward_kinematics(mocap_data, tmp_path):
    for path, clip in real_clips(mocap_data):
        clip = clip.subsample(max(1, clip.n_frames // 15))
        out = save_mcap(clip, tmp_path / f"{path.stem}.mcap")
        by_topic = {FRAME_TOPIC: [], JOINTS_TOPIC: [], TF_TOPIC: []}
        for m in read_ros2_messages(str(out)):
            by_topic[m.channel.topic].append(m)
        assert all(len(v) == clip.n_frames for v in by_topic.values()), path
        times = np.array([m.log_time_ns for m in by_topic[TF_TOPIC]])
        expected = EPOCH_NS + np.round(np.arange(clip.n_frames) * clip.frame_time * 1e9).astype(np.int64)
        np.testing.assert_array_equal(times, expected)
        tfs = [m.ros_msg for m in by_topic[TF_TOPIC]]
        stamp = tfs[-1].transforms[0].header.stamp
        assert stamp.sec * 10**9 + stamp.nanosec == expected[-1]
        parents, children = tf_frame_names(clip.skeleton)
        assert [t.header.frame_id for t in tfs[0].transforms] == parents and all(parents) and all(children)
        assert [t.child_frame_id for t in tfs[0].transforms] == children
        truth = _z_up_positions(clip)
        rotations: list[Rotation] = []
        got = _composed(tfs, clip.skeleton, rotations)
        finite = np.isfinite(truth)  # missing markers stay missing
        assert np.array_equal(finite, np.isfinite(got)), path
        np.testing.assert_allclose(got[finite], truth[finite], atol=1e-9 * max(1.0, np.abs(truth[finite]).max()))
        # every joint's world rotation too, the leaves' included (they place no child)
        angle = (Rotation.concatenate(rotations).inv() * _z_up_rotations(clip)).magnitude()
        assert np.all(angle[np.isfinite(angle)] < 1e-9), path
        cloud = by_topic[JOINTS_TOPIC][0].ros_msg
        assert cloud.header.frame_id == WORLD_FRAME and cloud.width == clip.skeleton.n_joints


def test_the_world_frame_is_never_a_joints_name():
    clip = load_clip(SAMPLE)
    sk = clip.skeleton
    renamed = dataclasses.replace(sk, joint_names=(WORLD_FRAME, *sk.joint_names[1:]))
    parents, children = tf_frame_names(renamed)
    assert parents[0] == WORLD_FRAME + "_" and children[0] == WORLD_FRAME


def test_the_points_are_in_the_trees_world_frame_when_a_joint_is_called_world(tmp_path):
    clip = load_clip(SAMPLE).subsample(60)
    sk = clip.skeleton
    clip = dataclasses.replace(clip, skeleton=dataclasses.replace(sk, joint_names=(WORLD_FRAME, *sk.joint_names[1:])))
    out = save_mcap(clip, tmp_path / "walk.mcap")
    cloud = next(iter(read_ros2_messages(str(out), topics=[JOINTS_TOPIC]))).ros_msg
    tf = next(iter(read_ros2_messages(str(out), topics=[TF_TOPIC]))).ros_msg
    assert cloud.header.frame_id == tf.transforms[0].header.frame_id == WORLD_FRAME + "_"


def test_the_definitions_are_the_rosbags_typestores():
    typesys = pytest.importorskip("rosbags.typesys", reason="rosbags (test extra)")
    store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    assert TFMESSAGE_MSG == store.generate_msgdef("tf2_msgs/msg/TFMessage", ros_version=2)[0]
    assert POINTCLOUD2_MSG == store.generate_msgdef("sensor_msgs/msg/PointCloud2", ros_version=2)[0]


def test_a_chosen_start_time(tmp_path):
    clip = load_clip(SAMPLE).subsample(60)
    out = save_mcap(clip, tmp_path / "walk.mcap", start_ns=1_700_000_000 * 10**9)
    first = next(iter(read_ros2_messages(str(out), topics=[TF_TOPIC])))
    assert first.log_time_ns == 1_700_000_000 * 10**9
    with pytest.raises(ValueError, match="start_ns"):
        save_mcap(clip, tmp_path / "bad.mcap", start_ns=-1)


def test_rerun_reads_the_transform_tree(tmp_path, rerun_command):
    """rerun's own MCAP loader makes /tf a tree of Transform3D frames that composes to the forward kinematics
    (float32: rerun keeps translations and quaternions in single precision), on a timeline of real dates."""

    import pyarrow as pa

    clip = load_clip(SAMPLE).subsample(8)
    rows: dict[int, list] = {}
    for chunk in mcap_through_rerun(rerun_command, clip, tmp_path):
        batch = chunk.to_record_batch()
        if str(chunk.entity_path) != TF_TOPIC or "Transform3D:translation" not in batch.schema.names:
            continue
        times = batch.column("message_log_time").cast(pa.int64()).to_pylist()
        cols = [batch.column(f"Transform3D:{n}").to_pylist() for n in ("parent_frame", "child_frame", "translation",
                                                                         "quaternion")]  # fmt: skip
        for t, *values in zip(times, *cols, strict=True):
            rows.setdefault(t, []).append([v[0] for v in values])
    expected_times = EPOCH_NS + np.round(np.arange(clip.n_frames) * clip.frame_time * 1e9).astype(np.int64)
    assert sorted(rows) == expected_times.tolist()
    names = {f: j for j, f in enumerate(tf_frame_names(clip.skeleton)[1])}
    truth = _z_up_positions(clip)
    for k, t in enumerate(sorted(rows)):
        world = {}
        for parent, child, translation, quaternion in rows[t]:  # parents are logged before their children
            r, p = Rotation.from_quat(quaternion), np.asarray(translation, dtype=float)
            if parent in world:
                rp, pp = world[parent]
                r, p = rp * r, pp + rp.apply(p)
            world[child] = (r, p)
        got = np.array([world[c][1] for c in sorted(names, key=names.get)])
        np.testing.assert_allclose(got, truth[k], atol=2e-6)
