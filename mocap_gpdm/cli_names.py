"""The names the command line offers as choices, without importing what they name.

Building ``mocap-gpdm``'s argument parser must not import numpy's and scipy's heavy parts
(``scipy.optimize`` alone took 0.35 s of every call, ``--help`` included), so the choices
are literal here; ``tests/test_cli.py`` checks that they are the registries' own
(:data:`~mocap_gpdm.model.latent.LATENT_NAMES`, :data:`~mocap_gpdm.model.kernels.KERNEL_NAMES`,
:data:`~mocap_gpdm.convert.FORMATS`, :data:`~mocap_gpdm.io.bvh.BVH_UNITS`).
"""

from __future__ import annotations

__all__ = ["BVH_UNITS", "CONVERT_FORMATS", "KERNEL_NAMES", "LATENT_NAMES"]

LATENT_NAMES = ("euclidean", "so3", "se3")
KERNEL_NAMES = ("rbf", "rbf_ard", "linear", "arc", "chordal", "mag", "se3", "se3_arc")
CONVERT_FORMATS = ("mcap", "rrd", "bvh", "npz", "parquet")
BVH_UNITS = ("m", "cm", "file")
