"""An MCAP writer for messages of fixed layout, all frames at once (the MCAP specification, v0).

:func:`mcap_file` lays out exactly the records the ``mcap`` library's
:class:`~mcap.writer.Writer` writes for the same calls (``start``, the schemas, the
channels, the metadata, one message per channel and frame in channel order, ``finish``;
chunked, every index, statistics, summary offsets, chunk and data CRCs), byte for byte
(``tests/io/test_mcap_writer.py`` compares them). What differs is the cost: the library
packs every record in Python (about 15 µs a message); here every channel's messages
are rows of one array, so a frame's records are built for all frames by numpy and the
chunk boundaries, message indexes and statistics follow from the rows' sizes.

Record layouts (little endian; ``str`` is a uint32 length then UTF-8, ``map`` a uint32
byte length then its pairs):

* Message ``0x05``: channel_id u16, sequence u32, log_time u64, publish_time u64, data;
* Chunk ``0x06``: message_start_time u64, message_end_time u64, uncompressed_size u64,
  uncompressed_crc u32, compression str, records (u64 length, bytes);
* Message Index ``0x07``: channel_id u16, (log_time u64, offset u64) pairs (u32 byte length),
  offsets into the chunk's uncompressed records.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import lz4.frame
import numpy as np
import zstandard

__all__ = ["MCAP_MAGIC", "McapChannel", "McapSchema", "mcap_file"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP = {"header": 0x01, "footer": 0x02, "schema": 0x03, "channel": 0x04, "message": 0x05, "chunk": 0x06,
       "message_index": 0x07, "chunk_index": 0x08, "attachment_index": 0x0A, "statistics": 0x0B,
       "metadata": 0x0C, "metadata_index": 0x0D, "summary_offset": 0x0E, "data_end": 0x0F}  # fmt: skip
#: opcode, record length, channel_id, sequence, log_time, publish_time: what precedes a message's data
_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8


@dataclass(frozen=True)
class McapSchema:
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class McapChannel:
    """A channel and its messages: ``rows[i]`` is the message of frame ``i`` (every message the same size)."""

    topic: str
    message_encoding: str
    schema_id: int
    rows: np.ndarray  # (frames, bytes) uint8


def _string(s: str) -> bytes:
    raw = s.encode()
    return struct.pack("<I", len(raw)) + raw


def _string_map(d: dict[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


def _record(op: str, body: bytes) -> bytes:
    return struct.pack("<BQ", _OP[op], len(body)) + body


def _compress(data: bytes, compression: str) -> bytes:
    if compression == "lz4":
        return lz4.frame.compress(data)
    if compression == "zstd":
        return zstandard.compress(data)
    if compression == "":
        return data
    raise ValueError(f"compression: expected 'lz4', 'zstd' or '', got {compression!r}")


def _message_records(channels: Sequence[McapChannel], log_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every message record, frame by frame and in channel order within a frame.

    Returns the records as one flat uint8 array and the size of each record in that order.
    """
    n = log_times.shape[0]
    fields: list[tuple[str, str] | tuple[str, str, tuple[int]]] = []
    for c, ch in enumerate(channels):
        fields += [(f"op{c}", "u1"), (f"len{c}", "<u8"), (f"ch{c}", "<u2"), (f"seq{c}", "<u4"),
                   (f"log{c}", "<u8"), (f"pub{c}", "<u8"), (f"data{c}", "u1", (ch.rows.shape[1],))]  # fmt: skip
    table = np.empty(n, dtype=np.dtype(fields))  # packed: the fields follow each other without padding
    for c, ch in enumerate(channels):
        table[f"op{c}"] = _OP["message"]
        table[f"len{c}"] = _MESSAGE_HEAD - 9 + ch.rows.shape[1]
        table[f"ch{c}"] = c + 1
        table[f"seq{c}"] = np.arange(n)
        table[f"log{c}"] = log_times
        table[f"pub{c}"] = log_times
        table[f"data{c}"] = ch.rows
    sizes = np.tile([_MESSAGE_HEAD + ch.rows.shape[1] for ch in channels], n)
    return table.view(np.uint8).reshape(-1), sizes


