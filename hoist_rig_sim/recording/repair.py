"""Recover a bag cut off by a crash (SIGKILL, power loss, a full disk).

A cut MCAP file has no summary and no footer, so indexed readers (rosbags, mcap's `make_reader`,
Foxglove) refuse it. The records before the cut are intact: this module scans them in file order
(schemas, channels, metadata records, every complete chunk whose CRC holds, and the complete
messages at the start of a chunk that the cut went through), writes them into a new, complete
file (chunks, message indexes, summary, footer) and rewrites metadata.yaml from what was found,
keeping the recording's own metadata (version, QoS, custom_data, ros_distro) where the 'rosbag2'
metadata record or the old metadata.yaml held it. Complete files (of a split bag) are kept as
they are.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
import contextlib
from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import struct
from typing import Any, BinaryIO, Literal
import zlib

import lz4.frame
from mcap.exceptions import McapError
from mcap.reader import make_reader
import yaml
import zstandard

from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.files import write_text
from hoist_rig_sim.recording.bag_layout import CONTEXT_RECORD, ROSBAG2_RECORD
from hoist_rig_sim.recording.bag_writer import RecordingError
from hoist_rig_sim.recording.mcap_file import (
    ChunkBuilder,
    Compression,
    McapFileWriter,
    Op,
    scan_records,
)
from hoist_rig_sim.recording.metadata import (
    NOT_SET,
    FileEntry,
    TopicEntry,
    bag_metadata,
    dump_metadata,
    parse_qos_profiles,
)

__all__ = ['FileRepair', 'RepairReport', 'RepairUsageError', 'repair_bag']

CHUNK_SIZE = 1024 * 1024


class RepairUsageError(RecordingError):
    """The bag to repair does not exist, or the output folder exists already."""


@dataclass
class _Channel:
    channel_id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]


@dataclass
class FileRepair:
    """What was found in one storage file.

    Attributes:
        name: the file's name in the bag.
        size: its size (bytes).
        complete: it had a valid summary and footer (kept as it was).
        recovered_bytes: where the readable part ends (bytes from the start).
        counts: topic -> messages recovered.
        chunks: complete chunks recovered.
        salvaged: messages taken from the start of a chunk that the cut went through.
        bad_chunks: chunks skipped because their CRC or compression failed.
        start_ns, end_ns: log times of the first and last recovered message (ns).
    """

    name: str
    size: int
    complete: bool = False
    recovered_bytes: int = 0
    counts: Counter[str] = field(default_factory=Counter)
    chunks: int = 0
    salvaged: int = 0
    bad_chunks: int = 0
    start_ns: int = 0
    end_ns: int = 0


@dataclass
class RepairReport:
    """The result of `repair_bag`: where the repaired bag is and what it holds."""

    source: Path
    output: Path
    files: list[FileRepair]

    @property
    def counts(self) -> Counter[str]:
        """Topic -> messages in the repaired bag."""
        total: Counter[str] = Counter()
        for entry in self.files:
            total.update(entry.counts)
        return total

    @property
    def message_count(self) -> int:
        """Messages in the repaired bag."""
        return sum(self.counts.values())


# -- reading the records ---------------------------------------------------------------------


class _Body:
    """A cursor over a record body (the MCAP primitive types, little-endian)."""

    def __init__(self, data: bytes, offset: int = 0) -> None:
        self.data = data
        self.offset = offset

    def take(self, fmt: str) -> tuple[Any, ...]:
        values = struct.unpack_from(fmt, self.data, self.offset)
        self.offset += struct.calcsize(fmt)
        return values

    def u16(self) -> int:
        return int(self.take('<H')[0])

    def u32(self) -> int:
        return int(self.take('<I')[0])

    def u64(self) -> int:
        return int(self.take('<Q')[0])

    def raw(self, length: int) -> bytes:
        if self.offset + length > len(self.data):
            raise struct.error('record field runs past the record')
        value = self.data[self.offset : self.offset + length]
        self.offset += length
        return value

    def string(self) -> str:
        return self.raw(self.u32()).decode('utf-8')

    def string_map(self) -> dict[str, str]:
        end = self.offset + 4 + self.u32()
        entries = {}
        while self.offset < end:
            key = self.string()
            entries[key] = self.string()
        return entries


def _inner_records(data: bytes, complete: bool) -> Iterator[tuple[int, bytes]]:
    """The records inside a chunk's (decompressed) data; a cut chunk ends at its last whole one."""
    offset = 0
    while offset + 9 <= len(data):
        op, length = struct.unpack_from('<BQ', data, offset)
        if offset + 9 + length > len(data):
            if complete:
                raise struct.error('chunk record runs past the chunk')
            return
        yield op, data[offset + 9 : offset + 9 + length]
        offset += 9 + length


