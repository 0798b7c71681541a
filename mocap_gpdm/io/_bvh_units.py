"""Length-unit and up-axis heuristics for formats that store neither (BVH).

BVH has no unit or up-axis field, so both are inferred from the figure itself:

* **up axis** — the skeleton is posed by forward kinematics on up to
  ``_POSE_SAMPLES`` frames spread over the clip (the rest pose when there are no
  frames), roots left out (a static world root, as in Bandai Namco dataset 2, is
  no part of the figure); the median over those frames of the figure's extent
  along y and z is compared. The file is taken as z-up when its z extent exceeds
  its y extent by ``_Z_UP_RATIO``, otherwise y-up (the BVH default). Posed frames,
  not the rest pose, are measured: Bandai Namco rest poses are not upright (their
  bones point along x), and the iClone export in the test data has a z-up rest
  pose whose root channels turn it y-up in every frame (root ``Xrotation`` −90°),
  so its world positions — what a viewer shows — are y-up.
* **length unit** — the same median extent along the up axis is the figure's
  height ``h`` in file units. Of the units in ``_UNIT_CANDIDATES`` (m, cm, mm,
  inches, and CMU's ASF unit of 1/0.45 inch, which the cgspeed CMU BVH conversions
  keep), the one that makes ``h`` closest to ``_HUMAN_HEIGHT_M`` = 1.7 m on a log
  scale is chosen: h ≈ 1.7 → m, ≈ 30 → CMU units, ≈ 67 → in, ≈ 170 → cm,
  ≈ 1700 → mm. When even the best unit is more than a factor of
  ``_UNIT_TOLERANCE`` away from a human height (a non-human skeleton, a single
  joint) the unit is recorded as ``"unknown"`` with ``metres_per_unit = 1``.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.clip import LENGTH_UNITS_TO_METRES, POSITION_CHANNELS, Clip, Skeleton
from ..kinematics import joint_positions

__all__ = ["infer_length_unit", "infer_up_axis", "figure_extent"]

#: Frames posed to measure the figure for the unit and up-axis heuristics.
_POSE_SAMPLES = 32
#: z extent / y extent above which a file is taken as z-up.
_Z_UP_RATIO = 1.25
#: Typical standing human height in metres, the target of the unit heuristic.
_HUMAN_HEIGHT_M = 1.7
#: Units the heuristic chooses from, with their size in metres.
_UNIT_CANDIDATES = {
    "m": LENGTH_UNITS_TO_METRES["m"],
    "cm": LENGTH_UNITS_TO_METRES["cm"],
    "mm": LENGTH_UNITS_TO_METRES["mm"],
    "in": LENGTH_UNITS_TO_METRES["in"],
    "in/0.45": LENGTH_UNITS_TO_METRES["in"] / 0.45,
}
#: The chosen unit must bring the height within this factor of ``_HUMAN_HEIGHT_M``.
_UNIT_TOLERANCE = 3.0


def _rest_values(skeleton: Skeleton) -> np.ndarray:
    """One frame of the rest pose: zero angles, position channels equal to the offsets, shape (1, C)."""
    values = np.zeros((1, skeleton.n_channels))
    for j in range(skeleton.n_joints):
        names = [c for c in skeleton.channels[j] if c in POSITION_CHANNELS]
        for col, name in zip(skeleton.channel_columns(j, "position"), names, strict=True):
            values[0, col] = skeleton.offsets[j, POSITION_CHANNELS.index(name)]
    return values


def figure_extent(skeleton: Skeleton, values: np.ndarray) -> np.ndarray:
    """Median over sampled frames of the posed figure's extent per axis, shape (3,), file units."""
    if values.shape[0] == 0:
        values = _rest_values(skeleton)
    idx = np.unique(np.linspace(0, values.shape[0] - 1, min(_POSE_SAMPLES, values.shape[0])).round().astype(int))
    clip = Clip(skeleton, values[idx], 1.0)
    with np.errstate(all="ignore"):  # absurd (e.g. 1e300) offsets give inf/NaN extents: unit "unknown"
        pos = joint_positions(clip, end_sites=True)
        # Leave roots out: a static world root (Bandai Namco dataset 2) is no part of the figure.
        keep = np.concatenate([skeleton.parents >= 0, np.ones(skeleton.end_site_parents.size, dtype=bool)])
        if keep.any():
            pos = pos[:, keep]
        extent = pos.max(axis=1) - pos.min(axis=1)
        return np.median(extent, axis=0)


def infer_up_axis(extent: np.ndarray) -> str:
    """The up axis, ``"z"`` or ``"y"``, of a figure with per-axis ``extent`` (shape (3,)).

    z-up when the z extent exceeds the y extent by the factor ``_Z_UP_RATIO``
    (1.25); y otherwise, the BVH default.
    """
    return "z" if extent[2] > _Z_UP_RATIO * extent[1] else "y"


def infer_length_unit(height: float) -> tuple[str, float]:
    """Guess the length unit from a human figure's ``height`` in file units.

    Parameters
    ----------
    height : float
        The figure's extent along its up axis, in file units.

    Returns
    -------
    length_unit : str
        ``"m"``, ``"cm"``, ``"mm"``, ``"in"`` or ``"in/0.45"`` (CMU's ASF unit),
        whichever makes ``height`` closest to 1.7 m on a log scale; ``"unknown"``
        when even that is more than a factor 3 away.
    metres_per_unit : float
        The unit's size in metres (1.0 for ``"unknown"``).
    """
    if not (math.isfinite(height) and height > 0):
        return "unknown", 1.0
    best = min(_UNIT_CANDIDATES, key=lambda u: abs(math.log(height * _UNIT_CANDIDATES[u] / _HUMAN_HEIGHT_M)))
    if abs(math.log(height * _UNIT_CANDIDATES[best] / _HUMAN_HEIGHT_M)) > math.log(_UNIT_TOLERANCE):
        return "unknown", 1.0
    return best, _UNIT_CANDIDATES[best]
