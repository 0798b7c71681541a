"""Sampled latent trajectories of a fitted GPDM and the observations they map to.

A sample runs the dynamics one step at a time: from its own state ``x_t`` (and, for
second-order dynamics, its own ``x_{t-1}``) it draws the next latent velocity from the
dynamics GP's predictive distribution, ``v ~ N(μ_v, s² (var_f + σ_X²) I_m)`` (R&W Alg. 2.1
lines 4-6, plus the process noise of the GPDM's transition), and moves by it with the
latent space's step: ``x_{t+1} = v`` on R^d (Wang's GPDM predicts the next state), the
central projection ``Π_{x_t}(v)`` on S3 and the map ``h_{x_t}(v)`` on SE(3) (seed eqs. 6
and 20), so one step is a draw from the projected Gaussian of
:meth:`~mocap_gpdm.model.prediction.GPDMPredictions.step_distribution`. ``s²`` is a
variance scale (1: the model's own). The sampled states map to observations through the
observation GP's predictive mean, optionally plus a draw of ``c²`` times its predictive
variance and noise, ``c² (var_f + σ_Y²) / w_d²`` per column in standardised units,
independent at every step or an AR(1) over the steps (``noise_correlation``).

All samples move together: a step is one kernel evaluation and one triangular solve
for the ``n_samples`` states, not a loop over samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError

__all__ = ["SampledTrajectories", "sample_trajectories"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SampledTrajectories:
    """Sampled latent trajectories and their observations (:func:`sample_trajectories`).

    Attributes
    ----------
    points : ndarray, shape (n_samples, n_steps + 1, point_dim)
        Latent states (the latent space's kernel inputs); ``points[:, 0]`` is the start.
    observations : ndarray, shape (n_samples, n_steps + 1, D)
        Observation rows of those states, in the units of the training observations.
    """

    points: Array
    observations: Array

    @property
    def n_samples(self) -> int:
        return int(self.points.shape[0])


def _check_count(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise InputError(f"{name}: expected an integer >= {low}, got {value!r}")
    return int(value)


def sample_trajectories(
    model: Any,
    start: npt.ArrayLike,
    n_steps: int,
    n_samples: int,
    rng: np.random.Generator,
    *,
    previous: npt.ArrayLike | None = None,
    observation_noise: float = 0.0,
    variance_scale: float = 1.0,
    noise_correlation: float = 0.0,
) -> SampledTrajectories:
    """Draw ``n_samples`` latent trajectories of ``n_steps`` steps from ``start`` (module docstring).

    Parameters
    ----------
    model : GPDM
        A fitted model (:class:`~mocap_gpdm.model.gpdm.GPDM`; not imported here, which
        would make a cycle with the module of its predictions).
    start : array_like, shape (point_dim,)
        The state the samples start from (e.g. the last inferred context state).
    n_steps, n_samples : int
    rng : numpy.random.Generator
        Source of randomness; the same seed gives the same samples.
    previous : array_like, shape (point_dim,), optional
        The state before ``start`` (second-order dynamics and the last-step mean; default
        ``start``, i.e. at rest).
    observation_noise : float
        ``c²``: add a draw of ``c²`` times the observation GP's predictive variance and
        noise to the observations; 0 (default) gives its mean, the pose the model expects
        at each sampled state, 1 the model's own spread of poses around it.
    variance_scale : float
        ``s²``, multiplies the dynamics' predictive variance (a calibration fitted on
        held-out training data; 0 gives the mean dynamics, :meth:`GPDM.simulate`).
    noise_correlation : float in [0, 1)
        ``ρ``: the observation noise of step k is a stationary AR(1) over the steps,
        ``e_k = ρ e_{k-1} + √(1 - ρ²) z_k`` from ``e_0 = 0`` (variance ``1 - ρ^{2k}`` at step
        k, so none at the start and the full ``c²`` spread far from it); 0 (default) draws
        it independently at every step, the start included.

    Returns
    -------
    SampledTrajectories
    """
    if getattr(model, "params_", None) is None:
        raise InputError("model: sampling needs a fitted GPDM (call fit or load a model file)")
    n_steps = _check_count("n_steps", n_steps, 0)
    n_samples = _check_count("n_samples", n_samples, 1)
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected a numpy.random.Generator (numpy.random.default_rng(seed)), got {rng!r}")
    for name, value in (("variance_scale", variance_scale), ("observation_noise", observation_noise)):
        if isinstance(value, str) or not (np.isfinite(value) and value >= 0):
            raise InputError(f"{name}: expected a non-negative variance scale, got {value!r}")
    if isinstance(noise_correlation, str) or not (np.isfinite(noise_correlation) and 0 <= noise_correlation < 1):
        raise InputError(f"noise_correlation: expected a number in [0, 1), got {noise_correlation!r}")
    dim = model.latent_points.shape[1]
    x = np.asarray(start, dtype=np.float64)
    before = x if previous is None else np.asarray(previous, dtype=np.float64)
    for name, value in (("start", x), ("previous", before)):
        if value.shape != (dim,) or not np.all(np.isfinite(value)):
            raise InputError(f"{name}: expected a finite latent state of shape ({dim},), got shape {value.shape}")
    return _sample(model, x, before, n_steps, n_samples, rng, float(observation_noise), float(variance_scale),
                   float(noise_correlation))  # fmt: skip


def _sample(model: Any, x: Array, before: Array, n_steps: int, n_samples: int, rng: np.random.Generator,
            observation_noise: float, variance_scale: float, rho: float = 0.0) -> SampledTrajectories:  # fmt: skip
    m = model.latent.dof
    X = np.repeat(x[None, :], n_samples, axis=0)
    prev = np.repeat(before[None, :], n_samples, axis=0)
    out = np.empty((n_samples, n_steps + 1, x.shape[0]))
    out[:, 0] = X
    for t in range(n_steps):  # sequential in time; every sample moves at once
        mean, var = model.dynamics_predictive(X, prev, noise=True)
        V = mean + np.sqrt(variance_scale * var)[:, None] * rng.standard_normal((n_samples, m))
        X, prev = model.latent.step(X, V), X
        out[:, t + 1] = X
    flat = out.reshape(-1, x.shape[0])
    Ks = model.observation_kernel_(flat, model.observation_support_)
    Yn = model.observation_gp_.mean(Ks)
    if observation_noise > 0:
        var = model.observation_gp_.variance(Ks, model.observation_kernel_.diag(flat)) + model.observation_noise_
        z = rng.standard_normal((n_samples, n_steps + 1, Yn.shape[1]))
        if rho > 0:  # AR(1) over the steps from e_0 = 0, every sample and column at once
            z[:, 0] = 0.0
            for t in range(1, n_steps + 1):
                z[:, t] = rho * z[:, t - 1] + np.sqrt(1.0 - rho**2) * z[:, t]
        Yn = Yn + np.sqrt(observation_noise * var)[:, None] / model.scales_ * z.reshape(Yn.shape)
    Y = Yn * model.y_std_ + model.y_mean_
    return SampledTrajectories(out, Y.reshape(n_samples, n_steps + 1, -1))
