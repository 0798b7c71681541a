"""Core clip types (DESIGN.md §2): :class:`Skeleton` and :class:`Clip`, below io and kinematics.

Everything about the data types themselves lives in :mod:`mocap_gpdm.core.clip`: the
channel vocabulary (:data:`POSITION_CHANNELS`, :data:`ROTATION_CHANNELS`), length units
(:data:`LENGTH_UNITS_TO_METRES`) and the JSON form of a skeleton
(:func:`skeleton_to_dict`, :func:`skeleton_from_dict`). File formats are in
:mod:`mocap_gpdm.io`, forward kinematics in :mod:`mocap_gpdm.kinematics`; both import
this package, and it imports neither.
"""

from __future__ import annotations

from .clip import (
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
