"""The numpy MCAP writer against the mcap library's Writer: the same calls give the same bytes."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from mocap_gpdm.io import load_clip, save_mcap
from mocap_gpdm.io._mcap_writer import McapChannel, McapSchema, mcap_file

SAMPLE = Path(__file__).resolve().parents[2] / "data" / "sample_walk.bvh"


def _library_bytes(*, profile, library, schemas, channels, metadata, log_times, compression, chunk_size):
    """What the mcap library writes for the calls that ``mcap_file`` stands for."""
    from mcap.writer import CompressionType, Writer

    kind = {"lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD, "": CompressionType.NONE}[compression]
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=chunk_size, compression=kind, enable_data_crcs=True)
    w.start(profile=profile, library=library)
    for s in schemas:
        w.register_schema(name=s.name, encoding=s.encoding, data=s.data)
    for c in channels:
        w.register_channel(c.topic, message_encoding=c.message_encoding, schema_id=c.schema_id)
    for name, values in metadata:
        w.add_metadata(name, values)
    for i, t in enumerate(np.asarray(log_times).tolist()):
        for k, c in enumerate(channels, 1):
            w.add_message(k, log_time=t, publish_time=t, sequence=i, data=c.rows[i].tobytes())
    w.finish()
    return buf.getvalue()


def _case(seed: int, n_frames: int):
    rng = np.random.default_rng(seed)
    schemas = [McapSchema("a/msg/A", "ros2msg", b"uint32 x\n"), McapSchema("b/msg/B", "ros2msg", b"uint8[] y\n")]
    sizes = rng.integers(1, 900, size=3)
    channels = [McapChannel(f"/t{k}", "cdr", 1 + k % 2, rng.integers(0, 256, size=(n_frames, int(s)), dtype=np.uint8))
                for k, s in enumerate(sizes)]  # fmt: skip
    times = np.cumsum(rng.integers(1, 10**7, size=n_frames))
    meta = [("first", {"k": "v", "ü": "ß" * int(rng.integers(0, 5))}), ("second", {})]
    return dict(profile="ros2", library="test", schemas=schemas, channels=channels, metadata=meta, log_times=times)


@pytest.mark.parametrize("compression", ["lz4", "zstd", ""])
@pytest.mark.parametrize(("seed", "n_frames", "chunk_size"), [(0, 40, 1 << 20), (1, 97, 4000), (2, 1, 10), (3, 0, 100)])
def test_same_bytes_as_the_mcap_library(seed, n_frames, chunk_size, compression):
    """One chunk, many chunks (boundaries inside a frame), a chunk per message, no messages at all."""
    case = _case(seed, n_frames)
    ours = b"".join(mcap_file(**case, compression=compression, chunk_size=chunk_size))
    assert ours == _library_bytes(**case, compression=compression, chunk_size=chunk_size)


def test_a_saved_clip_is_what_the_library_writes_for_its_messages(tmp_path):
    """save_mcap's file, read back by the mcap library and written again by its Writer, is the same file."""
    from mcap.reader import make_reader

    clip = load_clip(SAMPLE)  # 480 frames: several chunks
    data = save_mcap(clip, tmp_path / "walk.mcap").read_bytes()
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    header = reader.get_header()
    assert len(summary.chunk_indexes) > 1
    rows: dict[int, list[bytes]] = {}
    times = []
    for _, channel, message in reader.iter_messages(log_time_order=False):
        rows.setdefault(channel.id, []).append(message.data)
        if channel.id == 1:
            times.append(message.log_time)
    channels = [McapChannel(c.topic, c.message_encoding, c.schema_id,
                            np.array([np.frombuffer(r, np.uint8) for r in rows[c.id]]))
                for c in summary.channels.values()]  # fmt: skip
    schemas = [McapSchema(s.name, s.encoding, s.data) for s in summary.schemas.values()]
    metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    again = _library_bytes(profile=header.profile, library=header.library, schemas=schemas, channels=channels,
                           metadata=metadata, log_times=times, compression="lz4", chunk_size=1 << 20)  # fmt: skip
    assert data == again


def test_unknown_compression_is_refused():
    with pytest.raises(ValueError, match="compression: expected 'lz4', 'zstd' or '', got 'gzip'"):
        mcap_file(**_case(0, 3), compression="gzip")
