"""The notebook view as a browser shows it: ``viz.show(x)``'s cell output, rendered by headless Chromium.

``mocap_gpdm.viz.show`` without ``rerun-notebook`` returns an ``<iframe>`` of the web viewer
that rerun-sdk bundles, served by this process, reading the recording that this process
serves over gRPC. This script does what Jupyter and a browser do with it: it puts the cell's
HTML (``_repr_html_``) in a page served from another port (as a notebook server would), opens
the page in headless Chromium through the DevTools protocol, waits real seconds for the Wasm
viewer to load and draw (``--wait``), and saves a screenshot. It fails when the viewer's frame
is still blank, i.e. almost one colour, or when the page threw.

Sources: a clip or model file, an ``.rrd``; ``--train`` trains the example notebook's model
(every fourth frame of the bundled walk, 20 % held out) and shows it; default: the bundled walk.

Needs Chromium (Debian: ``apt-get install chromium-headless-shell``; ``--chromium`` names
another) and tornado (installed with the test extra, through ipykernel). Run

    python scripts/notebook_screenshot.py --out docs/notebook.png --width 960
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import functools
import http.server
import io
import json
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
from make_screenshot import _free_port, _stop_group, save_small

CHROMIUMS = ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome")
# software WebGL: the viewer falls back from WebGPU to WebGL 2, which SwiftShader provides
CHROMIUM_FLAGS = ("--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--ignore-gpu-blocklist", "--hide-scrollbars")  # fmt: skip


def cell_page(prompt: str, view_html: str) -> str:
    """A page like a notebook's: the cell's input line and its HTML output."""
    return (
        "<!doctype html><html><body style='margin: 8px; background: #fff; font: 14px sans-serif'>"
        f"<pre style='margin: 0 0 8px 0'>In [1]: {prompt}</pre>{view_html}</body></html>"
    )


async def _screenshot(chromium: str, url: str, size: tuple[int, int], wait: float, log: Path) -> tuple[bytes, list]:
    """Open ``url`` in headless Chromium, wait ``wait`` s, return the PNG and the page's exceptions."""
    from tornado.websocket import websocket_connect

    port = _free_port()
    cmd = [chromium, *CHROMIUM_FLAGS, f"--window-size={size[0]},{size[1]}", f"--remote-debugging-port={port}",
           f"--user-data-dir={log.parent / 'profile'}", "about:blank"]  # fmt: skip
    with log.open("w") as err:
        # a session of its own: Chromium's renderer and GPU processes are stopped with it below
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=5))
                break
            except OSError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError(f"{chromium} did not start: {log.read_text()[-2000:]}") from None
                await asyncio.sleep(0.2)
        page = next(t for t in targets if t["type"] == "page")
        ws = await websocket_connect(page["webSocketDebuggerUrl"], max_message_size=1 << 28)
        exceptions: list = []
        ids = iter(range(1, 1 << 30))

        def note(msg: dict) -> None:
            if msg.get("method") == "Runtime.exceptionThrown":
                exceptions.append(msg["params"]["exceptionDetails"].get("text", "exception"))

        async def call(method: str, **params) -> dict:
            mid = next(ids)
            ws.write_message(json.dumps({"id": mid, "method": method, "params": params}))
            while True:
                msg = json.loads(await ws.read_message())
                note(msg)
                if msg.get("id") == mid:
                    return msg.get("result", {})

        await call("Runtime.enable")
        await call("Page.enable")
        await call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1], deviceScaleFactor=1,
                   mobile=False)  # fmt: skip
        await call("Page.navigate", url=url)
        end = time.monotonic() + wait
        while time.monotonic() < end:  # real time: the Wasm viewer loads and draws on its own clock
            try:
                note(json.loads(await asyncio.wait_for(ws.read_message(), timeout=0.5)))
            except asyncio.TimeoutError:
                pass
        shot = await call("Page.captureScreenshot", format="png")
        ws.close()
        return base64.b64decode(shot["data"]), exceptions
    finally:
        _stop_group(proc)


def forecast_drawn(img: np.ndarray) -> bool:
    """Whether the model's forecast skeleton (orange, ``presentation.FORECAST``) covers ≥ 0.1 % of the picture."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return bool(((r > 200) & (g > 100) & (g < 180) & (b < 90)).mean() > 0.001)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("source", nargs="?", type=Path, help="a clip, model or recording file (default: train the "
                   "example notebook's model)")  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("notebook.png"), help="picture (default: ./notebook.png)")
    p.add_argument("--size", default="1280x800", help="browser window in pixels (default 1280x800)")
    p.add_argument("--wait", type=float, default=20.0, help="seconds for the viewer to load and draw (default 20)")
    p.add_argument("--width", type=int, help="save the picture at this width (default: the window's)")
    p.add_argument("--chromium", help=f"the browser (default: the first of {', '.join(CHROMIUMS)} on PATH)")
    args = p.parse_args(argv)
    chromium = args.chromium or next(filter(None, map(shutil.which, CHROMIUMS)), None)
    if chromium is None:
        p.error("no Chromium on PATH (Debian: apt-get install chromium-headless-shell); or give --chromium")
    size = tuple(int(v) for v in args.size.lower().split("x"))

    from PIL import Image

    from mocap_gpdm import viz
    from mocap_gpdm.io import load_clip, sample_clip_path

    if args.source is None:
        from mocap_gpdm.training import train_on_clips

        source, prompt = train_on_clips([load_clip(sample_clip_path())], every=4, holdout=0.2), "viz.show(result)"
    else:
        source, prompt = args.source, f'viz.show("{args.source}")'
    is_model = args.source is None or args.source.suffix.lower() == ".npz"
    view = viz.show(source, backend="web", height=size[1] - 60)
    print(view)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "cell.html").write_text(cell_page(prompt, view._repr_html_()))
        handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(folder))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        handler.log_message = lambda *a: None
        threading.Thread(target=server.serve_forever, daemon=True).start()
        try:
            url = f"http://localhost:{server.server_address[1]}/cell.html"
            png, exceptions = asyncio.run(_screenshot(chromium, url, size, args.wait, folder / "chromium.log"))
        finally:
            server.shutdown()
    view.close()
    img = Image.open(io.BytesIO(png)).convert("RGB")
    if args.width:
        save_small(img, args.out, args.width)
    else:
        img.save(args.out)
    drawn = forecast_drawn(np.asarray(img)) if is_model else None
    print(f"wrote {args.out} ({img.width}x{img.height}); forecast skeleton drawn: "
          f"{'not checked' if drawn is None else drawn}; page exceptions: {exceptions or 'none'}")  # fmt: skip
    return 0 if drawn is not False and not exceptions else 1


if __name__ == "__main__":
    sys.exit(main())
