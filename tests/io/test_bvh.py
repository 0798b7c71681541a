"""BVH reader and writer: grammar variants, errors, round trips, and every real file."""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm.io import MocapFormatError, read_bvh, save_bvh, write_bvh
from mocap_gpdm.io.bvh import bvh_clip_from_clip, infer_length_unit, infer_up_axis
from mocap_gpdm.kinematics import joint_positions

SMALL = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 90 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 60 0
\t\t}
\t}
\tJOINT Leg
\t{
\t\tOFFSET 10 -5 0
\t\tCHANNELS 4 Yposition Xrotation Zrotation Zposition
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -85 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 90 2 0 0 0 10 20 30 -6 4 5 1
1.5 91 2.5 5 6 7 11 21 31 -7 4.5 5.5 2
"""


def write(tmp_path: Path, text: str, name: str = "clip.bvh", newline: str = "\n") -> Path:
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return path


# --------------------------------------------------------------------------- grammar
def test_small_file_layout(tmp_path):
    clip = read_bvh(write(tmp_path, SMALL))
    sk = clip.skeleton
    assert sk.joint_names == ("Hips", "Spine", "Leg")
    assert list(sk.parents) == [-1, 0, 0]
    assert sk.euler_sequences == ("ZXY", "ZYX", "XZ")
    assert sk.channels[2] == ("Yposition", "Xrotation", "Zrotation", "Zposition")
    assert sk.offset_frame == "parent"
    np.testing.assert_array_equal(sk.offsets, [[0, 90, 0], [0, 10, 0], [10, -5, 0]])
    np.testing.assert_array_equal(sk.end_site_parents, [1, 2])
    np.testing.assert_array_equal(sk.end_site_offsets, [[0, 60, 0], [0, -85, 0]])
    np.testing.assert_array_equal(sk.axis_rotations, np.tile([1.0, 0, 0, 0], (3, 1)))
    assert clip.n_frames == 2 and clip.frame_time == 0.0333333
    np.testing.assert_array_equal(clip.values[1], [1.5, 91, 2.5, 5, 6, 7, 11, 21, 31, -7, 4.5, 5.5, 2])
    assert sk.name == "clip" and clip.source.endswith("clip.bvh")


def test_height_170_is_cm_and_y_up(tmp_path):
    sk = read_bvh(write(tmp_path, SMALL)).skeleton  # head end site at 160, leg tip at 0
    assert (sk.length_unit, sk.metres_per_unit, sk.up_axis) == ("cm", 0.01, "y")


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_line_endings(tmp_path, newline):
    a = read_bvh(write(tmp_path, SMALL))
    b = read_bvh(write(tmp_path, SMALL, "crlf.bvh", newline))
    np.testing.assert_array_equal(a.values, b.values)
    assert a.skeleton.channels == b.skeleton.channels


def test_lenient_spellings(tmp_path):
    text = "\ufeff" + SMALL.replace("\t", "   ").replace(
        "Zrotation Yrotation Xrotation", "ZROTATION yrotation Xrotation"
    )
    text = text.replace("ROOT Hips\n{", "ROOT Hips {").replace("JOINT Leg", "JOINT Left Leg")
    text = text.replace("Frames: 2", "Frames:\t2").replace("1.5 91", "\n\n1.5 91")
    clip = read_bvh(write(tmp_path, text))
    assert clip.skeleton.joint_names == ("Hips", "Spine", "Left Leg")
    assert clip.skeleton.channels[1] == ("Zrotation", "Yrotation", "Xrotation")
    assert clip.n_frames == 2


def test_joint_without_channels_and_zero_frames(tmp_path):
    text = SMALL.replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 0")
    lines = text.split("MOTION")[0] + "MOTION\nFrames: 0\nFrame Time: 0.01\n"
    clip = read_bvh(write(tmp_path, lines))
    assert clip.n_frames == 0 and clip.skeleton.channels[1] == ()
    assert clip.values.shape == (0, 10)
    assert clip.skeleton.length_unit == "cm"  # measured on the rest pose


def test_position_channels_replace_offset(tmp_path):
    clip = read_bvh(write(tmp_path, SMALL))
    p = joint_positions(clip)
    # Frame 0: Hips at (1, 90, 2), unrotated; Leg's Y/Z offset replaced by -6 and 1.
    np.testing.assert_allclose(p[0, 0], [1, 90, 2])
    leg_local = clip.values[0, [9, 10, 11]]  # Yposition, Xrotation, Zrotation
    assert leg_local[0] == -6
    # Spine rotates with Hips (identity at frame 0): at Hips + (0, 10, 0).
    np.testing.assert_allclose(p[0, 1], [1, 100, 2])
    np.testing.assert_allclose(p[0, 2], [1 + 10, 90 - 6, 2 + 1])


# --------------------------------------------------------------------------- errors
ERRORS = [
    ("HIERARCHY", "HIERARCH", 1, "expected 'HIERARCHY'"),
    ("OFFSET 0 10 0", "OFFSET 0 10", 8, "expected 3 OFFSET values, got 2"),
    ("OFFSET 0 10 0", "OFFSET 0 10 0 4", 8, "expected 3 OFFSET values, got 4"),
    ("OFFSET 0 10 0", "OFFSET 0 1o 0", 8, "'1o' is not a plain decimal number"),
    ("OFFSET 0 10 0", "OFFSET 0 nan 0", 8, "'nan' is not a plain decimal number"),
    ("OFFSET 0 10 0", "OFFSET 0 1_0 0", 8, "'1_0' is not a plain decimal number"),
    ("OFFSET 0 10 0", "OFFSET 0 Infinity 0", 8, "'Infinity' is not a plain decimal number"),
    ("OFFSET 0 10 0", "OFFSET 0 1e999 0", 8, "'1e999' is too large"),
    ("OFFSET 0 10 0", "OFFSET 0 \u0661\u0660 0", 8, "is not a plain decimal number"),  # Arabic-Indic digits
    ("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Yrotation Wrotation", 9, "unknown channel"),
    ("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Yrotation", 9, "expected 3 channel names"),
    ("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS x Zrotation", 9, "not an integer"),
    ("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS +3 Zrotation Yrotation Xrotation", 9, "not an integer"),
    ("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Zrotation Xrotation", 9, "listed twice"),
    ("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 7 Zrotation", 9, "0 to 6 channels"),
    ("JOINT Leg", "JOINT Spine", 15, "used twice"),
    ("JOINT Leg", "JUNK Leg", 15, "unexpected 'JUNK'"),
    ("End Site\n\t\t{\n\t\t\tOFFSET 0 60 0", "End Sight\n\t\t{\n\t\t\tOFFSET 0 60 0", 10, "expected 'End Site'"),
    ("\t\t\tOFFSET 0 60 0\n", "\t\t\tOFFSET 0 60 0\n\t\t\tCHANNELS 1 Xrotation\n", 13, "End Site cannot have"),
    ("MOTION", "MOTIONS", 25, "unexpected 'MOTIONS'"),
    ("Frames: 2", "Frames: two", 26, "integer after 'Frames:'"),
    ("Frames: 2", "Frames: -2", 26, "non-negative integer after 'Frames:'"),
    ("Frames: 2", "Frames: 0_2", 26, "non-negative integer after 'Frames:'"),
    ("Frames: 2", "Frame: 2", 26, "expected 'Frames: <count>'"),
    ("Frame Time: 0.0333333", "Frame Time: 0", 27, "expected a frame time in (0, 60] seconds, got 0.0"),
    ("Frame Time: 0.0333333", "Frame Time: -0.1", 27, "expected a frame time in (0, 60] seconds"),
    ("Frame Time: 0.0333333", "Frame Time: 1e300", 27, "expected a frame time in (0, 60] seconds, got 1e+300"),
    ("Frame Time: 0.0333333", "Frame Time: 60.5", 27, "expected a frame time in (0, 60] seconds"),
    ("Frame Time: 0.0333333", "Frame Time: 1_000", 27, "'1_000' is not a plain decimal number"),
    ("Frame Time: 0.0333333", "Frame Time: 0.1 0.2", 27, "expected one number, got 2 tokens"),
    ("Frame Time: 0.0333333", "Frame Time: fast", 27, "not followed by a number"),
    ("Frame Time: 0.0333333", "FrameTime: 0.1", 27, "expected 'Frame Time:"),
    ("Frames: 2", "Frames: 3", 29, "only 2 motion lines"),
    ("Frames: 2", "Frames: 1", 29, "more motion lines"),
    ("1 90 2 0 0 0 10 20 30 -6 4 5 1", "1 90 2 0 0 0 10 20 30 -6 4 5", 28, "expected 13 values"),
    ("1 90 2 0 0 0 10 20 30 -6 4 5 1", "1 90 2 0 0 0 10 20 30 -6 4 5 x", 28, "value 13: 'x' is not"),
    ("1 90 2 0 0 0 10 20 30 -6 4 5 1", "1 90 2 0 0 0 10 20 30 -6 4 5 inf", 28, "'inf' is not a plain decimal"),
    ("1 90 2 0 0 0 10 20 30 -6 4 5 1", "1 90 2 0 0 0 10 20 30 -6 4 5 NaN", 28, "'NaN' is not a plain decimal"),
    ("1 90 2 0 0 0 10 20 30 -6 4 5 1", "1 90 2 0 0 0 10 20 30 -6 4 5 1_5", 28, "value 13: '1_5' is not a plain"),
    ("1 90 2 0 0 0 10 20 30 -6 4 5 1", "1 90 2 0 0 0 10 20 30 -6 4 5 1e400", 28, "value 13: '1e400' is too large"),
]


@pytest.mark.parametrize(("old", "new", "line", "message"), ERRORS, ids=[e[3] for e in ERRORS])
def test_errors_name_file_line_and_problem(tmp_path, old, new, line, message):
    assert old in SMALL
    path = write(tmp_path, SMALL.replace(old, new, 1))
    with pytest.raises(MocapFormatError) as info:
        read_bvh(path)
    err = info.value
    assert message in err.reason
    assert err.path == str(path) and err.line == line
    assert str(err).startswith(f"{path}:{line}: ")


def test_second_root_is_an_error(tmp_path):
    head = SMALL.split("MOTION")[0]
    second = head.replace("HIERARCHY\n", "").replace("Hips", "Hips2").replace("Spine", "S2").replace("Leg", "L2")
    path = write(tmp_path, head + second + "MOTION" + SMALL.split("MOTION")[1])
    with pytest.raises(MocapFormatError, match="second ROOT") as info:
        read_bvh(path)
    assert info.value.line == 25


@pytest.mark.parametrize(
    ("cut", "message"),
    [("\tJOINT Leg", "file ends inside the HIERARCHY"), ("MOTION\nFrames", "file ends after MOTION"),
     ("Frame Time", "expected 'Frame Time:'"), ("\n1.5 91", "only 1 motion lines")],
)  # fmt: skip
def test_truncated_files(tmp_path, cut, message):
    text = SMALL[: SMALL.index(cut) + (len("MOTION\n") if cut.startswith("MOTION") else 0)]
    with pytest.raises(MocapFormatError, match=message):
        read_bvh(write(tmp_path, text))


def test_missing_motion_and_binary_input(tmp_path):
    with pytest.raises(MocapFormatError, match="no MOTION"):
        read_bvh(write(tmp_path, SMALL.split("MOTION")[0]))
    path = tmp_path / "bin.bvh"
    path.write_bytes(b"HIERARCHY\x00\xff\xfe")
    with pytest.raises(MocapFormatError, match="NUL"):
        read_bvh(path)


def test_bad_arguments(tmp_path):
    path = write(tmp_path, SMALL)
    with pytest.raises(ValueError, match="length_unit"):
        read_bvh(path, length_unit="furlong")
    with pytest.raises(ValueError, match="up_axis"):
        read_bvh(path, up_axis="w")
    sk = read_bvh(path, length_unit="mm", up_axis="z").skeleton
    assert (sk.length_unit, sk.metres_per_unit, sk.up_axis) == ("mm", 0.001, "z")


# --------------------------------------------------------------------------- heuristics
@pytest.mark.parametrize(
    ("height", "unit"),
    [(1.7, "m"), (1.2, "m"), (30.0, "in/0.45"), (24.0, "in/0.45"), (68.0, "in"), (170.0, "cm"), (185.0, "cm"),
     (1750.0, "mm"), (1e-3, "unknown"), (1e6, "unknown"), (0.0, "unknown"), (float("nan"), "unknown")],
)  # fmt: skip
def test_unit_heuristic(height, unit):
    assert infer_length_unit(height)[0] == unit


def test_up_axis_heuristic():
    assert infer_up_axis(np.array([50.0, 170.0, 60.0])) == "y"
    assert infer_up_axis(np.array([50.0, 60.0, 170.0])) == "z"
    assert infer_up_axis(np.array([160.0, 150.0, 160.0])) == "y"  # no clear evidence: the BVH default


# --------------------------------------------------------------------------- writer
def assert_same_clip(a, b):
    sa, sb = a.skeleton, b.skeleton
    assert sa.joint_names == sb.joint_names
    assert sa.channels == sb.channels and sa.euler_sequences == sb.euler_sequences
    np.testing.assert_array_equal(sa.parents, sb.parents)
    np.testing.assert_array_equal(sa.offsets, sb.offsets)
    np.testing.assert_array_equal(sa.end_site_parents, sb.end_site_parents)
    np.testing.assert_array_equal(sa.end_site_offsets, sb.end_site_offsets)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.frame_time == b.frame_time


def test_round_trip_is_exact(tmp_path, rng):
    clip = read_bvh(write(tmp_path, SMALL))
    clip = clip.with_values(rng.normal(scale=100.0, size=(7, clip.skeleton.n_channels)))
    out = tmp_path / "out.bvh"
    write_bvh(clip, out)
    assert_same_clip(clip, read_bvh(out))


@pytest.mark.parametrize("seed", range(4))
def test_random_skeletons_round_trip(tmp_path, seed):
    """Random trees (not listed depth-first), random channel subsets and orders, end sites."""
    from mocap_gpdm.io import Clip, Skeleton

    rng = np.random.default_rng([20261212, seed])
    n = 12
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, n)]
    names = ("ROOT", "JOINT", "End", "Site", "OFFSET")  # keywords are valid joint names too
    kinds = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"]
    channels = tuple(tuple(rng.permutation(kinds)[: rng.integers(0, 7)]) for _ in range(n))
    sk = Skeleton(
        joint_names=tuple(names[j] if j < len(names) else f"joint {j}" for j in range(n)), parents=parents,
        offsets=rng.normal(scale=10, size=(n, 3)), channels=channels,
        euler_sequences=tuple("".join(c[0] for c in ch if c.endswith("rotation")) for ch in channels),
        axis_rotations=np.tile([1.0, 0, 0, 0], (n, 1)), end_site_parents=rng.integers(0, n, size=3),
        end_site_offsets=rng.normal(size=(3, 3)),
    )  # fmt: skip
    clip = Clip(sk, rng.normal(scale=90, size=(5, sk.n_channels)), 1 / 24)
    out = tmp_path / "random.bvh"
    write_bvh(clip, out)
    back = read_bvh(out)
    order = [back.skeleton.joint_index(name) for name in sk.joint_names]
    np.testing.assert_array_equal(back.skeleton.offsets[order], sk.offsets)
    assert [back.skeleton.channels[k] for k in order] == list(sk.channels)
    for j, k in enumerate(order):
        np.testing.assert_array_equal(back.joint_values(k), clip.joint_values(j))
    ours = joint_positions(clip, end_sites=True)
    theirs = joint_positions(back, end_sites=True)
    np.testing.assert_allclose(theirs[:, order], ours[:, :n], atol=1e-9)
    # End sites come back grouped by joint in depth-first order; compare them as sets per joint.
    for e, p in enumerate(sk.end_site_parents):
        k = order[p]
        mine = [n + f for f, q in enumerate(back.skeleton.end_site_parents) if q == k]
        assert any(np.allclose(theirs[:, m], ours[:, n + e], atol=1e-9) for m in mine)


def test_writer_orders_joints_depth_first(tmp_path):
    """A skeleton listed breadth-first is written depth-first, values permuted with it."""
    from mocap_gpdm.io import Clip, Skeleton

    sk = Skeleton(
        joint_names=("r", "a", "b", "a1"), parents=[-1, 0, 0, 1], offsets=np.eye(4, 3),
        channels=(("Xposition", "Yposition", "Zposition"), ("Xrotation",), ("Yrotation",), ("Zrotation",)),
        euler_sequences=("", "X", "Y", "Z"), axis_rotations=np.tile([1.0, 0, 0, 0], (4, 1)),
    )  # fmt: skip
    clip = Clip(sk, [[1, 2, 3, 10, 20, 30]], 0.01)
    out = tmp_path / "o.bvh"
    write_bvh(clip, out)
    back = read_bvh(out)
    assert back.skeleton.joint_names == ("r", "a", "a1", "b")
    np.testing.assert_array_equal(back.values, [[1, 2, 3, 10, 30, 20]])
    np.testing.assert_allclose(joint_positions(back)[:, [0, 1, 3, 2]], joint_positions(clip), atol=1e-12)


def test_write_is_atomic(tmp_path, monkeypatch):
    clip = read_bvh(write(tmp_path, SMALL))
    out = tmp_path / "target.bvh"
    out.write_text("old content")

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_bvh(clip, out)
    assert out.read_text() == "old content"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.bvh", "target.bvh"]
    monkeypatch.undo()
    write_bvh(clip, out)
    assert out.read_text().startswith("HIERARCHY\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.bvh", "target.bvh"]


def test_writer_refuses_what_bvh_cannot_hold(tmp_path):
    from mocap_gpdm.io import Clip, Skeleton

    clip = read_bvh(write(tmp_path, SMALL))
    bad = clip.values.copy()
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        write_bvh(clip.with_values(bad), tmp_path / "x.bvh")
    markers = Skeleton(("m1", "m2"), [-1, -1], np.zeros((2, 3)), (("Xposition",),) * 2, ("", ""),
                       np.tile([1.0, 0, 0, 0], (2, 1)))  # fmt: skip
    with pytest.raises(ValueError, match="one root"):
        save_bvh(Clip(markers, np.zeros((1, 2)), 0.1), tmp_path / "m.bvh")
    extrinsic = Skeleton(("r",), [-1], np.zeros((1, 3)), (("Xrotation", "Yrotation"),), ("xy",), [[1.0, 0, 0, 0]])
    with pytest.raises(ValueError, match="not BVH-shaped"):
        write_bvh(Clip(extrinsic, np.zeros((1, 2)), 0.1), tmp_path / "e.bvh")
    assert not list(tmp_path.glob("*.tmp"))


def test_extrinsic_clip_is_converted_by_save_bvh(tmp_path, rng):
    from mocap_gpdm.io import Clip, Skeleton

    six = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
    sk = Skeleton(
        ("r", "c"), [-1, 0], [[0, 0, 0], [0, 1, 0]], (six, ("Zrotation", "Xrotation")), ("xyz", "zx"),
        np.tile([1.0, 0, 0, 0], (2, 1)), end_site_parents=[1], end_site_offsets=[[0, 0, 2]],
    )  # fmt: skip
    clip = Clip(sk, rng.uniform(-170, 170, size=(5, 8)), 0.05)
    bvh_clip = read_bvh(write(tmp_path, SMALL))
    assert bvh_clip_from_clip(bvh_clip) is bvh_clip  # BVH-shaped clips pass through
    out = tmp_path / "conv.bvh"
    save_bvh(clip, out)
    back = read_bvh(out)
    assert back.skeleton.euler_sequences == ("ZYX", "ZYX")
    np.testing.assert_allclose(joint_positions(back, end_sites=True), joint_positions(clip, end_sites=True), atol=1e-9)


# --------------------------------------------------------------------------- real files
#: file: frames, joints, channels, end sites, frame time, unit, up axis (SOURCES.md).
REAL = {
    "cmu_131_01_walk.bvh": (994, 31, 96, 7, 0.0083333, "in/0.45", "y"),
    "cmu_131_03_hop.bvh": (1102, 31, 96, 7, 0.0083333, "in/0.45", "y"),
    "cmu_derived_iclone_002_03_run.bvh": (86, 101, 306, 41, 0.016667, "cm", "y"),
    "bandai1_walk_normal_002.bvh": (31, 22, 132, 5, 0.0333333, "cm", "y"),
    "bandai1_run_normal_001.bvh": (24, 22, 132, 5, 0.0333333, "cm", "y"),
    "bandai2_run_normal_001.bvh": (68, 22, 132, 5, 0.0333333, "cm", "y"),
    "bvhtoolbox_walk01.bvh": (101, 19, 60, 5, 0.0416667, "cm", "y"),
    # Xia et al. style walks, retargeted to the CMU skeleton (one subject, one skeleton)
    "xia/depressed_13_000.bvh": (189, 31, 96, 7, 0.008333, "in/0.45", "y"),
    "xia/depressed_18_000.bvh": (105, 31, 96, 7, 0.008333, "in/0.45", "y"),
    "xia/neutral_16_000.bvh": (150, 31, 96, 7, 0.008333, "in/0.45", "y"),
    "xia/sexy_01_000.bvh": (258, 31, 96, 7, 0.008333, "in/0.45", "y"),
    "xia/sexy_01_001.bvh": (249, 31, 96, 7, 0.008333, "in/0.45", "y"),
    "xia/strutting_01_000.bvh": (297, 31, 96, 7, 0.008333, "in/0.45", "y"),
}


@pytest.fixture(scope="module")
def real_clips(mocap_data):
    return {name: read_bvh(mocap_data / "bvh" / name) for name in REAL}


def test_every_real_bvh_is_listed(mocap_data):
    folder = mocap_data / "bvh"
    assert sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.bvh")) == sorted(REAL)


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_file_layout(real_clips, name):
    frames, joints, channels, ends, frame_time, unit, up = REAL[name]
    clip = real_clips[name]
    sk = clip.skeleton
    assert (clip.n_frames, sk.n_joints, sk.n_channels, sk.end_site_parents.size) == (frames, joints, channels, ends)
    assert clip.frame_time == frame_time
    assert (sk.length_unit, sk.up_axis) == (unit, up)


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_file_round_trip(real_clips, tmp_path, name):
    clip = real_clips[name]
    out = tmp_path / Path(name).name
    save_bvh(clip, out)
    back = read_bvh(out)
    assert_same_clip(clip, back)
    assert np.abs(back.values - clip.values).max(initial=0.0) <= 1e-6
    assert (back.skeleton.length_unit, back.skeleton.up_axis) == (clip.skeleton.length_unit, clip.skeleton.up_axis)


def test_cmu_mixes_rotation_orders(real_clips):
    seqs = real_clips["cmu_131_01_walk.bvh"].skeleton.euler_sequences
    assert seqs.count("ZYX") == 19 and seqs.count("ZXY") == 12


def test_bandai_has_six_channels_everywhere(real_clips):
    sk = real_clips["bandai2_run_normal_001.bvh"].skeleton
    assert all(len(c) == 6 for c in sk.channels)
    assert set(sk.euler_sequences) == {"ZXY"}


def test_bvhtoolbox_root_offset_is_replaced_not_added(real_clips):
    """Root OFFSET y = 103.5 and Yposition ≈ 103.5: the hips stay near 103.5, not 207."""
    clip = real_clips["bvhtoolbox_walk01.bvh"]
    hips_y = joint_positions(clip)[:, 0, 1]
    assert np.all(np.abs(hips_y - 103.5) < 10)


def test_xia_walks_share_one_skeleton(real_clips):
    """SOURCES.md: one subject on the CMU layout, so the walks train one model together."""
    xia = [real_clips[n] for n in sorted(REAL) if n.startswith("xia/")]
    first = xia[0].skeleton
    for clip in xia[1:]:
        sk = clip.skeleton
        assert sk.joint_names == first.joint_names and np.array_equal(sk.parents, first.parents)
        np.testing.assert_allclose(sk.offsets, first.offsets, atol=1e-6)
    assert set(first.euler_sequences) == {"ZYX"}


def test_bandai2_hips_carry_the_travel(real_clips):
    clip = real_clips["bandai2_run_normal_001.bvh"]
    p = joint_positions(clip)
    sk = clip.skeleton
    root, hips = sk.joint_index("joint_Root"), sk.joint_index("Hips")
    assert np.ptp(p[:, root], axis=0).max() < 1e-6
    assert np.linalg.norm(p[-1, hips] - p[0, hips]) > 400  # SOURCES.md: 463 cm of travel


# --------------------------------------------------------------------------- hostile files
def test_overflowing_positions_are_an_error(tmp_path):
    """Values that are each finite but whose forward kinematics overflows name frame, joint and line."""
    text = SMALL.replace("OFFSET 10 -5 0", "OFFSET 1e308 -5 0").replace("\n1 90 2 ", "\n1.7e308 90 2 ")
    path = write(tmp_path, text)
    with pytest.raises(MocapFormatError, match=r"frame 0: the position of 'Leg' is not finite") as info:
        read_bvh(path)
    assert info.value.line == 28 and info.value.path == str(path)


def test_huge_but_finite_positions_load(tmp_path):
    """Beyond the cheap bound the clip is posed; finite positions are accepted."""
    clip = read_bvh(write(tmp_path, SMALL.replace("\n1 90 2 ", "\n1e301 90 2 ")))
    assert clip.values[0, 0] == 1e301 and np.isfinite(joint_positions(clip, end_sites=True)).all()


def test_frame_count_is_checked_against_the_lines_without_channels(tmp_path):
    head = "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 0\n End Site\n {\n OFFSET 0 1 0\n }\n}\nMOTION\n"
    bomb = write(tmp_path, head + "Frames: 20000000\nFrame Time: 0.01\n")
    assert bomb.stat().st_size < 150
    with pytest.raises(MocapFormatError, match=r"'Frames: 20000000' but only 0 motion lines follow"):
        read_bvh(bomb)
    clip = read_bvh(write(tmp_path, head + "Frames: 3\nFrame Time: 0.01\n\n\n\n", "three.bvh"))
    assert clip.n_frames == 3 and clip.values.shape == (3, 0)
    write_bvh(clip, tmp_path / "back.bvh")
    assert read_bvh(tmp_path / "back.bvh").n_frames == 3


def _many_joints(n: int, chain: bool) -> str:
    lines = [
        "HIERARCHY",
        "ROOT j0",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    for i in range(1, n):
        lines += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
        if not chain:
            lines.append("}")
    lines += ["}"] * (n if chain else 1)
    values = " ".join(["1"] * (3 * n + 3))
    return "\n".join([*lines, "MOTION", "Frames: 2", "Frame Time: 0.01", values, values]) + "\n"


@pytest.mark.parametrize("chain", [False, True], ids=["wide", "chain"])
def test_many_joints_load_in_near_linear_time(tmp_path, chain):
    """8,000 joints: the quadratic skeleton layout took about a minute, a linear one takes about a second."""
    path = write(tmp_path, _many_joints(8000, chain))
    start = time.perf_counter()
    clip = read_bvh(path)
    joint_positions(clip)
    assert time.perf_counter() - start < 10.0
    assert clip.skeleton.n_joints == 8000 and clip.skeleton.channel_starts[-1] == 3 * 8000


@pytest.mark.parametrize(("unit", "metres"), [("m", 1.0), ("cm", 0.01)])
def test_bvh_in_metres_or_centimetres_has_the_same_joints_in_metres(tmp_path, unit, metres):
    """A CMU clip (ASF/AMC, in CMU's unit of in/0.45) written for Blender: offsets and root channels in
    ``unit``, the joints where the clip's forward kinematics puts them, in metres."""
    from mocap_gpdm.io import demo_clip_path, load_clip

    clip = load_clip(demo_clip_path()).subsample(20)
    path = tmp_path / f"walk_{unit}.bvh"
    save_bvh(clip, path, unit=unit)
    back = read_bvh(path)
    assert back.skeleton.length_unit == unit  # the figure's height, 1.7 m or 170 cm, says so
    as_file = bvh_clip_from_clip(clip)  # what --unit file writes (ASF bone tips become BVH joints and end sites)
    assert back.skeleton.joint_names == as_file.skeleton.joint_names
    expected = joint_positions(as_file, end_sites=True) * clip.skeleton.metres_per_unit
    np.testing.assert_allclose(joint_positions(back, end_sites=True) * metres, expected, atol=1e-6)
    tips = joint_positions(clip) * clip.skeleton.metres_per_unit  # every ASF bone tip is among them
    dist = np.linalg.norm(tips[:, :, None] - expected[:, None], axis=-1).min(axis=2)
    assert dist.max() < 1e-6
    # the written offsets and root channels are the file's, scaled
    factor = clip.skeleton.metres_per_unit / metres
    np.testing.assert_allclose(back.skeleton.offsets, as_file.skeleton.offsets * factor, rtol=1e-6, atol=1e-9)
    root = as_file.skeleton.channel_columns(0, "position")
    np.testing.assert_allclose(back.values[:, root], as_file.values[:, root] * factor, rtol=1e-6, atol=1e-6)
    rot = as_file.skeleton.channel_columns(1, "rotation")
    np.testing.assert_allclose(back.values[:, rot], as_file.values[:, rot], atol=1e-5)  # angles unchanged


def test_bvh_units_are_checked(tmp_path):
    from mocap_gpdm.errors import InputError
    from mocap_gpdm.io import demo_clip_path, load_clip

    clip = load_clip(demo_clip_path()).subsample(40)
    with pytest.raises(InputError, match="unit: expected one of m, cm, file, got 'mm'"):
        save_bvh(clip, tmp_path / "a.bvh", unit="mm")
    unknown = type(clip)(dataclasses.replace(clip.skeleton, length_unit="unknown"), clip.values, clip.frame_time, "x")
    with pytest.raises(InputError, match="x: its length unit is unknown, so it cannot be given in m"):
        save_bvh(unknown, tmp_path / "b.bvh", unit="m")
    assert not (tmp_path / "b.bvh").exists()
    save_bvh(unknown, tmp_path / "c.bvh")  # its own unit needs no scale
