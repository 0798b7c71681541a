"""What the readers share: reading a file's bytes or text, and plain numbers.

* :func:`read_bytes` / :func:`read_text` turn a folder given as a file into a
  :class:`~mocap_gpdm.io.errors.MocapFormatError` (other ``OSError`` s pass).
* Numbers in the text formats (BVH, ASF, AMC) are *plain* decimal numbers:
  ``[+-]digits[.digits][e[+-]digits]`` in ASCII. Python's :func:`float` and
  :func:`int` are laxer than the formats: they take ``1_000``, ``inf``, ``nan``,
  ``Infinity``, surrounding whitespace and non-ASCII digits (``"٣"``), none of
  which a mocap writer produces. :func:`plain_float`, :func:`plain_int` and
  :func:`plain_floats` accept only plain numbers, and only finite ones.
* :func:`json_depth` measures the nesting of a JSON text without parsing it, so
  that a reader can refuse absurdly nested metadata before :func:`json.loads`
  recurses into a ``RecursionError``.

Atomic writes live in :mod:`mocap_gpdm.atomic`.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from .errors import MocapFormatError

__all__ = ["read_bytes", "read_text", "plain_float", "plain_int", "plain_floats", "json_depth"]

#: A plain decimal number (ASCII only): sign, digits with an optional point, optional exponent.
_PLAIN_FLOAT = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: A plain non-negative integer (counts, frame numbers).
_PLAIN_INT = re.compile(r"[0-9]+")
#: Any character that cannot be part of a plain number or of the whitespace between numbers.
_NOT_NUMERIC = re.compile(r"[^0-9eE+\-.\s]")
#: JSON strings (with escapes), removed before brackets are counted.
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.S)


def read_bytes(path: str | os.PathLike[str]) -> bytes:
    """A file's content.

    Raises
    ------
    MocapFormatError
        When ``path`` is a folder.
    OSError
        When the file cannot be read (e.g. ``FileNotFoundError``).
    """
    try:
        with open(path, "rb") as f:
            return f.read()
    except IsADirectoryError:
        raise MocapFormatError(str(path), "is a folder, not a file") from None


def read_text(path: str | os.PathLike[str]) -> str:
    """A mocap text file's content with LF line endings.

    UTF-8 (with or without a byte-order mark), else Latin-1, so any byte sequence
    decodes; CRLF and CR become LF.

    Raises
    ------
    MocapFormatError
        For a file with NUL bytes (a binary file), or a folder.
    OSError
        When the file cannot be read.
    """
    data = read_bytes(path)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    if "\x00" in text:
        raise MocapFormatError(str(path), "not a text file (contains NUL bytes)")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def plain_float(token: str) -> float:
    """The value of a plain, finite decimal number.

    Parameters
    ----------
    token : str
        One whitespace-free token, e.g. ``"-12.5"``, ``".5"``, ``"1e-3"``.

    Returns
    -------
    value : float

    Raises
    ------
    ValueError
        With a reason for the user (``'1_000' is not a plain decimal number``,
        ``'1e999' is too large``), for anything else.
    """
    if not _PLAIN_FLOAT.fullmatch(token):
        raise InputError(f"{token!r} is not a plain decimal number")
    value = float(token)
    if not math.isfinite(value):
        raise InputError(f"{token!r} is too large (not a finite float)")
    return value


def plain_int(token: str) -> int:
    """The value of a plain non-negative integer (ASCII digits only, no sign).

    Raises
    ------
    ValueError
        With a reason for the user, for anything else.
    """
    if not _PLAIN_INT.fullmatch(token):
        raise InputError(f"{token!r} is not a non-negative integer")
    return int(token)


def plain_floats(tokens: Sequence[str]) -> tuple[np.ndarray, int | None, str]:
    """Many plain numbers at once (the motion data of a file).

    Parameters
    ----------
    tokens : sequence of str
        Whitespace-free tokens.

    Returns
    -------
    values : ndarray, shape (len(tokens),)
        float64; meaningful only when ``bad`` is None.
    bad : int or None
        Index of the first token that is not a plain finite number, else None.
    reason : str
        Why that token was refused (``""`` when ``bad`` is None).

    Notes
    -----
    The fast path checks the joined tokens for characters that cannot occur in
    plain numbers, then lets numpy convert all of them; only when that fails
    are the tokens checked one by one. A token made of the characters
    ``0-9 e E + - .`` that numpy converts is a plain number.
    """
    values: np.ndarray | None = None
    if not _NOT_NUMERIC.search("".join(tokens)):
        try:
            values = np.array(tokens, dtype=np.float64)
        except ValueError:
            values = None
    if values is not None and np.all(np.isfinite(values)):
        return values.reshape(len(tokens)), None, ""
    for k, tok in enumerate(tokens):  # slow path, errors only: find the first bad token
        try:
            plain_float(tok)
        except ValueError as exc:
            return np.zeros(0), k, str(exc)
    raise AssertionError("unreachable: every token is a plain finite number")  # pragma: no cover


def json_depth(text: str) -> int:
    """The deepest nesting of arrays and objects in a JSON text (0 for a scalar).

    Strings are skipped, so brackets inside them do not count. The text is not
    validated: this only bounds the recursion :func:`json.loads` would need.
    """
    skeleton = _JSON_STRING.sub('""', text)
    codes = np.frombuffer(skeleton.encode("utf-8", "replace"), dtype=np.uint8)
    step = np.isin(codes, (ord("["), ord("{"))).astype(np.int64) - np.isin(codes, (ord("]"), ord("}")))
    return int(np.cumsum(step).max(initial=0))
