"""The latent trajectory of a GPDM, its mean prediction and its projected uncertainty.

Entities (all under ``latent``, in latent units; the latent unit is the observation
kernel's length scale):

* ``latent/trajectory``: static line strips of the learned states, one per sequence;
* ``latent/prediction``: static line strip of the mean prediction after the training window;
* ``latent/pose``: the frame of the state at every frame (learned, then predicted): three
  :class:`rerun.Arrows3D`, its rotated x (red), y (green) and z (blue) axes;
* ``latent/uncertainty/translation``: :class:`rerun.Ellipsoids3D` per frame, the 2σ ball of
  the dynamics GP's prediction of the next translation (se3) or next state (euclidean),
  drawn no larger than ``max_radius`` times the extent of the learned trajectory (the
  largest side of its bounding box), so that the trajectory stays visible when the
  variance of a long forecast grows; a clipped ball is labelled with its true 2σ;
* ``latent/uncertainty/rotation``: per frame, samples of the projected Gaussian of the next
  rotation (so3, se3; seed eqs. 6, 20) drawn as the tips of the rotated frame axes
  (red x, green y, blue z) around the predicted next position.

Where a state sits and how it is turned is the latent space's to say
(:meth:`~mocap_gpdm.model.latent.LatentSpace.display`): se3, its translation and rotation;
so3, its rotation vector (radians) and rotation; euclidean, its first three coordinates.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..geometry import rotate_vectors
from ..model.gpdm import GPDM

__all__ = ["latent_frames", "latent_states", "log_latent", "clipped_radii"]

Array = npt.NDArray[np.float64]
_AXIS_COLORS = np.array([[230, 60, 60], [60, 200, 60], [60, 110, 240]], dtype=np.uint8)


def latent_frames(model: GPDM, X: npt.ArrayLike | None = None) -> tuple[Array, Array | None]:
    """Positions (n, 3) and orientations (n, 4, wxyz, or None for Euclidean) of latent states ``X``."""
    X = model.latent_points if X is None else np.atleast_2d(np.asarray(X, dtype=np.float64))
    return tuple(model.latent.display(X))


def latent_states(model: GPDM, rows: int | None = None, n_forecast: int = 0) -> tuple[Array, int]:
    """The latent states on the ``frame`` timeline: learned ones, then the mean prediction.

    Parameters
    ----------
    model : GPDM
    rows : int, optional
        Number of learned states of the first sequence shown (default: the whole sequence).
    n_forecast : int
        Steps of mean prediction (:meth:`GPDM.simulate`) from the last of them.

    Returns
    -------
    X : ndarray, shape (rows + n_forecast, point_dim)
        Latent points (dual quaternions, quaternions or coordinates, see
        :func:`latent_frames`).
    rows : int
        How many of them are learned.
    """
    X_all = model.latent_points
    starts = list(model.sequence_starts_) + [X_all.shape[0]]
    rows = starts[1] if rows is None else int(rows)
    X = X_all[:rows]
    if n_forecast > 0:
        X = np.concatenate([X, model.simulate(X[-1], int(n_forecast))[1:]], axis=0)
    return X, rows


def clipped_radii(radii: npt.ArrayLike, extent: float, max_radius: float = 0.1) -> tuple[Array, np.ndarray]:
    """Radii to draw: ``radii`` capped at ``max_radius * extent``.

    Parameters
    ----------
    radii : array_like, shape (n,)
        True radii (e.g. 2σ), latent units.
    extent : float
        Size of what must stay visible (the learned trajectory's largest bounding-box side).
    max_radius : float
        Largest drawn radius, as a fraction of ``extent``.

    Returns
    -------
    drawn : ndarray, shape (n,)
    clipped : ndarray of bool, shape (n,)
        Where ``drawn < radii``.
    """
    radii = np.asarray(radii, dtype=np.float64)
    cap = float(max_radius) * float(extent)
    if not (np.isfinite(cap) and cap > 0):
        return radii.copy(), np.zeros(radii.shape, dtype=bool)
    clipped = ~(radii <= cap)  # NaN and inf count as clipped
    return np.where(clipped, cap, radii), clipped


def _next_positions(model: GPDM, X: Array, mean: Array) -> Array:
    """Positions of the mean next states ``h_x(μ_v(x))``."""
    return latent_frames(model, model.latent.step(X, mean))[0]


def log_latent(
    rec,
    model: GPDM,
    *,
    rows: int | None = None,
    n_forecast: int = 0,
    samples: int = 24,
    seed: int = 0,
    axis_length: float = 0.15,
    max_radius: float = 0.1,
    states: tuple[Array, int] | None = None,
) -> None:
    """Log the latent space of a fitted ``model`` (see the module docstring).

    Parameters
    ----------
    rec : rerun.RecordingStream
    model : GPDM
    rows : int, optional
        Number of learned states of the first sequence, the ones on the ``frame`` timeline
        (default: the whole first sequence).
    n_forecast : int
        Frames of mean prediction after the last of those states (frames ``rows`` on).
    samples : int
        Samples of the projected Gaussian per frame for the rotation uncertainty.
    seed : int
        Seed of those samples.
    axis_length : float
        Length of the pose axes, latent units.
    max_radius : float
        Largest drawn 2σ radius, as a fraction of the learned trajectory's extent
        (:func:`clipped_radii`).
    states : tuple, optional
        :func:`latent_states` of ``model``, ``rows`` and ``n_forecast``, if already computed.
    """
    import rerun as rr

    X_all = model.latent_points
    starts = list(model.sequence_starts_) + [X_all.shape[0]]
    pos_all, _ = latent_frames(model, X_all)
    strips = [pos_all[a:b].astype(np.float32) for a, b in zip(starts[:-1], starts[1:], strict=True)]
    rec.log("latent/trajectory", rr.LineStrips3D(strips, radii=0.004, colors=(150, 150, 150)), static=True)

    X, rows = latent_states(model, rows, n_forecast) if states is None else states
    n = X.shape[0]
    frames = rr.TimeColumn("frame", sequence=np.arange(n))
    pos, q = latent_frames(model, X)
    if n > rows:  # the prediction starts at the last learned state
        strip = pos[rows - 1 :].astype(np.float32)
        rec.log("latent/prediction", rr.LineStrips3D([strip], radii=0.006, colors=(255, 150, 40)), static=True)
    axes = np.eye(3)
    if q is None:
        vectors = np.broadcast_to(axis_length * axes, (n, 3, 3))
    else:
        vectors = axis_length * rotate_vectors(q[:, None, :], axes[None, :, :])  # (n, 3 axes, 3)
    origins = np.repeat(pos[:, None, :], 3, axis=1)
    rec.log("latent/pose", rr.Arrows3D.from_fields(colors=_AXIS_COLORS, radii=0.004), static=True)
    rec.send_columns(
        "latent/pose",
        indexes=[frames],
        columns=rr.Arrows3D.columns(
            vectors=vectors.reshape(-1, 3).astype(np.float32), origins=origins.reshape(-1, 3).astype(np.float32)
        ).partition([3] * n),
    )

    mean, var = model.dynamics_predictive(X)
    sigma = np.sqrt(var)
    nxt = _next_positions(model, X, mean)
    if model.latent.position_uncertainty:
        extent = float(np.max(np.ptp(pos_all, axis=0))) if len(pos_all) else 0.0
        drawn, clipped = clipped_radii(2.0 * sigma, extent, max_radius)
        labels = [f"2σ = {r:.3g} (clipped to {max_radius * extent:.2g})" for r in (2.0 * sigma)[clipped]]
        rec.log("latent/uncertainty/translation", rr.Ellipsoids3D.from_fields(colors=(255, 150, 40)), static=True)
        rec.send_columns(
            "latent/uncertainty/translation",
            indexes=[frames],
            columns=[
                *rr.Ellipsoids3D.columns(
                    centers=nxt.astype(np.float32), half_sizes=np.repeat(drawn[:, None], 3, axis=1).astype(np.float32)
                ),
                *rr.Ellipsoids3D.columns(labels=labels).partition(clipped.astype(np.int64)),
            ],
        )
    if model.latent.projected and samples > 0:
        draws = model.step_distribution(X).sample(np.random.default_rng(seed), int(samples))  # (S, n, 4|8)
        qs = draws[..., :4]
        tips = nxt[None, :, None, :] + axis_length * rotate_vectors(qs[:, :, None, :], axes[None, None, :, :])
        tips = np.transpose(tips, (1, 0, 2, 3)).reshape(n, -1, 3)  # (n, S·3, 3)
        colors = np.tile(_AXIS_COLORS, (int(samples), 1))
        rec.log("latent/uncertainty/rotation", rr.Points3D.from_fields(radii=0.004, colors=colors), static=True)
        rec.send_columns(
            "latent/uncertainty/rotation",
            indexes=[frames],
            columns=rr.Points3D.columns(positions=tips.reshape(-1, 3).astype(np.float32)).partition(
                [tips.shape[1]] * n
            ),
        )