def _decompress(compression: str, data: bytes, size: int, complete: bool) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        if complete:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        return zstandard.ZstdDecompressor().decompressobj().decompress(data)
    if compression == 'lz4':
        if complete:
            return bytes(lz4.frame.decompress(data))
        return bytes(lz4.frame.LZ4FrameDecompressor().decompress(data))
    raise ValueError(f'unknown chunk compression {compression!r}')


class _Scan:
    """One cut file, read in order and written at once into a complete file (when given)."""

    def __init__(self, entry: FileRepair, writer: McapFileWriter | None) -> None:
        self.entry = entry
        self.writer = writer
        self.schemas: dict[int, str] = {}  # id -> type name
        self.channels: dict[int, _Channel] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.chunk = ChunkBuilder()
        self.messages = 0

    def record(self, op: int, body: bytes) -> None:
        cursor = _Body(body)
        if op == Op.SCHEMA:
            schema_id = cursor.u16()
            name, encoding = cursor.string(), cursor.string()
            data = cursor.raw(cursor.u32())
            if schema_id not in self.schemas:
                self.schemas[schema_id] = name
                if self.writer is not None:
                    self.writer.add_schema(schema_id, name, encoding, data)
        elif op == Op.CHANNEL:
            channel_id, schema_id = cursor.u16(), cursor.u16()
            topic, encoding = cursor.string(), cursor.string()
            channel = _Channel(channel_id, schema_id, topic, encoding, cursor.string_map())
            if channel_id not in self.channels:
                self.channels[channel_id] = channel
                if self.writer is not None:
                    schema = schema_id if schema_id in self.schemas else 0
                    self.writer.add_channel(channel_id, schema, topic, encoding, channel.metadata)
        elif op == Op.MESSAGE:
            channel_id, _, log_ns, publish_ns = cursor.take('<HIQQ')
            if channel_id in self.channels:
                self._message(channel_id, log_ns, publish_ns, body[22:])
        elif op == Op.METADATA:
            name = cursor.string()
            self.metadata[name] = cursor.string_map()

    def _message(self, channel_id: int, log_ns: int, publish_ns: int, data: bytes) -> None:
        entry = self.entry
        entry.counts[self.channels[channel_id].topic] += 1
        if self.messages == 0:
            entry.start_ns = entry.end_ns = log_ns
        else:
            entry.start_ns, entry.end_ns = min(entry.start_ns, log_ns), max(entry.end_ns, log_ns)
        self.messages += 1
        if self.writer is not None:
            self.chunk.add(channel_id, log_ns, publish_ns, data, 0)
            if len(self.chunk.data) >= CHUNK_SIZE:
                self.writer.write_chunk(self.chunk)
                self.chunk = ChunkBuilder()

    def read_chunk(self, body: bytes, complete: bool) -> int:
        """Read a chunk record; returns the messages it gave.

        A complete chunk is checked (size, CRC, every inner record) before any record is taken.
        """
        cursor = _Body(body)
        _, _, size, crc = cursor.take('<QQQI')
        compression = cursor.string()
        length = cursor.u64()
        data = body[cursor.offset : cursor.offset + length]
        if complete and len(data) < length:
            raise struct.error('chunk data runs past the record')
        records = _decompress(compression, data, size, complete)
        if complete and crc and zlib.crc32(records) != crc:
            raise ValueError('chunk CRC mismatch')
        inner = list(_inner_records(records, complete))
        before = self.messages
        for op, record in inner:
            self.record(op, record)
        return self.messages - before

    def finish(self) -> None:
        """Write the last chunk, the metadata records found, the summary."""
        if self.writer is not None:
            self.writer.write_chunk(self.chunk)
            for name, values in self.metadata.items():
                self.writer.add_metadata(name, values)
            self.writer.finish()


