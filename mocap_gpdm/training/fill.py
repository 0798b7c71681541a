"""Filling gaps in a clip with a GPDM trained on the clip itself (DESIGN.md §12).

A gap is a set of joints missing in a range of frames (:class:`Gap`): whole frames
(every joint), a joint lost for a while, or a body part. :func:`fill_clip` encodes the
clip, marks the observation entries of the gap as missing, fits a GPDM to the rest
(:meth:`~mocap_gpdm.model.gpdm.GPDM.fit` with NaN entries: the latent states of the gap
frames are placed by the dynamics, the missing entries predicted by the observation GP
given each column's observed rows; two starts, the better posterior kept) and writes the
predicted entries back into the clip's channels, with their predictive standard deviation
(the GP's and, through a Laplace approximation, the latent states'). Channel samples
outside the gap are the clip's own, bit for bit.

Root channels in a whole-frame gap are decoded from predicted velocities, so they drift;
they are bridged onto the clip's own values on both sides of the gap (a linear correction
of the decoded trajectory, zero at the frame before the gap and matching the frame after).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import Clip
from ..errors import InputError
from ..geometry import (
    euler_from_quaternion,
    quaternion_from_euler,
    quaternion_inverse,
    quaternion_product,
    quaternion_slerp,
)
from ..model.gpdm import GPDM
from ..model.inference import aligned_rows
from ..model.missing import interpolate_missing
from ..observations import FeatureSpec, clip_from_observations, observations_from_clip
from .fit import make_gpdm, perturbed_start, prepare_training
from .forecast import _ENCODING_KEYS, _angle_shift, _check_skeleton, pose_features, pose_metric
from .gap_baselines import nearest_fill, spline_fill

__all__ = ["FillResult", "Gap", "fill_clip", "fill_with_model", "parse_frame_range"]


@dataclass(frozen=True)
class Gap:
    """Joints missing in a range of frames.

    Attributes
    ----------
    joints : tuple of str
        Joint names; empty: every joint (whole frames).
    frames : (int, int) or None
        Half-open range ``[A, B)`` of 0-based frame numbers; None: every frame.
    """

    joints: tuple[str, ...] = ()
    frames: tuple[int, int] | None = None

    def check(self, clip: Clip) -> tuple[np.ndarray, tuple[int, int]]:
        """The joint indices and the frame range of this gap in ``clip``; clear errors otherwise."""
        names = clip.skeleton.joint_names
        unknown = [j for j in self.joints if j not in names]
        if unknown:
            shown = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
            raise InputError(f"joints: {', '.join(unknown)} not in the clip's skeleton (its joints: {shown})")
        if not self.joints and self.frames is None:
            raise InputError("gap: give the joints, the frames or both")
        joints = np.array([names.index(j) for j in self.joints] if self.joints else range(len(names)), dtype=np.intp)
        if self.frames is None:
            return joints, (0, clip.n_frames)
        a, b = self.frames
        if not (0 <= a < b <= clip.n_frames):
            raise InputError(f"gap: frames {a}:{b} are not a range inside the clip's frames 0:{clip.n_frames}")
        return joints, (int(a), int(b))

    def samples(self, clip: Clip) -> tuple[np.ndarray, tuple[int, int], np.ndarray]:
        """:meth:`check`, and the channel samples (frames, channels) the gap declares missing.

        ``Gap()`` declares none (joints ``()``, frames ``(0, 0)``); a clip with no NaN
        sample then has nothing to fill, which is a clear error.
        """
        declared = np.zeros(clip.values.shape, dtype=bool)
        if not self.joints and self.frames is None:
            if not np.isnan(clip.values).any():
                raise InputError("gap: give the joints, the frames or both (the clip has no missing samples to fill)")
            return np.zeros(0, dtype=np.intp), (0, 0), declared
        joints, (a, b) = self.check(clip)
        sk = clip.skeleton
        for j in joints:
            declared[a:b, sk.channel_starts[j] + np.arange(len(sk.channels[j]))] = True
        return joints, (a, b), declared


def parse_frame_range(text: str) -> tuple[int, int]:
    """``"A:B"`` as the half-open range ``(A, B)`` of 0-based frame numbers."""
    parts = str(text).split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = int(parts[0]), int(parts[1])
    except ValueError:
        raise InputError(f"gap: expected A:B (0-based frames, B excluded), got {text!r}") from None
    if a < 0 or b <= a:
        raise InputError(f"gap: expected 0 <= A < B in A:B, got {text!r}")
    return a, b


def channel_joints(sk) -> np.ndarray:
    """The joint of every channel column of ``sk``'s clips, shape (n_channels,)."""
    return np.repeat(np.arange(sk.n_joints), [len(c) for c in sk.channels])


