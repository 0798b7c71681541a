"""A sampled forecast for a recording: the forecast skeleton, a 2σ band over the samples, the latent samples.

Every drawn size is capped by the size of what it belongs to, so that a spread that grows
with the horizon never hides the skeleton or the trajectory: a joint's 2σ half sizes at a
fraction of the skeleton's size (:func:`skeleton_extent`), the latent 2σ at a fraction of
the learned trajectory's extent (as :func:`~mocap_gpdm.presentation.clipped_radii` caps the
model view's ball); the labels and the panel say where a size was capped.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ..core.clip import Clip
from ..errors import InputError
from ..geometry import quaternion_from_matrix
from ..model.gpdm import GPDM
from ..model.latent import LatentSpace, make_latent
from .latent import clipped_radii, latent_frames
from .scenes import (
    BAND,
    FORECAST,
    GHOST,
    OBSERVED,
    Array,
    Ellipsoids,
    Eye,
    ForecastLayout,
    ForecastScene,
    SampledLatent,
    SpreadSeries,
)
from .skeleton import clip_scene, metres, overview_eye

__all__ = ["forecast_scene", "forecast_layout", "spread_ellipsoids", "skeleton_extent", "PREDICTED_CENTRE"]

#: The entity the forecast's skeleton view follows: the centroid of the forecast's joints (not drawn).
PREDICTED_CENTRE = "world/predicted/centre"

_UP_INDEX = {"x": 0, "y": 1, "z": 2}


def forecast_layout(latent: str | LatentSpace = "se3", **numbers: Any) -> ForecastLayout:
    """A sampled forecast's layout for a latent space (a :class:`LatentSpace` or its registered name).

    Without ``numbers`` (:class:`ForecastLayout`'s other fields) the skeleton camera only
    follows :data:`PREDICTED_CENTRE` and the latent camera is the viewer's: the layout of
    ``viewers/forecast_<latent>.rbl``.
    """
    space = make_latent(latent) if isinstance(latent, str) else latent
    numbers.setdefault("skeleton_eye", Eye(PREDICTED_CENTRE))
    return ForecastLayout(latent_view=space.view_name, **numbers)


def skeleton_extent(xyz: npt.ArrayLike) -> float:
    """The size of a skeleton: the largest side of its joints' bounding box, median over the frames.

    Parameters
    ----------
    xyz : array_like, shape (frames, joints, 3)
        Joint positions (NaN joints are ignored).

    Returns
    -------
    float
        Same unit as ``xyz`` (0 without finite joints).
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    finite = np.all(np.isfinite(xyz), axis=-1, keepdims=True)
    hi = np.where(finite, xyz, -np.inf).max(axis=1)
    lo = np.where(finite, xyz, np.inf).min(axis=1)
    sides = (hi - lo).max(axis=-1)
    sides = sides[np.isfinite(sides)]
    return float(np.median(sides)) if sides.size else 0.0


def spread_ellipsoids(points: npt.ArrayLike, extent: float, fraction: float) -> Ellipsoids:
    """2σ ellipsoids of samples along their principal axes, each half size capped at ``fraction * extent``.

    Parameters
    ----------
    points : array_like, shape (samples, ..., 3)
        Samples along the first axis (e.g. (samples, frames, joints, 3)).
    extent : float
        The size of what the ellipsoids belong to.
    fraction : float
        Largest drawn half size, as a fraction of ``extent``.

    Returns
    -------
    Ellipsoids
        Of shape ``points.shape[1:-1]``: centres at the samples' mean, true half sizes
        ``2 sqrt(λ)`` of the eigenvalues ``λ`` of their covariance (``S - 1`` in the
        denominator; zero for a single sample), rotations onto its eigenvectors.
    """
    P = np.asarray(points, dtype=np.float64)
    if P.ndim < 2 or P.shape[-1] != 3 or P.shape[0] < 1:
        raise InputError(f"points: expected samples of 3-D points, shape (samples, ..., 3), got {P.shape}")
    centres = P.mean(axis=0)
    d = P - centres
    cov = np.einsum("s...i,s...j->...ij", d, d) / max(P.shape[0] - 1, 1)
    bad = ~np.all(np.isfinite(cov), axis=(-2, -1))
    cov[bad] = 0.0
    lam, V = np.linalg.eigh(cov)  # ascending eigenvalues, eigenvectors in the columns
    V[..., :, 2] *= np.sign(np.linalg.det(V))[..., None]  # right-handed: a rotation
    true = 2.0 * np.sqrt(np.clip(lam, 0.0, None))
    true[bad] = np.nan
    drawn, clipped = clipped_radii(true.reshape(-1), extent, fraction)
    return Ellipsoids(
        centres=centres, half_sizes=drawn.reshape(true.shape), true_half_sizes=true,
        rotations=quaternion_from_matrix(V, atol=1e-5), clipped=clipped.reshape(true.shape).any(axis=-1),
        cap=float(fraction) * float(extent), extent=float(extent), fraction=float(fraction),
    )  # fmt: skip


def forecast_scene(
    model: GPDM,
    predicted: Clip,
    samples: Sequence[Clip],
    latent: npt.ArrayLike,
    sample_latent: npt.ArrayLike,
    *,
    context_frames: int,
    observed: Clip | None = None,
    title: str = "forecast",
    notes: Sequence[str] = (),
    ghosts: int = 5,
    max_half_size: float = 0.1,
    max_radius: float = 0.1,
    max_strips: int = 100,
) -> ForecastScene:
    """The scene of a forecast and its samples (see :class:`ForecastScene`).

    Parameters
    ----------
    model : GPDM
        The model that made the forecast.
    predicted : Clip
        The forecast (``ClipForecast.predicted``).
    samples : sequence of Clip
        The sampled forecasts (``ClipForecast.samples``), each of ``predicted``'s frames and skeleton.
    latent : array_like, shape (context_frames + frames, point_dim)
        The context's states, then the forecast's (``ClipForecast.latent``).
    sample_latent : array_like, shape (samples, frames + 1, point_dim)
        The samples' states, the last context state first (``ClipForecast.sample_latent``).
    context_frames : int
        ``c``, the number of context states in ``latent``.
    observed : Clip, optional
        The clip's own frames where it has them (``ClipForecast.observed``).
    title, notes : str, sequence of str
        The panel's title and lines about the samples (their seed and scales).
    ghosts : int
        How many samples are drawn as thin skeletons.
    max_half_size : float
        Largest drawn joint 2σ half size, as a fraction of the skeleton's size (:func:`skeleton_extent`).
    max_radius : float
        Largest drawn latent 2σ half size, as a fraction of the learned trajectory's extent.
    max_strips : int
        Most sampled latent trajectories drawn (the spread is of all of them).

    Raises
    ------
    InputError
        For samples or latent states that do not fit the forecast.
    """
    n, S = predicted.n_frames, len(samples)
    if S < 1:
        raise InputError("samples: a sampled forecast needs at least one sample")
    if any(s.n_frames != n or s.skeleton.joint_names != predicted.skeleton.joint_names for s in samples):
        raise InputError(f"samples: expected clips of the forecast's {n} frames and joints")
    dim = model.latent_points.shape[1]
    c = int(context_frames)
    X = np.asarray(latent, dtype=np.float64)
    XS = np.asarray(sample_latent, dtype=np.float64)
    if c < 1 or X.shape != (c + n, dim):
        raise InputError(f"latent: expected {c} context and {n} forecast states of dimension {dim}, got {X.shape}")
    if XS.shape != (S, n + 1, dim):
        raise InputError(f"sample_latent: expected shape ({S}, {n + 1}, {dim}), got {XS.shape}")

    pred = clip_scene(predicted, "predicted", color=FORECAST, radius=0.012)  # thin: the band shows around it
    obs = None
    if observed is not None and observed.n_frames:
        obs = clip_scene(observed, "observed", color=OBSERVED, capsules=False, centre=False, radius=0.008)
    ghost_scenes = tuple(
        clip_scene(s, f"samples/ghost_{i}", color=GHOST, capsules=False, centre=False, radius=0.008)
        for i, s in enumerate(samples[: max(0, int(ghosts))])
    )
    P = np.stack([metres(s) for s in samples])  # (S, n, J, 3)
    extent = skeleton_extent(pred.positions)
    band = spread_ellipsoids(P, extent, max_half_size)
    largest = np.max(band.true_half_sizes, axis=-1)  # (n, J)
    labels, tops = _band_labels(band, largest), _label_positions(band.centres, extent, pred.up_axis)

    lat = _sampled_latent(model, X, XS, c, max_radius, max_strips)
    frames = pred.frames
    spreads = (
        SpreadSeries("joint_2sigma_m/largest", "largest joint 2σ (m)", frames, np.nanmax(largest, axis=1),
                     BAND[:3]),
        SpreadSeries("joint_2sigma_m/mean", "mean joint 2σ (m)", frames, np.nanmean(largest, axis=1), GHOST),
        SpreadSeries("joint_2sigma_m/drawn", f"largest drawn (capped at {band.cap:.2g} m)", frames,
                     np.nanmax(band.half_sizes, axis=(1, 2)), FORECAST),
        SpreadSeries("latent_2sigma/largest", "largest latent 2σ", frames,
                     np.nanmax(lat.spread.true_half_sizes, axis=-1), BAND[:3]),
        SpreadSeries("latent_2sigma/drawn", f"drawn (capped at {lat.spread.cap:.2g})", frames,
                     np.nanmax(lat.spread.half_sizes, axis=-1), FORECAST),
    )  # fmt: skip
    # the camera frames the learned trajectory and the forecast: samples that wander far off may leave the view
    in_view = np.concatenate([*lat.trajectories, lat.context, lat.forecast])
    layout = forecast_layout(model.latent, skeleton_eye=pred.eye, latent_eye=overview_eye(in_view))
    text = _text(title, notes, S, len(ghost_scenes), band, lat, obs is not None)
    return ForecastScene(
        predicted=pred, observed=obs, ghosts=ghost_scenes, band=band, band_labels=labels,
        band_label_positions=tops, latent=lat, spreads=spreads, text=text, layout=layout,
    )  # fmt: skip


def _band_labels(band: Ellipsoids, largest: Array) -> tuple[str, ...]:
    out = []
    for f in range(largest.shape[0]):
        top = float(np.nanmax(largest[f])) if np.any(np.isfinite(largest[f])) else float("nan")
        k = int(band.clipped[f].sum())
        label = f"largest joint 2σ {top:.2f} m"
        if k:
            label += f", drawn capped at {band.cap:.2f} m on {k} joint{'s' if k > 1 else ''}"
        out.append(label)
    return tuple(out)


def _label_positions(centres: Array, extent: float, up_axis: str) -> Array:
    """Above the highest joint of every frame, at the joints' horizontal centroid."""
    up = _UP_INDEX.get(up_axis, 1)
    pos = np.nanmean(centres, axis=1)
    pos[:, up] = np.nanmax(centres[..., up], axis=1) + 0.2 * extent
    return pos


def _sampled_latent(model: GPDM, X: Array, XS: Array, c: int, max_radius: float, max_strips: int) -> SampledLatent:
    S, n1, dim = XS.shape
    starts = list(model.sequence_starts_) + [model.latent_points.shape[0]]
    learned = latent_frames(model)[0]
    strips = tuple(learned[a:b] for a, b in zip(starts[:-1], starts[1:], strict=True))
    extent = float(np.max(np.ptp(learned, axis=0))) if len(learned) else 0.0
    pos = latent_frames(model, X)[0]
    sample_pos = latent_frames(model, XS.reshape(-1, dim))[0].reshape(S, n1, 3)
    spread = spread_ellipsoids(sample_pos[:, 1:], extent, max_radius)  # (n,)
    true = np.max(spread.true_half_sizes, axis=-1)
    labels = tuple(f"2σ = {r:.3g} (clipped to {spread.cap:.2g})" for r in true[spread.clipped])
    shown = np.concatenate([learned, pos])
    box = np.stack([shown.min(axis=0) - 0.5 * extent, shown.max(axis=0) + 0.5 * extent])
    drawn = sample_pos[: max(1, int(max_strips))]
    inside = np.all((drawn >= box[0]) & (drawn <= box[1]), axis=-1)
    inside = np.cumprod(inside, axis=1).astype(bool)  # until a sample first leaves the box
    inside[:, 0] = True  # the last context state, where every sample starts
    lengths = inside.sum(axis=1)
    states_in = np.transpose(inside[:, 1:])  # (n, drawn)
    return SampledLatent(
        trajectories=strips, context=pos[:c], forecast=pos[c - 1 :],
        samples=tuple(p[:k] for p, k in zip(drawn, lengths, strict=True)), n_left=int(np.sum(lengths < n1)),
        box=box, frames=np.arange(n1 - 1, dtype=np.int64), states=pos[c:],
        sample_states=np.transpose(drawn[:, 1:], (1, 0, 2))[states_in], sample_counts=states_in.sum(axis=1),
        spread=spread, labels=labels, n_samples=S, line_radius=0.008 * extent if extent > 0 else 0.004,
    )  # fmt: skip


def _text(title: str, notes: Sequence[str], S: int, n_ghosts: int, band: Ellipsoids, lat: SampledLatent,
          observed: bool) -> str:  # fmt: skip
    """The panel: the notes (seed, scales), then what was capped, then what is drawn in which colour."""
    k, top = int(band.clipped.sum()), float(np.nanmax(band.true_half_sizes)) if band.true_half_sizes.size else 0.0
    lk, drawn = int(lat.spread.clipped.sum()), len(lat.samples)
    capped = f"**capped on {k} of {band.clipped.size} joint-frames**" if k else "none capped"
    latent_capped = f"**capped on {lk} of {lat.spread.clipped.size} frames**" if lk else "none capped"
    lines = [f"# {title}", "", *(f"- {note}" for note in notes)]
    lines.append(
        f"- **band** (blue): each joint's 2σ ellipsoid over the {S} samples, half sizes drawn at most "
        f"{band.cap:.2f} m ({100 * band.fraction:.0f} % of the skeleton's {band.extent:.2f} m): {capped} "
        f"(largest 2σ {top:.2f} m)"
    )
    lines.append(
        f"- **latent 2σ** of the samples' states, drawn at most {lat.spread.cap:.2g} "
        f"({100 * lat.spread.fraction:.0f} % of the learned trajectory's extent): {latent_capped}"
    )
    skeletons = ["orange: the forecast"] + (["grey: the clip's frames"] if observed else [])
    skeletons += [f"thin: {n_ghosts} samples"] if n_ghosts else []
    some = "" if drawn == S else f"{drawn} of "
    left = f", {lat.n_left} of them cut where they leave the view" if lat.n_left else ""
    lines.append(f"- {', '.join(skeletons)}; latent: learned (grey), context (white), forecast (orange), "
                 f"{some}the samples (blue{left})")  # fmt: skip
    return "\n".join(lines) + "\n"
