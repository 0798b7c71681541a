"""GLB export of a posed skeleton (trimesh)."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gpdm.io import load_clip, sample_clip_path
from mocap_gpdm.presentation import mesh_pose, metres
from mocap_gpdm.viz import export_glb, skeleton_mesh


@pytest.fixture(scope="module")
def clip():
    return load_clip(sample_clip_path()).subsample(10)


def test_mesh_covers_the_joints_in_metres(clip):
    mesh = skeleton_mesh(mesh_pose(clip, 3), radius=0.02)
    xyz = metres(clip)[3]  # the sample is y up, as glTF: no turn
    lo, hi = mesh.bounds
    np.testing.assert_allclose(lo, xyz.min(axis=0) - 0.026, atol=2e-3)  # joint spheres are 1.3 r
    np.testing.assert_allclose(hi, xyz.max(axis=0) + 0.026, atol=2e-3)
    assert mesh.is_volume or len(mesh.faces) > 1000


def test_z_up_files_are_turned_to_y_up(clip):
    from dataclasses import replace

    z_up = type(clip)(replace(clip.skeleton, up_axis="z"), clip.values, clip.frame_time, clip.source)
    xyz = metres(clip)[0]
    hi = skeleton_mesh(mesh_pose(z_up, 0), radius=0.02).bounds[1]
    assert hi[1] == pytest.approx(xyz[:, 2].max() + 0.026, abs=2e-3)  # file z became y


def test_glb_reads_back(clip, tmp_path):
    import trimesh

    path = export_glb(mesh_pose(clip, -1), tmp_path / "pose.glb")
    assert path.read_bytes()[:4] == b"glTF"
    scene = trimesh.load(path)
    np.testing.assert_allclose(scene.bounds, skeleton_mesh(mesh_pose(clip, -1)).bounds, atol=1e-5)
    with pytest.raises(ValueError, match="frames"):
        export_glb(mesh_pose(clip, clip.n_frames), tmp_path / "x.glb")
    assert not (tmp_path / "x.glb").exists()
