"""MCAP files: exact round trips of every real clip, what rerun reads from them, and bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm.io import MocapFormatError, load_clip, save_mcap
from mocap_gpdm.io._ros2 import _CdrReader
from mocap_gpdm.io.mcap import EPOCH_NS, FRAME_TOPIC, JOINTS_TOPIC
from mocap_gpdm.kinematics import joint_positions
from tests.io.clips import assert_same_clip, mcap_through_rerun, real_clips
from tests.io.fuzzing import write_raw_mcap

SAMPLE = Path(__file__).resolve().parents[2] / "data" / "sample_walk.bvh"


def test_round_trip_of_every_real_clip(mocap_data, tmp_path):
    for path, clip in real_clips(mocap_data):
        back = load_clip(save_mcap(clip, tmp_path / f"{path.stem}.mcap"))
        assert_same_clip(clip, back)


def test_joint_positions_in_metres_with_z_up(tmp_path):
    from mcap.reader import make_reader

    clip = load_clip(SAMPLE).subsample(10)
    path = save_mcap(clip, tmp_path / "walk.mcap")
    with open(path, "rb") as fh:
        messages = [m for _, _, m in make_reader(fh).iter_messages(topics=[JOINTS_TOPIC])]
    assert len(messages) == clip.n_frames
    xyz = joint_positions(clip) * clip.skeleton.metres_per_unit  # y up
    expected = np.stack([xyz[..., 0], -xyz[..., 2], xyz[..., 1]], axis=-1)
    data = messages[3].data
    # the point data is the uint8[] sequence right before the trailing is_dense byte
    n = clip.skeleton.n_joints
    points = np.frombuffer(data[-1 - 12 * n : -1], dtype="<f4").reshape(n, 3)
    np.testing.assert_allclose(points, expected[3], rtol=1e-6, atol=1e-6)
    assert messages[3].log_time == EPOCH_NS + round(3 * clip.frame_time * 1e9)  # 2000-01-01 UTC, not 1970
    with open(path, "rb") as fh:
        frames = [m for _, _, m in make_reader(fh).iter_messages(topics=[FRAME_TOPIC])]
    r = _CdrReader(frames[5].data)
    assert r.u32() == 5 and r.f64() == pytest.approx(5 * clip.frame_time)
    np.testing.assert_array_equal(r.f64_array(), clip.values[5])
    np.testing.assert_allclose(r.f64_array(), joint_positions(clip)[5, 0])  # root translation


def test_other_files_are_refused(tmp_path):
    from mcap.writer import Writer

    plain = tmp_path / "plain.mcap"
    with open(plain, "wb") as fh:
        w = Writer(fh)
        w.start()
        w.finish()
    with pytest.raises(MocapFormatError, match="plain.mcap: an MCAP file without 'mocap_gpdm.clip' metadata"):
        load_clip(plain)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(MocapFormatError, match="junk.mcap: not an MCAP file"):
        load_clip(junk)


def test_truncated_file_is_refused(tmp_path):
    path = save_mcap(load_clip(SAMPLE).subsample(20), tmp_path / "walk.mcap")
    path.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(MocapFormatError, match="walk.mcap"):
        load_clip(path)


def test_rerun_shows_the_joints_as_points(tmp_path, rerun_command):
    clip = load_clip(SAMPLE).subsample(8)
    rows, structs = 0, 0
    for chunk in mcap_through_rerun(rerun_command, clip, tmp_path):
        batch = chunk.to_record_batch()
        if str(chunk.entity_path) == JOINTS_TOPIC and "Points3D:positions" in batch.schema.names:
            column = batch.column("Points3D:positions").to_pylist()
            rows += sum(1 for r in column if r is not None and len(r) == clip.skeleton.n_joints)
        if "mocap_gpdm.msg.Frame:message" in batch.schema.names:
            structs += sum(1 for r in batch.column("mocap_gpdm.msg.Frame:message").to_pylist() if r is not None)
    assert rows == clip.n_frames and structs == clip.n_frames


def test_damaged_files_give_a_clear_error(tmp_path):
    """Seeded fuzz: flipped bytes and truncations either read (the damage missed the data) or raise
    MocapFormatError naming the file, never another exception."""
    clip = load_clip(SAMPLE).subsample(40)
    good = save_mcap(clip, tmp_path / "good.mcap").read_bytes()
    rng = np.random.default_rng(7)
    bad = tmp_path / "bad.mcap"
    for case in range(120):
        data = bytearray(good)
        if case % 3 == 0:
            data = data[: int(rng.integers(1, len(data)))]
        else:
            for i in rng.integers(0, len(data), size=int(rng.integers(1, 8))):
                data[i] = int(rng.integers(0, 256))
        bad.write_bytes(bytes(data))
        try:
            back = load_clip(bad)
        except MocapFormatError as exc:
            assert "bad.mcap" in str(exc)
        else:  # only a change that altered nothing may load (e.g. a byte set to its own value)
            assert_same_clip(back, load_clip(tmp_path / "good.mcap"))


# --------------------------------------------------------------------------- hostile files
def _write_raw(path: Path, metadata: dict[str, str], frames: list[bytes], **writer_options) -> Path:
    """An MCAP file with the given clip metadata and frame messages, written by the mcap library."""
    path.write_bytes(write_raw_mcap(metadata, frames, **writer_options))
    return path


def _metadata_and_frames(clip) -> tuple[dict[str, str], list[bytes]]:
    """What save_mcap writes for ``clip``: its metadata and frame messages, read back with the mcap library."""
    from mcap.reader import make_reader

    from mocap_gpdm.io.mcap import FORMAT

    tmp = Path(clip.source).with_suffix(".ref.mcap")
    save_mcap(clip, tmp)
    with open(tmp, "rb") as fh:
        reader = make_reader(fh)
        meta = next(m.metadata for m in reader.iter_metadata() if m.name == FORMAT)
        frames = [m.data for _, _, m in reader.iter_messages(topics=[FRAME_TOPIC])]
    return dict(meta), frames


@pytest.fixture
def small_clip(tmp_path):
    clip = load_clip(SAMPLE).subsample(60)
    return type(clip)(clip.skeleton, clip.values, clip.frame_time, str(tmp_path / "walk.bvh"))


def test_a_claimed_frame_count_allocates_nothing(tmp_path, small_clip):
    """A few kB claiming 4.47 million frames: refused from the messages it holds, without the 2 GB array."""
    import resource

    meta, frames = _metadata_and_frames(small_clip)
    meta["n_frames"] = "4470000"
    path = _write_raw(tmp_path / "claims.mcap", meta, frames)
    assert path.stat().st_size < 40_000
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(MocapFormatError, match=rf"claims.mcap: {4470000 - len(frames)} of 4470000 frames are missing"):
        load_clip(path)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200_000  # kB: far below 2.1 GB


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [("n_frames", "8_0", "'8_0' is not a non-negative integer"),
     ("frame_time", "1e300", r"frame time in \(0, 60\] seconds"),
     ("frame_time", "nan", "'nan' is not a plain decimal number"),
     ("n_channels", "3", "the metadata says 3 channels"),
     ("skeleton", "[" * 100000 + "]" * 100000, "nests 100000 levels deep"),
     ("skeleton", "{}", "the skeleton metadata has keys"),
     ("skeleton", "not json", "the skeleton metadata is not JSON")],
)  # fmt: skip
def test_damaged_metadata_is_refused(tmp_path, small_clip, key, value, message):
    """Metadata written with valid CRCs (so only the checks of the content can refuse it)."""
    meta, frames = _metadata_and_frames(small_clip)
    meta[key] = value
    path = _write_raw(tmp_path / "meta.mcap", meta, frames)
    with pytest.raises(MocapFormatError, match=message):
        load_clip(path)


def test_non_finite_skeleton_is_refused(tmp_path, small_clip):
    import json

    meta, frames = _metadata_and_frames(small_clip)
    sk = json.loads(meta["skeleton"])
    sk["offsets"][1][0] = 1e400  # json.dumps would write Infinity; json.loads reads 1e400 as inf
    meta["skeleton"] = json.dumps(sk).replace("Infinity", "1e400")
    with pytest.raises(MocapFormatError, match="offsets are not all finite"):
        load_clip(_write_raw(tmp_path / "inf.mcap", meta, frames))
    sk["offsets"][1][0] = 0.0
    sk["parents"][1] = 10**30  # does not fit an index
    meta["skeleton"] = json.dumps(sk)
    with pytest.raises(MocapFormatError, match="the skeleton metadata does not describe a skeleton"):
        load_clip(_write_raw(tmp_path / "huge.mcap", meta, frames))
    sk["parents"][1] = 0
    sk["offsets"][1][0] = 1e308
    sk["offsets"][2][0] = 1e308
    meta["skeleton"] = json.dumps(sk)
    with pytest.raises(MocapFormatError, match="is not finite"):
        load_clip(_write_raw(tmp_path / "overflow.mcap", meta, frames))


@pytest.mark.parametrize("sequence", ["ZXJ", "ZX", "ZxY", "YXZ", "zxy"])
def test_euler_sequences_must_name_the_rotation_channels(tmp_path, small_clip, sequence):
    """A sequence forward kinematics cannot use, or one that disagrees with the channels, is refused."""
    import json

    meta, frames = _metadata_and_frames(small_clip)
    sk = json.loads(meta["skeleton"])
    j = next(k for k, ch in enumerate(sk["channels"]) if [c[0] for c in ch if "rotation" in c] == list("ZXY"))
    sk["euler_sequences"][j] = sequence
    meta["skeleton"] = json.dumps(sk)
    path = _write_raw(tmp_path / "seq.mcap", meta, frames)
    if sequence == "zxy":  # the extrinsic reading of the same channels is a valid skeleton
        load_clip(path)
        return
    with pytest.raises(MocapFormatError, match=f"the Euler sequence '{sequence}' for its rotation channels ZXY"):
        load_clip(path)


def test_short_files_are_refused(tmp_path, small_clip):
    """Every prefix up to a footer's size (8-36 bytes gave OSError from a negative seek)."""
    good = save_mcap(small_clip, tmp_path / "good.mcap").read_bytes()
    bad = tmp_path / "short.mcap"
    for n in range(0, 64):
        bad.write_bytes(good[:n])
        with pytest.raises(MocapFormatError, match="short.mcap: (not an MCAP file|truncated)"):
            load_clip(bad)


