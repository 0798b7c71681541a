"""Bone capsules (computed in :mod:`mocap_gpdm.presentation`, logged by :mod:`mocap_gpdm.viz.skeleton`)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mocap_gpdm.geometry import rotate_vectors
from mocap_gpdm.presentation import bone_capsules, bone_pairs


def test_bone_pairs():
    np.testing.assert_array_equal(bone_pairs([-1, 0, 1, 0]), [[0, 1], [1, 2], [0, 3]])
    assert bone_pairs([-1, -1]).shape == (0, 2)


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, (4, 3), elements=st.floats(-2, 2)))
def test_capsules_run_along_their_bones(xyz):
    pairs = bone_pairs([-1, 0, 1, 0])
    starts, lengths, q = bone_capsules(xyz, pairs)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    ends = starts + lengths[:, None] * rotate_vectors(q, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(ends, xyz[pairs[:, 1]], atol=1e-9)


def test_capsules_along_minus_z_and_of_zero_length():
    xyz = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    starts, lengths, q = bone_capsules(xyz, np.array([[0, 1], [1, 2]]))
    np.testing.assert_allclose(rotate_vectors(q[0], [0.0, 0.0, 1.0]), [0.0, 0.0, -1.0], atol=1e-12)
    assert lengths[1] == 0.0
    np.testing.assert_array_equal(q[1], [1.0, 0.0, 0.0, 0.0])
