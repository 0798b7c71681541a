"""Kernels with log-space hyperparameters, analytic gradients and contracted derivatives.

``make_kernel(name, dim=None)`` builds a kernel by the names the command line uses:

========================  =====================================================  ==========
name                      kernel                                                 pos. def.
========================  =====================================================  ==========
``rbf``                   isotropic squared exponential on R^d                   yes
``rbf_ard``               squared exponential with one length scale per input    yes
``linear``                ``σ² xᵀx'``                                             semi
``arc``                   paper's ``k_arc`` on unit quaternions (eq. 10)          **no**
``chordal``               Gaussian of the chordal distance on rotations           yes
``mag``                   paper's ``k_mag`` on unit dual quaternions (eq. 22)     **no**
``se3``                   chordal rotation × translation RBF, two length scales   yes (default)
``se3_arc``               arc rotation × translation RBF, two length scales       **no**
========================  =====================================================  ==========
"""

import numpy as np

from ...errors import InputError
from ..spaces import space_from_dict
from .base import Constant, Hyperparameter, Kernel, Product, Sum, White
from .euclidean import RBF, Linear
from .grams import CrossGram, DiagGram, Gram
from .history import StateHistoryKernel
from .rotation import ArcKernel, ChordalKernel, MagKernel, SE3Kernel

__all__ = [
    "Kernel",
    "Gram",
    "CrossGram",
    "DiagGram",
    "Hyperparameter",
    "Sum",
    "Product",
    "Constant",
    "White",
    "RBF",
    "Linear",
    "ArcKernel",
    "ChordalKernel",
    "MagKernel",
    "SE3Kernel",
    "StateHistoryKernel",
    "KERNELS",
    "KERNEL_NAMES",
    "make_kernel",
    "kernel_from_dict",
]


def _euclidean(name: str, factory):
    """A constructor of the kernel ``name`` on R^dim (the kernels that need ``dim``)."""

    def build(dim: int | None, **kwargs) -> Kernel:
        if dim is None:
            raise InputError(f"kernel {name!r} needs the input dimension (dim=)")
        return factory(dim, **kwargs)

    return build


def _rbf_ard(dim: int, **kwargs) -> Kernel:
    kwargs.setdefault("length_scale", [1.0] * dim)
    return RBF(dim, **kwargs)


#: The kernels by the names the command line and model files use: name → constructor
#: ``f(dim, **kwargs)`` (the table in the module docstring).
KERNELS = {
    "rbf": _euclidean("rbf", RBF),
    "rbf_ard": _euclidean("rbf_ard", _rbf_ard),
    "linear": _euclidean("linear", Linear),
    "arc": lambda dim, **kw: ArcKernel(**kw),
    "chordal": lambda dim, **kw: ChordalKernel(**kw),
    "mag": lambda dim, **kw: MagKernel(**kw),
    "se3": lambda dim, **kw: SE3Kernel(rotation_distance="chordal", **kw),
    "se3_arc": lambda dim, **kw: SE3Kernel(rotation_distance="arc", **kw),
}
KERNEL_NAMES = tuple(KERNELS)


def make_kernel(name: str, dim: int | None = None, **kwargs) -> Kernel:
    """A kernel by name (see the table above); ``dim`` is needed for Euclidean kernels.

    Extra keyword arguments go to the kernel's constructor (initial values, bounds, ``fixed``).
    """
    build = KERNELS.get(name)
    if build is None:
        raise InputError(f"unknown kernel {name!r}; choose one of {', '.join(KERNEL_NAMES)}")
    return build(dim, **kwargs)


_KERNEL_TYPES = {k.__name__: k for k in (RBF, Linear, Constant, White, ArcKernel, ChordalKernel, MagKernel, SE3Kernel)}


def kernel_from_dict(d: dict) -> Kernel:
    """Rebuild a kernel from :meth:`Kernel.to_dict` output (no code is run from the data).

    Raises
    ------
    ValueError
        For an unknown type or hyperparameters that do not fit the kernel's structure.
    """
    if not isinstance(d, dict) or "type" not in d:
        raise InputError(f"not a kernel description: {d!r}")
    if d["type"] in ("Sum", "Product", "StateHistoryKernel"):
        k1, k2 = kernel_from_dict(d["k1"]), kernel_from_dict(d["k2"])
        return {"Sum": Sum, "Product": Product, "StateHistoryKernel": StateHistoryKernel}[d["type"]](k1, k2)
    kind = _KERNEL_TYPES.get(d["type"])
    if kind is None:
        raise InputError(f"unknown kernel type {d['type']!r}; known: {sorted(_KERNEL_TYPES)}")
    init = dict(d.get("init", {}))
    if "space" in init:
        init["space"] = space_from_dict(init["space"])
    kernel = kind(**init)
    params, bounds, fixed = d.get("params", {}), d.get("bounds", {}), set(d.get("fixed", []))
    if set(params) != set(kernel._params):
        raise InputError(f"{d['type']}: expected hyperparameters {sorted(kernel._params)}, got {sorted(params)}")
    for name, values in params.items():
        arr = np.asarray(values, dtype=np.float64).reshape(-1)
        if arr.shape != kernel._params[name].shape or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise InputError(f"{d['type']}: {name} must be {kernel._params[name].size} positive values, got {values!r}")
        lo, hi = bounds.get(name, kernel._specs[name].bounds)
        kernel._params[name] = arr
        kernel._specs[name] = Hyperparameter(name, arr.size, (float(lo), float(hi)), name in fixed)
    return kernel
