"""Clips to observations: :func:`observations_from_clip` and :func:`stack_observations`.

Checks the clips and options, fills short gaps of missing position samples by
linear interpolation (or refuses them), computes each clip's full feature matrix
(Euler angles unwrapped, quaternions sign-continuous, the heading-mode root
features and the root's initial state), then drops constant columns, centres and
scales over all rows and builds the :class:`~mocap_gpdm.observations.spec.FeatureSpec`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ..core.clip import Clip, Skeleton
from ..errors import InputError
from ..geometry import canonical_quaternion, quaternion_from_euler, quaternion_product, smooth_quaternion_trajectory
from ..geometry.quaternion import _qlog
from .root import (
    _axis_quaternion,
    _conjugate_by_axis,
    _continuous_euler,
    _heading_sequence,
    _root_positions,
    _rotate_horizontal,
)
from .spec import (
    _ROOT_MODES,
    RATE_KINDS,
    FeatureSpec,
    Observations,
    RootMode,
    _Block,
    _layout,
    _layout_names,
    _rotation_channel_columns,
)

__all__ = ["observations_from_clip", "stack_observations"]

Array = npt.NDArray[np.float64]


def observations_from_clip(
    clip: Clip,
    *,
    root: RootMode = "absolute",
    quaternion_features: bool = False,
    euler_features: bool = True,
    rotation_vector_features: bool = False,
    drop_constant: bool = True,
    center: bool = True,
    scale: bool = False,
    max_gap: int | None = 0,
    keep_missing: bool = False,
) -> Observations:
    """The observation matrix of one clip.

    Parameters
    ----------
    clip : Clip
        A skeleton clip (BVH, ASF/AMC) or a marker clip (C3D).
    root : {"absolute", "heading_velocity"}
        ``"absolute"``: the root's channels are features like any other joint's.
        ``"heading_velocity"``: root displacement in the heading frame, height,
        heading velocity and tilt (module notes). Not for marker clips.
    quaternion_features : bool
        Add per-joint rotation quaternions (w, x, y, z), sign-continuous.
    euler_features : bool
        Keep the Euler-angle features (radians, unwrapped). With
        ``False`` (needs quaternion or rotation-vector features) rotations are
        decoded from the quaternions, else from the rotation vectors.
    rotation_vector_features : bool
        Add per-joint rotation vectors (radians): ``2 log q`` of the sign-continuous
        quaternion, continuous through 180° (no 2π jumps, no gimbal lock).
    drop_constant : bool
        Drop columns that never change; their values go to the spec.
    center : bool
        Subtract each column's mean.
    scale : bool
        Divide each column by its standard deviation (after centring).
    max_gap : int or None
        Longest run of missing (NaN) position samples to fill by linear
        interpolation; 0 fills none, None fills every gap. A longer gap is an
        error, unless ``keep_missing``.
    keep_missing : bool
        Keep the missing samples that are not filled (longer gaps, and NaN
        rotations) missing: every feature computed from one is NaN in ``obs.Y``
        (:attr:`~mocap_gpdm.observations.spec.Observations.observed`), a channel
        never observed is a column of NaN, and nothing is dropped for being
        missing; what a GPDM trains on with the entries left out. (Features are
        computed with the gaps interpolated, so that unwrapping and sign
        continuity run through them, then masked: a rate, a difference of two
        frames, is missing where either frame is.)

    Returns
    -------
    obs : Observations
        ``obs.Y`` has shape (clip.n_frames, D).

    Raises
    ------
    ValueError
        For bad options, NaN that may not be filled, or a skeleton the options
        do not fit (e.g. heading mode on markers).

    Examples
    --------
    >>> obs = observations_from_clip(clip, root="heading_velocity")  # doctest: +SKIP
    >>> back = clip_from_observations(obs)  # same channel values (mod 360°)  # doctest: +SKIP
    """
    return stack_observations(
        [clip],
        root=root,
        quaternion_features=quaternion_features,
        euler_features=euler_features,
        rotation_vector_features=rotation_vector_features,
        drop_constant=drop_constant,
        center=center,
        scale=scale,
        max_gap=max_gap,
        keep_missing=keep_missing,
    )


def stack_observations(
    clips: Sequence[Clip],
    *,
    root: RootMode = "absolute",
    quaternion_features: bool = False,
    euler_features: bool = True,
    rotation_vector_features: bool = False,
    drop_constant: bool = True,
    center: bool = True,
    scale: bool = False,
    max_gap: int | None = 0,
    keep_missing: bool = False,
) -> Observations:
    """One observation set from several clips of one skeleton.

    Features are computed per clip (unwrapping, heading integration and initial
    states are per sequence); constant columns, means and scales over all rows.

    Parameters
    ----------
    clips : sequence of Clip
        Clips with the same skeleton (names, tree, channels, offsets) and frame time.
    root, quaternion_features, euler_features, rotation_vector_features, drop_constant, center, scale, max_gap, \
