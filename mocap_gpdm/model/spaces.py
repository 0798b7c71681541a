"""Input spaces of the kernels: each knows how its points are represented.

A kernel takes points of one space (GeometricKernels' separation of space and
kernel): the space validates arrays of points, draws random points and gives the
distance the paper uses on it. Kernels evaluate their formulas on the ambient
coordinates (4-vectors, 8-vectors), so that their input gradients are plain
ambient gradients; the GPDM keeps its latents on the manifold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..geometry import dual_quaternion_from_rotation_translation, mag_distance, random_quaternions
from ..geometry.distances import _arc

__all__ = [
    "Space",
    "Euclidean",
    "UnitQuaternions",
    "UnitDualQuaternions",
    "StateHistory",
    "space_to_dict",
    "space_from_dict",
]


@dataclass(frozen=True)
class Space:
    """Base class: points are rows of an array of shape ``(n, dim)``."""

    dim: int

    @property
    def name(self) -> str:
        return type(self).__name__

    def check(self, X: npt.ArrayLike, name: str = "X") -> np.ndarray:
        """Return ``X`` as a float64 ``(n, dim)`` array of finite values, or raise ``ValueError``."""
        try:
            X = np.asarray(X, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{name}: expected a numeric array of points, got {type(X).__name__} ({exc})") from None
        if X.ndim == 1 and self.dim == 1:
            X = X[:, None]
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise InputError(
                f"{name}: expected points of {self.name} as an array of shape (n, {self.dim}), got {X.shape}"
            )
        if not np.all(np.isfinite(X)):
            raise InputError(f"{name}: expected finite values, got NaN or infinite entries")
        return X

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def distance(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class Euclidean(Space):
    """R^dim with the Euclidean distance."""

    dim: int = 1

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Standard normal points, shape (n, dim)."""
        return rng.standard_normal((n, self.dim))

    def distance(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Pairwise Euclidean distances, shape (n, m)."""
        d2 = np.sum(X**2, 1)[:, None] + np.sum(Y**2, 1)[None, :] - 2.0 * X @ Y.T
        return np.sqrt(np.maximum(d2, 0.0))


@dataclass(frozen=True)
class UnitQuaternions(Space):
    """Rotations as unit quaternions (w, x, y, z), shape (n, 4); ``q ~ -q``."""

    dim: int = 4

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Haar-uniform rotations."""
        return random_quaternions(rng, n)

    def distance(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Pairwise ``d_arc`` (seed eq. 9), shape (n, m)."""
        return _arc(X[:, None, :], Y[None, :, :])


@dataclass(frozen=True)
class UnitDualQuaternions(Space):
    """Rigid transforms as unit dual quaternions (real wxyz, dual wxyz), shape (n, 8)."""

    dim: int = 8

    def random(self, rng: np.random.Generator, n: int, translation_scale: float = 1.0) -> np.ndarray:
        """Haar-uniform rotations with standard normal translations times ``translation_scale``."""
        return dual_quaternion_from_rotation_translation(
            random_quaternions(rng, n), translation_scale * rng.standard_normal((n, 3))
        )

    def distance(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Pairwise ``d_mag`` (seed eq. 21), shape (n, m)."""
        return mag_distance(X[:, None, :], Y[None, :, :])


@dataclass(frozen=True, init=False)
class StateHistory(Space):
    """Inputs of second-order dynamics: a latent state and its last step, side by side.

    A point is a row ``[x (state.dim), h (history_dim)]``: the state in the coordinates of
    ``state`` and, in R^history_dim, what led to it (Wang, Fleet and Hertzmann's
    second-order GPDM, PAMI 2008: the previous state on R^d; the last velocity
    ``h⁻¹(x_{t-1}, x_t)`` on rotations and poses).
    """

    dim: int
    state: Space
    history_dim: int

    def __init__(self, state: Space, history_dim: int) -> None:
        if not isinstance(state, Space) or isinstance(state, StateHistory):
            raise InputError(f"state: expected the space of a latent state, got {state!r}")
        if isinstance(history_dim, bool) or int(history_dim) != history_dim or history_dim < 1:
            raise InputError(f"history_dim: expected a positive dimension, got {history_dim!r}")
        object.__setattr__(self, "state", state)
        object.__setattr__(self, "history_dim", int(history_dim))
        object.__setattr__(self, "dim", state.dim + int(history_dim))

    @property
    def name(self) -> str:
        return f"StateHistory({self.state.name}, R^{self.history_dim})"

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Random states of ``state`` with standard normal histories."""
        return np.concatenate([self.state.random(rng, n), rng.standard_normal((n, self.history_dim))], axis=1)

    def distance(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Pairwise distance of the states (the histories do not enter), shape (n, m)."""
        d = self.state.dim
        return self.state.distance(X[:, :d], Y[:, :d])


def space_to_dict(space: Space) -> dict:
    """``{"type": ..., "dim": ...}`` for model files."""
    if isinstance(space, StateHistory):
        return {"type": "StateHistory", "dim": space.dim, "state": space_to_dict(space.state),
                "history_dim": space.history_dim}  # fmt: skip
    return {"type": type(space).__name__, "dim": space.dim}


def space_from_dict(d: dict) -> Space:
    """Inverse of :func:`space_to_dict`."""
    kinds = {"Euclidean": Euclidean, "UnitQuaternions": UnitQuaternions, "UnitDualQuaternions": UnitDualQuaternions}
    if isinstance(d, dict) and d.get("type") == "StateHistory":
        return StateHistory(space_from_dict(d.get("state")), d.get("history_dim"))
    try:
        kind = kinds[d["type"]]
    except (KeyError, TypeError):
        raise InputError(f"unknown space description {d!r}") from None
    return kind(int(d["dim"])) if kind is Euclidean else kind()
