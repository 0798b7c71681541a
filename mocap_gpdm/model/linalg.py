"""The one linear-algebra recipe of the models: jittered Cholesky, solves, log-determinants.

Every kernel matrix is factorised once per evaluation with :func:`jittered_cholesky`,
which adds the smallest diagonal jitter from a fixed ladder that makes the
factorisation succeed and *reports* it, so that indefiniteness of a kernel (the
paper's ``k_arc`` and ``k_mag`` are indefinite, DESIGN.md errata 1) is never hidden:
the result carries the jitter used and, when jitter was needed, the smallest
eigenvalue of the matrix.
"""

from __future__ import annotations

import os
import warnings
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import linalg as sla

from ..errors import InputError
from ._lapack import potrf_lower, potri_lower, syrk_lower, trsm_lower

__all__ = [
    "DEFAULT_JITTER",
    "SMALL_MATRIX",
    "blas_threads_for",
    "available_cores",
    "CholeskyFactor",
    "KernelMatrixError",
    "IndefiniteKernelWarning",
    "jittered_cholesky",
    "min_eigenvalue",
    "definiteness_report",
]

#: First jitter tried, relative to the mean diagonal: sqrt(machine epsilon) as in tinygp.
DEFAULT_JITTER = float(np.sqrt(np.finfo(np.float64).eps))


#: Below this size, GP and GPDM objectives run on one BLAS thread. numpy and scipy each
#: bring their own OpenBLAS, and the idle threads of one spin while the other works: on
#: two cores the GPDM objective at N = 1000 took 290 ms with two threads and 163 ms with
#: one (equal at N = 2000); on a busy machine multi-threaded LAPACK on a 100×100 matrix
#: was 20× slower than single-threaded (scripts/bench_gpdm.py).
SMALL_MATRIX = 2048


def blas_threads_for(n: int, parallel: bool = False) -> AbstractContextManager:
    """A context that limits BLAS to one thread while matrices are smaller than :data:`SMALL_MATRIX`,
    or always when the caller runs its own threads (``parallel``: e.g. the GPDM's two GP terms
    side by side, each on one core)."""
    if n >= SMALL_MATRIX and not parallel:
        return nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def available_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return os.cpu_count() or 1


class KernelMatrixError(np.linalg.LinAlgError):
    """A kernel matrix that cannot be factorised even with the largest jitter allowed."""


class IndefiniteKernelWarning(UserWarning):
    """A kernel matrix needed more jitter than round-off explains: it is (numerically) indefinite."""


@dataclass(frozen=True)
class CholeskyFactor:
    """Lower Cholesky factor ``L`` of ``K + jitter·I``.

    Attributes
    ----------
    L : ndarray, shape (n, n)
        Lower triangular, ``L Lᵀ = K + jitter I``.
    jitter : float
        Absolute jitter added to the diagonal (0.0 when none was needed).
    min_eig : float or None
        Smallest eigenvalue of ``K`` when it was computed for a warning (an eigenvalue
        problem costs several factorisations, so it is not computed otherwise).
    """

    L: np.ndarray
    jitter: float
    min_eig: float | None = None

    @property
    def n(self) -> int:
        return int(self.L.shape[0])

    def solve(self, B: npt.ArrayLike) -> np.ndarray:
        """``(K + jitter I)⁻¹ B`` by two triangular solves (R&W Alg. 2.1 line 3); ``B`` (n,) or (n, c)."""
        B = np.asarray(B, dtype=np.float64)
        X = np.array(B.reshape(B.shape[0], -1), dtype=np.float64, order="C", copy=True)
        trsm_lower(self.L, X)
        trsm_lower(self.L, X, transpose=True)
        return X.reshape(B.shape)

    def logdet(self) -> float:
        """``log |K + jitter I| = 2 Σ log L_ii`` (R&W Alg. 2.1 line 7)."""
        return float(2.0 * np.sum(np.log(np.diag(self.L))))

    def inverse(self) -> np.ndarray:
        """``(K + jitter I)⁻¹`` from the factor (LAPACK potri), symmetric, shape (n, n)."""
        return self.weighted_inverse(1.0)

    def weighted_inverse(self, scale: float, B: np.ndarray | None = None) -> np.ndarray:
        """``B Bᵀ + scale · (K + jitter I)⁻¹``, symmetric, shape (n, n), from one LAPACK potri.

        With ``B`` (n, c), e.g. ``α`` and ``scale = -c``, it is the GP gradient weight
        ``W = α αᵀ - c K⁻¹``: the rank-c update goes into potri's lower triangle by one BLAS
        syrk (half a matrix product), and the triangle is mirrored in place, so no second
        n × n array is formed.
        """
        inv = self.L.copy()
        info = potri_lower(inv)
        if info != 0:  # pragma: no cover - L came from a successful potrf
            raise KernelMatrixError(f"potri failed with info={info}")
        if B is not None:  # lower triangle of B Bᵀ + scale · inv, in place
            syrk_lower(1.0, np.ascontiguousarray(B, dtype=np.float64), float(scale), inv)
        elif scale != 1.0:
            inv *= scale
        return mirror_lower(inv)


_MIRROR_BLOCK = 256
_STRICT_UPPER = np.triu(np.ones((_MIRROR_BLOCK, _MIRROR_BLOCK), dtype=bool), 1)


def mirror_lower(A: np.ndarray) -> np.ndarray:
    """Copy the lower triangle of the square ``A`` onto its upper one, in place, by blocks; returns ``A``."""
    return _fill_upper(A, None)


def zero_upper(A: np.ndarray) -> np.ndarray:
    """Set the strict upper triangle of the square ``A`` to zero, in place; returns ``A``."""
    return _fill_upper(A, 0.0)


