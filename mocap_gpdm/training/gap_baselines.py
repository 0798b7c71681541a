"""The simple ways of filling a gap that a GPDM fill is compared with (DESIGN.md §12).

Each takes a clip's channel values ``values`` (n_frames, n_channels), the ``missing`` mask
of the same shape (True where a sample is missing) and which channels are angles
(degrees, unwrapped before and wrapped nowhere after), and returns the completed values
(the observed samples unchanged), or None where the method does not apply:

* :func:`linear_fill`, :func:`spline_fill`: interpolation in time of every channel over its
  observed frames (linear; cubic spline), constant beyond the first and last;
* :func:`pca_fill`: low-rank reconstruction from the other channels of the same frame
  (principal components of the complete frames, fitted to the frame's observed channels by
  least squares); None for frames without an observed channel (whole-frame gaps);
* :func:`nearest_fill`: the nearest complete frame in the observed channels (standardised),
  its missing channels copied; a run of frames missing whole is replaced by the complete
  stretch of the same length whose neighbours best match the run's neighbours.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

__all__ = ["linear_fill", "nearest_fill", "pca_fill", "spline_fill"]

Array = npt.NDArray[np.float64]


def _unwrapped(values: Array, missing: np.ndarray, angles: np.ndarray) -> Array:
    """Angle channels unwrapped (period 360) along their observed frames; the missing samples NaN."""
    out = np.where(missing, np.nan, values).astype(np.float64)
    for c in np.flatnonzero(angles):
        seen = ~missing[:, c]
        if seen.any():
            out[seen, c] = np.unwrap(out[seen, c], period=360.0)
    return out


def _interpolate(values: Array, missing: np.ndarray, angles: np.ndarray, kind: str) -> Array:
    u = _unwrapped(values, missing, angles)
    out = values.astype(np.float64).copy()
    t = np.arange(values.shape[0], dtype=np.float64)
    for c in np.flatnonzero(missing.any(axis=0)):
        seen = ~missing[:, c]
        if not seen.any():
            continue
        gaps = ~seen
        if kind == "linear" or seen.sum() < 4:
            out[gaps, c] = np.interp(t[gaps], t[seen], u[seen, c])
        else:
            inside = (t >= t[seen][0]) & (t <= t[seen][-1]) & gaps
            out[inside, c] = CubicSpline(t[seen], u[seen, c])(t[inside])
            out[gaps & ~inside, c] = np.interp(t[gaps & ~inside], t[seen], u[seen, c])
    return out


def linear_fill(values: Array, missing: np.ndarray, angles: np.ndarray) -> Array:
    """Linear interpolation in time over each channel's observed frames."""
    return _interpolate(values, missing, angles, "linear")


def spline_fill(values: Array, missing: np.ndarray, angles: np.ndarray) -> Array:
    """Cubic-spline interpolation in time (scipy ``CubicSpline``, not-a-knot) over each channel's observed frames."""
    return _interpolate(values, missing, angles, "cubic")


def pca_fill(values: Array, missing: np.ndarray, angles: np.ndarray, variance: float = 0.95) -> Array | None:
    """Low-rank reconstruction of each frame's missing channels from its observed ones.

    The principal components explaining ``variance`` of the complete frames (standardised
    channels), at most one fewer than the fewest observed channels of a gap frame; None
    when a frame has no observed channel or no frame is complete.
    """
    u = _unwrapped(values, missing, angles)
    rows = missing.any(axis=1)
    complete = ~rows
    if not rows.any():
        return values.astype(np.float64).copy()
    if complete.sum() < 2 or (~missing[rows]).sum(axis=1).min() == 0:
        return None
    mean = u[complete].mean(axis=0)
    std = u[complete].std(axis=0)
    std = np.where(std > 0, std, 1.0)
    Z = (u[complete] - mean) / std
    _, s, Vt = np.linalg.svd(Z, full_matrices=False)
    share = np.cumsum(s**2) / max(float(np.sum(s**2)), 1e-300)
    k = int(np.searchsorted(share, variance) + 1)
    fewest = int((~missing[rows]).sum(axis=1).min())  # observed channels of the emptiest gap frame
    k = max(1, min(k, fewest - 1))
    V = Vt[:k].T  # (C, k)
    out = values.astype(np.float64).copy()
    for r in np.flatnonzero(rows):
        seen = ~missing[r]
        z = (u[r, seen] - mean[seen]) / std[seen]
        coef, *_ = np.linalg.lstsq(V[seen], z, rcond=None)
        gaps = ~seen
        out[r, gaps] = mean[gaps] + std[gaps] * (V[gaps] @ coef)
    return out


def nearest_fill(values: Array, missing: np.ndarray, angles: np.ndarray) -> Array | None:
    """Nearest complete frame (or stretch, for runs of empty frames) in the observed channels.

    None when no complete frame (or no complete stretch of a run's length) exists.
    """
    u = _unwrapped(values, missing, angles)
    n = values.shape[0]
    complete = ~missing.any(axis=1)
    if not complete.any():
        return None
    std = np.nanstd(u, axis=0)
    std = np.where(std > 0, std, 1.0)
    z = u / std
    out = values.astype(np.float64).copy()
    empty = missing.all(axis=1)
    cand = np.flatnonzero(complete)
    for r in np.flatnonzero(missing.any(axis=1) & ~empty):
        seen = ~missing[r]
        d = np.sum((z[cand][:, seen] - z[r, seen]) ** 2, axis=1)
        src = cand[int(np.argmin(d))]
        out[r, ~seen] = u[src, ~seen]
    for a, b in _runs(empty):
        length = b - a
        best, best_d = None, np.inf
        for s in range(0, n - length + 1):
            span = np.arange(max(s - 1, 0), min(s + length + 1, n))
            if not complete[span].all() or (s <= b and s + length >= a):  # overlaps the run or its neighbours
                continue
            d = 0.0
            for here, there in ((a - 1, s - 1), (b, s + length)):
                if 0 <= here < n and 0 <= there < n:
                    seen = ~missing[here]
                    d += float(np.sum((z[there, seen] - z[here, seen]) ** 2))
            if d < best_d:
                best, best_d = s, d
        if best is None:
            return None
        out[a:b] = u[best : best + length]
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open ranges of consecutive True entries of a 1-d mask."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))
