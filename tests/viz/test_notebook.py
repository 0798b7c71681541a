"""``viz.show``: a recording in a notebook, through rerun's bundled web viewer or its notebook widget.

No browser runs here: the web path is checked piece by piece as a browser would use it (the
page and its Wasm over HTTP, the cross-origin preflight of the page's gRPC-web requests,
and the served recording as a rerun viewer receives it, with ``rerun URL --save``); the
widget path runs rerun's own :class:`rerun.notebook.Viewer` with a stand-in for the
JavaScript widget that keeps the bytes it would send to the browser.
"""

from __future__ import annotations

import http.client
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest

from mocap_gpdm.errors import InputError
from mocap_gpdm.io import load_clip, sample_clip_path
from mocap_gpdm.presentation import clip_scene
from mocap_gpdm.viz import WebView, show, write_recording
from mocap_gpdm.viz import notebook as nb
from tests.viz.conftest import read_rows

SAMPLE = sample_clip_path()
# what a viewer saves from a live stream has no footer, and rerun's reader says so
pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")


@pytest.fixture(scope="module")
def clip():
    return load_clip(SAMPLE)


@pytest.fixture(scope="module")
def sample_rrd(tmp_path_factory, clip) -> Path:
    return write_recording(tmp_path_factory.mktemp("rrd") / "clip.rrd", clip_scene(clip))


def _joint_frames(rrd: Path) -> dict[str, int]:
    """Rows with joint positions per ``.../joints`` entity."""
    return {
        entity: sum("Points3D:positions" in values for _, values in rows)
        for entity, rows in read_rows(rrd).items()
        if entity.endswith("/joints")
    }


def _received(rerun: str, url: str, out: Path, expect: int, timeout: float = 60.0) -> dict[str, int]:
    """What a rerun viewer connecting to ``url`` receives (``rerun URL --save``), once ``expect`` frames came."""
    # (the command listens for gRPC itself too: on a free port, not on rerun's default)
    command = [rerun, url, "--save", str(out), "--port", str(nb._free_port())]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + timeout
        frames: dict[str, int] = {}
        while time.monotonic() < deadline:
            time.sleep(0.5)
            if out.exists() and out.stat().st_size:
                try:
                    frames = _joint_frames(out)
                except Exception:  # a chunk still being written
                    continue
                if frames and max(frames.values()) >= expect:
                    return frames
        proc.kill()
        raise AssertionError(f"after {timeout:g} s the viewer had {frames} from {url}: {proc.communicate()[1][-2000:]}")
    finally:
        proc.kill()
        proc.wait(10)


@pytest.fixture
def web_view(clip):
    view = show(clip_scene(clip), backend="web", height=480)
    yield view
    view.close()


def test_web_view_is_an_iframe_of_the_bundled_viewer_page(web_view):
    assert isinstance(web_view, WebView)
    web_port, grpc_port = web_view.ports
    assert web_view.recording_url == f"rerun+http://localhost:{grpc_port}/proxy"
    assert web_view.url == f"http://localhost:{web_port}/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A{grpc_port}%2Fproxy"
    frame = web_view._repr_html_()
    assert frame.startswith("<iframe ") and 'src="http://localhost:' in frame and "height: 480px" in frame
    assert "width: 100%" in frame and web_view.url in str(web_view)
    page = urllib.request.urlopen(web_view.url, timeout=30).read().decode()
    assert "re_viewer.js" in page
    wasm = urllib.request.urlopen(f"http://localhost:{web_port}/re_viewer_bg.wasm", timeout=60).read()
    assert wasm[:4] == b"\0asm" and len(wasm) > 1_000_000


