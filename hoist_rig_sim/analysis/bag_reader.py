"""The raw messages of a bag: rosbag2 folders (with or without metadata.yaml) and MCAP files.

Every MCAP file is read in file order as a stream (the way `repair_bag` recovers a cut file):
the records outside chunks one by one and every complete chunk whole, so a file cut off by a
crash still gives everything up to its last complete chunk. A file that ends before its footer
is *truncated*; `read_raw(..., allow_truncated=False)` refuses it with a `TruncatedBagError`
that says what is readable (messages and seconds per topic).

Where the files are: a `.mcap` file is read as it is; a folder with metadata.yaml is read
through its `relative_file_paths`, a folder without (or whose listed files are missing) through
its `*.mcap` files in the order of their split index (`<bag>_0.mcap`, `<bag>_1.mcap`, ...). A
folder of SQLite (`.db3`) storage is read with rosbags.

No ROS import: message types come from the MCAP schemas (ros2msg) and rosbags' type store.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
import re
import struct

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Channel, Metadata, Schema
import numpy as np
import yaml

from hoist_rig_sim.recording import RecordingError
from hoist_rig_sim.recording.bag_layout import CONTEXT_RECORD

__all__ = ['RawBag', 'RawTopic', 'TruncatedBagError', 'bag_files', 'read_raw']

_MAGIC = b'\x89MCAP0\r\n'
_FOOTER_OPCODE = 0x02
_CHUNK_OPCODE = 0x06
# summary and index records: repeats of what the data section holds
_SKIPPED_OPCODES = frozenset((0x07, 0x08, 0x09, 0x0A, 0x0B, 0x0D, 0x0E))
_METADATA_OPCODE = 0x0C
# the MCAP metadata record BagWriter puts the run's custom_data in
_MESSAGE_OPCODE = 0x05
_SCHEMA_OPCODE = 0x03
_CHANNEL_OPCODE = 0x04
_RECORD_HEAD = struct.Struct('<BQ')
_MESSAGE_HEAD = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
_SPLIT_INDEX = re.compile(r'_(\d+)\.mcap$')


class TruncatedBagError(RecordingError):
    """A bag file ends before its MCAP footer; the message says what is readable."""

    def __init__(self, message: str, bag: RawBag) -> None:
        super().__init__(message)
        self.bag = bag


@dataclass
class RawTopic:
    """The messages of one topic, in the order of their log times.

    Attributes:
        topic: topic name.
        msgtype: ROS message type, e.g. 'sensor_msgs/msg/Imu'.
        schema: the ros2msg definition embedded in the file ('' if none).
        encoding: message encoding ('cdr').
        log_time_ns: log (receive) time of each message (ns).
        data: the serialised messages.
    """

    topic: str
    msgtype: str
    schema: str = ''
    encoding: str = 'cdr'
    log_time_ns: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)

    def seconds(self) -> float:
        """Log-time span of the messages (s)."""
        if len(self.log_time_ns) < 2:
            return 0.0
        return (max(self.log_time_ns) - min(self.log_time_ns)) * 1e-9


@dataclass
class RawBag:
    """What a bag holds, topic by topic.

    Attributes:
        path: the bag (folder or file) as given.
        files: the files read, in order.
        topics: topic name -> its messages (only the topics asked for, when asked).
        counts: topic name -> number of messages readable (every topic).
        truncated: per cut file, a sentence saying where it ends ('' for none).
        metadata: the bag's metadata.yaml as a mapping (empty without one).
    """

    path: Path
    files: list[Path]
    topics: dict[str, RawTopic] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    truncated: list[str] = field(default_factory=list)
    metadata: dict[str, object] = field(default_factory=dict)

    def readable_summary(self) -> str:
        """'topic: N messages (S s), ...' for the topics read."""
        parts = []
        for name in sorted(self.counts):
            raw = self.topics.get(name)
            seconds = f' ({raw.seconds():.3f} s)' if raw is not None else ''
            parts.append(f'{name}: {self.counts[name]} messages{seconds}')
        return ', '.join(parts) if parts else 'no complete message'


def bag_files(path: str | Path) -> tuple[list[Path], dict[str, object]]:
    """The storage files of the bag at `path` and its metadata (empty without metadata.yaml).

    Raises:
        RecordingError: the path does not exist or holds no bag file.
    """
    path = Path(path)
    if path.is_file():
        return [path], {}
    if not path.is_dir():
        raise RecordingError(f'bag {path}: no such file or folder')
    metadata: dict[str, object] = {}
    listed: list[Path] = []
    metadata_file = path / 'metadata.yaml'
    if metadata_file.is_file():
        try:
            document = yaml.safe_load(metadata_file.read_text(encoding='utf-8'))
        except (OSError, yaml.YAMLError) as err:
            raise RecordingError(f'bag {path}: cannot read metadata.yaml: {err}') from err
        info = document.get('rosbag2_bagfile_information') if isinstance(document, dict) else None
        if isinstance(info, dict):
            metadata = info
            relative = info.get('relative_file_paths') or []
            listed = [path / str(name) for name in relative if (path / str(name)).is_file()]
    if listed:
        return listed, metadata
    found = sorted(path.glob('*.mcap'), key=_split_order) or sorted(path.glob('*.db3'))
    if not found:
        raise RecordingError(f'bag {path}: no .mcap (or .db3) file in the folder')
    return found, metadata


def _split_order(file: Path) -> tuple[int, str]:
    match = _SPLIT_INDEX.search(file.name)
    return (int(match.group(1)) if match else -1, file.name)


def read_raw(
    path: str | Path, *, topics: set[str] | None = None, allow_truncated: bool = False
) -> RawBag:
    """Read the messages of `topics` (None: all) of the bag at `path`, sorted by log time.

    Raises:
        TruncatedBagError: a file is cut off and allow_truncated is False; the message and
            the `bag` attribute say what is readable.
        RecordingError: the bag cannot be read; the message names the file and the cause.
    """
    files, metadata = bag_files(path)
    bag = RawBag(path=Path(path), files=files, metadata=metadata)
    if any(file.suffix == '.db3' for file in files):
        _read_sqlite(files[0].parent, bag, topics)  # rosbags reads the folder's files together
    else:
        for file in files:
            _read_mcap(file, bag, topics)
    for raw in bag.topics.values():
        _sort_by_log_time(raw)
    if bag.truncated and not allow_truncated:
        raise TruncatedBagError(
            f'bag {path}: {"; ".join(bag.truncated)}. Readable (complete chunks): '
            f'{bag.readable_summary()}. Repair it with repair_bag, or pass --allow-truncated '
            'to use the readable part',
            bag,
        )
    return bag


def _sort_by_log_time(raw: RawTopic) -> None:
    times = np.array(raw.log_time_ns, dtype=np.int64)
    if np.all(times[1:] >= times[:-1]):
        return
    order = np.argsort(times, kind='stable').tolist()
    raw.log_time_ns = times[order].tolist()
    raw.data = [raw.data[k] for k in order]


class _Channels:
    """Channel id -> RawTopic (None for topics not wanted), per file."""

    def __init__(self, bag: RawBag, wanted: set[str] | None) -> None:
        self.bag = bag
        self.wanted = wanted
        self.schemas: dict[int, Schema] = {}
        self.by_id: dict[int, RawTopic | None] = {}
        self.topic_of: dict[int, str] = {}
        self.skipped: dict[int, int] = {}  # channel id -> messages of topics not wanted
        self.before: dict[int, int] = {}  # channel id -> messages its topic had from other files

    def add_schema(self, schema: Schema) -> None:
        self.schemas[schema.id] = schema

    def add_channel(self, channel: Channel) -> None:
        schema = self.schemas.get(channel.schema_id)
        if channel.id in self.topic_of:
            return  # the same channel again (a copy in the summary, or a chunk's repeat)
        self.topic_of[channel.id] = channel.topic
        self.bag.counts.setdefault(channel.topic, 0)
        if self.wanted is not None and channel.topic not in self.wanted:
            self.by_id[channel.id] = None
            return
        raw = self.bag.topics.get(channel.topic)
        if raw is None:
            raw = RawTopic(
                topic=channel.topic,
                msgtype=schema.name if schema is not None else '',
                schema=schema.data.decode('utf-8', 'replace') if schema is not None else '',
                encoding=channel.message_encoding,
            )
            self.bag.topics[channel.topic] = raw
        self.by_id[channel.id] = raw
        self.before[channel.id] = len(raw.log_time_ns)

    def add_message(self, channel_id: int, log_time: int, data: bytes) -> None:
        target = self.by_id.get(channel_id)
        if target is not None:
            target.log_time_ns.append(log_time)
            target.data.append(data)
        else:
            self.skipped[channel_id] = self.skipped.get(channel_id, 0) + 1

    def count(self) -> None:
        """Add this file's messages per topic to the bag's counts."""
        counted: dict[int, int] = dict(self.skipped)
        for channel_id, target in self.by_id.items():
            if target is not None:
                counted[channel_id] = len(target.log_time_ns) - self.before.get(channel_id, 0)
        for channel_id, number in counted.items():
            topic = self.topic_of.get(channel_id)
            if topic is not None:
                self.bag.counts[topic] = self.bag.counts.get(topic, 0) + number


def _read_mcap(file: Path, bag: RawBag, wanted: set[str] | None) -> None:
    """Read one MCAP file record by record in file order; note where a cut file ends.

    Chunks are parsed here (`_read_chunk`); message indexes and the summary are skipped
    unread (they only repeat what the chunks hold).
    """
    channels = _Channels(bag, wanted)
    try:
        _scan(file, bag, channels)
    finally:
        channels.count()


def _scan(file: Path, bag: RawBag, channels: _Channels) -> None:
    try:
        size = file.stat().st_size
        with file.open('rb') as stream:
            if stream.read(8) != _MAGIC:
                raise RecordingError(f'bag file {file}: not an MCAP file (no MCAP magic)')
            while True:
                head = stream.read(9)
                if len(head) < 9:
                    break
                opcode, length = _RECORD_HEAD.unpack(head)
                if opcode in _SKIPPED_OPCODES:
                    stream.seek(length, 1)
                    continue
                if opcode == _FOOTER_OPCODE:
                    return  # complete: the summary after the data is not needed
                body = stream.read(length)
                if len(body) < length:
                    break
                if opcode == _CHUNK_OPCODE:
                    _read_chunk(body, channels)
                elif opcode == _MESSAGE_OPCODE:
                    channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(body, 0)
                    channels.add_message(channel_id, log_time, body[22:])
                elif opcode == _SCHEMA_OPCODE:
                    channels.add_schema(Schema.read(ReadDataStream(BytesIO(body))))
                elif opcode == _CHANNEL_OPCODE:
                    channels.add_channel(Channel.read(ReadDataStream(BytesIO(body))))
                elif opcode == _METADATA_OPCODE:
                    record = Metadata.read(ReadDataStream(BytesIO(body)))
                    if record.name == CONTEXT_RECORD:  # a plain file still says its context
                        bag.metadata.setdefault('custom_data', dict(record.metadata))
    except OSError as err:
        raise RecordingError(f'bag file {file}: cannot read: {err}') from err
    except (McapError, struct.error, ValueError, EOFError) as err:
        bag.truncated.append(f'{file.name} is corrupt after its complete records ({err})')
        return
    bag.truncated.append(f'{file.name} is cut off ({size} bytes, no MCAP footer)')


def _read_chunk(body: bytes, channels: _Channels) -> None:
    """Parse the records of one chunk record; messages without building a record object each."""
    (name_length,) = struct.unpack_from('<I', body, 28)
    compression = body[32 : 32 + name_length].decode()
    at = 32 + name_length
    (records_length,) = struct.unpack_from('<Q', body, at)
    records = body[at + 8 : at + 8 + records_length]
    if compression == 'zstd':
        import zstandard

        (uncompressed_size,) = struct.unpack_from('<Q', body, 16)
        data = zstandard.ZstdDecompressor().decompress(records, max_output_size=uncompressed_size)
    elif compression == 'lz4':
        import lz4.frame

        data = lz4.frame.decompress(records)
    elif compression == '':
        data = records
    else:
        raise ValueError(f'unsupported chunk compression {compression!r}')
    end = len(data)
    offset = 0
    record_head = _RECORD_HEAD.unpack_from
    message_head = _MESSAGE_HEAD.unpack_from
    targets = channels.by_id
    skipped = channels.skipped
    while offset < end:
        opcode, length = record_head(data, offset)
        body_at = offset + 9
        offset = body_at + length
        if opcode == _MESSAGE_OPCODE:
            channel_id, _, log_time, _ = message_head(data, body_at)
            target = targets.get(channel_id)
            if target is not None:
                target.log_time_ns.append(log_time)
                target.data.append(data[body_at + 22 : offset])
            else:
                skipped[channel_id] = skipped.get(channel_id, 0) + 1
        elif opcode == _SCHEMA_OPCODE:
            channels.add_schema(Schema.read(ReadDataStream(BytesIO(data[body_at:offset]))))
        elif opcode == _CHANNEL_OPCODE:
            channels.add_channel(Channel.read(ReadDataStream(BytesIO(data[body_at:offset]))))


def _read_sqlite(folder: Path, bag: RawBag, wanted: set[str] | None) -> None:
    from rosbags.rosbag2 import Reader, ReaderError

    try:
        with Reader(folder) as reader:
            for connection, timestamp, data in reader.messages():
                topic = connection.topic
                bag.counts[topic] = bag.counts.get(topic, 0) + 1
                if wanted is not None and topic not in wanted:
                    continue
                raw = bag.topics.setdefault(topic, RawTopic(topic, connection.msgtype))
                raw.log_time_ns.append(timestamp)
                raw.data.append(bytes(data))
    except (ReaderError, OSError) as err:
        raise RecordingError(f'bag {folder}: cannot read: {err}') from err
