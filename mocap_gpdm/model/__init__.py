"""Models: input spaces, kernels, the GP solver, GP regression and the GPDM. Never imports rerun.

- :mod:`~mocap_gpdm.model.spaces` — where kernel inputs live (R^d, unit quaternions, unit dual quaternions);
- :mod:`~mocap_gpdm.model.kernels` — kernels with log-space hyperparameters and contracted gradients;
- :mod:`~mocap_gpdm.model.linalg` — the jittered Cholesky that reports its jitter;
- :mod:`~mocap_gpdm.model.conditioning` — :class:`ConditionedGP`, the exact GP solver (factor, α,
  likelihood, gradient weights, predictive mean and variance) that everything below uses;
  :mod:`~mocap_gpdm.model.inducing` — :class:`InducingGP`, the sparse one behind the same
  interface (Titsias' collapsed bound through M inducing inputs); :mod:`~mocap_gpdm.model.gp_term`
  evaluates either as one term of an objective;
- :mod:`~mocap_gpdm.model.gp` — exact GP regression with type-II maximum likelihood;
- :mod:`~mocap_gpdm.model.latent` — the GPDM's latent spaces (R^d, SO(3), SE(3)), each owning its
  parametrisation, initialisation, default kernels and display, found by name in a registry;
- :mod:`~mocap_gpdm.model.gpdm_objective`, :mod:`~mocap_gpdm.model.gpdm` — the GPDM's objective
  and model; :mod:`~mocap_gpdm.model.persistence` — model files (never pickled).
"""

from .conditioning import ConditionedGP
from .gp import FitReport, GaussianProcess
from .gpdm import GPDM, GPDMReport
from .inducing import InducingGP
from .kernels import (
    KERNEL_NAMES,
    KERNELS,
    RBF,
    ArcKernel,
    ChordalKernel,
    Constant,
    Kernel,
    Linear,
    MagKernel,
    SE3Kernel,
    White,
    make_kernel,
)
from .latent import (
    LATENT_NAMES,
    EuclideanLatent,
    LatentSpace,
    SE3Latent,
    SO3Latent,
    latent_from_dict,
    make_latent,
    register_latent,
)
from .linalg import IndefiniteKernelWarning, KernelMatrixError, definiteness_report, jittered_cholesky
from .persistence import ModelFileError, load_gpdm, save_gpdm
from .spaces import Euclidean, UnitDualQuaternions, UnitQuaternions

__all__ = [
    "GPDM",
    "GPDMReport",
    "LatentSpace",
    "EuclideanLatent",
    "SO3Latent",
    "SE3Latent",
    "LATENT_NAMES",
    "make_latent",
    "latent_from_dict",
    "register_latent",
    "save_gpdm",
    "load_gpdm",
    "ModelFileError",
    "ConditionedGP",
    "InducingGP",
    "GaussianProcess",
    "FitReport",
    "Kernel",
    "KERNELS",
    "KERNEL_NAMES",
    "make_kernel",
    "RBF",
    "Linear",
    "Constant",
    "White",
    "ArcKernel",
    "ChordalKernel",
    "MagKernel",
    "SE3Kernel",
    "Euclidean",
    "UnitQuaternions",
    "UnitDualQuaternions",
    "jittered_cholesky",
    "definiteness_report",
    "KernelMatrixError",
    "IndefiniteKernelWarning",
]
