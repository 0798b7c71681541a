"""The kernel of second-order dynamics: a kernel on the state times a kernel on its last step.

On :class:`~mocap_gpdm.model.spaces.StateHistory` inputs ``z = [x, h]``,

    k(z, z') = k_state(x, x') · k_history(h, h'),

positive definite when both factors are (Schur product theorem). Two frames at the same
latent state but moving differently are then told apart, which is what lets a
second-order GPDM (Wang, Fleet and Hertzmann, PAMI 2008, §3.2) keep its speed and
direction through a cycle instead of stalling where two passes of the path come close.
"""

from __future__ import annotations

import numpy as np

from ..spaces import StateHistory
from .base import Kernel, _Pair, _PairCrossGram, _PairDiagGram
from .grams import CrossGram, DiagGram, ExpTerms, Gram, _ExpCrossGram, _ExpGram

__all__ = ["StateHistoryKernel"]


class _StateHistoryGram(Gram):
    def __init__(self, gs: Gram, gh: Gram) -> None:
        super().__init__(gs.K * gh.K)
        self.gs, self.gh = gs, gh

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        return np.concatenate([self.gs.theta_gradient(W * self.gh.K), self.gh.theta_gradient(W * self.gs.K)])

    def input_gradient(self, A: np.ndarray) -> np.ndarray:
        return np.concatenate([self.gs.input_gradient(A * self.gh.K), self.gh.input_gradient(A * self.gs.K)], axis=1)

    def full_gradient(self) -> np.ndarray:
        ds, dh = self.gs.full_gradient(), self.gh.full_gradient()
        return np.concatenate([ds * self.gh.K[..., None], dh * self.gs.K[..., None]], axis=-1)


class StateHistoryKernel(_Pair):
    """``k_state(x, x') · k_history(h, h')`` on inputs ``[x, h]`` (see the module docstring).

    Parameters
    ----------
    state : Kernel
        On the latent state's space.
    history : Kernel
        On R^m, the space of the last step.

    Hyperparameters are those of the two factors, prefixed ``k1__`` (state) and
    ``k2__`` (history).
    """

    _product = True

    def __init__(self, state: Kernel, history: Kernel) -> None:
        if not (isinstance(state, Kernel) and isinstance(history, Kernel)):
            raise TypeError("StateHistoryKernel: expected two kernels")
        self.k1, self.k2 = state, history
        self.space = StateHistory(state.space, history.space.dim)

    def describe(self) -> str:
        return f"{self.k1.describe()} * history {self.k2.describe()}"

    __repr__ = describe

    def _split(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = self.space.state.dim
        return X[:, :d], X[:, d:]

    @property
    def _fusable(self) -> bool:
        return self.k1._fusable and self.k2._fusable

    def _exp_terms(self, X: np.ndarray, Z: np.ndarray | None = None) -> ExpTerms:
        (x, h), d = self._split(X), self.space.state.dim
        z, g = (None, None) if Z is None else self._split(Z)
        return self.k1._exp_terms(x, z) + [(t, a + d, b + d) for t, a, b in self.k2._exp_terms(h, g)]

    def _gram(self, X: np.ndarray) -> Gram:
        if self._fusable:  # exp(E_state) ⊙ exp(E_history) = exp(E_state + E_history): one exponent
            return _ExpGram(self._exp_terms(X), X.shape[1])
        x, h = self._split(X)
        return _StateHistoryGram(self.k1._gram(x), self.k2._gram(h))

    def _cross(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        (x, h), (y, g) = self._split(X), self._split(Y)
        return self.k1._cross(x, y) * self.k2._cross(h, g)

    def _diag(self, X: np.ndarray) -> np.ndarray:
        x, h = self._split(X)
        return self.k1._diag(x) * self.k2._diag(h)

    def _cross_gram(self, X: np.ndarray, Z: np.ndarray) -> CrossGram:
        if self._fusable:
            return _ExpCrossGram(self._exp_terms(X, Z), X.shape[1])
        (x, h), (z, g) = self._split(X), self._split(Z)
        return _PairCrossGram(self.k1._cross_gram(x, z), self.k2._cross_gram(h, g), product=True, split=True)

    def _diag_gram(self, X: np.ndarray) -> DiagGram:
        x, h = self._split(X)
        return _PairDiagGram(self.k1._diag_gram(x), self.k2._diag_gram(h), product=True, split=True)
