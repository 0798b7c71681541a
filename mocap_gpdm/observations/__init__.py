"""Clips ⇄ observation matrices: ``Y`` (frames × D) and the :class:`FeatureSpec` that inverts it.

A GPDM sees a motion as a matrix ``Y`` with one row per frame. This module turns a
:class:`~mocap_gpdm.core.clip.Clip` (or several clips of one skeleton) into such a
matrix and back, exactly: decoding the features of a clip reproduces its channel
values (rotations modulo 360°) and therefore its forward kinematics.

Features (columns), by ``kind``
-------------------------------
``"rotation"``
    A joint's Euler-angle channel in **radians**, made continuous along frames
    with ``np.unwrap`` (no 2π jumps; a decoded clip may differ from the file by
    multiples of 360° where the file wrapped).
``"position"``
    A position channel in the file's length unit (non-root joints with position
    channels, the root in ``root="absolute"`` mode, and C3D markers).
``"quaternion"`` (``quaternion_features=True``)
    The unit quaternion (w, x, y, z) of a joint's own rotation channels, i.e. of
    ``L_j`` (for ASF joints: in the bone's axis frame, without ``C_j``), made
    sign-continuous with :func:`~mocap_gpdm.geometry.smooth_quaternion_trajectory`
    after a canonical first frame.
Root features in ``root="heading_velocity"`` mode (as in Wang et al.'s GPDM),
with ``u`` the skeleton's up axis and ``ψ`` the heading (rotation about ``u``):
    ``"root_velocity"`` (2 columns): the horizontal root displacement from the
    previous frame, ``R_u(ψ_t)ᵀ (p_t - p_{t-1})``, in the heading frame, in
    length units per frame; ``"root_height"``: the root's ``u`` coordinate;
    ``"heading_velocity"``: ``ψ_t - ψ_{t-1}`` in radians per frame;
    ``"root_tilt"`` (2 columns, radians) or ``"root_tilt_quaternion"`` (4): the
    root's world rotation with the heading taken out.

The heading is the first angle of the decomposition of the root's world rotation
``R = R_u(ψ) R_a(θ) R_b(φ)`` (intrinsic ``"XYZ"``, ``"YZX"`` or ``"ZXY"`` for up axis
x, y, z), made continuous over frames (Euler branch and 2π). It is singular only
where ``θ = ±90°``; for a Y-up skeleton that is a 90° roll about the forward (z)
axis, so back-flips (rotations about x) pass smoothly. The first row of each
sequence gets the velocities of the second, and the spec stores the state of
the virtual frame before it (``initial_positions``, ``initial_headings``), so that
decoding integrates ``ψ_t = ψ_init + Σ dψ`` and ``p_t = p_init + Σ R_u(ψ_k) v_k``
back exactly. Pass ``initial_position`` / ``initial_heading`` to
:func:`clip_from_observations` to continue from another state (e.g. the last
training frame, from :func:`root_trajectory`).

Decoding rotations
------------------
With Euler features (the default, also when quaternion features are added) the
rotation channels are decoded from the Euler columns: exact, and the quaternion
columns are ignored by the decoder. With ``euler_features=False`` the rotations
are decoded from the (normalised) quaternion columns: Euler angles in the joint's
sequence, the Tait-Bryan branch chosen for continuity over frames and for the
first frame closest to the stored first frame of the sequence, then unwrapped and
shifted by 2π to that frame. Forward kinematics are then exact too, but a file
whose middle Euler angle leaves ±90° may come back as the other Euler triple
of the same rotation. Joints with one or two rotation channels are read in the
sequence completed to three axes and the extra angles are dropped (exact for
encoded rows, a projection for rows, e.g. predictions, off that subset). The
heading-mode root is always decoded through quaternions.

Constant columns, centring, scaling
-----------------------------------
Columns whose values never change (exactly: ``ptp == 0``) over all frames are
dropped (``drop_constant=True``) and their values kept in the spec; the kept columns
are centred (``center=True``) and optionally divided by their standard deviation
(``scale=True``): ``Y = (features - mean) / scale``.

Missing data
------------
Position channels may hold NaN (invalid C3D markers). By default
(``max_gap=0``) that is refused with a ValueError that names the channel and
the longest gap. ``max_gap=K`` fills gaps of up to K frames by linear
interpolation (constant extension at the clip's ends); ``max_gap=None`` fills every
gap. ``Observations.filled`` marks the filled samples; round trips are exact on
the others. A channel that is NaN in every frame of every clip (a marker never
seen) is dropped as a constant NaN column and decodes to NaN again. Rotation
channels must be finite.

Serialisation
-------------
:meth:`FeatureSpec.to_dict` gives a flat dict whose values are JSON-able (str,
int, float, bool, lists, dicts) or numeric numpy arrays (top-level keys only), so
that a model file stores the arrays in ``.npz`` and the rest as JSON and loads
them with ``allow_pickle=False``; :meth:`FeatureSpec.from_dict` accepts that dict,
with the arrays as numpy arrays or (after JSON) nested lists.

Modules
-------
spec
    :class:`FeatureColumn`, :class:`FeatureSpec` (with its dict form) and
    :class:`Observations`; the column layout.
encode
    :func:`observations_from_clip`, :func:`stack_observations`: clips to ``Y``.
decode
    :func:`clip_from_observations`, :func:`clips_from_observations`,
    :func:`root_trajectory`: ``Y`` back to clips.
root
    Heading, root-velocity and continuous-Euler maths shared by both directions.
"""

from __future__ import annotations

from ..core.clip import skeleton_from_dict, skeleton_to_dict
from .decode import clip_from_observations, clips_from_observations, root_trajectory
from .encode import observations_from_clip, stack_observations
from .root import _continuous_euler as _continuous_euler  # imported by the tests
from .spec import ANGLE_KINDS, RATE_KINDS, FeatureColumn, FeatureSpec, Observations
from .spec import RootMode as RootMode  # the type of the ``root`` option, not in __all__

__all__ = [
    "ANGLE_KINDS",
    "RATE_KINDS",
    "FeatureColumn",
    "FeatureSpec",
    "Observations",
    "observations_from_clip",
    "stack_observations",
    "clip_from_observations",
    "clips_from_observations",
    "root_trajectory",
    "skeleton_to_dict",
    "skeleton_from_dict",
]
