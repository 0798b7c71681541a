"""Deprecated location of the clip types: a re-export of :mod:`mocap_gpdm.core.clip`.

:class:`~mocap_gpdm.core.Clip`, :class:`~mocap_gpdm.core.Skeleton` and their helpers
moved to :mod:`mocap_gpdm.core` (the layer below io and kinematics, DESIGN.md §2).
This module stays importable until every import in the package names the new place;
new code imports ``mocap_gpdm.core`` (or ``mocap_gpdm.io`` for ``Clip`` and ``Skeleton``).
"""

from __future__ import annotations

from ..core.clip import (
    LENGTH_UNITS_TO_METRES,
    POSITION_CHANNELS,
    ROTATION_CHANNELS,
    Clip,
    Skeleton,
    skeleton_from_dict,
    skeleton_to_dict,
)

__all__ = [
    "POSITION_CHANNELS",
    "ROTATION_CHANNELS",
    "LENGTH_UNITS_TO_METRES",
    "Skeleton",
    "Clip",
    "skeleton_to_dict",
    "skeleton_from_dict",
]