_CHUNK_ERRORS = (ValueError, struct.error, zstandard.ZstdError, RuntimeError, UnicodeDecodeError)


def _compression_of(path: Path) -> Compression:
    """The compression of the file's first chunk (the repaired file keeps it)."""
    with path.open('rb') as stream:
        for found in scan_records(stream, path.stat().st_size):
            if found.op == Op.CHUNK:
                name = _Body(found.body, 28).string()
                return 'none' if name == '' else name  # type: ignore[return-value]
    return 'zstd'


def _scan(path: Path, target: Path) -> _Scan:
    """Scan `path` in file order, writing what it holds into the new file `target`."""
    size = path.stat().st_size
    entry = FileRepair(path.name, size)
    try:
        compression = _compression_of(path)
    except ValueError as err:
        raise RecordingError(f'{path}: {err}') from err
    with target.open('xb') as stream_out:
        writer = McapFileWriter(
            stream_out, compression=compression, library='hoist_rig_sim/repair_bag'
        )
        scan = _Scan(entry, writer)
        with path.open('rb') as stream:
            offset = 8
            for found in scan_records(stream, size):
                if found.op == Op.DATA_END:
                    break
                try:
                    if found.op == Op.CHUNK:
                        scan.read_chunk(found.body, complete=True)
                        entry.chunks += 1
                    else:
                        scan.record(found.op, found.body)
                except _CHUNK_ERRORS:
                    if found.op != Op.CHUNK:
                        break  # a damaged record outside a chunk: the rest is not trusted
                    entry.bad_chunks += 1
                offset = found.offset + 9 + len(found.body)
            entry.recovered_bytes = offset
            _salvage_cut_chunk(stream, scan, offset, size)
        scan.finish()
        stream_out.flush()
        os.fsync(stream_out.fileno())
    return scan


def _salvage_cut_chunk(stream: BinaryIO, scan: _Scan, offset: int, size: int) -> None:
    """Take the whole messages at the start of a chunk that the cut went through."""
    if offset + 9 >= size:
        return
    stream.seek(offset)
    op, _ = struct.unpack('<BQ', stream.read(9))
    if op != Op.CHUNK:
        return
    with contextlib.suppress(*_CHUNK_ERRORS):
        scan.entry.salvaged = scan.read_chunk(stream.read(size - offset - 9), complete=False)


# -- the repaired bag ------------------------------------------------------------------------


def _is_complete(path: Path) -> bool:
    """The file has a valid footer and summary (an indexed reader opens it)."""
    try:
        with path.open('rb') as stream:
            summary = make_reader(stream).get_summary()
    except (McapError, OSError, ValueError, struct.error, EOFError, KeyError):
        return False
    return summary is not None and summary.statistics is not None


@dataclass
class _Found:
    entry: FileRepair
    channels: dict[int, _Channel]
    schemas: dict[int, str]
    records: dict[str, dict[str, str]]


