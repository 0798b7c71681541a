"""The latent space of a GPDM for a recording: states, mean prediction, clipped 2σ bands, rotation samples.

Where a state sits and how it is turned is the latent space's to say
(:meth:`~mocap_gpdm.model.latent.LatentSpace.display`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..geometry import rotate_vectors
from ..model.gpdm import GPDM
from .scenes import Array, LatentScene, UncertaintyBand


def latent_frames(model: GPDM, X: npt.ArrayLike | None = None) -> tuple[Array, Array | None]:
    """Positions (n, 3) and orientations (n, 4, wxyz, or None for vector latents) of latent states ``X``.

    ``X`` defaults to the learned states; :meth:`LatentSpace.display` says where a state is drawn.
    """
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
        Latent points (the latent space's kernel inputs).
    rows : int
        How many of them are learned.
    """
    X_all = model.latent_points
    starts = list(model.sequence_starts_) + [X_all.shape[0]]
    rows = starts[1] if rows is None else int(rows)
    X = X_all[:rows]
    if n_forecast > 0:
        X = np.concatenate([X, model.simulate(X[-1], int(n_forecast), previous=X[max(rows - 2, 0)])[1:]], axis=0)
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


def latent_scene(
    model: GPDM,
    *,
    rows: int | None = None,
    n_forecast: int = 0,
    samples: int = 24,
    seed: int = 0,
    axis_length: float = 0.15,
    max_radius: float = 0.1,
    states: tuple[Array, int] | None = None,
) -> LatentScene:
    """The latent space of a fitted ``model`` (see :class:`LatentScene`).

    Parameters
    ----------
    model : GPDM
    rows : int, optional
        Number of learned states of the first sequence, the ones on the ``frame`` timeline
        (default: the whole first sequence).
    n_forecast : int
        Frames of mean prediction after the last of those states (frames ``rows`` on).
    samples : int
        Samples of the projected Gaussian per frame for the rotation uncertainty.
    seed : int
        Seed of those samples (``numpy.random.default_rng(seed)``).
    axis_length : float
        Length of the pose axes, latent units.
    max_radius : float
        Largest drawn 2σ radius, as a fraction of the learned trajectory's extent
        (:func:`clipped_radii`).
    states : tuple, optional
        :func:`latent_states` of ``model``, ``rows`` and ``n_forecast``, if already computed.
    """
    space = model.latent
    X_all = model.latent_points
    starts = list(model.sequence_starts_) + [X_all.shape[0]]
    pos_all, _ = latent_frames(model, X_all)
    strips = tuple(pos_all[a:b] for a, b in zip(starts[:-1], starts[1:], strict=True))

    X, rows = latent_states(model, rows, n_forecast) if states is None else states
    n = X.shape[0]
    pos, q = latent_frames(model, X)
    prediction = pos[rows - 1 :] if n > rows else None  # the prediction starts at the last learned state
    axes = np.eye(3)
    if q is None:
        vectors = np.broadcast_to(axis_length * axes, (n, 3, 3)).copy()
    else:
        vectors = axis_length * rotate_vectors(q[:, None, :], axes[None, :, :])  # (n, 3 axes, 3)

    previous = np.concatenate([X[:1], X[:-1]])  # each state's predecessor (second-order dynamics)
    mean, var = model.dynamics_predictive(X, previous)
    sigma = np.sqrt(var)
    nxt = latent_frames(model, space.step(X, mean))[0]  # positions of h_x(μ_v(x))
    band = None
    if space.position_uncertainty:
        extent = float(np.max(np.ptp(pos_all, axis=0))) if len(pos_all) else 0.0
        drawn, clipped = clipped_radii(2.0 * sigma, extent, max_radius)
        labels = tuple(f"2σ = {r:.3g} (clipped to {max_radius * extent:.2g})" for r in (2.0 * sigma)[clipped])
        band = UncertaintyBand(2.0 * sigma, drawn, clipped, labels, max_radius * extent)
    tips = None
    if space.projected and samples > 0:
        draws = model.step_distribution(X, previous).sample(np.random.default_rng(seed), int(samples))  # (S, n, 4|8)
        qs = draws[..., :4]
        tips = nxt[None, :, None, :] + axis_length * rotate_vectors(qs[:, :, None, :], axes[None, None, :, :])
        tips = np.transpose(tips, (1, 0, 2, 3)).reshape(n, -1, 3)  # (n, S·3, 3)
    return LatentScene(
        trajectories=strips, frames=np.arange(n, dtype=np.int64), n_learned=int(rows), positions=pos, rotations=q,
        axes=vectors, prediction=prediction, next_positions=nxt, band=band, rotation_tips=tips,
        inducing=latent_frames(model, model.observation_support_)[0] if model.solver == "inducing" else None,
    )  # fmt: skip
