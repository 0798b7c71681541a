"""A clip, a model or a recording inside a Jupyter notebook: :func:`show`.

Two ways to put rerun's viewer in a notebook cell (``backend``):

* ``"widget"``: rerun's notebook widget (:class:`rerun.notebook.Viewer`, from the
  ``rerun-notebook`` package of the same version as ``rerun-sdk``: ``pip install
  "rerun-sdk[notebook]"``). The recording travels through the notebook's own connection, so
  it works wherever the notebook runs (JupyterLab, VS Code, a remote hub).
* ``"web"``: the web viewer that ``rerun-sdk`` bundles, served by the kernel over HTTP
  (:func:`rerun.serve_web_viewer`, one server per kernel), in an ``<iframe>`` whose ``url``
  parameter names the recording, which the kernel serves over gRPC
  (:meth:`rerun.RecordingStream.serve_grpc`, one server per call, on a free port). Nothing
  beyond ``rerun-sdk`` is needed, but the browser must reach both ports: true for a notebook
  on one's own machine; for a remote kernel, forward both (:attr:`WebView.ports`).

``"auto"`` (the default) takes the widget when a ``rerun-notebook`` of rerun's version is
installed, and the web viewer otherwise. Outside a notebook the returned :class:`WebView`
prints its address, which any browser on the machine opens.
"""

from __future__ import annotations

import html
import os
import socket
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any
from urllib.parse import quote

from ..core.clip import Clip
from ..errors import InputError
from ..io.formats import CLIP_FORMATS
from ..presentation import ClipScene, ForecastScene, ModelScene, clip_scene
from .recording import _record

__all__ = ["show", "WebView", "widget_problem", "BACKENDS", "CLIP_SUFFIXES", "RERUN_SUFFIXES"]

#: The values of ``show(..., backend=)``.
BACKENDS = ("auto", "widget", "web")
#: Files that ``show`` hands to rerun's own loaders (recordings, blueprints, MCAP).
RERUN_SUFFIXES = (".rrd", ".rbl", ".mcap")
#: Clip files that ``show`` loads (:func:`~mocap_gpdm.io.load_clip`) and shows as ``mocap-gpdm view``
#: records them: the formats ``convert`` reads (:data:`~mocap_gpdm.io.formats.CLIP_FORMATS`), but
#: those rerun reads itself.
CLIP_SUFFIXES = tuple(f.suffix for f in CLIP_FORMATS if f.convert_input and f.suffix not in RERUN_SUFFIXES)

_SCENES = (ClipScene, ModelScene, ForecastScene)
_STREAMS: list[Any] = []  # the served recordings live as long as the kernel, as the viewer showing them does
_WEB_PORT: int | None = None


@dataclass(eq=False)
class WebView:
    """A recording served to rerun's bundled web viewer; Jupyter shows it as an ``<iframe>``.

    Attributes
    ----------
    url : str
        The web viewer's page with the recording's address as its ``url`` parameter.
    recording_url : str
        The recording's gRPC address (``rerun+http://HOST:PORT/proxy``), which any rerun
        viewer opens (``rerun URL``).
    ports : tuple of int
        The web viewer's HTTP port and the recording's gRPC port.
    width, height : int or str
        The frame's size in pixels (``width`` may be a CSS length such as ``"100%"``).
    """

    url: str
    recording_url: str
    ports: tuple[int, int]
    width: int | str
    height: int
    _stream: Any = field(repr=False)

    def _repr_html_(self) -> str:
        width = self.width if isinstance(self.width, str) else f"{int(self.width)}px"
        return (
            f'<iframe src="{html.escape(self.url)}" style="width: {html.escape(width)}; height: {int(self.height)}px; '
            'border: 0" allow="fullscreen; clipboard-write" title="rerun viewer"></iframe>'
        )

    def __str__(self) -> str:
        return f"rerun web viewer: {self.url} (recording {self.recording_url})"

    def close(self) -> None:
        """Stop serving the recording (a viewer already showing it keeps what it has)."""
        if self._stream in _STREAMS:
            _STREAMS.remove(self._stream)
        self._stream.disconnect()


def widget_problem() -> str | None:
    """Why rerun's notebook widget cannot be used here, or None when it can.

    rerun-sdk's ``notebook`` extra pins ``rerun-notebook`` to its own version; another version
    fails to import or to read the recording, so it counts as missing.
    """
    import rerun as rr

    try:
        version = metadata.version("rerun-notebook")
    except metadata.PackageNotFoundError:
        return f'rerun-notebook is not installed (pip install "rerun-sdk[notebook]=={rr.__version__}")'
    if version != rr.__version__:
        return (
            f"rerun-notebook {version} does not match rerun-sdk {rr.__version__} "
            f"(pip install rerun-notebook=={rr.__version__})"
        )
    try:
        import rerun.notebook as notebook
    except ImportError as exc:
        return f"rerun.notebook cannot be imported: {exc}"
    if not notebook.HAS_NOTEBOOK:
        return "rerun-notebook or ipywidgets cannot be imported"
    return None