def _complete_file(path: Path) -> _Found:
    """A complete file as it is: counts from its summary."""
    entry = FileRepair(path.name, path.stat().st_size, complete=True)
    entry.recovered_bytes = entry.size
    with path.open('rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        records = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    statistics = summary.statistics
    channels = {
        c.id: _Channel(c.id, c.schema_id, c.topic, c.message_encoding, dict(c.metadata))
        for c in summary.channels.values()
    }
    for channel_id, count in statistics.channel_message_counts.items():
        if channel_id in channels:
            entry.counts[channels[channel_id].topic] += count
    entry.chunks = statistics.chunk_count
    entry.start_ns, entry.end_ns = statistics.message_start_time, statistics.message_end_time
    schemas = {k: v.name for k, v in summary.schemas.items()}
    return _Found(entry, channels, schemas, records)


def _file_number(path: Path) -> int:
    suffix = path.stem.rsplit('_', 1)[-1]
    return int(suffix) if suffix.isdigit() else 0


def _storage_files(bag: Path, recorded: dict[str, Any] | None) -> list[Path]:
    """The bag folder's .mcap files: in metadata.yaml's order, then the others by their number.

    Raises:
        RecordingError: metadata.yaml lists a file that is not there (a repair would list fewer
            files than the bag had).
    """
    found = {p.name: p for p in bag.glob('*.mcap')}
    listed = [Path(p).name for p in (recorded or {}).get('relative_file_paths', []) or []]
    missing = [name for name in listed if name not in found]
    if missing:
        raise RecordingError(
            f'bag {bag}: metadata.yaml lists {", ".join(missing)}, which is not in the folder: '
            'nothing changed (restore the file, or repair a copy without it into --out)'
        )
    ordered = [found[name] for name in listed]
    rest = sorted((p for p in found.values() if p not in ordered), key=_file_number)
    return ordered + rest


def _read_metadata_yaml(path: Path) -> dict[str, Any] | None:
    try:
        loaded = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError, UnicodeDecodeError):
        return None
    if isinstance(loaded, dict) and isinstance(loaded.get('rosbag2_bagfile_information'), dict):
        return dict(loaded['rosbag2_bagfile_information'])
    return None


def _read_yaml_text(text: str) -> dict[str, Any] | None:
    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    return dict(loaded) if isinstance(loaded, dict) else None


def _repair_file(path: Path, out: Path | None) -> _Found:
    """One storage file into the output (a copy, a rewrite, or a rewrite in place)."""
    if _is_complete(path):
        found = _complete_file(path)
        if out is not None:
            shutil.copy2(path, out / path.name)
        return found
    if out is not None:
        scan = _scan(path, out / path.name)
    else:
        repaired = path.with_name(f'.{path.name}.repaired')
        repaired.unlink(missing_ok=True)
        try:
            scan = _scan(path, repaired)
        except BaseException:
            repaired.unlink(missing_ok=True)
            raise
        os.replace(path, path.with_name(f'{path.name}.cut'))
        os.replace(repaired, path)
    return _Found(scan.entry, scan.channels, scan.schemas, scan.metadata)


