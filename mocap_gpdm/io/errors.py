"""The one error type that every reader raises on bad input."""

from __future__ import annotations

from os import PathLike

from ..errors import InputError

__all__ = ["MocapFormatError"]


class MocapFormatError(InputError):
    """A mocap file (or a pair such as ASF + AMC) that cannot be read as it claims to be.

    The message names the file, the line (1-based) when there is one, and what is
    wrong, e.g. ``walk.bvh:12: expected 3 OFFSET values, got 2``.

    Parameters
    ----------
    path : str or PathLike
        The file the problem is in.
    message : str
        What is wrong, phrased for the user.
    line : int, optional
        1-based line number of the problem.

    Attributes
    ----------
    path : str
    line : int or None
    reason : str
    """

    def __init__(self, path: str | PathLike[str], message: str, line: int | None = None) -> None:
        self.path = str(path)
        self.line = line
        self.reason = message
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")
