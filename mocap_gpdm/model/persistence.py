"""Model files: ``.npz`` arrays plus JSON metadata, never unpickled.

A model file can never run code: every array is numeric, and the metadata (latent
space, kernels as :meth:`Kernel.to_dict`, noises, flags, the fit report and whatever
the caller adds, e.g. a FeatureSpec) is one JSON string stored as a unicode array.
Writes are atomic (:mod:`mocap_gpdm.atomic`). A loaded model predicts exactly what the
saved one did.

Loading reads the zip archive itself rather than through :func:`numpy.load`, so
that a hostile file (a zip bomb, a header claiming a huge shape, deeply nested
JSON) costs no more memory than the limits below allow and fails with a
:class:`ModelFileError` that says why.
"""

from __future__ import annotations

import json
import math
import os
import tokenize
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError
from ..io._text import json_depth
from .gpdm import GPDM

__all__ = [
    "FORMAT",
    "save_gpdm",
    "load_gpdm",
    "ModelFileError",
    "MAX_ARRAY_BYTES",
    "MAX_TOTAL_BYTES",
    "MAX_JSON_DEPTH",
    "MAX_MODEL_FRAMES",
    "MAX_SPARSE_MODEL_FRAMES",
]

FORMAT = "mocap_gpdm.gpdm"
VERSION = 1
_ARRAYS = ("params", "Yn", "y_mean", "y_std", "scales", "sequence_starts")


class ModelFileError(InputError):
    """A file that is not a mocap_gpdm model (or is damaged), with the reason."""


def save_gpdm(model: GPDM, path: str | os.PathLike[str], extra: dict[str, Any] | None = None,
              extra_arrays: dict[str, np.ndarray] | None = None) -> Path:  # fmt: skip
    """Write a fitted GPDM to ``path`` (``.npz``) atomically.

    Parameters
    ----------
    model : GPDM
        A fitted model.
    path : str or PathLike
    extra : dict, optional
        JSON-able metadata stored with the model (e.g. ``FeatureSpec.to_dict()`` parts).
    extra_arrays : dict of str to ndarray, optional
        Numeric arrays stored as ``extra/<name>``.
    """
    if model.params_ is None:
        raise InputError("model: only a fitted GPDM can be saved")
    arrays, state = model.get_state()
    meta = {"format": FORMAT, "version": VERSION, **state, "extra": extra or {}}
    for name, value in (extra_arrays or {}).items():
        arr = np.asarray(value)
        if arr.dtype == object:
            raise InputError(f"extra_arrays[{name!r}]: object arrays cannot be stored (no pickling)")
        arrays[f"extra/{name}"] = arr
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, meta=np.array(json.dumps(meta)), **arrays)
    return path