@pytest.mark.parametrize("where", ["metadata", "chunk", "summary"])
def test_crcs_are_checked(tmp_path, small_clip, where):
    """A change that keeps the file well-formed is found by the CRC that covers it."""
    good = save_mcap(small_clip, tmp_path / "good.mcap").read_bytes()
    data = bytearray(good)
    if where == "metadata":
        at = good.index(repr(small_clip.frame_time).encode()) + 3  # a digit of the frame time
        data[at] = ord("7") if data[at] != ord("7") else ord("6")
        message = "crc validation failed in DataEnd"
    elif where == "chunk":
        at = good.index(b"lz4") + 40  # inside the compressed records
        data[at] ^= 0x01
        message = "chunk"
    else:
        at = len(good) - 8 - 29 - 5  # the last summary record's bytes
        data[at] ^= 0x01
        message = "the summary CRC does not match"
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(MocapFormatError, match=message):
        load_clip(path)


def test_files_without_crcs_still_read(tmp_path, small_clip):
    """CRC 0 means "not computed" (MCAP specification): such files are read."""
    meta, frames = _metadata_and_frames(small_clip)
    path = _write_raw(tmp_path / "nocrc.mcap", meta, frames, enable_crcs=False)
    assert_same_clip(load_clip(path), small_clip)


