"""The seed paper's numerical evaluation (section V, Figs. 2 and 3), as DESIGN.md §5 reads it.

Inputs ``x = (x, y, z, R, P, Y)`` are iid uniform in [-3, 3]; the ground truth is
eq. 31 with a constant ``c``; training targets carry white noise σ = 0.03; the error is
the RMSE of the GP mean against the noise-free truth on iid test states, separately
for the translational outputs 1-3 and the rotational outputs 4-6. (R, P, Y) is roll,
pitch, yaw, ``M = Rz(Y) Ry(P) Rx(R)``, scipy's ``from_euler("xyz", [R, P, Y])``.

Two ground truths:

* ``"paper"``: eq. 31 as written. It is not a function of the rotation alone
  (DESIGN.md errata 2): the two Euler triples of one rotation, ``(R, P, Y)`` and
  ``(R ± π, π - P, Y ± π)``, often both lie in the box and have different values.
  :func:`euler_alias_report` measures how much of a test set this affects and the
  RMSE floor it puts on any model whose input is the pose.
* ``"se3"``: eq. 31 with (R, P, Y) replaced by ``(ρ, φ, γ) = 3 (M[2,1], M[0,2], M[1,0])``,
  a smooth function on SE(3).

Models: ``euclidean`` (ARD squared exponential on the six raw numbers), ``dq_paper``
(the paper's ``k_mag`` on the dual quaternion of x) and ``dq_pd`` (the positive definite
SE(3) kernel: chordal rotation term, separate rotation and translation length scales).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .errors import InputError
from .geometry import dual_quaternion_from_rotation_translation, matrix_from_quaternion, quaternion_from_euler
from .model.gp import GaussianProcess
from .model.kernels import RBF, MagKernel, SE3Kernel

__all__ = [
    "TRUTHS",
    "MODELS",
    "NOISE_STD",
    "sample_inputs",
    "ground_truth",
    "dual_quaternions_from_states",
    "euler_alias",
    "euler_alias_report",
    "make_model",
    "CellResult",
    "run_cell",
]

TRUTHS = ("paper", "se3")
MODELS = ("euclidean", "dq_paper", "dq_pd")
NOISE_STD = 0.03
BOX = 3.0


def sample_inputs(rng: np.random.Generator, n: int) -> np.ndarray:
    """States ``(x, y, z, R, P, Y)`` iid uniform in [-3, 3], shape (n, 6)."""
    return rng.uniform(-BOX, BOX, (n, 6))


def rotation_matrices(states: np.ndarray) -> np.ndarray:
    """``M = Rz(Y) Ry(P) Rx(R)`` of each state, shape (n, 3, 3)."""
    return matrix_from_quaternion(quaternion_from_euler(states[:, 3:], "xyz"))


def ground_truth(states: npt.ArrayLike, c: float, truth: str = "paper") -> np.ndarray:
    """Eq. 31, ``v = f(x)``, shape (n, 6): translational outputs 0-2, rotational 3-5.

    Parameters
    ----------
    states : array_like, shape (n, 6)
        ``(x, y, z, R, P, Y)``, angles in radians.
    c : float
        The constant ``c > 0`` of eq. 31.
    truth : {"paper", "se3"}
        ``"se3"`` replaces (R, P, Y) by ``3 (M[2,1], M[0,2], M[1,0])`` everywhere.
    """
    s = np.asarray(states, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 6:
        raise InputError(f"states: expected shape (n, 6), got {s.shape}")
    if not c > 0:
        raise InputError(f"c: expected a positive constant, got {c}")
    x, y, z = s[:, 0], s[:, 1], s[:, 2]
    if truth == "paper":
        R, _P, Y = s[:, 3], s[:, 4], s[:, 5]
    elif truth == "se3":
        M = rotation_matrices(s)
        R, _P, Y = 3.0 * M[:, 2, 1], 3.0 * M[:, 0, 2], 3.0 * M[:, 1, 0]
    else:
        raise InputError(f"truth: expected one of {TRUTHS}, got {truth!r}")
    return np.stack(
        [
            np.cos(x) + np.sin(y + R),
            1.0 - x * np.sin(Y + R + z),
            np.pi / 8 - np.sin(Y * z - 1.0),
            2.0 * c * np.cos(x * y) * np.sin(R + x) + R,
            np.sin(np.tan(z / 3.0 + 0.5) - 2.0 * c * y),
            3.0 * c * np.cos(R * Y) - y / (4.0 * c),
        ],
        axis=1,
    )


def dual_quaternions_from_states(states: np.ndarray) -> np.ndarray:
    """Unit dual quaternions of the states (rotation from roll-pitch-yaw, translation (x, y, z))."""
    q = quaternion_from_euler(states[:, 3:], "xyz")
    return dual_quaternion_from_rotation_translation(q, states[:, :3])


def euler_alias(states: np.ndarray) -> np.ndarray:
    """The other Euler triple of the same rotation, ``(R ± π, π - P, Y ± π)`` wrapped to (-π, π]."""
    alias = states.copy()
    rpy = states[:, 3:]
    wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi  # noqa: E731
    alias[:, 3] = wrap(rpy[:, 0] + np.pi)
    alias[:, 4] = wrap(np.pi - rpy[:, 1])
    alias[:, 5] = wrap(rpy[:, 2] + np.pi)
    return alias


def euler_alias_report(states: np.ndarray, c: float) -> dict:
    """How much of a test set the Euler double cover affects (DESIGN.md errata 2).

    For each state, the other Euler triple of its rotation is in the box [-3, 3]³ for a
    fraction ``alias_fraction`` of the states. There the paper's truth takes two values
    for one pose, and any function of the pose errs by at least half their difference
    (the best it can do is their mean, since both triples are equally likely). That gives
    ``rmse_rot_floor`` / ``rmse_tra_floor``: RMSE lower bounds for the dual quaternion
    models on the paper truth. The ``se3`` truth has no such floor.

    Returns
    -------
    report : dict
        ``alias_fraction``, ``rmse_rot_floor``, ``rmse_tra_floor``,
        ``mean_abs_difference_rot`` (over aliased states).
    """
    alias = euler_alias(states)
    inside = np.all(np.abs(alias[:, 3:]) <= BOX, axis=1)
    diff = ground_truth(alias, c, "paper") - ground_truth(states, c, "paper")
    half2 = (0.5 * diff) ** 2 * inside[:, None]
    return {
        "alias_fraction": float(inside.mean()),
        "rmse_rot_floor": float(np.sqrt(half2[:, 3:].mean())),
        "rmse_tra_floor": float(np.sqrt(half2[:, :3].mean())),
        "mean_abs_difference_rot": float(np.abs(diff[inside, 3:]).mean()) if inside.any() else 0.0,
    }


def make_model(
    name: str, *, per_output: bool = True, n_restarts: int = 0, max_iter: int = 200, seed: int = 0
) -> GaussianProcess:
    """A GP for one of :data:`MODELS` with the initial hyperparameters the script uses.

    Initial values are in normalised target units: signal variance 1, noise variance
    0.01; length scales 1 for the six raw inputs (range ±3), 0.3 for ``k_mag`` (its
    Gram matrices are indefinite from about 0.4-0.5 on uniform rotations, so a larger
    start cannot even be factorised), 1 for the chordal rotation and 1 for the translation.
    """
    if name == "euclidean":
        kernel = RBF(6, variance=1.0, length_scale=np.ones(6), length_scale_bounds=(1e-2, 1e3))
    elif name == "dq_paper":
        kernel = MagKernel(variance=1.0, length_scale=0.3)
    elif name == "dq_pd":
        kernel = SE3Kernel(
            variance=1.0, rotation_length_scale=1.0, translation_length_scale=1.0, rotation_distance="chordal"
        )
    else:
        raise InputError(f"model: expected one of {MODELS}, got {name!r}")
    return GaussianProcess(
        kernel, noise_variance=1e-2, noise_bounds=(1e-6, 1.0), per_output=per_output, n_restarts=n_restarts,
        max_iter=max_iter, seed=seed,
    )  # fmt: skip


def model_inputs(name: str, states: np.ndarray) -> np.ndarray:
    """What each model sees: the raw six numbers, or the dual quaternion of the pose."""
    return states if name == "euclidean" else dual_quaternions_from_states(states)


@dataclass
class CellResult:
    """One bar of a figure: a model fitted on one training set, scored on the test set."""

    rmse_rot: float
    rmse_tra: float
    fit_seconds: float
    min_eig: float | None
    iterations: int
    converged: bool
    gp: GaussianProcess


def run_cell(
    model: str,
    X_train: np.ndarray,
    Y_train: np.ndarray,
    X_test: np.ndarray,
    Y_test: np.ndarray,
    *,
    per_output: bool = True,
    n_restarts: int = 0,
    max_iter: int = 200,
    seed: int = 0,
    warm_start: np.ndarray | None = None,
    with_min_eig: bool = True,
) -> CellResult:
    """Fit one model by maximum marginal likelihood and score it.

    ``warm_start`` gives the starting log hyperparameters (kernel θ, then log noise): one
    row, or one per output, e.g. those of an earlier fit at a smaller n. ``max_iter = 0``
    keeps them (the GP is only conditioned on the data). ``min_eig`` is the smallest
    eigenvalue of the noise-free Gram matrix of the fitted kernel on the training inputs
    (the smallest over the outputs for per-output fits; None for the Euclidean model or
    when ``with_min_eig`` is off).
    """
    gp = make_model(model, per_output=per_output, n_restarts=n_restarts, max_iter=max(max_iter, 1), seed=seed)
    Xtr, Xte = model_inputs(model, X_train), model_inputs(model, X_test)
    start = time.perf_counter()
    gp.check_definiteness = with_min_eig and model != "euclidean"
    gp.fit(Xtr, Y_train, optimize=max_iter > 0, initial_theta=warm_start)
    seconds = time.perf_counter() - start
    pred = gp.predict(Xte)
    err = pred - Y_test
    return CellResult(
        rmse_rot=float(np.sqrt(np.mean(err[:, 3:] ** 2))),
        rmse_tra=float(np.sqrt(np.mean(err[:, :3] ** 2))),
        fit_seconds=seconds,
        min_eig=gp.report_.min_eig if model != "euclidean" else None,
        iterations=gp.report_.n_iterations,
        converged=gp.report_.converged,
        gp=gp,
    )
