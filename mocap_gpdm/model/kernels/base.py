"""Kernel objects in the scikit-learn manner, with gradients as contractions.

Hyperparameters live in log space (``theta``), with bounds. A kernel evaluates

* ``kernel(X, Y=None, eval_gradient=False)`` → ``K`` or ``(K, dK)`` with ``dK`` of
  shape (n, n, n_theta), the derivatives with respect to ``theta`` (sklearn's contract);
* ``kernel.gram(X)`` → a :class:`Gram`: the matrix ``K(X, X)`` plus what is needed for
  its derivatives *contracted* with a weight matrix, so that GP and GPDM gradients
  never form one n×n matrix per hyperparameter:

  - ``gram.theta_gradient(W)`` = ``[Σ_ij W_ij ∂K_ij/∂θ_p]_p`` for symmetric ``W``;
  - ``gram.input_gradient(A)`` = ``∂/∂X Σ_ij A_ij K(X, X)_ij``, shape (n, dim);

* ``kernel.cross_gram(X, Z)`` → a :class:`CrossGram` (for the inducing-point solver):
  ``K(X, Z)`` (n, m) with ``theta_gradient(W)`` for any ``W`` (n, m) and
  ``input_gradients(W)`` = ``(∂/∂X, ∂/∂Z) Σ_ij W_ij K(X, Z)_ij``, shapes (n, dim), (m, dim);
* ``kernel.diag_gram(X)`` → a :class:`DiagGram`: ``k_i = k(x_i, x_i)`` (n,) with
  ``theta_gradient(w)`` and ``input_gradient(w)`` = ``∂/∂X Σ_i w_i k_i``, shape (n, dim).

Sums and products compose these rules (``∂(K₁⊙K₂) = ∂K₁⊙K₂ + K₁⊙∂K₂``).

The gram types and the exponent machinery of Gaussian-type kernels live in
:mod:`~mocap_gpdm.model.kernels.grams`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...errors import InputError
from ..linalg import definiteness_report
from ..spaces import Euclidean, Space, space_to_dict
from .grams import CrossGram, DiagGram, ExpTerm, ExpTerms, Gram, _ExpCrossGram, _ExpGram

_REAL_LINE = Euclidean(1)

__all__ = [
    "Hyperparameter",
    "Gram",
    "CrossGram",
    "DiagGram",
    "Kernel",
    "Sum",
    "Product",
    "Constant",
    "White",
]


@dataclass(frozen=True)
class Hyperparameter:
    """A positive hyperparameter, optimised as its logarithm.

    Attributes
    ----------
    name : str
    n_elements : int
        Number of values (e.g. one length scale per input dimension for ARD).
    bounds : tuple of float
        Lower and upper bound of the value (not of its logarithm).
    fixed : bool
        Excluded from ``theta`` when True.
    """

    name: str
    n_elements: int = 1
    bounds: tuple[float, float] = (1e-5, 1e5)
    fixed: bool = False


class Kernel:
    """Base class. Subclasses set ``space`` and ``_params`` (name → positive value array)
    and implement ``_gram(X)``, ``_cross(X, Y)`` and ``_diag(X)``, and for the
    inducing-point solver ``_cross_gram(X, Z)`` and ``_diag_gram(X)``."""

    space: Space = _REAL_LINE

    @property
    def positive_definite(self) -> bool:
        """True when the kernel is positive definite on every set of inputs (overridden by the paper's)."""
        return True

    def __init__(self) -> None:
        self._params: dict[str, np.ndarray] = {}
        self._specs: dict[str, Hyperparameter] = {}

    # ---------------------------------------------------------------- params
    def _add_param(self, name: str, value: npt.ArrayLike, bounds: tuple[float, float], fixed: bool) -> None:
        arr = np.atleast_1d(np.asarray(value, dtype=np.float64)).copy()
        if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise InputError(f"{type(self).__name__}: {name} must be positive and finite, got {value!r}")
        lo, hi = float(bounds[0]), float(bounds[1])
        if not 0 < lo < hi:
            raise InputError(f"{type(self).__name__}: bounds of {name} must satisfy 0 < low < high, got {bounds}")
        self._params[name] = arr
        self._specs[name] = Hyperparameter(name, arr.size, (lo, hi), bool(fixed))

    @property
    def hyperparameters(self) -> list[Hyperparameter]:
        """All hyperparameters, fixed ones included, in ``theta`` order."""
        return list(self._specs.values())

    @property
    def theta(self) -> np.ndarray:
        """Log of the free hyperparameter values, concatenated; shape (n_theta,)."""
        free = [np.log(self._params[h.name]) for h in self.hyperparameters if not h.fixed]
        return np.concatenate(free) if free else np.zeros(0)

    @property
    def n_theta(self) -> int:
        return int(sum(h.n_elements for h in self.hyperparameters if not h.fixed))

    @property
    def theta_names(self) -> list[str]:
        """One label per entry of ``theta``, e.g. ``length_scale[2]``."""
        names = []
        for h in self.hyperparameters:
            if not h.fixed:
                names += [h.name] if h.n_elements == 1 else [f"{h.name}[{i}]" for i in range(h.n_elements)]
        return names

    @property
    def bounds(self) -> np.ndarray:
        """Log bounds of ``theta``, shape (n_theta, 2)."""
        rows = [
            [np.log(h.bounds[0]), np.log(h.bounds[1])]
            for h in self.hyperparameters
            if not h.fixed
            for _ in range(h.n_elements)
        ]
        return np.array(rows, dtype=np.float64).reshape(-1, 2)

    def _set_theta(self, theta: np.ndarray) -> None:
        i = 0
        for h in self.hyperparameters:
            if h.fixed:
                continue
            self._params[h.name] = np.exp(theta[i : i + h.n_elements])
            i += h.n_elements

    def clone_with_theta(self, theta: npt.ArrayLike) -> Kernel:
        """A copy of the kernel with ``theta`` (log values) set."""
        theta = np.asarray(theta, dtype=np.float64).reshape(-1)
        if theta.size != self.n_theta:
            raise InputError(f"theta: expected {self.n_theta} values ({self.theta_names}), got {theta.size}")
        if not np.all(np.isfinite(theta)):
            raise InputError("theta: expected finite log hyperparameters")
        if theta.size == 0:  # nothing to set (all fixed): kernels are not mutated in place
            return self
        k = copy.deepcopy(self)
        k._set_theta(theta)
        return k

    def with_fixed(self, predicate) -> Kernel:
        """A copy in which every hyperparameter whose name satisfies ``predicate`` is fixed.

        ``predicate`` is a callable on the hyperparameter's own name (e.g.
        ``lambda n: "length_scale" in n``); in sums and products it applies to the
        names inside each factor. Values and bounds are kept.
        """
        k = copy.deepcopy(self)
        k._fix(predicate)
        return k

    def _fix(self, predicate) -> None:
        for name, h in self._specs.items():
            if predicate(name):
                self._specs[name] = Hyperparameter(h.name, h.n_elements, h.bounds, True)

    def _theta_mask(self, names: tuple[str, ...]) -> np.ndarray:
        """1 on the ``theta`` entries of the hyperparameters ``names``, 0 elsewhere; shape (n_theta,)."""
        parts = [np.full(h.n_elements, float(h.name in names)) for h in self.hyperparameters if not h.fixed]
        return np.concatenate(parts) if parts else np.zeros(0)

    def get_params(self) -> dict[str, np.ndarray]:
        """Hyperparameter values (not logs) by name."""
        return {n: v.copy() for n, v in self._params.items()}

    def _init_args(self) -> dict:
        """Constructor arguments that fix the kernel's structure (not its hyperparameter values)."""
        return {}

    def to_dict(self) -> dict:
        """A JSON-able description: type, structure and hyperparameters (values, bounds, fixed).

        :func:`~mocap_gpdm.model.kernels.kernel_from_dict` inverts it; model files store
        kernels this way, never pickled.
        """
        return {
            "type": type(self).__name__,
            "init": self._init_args(),
            "params": {n: v.tolist() for n, v in self._params.items()},
            "bounds": {h.name: list(h.bounds) for h in self.hyperparameters},
            "fixed": [h.name for h in self.hyperparameters if h.fixed],
        }

    def describe(self) -> str:
        parts = [
            f"{n}={np.array2string(v, precision=4) if v.size > 1 else f'{v[0]:.4g}'}" for n, v in self._params.items()
        ]
        return f"{type(self).__name__}({', '.join(parts)})"

    __repr__ = describe

    # ---------------------------------------------------------------- evaluation
    def gram(self, X: npt.ArrayLike) -> Gram:
        """``K(X, X)`` with its contracted derivatives; see :class:`Gram`."""
        return self._gram(self.space.check(X))

    def __call__(self, X: npt.ArrayLike, Y: npt.ArrayLike | None = None, eval_gradient: bool = False):
        """``K(X, Y)``; with ``eval_gradient`` (only for ``Y=None``) also ``∂K/∂θ`` (n, n, n_theta)."""
        X = self.space.check(X)
        if Y is None:
            g = self._gram(X)
            return (g.K, g.full_gradient()) if eval_gradient else g.K
        if eval_gradient:
            raise InputError("eval_gradient is only supported when Y is None")
        return self._cross(X, self.space.check(Y, "Y"))

    def diag(self, X: npt.ArrayLike) -> np.ndarray:
        """``diag K(X, X)``, shape (n,), without forming the matrix."""
        return self._diag(self.space.check(X))

    def cross_gram(self, X: npt.ArrayLike, Z: npt.ArrayLike) -> CrossGram:
        """``K(X, Z)`` (n, m) with its contracted derivatives; see :class:`CrossGram`."""
        return self._cross_gram(self.space.check(X), self.space.check(Z, "Z"))

    def diag_gram(self, X: npt.ArrayLike) -> DiagGram:
        """``k(x_i, x_i)`` (n,) with its contracted derivatives; see :class:`DiagGram`."""
        return self._diag_gram(self.space.check(X))

    def definiteness(self, X: npt.ArrayLike) -> dict:
        """Whether ``K(X, X)`` is positive definite, and its smallest eigenvalue."""
        return definiteness_report(self(X))

    def _gram(self, X: np.ndarray) -> Gram:  # pragma: no cover - abstract
        raise NotImplementedError

    def _cross(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _diag(self, X: np.ndarray) -> np.ndarray:
        return np.diag(self._gram(X).K).copy()

    def _cross_gram(self, X: np.ndarray, Z: np.ndarray) -> CrossGram:
        raise NotImplementedError(self._no_cross_message())

    def _diag_gram(self, X: np.ndarray) -> DiagGram:
        raise NotImplementedError(self._no_cross_message())

    @property
    def _fusable(self) -> bool:
        """Whether the kernel is ``exp`` of a bilinear exponent (:meth:`_exp_terms`), so that its
        products with other such kernels are one exponent."""
        return False

    def _exp_terms(self, X: np.ndarray, Z: np.ndarray | None = None) -> ExpTerms:
        """The exponent's terms on X against Z (X alone: a Gram); only when :attr:`_fusable`."""
        raise NotImplementedError

    def _no_cross_message(self) -> str:
        return (
            f"{type(self).__name__} does not implement cross_gram/diag_gram: the inducing-point solver "
            "needs its cross-covariance gradients"
        )

    # ---------------------------------------------------------------- algebra
    def __add__(self, other: Kernel | float) -> Kernel:
        return Sum(self, _as_kernel(other, self.space))

    def __radd__(self, other: Kernel | float) -> Kernel:
        return Sum(_as_kernel(other, self.space), self)

    def __mul__(self, other: Kernel | float) -> Kernel:
        return Product(self, _as_kernel(other, self.space))

    def __rmul__(self, other: Kernel | float) -> Kernel:
        return Product(_as_kernel(other, self.space), self)


def _as_kernel(other: Kernel | float, space: Space) -> Kernel:
    if isinstance(other, Kernel):
        if other.space != space:
            raise InputError(f"cannot combine kernels on different spaces: {space} and {other.space}")
        return other
    if np.isscalar(other):
        return Constant(float(other), fixed=True, space=space)
    raise TypeError(f"cannot combine a kernel with {type(other).__name__}")


# ---------------------------------------------------------------------------- composites
class _PairGram(Gram):
    def __init__(self, K: np.ndarray, g1: Gram, g2: Gram, product: bool) -> None:
        super().__init__(K)
        self.g1, self.g2, self.product = g1, g2, product

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        if self.product:
            return np.concatenate([self.g1.theta_gradient(W * self.g2.K), self.g2.theta_gradient(W * self.g1.K)])
        return np.concatenate([self.g1.theta_gradient(W), self.g2.theta_gradient(W)])

    def input_gradient(self, A: np.ndarray) -> np.ndarray:
        if self.product:
            return self.g1.input_gradient(A * self.g2.K) + self.g2.input_gradient(A * self.g1.K)
        return self.g1.input_gradient(A) + self.g2.input_gradient(A)

    def full_gradient(self) -> np.ndarray:
        d1, d2 = self.g1.full_gradient(), self.g2.full_gradient()
        if self.product:
            d1, d2 = d1 * self.g2.K[..., None], d2 * self.g1.K[..., None]
        return np.concatenate([d1, d2], axis=-1)


class _PairCrossGram(CrossGram):
    """Sum or product of two cross grams; ``split``: the factors see disjoint input columns."""

    def __init__(self, g1: CrossGram, g2: CrossGram, product: bool, split: bool = False) -> None:
        super().__init__(g1.K * g2.K if product else g1.K + g2.K)
        self.g1, self.g2, self.product, self.split = g1, g2, product, split

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        W1, W2 = (W * self.g2.K, W * self.g1.K) if self.product else (W, W)
        return np.concatenate([self.g1.theta_gradient(W1), self.g2.theta_gradient(W2)])

    def input_gradients(self, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        W1, W2 = (W * self.g2.K, W * self.g1.K) if self.product else (W, W)
        (x1, z1), (x2, z2) = self.g1.input_gradients(W1), self.g2.input_gradients(W2)
        if self.split:
            return np.concatenate([x1, x2], axis=1), np.concatenate([z1, z2], axis=1)
        return x1 + x2, z1 + z2


class _PairDiagGram(DiagGram):
    """Sum or product of two diagonals; ``split``: the factors see disjoint input columns."""

    def __init__(self, g1: DiagGram, g2: DiagGram, product: bool, split: bool = False) -> None:
        super().__init__(g1.k * g2.k if product else g1.k + g2.k)
        self.g1, self.g2, self.product, self.split = g1, g2, product, split

    def theta_gradient(self, w: np.ndarray) -> np.ndarray:
        w1, w2 = (w * self.g2.k, w * self.g1.k) if self.product else (w, w)
        return np.concatenate([self.g1.theta_gradient(w1), self.g2.theta_gradient(w2)])

    def input_gradient(self, w: np.ndarray) -> np.ndarray:
        w1, w2 = (w * self.g2.k, w * self.g1.k) if self.product else (w, w)
        a, b = self.g1.input_gradient(w1), self.g2.input_gradient(w2)
        return np.concatenate([a, b], axis=1) if self.split else a + b


class _Pair(Kernel):
    _product = False

    def __init__(self, k1: Kernel, k2: Kernel) -> None:
        if k1.space != k2.space:
            raise InputError(f"cannot combine kernels on different spaces: {k1.space} and {k2.space}")
        self.k1, self.k2 = k1, k2
        self.space = k1.space

    @property
    def hyperparameters(self) -> list[Hyperparameter]:
        return [Hyperparameter(f"k1__{h.name}", h.n_elements, h.bounds, h.fixed) for h in self.k1.hyperparameters] + [
            Hyperparameter(f"k2__{h.name}", h.n_elements, h.bounds, h.fixed) for h in self.k2.hyperparameters
        ]

    @property
    def theta(self) -> np.ndarray:
        return np.concatenate([self.k1.theta, self.k2.theta])

    @property
    def bounds(self) -> np.ndarray:
        return np.vstack([self.k1.bounds, self.k2.bounds])

    def _set_theta(self, theta: np.ndarray) -> None:
        n1 = self.k1.n_theta
        self.k1._set_theta(theta[:n1])
        self.k2._set_theta(theta[n1:])

    def _fix(self, predicate) -> None:
        self.k1._fix(predicate)
        self.k2._fix(predicate)

    @property
    def positive_definite(self) -> bool:
        """Sums and products of positive definite kernels are; one indefinite factor spoils it."""
        return self.k1.positive_definite and self.k2.positive_definite

    def to_dict(self) -> dict:
        return {"type": type(self).__name__, "k1": self.k1.to_dict(), "k2": self.k2.to_dict()}

    def get_params(self) -> dict[str, np.ndarray]:
        out = {f"k1__{n}": v for n, v in self.k1.get_params().items()}
        out.update({f"k2__{n}": v for n, v in self.k2.get_params().items()})
        return out

    @property
    def _fusable(self) -> bool:
        return self._product and self.k1._fusable and self.k2._fusable

    def _exp_terms(self, X: np.ndarray, Z: np.ndarray | None = None) -> ExpTerms:
        return self.k1._exp_terms(X, Z) + self.k2._exp_terms(X, Z)

    def _gram(self, X: np.ndarray) -> Gram:
        if self._fusable:  # exp(E₁) ⊙ exp(E₂) = exp(E₁ + E₂): one exponent, no factor grams
            return _ExpGram(self._exp_terms(X), X.shape[1])
        g1, g2 = self.k1._gram(X), self.k2._gram(X)
        K = g1.K * g2.K if self._product else g1.K + g2.K
        return _PairGram(K, g1, g2, self._product)

    def _cross(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        a, b = self.k1._cross(X, Y), self.k2._cross(X, Y)
        return a * b if self._product else a + b

    def _diag(self, X: np.ndarray) -> np.ndarray:
        a, b = self.k1._diag(X), self.k2._diag(X)
        return a * b if self._product else a + b

    def _cross_gram(self, X: np.ndarray, Z: np.ndarray) -> CrossGram:
        if self._fusable:
            return _ExpCrossGram(self._exp_terms(X, Z), X.shape[1])
        return _PairCrossGram(self.k1._cross_gram(X, Z), self.k2._cross_gram(X, Z), self._product)

    def _diag_gram(self, X: np.ndarray) -> DiagGram:
        return _PairDiagGram(self.k1._diag_gram(X), self.k2._diag_gram(X), self._product)


class Sum(_Pair):
    """``k1 + k2``."""

    def describe(self) -> str:
        return f"{self.k1.describe()} + {self.k2.describe()}"

    __repr__ = describe


class Product(_Pair):
    """``k1 · k2`` (element-wise product of Gram matrices; positive definite if both are)."""

    _product = True

    def describe(self) -> str:
        return f"{self.k1.describe()} * {self.k2.describe()}"

    __repr__ = describe


# ---------------------------------------------------------------------------- simple kernels
class _ScaledGram(Gram):
    """``K = c · M`` with ``M`` constant in θ: ``∂K/∂log c = K``."""

    def __init__(self, K: np.ndarray, n_theta: int, dim: int) -> None:
        super().__init__(K)
        self.n_theta, self.dim = n_theta, dim

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        return np.full(self.n_theta, np.sum(W * self.K))

    def input_gradient(self, A: np.ndarray) -> np.ndarray:
        return np.zeros((self.K.shape[0], self.dim))

    def full_gradient(self) -> np.ndarray:
        return np.repeat(self.K[..., None], self.n_theta, axis=-1)


class _ScaledCrossGram(CrossGram):
    """``K = c · M`` with ``M`` constant in θ and in the inputs: ``∂K/∂log c = K``."""

    def __init__(self, K: np.ndarray, n_theta: int, dim: int) -> None:
        super().__init__(K)
        self.n_theta, self.dim = n_theta, dim

    def theta_gradient(self, W: np.ndarray) -> np.ndarray:
        return np.full(self.n_theta, np.sum(W * self.K))

    def input_gradients(self, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, m = self.K.shape
        return np.zeros((n, self.dim)), np.zeros((m, self.dim))


class _ScaledDiagGram(DiagGram):
    """``k`` constant in the inputs with ``∂k/∂θ_p = mask_p · k`` (mask 1 on scale hyperparameters, 0 elsewhere)."""

    def __init__(self, k: np.ndarray, mask: np.ndarray, dim: int) -> None:
        super().__init__(k)
        self.mask, self.dim = mask, dim

    def theta_gradient(self, w: np.ndarray) -> np.ndarray:
        return float(w @ self.k) * self.mask

    def input_gradient(self, w: np.ndarray) -> np.ndarray:
        return np.zeros((self.k.shape[0], self.dim))


class _ConstantTerm(ExpTerm):
    """``E = log c``: no features, no input gradient."""

    def __init__(self, kernel: Constant, X: np.ndarray, Z: np.ndarray | None) -> None:
        self.kernel, self.n, self.dim = kernel, X.shape[0], X.shape[1]
        m = self.n if Z is None else Z.shape[0]
        self.variance = float(kernel._params["value"][0])
        self.FX, self.FZ = np.zeros((self.n, 0)), np.zeros((m, 0))
        self.u, self.v = np.full(self.n, np.log(self.variance)), np.zeros(m)

    def left_gradient(self, gF: np.ndarray, r: np.ndarray) -> np.ndarray:
        return np.zeros((r.shape[0], self.dim))

    right_gradient = left_gradient

    def theta_gradient(self, WK: np.ndarray) -> np.ndarray:
        return np.array([WK.sum()]) if self.kernel.n_theta else np.zeros(0)

    def exponent_gradient(self) -> np.ndarray:
        return np.ones((self.n, self.n, self.kernel.n_theta))


class Constant(Kernel):
    """``k(x, x') = c``.

    Parameters
    ----------
    value : float
        The constant ``c > 0``.
    bounds : tuple of float
    fixed : bool
    space : Space
        Points it accepts (any space; the value ignores them).
    """

    def __init__(self, value: float = 1.0, bounds=(1e-5, 1e5), fixed: bool = False, space: Space = _REAL_LINE) -> None:
        super().__init__()
        self.space = space
        self._add_param("value", value, bounds, fixed)

    def _init_args(self) -> dict:
        return {"space": space_to_dict(self.space)}

    _fusable = True

    def _exp_terms(self, X: np.ndarray, Z: np.ndarray | None = None) -> ExpTerms:
        return [(_ConstantTerm(self, X, Z), 0, X.shape[1])]

    def _gram(self, X: np.ndarray) -> Gram:
        n = X.shape[0]
        return _ScaledGram(np.full((n, n), self._params["value"][0]), self.n_theta, self.space.dim)

    def _cross(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        return np.full((X.shape[0], Y.shape[0]), self._params["value"][0])

    def _diag(self, X: np.ndarray) -> np.ndarray:
        return np.full(X.shape[0], self._params["value"][0])

    def _cross_gram(self, X: np.ndarray, Z: np.ndarray) -> CrossGram:
        return _ScaledCrossGram(self._cross(X, Z), self.n_theta, self.space.dim)

    def _diag_gram(self, X: np.ndarray) -> DiagGram:
        return _ScaledDiagGram(self._diag(X), self._theta_mask(("value",)), self.space.dim)


class White(Kernel):
    """White noise: ``k(x_i, x_j) = σ² δ_ij`` on the training points, 0 across sets.

    Parameters
    ----------
    noise_variance : float
    bounds : tuple of float
    fixed : bool
    space : Space
    """

    def __init__(
        self, noise_variance: float = 1e-2, bounds=(1e-10, 1e3), fixed: bool = False, space: Space = _REAL_LINE
    ) -> None:
        super().__init__()
        self.space = space
        self._add_param("noise_variance", noise_variance, bounds, fixed)

    def _init_args(self) -> dict:
        return {"space": space_to_dict(self.space)}

    def _gram(self, X: np.ndarray) -> Gram:
        return _ScaledGram(self._params["noise_variance"][0] * np.eye(X.shape[0]), self.n_theta, self.space.dim)

    def _cross(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        return np.zeros((X.shape[0], Y.shape[0]))

    def _diag(self, X: np.ndarray) -> np.ndarray:
        return np.full(X.shape[0], self._params["noise_variance"][0])

    def _cross_gram(self, X: np.ndarray, Z: np.ndarray) -> CrossGram:
        return _ScaledCrossGram(self._cross(X, Z), self.n_theta, self.space.dim)  # zeros: no gradients

    def _diag_gram(self, X: np.ndarray) -> DiagGram:
        return _ScaledDiagGram(self._diag(X), self._theta_mask(("noise_variance",)), self.space.dim)
