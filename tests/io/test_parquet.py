"""Parquet clip tables and datasets: exact round trips of every real clip, the fixed columns, the
dataset view and index, and damaged tables refused."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from mocap_gpdm.io import (
    MocapFormatError,
    demo_clip_path,
    load_clip,
    read_dataset,
    read_index,
    read_parquet,
    save_parquet,
    write_index,
)
from mocap_gpdm.io.parquet import METADATA_KEY, channel_column_names, index_row
from mocap_gpdm.kinematics import joint_positions
from tests.io.clips import assert_same_clip, real_clips


@pytest.fixture(scope="module")
def walk():
    return load_clip(demo_clip_path())


def test_round_trip_of_every_real_clip_is_exact(mocap_data, tmp_path):
    for path, clip in real_clips(mocap_data):
        back = load_clip(save_parquet(clip, tmp_path / f"{path.stem}.parquet"))
        assert_same_clip(clip, back)
        assert np.array_equal(clip.values, back.values, equal_nan=True), path  # bit for bit, not just close
        assert back.source == str(tmp_path / f"{path.stem}.parquet")


def test_the_table_has_the_fixed_columns_and_positions_in_metres(walk, tmp_path):
    path = save_parquet(walk, tmp_path / "walk.parquet", name="cmu/07_01", first_frame=5)
    table = pq.read_table(path)
    sk = walk.skeleton
    expected = ["clip", "frame", "time", *channel_column_names(sk)]
    expected += [f"{j}.{a}" for j in sk.joint_names for a in "xyz"]
    assert table.column_names == expected
    assert table.column("clip").to_pylist() == ["cmu/07_01"] * walk.n_frames
    assert table.schema.field("frame").type == pa.int64()
    np.testing.assert_array_equal(table.column("frame").to_numpy(), np.arange(walk.n_frames))
    np.testing.assert_allclose(table.column("time").to_numpy(), np.arange(walk.n_frames) * walk.frame_time)
    np.testing.assert_array_equal(table.column("lfemur.Xrotation").to_numpy(),
                                  walk.values[:, sk.channel_starts[sk.joint_index("lfemur")]])  # fmt: skip
    P = joint_positions(walk) * sk.metres_per_unit
    j = sk.joint_index("rtoes")
    got = np.stack([table.column(f"rtoes.{a}").to_numpy() for a in "xyz"], axis=1)
    np.testing.assert_array_equal(got, P[:, j])
    meta = json.loads(table.schema.metadata[METADATA_KEY])
    assert (meta["n_frames"], meta["first_frame"], float(meta["frame_time"])) == (walk.n_frames, 5, walk.frame_time)


def test_a_dataset_reads_clips_of_two_skeletons_as_one_table(walk, mocap_data, tmp_path):
    (tmp_path / "clips" / "cmu").mkdir(parents=True)
    save_parquet(walk, tmp_path / "clips" / "cmu" / "07_01.parquet", name="cmu/07_01")
    gait = load_clip(mocap_data / "c3d" / "Eb015pr.c3d")
    save_parquet(gait, tmp_path / "clips" / "gait.parquet")
    index = read_index(write_index(tmp_path).parent).to_pydict()
    assert index["clip"] == ["cmu/07_01", "Eb015pr"] and index["path"] == ["clips/cmu/07_01.parquet",
                                                                             "clips/gait.parquet"]  # fmt: skip
    assert index["n_frames"] == [walk.n_frames, gait.n_frames] and index["markers"] == [False, True]
    dataset = read_dataset(tmp_path)
    assert dataset.count_rows() == walk.n_frames + gait.n_frames
    table = dataset.to_table(columns=["clip", "frame", "lfemur.Xrotation", "RFT1.Xposition"])
    clip = np.array(table.column("clip").to_pylist())
    femur = table.column("lfemur.Xrotation").to_numpy(zero_copy_only=False)
    assert np.isnan(femur[clip == "Eb015pr"].astype(float)).all()  # a column the gait trial has not: null
    np.testing.assert_array_equal(femur[clip == "cmu/07_01"].astype(float), walk.values[:, 6])
    one = dataset.to_table(filter=pc.field("clip") == "Eb015pr")
    assert one.num_rows == gait.n_frames


def test_index_rows_kept_at_writing_give_the_index_read_from_the_tables(walk, mocap_data, tmp_path):
    gait = load_clip(mocap_data / "c3d" / "Eb015pr.c3d")
    (tmp_path / "clips" / "cmu").mkdir(parents=True)
    save_parquet(walk, tmp_path / "clips" / "cmu" / "07_01.parquet", name="cmu/07_01")
    save_parquet(gait, tmp_path / "clips" / "gait.parquet", name="gait", first_frame=3)
    read = write_index(tmp_path).read_bytes()
    known = {"clips/cmu/07_01.parquet": index_row(walk, "cmu/07_01"), "clips/gait.parquet": index_row(gait, "gait", 3)}
    assert write_index(tmp_path, known=known).read_bytes() == read
    assert write_index(tmp_path, known={"clips/gait.parquet": known["clips/gait.parquet"]}).read_bytes() == read


def test_a_folder_without_tables_is_not_a_dataset(tmp_path):
    with pytest.raises(MocapFormatError, match="no clips/ folder"):
        read_dataset(tmp_path)
    (tmp_path / "clips").mkdir()
    with pytest.raises(MocapFormatError, match="no clip tables"):
        read_dataset(tmp_path)
    with pytest.raises(MocapFormatError, match="no index.parquet"):
        read_index(tmp_path)


def _rewrite(path, table, meta=None):
    if meta is not None:
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(meta).encode()})
    pq.write_table(table, path)
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t, m: (t, {**m, "n_frames": 3}), "the metadata says 3 frames, the table has"),
        (lambda t, m: (t, {**m, "format": "other"}), "is not a mocap_gpdm.clip.parquet record"),
        (lambda t, m: (t, {**m, "version": 9}), "version 9"),
        (lambda t, m: (t, {**m, "frame_time": "1e300"}), r"frame time in \(0, 60\] seconds"),
        (lambda t, m: (t, {**m, "skeleton": "{}"}), "the skeleton metadata has keys"),
        (lambda t, m: (t.drop_columns(["lfemur.Xrotation"]), m), "no column 'lfemur.Xrotation'"),
        (lambda t, m: (t.set_column(t.column_names.index("lfemur.Xrotation"), "lfemur.Xrotation",
                                    t.column("lfemur.Xrotation").cast(pa.float32())), m), "holds float, not float64"),
        (lambda t, m: (t.take(np.r_[1, 0, 2 : t.num_rows]), m), "the frame column is not 0, 1, 2"),
        (lambda t, m: (t.replace_schema_metadata(None), None), "without 'mocap_gpdm.clip' metadata"),
    ],
)  # fmt: skip
def test_damaged_tables_are_refused(walk, tmp_path, change, message):
    path = save_parquet(walk, tmp_path / "walk.parquet")
    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[METADATA_KEY])
    table, meta = change(table, meta)
    _rewrite(path, table, meta)
    with pytest.raises(MocapFormatError, match=message):
        read_parquet(path)


def test_a_file_that_is_not_parquet_is_refused(tmp_path):
    path = tmp_path / "x.parquet"
    path.write_bytes(b"PAR1 not really")
    with pytest.raises(MocapFormatError, match=r"x.parquet: not a readable Parquet file"):
        load_clip(path)
