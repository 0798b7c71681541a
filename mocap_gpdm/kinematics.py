"""Forward kinematics of clips: local rotations, world rotations, positions and poses.

The rules are those of :mod:`mocap_gpdm.core.clip` (DESIGN.md §3). With ``L_j``
the rotation of joint j's Euler channels, ``C_j`` its ASF ``axis`` rotation
(identity for BVH and C3D) and ``o_j`` its offset after the position channels
replaced the components they name:

* local rotation ``Q_j = C_j L_j C_j⁻¹``;
* world rotation ``R_j = R_parent Q_j`` (``R_j = Q_j`` for a root);
* ``offset_frame == "parent"`` (BVH): ``p_j = p_parent + R_parent o_j``;
* ``offset_frame == "joint"`` (ASF/AMC, positions are bone tips):
  ``p_j = p_parent + R_j o_j``;
* a root has ``p_j = o_j``; an end site hangs from its joint:
  ``p_e = p_j + R_j o_e``.

Everything is vectorised over frames. Joints are processed one depth level of
the tree at a time (all joints at depth d in one batch), so the Python loop runs
over the tree's depth, not its joints or frames. Rotations are unit quaternions
(w, x, y, z), Hamilton, active; lengths stay in the file's unit
(``clip.skeleton.metres_per_unit`` converts to metres). NaN channel values (missing
C3D markers) propagate to the positions they affect.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .core.clip import POSITION_CHANNELS, Clip, Skeleton
from .geometry.dual_quaternion import _from_rt
from .geometry.euler import _parse_sequence, _quat_from_euler
from .geometry.quaternion import _qconj, _qmul, _rotate

__all__ = [
    "local_rotations",
    "local_offsets",
    "forward_kinematics",
    "joint_positions",
    "local_and_world_poses",
    "joint_poses",
]

Array = npt.NDArray[np.float64]
_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _local_rotations(skeleton: Skeleton, values: Array) -> Array:
    """``C L C⁻¹`` per frame and joint, shape (F, J, 4); values in degrees."""
    n_frames, n_joints = values.shape[0], skeleton.n_joints
    q = np.zeros((n_frames, n_joints, 4))
    q[..., 0] = 1.0
    groups: dict[str, list[int]] = {}
    for j, seq in enumerate(skeleton.euler_sequences):
        if seq:
            groups.setdefault(seq, []).append(j)
    for seq, joints in groups.items():
        axes, extrinsic = _parse_sequence(seq)
        cols = np.array([skeleton.channel_columns(j, "rotation") for j in joints], dtype=np.intp)
        q[:, joints] = _quat_from_euler(np.deg2rad(values[:, cols]), axes, extrinsic)
    axis = skeleton.axis_rotations
    tilted = np.flatnonzero(np.any(axis != _IDENTITY, axis=1))
    if tilted.size:
        c = axis[tilted]
        q[:, tilted] = _qmul(_qmul(c, q[:, tilted]), _qconj(c))
    return q


def _local_offsets(skeleton: Skeleton, values: Array) -> Array:
    """Offsets with position channels substituted, shape (F, J, 3); file length unit."""
    off = np.repeat(skeleton.offsets[None], values.shape[0], axis=0)
    joints, comps, cols = [], [], []
    for j, channels in enumerate(skeleton.channels):
        start = int(skeleton.channel_starts[j])
        for k, name in enumerate(channels):
            if name in POSITION_CHANNELS:
                joints.append(j)
                comps.append(POSITION_CHANNELS.index(name))
                cols.append(start + k)
    if cols:
        off[:, joints, comps] = values[:, cols]
    return off


def _depth_levels(parents: np.ndarray) -> list[np.ndarray]:
    """Joint indices grouped by depth in the tree (roots first)."""
    depth = np.zeros(parents.shape[0], dtype=np.intp)
    for j, p in enumerate(parents):  # parents precede children
        if p >= 0:
            depth[j] = depth[p] + 1
    # One stable sort instead of a scan per depth level, which is quadratic for deep chains.
    order = np.argsort(depth, kind="stable")
    return np.split(order, np.cumsum(np.bincount(depth))[:-1]) if depth.size else []


def _forward(skeleton: Skeleton, values: Array, local_q: Array | None = None) -> tuple[Array, Array]:
    """World rotations (F, J, 4) and positions (F, J, 3); ``local_q`` as :func:`_local_rotations` gives it."""
    if local_q is None:
        local_q = _local_rotations(skeleton, values)
    off = _local_offsets(skeleton, values)
    world_q = np.empty_like(local_q)
    world_p = np.empty_like(off)
    levels = _depth_levels(skeleton.parents)
    if levels:
        roots = levels[0]
        world_q[:, roots] = local_q[:, roots]
        world_p[:, roots] = off[:, roots]
    own_frame = skeleton.offset_frame == "joint"
    for js in levels[1:]:
        ps = skeleton.parents[js]
        parent_q = world_q[:, ps]
        q = _qmul(parent_q, local_q[:, js])
        world_q[:, js] = q
        world_p[:, js] = world_p[:, ps] + _rotate(q if own_frame else parent_q, off[:, js])
    return world_q, world_p


def _check_clip(clip: Clip) -> None:
    if not isinstance(clip, Clip):
        raise TypeError(f"clip: expected a mocap_gpdm.io.Clip, got {type(clip).__name__}")


def local_rotations(clip: Clip) -> Array:
    """Each joint's rotation relative to its parent, per frame.

    Parameters
    ----------
    clip : Clip
        Channel values in degrees (rotation channels).

    Returns
    -------
    q : ndarray, shape (F, J, 4)
        Unit quaternions (w, x, y, z), Hamilton: ``C_j L_j C_j⁻¹`` with ``L_j``
        the joint's Euler channels in its ``euler_sequences`` entry and ``C_j``
        its ASF axis rotation (identity for BVH); identity for joints without
        rotation channels. Joints in ``clip.skeleton.joint_names`` order.
    """
    _check_clip(clip)
    return _local_rotations(clip.skeleton, clip.values)


def local_offsets(clip: Clip) -> Array:
    """Each joint's offset after the position channels replaced the components they name.

    Parameters
    ----------
    clip : Clip

    Returns
    -------
    offsets : ndarray, shape (F, J, 3)
        File length unit; in the parent's frame (``offset_frame="parent"``) or the
        joint's own (``"joint"``). For roots this is the root position.
    """
    _check_clip(clip)
    return _local_offsets(clip.skeleton, clip.values)


def forward_kinematics(clip: Clip) -> tuple[Array, Array]:
    """World rotations and positions of every joint, per frame.

    Parameters
    ----------
    clip : Clip

    Returns
    -------
    q : ndarray, shape (F, J, 4)
        World rotations as unit quaternions (w, x, y, z).
    p : ndarray, shape (F, J, 3)
        World positions in the file's length unit (bone tips for ASF/AMC).
    """
    _check_clip(clip)
    return _forward(clip.skeleton, clip.values)


def joint_positions(clip: Clip, end_sites: bool = False) -> Array:
    """World positions of the joints (and optionally the end sites), per frame.

    Parameters
    ----------
    clip : Clip
    end_sites : bool
        Append the end sites (``clip.skeleton.end_site_parents`` order) after the joints.

    Returns
    -------
    p : ndarray, shape (F, J, 3), or (F, J + E, 3) with ``end_sites``
        Positions in the file's length unit, joints in ``clip.skeleton.joint_names``
        order. For ASF/AMC clips a joint's position is its bone's tip (the root's is
        the root translation); for marker clips the markers themselves (NaN where
        missing).
    """
    _check_clip(clip)
    sk = clip.skeleton
    world_q, world_p = _forward(sk, clip.values)
    if not end_sites or sk.end_site_parents.size == 0:
        return world_p
    esp = sk.end_site_parents
    sites = world_p[:, esp] + _rotate(world_q[:, esp], sk.end_site_offsets)
    return np.concatenate([world_p, sites], axis=1)


def local_and_world_poses(clip: Clip) -> tuple[Array, Array, Array]:
    """:func:`local_rotations` and :func:`forward_kinematics` together, the local rotations computed once.

    Returns
    -------
    local_q : ndarray, shape (F, J, 4)
        Local rotations, unit quaternions (w, x, y, z).
    world_q : ndarray, shape (F, J, 4)
        World rotations.
    p : ndarray, shape (F, J, 3)
        World positions in the file's length unit.
    """
    _check_clip(clip)
    local_q = _local_rotations(clip.skeleton, clip.values)
    return (local_q, *_forward(clip.skeleton, clip.values, local_q))


def joint_poses(clip: Clip) -> Array:
    """World poses of the joints as unit dual quaternions, per frame.

    Parameters
    ----------
    clip : Clip

    Returns
    -------
    dq : ndarray, shape (F, J, 8)
        (real wxyz, dual wxyz) with ``dq = q + ε ½ t q`` (DESIGN.md §3): rotation
        ``q`` the joint's world rotation, translation ``t`` its world position in
        the file's length unit (see :func:`joint_positions`).
    """
    _check_clip(clip)
    world_q, world_p = _forward(clip.skeleton, clip.values)
    return _from_rt(world_q, world_p)
