"""Training on clips and predicting from a trained model: what ``mocap-gpdm train`` and
``predict`` do, as functions (the command line only wires these together).

Pipeline, in three steps that the command line runs separately (so that it can guard
the fit against signals and check its outputs first):

1. :func:`prepare_training` (:mod:`.fit`): clips → every K-th frame → the first
   ``1 - holdout`` of each clip for training → observations;
2. :func:`fit_gpdm` (:mod:`.fit`): the GPDM fit, with checkpoints (:func:`save_checkpoint`)
   and resume;
3. :func:`evaluate_fit` (:mod:`.evaluate`): reconstruction, and for every clip with
   held-out frames its forecast against the baselines at the horizons of DESIGN.md §10.

:func:`train_on_clips` (:mod:`.pipeline`) runs all three, optionally after choosing the
dynamics on validation tails of the training clips (:func:`select_dynamics`, :mod:`.select`);
:func:`save_training` (:mod:`.files`) writes the model file, recording and report.
:func:`forecast_from_clip` (:mod:`.forecast`) applies a trained model to another clip: its
latent states from a short context, then the forecast.
"""

from .calibrate import SamplingScales, fit_sampling_scales
from .evaluate import CONTEXT_SECONDS, HORIZONS, evaluate_fit
from .files import (
    MAX_FORECAST_FRAMES,
    encoding_of,
    forecast_after_training,
    load_checkpoint,
    load_trained,
    predict_clip,
    result_from_model_file,
    sampling_scales_of,
    save_checkpoint,
    save_model_file,
    save_training,
)
from .fit import (
    DEFAULT_ORDER,
    FEATURES,
    SEED_SPREAD,
    check_training_options,
    estimate_fit_seconds,
    fit_gpdm,
    make_gpdm,
    prepare_training,
)
from .forecast import DEFAULT_CONTEXT_SECONDS, ClipForecast, forecast_from_clip, pose_features, sample_forecast
from .pipeline import train_on_clips
from .records import TrainingData, TrainingResult
from .select import DYNAMICS_CANDIDATES, DynamicsChoice, select_dynamics

__all__ = [
    "HORIZONS",
    "CONTEXT_SECONDS",
    "MAX_FORECAST_FRAMES",
    "TrainingData",
    "TrainingResult",
    "check_training_options",
    "prepare_training",
    "make_gpdm",
    "fit_gpdm",
    "estimate_fit_seconds",
    "evaluate_fit",
    "train_on_clips",
    "save_training",
    "save_checkpoint",
    "load_checkpoint",
    "save_model_file",
    "load_trained",
    "predict_clip",
    "result_from_model_file",
    "encoding_of",
    "FEATURES",
    "SEED_SPREAD",
    "DEFAULT_ORDER",
    "DEFAULT_CONTEXT_SECONDS",
    "ClipForecast",
    "forecast_from_clip",
    "sample_forecast",
    "pose_features",
    "SamplingScales",
    "fit_sampling_scales",
    "forecast_after_training",
    "sampling_scales_of",
    "DYNAMICS_CANDIDATES",
    "DynamicsChoice",
    "select_dynamics",
]
