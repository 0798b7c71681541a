"""The dynamics GP's training pairs: which latent states map to which, and what they give it.

A GPDM's dynamics GP (DESIGN.md §4) learns the map from a state (first order) or a state and
its history (second order, Wang, Fleet & Hertzmann 2008) to the step to the next state,
within each sequence of the training data. :class:`Transitions` holds those pairs as row
indices and turns latent parameters into the GP's inputs and targets (and gradients back
into latent gradients); :func:`dynamics_space` says where the dynamics kernel lives.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .latent import LatentSpace
from .spaces import Space, StateHistory

__all__ = ["Pullbacks", "Transitions", "dynamics_space", "transition_indices"]

Array = npt.NDArray[np.float64]


def dynamics_space(latent: LatentSpace, order: int) -> Space:
    """Where the dynamics kernel of an order-``order`` GPDM on ``latent`` lives."""
    return latent.kernel_space if order == 1 else StateHistory(latent.kernel_space, latent.dof)


@dataclass(frozen=True)
class Transitions:
    """The dynamics GP's training pairs: rows ``this → next``, and ``before`` where the last step counts.

    Inputs: ``x_this`` (order 1) or ``[x_this, history(p_before, p_this)]`` (order 2,
    :meth:`~mocap_gpdm.model.latent.LatentSpace.history`). Targets: ``targets(p_this,
    p_next)``, minus the prior mean ``last_step(p_before, p_this)`` with ``mean=True``
    (:meth:`~mocap_gpdm.model.latent.LatentSpace.last_step`: the GP models the change of
    the step, so that off the data a prediction keeps its last step instead of stalling).
    Both need a predecessor: the first transition of every sequence is left out.

    With a predecessor, the steps ``before → this`` and ``this → next`` are the same
    consecutive pairs shifted by one: their targets are computed once, over ``steps`` (the
    first rows of every consecutive pair), and so are their gradients, and the latent's
    ``history`` and ``last_step`` reuse them where they are its default, the step's target.
    Every index array holds each row at most once, so gradients are added by plain indexing.
    """

    this: np.ndarray
    next: np.ndarray
    before: np.ndarray | None = None
    history: bool = False
    mean: bool = False
    steps: np.ndarray | None = None

    @classmethod
    def of(cls, starts: npt.ArrayLike, n: int, order: int = 1, mean: bool = False) -> Transitions:
        """Every transition inside a sequence (sequences start at ``starts``, ``n`` rows in all)."""
        this, nxt = transition_indices(starts, n)
        if order == 1 and not mean:
            return cls(this, nxt)
        keep = ~np.isin(this, np.asarray(starts, dtype=np.intp))  # x_this needs a predecessor
        return cls(this[keep], nxt[keep], this[keep] - 1, order == 2, bool(mean), steps=this)

    @property
    def order(self) -> int:
        return 2 if self.history else 1

    @functools.cached_property
    def _step_of(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions in ``steps`` of the steps ``this → next`` and ``before → this``."""
        return np.searchsorted(self.steps, self.this), np.searchsorted(self.steps, self.before)

    def inputs(self, latent: LatentSpace, P: Array, X: Array) -> tuple[Array, Array]:
        """Inputs (M, input_dim) and targets (M, dof) from parameters ``P`` and their kernel inputs ``X``."""
        if self.steps is None:
            return X[self.this], latent.targets(P[self.this], P[self.next])
        at_this, at_before = self._step_of
        steps = latent.targets(P[self.steps], P[self.steps + 1])
        V = steps[at_this]
        if self.mean:
            V = V - (steps[at_before] if _is_step(latent, "last_step") else
                     latent.last_step(P[self.before], P[self.this]))  # fmt: skip
        if not self.history:
            return X[self.this], V
        H = steps[at_before] if _is_step(latent, "history") else latent.history(P[self.before], P[self.this])
        return np.concatenate([X[self.this], H], axis=1), V

    def inputs_vjp(self, latent: LatentSpace, P: Array, gX: Array, g_inputs: Array, g_targets: Array) -> Array:
        """Gradient on ``P`` of the gradients ``gX`` on all kernel inputs, ``g_inputs`` on the
        dynamics inputs and ``g_targets`` on the targets (``gX`` is updated in place)."""
        return self.pullbacks(latent, P, g_inputs, g_targets).apply(latent, P, gX)

    def pullbacks(self, latent: LatentSpace, P: Array, g_inputs: Array, g_targets: Array) -> Pullbacks:
        """What :meth:`inputs_vjp` adds to the gradient on ``P`` besides the kernel inputs' own,
        computed before ``gX`` is known (the GPDM's objective does it while the observation
        term is still running); :meth:`Pullbacks.apply` finishes it."""
        d = latent.kernel_space.dim
        if self.steps is None:
            g_this, g_next = latent.targets_vjp(P[self.this], P[self.next], g_targets)
            return Pullbacks(self.this, g_inputs[:, :d], [(self.this, g_this), (self.next, g_next)])
        at_this, at_before = self._step_of
        g_steps = np.zeros((self.steps.size, g_targets.shape[1]))
        g_steps[at_this] = g_targets
        pulls = []
        for used, name, g in ((self.history, "history", g_inputs[:, d:]), (self.mean, "last_step", -g_targets)):
            if not used:
                continue
            if _is_step(latent, name):
                g_steps[at_before] += g
            else:
                pulls.append(getattr(latent, f"{name}_vjp")(P[self.before], P[self.this], g))
        g_a, g_b = latent.targets_vjp(P[self.steps], P[self.steps + 1], g_steps)
        adds = [(self.steps, g_a), (self.steps + 1, g_b)]
        for g_before, g_this in pulls:
            adds += [(self.before, g_before), (self.this, g_this)]
        return Pullbacks(self.this, g_inputs[:, :d], adds)


@dataclass(frozen=True)
class Pullbacks:
    """The dynamics term's gradient on the latents, pulled back but for the kernel inputs' share.

    That share goes through ``latent.points_vjp`` once, with the observation term's gradient on
    the same inputs (:meth:`apply`). ``g_this`` (n, dim) is the gradient on the states
    ``x_this`` of the dynamics inputs (rows ``this``); ``adds`` are the gradients on rows of
    ``P`` of the targets and histories, in the order :meth:`apply` adds them (the order of
    the sums is that of a single pull-back, so the result is the same to the last bit).
    """

    this: np.ndarray
    g_this: Array
    adds: list[tuple[np.ndarray, Array]]

    def apply(self, latent: LatentSpace, P: Array, gX: Array) -> Array:
        """The gradient on ``P`` with ``gX`` (N, dim), the other gradient on the kernel inputs (updated in place)."""
        gX[self.this] += self.g_this
        gP = latent.points_vjp(P, gX)
        for rows, g in self.adds:
            gP[rows] += g
        return gP


def _is_step(latent: LatentSpace, method: str) -> bool:
    """Whether ``latent``'s ``history`` or ``last_step`` is the default: the target of the step."""
    return getattr(type(latent), method) is getattr(LatentSpace, method)


def transition_indices(starts: npt.ArrayLike, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``t`` and ``t + 1`` of every transition inside a sequence (sequences start at ``starts``)."""
    starts = np.asarray(starts, dtype=np.intp)
    ends = np.append(starts[1:], n)
    prev = np.concatenate([np.arange(a, b - 1) for a, b in zip(starts, ends, strict=True)]).astype(np.intp)
    return prev, prev + 1