def test_the_page_may_call_the_recordings_server_across_origins(web_view):
    """The page (one port) reads the recording by gRPC-web from another port: the CORS preflight must pass."""
    web_port, grpc_port = web_view.ports
    origin = f"http://localhost:{web_port}"
    conn = http.client.HTTPConnection("127.0.0.1", grpc_port, timeout=30)
    conn.request("OPTIONS", "/rerun.sdk_comms.v1alpha1.MessageProxyService/ReadMessages", headers={
        "Origin": origin, "Access-Control-Request-Method": "POST",
        "Access-Control-Request-Headers": "content-type,x-grpc-web,x-user-agent"})  # fmt: skip
    response = conn.getresponse()
    assert response.status == 200
    assert response.getheader("access-control-allow-origin") == origin


def test_the_served_recording_holds_every_frame_and_the_layout(web_view, clip, rerun_command, tmp_path):
    out = tmp_path / "received.rrd"
    frames = _received(rerun_command, web_view.recording_url, out, clip.n_frames)
    assert frames == {f"/world/{clip_scene(clip).name}/joints": clip.n_frames}
    from rerun.chunk import RrdReader

    assert RrdReader(str(out)).blueprints(), "the scene's layout was not sent"


def test_a_recording_file_is_served_as_one_recording(sample_rrd, clip, rerun_command, tmp_path):
    from rerun.chunk import RrdReader

    view = show(str(sample_rrd), backend="web")
    try:
        out = tmp_path / "received.rrd"
        _received(rerun_command, view.recording_url, out, clip.n_frames)
        ids = {str(r.recording_id) for r in RrdReader(str(out)).recordings()}
        assert ids == {str(RrdReader(str(sample_rrd)).recordings()[0].recording_id)}
    finally:
        view.close()


def test_clips_clip_files_and_anything_with_a_scene_method_are_shown_as_scenes(clip, monkeypatch):
    logged = []
    monkeypatch.setattr(nb, "_web", lambda scene, path, *args: logged.append((scene, path)))

    class Result:  # what a TrainingResult offers
        def scene(self):
            return clip_scene(clip)

    show(SAMPLE, backend="web")
    show(clip, backend="web")
    show(Result(), backend="web")
    assert [(s.name, p) for s, p in logged] == [(clip_scene(clip).name, None)] * 3


@pytest.mark.parametrize(
    ("source", "backend", "message"),
    [
        ("walk.bvh", "auto", "walk.bvh: no such file"),
        (SAMPLE, "browser", "backend must be one of auto, widget, web, got 'browser'"),
        (SAMPLE, "web:height=0", "height must be a positive number of pixels, got 0"),
        (SAMPLE, "web:width=-5", "width must be a positive number of pixels, got -5"),
        (3, "auto", "expected a clip, a scene (mocap_gpdm.presentation), a training result or a file path, got int"),
    ],
)
def test_bad_sources_and_backends_are_named(tmp_path, monkeypatch, source, backend, message):
    monkeypatch.chdir(tmp_path)
    backend, _, size = backend.partition(":")
    kwargs = {k: int(v) for k, v in (size.split("="),)} if size else {}
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        show(source, backend=backend, **kwargs)


