"""The records of training: prepared data and a trained result, and the names they share.

:class:`TrainingData` is what :func:`~mocap_gpdm.training.prepare_training` makes of clips;
:class:`TrainingResult` is a fitted model with its report and decoded clips, what
:func:`~mocap_gpdm.training.save_training` writes; its :meth:`~TrainingResult.scene` is
what the recording shows (:func:`mocap_gpdm.presentation.model_scene`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..core.clip import Clip
from ..model.gpdm import GPDM
from ..observations import FeatureSpec, Observations, root_trajectory
from ..presentation import ModelScene, model_scene, observed_clip

__all__ = ["TrainingData", "TrainingResult", "clip_names", "features_name", "last_root"]


@dataclass
class TrainingData:
    """Clips prepared for training (:func:`prepare_training`).

    Attributes
    ----------
    clips : list of Clip
        The clips after ``every``-th frame thinning.
    train, held : list
        Per clip, its training frames and its held-out tail (None without one).
    obs : Observations
        The training frames of all clips, stacked (one sequence per clip).
    options : dict
        ``every``, ``holdout``, ``max_gap`` and the observation options used.
    held_Y : list
        Per clip, the observation rows of its held-out tail (encoded with the whole clip,
        as the training rows were), or None.
    """

    clips: list[Clip]
    train: list[Clip]
    held: list[Clip | None]
    obs: Observations
    options: dict[str, Any]
    held_Y: list[np.ndarray | None] = field(default_factory=list)

    @cached_property
    def first_root(self) -> dict[str, Any]:
        """:func:`last_root` of the first clip: where its forecast, ``predict`` and the recording start."""
        return last_root(self.obs, 0, self.train[0].n_frames)

    @cached_property
    def fingerprint(self) -> str:
        """SHA-256 of the training observations and options: what a checkpoint must match."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.obs.Y).tobytes())
        h.update(np.asarray(self.obs.sequence_starts, dtype=np.int64).tobytes())
        h.update(json.dumps(self.options, sort_keys=True).encode())
        return h.hexdigest()


@dataclass
class TrainingResult:
    """A trained model with everything needed to report on it and to predict from it.

    ``reconstructed`` and ``forecast`` are those of the first clip (what the recording
    shows); the report has every clip's forecast errors.
    """

    model: GPDM
    spec: FeatureSpec
    report: dict[str, Any]
    train_clips: list[Clip]
    heldout_clips: list[Clip | None]
    reconstructed: Clip
    forecast: Clip | None
    last_root: dict[str, Any] = field(default_factory=dict)
    #: How the training clips were encoded: ``every`` and the observation options
    #: (what :func:`~mocap_gpdm.training.forecast_from_clip` needs to encode a new clip alike).
    encoding: dict[str, Any] = field(default_factory=dict)
    #: Latent states of ``forecast`` (frames, point_dim), when it is a forecast from a context.
    forecast_latent: np.ndarray | None = None

    def scene(self, **options: Any) -> ModelScene:
        """What a recording of this result shows (:func:`~mocap_gpdm.presentation.model_scene`).

        The observed clip is the first training clip followed by its held-out frames (if
        any); ``options`` go to :func:`~mocap_gpdm.presentation.model_scene` (``text``,
        ``samples``, ``seed``).
        """
        held = self.heldout_clips[0] if self.heldout_clips else None
        observed = observed_clip(self.train_clips[0], held)
        options.setdefault("forecast_latent", self.forecast_latent)
        return model_scene(self.model, observed, self.reconstructed, self.forecast, self.report, **options)


def features_name(options: dict[str, Any]) -> str:
    """The ``--features`` name of encoding options: ``euler``, ``quaternion`` or ``rotation_vector``."""
    if options.get("euler_features", True):
        return "euler"
    return "quaternion" if options.get("quaternion_features") else "rotation_vector"


def clip_names(clips: list[Clip]) -> list[str]:
    """File names of the clips, numbered where two share one (``walk.bvh #2``)."""
    names = [Path(c.source).name if c.source else f"clip {i + 1}" for i, c in enumerate(clips)]
    return [f"{n} #{names[:i].count(n) + 1}" if names.count(n) > 1 else n for i, n in enumerate(names)]


def last_root(obs: Observations, sequence: int, n_train: int) -> dict[str, Any]:
    """Root position and heading of a sequence's last training row: where its forecast starts."""
    positions, headings = root_trajectory(obs, sequence=sequence)
    return {"position": positions[-1].tolist(), "heading": float(headings[-1]), "rows": int(n_train)}
