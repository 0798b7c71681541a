"""The table of formats: load_clip and convert read their suffixes, readers and writers from it."""

from __future__ import annotations

import numpy as np
import pytest

import mocap_gpdm.convert as convert
import mocap_gpdm.io as mio
from mocap_gpdm.io.formats import CLIP_FORMATS, SUPPORTED_SUFFIXES, clip_format


def test_the_lists_come_from_the_table():
    assert SUPPORTED_SUFFIXES == mio.SUPPORTED_SUFFIXES == (".bvh", ".amc", ".c3d", ".mcap", ".parquet")
    assert convert.INPUT_SUFFIXES == (".bvh", ".amc", ".c3d", ".mcap")  # a dataset's index is a .parquet too
    assert convert.FORMATS == ("mcap", "rrd", "bvh", "npz", "parquet")
    assert [f.name for f in convert.TARGETS] == list(convert.FORMATS)
    for target in convert.TARGETS:
        assert callable(target.write) and target.suffix == f".{target.name}"
    assert {f.name for f in CLIP_FORMATS if f.write is not None} <= set(convert.FORMATS)


def test_suffixes_are_unique_lower_case_and_found_in_any_case():
    suffixes = [f.suffix for f in CLIP_FORMATS]
    assert len(set(suffixes)) == len(suffixes) and all(s == s.lower() and s.startswith(".") for s in suffixes)
    assert clip_format(".BVH") is clip_format(".bvh") is CLIP_FORMATS[0]
    assert clip_format(".fbx") is None and clip_format("") is None


def test_every_format_either_reads_or_says_why_not():
    for f in CLIP_FORMATS:
        assert (f.read is not None) != bool(f.refusal), f.name
        assert f.convert_input <= (f.read is not None), f.name  # convert reads its inputs with load_clip


@pytest.mark.parametrize("name", [f.name for f in CLIP_FORMATS if f.write is not None])
def test_each_writer_round_trips_through_load_clip(name, tmp_path):
    fmt = next(f for f in CLIP_FORMATS if f.name == name)
    clip = mio.load_clip(mio.sample_clip_path()).subsample(40)
    path = tmp_path / f"walk{fmt.suffix}"
    fmt.write(clip, path)
    back = mio.load_clip(path)
    assert back.skeleton.joint_names == clip.skeleton.joint_names
    np.testing.assert_allclose(back.values, clip.values, atol=1e-12)
