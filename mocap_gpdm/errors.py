"""The error that validation raises: input that does not meet a documented requirement.

Every check of user-facing input in the package (arguments, arrays, options, file contents)
raises :class:`InputError`, a ``ValueError``, so that callers who catch ``ValueError`` keep
working, while the command line can tell a user's mistake (a one-line message, exit code 2)
from a bug (any other exception: the traceback and exit code 1). The readers' and model
files' errors (:class:`~mocap_gpdm.io.MocapFormatError`,
:class:`~mocap_gpdm.model.persistence.ModelFileError`) are InputErrors too.

This module sits below every other one (it imports nothing of the package).
"""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Input that does not meet a documented requirement; the message says what was expected and what came."""