def _fill_upper(A: np.ndarray, value: float | None) -> np.ndarray:
    """The strict upper triangle of ``A`` from its lower one (``value`` None) or set to ``value``."""
    n, block = A.shape[0], _MIRROR_BLOCK
    for s in range(0, n, block):
        e = min(n, s + block)
        # the block row right of the diagonal block, from the block column below it
        A[s:e, e:] = A[e:, s:e].T if value is None else value
        square = A[s:e, s:e]
        np.copyto(square, square.T if value is None else value, where=_STRICT_UPPER[: e - s, : e - s])
    return A


def min_eigenvalue(K: npt.ArrayLike) -> float:
    """Smallest eigenvalue of a symmetric matrix (scipy ``eigvalsh``, only that one)."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape[0] == 0:
        return float("nan")
    return float(sla.eigh(K, eigvals_only=True, subset_by_index=[0, 0], check_finite=False)[0])


def definiteness_report(K: npt.ArrayLike) -> dict:
    """Whether ``K`` is positive definite and its smallest eigenvalue.

    Parameters
    ----------
    K : array_like, shape (n, n)
        Symmetric matrix, e.g. a Gram matrix without noise.

    Returns
    -------
    report : dict
        ``{"positive_definite": bool, "min_eig": float, "max_eig": float,
        "relative_min_eig": float}``; positive definite means a plain Cholesky
        succeeds.
    """
    K = np.asarray(K, dtype=np.float64)
    eig = sla.eigh(K, eigvals_only=True, check_finite=False) if K.shape[0] <= 3000 else None
    if eig is None:
        lo = min_eigenvalue(K)
        hi = float(sla.eigh(K, eigvals_only=True, subset_by_index=[K.shape[0] - 1] * 2, check_finite=False)[0])
    else:
        lo, hi = float(eig[0]), float(eig[-1])
    try:
        sla.cholesky(K, lower=True, check_finite=False)
        pd = True
    except np.linalg.LinAlgError:
        pd = False
    return {"positive_definite": pd, "min_eig": lo, "max_eig": hi, "relative_min_eig": lo / hi if hi else float("nan")}


def jittered_cholesky(
    K: npt.ArrayLike,
    *,
    noise: float = 0.0,
    jitter: float = DEFAULT_JITTER,
    max_jitter: float = 1e-2,
    warn: bool = True,
) -> CholeskyFactor:
    """Cholesky factor of ``K + noise·I``, adding diagonal jitter only when needed.

    Tries ``K + noise·I`` as it is, then with ``s·mean(diag K + noise)·I`` added for
    ``s = jitter, 10·jitter, ...`` up to ``max_jitter``. ``K`` is not modified; the
    factorisation works in place on one copy of it, through LAPACK that releases the GIL
    (:mod:`~mocap_gpdm.model._lapack`). Needing jitter beyond ``100·jitter`` means the
    matrix is indefinite beyond round-off: an :class:`IndefiniteKernelWarning`
    reports the jitter and the smallest eigenvalue (``warn=False`` leaves the
    reporting to the caller through the returned fields).

    Parameters
    ----------
    K : array_like, shape (n, n)
        Symmetric matrix.
    noise : float
        Added to the diagonal before factorising (a GP's noise variance σ²).
    jitter : float
        First relative jitter tried after a failure.
    max_jitter : float
        Largest relative jitter tried.
    warn : bool
        Issue the warning described above.

    Returns
    -------
    CholeskyFactor

    Raises
    ------
    KernelMatrixError
        When even ``max_jitter`` does not make ``K`` factorisable; the message gives
        the smallest eigenvalue and advice.
    """
    K = np.asarray(K, dtype=np.float64)
    if K.ndim != 2 or K.shape[0] != K.shape[1]:
        raise InputError(f"K: expected a square matrix, got shape {K.shape}")
    if not np.all(np.isfinite(K)):
        raise KernelMatrixError("K: the kernel matrix has NaN or infinite entries; check inputs and hyperparameters")
    n = K.shape[0]
    diag = np.diag_indices(n)
    work = np.array(K, order="C", copy=True)  # the one working copy, factorised in place
    work[diag] += noise
    if potrf_lower(work) == 0:
        return CholeskyFactor(zero_upper(work), 0.0)
    scale = float(np.mean(np.diag(K))) + noise if n else 1.0
    scale = scale if scale > 0 else 1.0
    rel = jitter
    while rel <= max_jitter * (1 + 1e-12):
        np.copyto(work, K)
        work[diag] += noise
        work[diag] += rel * scale
        if potrf_lower(work) != 0:
            rel *= 10.0
            continue
        L = zero_upper(work)
        lo = None
        if warn and rel > 100 * jitter:
            lo = min_eigenvalue(K) + noise
            warnings.warn(
                f"kernel matrix ({n}×{n}) is indefinite: smallest eigenvalue {lo:.3g} "
                f"(largest diagonal {np.max(np.diag(K)) + noise:.3g}); factorised with jitter {rel * scale:.3g}",
                IndefiniteKernelWarning,
                stacklevel=2,
            )
        return CholeskyFactor(L, rel * scale, lo)
    lo = min_eigenvalue(K) + noise
    raise KernelMatrixError(
        f"cannot factorise the {n}×{n} kernel matrix even with jitter {max_jitter * scale:.3g}: smallest "
        f"eigenvalue {lo:.3g}. The kernel is not positive definite on these inputs (the paper's k_arc/k_mag "
        "are not, for spread-out rotations) or the noise variance is too small; use a positive definite "
        "kernel (chordal), a larger noise floor, or shorter length scales"
    )
