"""Argument validators of the observations package.

Each ``_check_*`` function converts one argument (a matrix of rows, a vector, a
scalar, a sequence index) to the form the computations use, or raises a
``ValueError`` that names the argument and says what was expected. The public
functions and records call them; the computations behind them assume checked input.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from ..errors import InputError

__all__ = ["_check_matrix", "_check_vector", "_check_scalar", "_check_sequence_index"]

Array = npt.NDArray[np.float64]


def _check_matrix(Y: npt.ArrayLike, width: int, name: str, allow_nan: bool = False) -> Array:
    try:
        arr = np.asarray(Y, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected a numeric matrix, got {type(Y).__name__} ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != width:
        raise InputError(f"{name}: expected shape (frames, {width}), got {arr.shape}")
    if allow_nan and np.isinf(arr).any():
        raise InputError(f"{name}: expected finite values or NaN (missing), got {int(np.isinf(arr).sum())} inf")
    if not allow_nan and not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected finite values, got {int(np.count_nonzero(~np.isfinite(arr)))} NaN or inf")
    return arr


def _check_vector(v: npt.ArrayLike, size: int, name: str) -> Array:
    arr = np.asarray(v, dtype=np.float64).reshape(-1)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected {size} finite numbers, got {np.shape(v)}")
    return arr


def _check_scalar(x: float, name: str) -> float:
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {type(x).__name__}") from None
    if not math.isfinite(value):
        raise InputError(f"{name}: expected a finite number, got {value!r}")
    return value


def _check_sequence_index(i: int, n: int) -> int:
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not -n <= i < n:
        raise InputError(f"sequence: expected an index in [0, {n}), got {i!r}")
    return int(i) % n
