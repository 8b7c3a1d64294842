"""The MCAP file format (https://mcap.dev/spec), written record by record, and read back in order.

`McapFileWriter` writes one MCAP file the way rosbag2's MCAP storage plugin lays it out
(rosbag2_storage_mcap `src/mcap_storage.cpp` with the C++ mcap writer): the header with profile
'ros2', schemas and channels in the data section as they are created, messages in compressed
chunks each followed by its message indexes, metadata records, and at the end the summary
(schemas, channels, statistics, chunk and metadata indexes, summary offsets) and the footer. Every
record is complete on disk before the next one starts, so a file cut anywhere keeps every
complete chunk before the cut (`scan_records` finds them).

`ChunkBuilder` collects the messages of the open chunk in memory at about 1 us per message; the
writer compresses and writes a finished chunk in one call.
"""

from __future__ import annotations

from array import array
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from itertools import pairwise
import struct
import sys
from typing import BinaryIO, Literal
import zlib

import lz4.frame
import zstandard

__all__ = [
    'MAGIC',
    'ChunkBuilder',
    'Compression',
    'McapFileWriter',
    'Op',
    'Record',
    'scan_records',
]

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
Compression = Literal['zstd', 'lz4', 'none']
COMPRESSIONS: tuple[Compression, ...] = ('zstd', 'lz4', 'none')


class Op:
    """MCAP record opcodes."""

    HEADER = 0x01
    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    MESSAGE_INDEX = 0x07
    CHUNK_INDEX = 0x08
    ATTACHMENT = 0x09
    ATTACHMENT_INDEX = 0x0A
    STATISTICS = 0x0B
    METADATA = 0x0C
    METADATA_INDEX = 0x0D
    SUMMARY_OFFSET = 0x0E
    DATA_END = 0x0F


_RECORD_HEAD = struct.Struct('<BQ')
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')  # opcode, length, channel, sequence, log, publish
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_LITTLE = sys.byteorder == 'little'


def _string(text: str) -> bytes:
    data = text.encode('utf-8')
    return struct.pack('<I', len(data)) + data


def _string_map(entries: Mapping[str, str]) -> bytes:
    body = b''.join(_string(key) + _string(value) for key, value in entries.items())
    return struct.pack('<I', len(body)) + body


def record(op: int, body: bytes) -> bytes:
    """One record: opcode, length, body."""
    return _RECORD_HEAD.pack(op, len(body)) + body


def schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    """A Schema record."""
    return record(
        Op.SCHEMA,
        struct.pack('<H', schema_id)
        + _string(name)
        + _string(encoding)
        + struct.pack('<I', len(data))
        + data,
    )


def channel_record(
    channel_id: int, schema_id: int, topic: str, encoding: str, metadata: Mapping[str, str]
) -> bytes:
    """A Channel record."""
    return record(
        Op.CHANNEL,
        struct.pack('<HH', channel_id, schema_id)
        + _string(topic)
        + _string(encoding)
        + _string_map(metadata),
    )


def metadata_record(name: str, metadata: Mapping[str, str]) -> bytes:
    """A Metadata record."""
    return record(Op.METADATA, _string(name) + _string_map(metadata))