def test_chunks_are_decompressed_no_further_than_declared(tmp_path, small_clip, monkeypatch):
    import mocap_gpdm.io.mcap as mcap_module

    path = save_mcap(small_clip, tmp_path / "walk.mcap")
    monkeypatch.setattr(mcap_module, "MAX_CHUNK_BYTES", 1000)
    with pytest.raises(MocapFormatError, match=r"a chunk declares \d+ uncompressed bytes \(at most 1000 accepted\)"):
        load_clip(path)
    monkeypatch.undo()
    # A chunk whose header declares fewer bytes than its data hold (no CRCs, so only the size can tell).
    meta, frames = _metadata_and_frames(small_clip)
    data = bytearray(_write_raw(tmp_path / "nocrc.mcap", meta, frames, enable_crcs=False).read_bytes())
    chunk = data.index(b"zstd") - 4 - 4 - 8 - 8 - 8  # the chunk body: start, end, uncompressed size, crc, ...
    size = int.from_bytes(data[chunk + 16 : chunk + 24], "little")
    data[chunk + 16 : chunk + 24] = (size - 100).to_bytes(8, "little")
    (tmp_path / "small.mcap").write_bytes(bytes(data))
    with pytest.raises(MocapFormatError, match=rf"decompresses to more than {size - 100} bytes"):
        load_clip(tmp_path / "small.mcap")