def joints_of_samples(sk, samples: np.ndarray) -> np.ndarray:
    """Which joints have a marked channel in every frame: ``samples`` (frames, n_channels) → (frames, joints)."""
    out = np.zeros((samples.shape[0], sk.n_joints), dtype=bool)
    np.logical_or.at(out.T, channel_joints(sk), samples.T)
    return out


@dataclass(frozen=True)
class FillResult:
    """A clip with its gap filled.

    Attributes
    ----------
    clip : Clip
        The completed clip (the input's channels outside the gap, unchanged).
    filled : ndarray of bool, shape (n_frames, n_channels)
        The channel samples that were filled.
    std : ndarray, shape (n_frames, n_channels)
        Predictive standard deviation of every filled sample in the channel's units
        (degrees for rotations), NaN where it is not a single feature of the model (root
        channels decoded from velocities, heading and tilt) and where nothing was filled.
    model : GPDM
        The model fitted to the clip with the gap left out.
    report : dict
        What ``FILE.report.json`` holds (:meth:`report_dict`).
    """

    clip: Clip
    filled: np.ndarray
    std: np.ndarray
    model: GPDM
    report: dict[str, Any]

    @property
    def filled_joints(self) -> np.ndarray:
        """Which joints were filled in every frame, shape (n_frames, n_joints)."""
        return joints_of_samples(self.clip.skeleton, self.filled)

    def samples(self) -> list[dict[str, Any]]:
        """Every filled sample: frame, joint, channel, value and standard deviation (None when unknown)."""
        sk = self.clip.skeleton
        starts = sk.channel_starts
        joint_of = channel_joints(sk)
        rows, cols = np.nonzero(self.filled)
        out = []
        for t, c in zip(rows.tolist(), cols.tolist(), strict=True):
            j = int(joint_of[c])
            sd = float(self.std[t, c])
            out.append({"frame": t, "joint": sk.joint_names[j], "channel": sk.channels[j][c - starts[j]],
                        "value": float(self.clip.values[t, c]), "std": None if np.isnan(sd) else sd})  # fmt: skip
        return out


def fill_clip(
    clip: Clip,
    gap: Gap,
    *,
    latent: str = "se3",
    iters: int = 2000,
    seed: int = 0,
    inducing: int | str = "auto",
) -> FillResult:
    """Fill ``gap`` and every missing (NaN) sample of ``clip`` with a GPDM trained on the rest of the clip.

    Parameters
    ----------
    clip : Clip
        A joint-angle clip (BVH, ASF/AMC) or a marker clip (C3D, NaN where a marker was
        not seen).
    gap : Gap
        What else is missing (``Gap()``: only the NaN samples). Joints without frames are
        missing in every frame: nothing in the clip itself says where they are (a model
        trained on other clips is needed). Channels that are NaN in every frame cannot be
        filled; they are listed in ``report["not_filled"]``.
    latent, iters, seed, inducing :
        As in :func:`~mocap_gpdm.training.train_on_clips`.

    Raises
    ------
    InputError
        For an unknown joint, a frame range outside the clip, a gap that leaves nothing
        of a joint to learn from, or a clip too short for the model.
    """
    sk = clip.skeleton
    n = clip.n_frames
    nan = np.isnan(clip.values)
    never = nan.all(axis=0)
    joints, (a, b), declared = gap.samples(clip)
    if gap.joints and (a, b) == (0, n):
        raise InputError(
            f"joints {', '.join(gap.joints)}: missing in every frame, so the clip cannot say where they are; "
            "fill them with a model trained on other clips of the skeleton (--model)"
        )
    joint_of = channel_joints(sk)
    lost = sorted({sk.joint_names[j] for j in joint_of[never & declared.any(axis=0)]})
    if lost:
        raise InputError(f"joints {', '.join(lost)}: missing in every frame, so the clip cannot say where they are; "
                         "fill them with a model trained on other clips of the skeleton (--model)")  # fmt: skip
    filled = (declared | nan) & ~never
    unfillable = sorted({sk.joint_names[j] for j in joint_of[never]})

    # the observations of the clip with the gap's samples missing; columns never observed are left out of the fit
    obs = prepare_training([_with_missing(clip, declared)], inducing=inducing, keep_missing=True).obs
    missing = ~obs.observed
    seen = ~missing.all(axis=0)
    Y = obs.Y[:, seen]
    model, start = _best_fit(Y, missing[:, seen], obs.sequence_starts, latent, inducing, iters, seed)
    mean, std = np.full(obs.Y.shape, np.nan), np.full(obs.Y.shape, np.nan)
    mean[:, seen], std[:, seen] = model.missing_predictions()
    decoded = clip_from_observations(np.where(missing, mean, obs.Y), obs.spec, sequence=0).values
    values, sd = _write_back(clip, filled, decoded, std, obs.spec, joints, (a, b))
    report = {
        **_gap_report(clip, gap, joints, (a, b), nan, filled), "not_filled": unfillable, "latent": latent,
        "solver": model.solver, "iterations": model.report_.iterations, "converged": model.report_.converged,
        "start": start,
    }  # fmt: skip
    return FillResult(clip.with_values(values), filled, sd, model, report)


