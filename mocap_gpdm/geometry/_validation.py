"""Input checks shared by the public geometry functions.

Public functions call these once at the boundary and then hand plain float64
arrays to private ``_``-prefixed twins that do no checking (STYLE.md lesson 3).
Every error is a :class:`ValueError` that says what was expected and what came.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InputError

__all__ = [
    "UNIT_NORM_ATOL",
    "check_array",
    "check_finite",
    "check_time_axis",
    "check_quaternion",
    "check_dual_quaternion",
]

#: Largest accepted deviation of ``|q|`` from one (and of ``<q_r, q_d>`` from
#: zero for dual quaternions) before a public function refuses its input.
#: Use :func:`~mocap_gpdm.geometry.normalize_quaternion` or
#: :func:`~mocap_gpdm.geometry.normalize_dual_quaternion` on data that is
#: further off, e.g. rounded values read from a text file.
UNIT_NORM_ATOL = 1e-6


def check_array(
    a: npt.ArrayLike,
    last_dim: int | tuple[int, ...],
    name: str,
    *,
    what: str = "array",
) -> np.ndarray:
    """Return ``a`` as a finite float64 array whose trailing shape is ``last_dim``.

    Parameters
    ----------
    a : array_like
        Input to check.
    last_dim : int or tuple of int
        Required size(s) of the trailing axis/axes, e.g. ``4`` or ``(3, 3)``.
    name : str
        Argument name used in error messages.
    what : str
        Human-readable description of the expected content.

    Raises
    ------
    ValueError
        If ``a`` is not numeric, has the wrong trailing shape, or holds NaN/inf.
    """
    trailing = (last_dim,) if isinstance(last_dim, int) else tuple(last_dim)
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected a numeric {what}, got {type(a).__name__} ({exc})") from None
    shape_text = "(..., " + ", ".join(map(str, trailing)) + ")"
    if arr.ndim < len(trailing) or arr.shape[arr.ndim - len(trailing) :] != trailing:
        raise InputError(f"{name}: expected {what} of shape {shape_text}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InputError(f"{name}: expected finite values, got {bad} NaN or infinite entries")
    return arr


def _check_unit(sq_norm: np.ndarray, name: str, what: str, atol: float) -> None:
    """Raise unless every ``sqrt(sq_norm)`` is within ``atol`` of one."""
    if not sq_norm.size:
        return
    # |n - 1| <= atol  <=>  (1 - atol)² <= n² <= (1 + atol)²: two reductions, no sqrt.
    if sq_norm.min() >= (1.0 - atol) ** 2 and sq_norm.max() <= (1.0 + atol) ** 2:
        return
    dev = np.abs(np.sqrt(sq_norm) - 1.0)
    worst = np.unravel_index(int(np.argmax(dev)), dev.shape) if dev.ndim else ()
    raise InputError(
        f"{name}: expected unit {what} (|norm - 1| <= {atol:g}), got norm {float(np.sqrt(sq_norm[worst])):.9g}"
        + (f" at index {tuple(int(i) for i in worst)}" if worst else "")
        + "; normalise the input first"
    )


def check_quaternion(
    q: npt.ArrayLike,
    name: str = "q",
    *,
    unit: bool = True,
    atol: float = UNIT_NORM_ATOL,
) -> np.ndarray:
    """Validate quaternions of shape ``(..., 4)`` in (w, x, y, z) order.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions (w, x, y, z).
    name : str
        Argument name used in error messages.
    unit : bool
        Require ``| |q| - 1 | <= atol``.
    atol : float
        Tolerance of the unit-norm check.

    Returns
    -------
    q : ndarray, shape (..., 4), float64
    """
    arr = check_array(q, 4, name, what="quaternion (w, x, y, z)")
    if unit:
        _check_unit(np.einsum("...i,...i->...", arr, arr), name, "quaternion", atol)
    return arr


def check_dual_quaternion(
    dq: npt.ArrayLike,
    name: str = "dq",
    *,
    unit: bool = True,
    atol: float = UNIT_NORM_ATOL,
) -> np.ndarray:
    """Validate dual quaternions of shape ``(..., 8)`` = (real wxyz, dual wxyz).

    A unit dual quaternion has a unit real part ``q_r`` and a dual part
    orthogonal to it, ``<q_r, q_d> = 0``.

    Parameters
    ----------
    dq : array_like, shape (..., 8)
        Dual quaternions (real w, x, y, z, dual w, x, y, z).
    name : str
        Argument name used in error messages.
    unit : bool
        Require unit norm and ``|<q_r, q_d>| <= atol``.
    atol : float
        Tolerance of both checks.

    Returns
    -------
    dq : ndarray, shape (..., 8), float64
    """
    arr = check_array(dq, 8, name, what="dual quaternion (real wxyz, dual wxyz)")
    if unit:
        real = arr[..., :4]
        _check_unit(np.einsum("...i,...i->...", real, real), name, "dual quaternion real part", atol)
        dot = np.abs(np.einsum("...i,...i->...", real, arr[..., 4:]))
        if dot.size and float(dot.max()) > atol:
            raise InputError(
                f"{name}: expected a unit dual quaternion whose dual part is orthogonal to its real part "
                f"(|<q_r, q_d>| <= {atol:g}), got {float(dot.max()):.3g}; normalise the input first"
            )
    return arr


def check_finite(a: npt.ArrayLike, name: str, what: str = "values") -> np.ndarray:
    """Return ``a`` as a float64 array of any shape, refusing NaN and infinities.

    Parameters
    ----------
    a : array_like
        E.g. interpolation parameters or exponents.
    name : str
        Argument name used in error messages.
    what : str
        Description of the values, e.g. ``"interpolation parameters"``.
    """
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected numeric {what}, got {type(a).__name__} ({exc})") from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected finite {what}")
    return arr


def check_time_axis(arr: np.ndarray, axis: int, name: str) -> int:
    """Normalise the time axis of a trajectory ``(..., T, ..., k)``; it must not be the last axis."""
    if arr.ndim < 2:
        k = arr.shape[-1] if arr.ndim else "k"
        raise InputError(f"{name}: expected a trajectory of shape (T, ..., {k}), got shape {arr.shape}")
    if not -arr.ndim <= axis < arr.ndim:
        raise InputError(f"axis: {axis} is out of range for {name} of shape {arr.shape}")
    ax = axis % arr.ndim
    if ax == arr.ndim - 1:
        raise InputError("axis: the time axis cannot be the component axis (the last one)")
    return ax