def load_gpdm(path: str | os.PathLike[str]) -> tuple[GPDM, dict[str, Any], dict[str, np.ndarray]]:
    """Read a model written by :func:`save_gpdm`.

    The archive is read member by member (:func:`_read_arrays`), never trusting its
    sizes: every member's declared size and the shape of its ``.npy`` header are
    checked against :data:`MAX_ARRAY_BYTES` before anything is decompressed, and no
    more than the declared bytes are ever read. The metadata may nest at most
    :data:`MAX_JSON_DEPTH` levels, and the model at most :data:`MAX_MODEL_FRAMES`
    latent frames (loading factorises an N × N Gram matrix).

    Returns
    -------
    model : GPDM
        Ready to predict.
    extra : dict
        The JSON metadata passed as ``extra``.
    extra_arrays : dict of str to ndarray

    Raises
    ------
    ModelFileError
        For a file that is not a model file of this format, or a damaged one (the
        message says why).
    OSError
        When the file cannot be read (e.g. ``FileNotFoundError``).
    """
    path = Path(path)
    files = _read_arrays(path)
    meta = _read_meta(path, files)
    if meta.get("format") != FORMAT:
        raise ModelFileError(f"{path}: format {meta.get('format')!r} is not {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise ModelFileError(f"{path}: model file version {meta.get('version')} is not supported (expected {VERSION})")
    missing = [k for k in _ARRAYS if k not in files]
    if missing:
        raise ModelFileError(f"{path}: missing arrays {missing}")
    n_frames = files["Yn"].shape[0] if files["Yn"].ndim else 0
    sparse = meta.get("solver") == "inducing"
    limit = MAX_SPARSE_MODEL_FRAMES if sparse else MAX_MODEL_FRAMES
    if n_frames > limit:
        why = "a sparse GPDM holds N x M cross-covariances" if sparse else "an exact GPDM factorises an N x N matrix"
        raise ModelFileError(f"{path}: a model of {n_frames} latent frames; at most {limit} are loaded ({why})")
    try:
        model = GPDM.from_state(files, meta)
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{path}: damaged model file ({exc})") from None
    extra_arrays = {k.split("/", 1)[1]: v for k, v in files.items() if k.startswith("extra/")}
    extra = meta.get("extra", {})
    if not isinstance(extra, dict):
        raise ModelFileError(f"{path}: damaged model file (the extra metadata is a {type(extra).__name__}, not a dict)")
    return model, extra, extra_arrays


# ------------------------------------------------------------------ bounded reading
#: Largest array accepted in a model file, decompressed (bytes).
MAX_ARRAY_BYTES = 256 * 2**20
#: Largest total of all arrays of a model file, decompressed (bytes).
MAX_TOTAL_BYTES = 512 * 2**20
#: Most members (arrays) accepted in a model file.
MAX_MEMBERS = 1024
#: Deepest nesting of the JSON metadata (a model file needs about 8).
MAX_JSON_DEPTH = 64
#: Most latent frames of a loadable model: loading factorises an N x N Gram matrix (8192: 512 MiB).
MAX_MODEL_FRAMES = 8192
#: Most latent frames of a loadable sparse (inducing-point) model: N x M cross-covariances (200 000 x 200: 320 MB).
MAX_SPARSE_MODEL_FRAMES = 200_000
#: Zip flag bits numpy never writes and zipfile cannot read: encrypted (0), patched (5), strong encryption (6).
_UNSUPPORTED_FLAGS = 0x0001 | 0x0020 | 0x0040
#: dtype kinds a model file may hold: bool, integers, floats, complex, and unicode (the metadata).
_KINDS = "biufcU"


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every ``.npy`` member of the archive, read within the size limits."""
    try:
        archive = zipfile.ZipFile(path)
    except IsADirectoryError:
        raise ModelFileError(f"{path}: is a folder, not a model file") from None
    except (zipfile.BadZipFile, EOFError, ValueError, NotImplementedError) as exc:  # NotImplemented: zip features
        raise ModelFileError(f"{path}: not a mocap_gpdm model file (not an .npz archive: {exc})") from None
    with archive:
        infos = archive.infolist()
        if len(infos) > MAX_MEMBERS:
            raise ModelFileError(f"{path}: an archive of {len(infos)} members (a model file has at most {MAX_MEMBERS})")
        names = [info.filename for info in infos]
        if len(set(names)) != len(names):
            raise ModelFileError(f"{path}: damaged model file (an archive member name appears twice)")
        total = sum(info.file_size for info in infos)
        if total > MAX_TOTAL_BYTES:
            raise ModelFileError(
                f"{path}: the archive declares {total} bytes of arrays (at most {MAX_TOTAL_BYTES} are accepted)"
            )
        files = {}
        for info in infos:
            if not info.filename.endswith(".npy"):
                raise ModelFileError(f"{path}: not a mocap_gpdm model file (member {info.filename!r} is not an array)")
            try:
                files[info.filename[: -len(".npy")]] = _read_member(path, archive, info)
            except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, NotImplementedError) as exc:
                # ValueError: numpy's header parser; OSError: offsets that point outside the file;
                # NotImplementedError: zip features numpy never writes
                raise ModelFileError(f"{path}: damaged model file (array {info.filename!r}: {exc})") from None
    return files


def _read_member(path: Path, archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> np.ndarray:
    """One ``.npy`` member: header checked against the declared size, then exactly its bytes read."""
    name = info.filename
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise ModelFileError(
            f"{path}: array {name!r} uses zip compression {info.compress_type} (stored or deflated only)"
        )
    if info.flag_bits & _UNSUPPORTED_FLAGS:
        raise ModelFileError(f"{path}: array {name!r} is encrypted or patched (zip flags {info.flag_bits:#06x})")
    if info.file_size > MAX_ARRAY_BYTES:
        raise ModelFileError(f"{path}: array {name!r} declares {info.file_size} bytes (at most {MAX_ARRAY_BYTES})")
    with archive.open(info) as f:
        version = np.lib.format.read_magic(f)
        if version not in ((1, 0), (2, 0)):
            raise ModelFileError(f"{path}: array {name!r} has .npy format version {version} (1.0 or 2.0 expected)")
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        try:
            shape, fortran, dtype = read_header(f)
        except tokenize.TokenError as exc:  # numpy's header filter lets this escape for unbalanced brackets
            raise InputError(f"cannot parse the .npy header ({exc.args[0]})") from None
        if dtype.hasobject or dtype.kind not in _KINDS or dtype.fields is not None:
            raise ModelFileError(f"{path}: array {name!r} has dtype {dtype} (numbers or text only; no pickles)")
        nbytes = math.prod(shape) * dtype.itemsize
        header = f.tell()
        if nbytes > MAX_ARRAY_BYTES or header + nbytes != info.file_size:
            raise ModelFileError(
                f"{path}: array {name!r} of shape {shape} and dtype {dtype} needs {nbytes} bytes; "
                f"the archive declares {info.file_size - header} (at most {MAX_ARRAY_BYTES})"
            )
        data = f.read(nbytes)  # zipfile stops at the declared size and checks the CRC at its end
        if len(data) != nbytes or f.read(1):
            raise ModelFileError(f"{path}: array {name!r} holds {len(data)} of its {nbytes} bytes (truncated?)")
    array = np.frombuffer(data, dtype=dtype)
    array = array.reshape(shape[::-1]).T if fortran else array.reshape(shape)
    return array.copy()  # writable, and independent of the read buffer


def _read_meta(path: Path, files: dict[str, np.ndarray]) -> dict[str, Any]:
    """The JSON metadata, refusing absurd nesting before :func:`json.loads` would recurse into it."""
    meta = files.get("meta")
    if meta is None or meta.dtype.kind != "U" or meta.shape != ():
        raise ModelFileError(f"{path}: no model metadata (a 0-d text array 'meta')")
    text = str(meta)
    depth = json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise ModelFileError(
            f"{path}: damaged model file (metadata nests {depth} levels deep, at most {MAX_JSON_DEPTH})"
        )
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"{path}: no model metadata ({exc})") from None
    if not isinstance(value, dict):
        raise ModelFileError(f"{path}: no model metadata (a JSON {type(value).__name__}, not an object)")
    return value
