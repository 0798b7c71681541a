"""The real clips of the shared data, and what a round trip must keep of a clip (shared by the writers' tests)."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from mocap_gpdm.core import Clip, skeleton_to_dict
from mocap_gpdm.io import load_clip


def real_clips(folder: Path, at_least: int = 10) -> Iterator[tuple[Path, Clip]]:
    """Every BVH, AMC and C3D file below ``folder`` with its clip (the malformed C3D files' warnings muted)."""
    files = sorted(p for p in folder.rglob("*") if p.suffix.lower() in (".bvh", ".amc", ".c3d"))
    assert len(files) >= at_least
    for path in files:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the deliberately malformed C3D files warn
            yield path, load_clip(path)


def assert_same_clip(a: Clip, b: Clip) -> None:
    """Values (to 1e-6, NaN where NaN), frame time and every skeleton field equal."""
    np.testing.assert_allclose(a.values, b.values, rtol=0, atol=1e-6, equal_nan=True)
    assert np.array_equal(np.isnan(a.values), np.isnan(b.values))
    assert a.frame_time == b.frame_time
    da, db = skeleton_to_dict(a.skeleton), skeleton_to_dict(b.skeleton)
    for key, value in da.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(value, db[key])
        else:
            assert value == db[key], key


def mcap_through_rerun(rerun_command: str, clip: Clip, folder: Path) -> list:
    """The chunks of the recording that ``rerun mcap convert`` (rerun's own MCAP loader) makes of ``clip``'s MCAP."""
    import subprocess

    from rerun.chunk import RrdReader

    from mocap_gpdm.io import save_mcap

    path = save_mcap(clip, folder / "walk.mcap")
    rrd = folder / "walk.rrd"
    cmd = [rerun_command, "mcap", "convert", str(path), "--application-id", "mocap_gpdm", "-o", str(rrd)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return list(RrdReader(str(rrd)).stream().to_chunks())
