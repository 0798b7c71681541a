"""A skeleton as JSON text and back, for the formats that carry it in their metadata (MCAP, Parquet).

:func:`skeleton_json` writes :func:`~mocap_gpdm.core.clip.skeleton_to_dict` with its arrays
as lists (floats in their shortest round-trip form, so the skeleton reads back exactly);
:func:`skeleton_from_json` reads it, refusing deep nesting, wrong keys, non-finite
geometry, Euler sequences that do not match the channels and non-unit axis rotations:
the metadata of a file is not trusted.
"""

from __future__ import annotations

import json

import numpy as np

from ..core.clip import ROTATION_CHANNELS, Skeleton, skeleton_from_dict, skeleton_to_dict
from ._text import json_depth
from .errors import MocapFormatError

__all__ = ["skeleton_from_json", "skeleton_json"]

#: Deepest nesting accepted in the skeleton JSON (it needs 3).
_MAX_JSON_DEPTH = 16
#: The keys of :func:`~mocap_gpdm.core.clip.skeleton_to_dict`.
_SKELETON_KEYS = frozenset(
    ("joint_names", "channels", "euler_sequences", "offset_frame", "length_unit", "metres_per_unit", "up_axis",
     "name", "parents", "offsets", "axis_rotations", "end_site_parents", "end_site_offsets")
)  # fmt: skip


def skeleton_json(skeleton: Skeleton) -> str:
    """``skeleton`` as JSON text (:func:`~mocap_gpdm.core.clip.skeleton_to_dict`, arrays as lists)."""
    d = skeleton_to_dict(skeleton)
    return json.dumps({k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in d.items()})


def skeleton_from_json(path: str, text: str) -> Skeleton:
    """The skeleton of the clip metadata, refusing deep nesting, wrong keys and non-finite geometry."""
    depth = json_depth(text)
    if depth > _MAX_JSON_DEPTH:
        raise MocapFormatError(path, f"the skeleton metadata nests {depth} levels deep (at most {_MAX_JSON_DEPTH})")
    try:
        d = json.loads(text)
    except ValueError as exc:  # json.JSONDecodeError
        raise MocapFormatError(path, f"the skeleton metadata is not JSON ({exc})") from None
    if not isinstance(d, dict) or set(d) != _SKELETON_KEYS:
        got = sorted(d) if isinstance(d, dict) else type(d).__name__
        raise MocapFormatError(path, f"the skeleton metadata has keys {got}, expected {sorted(_SKELETON_KEYS)}")
    if not isinstance(d["joint_names"], list):
        raise MocapFormatError(path, "the skeleton metadata's joint_names is not a list")
    try:
        skeleton = skeleton_from_dict(d)
    except (TypeError, ValueError, OverflowError) as exc:  # numpy and Skeleton on ill-shaped or huge entries
        raise MocapFormatError(path, f"the skeleton metadata does not describe a skeleton ({exc})") from None
    for name in ("offsets", "end_site_offsets", "axis_rotations"):
        if not np.all(np.isfinite(getattr(skeleton, name))):
            raise MocapFormatError(path, f"the skeleton metadata's {name} are not all finite")
    for j, (seq, channels) in enumerate(zip(skeleton.euler_sequences, skeleton.channels, strict=True)):
        axes = "".join(c[0] for c in channels if c in ROTATION_CHANNELS)  # what every reader writes
        if seq.upper() != axes or seq not in (seq.upper(), seq.lower()):
            raise MocapFormatError(
                path, f"the skeleton metadata gives joint {skeleton.joint_names[j]!r} the Euler sequence {seq!r} "
                f"for its rotation channels {axes or '(none)'}"
            )  # fmt: skip
    q = skeleton.axis_rotations
    if not (np.all(np.abs(q) <= 1.0 + 1e-9) and np.allclose(np.linalg.norm(q, axis=-1), 1.0, rtol=0, atol=1e-9)):
        raise MocapFormatError(path, "the skeleton metadata's axis_rotations are not unit quaternions")
    return skeleton