def fill_with_model(
    clip: Clip,
    gap: Gap,
    model: GPDM,
    spec: FeatureSpec,
    encoding: dict[str, Any],
    *,
    iters: int = 500,
    source: str | None = None,
) -> FillResult:
    """Fill ``gap`` and every missing (NaN) sample of ``clip`` with a model trained on other clips.

    The clip is encoded as the model's training clips were (``encoding``; with the
    model's thinning ``every = k``, each of the k interleaved frame sequences on its
    own), the entries of the gap are marked missing, and the latent states of all its
    frames are inferred with the model fixed, from the observed entries and the dynamics
    (:meth:`~mocap_gpdm.model.gpdm.GPDM.predict_missing`, started from the training
    states that replay the clip best, :func:`~mocap_gpdm.model.inference.aligned_rows`;
    the observed entries measured in joint positions with the tolerance of another take,
    :func:`~mocap_gpdm.training.forecast.pose_metric`, as a forecast from another clip is:
    with the training noise they pull the states off the learned path).
    A missing entry is the model's prediction at its frame's state plus the clip's own
    offset from the model in that column, interpolated linearly in time between the
    frames around the gap where the column is observed (constant beyond the first or
    last; zero for a column never observed): another take differs from the training
    takes, and the fill joins the clip's frames on both sides of the gap instead of
    jumping to the model's pose. Unlike :func:`fill_clip`, a joint or marker missing in
    every frame can be filled.

    Parameters
    ----------
    clip : Clip
        A clip of the model's skeleton (same joints, hierarchy and channels).
    gap : Gap
        What else is missing (``Gap()``: only the NaN samples; ``Gap(joints)``: the
        joints in every frame).
    model, spec, encoding :
        A trained model, its FeatureSpec and how its clips were encoded
        (:func:`~mocap_gpdm.training.load_trained` and
        :func:`~mocap_gpdm.training.encoding_of` of its file's metadata).
    iters : int
        L-BFGS-B iteration cap of the inference.
    source : str, optional
        The model file, for the report.

    Raises
    ------
    InputError
        For a clip of another skeleton or encoding, an unknown joint, a frame range outside
        the clip, nothing to fill, or a clip shorter than two frames at the model's rate.

    Notes
    -----
    ``report["model_misfit_mm"]``: the mean position error of the model's prediction of the
    clip's observed joints (root-relative, heading removed; over the frames and joints
    whose channels were all observed). A fill is seldom much better than this; a clip whose
    motion the model never saw (another style) gets a large one, and :func:`fill_clip` may
    then do better.
    """
    sk = clip.skeleton
    _check_skeleton(spec.skeleton, sk, clip.source)
    n = clip.n_frames
    nan = np.isnan(clip.values)
    joints, (a, b), declared = gap.samples(clip)
    filled = declared | nan
    every = int(encoding.get("every", 1))
    if n < 2 * every:
        raise InputError(f"{clip.source or 'clip'}: {n} frames; the model (every {every}) needs at least {2 * every}")
    options = {k: v for k, v in encoding.items() if k in _ENCODING_KEYS} | {"max_gap": 0, "keep_missing": True}
    gappy = _with_missing(clip, declared)
    decoded = np.empty_like(clip.values)
    std = np.empty((n, model.y_mean_.shape[0]))
    X = model._Yn * model.scales_
    metric = pose_metric(model, spec)
    converged, misfit = True, []
    for p in range(every):  # the k interleaved sequences at the model's frame rate
        obs = observations_from_clip(gappy.subsample(every, p), **options)
        if obs.spec.names != spec.names:
            raise InputError(f"{clip.source or 'clip'}: encodes to other observation columns than the model's")
        shift = _angle_shift(obs.Y, obs.spec, model.y_mean_)
        Y = obs.Y - shift
        missing = np.isnan(Y)
        start = aligned_rows(X, model.sequence_starts_, (Y - model.y_mean_) / model.y_std_ * model.scales_)
        mean, std[p::every], inferred = model.predict_missing(Y, init=model.params_[start], metric=metric,
                                                              max_iter=iters)  # fmt: skip
        seen = ~joints_of_samples(sk, filled[p::every])  # (frames, joints) whose channels were all observed
        if seen.any():
            gaps = pose_features(np.where(missing, mean, Y), obs.spec) - pose_features(mean, obs.spec)
            misfit.append(np.linalg.norm(gaps.reshape(gaps.shape[0], -1, 3), axis=-1)[seen])
        mean += _carried_offsets(np.where(missing, np.nan, Y - mean))
        rows = np.where(missing, mean, Y) + shift  # back on the clip's own angle branches
        decoded[p::every] = clip_from_observations(rows, obs.spec, sequence=0).values
        converged &= inferred.converged
    values, sd = _write_back(clip, filled, decoded, std, spec, joints, (a, b))
    report = {
        **_gap_report(clip, gap, joints, (a, b), nan, filled), "not_filled": [], "model": source,
        "latent": model.latent.name, "solver": model.solver, "converged": bool(converged),
    }  # fmt: skip
    if misfit:  # how far the model's poses lie from the clip's where it saw everything
        report["model_misfit_mm"] = float(np.mean(np.concatenate(misfit))) * 1e3 * sk.metres_per_unit
    return FillResult(clip.with_values(values), filled, sd, model, report)