def repair_bag(bag: str | Path, out: str | Path | None = None) -> RepairReport:
    """Recover what a cut bag holds into a complete, readable bag.

    Args:
        bag: the bag folder, or one .mcap file of it: every file of the folder is repaired
            (a split bag is never cut down to the file named).
        out: folder of the repaired bag (must not exist); None = repair in place: each cut
            file is kept beside the repaired one as `<name>.cut`, metadata.yaml as
            `metadata.yaml.orig`.

    Raises:
        RepairUsageError: the bag does not exist, or the output exists.
        RecordingError: the bag holds no MCAP file, metadata.yaml lists a file that is missing,
            or writing the output failed (the message names the cause; nothing is
            overwritten).
    """
    source = Path(bag)
    if not source.exists():
        raise RepairUsageError(f'bag {source} does not exist')
    folder = source if source.is_dir() else source.parent  # one file: the whole bag it is of
    output = Path(out) if out is not None else folder
    if out is not None and output.exists():
        raise RepairUsageError(f'output {output} exists already: choose another folder')
    recorded = _read_metadata_yaml(folder / 'metadata.yaml')
    files = _storage_files(folder, recorded)
    if not files:
        raise RecordingError(f'bag {folder} holds no .mcap file')
    try:
        if out is not None:
            output.mkdir(parents=True)
        else:
            _keep_original(folder / 'metadata.yaml')
    except OSError as err:
        raise RecordingError(f'cannot create {output}: {err}') from err

    reports: list[FileRepair] = []
    channels: dict[str, _Channel] = {}
    schemas: dict[int, str] = {}
    embedded: dict[str, Any] | None = None
    context: dict[str, str] | None = None
    for path in files:
        try:
            found = _repair_file(path, None if out is None else output)
        except OSError as err:
            raise RecordingError(
                f'cannot write the repaired {path.name} into {output}: {err}'
            ) from err
        except ValueError as err:  # not an MCAP file at all
            raise RecordingError(f'{path}: {err}') from err
        reports.append(found.entry)
        schemas.update(found.schemas)
        for channel in found.channels.values():
            channels.setdefault(channel.topic, channel)
        if ROSBAG2_RECORD in found.records:
            text = found.records[ROSBAG2_RECORD].get('serialized_metadata', '')
            embedded = _read_yaml_text(text) or embedded
        if CONTEXT_RECORD in found.records:
            context = dict(found.records[CONTEXT_RECORD])

    metadata = _metadata(reports, channels, schemas, recorded, embedded, context)
    try:
        write_text(output / 'metadata.yaml', dump_metadata(metadata), fsync=True)
    except (OSError, HoistRigSimError) as err:
        raise RecordingError(f'cannot write {output / "metadata.yaml"}: {err}') from err
    return RepairReport(source, output, reports)


def _keep_original(metadata_yaml: Path) -> None:
    """Keep the bag's metadata.yaml as metadata.yaml.orig (.orig.1, ... when repaired again)."""
    if not metadata_yaml.exists():
        return
    kept = metadata_yaml.with_name(f'{metadata_yaml.name}.orig')
    number = 0
    while kept.exists():
        number += 1
        kept = metadata_yaml.with_name(f'{metadata_yaml.name}.orig.{number}')
    shutil.copy2(metadata_yaml, kept)


def _metadata(
    reports: list[FileRepair],
    channels: dict[str, _Channel],
    schemas: dict[int, str],
    recorded: dict[str, Any] | None,
    embedded: dict[str, Any] | None,
    context: dict[str, str] | None,
) -> dict[str, Any]:
    """metadata.yaml of the repaired bag: the counts found, the recording's own settings."""
    known = embedded or recorded or {}
    version: Literal[8, 9] = 8 if known.get('version') == 8 else 9
    types: dict[str, str] = {}
    for topic_info in known.get('topics_with_message_count', []) or []:
        meta = topic_info.get('topic_metadata', {})
        types[str(meta.get('name'))] = str(meta.get('type'))
    counts: Counter[str] = Counter()
    for entry in reports:
        counts.update(entry.counts)
    topics = []
    for topic, channel in channels.items():
        try:
            qos = parse_qos_profiles(channel.metadata.get('offered_qos_profiles', ''))
        except (ValueError, yaml.YAMLError):
            qos = []
        topics.append(
            TopicEntry(
                topic,
                types.get(topic) or schemas.get(channel.schema_id, ''),
                qos,
                channel.metadata.get('topic_type_hash', ''),
                counts[topic],
            )
        )
    files = []
    for entry in reports:
        count = sum(entry.counts.values())
        start = entry.start_ns if count else NOT_SET
        files.append(FileEntry(entry.name, start, entry.end_ns - entry.start_ns, count))
    custom = context if context is not None else known.get('custom_data') or {}
    return bag_metadata(
        version=version,
        topics=topics,
        files=files,
        custom_data={str(k): str(v) for k, v in dict(custom).items()},
        ros_distro=str(known.get('ros_distro') or ''),
    )
