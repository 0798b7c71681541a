"""The README's pictures of the viewer: a model or a sampled forecast at a forecast frame, rendered headlessly.

Trains the demo model (what ``mocap-gpdm demo`` does) unless ``--recording`` names an
existing ``.rrd``: a model recording (``train``, ``demo``, ``view MODEL``) or a sampled
forecast's (``predict --samples --rrd``). The layout is read from the recording's entities
(:func:`read_recording`: ``world/samples/...`` makes it a forecast's, ``world/forecast/...``
or ``world/reconstructed/...`` a model's). Then it starts a headless native viewer on a
free port,

    rerun --headless --renderer vulkan --window-size 3200x1800 --port PORT

with its settings, catalog and cache in a temporary folder (your own viewer settings are
not touched), and drives it with :class:`rerun.Viewer`: the notification toasts off (the
viewer setting ``show_notification_toasts``, rerun-io/rerun#12354), the UI zoomed to 2 (a
1600x900 layout rendered at twice the resolution, then downsampled), and the time cursor
on ``--frame`` (default: the middle of the model's forecast, of ``world/forecast/joints``,
or of the predicted frames, ``world/predicted/joints``; a model's training frames show its
reconstruction). The top bar stays as the viewer draws it (without a GPU it shows a
"Software rasterizer" badge, in a container a "Docker" one). It checks that every panel of the layout is drawn, by pixels
of each panel's colours, and shoots again if not:

* a model (:func:`panels_drawn`): the grey observed skeleton, the orange forecast without
  the blue reconstruction (at a training frame the other way round), the latent
  trajectory, both error lines, the settings text;
* a sampled forecast (:func:`forecast_panels_drawn`): the orange forecast skeleton and the
  translucent blue band in the skeleton view (the left 3/5), the grey learned trajectory,
  the orange forecast and the blue samples in the latent view (the right 2/5), the blue and
  orange lines of both spread plots, the settings text.

Needs a Vulkan driver (without a GPU, Debian's software one: ``apt-get install
mesa-vulkan-drivers``) and Pillow (``pip install -e ".[plots]"``).

Run ``python scripts/make_screenshot.py`` (writes ``viewer.png`` here), or
``python scripts/make_screenshot.py --out docs/viewer.png`` for the README's picture of a
model; for the forecast's,

    mocap-gpdm demo --out runs/demo
    mocap-gpdm predict runs/demo/model.npz --from "$MOCAP_GPDM_DATA/asfamc/07_02.amc" --start 60 --frames 30 \\
        --samples 50 --rrd forecast.rrd
    python scripts/make_screenshot.py --recording forecast.rrd --out docs/forecast.png
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

_ZOOM_STEPS = 10  # the viewer's "zoom in" command adds 0.1 to the UI zoom: 1.0 -> 2.0


#: The entity whose ``frame`` values are the forecast, per layout.
FORECAST_ENTITY = {"model": "/world/forecast/joints", "forecast": "/world/predicted/joints"}


def read_recording(recording: Path) -> tuple[str, list[int]]:
    """The layout of a recording and the ``frame`` values of its forecast skeleton.

    The layout: ``"forecast"`` for a sampled forecast (``predict --samples --rrd``: entities
    under ``/world/samples``), ``"model"`` for a trained model (``/world/forecast`` or
    ``/world/reconstructed``), ``"clip"`` otherwise. The frames are those of
    :data:`FORECAST_ENTITY` of that layout (none for a clip).
    """
    from rerun.chunk import RrdReader

    entities: set[str] = set()
    frames: dict[str, set[int]] = {e: set() for e in FORECAST_ENTITY.values()}
    for chunk in RrdReader(str(recording)).stream().to_chunks():
        entity = str(chunk.entity_path)
        entities.add(entity)
        if entity in frames:
            batch = chunk.to_record_batch()
            if "frame" in batch.schema.names:
                frames[entity].update(int(f) for f in batch.column("frame").to_pylist() if f is not None)
    if any(e.startswith("/world/samples/") for e in entities):
        layout = "forecast"
    elif any(e.startswith(("/world/forecast/", "/world/reconstructed/")) for e in entities):
        layout = "model"
    else:
        return "clip", []
    return layout, sorted(frames[FORECAST_ENTITY[layout]])


def forecast_frames(recording: Path) -> list[int]:
    """The ``frame`` values of the forecast skeleton of a recording (see :func:`read_recording`)."""
    return read_recording(recording)[1]


def _masks(img: np.ndarray) -> dict[str, np.ndarray]:
    """Pixel masks of the layouts' colours (:mod:`mocap_gpdm.presentation.scenes`) in ``img`` (RGB)."""
    img = img.astype(np.float64)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    flat = img.max(axis=2) - img.min(axis=2) < 30
    return {
        "grey": flat & (img.min(axis=2) > 150),  # skeleton, text
        "dim grey": flat & (img.min(axis=2) > 120),  # latent trajectory
        "blue": (b > 170) & (r < 130) & (g > 110) & (g < 200),  # reconstruction, spread lines
        "orange": (r > 200) & (g > 100) & (g < 190) & (b < 90),  # forecast
        # the translucent band over the dark background, the samples' latent lines
        "dark blue": (b > 60) & (b - r > 25) & (b - g > 5) & (b > 1.2 * r),
    }