keep_missing
        As in :func:`observations_from_clip`.

    Returns
    -------
    obs : Observations
        ``obs.Y`` has shape (Σ n_frames, D); ``obs.sequence_starts`` marks the clips.

    Raises
    ------
    ValueError
        If ``clips`` is empty, the skeletons or frame times differ (the message
        names the clips), or as in :func:`observations_from_clip`.
    """
    clips = list(clips) if not isinstance(clips, Clip) else [clips]
    if not clips:
        raise InputError("clips: expected at least one clip")
    for i, c in enumerate(clips):
        if not isinstance(c, Clip):
            raise InputError(f"clips[{i}]: expected a Clip, got {type(c).__name__}")
        if c.n_frames < 1:
            raise InputError(f"clips[{i}] ({_clip_label(c, i)}): the clip has no frames")
    if root not in _ROOT_MODES:
        raise InputError(f"root: expected one of {_ROOT_MODES}, got {root!r}")
    if max_gap is not None and (isinstance(max_gap, bool) or not isinstance(max_gap, (int, np.integer)) or max_gap < 0):
        raise InputError(f"max_gap: expected a non-negative integer or None, got {max_gap!r}")
    skeleton = clips[0].skeleton
    for i, c in enumerate(clips[1:], start=1):
        diff = _skeleton_difference(skeleton, c.skeleton)
        if diff:
            raise InputError(
                f"clips: {_clip_label(c, i)} does not share the skeleton of {_clip_label(clips[0], 0)}: {diff}"
            )
        if not math.isclose(c.frame_time, clips[0].frame_time, rel_tol=1e-9, abs_tol=0.0):
            raise InputError(
                f"clips: {_clip_label(c, i)} has frame time {c.frame_time!r} s, {_clip_label(clips[0], 0)} "
                f"{clips[0].frame_time!r} s; resample them to one rate first"
            )
    has_rotations = bool(_rotation_channel_columns(skeleton))
    if not (euler_features or quaternion_features or rotation_vector_features) and has_rotations:
        raise InputError(
            "euler_features=False needs quaternion_features or rotation_vector_features: rotations need some feature"
        )
    root_joint = -1
    if root == "heading_velocity":
        root_joint = _heading_root(skeleton)
    layout = _layout(
        skeleton, root, root_joint, bool(euler_features), bool(quaternion_features), bool(rotation_vector_features)
    )

    blocks, filled, p_init, h_init, refs = [], [], [], [], []
    for i, c in enumerate(clips):
        values, mask, lost = _fill_gaps(c, max_gap, _clip_label(c, i), bool(keep_missing))
        full, p0, h0 = _encode(values, skeleton, layout, root_joint)
        if lost.any():
            full[_lost_features(lost, skeleton, layout)] = np.nan
        blocks.append(full)
        filled.append(mask)
        p_init.append(p0)
        h_init.append(h0)
        refs.append(np.radians(np.nan_to_num(values[0, _rotation_channel_columns(skeleton)])))  # 0: never observed
    full = np.concatenate(blocks, axis=0)
    lengths = [b.shape[0] for b in blocks]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.intp)

    # Channels never observed (NaN in every frame of every clip) become constant NaN columns (kept as
    # columns of missing entries with keep_missing).
    nan_rows = np.isnan(full)
    never = nan_rows.all(axis=0)
    partial = nan_rows.any(axis=0) & ~never
    if partial.any() and not keep_missing:
        names = _layout_names(skeleton, layout)
        bad = [names[i] for i in np.flatnonzero(partial)[:5]]
        raise InputError(
            f"clips: features {bad} are NaN in some frames (a channel never observed in one clip but seen in "
            "another, or missing root positions in heading mode); fill or leave out those channels"
        )
    kept = np.ones(never.shape, dtype=bool) if keep_missing else ~never
    observed_full = np.where(nan_rows, 0.0, full)
    first_seen = observed_full[np.argmax(~nan_rows, axis=0), np.arange(full.shape[1])]  # NaN-free columns: row 0
    if drop_constant:
        spread = np.max(np.where(nan_rows, -np.inf, full), axis=0) - np.min(np.where(nan_rows, np.inf, full), axis=0)
        kept &= np.where(never, bool(keep_missing), spread > 0)
    constants = np.where(kept, 0.0, np.where(never, np.nan, first_seen))
    counts = np.maximum((~nan_rows[:, kept]).sum(axis=0), 1)
    mean = observed_full[:, kept].sum(axis=0) / counts if center else np.zeros(int(kept.sum()))
    if scale:
        std = np.sqrt(np.where(nan_rows[:, kept], 0.0, (full[:, kept] - mean) ** 2).sum(axis=0) / counts)
        col_scale = np.where(std > 0, std, 1.0)
    else:
        col_scale = np.ones(int(kept.sum()))
    spec = FeatureSpec(
        skeleton=skeleton,
        frame_time=clips[0].frame_time,
        root=root,
        root_joint=root_joint,
        euler_features=bool(euler_features),
        quaternion_features=bool(quaternion_features),
        rotation_vector_features=bool(rotation_vector_features),
        all_names=_layout_names(skeleton, layout),
        kept=kept,
        constants=constants,
        mean=mean,
        scale=col_scale,
        initial_positions=np.array(p_init),
        initial_headings=np.array(h_init),
        reference_angles=np.array(refs).reshape(len(clips), -1) if refs[0].size else np.zeros((len(clips), 0)),
        sources=tuple(c.source for c in clips),
    )
    Y = (full[:, kept] - mean) / col_scale
    return Observations(Y=Y, spec=spec, sequence_starts=starts, filled=np.concatenate(filled, axis=0))


def _lost_features(lost: np.ndarray, skeleton: Skeleton, layout: Sequence[_Block]) -> np.ndarray:
    """Which entries of a clip's full feature matrix (frames, all columns) need a ``lost`` channel sample.

    A position or Euler-angle column needs its own channel; any other column the channels
    of its block (a joint's rotation channels for a quaternion; the root's position, and
    for its velocity also its rotation, in heading mode); a rate (root and heading
    velocity), a difference with the frame before, needs that frame too (frame 0 copies
    frame 1's rate).
    """
    n = lost.shape[0]
    columns = []
    for block in layout:
        one_to_one = block.kind in ("position", "rotation") and len(block.src) == len(block.labels)
        for k in range(len(block.labels)):
            src = [block.src[k]] if one_to_one else list(block.src)
            if block.kind == "root_velocity":
                src += list(skeleton.channel_columns(block.joint, "rotation"))
            needs = lost[:, src].any(axis=1) if src else np.zeros(n, dtype=bool)
            if block.kind in RATE_KINDS and n > 1:
                needs = needs | np.concatenate([needs[1:2], needs[:-1]])
            columns.append(needs)
    return np.stack(columns, axis=1)


def _heading_root(skeleton: Skeleton) -> int:
    if skeleton.is_marker_set:
        raise InputError(
            "root='heading_velocity' needs a skeleton with a root joint; a marker clip has none: use root='absolute'"
        )
    if skeleton.n_joints == 0 or skeleton.parents[0] != -1:
        raise InputError("root='heading_velocity': joint 0 of the skeleton is not a root")
    return 0


def _encode(values: Array, skeleton: Skeleton, layout: Sequence[_Block], root_joint: int):
    """Full feature matrix (F, D_all) of one clip and its root's initial state."""
    n = values.shape[0]
    rad = np.radians(values)
    unwrapped = rad.copy()
    rot_cols = _rotation_channel_columns(skeleton)
    unwrapped[:, rot_cols] = np.unwrap(rad[:, rot_cols], axis=0)
    cols: list[Array] = []
    p_init = np.zeros(3)
    h_init = 0.0
    root_feats: dict[str, Array] = {}
    if root_joint >= 0:
        root_feats, p_init, h_init = _encode_root(values, rad, skeleton, root_joint)
    elif skeleton.n_joints and skeleton.parents[0] == -1:
        p_init = _root_positions(values[:1], skeleton, 0)[0]
    for block in layout:
        if block.kind == "position":
            cols.append(values[:, block.src])
        elif block.kind == "rotation":
            cols.append(unwrapped[:, block.src])
        elif block.kind in ("quaternion", "rotation_vector"):
            q = _continuous_quaternions(quaternion_from_euler(rad[:, block.src], skeleton.euler_sequences[block.joint]))
            cols.append(q if block.kind == "quaternion" else 2.0 * _qlog(q))
        else:
            cols.append(root_feats[block.kind].reshape(n, -1))
    full = np.concatenate(cols, axis=1) if cols else np.zeros((n, 0))
    return full, p_init, h_init


def _encode_root(values: Array, rad: Array, skeleton: Skeleton, j: int):
    """Heading-mode root features of one clip (see the module notes)."""
    n = values.shape[0]
    u = "xyz".index(skeleton.up_axis)
    h = [(u + 1) % 3, (u + 2) % 3]
    p = _root_positions(values, skeleton, j)
    rot = skeleton.channel_columns(j, "rotation")
    feats: dict[str, Array] = {"root_height": p[:, u].copy()}
    if rot:
        q_local = quaternion_from_euler(rad[:, rot], skeleton.euler_sequences[j])
        q_world = _conjugate_by_axis(q_local, skeleton.axis_rotations[j])
        hpt = _continuous_euler(q_world, _heading_sequence(skeleton.up_axis))
        psi = hpt[:, 0]
        feats["root_tilt"] = hpt[:, 1:]
        q_tilt = quaternion_product(_axis_quaternion(-psi, u), q_world)
        feats["root_tilt_quaternion"] = _continuous_quaternions(q_tilt)
        feats["root_tilt_rotation_vector"] = 2.0 * _qlog(feats["root_tilt_quaternion"])
    else:
        psi = np.zeros(n)
    dpsi = np.zeros(n)
    vel = np.zeros((n, 2))
    if n > 1:
        dpsi[1:] = np.diff(psi)
        dpsi[0] = dpsi[1]
        vel[1:] = _rotate_horizontal(np.diff(p[:, h], axis=0), -psi[1:])
        vel[0] = vel[1]
    feats["heading_velocity"] = dpsi
    feats["root_velocity"] = vel
    p_init = p[0].copy()
    p_init[h] -= _rotate_horizontal(vel[:1], psi[:1])[0]
    return feats, p_init, float(psi[0] - dpsi[0])


def _continuous_quaternions(q: Array) -> Array:
    """Canonical first frame, then no sign jumps along frames (axis 0)."""
    q = np.array(q, dtype=np.float64)
    q[:1] = canonical_quaternion(q[:1])
    return smooth_quaternion_trajectory(q, axis=0)


def _clip_label(clip: Clip, i: int) -> str:
    return f"clip {i} ({clip.source})" if clip.source else f"clip {i}"


def _skeleton_difference(a: Skeleton, b: Skeleton) -> str:
    """How two skeletons differ, or "" when one observation layout fits both."""
    if a is b:
        return ""
    if a.joint_names != b.joint_names:
        only_a = [n for n in a.joint_names if n not in b.joint_names][:5]
        only_b = [n for n in b.joint_names if n not in a.joint_names][:5]
        return (
            f"joint names differ ({a.n_joints} vs {b.n_joints} joints; "
            f"only in the first: {only_a}, only in the other: {only_b})"
        )
    for label, x, y in (("parents", a.parents, b.parents), ("end-site parents", a.end_site_parents,
                                                            b.end_site_parents)):  # fmt: skip
        if x.shape != y.shape or not np.array_equal(x, y):
            return f"{label} differ"
    if a.channels != b.channels:
        j = next(i for i, (x, y) in enumerate(zip(a.channels, b.channels, strict=True)) if x != y)
        return f"channels of joint {a.joint_names[j]!r} differ: {list(a.channels[j])} vs {list(b.channels[j])}"
    if a.euler_sequences != b.euler_sequences:
        return "Euler sequences differ"
    if a.offset_frame != b.offset_frame or a.up_axis != b.up_axis:
        return "offset frame or up axis differ"
    for label, x, y in (("offsets", a.offsets, b.offsets), ("end-site offsets", a.end_site_offsets, b.end_site_offsets),
                        ("axis rotations", a.axis_rotations, b.axis_rotations)):  # fmt: skip
        tol = 1e-9 * max(1.0, float(np.max(np.abs(x), initial=0.0)))
        if not np.allclose(x, y, rtol=0.0, atol=tol):
            worst = int(np.argmax(np.max(np.abs(x - y), axis=-1)))
            owner = a.joint_names[worst] if label != "end-site offsets" else f"end site {worst}"
            return f"{label} differ (largest difference at {owner!r}: {x[worst].tolist()} vs {y[worst].tolist()})"
    return ""


def _fill_gaps(clip: Clip, max_gap: int | None, label: str, keep_missing: bool = False
               ) -> tuple[Array, np.ndarray, np.ndarray]:  # fmt: skip
    """Channel values with NaN samples interpolated; the filled mask, and the mask of samples kept missing.

    Position gaps up to ``max_gap`` frames are filled (and marked so); the other missing
    samples (longer gaps; every NaN rotation) are refused, or with ``keep_missing``
    interpolated only so that features can be computed, and returned as lost. A rotation
    channel is held at its last observed value instead (the first one before it is seen):
    Euler angles interpolated one by one pass through other rotations, and near gimbal
    lock through poses half a turn away, which would move the unwrapping of the features
    after the gap. Channels never observed stay NaN.
    """
    values = np.array(clip.values, dtype=np.float64)
    if np.isinf(values).any():
        raise InputError(f"{label}: channel values hold infinities")
    missing = np.isnan(values)
    lost = np.zeros(missing.shape, dtype=bool)
    if not missing.any():
        return values, missing, lost
    sk = clip.skeleton
    names = [f"{sk.joint_names[j]}/{c}" for j in range(sk.n_joints) for c in sk.channels[j]]
    rot = _rotation_channel_columns(sk)
    if missing[:, rot].any() and not keep_missing:
        col = int(np.flatnonzero(missing[:, rot].any(axis=0))[0])
        raise InputError(f"{label}: rotation channel {names[rot[col]]} holds NaN; only position channels can be "
                         "filled (keep_missing=True keeps them missing)")  # fmt: skip
    is_rotation = np.zeros(values.shape[1], dtype=bool)
    is_rotation[rot] = True
    frames = np.arange(values.shape[0])
    never = missing.all(axis=0)
    missing &= ~never  # never observed: left NaN, dropped as a constant NaN column later
    worst: tuple[int, int, int] = (0, -1, 0)  # (length, column, first frame)
    limit = np.inf if max_gap is None else max_gap
    for col in np.flatnonzero(missing.any(axis=0)):  # over channels with a gap
        m = missing[:, col]
        edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        run = np.repeat(stops - starts, stops - starts)  # the length of the gap each missing sample is in
        lost[m, col] = is_rotation[col] | (run > limit)
        longest = int(np.argmax(stops - starts))
        if not is_rotation[col] and stops[longest] - starts[longest] > worst[0]:
            worst = (int(stops[longest] - starts[longest]), int(col), int(starts[longest]))
        if is_rotation[col]:  # held, not interpolated: between Euler angles near gimbal lock lie other poses
            last = np.maximum.accumulate(np.where(~m, frames, -1))  # the observed frame at or before each
            source = np.where(last >= 0, last, np.flatnonzero(~m)[0])
            values[m, col] = values[source[m], col]
        else:
            values[m, col] = np.interp(frames[m], frames[~m], values[~m, col])
    length, col, first = worst
    if max_gap is None or length <= max_gap or keep_missing:
        return values, missing & ~lost, lost
    n_bad = int(missing.any(axis=0).sum())
    frames_text = f"{length} frame{'s' if length != 1 else ''}"
    current = f" (currently max_gap={max_gap})" if max_gap else ""
    raise InputError(
        f"{label}: {int(missing.sum())} position samples in {n_bad} channels are missing (NaN); the longest gap is "
        f"{names[col]}, {frames_text} from frame {first}. Pass max_gap={length} (or None) to fill gaps by linear "
        f"interpolation{current}"
    )