def mcap_file(
    *,
    profile: str,
    library: str,
    schemas: Sequence[McapSchema],
    channels: Sequence[McapChannel],
    metadata: Sequence[tuple[str, dict[str, str]]],
    log_times: np.ndarray,
    compression: str = "lz4",
    chunk_size: int = 1024 * 1024,
) -> list[bytes]:
    """The pieces of an MCAP file, in order (write them one after the other).

    Parameters
    ----------
    profile, library : str
        The header's fields.
    schemas : sequence of McapSchema
        Schema ids are their positions from 1.
    channels : sequence of McapChannel
        Channel ids are their positions from 1; every channel has a message per frame.
    metadata : sequence of (name, dict)
        Metadata records, written after the header.
    log_times : ndarray, shape (frames,), int
        Each frame's log time (and publish time) in ns; a message's sequence is its frame.
    compression : {"lz4", "zstd", ""}
        The chunks' compression (lz4: a quarter of zstd's time for files a tenth larger).
    chunk_size : int
        A chunk is closed after the message that takes its records over this many bytes.
    """
    log_times = np.asarray(log_times, dtype=np.uint64).reshape(-1)
    n = log_times.shape[0]
    if any(ch.rows.shape[0] != n for ch in channels):
        raise ValueError(f"every channel needs one message per frame ({n})")
    _compress(b"", compression)  # refuses an unknown compression before anything is built
    data_section: list[bytes] = [MCAP_MAGIC, _record("header", _string(profile) + _string(library))]
    offset = sum(map(len, data_section))
    metadata_indexes = []
    for name, values in metadata:
        rec = _record("metadata", _string(name) + _string_map(values))
        metadata_indexes.append(_record("metadata_index", struct.pack("<QQ", offset, len(rec)) + _string(name)))
        data_section.append(rec)
        offset += len(rec)

    schema_records = [_record("schema", struct.pack("<H", i) + _string(s.name) + _string(s.encoding)
                              + struct.pack("<I", len(s.data)) + s.data)
                      for i, s in enumerate(schemas, 1)]  # fmt: skip
    channel_records = [_record("channel", struct.pack("<HH", i, c.schema_id) + _string(c.topic)
                               + _string(c.message_encoding) + _string_map({}))
                       for i, c in enumerate(channels, 1)]  # fmt: skip
    prefix = b"".join(schema_records + channel_records)  # the first chunk opens with them

    records, sizes = _message_records(channels, log_times)
    n_messages = sizes.size
    ends = np.cumsum(sizes)  # end of each message record in ``records``
    msg_channel = np.tile(np.arange(1, len(channels) + 1), n)
    msg_time = np.repeat(log_times, len(channels))
    chunk_indexes = []
    start = 0
    while start < n_messages:
        head = prefix if start == 0 else b""
        base = int(ends[start - 1]) if start else 0
        # the chunk ends with the first message after which its records exceed chunk_size
        stop = int(np.searchsorted(ends, chunk_size - len(head) + base, side="right")) + 1
        stop = min(stop, n_messages)
        body = b"".join((head, memoryview(records[base : int(ends[stop - 1])])))  # one copy
        times = msg_time[start:stop]
        t0, t1 = int(times.min()), int(times.max())
        packed = _compress(body, compression)
        fields = struct.pack("<QQQI", t0, t1, len(body), zlib.crc32(body)) + _string(compression)
        fields += struct.pack("<Q", len(packed))
        chunk_head = struct.pack("<BQ", _OP["chunk"], len(fields) + len(packed)) + fields
        chunk_start = offset
        chunk_length = len(chunk_head) + len(packed)
        offset += chunk_length
        data_section += [chunk_head, packed]  # the compressed records are not copied again
        # message indexes, one per channel in the order the channels first appear in the chunk
        within = ends[start:stop] - sizes[start:stop] - base + len(head)
        chans = msg_channel[start:stop]
        index_offsets = b""
        index_start = offset
        for ch in dict.fromkeys(chans.tolist()):
            pick = chans == ch
            pairs = np.stack([times[pick], within[pick].astype(np.uint64)], axis=1).astype("<u8").tobytes()
            rec = _record("message_index", struct.pack("<HI", ch, len(pairs)) + pairs)
            index_offsets += struct.pack("<HQ", ch, offset)
            data_section.append(rec)
            offset += len(rec)
        chunk_indexes.append(_record(
            "chunk_index", struct.pack("<QQQQ", t0, t1, chunk_start, chunk_length)
            + struct.pack("<I", len(index_offsets)) + index_offsets + struct.pack("<Q", offset - index_start)
            + _string(compression) + struct.pack("<QQ", len(packed), len(body))
        ))  # fmt: skip
        start = stop

    crc = 0
    for piece in data_section:
        crc = zlib.crc32(piece, crc)
    data_section.append(_record("data_end", struct.pack("<I", crc)))
    summary_start = offset + len(data_section[-1])

    counts = b"".join(struct.pack("<HQ", c, n) for c in range(1, len(channels) + 1)) if n else b""
    statistics = _record("statistics", struct.pack(
        "<QHIIIIQQ", n_messages, len(schemas), len(channels), 0, len(metadata), len(chunk_indexes),
        int(log_times.min()) if n else 0, int(log_times.max()) if n else 0,
    ) + struct.pack("<I", len(counts)) + counts)  # fmt: skip
    groups = [("schema", schema_records), ("channel", channel_records), ("statistics", [statistics]),
              ("chunk_index", chunk_indexes), ("attachment_index", []),
              ("metadata_index", metadata_indexes)]  # fmt: skip
    summary: list[bytes] = []
    summary_offsets = []
    at = summary_start
    for op, group in groups:
        length = sum(map(len, group))
        summary_offsets.append(_record("summary_offset", struct.pack("<BQQ", _OP[op], at, length)))
        summary += group
        at += length
    summary += summary_offsets
    summary_data = b"".join(summary)
    footer_head = struct.pack("<BQQQ", _OP["footer"], 20, summary_start, at)
    footer = footer_head + struct.pack("<I", zlib.crc32(footer_head, zlib.crc32(summary_data)))
    return [*data_section, summary_data, footer, MCAP_MAGIC]