def test_files_it_does_not_show_are_named_with_what_it_shows(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(InputError, match=r"notes.txt: not a file it shows; give a clip \(.bvh, .amc, .c3d\)"):
        show(text)
    model = tmp_path / "model.npz"
    model.write_bytes(b"PK")
    with pytest.raises(InputError, match=r"model.npz: for a model file, show\(result_from_model_file\(path\)\)"):
        show(model)
    damaged = tmp_path / "walk.rrd"
    damaged.write_bytes(b"not a recording")
    with pytest.raises(InputError, match="walk.rrd: not a rerun recording"):
        show(damaged, backend="web")


def test_the_widget_needs_a_rerun_notebook_of_rerun_s_version(monkeypatch):
    import rerun as rr

    def version(name):
        raise nb.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(nb.metadata, "version", version)
    assert nb.widget_problem().startswith("rerun-notebook is not installed")
    missing = f"widget is not available: rerun-notebook is not installed .*{rr.__version__}"
    with pytest.raises(InputError, match=missing):
        show(SAMPLE, backend="widget")
    monkeypatch.setattr(nb.metadata, "version", lambda name: "0.41.0")
    v = rr.__version__
    expected = f"rerun-notebook 0.41.0 does not match rerun-sdk {v} (pip install rerun-notebook=={v})"
    assert nb.widget_problem() == expected
    seen = []
    monkeypatch.setattr(nb, "_web", lambda *args: seen.append("web"))
    show(SAMPLE)  # auto: the web viewer
    assert seen == ["web"]


class _Widget:
    """Stands in for ``rerun_notebook.Viewer`` (the JavaScript widget): keeps what it would send."""

    def __init__(self, **kwargs):
        self.kwargs, self.sent = kwargs, []

    def _on_raw_event(self, callback):
        pass

    def set_credentials(self, *args):
        pass

    def send_rrd(self, data: bytes):
        self.sent.append(bytes(data))


def test_the_widget_gets_the_whole_recording_through_rerun_s_viewer(monkeypatch, clip, tmp_path):
    import rerun.notebook as rn
    from rerun.chunk import RrdReader

    for name, value in (("HAS_NOTEBOOK", True), ("_Viewer", _Widget), ("_ErrorWidget", object),
                        ("_HTML", lambda value: None)):  # fmt: skip
        monkeypatch.setattr(rn, name, value, raising=False)
    monkeypatch.setattr(nb, "widget_problem", lambda: None)
    JOINTS = f"/world/{clip_scene(clip).name}/joints"
    viewer = show(SAMPLE, height=400)  # auto: the widget
    assert isinstance(viewer, rn.Viewer)
    widget = viewer._viewer
    assert widget.kwargs["height"] == 400 and widget.kwargs["width"] == "auto"
    deadline = time.monotonic() + 30
    frames: dict[str, int] = {}
    layouts = 0
    while time.monotonic() < deadline and frames.get(JOINTS) != clip.n_frames:
        time.sleep(0.2)
        frames, layouts = {}, 0
        for i, piece in enumerate(list(widget.sent)):  # each call sends a whole .rrd stream of its own
            out = tmp_path / f"sent_{i}.rrd"
            out.write_bytes(piece)
            layouts += len(RrdReader(str(out)).blueprints())
            if not RrdReader(str(out)).recordings():  # the layout's own store
                continue
            for entity, n in _joint_frames(out).items():
                frames[entity] = frames.get(entity, 0) + n
    assert frames == {JOINTS: clip.n_frames}, f"{len(widget.sent)} pieces sent"
    assert layouts, "the scene's layout was not sent"


EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "notebook.ipynb"


def test_the_example_notebook_shows_the_clip_and_the_model_in_a_jupyter_kernel(rerun_command, tmp_path):
    """``examples/notebook.ipynb``, run by a real kernel: each ``show`` cell's output is the viewer's frame,
    whose page loads and whose recording a viewer receives while the kernel runs."""
    import html
    import re
    from urllib.parse import parse_qs, urlparse

    nbformat = pytest.importorskip("nbformat")
    from nbclient import NotebookClient

    notebook = nbformat.read(EXAMPLE, as_version=4)
    client = NotebookClient(
        notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    with client.setup_kernel():
        for index, cell in enumerate(notebook.cells):
            client.execute_cell(cell, index)
        frames = [
            html.unescape(re.search(r'<iframe src="([^"]+)"', out["data"]["text/html"]).group(1))
            for cell in notebook.cells if cell.cell_type == "code"
            for out in cell.outputs if out.get("output_type") == "execute_result"
        ]  # fmt: skip
        assert len(frames) == 2, [c.outputs for c in notebook.cells if c.cell_type == "code"]
        for url in frames:
            assert "re_viewer.js" in urllib.request.urlopen(url, timeout=30).read().decode()
        model_url = parse_qs(urlparse(frames[1]).query)["url"][0]
        received = _received(rerun_command, model_url, tmp_path / "model.rrd", 100)
    assert {"/world/observed/joints", "/world/reconstructed/joints", "/world/forecast/joints"} <= set(received)