def show(
    source: Any,
    *,
    backend: str = "auto",
    width: int | str | None = None,
    height: int = 540,
    host: str = "localhost",
    application_id: str = "mocap_gpdm",
):
    """Show a clip, a model or a recording in a notebook cell (return it as the cell's last value).

    Parameters
    ----------
    source : clip, scene, training result or path
        A :class:`~mocap_gpdm.core.clip.Clip`; a :class:`~mocap_gpdm.presentation.ClipScene`,
        :class:`~mocap_gpdm.presentation.ModelScene` or
        :class:`~mocap_gpdm.presentation.ForecastScene`; anything with a ``scene()`` method
        that returns one (a :class:`~mocap_gpdm.training.TrainingResult`; for a model file,
        ``result_from_model_file(path)``); or a file: a clip (:data:`CLIP_SUFFIXES`), shown as
        ``mocap-gpdm view`` records it, or a recording, blueprint or MCAP file
        (:data:`RERUN_SUFFIXES`), which rerun's own loaders read.
    backend : {"auto", "widget", "web"}
        See the module docstring.
    width : int or str, optional
        Width in pixels (or, for the web viewer, a CSS length such as ``"80%"``); default:
        the cell's width.
    height : int
        Height in pixels.
    host : str
        The name under which the browser reaches the kernel (web viewer only).
    application_id : str
        rerun's application id.

    Returns
    -------
    rerun.notebook.Viewer or WebView
        Displayed by Jupyter when it is the cell's value (or call ``display()`` on it).

    Raises
    ------
    InputError
        For an unknown backend, a missing or unsupported file, a damaged clip or model file,
        anything that is not a scene, or ``backend="widget"`` without a matching ``rerun-notebook``.
    """
    if backend not in BACKENDS:
        raise InputError(f"show: backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    for name, value in (("height", height), ("width", width)):
        if value is None or (name == "width" and isinstance(value, str) and value.strip()):
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise InputError(f"show: {name} must be a positive number of pixels, got {value!r}")
    scene, path = _source(source)
    if backend == "auto":
        backend = "widget" if widget_problem() is None else "web"
    if backend == "widget":
        return _widget(scene, path, width, height, application_id)
    return _web(scene, path, width, height, host, application_id)


def _source(source: Any) -> tuple[Any, Path | None]:
    """(scene, None) for something that makes a scene, (None, path) for a file rerun reads itself."""
    if isinstance(source, _SCENES):
        return source, None
    if isinstance(source, Clip):
        return clip_scene(source), None
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.is_file():
            raise InputError(f"show: {path}: no such file")
        suffix = path.suffix.lower()
        if suffix in CLIP_SUFFIXES:
            from ..io import load_clip

            return clip_scene(load_clip(path)), None
        if suffix in RERUN_SUFFIXES:
            return None, path
        if suffix == ".npz":  # (a model file becomes a result one layer up, in mocap_gpdm.training)
            raise InputError(
                f"show: {path}: for a model file, show(result_from_model_file(path)) with "
                "`from mocap_gpdm.training import result_from_model_file`"
            )
        raise InputError(
            f"show: {path}: not a file it shows; give a clip ({', '.join(CLIP_SUFFIXES)}), a file rerun reads "
            f"({', '.join(RERUN_SUFFIXES)}), or a model file through result_from_model_file"
        )
    make = getattr(source, "scene", None)
    if callable(make):
        return _source(make())
    raise InputError(
        f"show: expected a clip, a scene (mocap_gpdm.presentation), a training result or a file path, got "
        f"{type(source).__name__}"
    )


def _recording_id(path: Path) -> str | None:
    """The recording id of an ``.rrd``, so that the served data stays one recording (None for other files)."""
    if path.suffix.lower() != ".rrd":
        return None
    from rerun.chunk import RrdReader

    try:
        entries = RrdReader(str(path)).recordings()
    except Exception as exc:  # rerun's reader raises its own error types
        raise InputError(f"show: {path}: not a rerun recording ({' '.join(str(exc).split())})") from None
    return str(entries[0].recording_id) if entries else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _web_port() -> int:
    """The kernel's web viewer server (started on first use, on a free port)."""
    global _WEB_PORT
    if _WEB_PORT is None:
        import rerun as rr

        port = _free_port()
        rr.serve_web_viewer(web_port=port, open_browser=False)
        _WEB_PORT = port
    return _WEB_PORT


def _stream(scene, path: Path | None, sink, application_id: str):
    """A recording stream with ``sink(rec, blueprint)`` set, holding the scene or the file."""
    import rerun as rr

    if scene is not None:
        return _record(scene, sink, application_id=application_id, disconnect=False)
    rec = rr.RecordingStream(application_id, recording_id=_recording_id(path))
    sink(rec, None)
    rec.log_file_from_path(path)
    rec.flush()
    return rec


def _web(scene, path: Path | None, width, height: int, host: str, application_id: str) -> WebView:
    grpc_port = _free_port()

    def sink(rec, blueprint) -> None:
        rec.serve_grpc(grpc_port=grpc_port, default_blueprint=blueprint)

    rec = _stream(scene, path, sink, application_id)
    _STREAMS.append(rec)
    web_port = _web_port()
    recording_url = f"rerun+http://{host}:{grpc_port}/proxy"
    url = f"http://{host}:{web_port}/?url={quote(recording_url, safe='')}"
    return WebView(url, recording_url, (web_port, grpc_port), "100%" if width is None else width, height, rec)


def _widget(scene, path: Path | None, width, height: int, application_id: str):
    problem = widget_problem()
    if problem is not None:
        raise InputError(f"show: rerun's notebook widget is not available: {problem}; or use backend='web'")
    from rerun.notebook import Viewer

    size = {"width": "auto" if width is None else width, "height": height}
    viewers: list[Any] = []

    def sink(rec, blueprint) -> None:
        viewers.append(Viewer(recording=rec, blueprint=blueprint, **size))

    _STREAMS.append(_stream(scene, path, sink, application_id))
    return viewers[0]