@dataclass
class ChunkBuilder:
    """The open chunk: Message records (uncompressed) and each channel's index into them."""

    data: bytearray = field(default_factory=bytearray)
    index: dict[int, array[int]] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    count: int = 0

    def add(
        self, channel_id: int, log_time_ns: int, publish_time_ns: int, data: bytes, sequence: int
    ) -> None:
        """Append one Message record (times in ns)."""
        buffer = self.data
        entries = self.index.get(channel_id)
        if entries is None:
            entries = self.index[channel_id] = array('Q')
        entries.append(log_time_ns)
        entries.append(len(buffer))
        buffer += _MESSAGE_HEAD.pack(
            Op.MESSAGE,
            _MESSAGE_FIXED + len(data),
            channel_id,
            sequence,
            log_time_ns,
            publish_time_ns,
        )
        buffer += data
        if self.count == 0:
            self.start_ns = self.end_ns = log_time_ns
        elif log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        elif log_time_ns > self.end_ns:
            self.end_ns = log_time_ns
        self.count += 1

    def counts(self) -> dict[int, int]:
        """Messages per channel id."""
        return {channel: len(entries) // 2 for channel, entries in self.index.items()}


def _index_body(channel_id: int, entries: array[int]) -> bytes:
    """A Message Index record body: the (log time, offset) pairs sorted by log time."""
    pairs = entries
    times = entries[0::2]
    if any(later < earlier for earlier, later in pairwise(times)):
        ordered = sorted(zip(entries[0::2], entries[1::2], strict=True))
        pairs = array('Q', (value for pair in ordered for value in pair))
    elif not _LITTLE:
        pairs = array('Q', entries)
    if not _LITTLE:
        pairs.byteswap()
    raw = pairs.tobytes()
    return struct.pack('<HI', channel_id, len(raw)) + raw


@dataclass
class _ChunkIndex:
    start_ns: int
    end_ns: int
    offset: int
    length: int
    index_offsets: dict[int, int]
    index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int

    def record(self) -> bytes:
        offsets = b''.join(struct.pack('<HQ', k, v) for k, v in self.index_offsets.items())
        return record(
            Op.CHUNK_INDEX,
            struct.pack('<QQQQ', self.start_ns, self.end_ns, self.offset, self.length)
            + struct.pack('<I', len(offsets))
            + offsets
            + struct.pack('<Q', self.index_length)
            + _string(self.compression)
            + struct.pack('<QQ', self.compressed_size, self.uncompressed_size),
        )


class McapFileWriter:
    """Writes one MCAP file to a binary stream; not thread-safe (one writer thread).

    Args:
        stream: the open file (binary, writable); written from its current position (0).
        compression: chunk compression ('zstd', 'lz4' or 'none').
        compression_level: zstd level (1 = fastest, rosbag2's 'zstd_fast'), lz4 level (0).
        library: the header's library string.
    """

    def __init__(
        self,
        stream: BinaryIO,
        *,
        compression: Compression = 'zstd',
        compression_level: int | None = None,
        library: str = 'hoist_rig_sim',
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression {compression!r} is none of {COMPRESSIONS}')
        self._stream = stream
        self._compression = compression
        if compression == 'zstd':
            self._zstd = zstandard.ZstdCompressor(
                level=1 if compression_level is None else compression_level
            )
        self._lz4_level = 0 if compression_level is None else compression_level
        self.offset = 0  # bytes written (the next record's offset)
        self._crc = 0
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[_ChunkIndex] = []
        self._metadata_indexes: list[bytes] = []
        self._channel_counts: dict[int, int] = {}
        self.message_count = 0
        self._start_ns = 0
        self._end_ns = 0
        self.finished = False
        self._write(MAGIC + record(Op.HEADER, _string(PROFILE) + _string(library)))

    def _write(self, data: bytes | bytearray | memoryview) -> None:
        self._stream.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self.offset += len(data)

    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        """Write a Schema record (ids from 1) into the data section."""
        raw = schema_record(schema_id, name, encoding, data)
        self._schemas.append(raw)
        self._write(raw)

    def add_channel(
        self,
        channel_id: int,
        schema_id: int,
        topic: str,
        message_encoding: str,
        metadata: Mapping[str, str],
    ) -> None:
        """Write a Channel record (ids from 1) into the data section."""
        raw = channel_record(channel_id, schema_id, topic, message_encoding, metadata)
        self._channels.append(raw)
        self._channel_counts.setdefault(channel_id, 0)
        self._write(raw)

    def add_metadata(self, name: str, metadata: Mapping[str, str]) -> None:
        """Write a Metadata record (indexed in the summary)."""
        raw = metadata_record(name, metadata)
        self._metadata_indexes.append(
            record(Op.METADATA_INDEX, struct.pack('<QQ', self.offset, len(raw)) + _string(name))
        )
        self._write(raw)

    def write_chunk(self, chunk: ChunkBuilder) -> None:
        """Compress and write a chunk of messages, then its message indexes."""
        if chunk.count == 0:
            return
        raw = bytes(chunk.data)
        if self._compression == 'zstd':
            compressed = self._zstd.compress(raw)
        elif self._compression == 'lz4':
            compressed = lz4.frame.compress(raw, compression_level=self._lz4_level)
        else:
            compressed = raw
        name = '' if self._compression == 'none' else self._compression
        body_head = (
            struct.pack('<QQQI', chunk.start_ns, chunk.end_ns, len(raw), zlib.crc32(raw))
            + _string(name)
            + struct.pack('<Q', len(compressed))
        )
        chunk_offset = self.offset
        head = _RECORD_HEAD.pack(Op.CHUNK, len(body_head) + len(compressed)) + body_head
        index_offsets: dict[int, int] = {}
        indexes = bytearray()
        position = chunk_offset + len(head) + len(compressed)
        for channel_id in sorted(chunk.index):
            index_offsets[channel_id] = position + len(indexes)
            indexes += record(Op.MESSAGE_INDEX, _index_body(channel_id, chunk.index[channel_id]))
        self._write(head + compressed + indexes)
        self._chunk_indexes.append(
            _ChunkIndex(
                chunk.start_ns,
                chunk.end_ns,
                chunk_offset,
                len(head) + len(compressed),
                index_offsets,
                len(indexes),
                name,
                len(compressed),
                len(raw),
            )
        )
        for channel_id, count in chunk.counts().items():
            self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + count
        if self.message_count == 0:
            self._start_ns, self._end_ns = chunk.start_ns, chunk.end_ns
        else:
            self._start_ns = min(self._start_ns, chunk.start_ns)
            self._end_ns = max(self._end_ns, chunk.end_ns)
        self.message_count += chunk.count

    def finish(self) -> None:
        """Write data end, summary, summary offsets, footer and the closing magic."""
        if self.finished:
            return
        self._write(record(Op.DATA_END, struct.pack('<I', self._crc)))
        summary_start = self.offset
        summary = bytearray()
        offsets = bytearray()

        def group(op: int, records: list[bytes]) -> None:
            if not records:
                return
            start = summary_start + len(summary)
            for raw in records:
                summary.extend(raw)
            offsets.extend(
                record(
                    Op.SUMMARY_OFFSET,
                    struct.pack('<BQQ', op, start, summary_start + len(summary) - start),
                )
            )

        counts = b''.join(struct.pack('<HQ', k, v) for k, v in self._channel_counts.items())
        statistics = record(
            Op.STATISTICS,
            struct.pack(
                '<QHIIIIQQ',
                self.message_count,
                len(self._schemas),
                len(self._channels),
                0,
                len(self._metadata_indexes),
                len(self._chunk_indexes),
                self._start_ns,
                self._end_ns,
            )
            + struct.pack('<I', len(counts))
            + counts,
        )
        group(Op.SCHEMA, self._schemas)
        group(Op.CHANNEL, self._channels)
        group(Op.STATISTICS, [statistics])
        group(Op.CHUNK_INDEX, [index.record() for index in self._chunk_indexes])
        group(Op.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + len(summary)
        summary.extend(offsets)
        footer_head = struct.pack('<BQQQ', Op.FOOTER, 20, summary_start, offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(bytes(summary) + footer_head + struct.pack('<I', crc) + MAGIC)
        self.finished = True


@dataclass(frozen=True)
class Record:
    """One record found by `scan_records`: opcode, body, and its offset in the file."""

    op: int
    body: bytes
    offset: int


def scan_records(stream: BinaryIO, size: int) -> Iterator[Record]:
    """The complete top-level records of an MCAP file in file order, after the magic.

    Stops before the first record that is cut off (file end inside it) or has no valid opcode
    (zeros after a power loss), and after the footer.

    Raises:
        ValueError: the file does not start with the MCAP magic.
    """
    if stream.read(len(MAGIC)) != MAGIC:
        raise ValueError('no MCAP magic at the start: not an MCAP file')
    offset = len(MAGIC)
    while offset + _RECORD_HEAD.size <= size:
        head = stream.read(_RECORD_HEAD.size)
        if len(head) < _RECORD_HEAD.size:
            return
        op, length = _RECORD_HEAD.unpack(head)
        if not Op.HEADER <= op <= Op.DATA_END or offset + _RECORD_HEAD.size + length > size:
            return
        body = stream.read(length)
        if len(body) < length:
            return
        yield Record(op, body, offset)
        offset += _RECORD_HEAD.size + length
        if op == Op.FOOTER:
            return