def _with_missing(clip: Clip, samples: np.ndarray) -> Clip:
    """``clip`` with the channel ``samples`` (frames, channels) set missing (NaN)."""
    return clip.with_values(np.where(samples, np.nan, clip.values))


def _feature_channels(spec: FeatureSpec) -> tuple[np.ndarray, np.ndarray]:
    """The channel every kept feature column is (-1: none, e.g. root velocities) and its joint, each (D,)."""
    sk = spec.skeleton
    names = [name for name, k in zip(spec.all_names, spec.kept, strict=True) if k]
    channel_of = np.full(len(names), -1)
    joint_cols = np.empty(len(names), dtype=np.intp)
    for col, name in enumerate(names):
        joint, feature = name.split("/", 1)
        jj = sk.joint_index(joint)
        joint_cols[col] = jj
        if feature in sk.channels[jj]:
            channel_of[col] = sk.channel_starts[jj] + sk.channels[jj].index(feature)
    return channel_of, joint_cols


def _write_back(clip: Clip, filled: np.ndarray, decoded: np.ndarray, std: np.ndarray, spec: FeatureSpec,
                joints: np.ndarray, frames: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The clip's values with the ``filled`` samples from ``decoded`` (the root bridged), and their sd.

    ``std`` (frames, D): the predictive sd of every feature; a channel's sd is its
    feature's (degrees for rotations), NaN where it is not a single feature.
    """
    sk = clip.skeleton
    values = clip.values.copy()
    values[filled] = decoded[filled]
    root = int(np.flatnonzero(sk.parents < 0)[0])
    if not sk.is_marker_set and root in joints:
        _bridge_root(values, clip.values, decoded, sk, root, *frames)
    channel_of, joint_cols = _feature_channels(spec)
    sd = np.full(clip.values.shape, np.nan)
    direct = (channel_of >= 0) & (sk.is_marker_set | (joint_cols != root))
    rotation = np.array([c.endswith("rotation") for chans in sk.channels for c in chans])
    for col in np.flatnonzero(direct):
        ch = channel_of[col]
        sd[:, ch] = np.degrees(std[:, col]) if rotation[ch] else std[:, col]
    return values, np.where(filled, sd, np.nan)


def _gap_report(clip: Clip, gap: Gap, joints: np.ndarray, frames: tuple[int, int], nan: np.ndarray,
                filled: np.ndarray) -> dict[str, Any]:  # fmt: skip
    """What every fill's report says about the gap."""
    return {
        "source": clip.source,
        "frames": list(frames) if gap.frames is not None or gap.joints else None,
        "joints": [clip.skeleton.joint_names[j] for j in joints],
        "nan_samples_filled": int((nan & filled).sum()),
        "n_filled_samples": int(filled.sum()),
    }


def _carried_offsets(R: np.ndarray) -> np.ndarray:
    """Offsets ``R`` (frames, D; NaN where missing) interpolated linearly in time into their gaps.

    Constant before a column's first and after its last observed frame; zero in a column
    with none. Returned with zeros where ``R`` was observed (only the gaps receive it).
    """
    t = np.arange(R.shape[0])
    out = np.zeros_like(R)
    for d in np.flatnonzero(np.isnan(R).any(axis=0)):  # over columns with a gap, not frames
        seen = ~np.isnan(R[:, d])
        if seen.any():
            out[~seen, d] = np.interp(t[~seen], t[seen], R[seen, d])
    return out


def _best_fit(Y: np.ndarray, missing: np.ndarray, starts, latent: str, inducing: int | str, iters: int,
              seed: int) -> tuple[GPDM, str]:  # fmt: skip
    """The GPDM of ``Y`` (NaN in the gap) with the higher posterior from two starts.

    The latent start is PCA of the observations with the gap filled in two ways: by the
    nearest complete stretch or frame of the clip (:func:`nearest_fill`: where similar poses
    are) and by cubic splines in time (:func:`spline_fill`: the motion carried on smoothly).
    Which suits a gap depends on the motion (a repeated cycle, a start or a stop), so both
    fits run and the one with the lower negative log posterior is kept; returns it and the
    name of its start.
    """
    no_angles = np.zeros(missing.shape[1], dtype=bool)
    complete = interpolate_missing(Y, starts)  # only where the baselines read it: they fill the missing entries
    best, name = None, ""
    for fill in (nearest_fill, spline_fill):
        start = fill(complete, missing, no_angles)
        model = make_gpdm(latent, inducing=inducing)
        init = perturbed_start(model.initial_params(Y if start is None else start, starts), seed)
        model.fit(Y, starts, max_iter=int(iters), init=init)
        if best is None or model.report_.objective < best.report_.objective:
            best, name = model, fill.__name__.removesuffix("_fill")
    return best, name


def _bridge_root(values: np.ndarray, original: np.ndarray, decoded: np.ndarray, sk, root: int, a: int,
                 b: int) -> None:  # fmt: skip
    """The root's channels of frames ``a:b`` from ``decoded``, corrected onto ``original`` at both ends.

    Decoded from predicted velocities, the root drifts; its correction is the
    original-from-decoded transform at frame ``a - 1`` (identity before the clip's first
    frame) blended into the one at frame ``b`` (the one at ``a - 1`` after the last frame):
    linearly for positions, by slerp for the rotation (as quaternions: Euler angles near
    gimbal lock swing by 180° between neighbouring frames, and blending them one by one
    gave whole-body errors of half a metre), written back as Euler angles continuous with
    the frame before.
    """
    n = original.shape[0]
    w = (np.arange(a, b) - (a - 1)) / (b - (a - 1))
    pos = np.asarray(sk.channel_columns(root, "position"), dtype=np.intp)
    if pos.size:
        before = decoded[a - 1, pos] - original[a - 1, pos] if a > 0 else np.zeros(pos.size)
        after = decoded[b, pos] - original[b, pos] if b < n else before
        values[a:b, pos] = decoded[a:b][:, pos] - (before + w[:, None] * (after - before))
    rot = np.asarray(sk.channel_columns(root, "rotation"), dtype=np.intp)
    if rot.size != 3:
        return
    seq = sk.euler_sequences[root]
    q_dec = quaternion_from_euler(np.radians(decoded[:, rot]), seq)
    q_orig = quaternion_from_euler(np.radians(original[:, rot]), seq)

    def correction(t: int) -> np.ndarray:
        return quaternion_product(q_orig[t], quaternion_inverse(q_dec[t]))

    c_before = correction(a - 1) if a > 0 else np.array([1.0, 0.0, 0.0, 0.0])
    c_after = correction(b) if b < n else c_before
    q = quaternion_product(quaternion_slerp(c_before, c_after, w), q_dec[a:b])
    angles = np.degrees(euler_from_quaternion(q, seq))
    previous = original[a - 1, rot] if a > 0 else angles[0]
    values[a:b, rot] = np.unwrap(np.vstack([previous, angles]), period=360.0, axis=0)[1:]