def panels_drawn(img: np.ndarray, at_forecast: bool = True) -> dict[str, bool]:
    """Which panels of the model layout (:mod:`mocap_gpdm.viz.blueprint`) are drawn.

    ``img``: RGB, shape (height, width, 3), of the whole viewer. The layout: three 3-D views
    over the top 2/3 (observed, model, latent), below them the error plot, the objective
    and the settings. ``at_forecast``: the time cursor is on a forecast frame (the model
    view shows the orange forecast alone), else on a training frame (the blue
    reconstruction alone).
    """
    h, w, _ = img.shape
    m = _masks(img)
    grey, dim_grey, blue, orange = m["grey"], m["dim grey"], m["blue"], m["orange"]
    top, bottom = slice(int(0.08 * h), int(0.72 * h)), slice(int(0.78 * h), int(0.95 * h))
    left, middle, right = slice(0, w // 3), slice(w // 3, 2 * w // 3), slice(2 * w // 3, w)
    if at_forecast:
        shown, hidden = ("forecast skeleton (orange)", orange), ("no reconstruction beside the forecast (blue)", blue)
    else:
        shown, hidden = (
            ("reconstructed skeleton (blue)", blue),
            ("no forecast beside the reconstruction (orange)", orange),
        )
    return {
        "observed skeleton (grey)": grey[top, left].mean() > 0.002,
        shown[0]: shown[1][top, middle].mean() > 0.002,
        hidden[0]: hidden[1][top, middle].mean() < 0.0002,
        "latent trajectory (grey) and prediction (orange)": dim_grey[top, right].mean() > 0.0005
        and orange[top, right].mean() > 0.0005,
        "error plot (blue and orange lines)": blue[bottom, left].mean() > 0.0003
        and orange[bottom, left].mean() > 0.0003,
        "settings text": grey[bottom, right].mean() > 0.002,
    }


def forecast_panels_drawn(img: np.ndarray) -> dict[str, bool]:
    """Which panels of the sampled forecast's layout (:func:`~mocap_gpdm.viz.blueprint.forecast_blueprint`) are drawn.

    ``img``: RGB, shape (height, width, 3), of the whole viewer. The layout: the skeleton
    view over the left 3/5 of the top 2/3 and the latent view over the right 2/5, below
    them the joint and the latent spread plots (2/7 of the width each) and the settings.
    """
    h, w, _ = img.shape
    m = _masks(img)
    blue, dark_blue, orange = m["blue"], m["dark blue"], m["orange"]
    top, bottom = slice(int(0.08 * h), int(0.72 * h)), slice(int(0.78 * h), int(0.95 * h))
    left, right = slice(0, 3 * w // 5), slice(3 * w // 5, w)
    joints, latent, text = slice(0, 2 * w // 7), slice(2 * w // 7, 4 * w // 7), slice(4 * w // 7, w)
    trajectory = m["dim grey"][top, right].mean()
    return {
        # little of the forecast shows where a long forecast's capped band covers it
        "forecast skeleton (orange)": orange[top, left].mean() > 0.0003,
        "2σ band (translucent blue)": dark_blue[top, left].mean() > 0.002,
        "latent view: learned trajectory (grey), forecast (orange), samples (blue)": trajectory > 0.005
        and orange[top, right].mean() > 0.001
        and dark_blue[top, right].mean() > 0.002,
        "joint 2σ plot (blue and orange lines)": blue[bottom, joints].mean() > 0.0003
        and orange[bottom, joints].mean() > 0.0003,
        "latent 2σ plot (blue and orange lines)": blue[bottom, latent].mean() > 0.0003
        and orange[bottom, latent].mean() > 0.0003,
        "settings text": m["grey"][bottom, text].mean() > 0.002,
    }


#: The panel check of each layout of :func:`read_recording`.
PANEL_CHECKS = {"model": panels_drawn, "forecast": forecast_panels_drawn}


def save_small(img, out: Path, width: int) -> None:
    """Save ``img`` (PIL) at ``width`` pixels with a 256-colour palette."""
    from PIL import Image

    img = img.convert("RGB").resize((width, round(img.height * width / img.width)), Image.LANCZOS)
    img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def headless_viewer(rerun: str, size: tuple[int, int], home: Path, timeout: float = 60.0):
    """A headless native viewer with its settings under ``home``, as a connected :class:`rerun.Viewer`."""
    import rerun as rr

    port = _free_port()
    env = dict(os.environ)
    env.update({k: str(home) for k in ("XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_CACHE_HOME", "XDG_STATE_HOME")})
    cmd = [rerun, "--headless", "--renderer", "vulkan", "--window-size", f"{size[0]}x{size[1]}", "--port", str(port),
           "--hide-welcome-screen"]  # fmt: skip
    log = (home / "viewer.log").open("w")
    # a session of its own: the rerun command is a launcher whose viewer is a child process, and
    # stopping the launcher alone left the viewer running; the whole group is stopped below
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"the headless viewer exited with {proc.returncode}:\n{_tail(home / 'viewer.log')}")
            try:
                viewer = rr.Viewer.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                viewer.get_settings()
                break
            except Exception:  # not listening yet
                if time.monotonic() > deadline:
                    raise RuntimeError(
                        f"no headless viewer after {timeout:g} s:\n{_tail(home / 'viewer.log')}"
                    ) from None
                time.sleep(0.25)
        yield viewer
    finally:
        _stop_group(proc)
        log.close()


def _stop_group(proc: subprocess.Popen) -> None:
    """SIGTERM to the viewer's process group, SIGKILL after 10 s."""
    import signal

    for sig in (signal.SIGTERM, signal.SIGKILL):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            continue
        # the launcher is gone; give its viewer the same moment, then make sure
        time.sleep(0.5)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        return


def _tail(path: Path, n: int = 2000) -> str:
    return path.read_text(errors="replace")[-n:] if path.exists() else ""


def _demo_recording(out: Path) -> Path:
    """Train the demo model into ``out`` (its console messages are not passed on) and return its recording."""
    from mocap_gpdm.cli import main as cli

    with contextlib.redirect_stdout(io.StringIO()):
        code = cli(["demo", "--out", str(out)])
    if code != 0:
        raise SystemExit(f"mocap-gpdm demo failed with exit code {code}")
    return out / "recording.rrd"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("viewer.png"), help="picture to write (default: ./viewer.png)")
    p.add_argument(
        "--recording", type=Path, help="a model or sampled forecast recording (default: train the demo model)"
    )
    p.add_argument("--keep-demo", type=Path, metavar="DIR", help="train the demo into DIR and keep it there")
    p.add_argument("--frame", type=int, help="time cursor (default: the middle of the forecast)")
    p.add_argument("--size", default="1600x900", help="layout size in points and picture size (default 1600x900)")
    p.add_argument("--tries", type=int, default=5)
    args = p.parse_args(argv)
    rerun = shutil.which("rerun")
    if rerun is None:
        p.error("the rerun command is not on PATH (pip install rerun-sdk)")
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        p.error(f"--size: expected WIDTHxHEIGHT, got {args.size!r}")
    if args.recording is not None and not args.recording.is_file():
        p.error(f"--recording: {args.recording}: no such file")
    from PIL import Image

    with tempfile.TemporaryDirectory(prefix="mocap_gpdm_screenshot_") as tmp:
        tmp = Path(tmp)
        recording = args.recording
        if recording is None:
            recording = _demo_recording(args.keep_demo or tmp / "demo")
            if args.keep_demo:
                print(f"demo model and recording in {args.keep_demo}")
        layout, frames = read_recording(recording)
        if layout not in PANEL_CHECKS:
            p.error(f"{recording}: neither a model nor a sampled forecast recording")
        if args.frame is None and not frames:
            p.error(f"{recording}: no forecast in this recording; give --frame")
        frame = args.frame if args.frame is not None else frames[len(frames) // 2]
        check = PANEL_CHECKS[layout]
        if frame < 0:
            p.error(f"--frame: expected a frame number >= 0, got {frame}")
        if frames and frame > frames[-1]:
            p.error(f"--frame {frame}: after the recording's last frame, {frames[-1]}")
        if frame not in frames:
            if layout != "model":
                span = f"frames {frames[0]}-{frames[-1]}" if frames else "no frames"
                p.error(f"--frame {frame}: a sampled forecast's recording is drawn at its forecast ({span})")
            check = functools.partial(panels_drawn, at_forecast=False)  # a training frame: the reconstruction
        (tmp / "viewer").mkdir()
        with headless_viewer(rerun, (2 * width, 2 * height), tmp / "viewer") as viewer:
            viewer.set_settings({"show_notification_toasts": False})
            for _ in range(_ZOOM_STEPS):
                viewer.run_command("ui.zoom_in_ui")
            viewer.open(str(recording.resolve()))
            viewer.set_time("frame", sequence=frame, play_state="paused")
            for attempt in range(1, args.tries + 1):
                time.sleep(1.0 + attempt)  # let the views load and settle
                img = Image.open(io.BytesIO(viewer.take_screenshot())).convert("RGB")
                drawn = check(np.asarray(img))
                if all(drawn.values()):
                    args.out.parent.mkdir(parents=True, exist_ok=True)
                    save_small(img, args.out, width)
                    print(f"wrote {args.out} ({layout} layout, frame {frame} of {recording.name}, attempt {attempt})")
                    return 0
                missing = ", ".join(k for k, ok in drawn.items() if not ok)
                print(f"attempt {attempt}: not drawn yet: {missing}", file=sys.stderr)
    failed = args.out.with_name(args.out.stem + ".incomplete.png")
    failed.parent.mkdir(parents=True, exist_ok=True)
    img.save(failed)
    print(f"no complete picture after {args.tries} attempts; the last one is {failed}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
