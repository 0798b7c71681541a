"""A C3D copy with some point samples written: every other byte the source's, read back by py-c3d,
by the package's reader and by ezc3d (an independent decoder)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from mocap_gpdm.errors import InputError
from mocap_gpdm.io import load_clip
from mocap_gpdm.io.c3d import patch_c3d_points


def write_c3d(path, xyz, rate=60.0, scale=-1.0):
    """A C3D file of points ``xyz`` (F, M, 3) in mm, NaN as invalid samples (py-c3d's writer)."""
    import c3d

    writer = c3d.Writer(point_rate=rate, point_scale=scale)
    writer.set_point_labels([f"M{i}" for i in range(xyz.shape[1])])
    frames = []
    for f in xyz:
        points = np.zeros((xyz.shape[1], 5), dtype=np.float32)
        points[:, :3] = np.nan_to_num(f)
        points[:, 3] = np.where(np.isnan(f).any(axis=1), -1.0, 0.0)
        frames.append((points, np.zeros((0, 0), dtype=np.float32)))
    writer.add_frames(frames)
    with open(path, "wb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # py-c3d: "No analog data found in file."
        writer.write(handle)


@pytest.fixture
def markers(rng):
    t = np.arange(90) / 60.0
    xyz = 100.0 * np.stack([np.cos(2 * t + k)[:, None] * np.array([1.0, 0.5, 0.2]) + k for k in range(5)], axis=1)
    xyz[10:20, 1] = np.nan
    xyz[40:43, 3] = np.nan
    return xyz


@pytest.mark.parametrize("scale", [-1.0, 0.05])  # float and integer point formats
def test_patched_samples_read_back_and_nothing_else_changes(markers, tmp_path, scale):
    import ezc3d

    src, out = tmp_path / "gappy.c3d", tmp_path / "patched.c3d"
    write_c3d(src, markers, scale=scale)
    clip = load_clip(src)
    n, m = clip.n_frames, clip.skeleton.n_joints
    samples = np.isnan(clip.values).reshape(n, m, 3).any(axis=-1)
    values = clip.values.copy()
    values[np.isnan(values)] = 7.0
    patch_c3d_points(src, out, values, samples)
    raw_src, raw_out = src.read_bytes(), out.read_bytes()
    assert len(raw_src) == len(raw_out)
    changed = np.flatnonzero(np.frombuffer(raw_src, np.uint8) != np.frombuffer(raw_out, np.uint8))
    word = 4 if scale < 0 else 2
    assert changed.size <= samples.sum() * 4 * word  # only the patched samples' words
    back = load_clip(out)
    keep = ~np.repeat(samples, 3, axis=1)
    assert np.array_equal(back.values[keep], clip.values[keep])  # bit for bit
    np.testing.assert_allclose(back.values[~keep], 7.0, atol=abs(scale) / 2 + 1e-6)
    points = ezc3d.c3d(str(out))["data"]["points"][:3]  # (3, M, F)
    np.testing.assert_allclose(np.transpose(points, (2, 1, 0)).reshape(n, 3 * m), back.values, rtol=1e-6, atol=1e-4)


def test_patch_refuses_what_does_not_fit(markers, tmp_path):
    src = tmp_path / "gappy.c3d"
    write_c3d(src, markers)
    clip = load_clip(src)
    samples = np.zeros((clip.n_frames, clip.skeleton.n_joints), dtype=bool)
    with pytest.raises(InputError, match="do not fit"):
        patch_c3d_points(src, tmp_path / "o.c3d", clip.values[:-1], samples[:-1])
    samples[10, 1] = True
    with pytest.raises(InputError, match="must be finite"):
        patch_c3d_points(src, tmp_path / "o.c3d", clip.values, samples)
    assert not (tmp_path / "o.c3d").exists()
