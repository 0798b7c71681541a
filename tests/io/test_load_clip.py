"""load_clip dispatch, skeleton lookup for AMC, frame rates, save_bvh of ASF clips."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest

import mocap_gpdm.io as mio
from mocap_gpdm.io import Clip, MocapFormatError, Skeleton, load_clip, read_asf, save_bvh
from mocap_gpdm.kinematics import joint_positions


def test_public_names():
    for name in ("load_clip", "save_bvh", "Clip", "Skeleton", "MocapFormatError"):
        assert name in mio.__all__ and hasattr(mio, name)
    assert issubclass(MocapFormatError, ValueError)


@pytest.mark.parametrize("suffix", [".fbx", ".txt", ""])
def test_unknown_suffix_lists_supported(tmp_path, suffix):
    path = tmp_path / f"clip{suffix}"
    path.write_text("whatever")
    with pytest.raises(MocapFormatError, match=r"supported: \.bvh, \.amc, \.c3d") as info:
        load_clip(path)
    assert info.value.path == str(path)


def test_asf_alone_is_refused(tmp_path):
    with pytest.raises(MocapFormatError, match="skeleton only"):
        load_clip(tmp_path / "02.asf")


def test_bad_arguments(mocap_data):
    bvh = mocap_data / "bvh" / "bandai1_run_normal_001.bvh"
    with pytest.raises(ValueError, match="frame_rate"):
        load_clip(bvh, frame_rate=-1)
    with pytest.raises(ValueError, match=r"\.amc files only"):
        load_clip(bvh, skeleton=mocap_data / "asfamc" / "02.asf")


def test_bvh_by_suffix_any_case(mocap_data, tmp_path):
    src = mocap_data / "bvh" / "bandai1_run_normal_001.bvh"
    upper = tmp_path / "RUN.BVH"
    shutil.copy(src, upper)
    a, b = load_clip(src), load_clip(upper)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.frame_time == 0.0333333
    assert load_clip(src, frame_rate=60).frame_time == pytest.approx(1 / 60)


def test_amc_finds_its_skeleton_and_defaults_to_120_hz(mocap_data):
    clip = load_clip(mocap_data / "asfamc" / "07_01.amc")  # 07_01.asf absent: 07.asf by the prefix rule
    assert clip.n_frames == 316 and clip.frame_rate == pytest.approx(120.0)
    assert load_clip(mocap_data / "asfamc" / "07_01.amc", frame_rate=60).frame_rate == pytest.approx(60.0)


def test_amc_skeleton_by_path_or_object(mocap_data, tmp_path):
    folder = mocap_data / "asfamc"
    amc = tmp_path / "walk.amc"
    shutil.copy(folder / "02_01.amc", amc)
    (tmp_path / "a.asf").write_text("")
    (tmp_path / "b.asf").write_text("")
    with pytest.raises(MocapFormatError, match=r"tried walk\.asf, the only \.asf"):
        load_clip(amc)
    by_path = load_clip(amc, skeleton=folder / "02.asf")
    by_object = load_clip(amc, skeleton=read_asf(folder / "02.asf"))
    np.testing.assert_array_equal(by_path.values, by_object.values)
    assert by_path.source == str(amc)


def test_amc_against_the_wrong_skeleton(mocap_data, tmp_path):
    """A skeleton missing a bone the AMC lists: MocapFormatError naming the bone."""
    text = (mocap_data / "asfamc" / "02.asf").read_text()
    text, n_bones = re.subn(r"  begin\s+id \d+\s+name lthumb\s.*?  end\n", "", text, count=1, flags=re.S)
    text, n_links = re.subn(r"(lwrist lhand) lthumb", r"\1", text)
    assert (n_bones, n_links) == (1, 1)
    (tmp_path / "02.asf").write_text(text)
    shutil.copy(mocap_data / "asfamc" / "02_01.amc", tmp_path / "02_01.amc")
    with pytest.raises(MocapFormatError, match="bone 'lthumb' is not in the skeleton"):
        load_clip(tmp_path / "02_01.amc")


def test_c3d_goes_to_the_c3d_reader(mocap_data):
    clip = load_clip(mocap_data / "c3d" / "Eb015pr.c3d")
    assert clip.skeleton.is_marker_set and clip.n_frames == 450


def test_save_bvh_of_an_asf_clip_keeps_the_bone_tips(mocap_data, tmp_path):
    clip = load_clip(mocap_data / "asfamc" / "02_01.amc").subsample(10)
    out = tmp_path / "02_01.bvh"
    save_bvh(clip, out)
    back = load_clip(out)
    sk, bsk = clip.skeleton, back.skeleton
    assert bsk.joint_names == sk.joint_names and bsk.offset_frame == "parent"
    assert back.frame_time == pytest.approx(clip.frame_time)
    assert (bsk.length_unit, bsk.up_axis) == ("in/0.45", "y")
    tips = joint_positions(clip)
    bases = joint_positions(back, end_sites=True)
    # Every ASF tip is where each BVH child joint (or the leaf's end site) starts.
    for j in range(sk.n_joints):
        starts = [k for k in range(sk.n_joints) if sk.parents[k] == j]
        starts += [bsk.n_joints + e for e, p in enumerate(bsk.end_site_parents) if p == j]
        assert starts, sk.joint_names[j]
        for k in starts:
            np.testing.assert_allclose(bases[:, k], tips[:, j], atol=1e-9)


def test_save_bvh_keeps_bvh_clips_as_they_are(tmp_path):
    sk = Skeleton(("r",), [-1], [[0, 0, 0]], (("Zrotation",),), ("Z",), [[1.0, 0, 0, 0]])
    clip = Clip(sk, [[1.25], [2.5]], 0.5)
    save_bvh(clip, tmp_path / "r.bvh")
    assert (tmp_path / "r.bvh").read_text().endswith("MOTION\nFrames: 2\nFrame Time: 0.5\n1.25\n2.5\n")


@pytest.mark.parametrize("suffix", [".bvh", ".amc", ".c3d", ".mcap"])
def test_a_folder_is_a_format_error(tmp_path, suffix):
    folder = tmp_path / f"x{suffix}"
    folder.mkdir()
    (tmp_path / "x.asf").write_text("")
    with pytest.raises(MocapFormatError, match=rf"x\{suffix}: is a folder, not a \{suffix} file") as info:
        load_clip(folder)
    assert info.value.path == str(folder)


def test_a_folder_is_refused_by_the_readers_too(tmp_path):
    from mocap_gpdm.io import read_bvh, read_mcap
    from mocap_gpdm.io.c3d import read_c3d

    folder = tmp_path / "x.bvh"
    folder.mkdir()
    for reader in (read_bvh, read_asf, read_mcap, read_c3d):
        with pytest.raises(MocapFormatError, match="is a folder, not a file"):
            reader(folder)
