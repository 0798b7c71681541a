"""mocap_gpdm: Gaussian process dynamical models over dual quaternions for motion capture.

Data flow (DESIGN.md §2): mocap files → ``io`` → Clip → ``kinematics`` /
``observations`` → Y (frames × D) → ``model`` (GPDM with latent SE(3)) →
``predictions`` → ``viz`` (rerun recordings), with ``training`` and ``convert`` on
top and the ``mocap-gpdm`` command (``cli``) wiring them together. Validation raises
:class:`InputError` (a ``ValueError``) everywhere.
"""

from importlib.metadata import PackageNotFoundError, version

from .errors import InputError

try:
    __version__ = version("mocap_gpdm")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__", "InputError"]
