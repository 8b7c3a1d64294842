"""A rosbag2 bag (MCAP storage) written from already serialised CDR messages, as rosbag2 does.

The folder holds `metadata.yaml` and `<bag>_0.mcap` (`_1`, ... when split), laid out as
rosbag2's SequentialWriter (rosbag2_cpp `src/rosbag2_cpp/writers/sequential_writer.cpp`) and MCAP
storage plugin (rosbag2_storage_mcap `src/mcap_storage.cpp`) write them: MCAP profile 'ros2',
schemas as rosbag2's full message text (encoding 'ros2msg'), messages 'cdr', each channel's
metadata `offered_qos_profiles` (the YAML text of the publishers' QoS) and `topic_type_hash`
(RIHS01), a 'rosbag2' metadata record with the serialised bag metadata at every file's open and
close, and metadata.yaml with the real `ros_distro` and the run's context in `custom_data`.
The context is also written as an MCAP metadata record named 'hoist_rig_sim'.

Crash safety: metadata.yaml exists from the open on (rewritten at each split and at the close),
and the open chunk is compressed, written and flushed (fsync) by an I/O thread at least every
`flush_interval_s`, so SIGKILL or a power loss costs at most that much of the recording;
`repair_bag` rebuilds the index and summary of a cut file. A write error (a full disk) stops
the writing, is raised by the next call, and leaves what was written recoverable.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping
import contextlib
from dataclasses import dataclass
import errno
import importlib.metadata
import os
from pathlib import Path
import queue
import subprocess
import threading
import time
from types import TracebackType
from typing import Any, BinaryIO, Literal

import yaml

from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.files import PathError, check_output_folder, write_text
from hoist_rig_sim.recording.bag_layout import (
    channel_metadata,
    failure_text,
    option_error,
    split_due,
    storage_file_name,
    write_file_records,
)
from hoist_rig_sim.recording.definitions import DefinitionError, message_definition
from hoist_rig_sim.recording.mcap_file import (
    ChunkBuilder,
    Compression,
    McapFileWriter,
)
from hoist_rig_sim.recording.metadata import (
    SERIALIZATION_FORMAT,
    FileEntry,
    TopicEntry,
    bag_metadata,
    dump_metadata,
    offered_qos_list,
)

__all__ = ['BagWriter', 'RecordingError', 'run_context']

BAG_VERSION: Literal[8, 9] = 9  # rosbag2 metadata version of Jazzy and Kilted
PACKAGE = 'hoist_rig_sim'
Opener = Callable[[Path], BinaryIO]


class RecordingError(HoistRigSimError, RuntimeError):
    """A bag cannot be created or written; the message names the bag and the cause."""


def _git_commit() -> str | None:
    """`git describe --always --dirty` of the checkout holding this module, where there is one."""
    here = Path(__file__).resolve().parent
    try:
        result = subprocess.run(
            ['git', '-C', str(here), 'describe', '--always', '--dirty', '--abbrev=40'],
            capture_output=True,
            text=True,
            timeout=5.0,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return result.stdout.strip() or None if result.returncode == 0 else None


def run_context() -> dict[str, str]:
    """What every bag records about the software: package version, git commit, RMW.

    The ROS release is metadata.yaml's own `ros_distro` (and the MCAP `rosbag2` record's), not
    repeated here.
    """
    context = {}
    with contextlib.suppress(importlib.metadata.PackageNotFoundError):
        context['package_version'] = importlib.metadata.version(PACKAGE)
    commit = _git_commit()
    if commit:
        context['git_commit'] = commit
    context['rmw_implementation'] = os.environ.get('RMW_IMPLEMENTATION', '') or 'rmw_fastrtps_cpp'
    return context


def _as_text(value: object) -> str:
    """custom_data values are strings (yaml.hpp): numbers as written, the rest as flow YAML."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (int, float)):
        return repr(value)
    text = yaml.safe_dump(value, default_flow_style=True, width=2**16)
    return text.removesuffix('\n...\n').strip()


@dataclass
class _Topic:
    channel_id: int
    schema_id: int
    entry: TopicEntry
    channel_metadata: dict[str, str]


class BagWriter:
    """Writes serialised messages into a new rosbag2 bag; refuses to overwrite one.

    Topics are added as they are discovered (`add_topic`). Use as a context manager, or call
    `close()`: the summary and the final metadata are written only then (a bag cut before it is
    repaired by `repair_bag`). `write` may be called from one thread at a time; the file I/O runs
    on the writer's own thread.

    Args:
        path: folder of the new bag; must not exist yet.
        metadata_version: 9 (Jazzy, Kilted; default) or 8 (also read by Humble).
        compression: MCAP chunk compression: 'zstd' (default), 'lz4' or 'none'.
        compression_level: zstd or lz4 level; default the fastest (rosbag2's 'zstd_fast').
        chunk_size: a chunk is closed when its messages reach this size (bytes).
        flush_interval_s: a chunk is closed, written and flushed at the latest this long (s)
            after its first message: what a crash can cost.
        fsync: flush each chunk to the disk (power loss), not only to the OS (SIGKILL).
        split_size: start the next file when one reaches this size (bytes); 0 = never.
        split_duration_s: start the next file when its messages span this long (s); 0 = never.
        custom_data: the run's context (parameters, seed, scenario, ...); values that are not
            strings are stored as YAML text. Package version, git commit and RMW are added.
        ros_distro: the ROS release; default the environment's ROS_DISTRO (as rosbag2).
        opener: opens each storage file for writing (binary); default `open(path, 'xb')`.

    Raises:
        RecordingError: the path exists, an option is invalid, or the bag cannot be created.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        metadata_version: Literal[8, 9] = BAG_VERSION,
        compression: Compression = 'zstd',
        compression_level: int | None = None,
        chunk_size: int = 1024 * 1024,
        flush_interval_s: float = 0.5,
        fsync: bool = True,
        split_size: int = 0,
        split_duration_s: float = 0.0,
        custom_data: Mapping[str, object] | None = None,
        ros_distro: str | None = None,
        opener: Opener | None = None,
    ) -> None:
        self.path = Path(path)
        problem = option_error(
            metadata_version=metadata_version,
            compression=compression,
            chunk_size=chunk_size,
            flush_interval_s=flush_interval_s,
            split_size=split_size,
            split_duration_s=split_duration_s,
        )
        if problem is not None:
            raise RecordingError(f'bag {self.path}: {problem}')
        try:
            check_output_folder(self.path, option='bag', new=True)
        except PathError as error:
            raise RecordingError(str(error)) from None
        self.metadata_version = metadata_version
        self.ros_distro = os.environ.get('ROS_DISTRO', '') if ros_distro is None else ros_distro
        self._compression: Compression = compression
        self._compression_level = compression_level
        self._chunk_size = chunk_size
        self._flush_interval_ns = int(flush_interval_s * 1e9)
        self._fsync = fsync
        self._split_size = split_size
        self._split_duration_ns = int(split_duration_s * 1e9)
        self._splitting = bool(split_size or split_duration_s)
        self._opener: Opener = opener or (lambda p: p.open('xb'))
        self.custom_data = run_context()
        self.custom_data.update({k: _as_text(v) for k, v in (custom_data or {}).items()})

        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, tuple[int, bytes]] = {}  # msgtype -> (id, full text)
        self._files: list[FileEntry] = []
        self._handed_counts: Counter[str] = Counter()
        self._channel_topics: dict[int, str] = {}
        self._lock = threading.Lock()
        self._chunk = ChunkBuilder()
        self._chunk_opened_ns = 0
        self._file_start_ns: int | None = None
        self.written_bytes = 0  # bytes in the storage files so far (I/O thread)
        self._closed_bytes = 0
        self._current_file_bytes = 0
        self.error: Exception | None = None  # the I/O thread's failure (OSError: the disk)
        self._closed = False
        self._queue: queue.Queue[tuple[str, Any]] = queue.Queue()
        self._file: McapFileWriter | None = None
        self._stream: BinaryIO | None = None
        try:
            self.path.mkdir(parents=True)
            self._files.append(FileEntry(storage_file_name(self.path, 0)))
            self._start_file(self._files[0].path)  # here: an unwritable folder fails at once
            self._write_metadata_yaml()
        except OSError as err:
            raise RecordingError(f'bag {self.path}: cannot create: {err}') from err
        self._thread = threading.Thread(target=self._io_loop, name='bag-writer', daemon=True)
        self._thread.start()

    # -- the caller's side ------------------------------------------------------------------

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type of every topic added so far."""
        return {name: topic.entry.msgtype for name, topic in self._topics.items()}

    @property
    def counts(self) -> Counter[str]:
        """Topic -> messages written so far (including the open chunk)."""
        with self._lock:
            counts = Counter(self._handed_counts)
            for channel_id, count in self._chunk.counts().items():
                counts[self._channel_topics[channel_id]] += count
        return counts

    @property
    def files(self) -> list[Path]:
        """The storage files so far."""
        return [self.path / entry.path for entry in self._files]

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        *,
        offered_qos: object = None,
        type_hash: str | None = None,
    ) -> None:
        """Record `topic` of type `msgtype` ('sensor_msgs/msg/Imu') from now on.

        Args:
            topic: topic name.
            msgtype: message type.
            offered_qos: the publishers' offered QoS: an OfferedQos, an rclpy QoSProfile, or a
                sequence of them (one per publisher); None = not known.
            type_hash: the publishers' RIHS01 type hash; default the installed type's.

        Raises:
            RecordingError: the type is unknown, or the bag is closed.
        """
        self._check_open()
        if topic in self._topics:
            return
        try:
            definition = message_definition(msgtype)
            profiles = offered_qos_list(offered_qos)
        except (DefinitionError, TypeError, ValueError) as err:
            raise RecordingError(f'bag {self.path}: topic {topic}: {err}') from err
        with self._lock:
            if msgtype not in self._schemas:
                self._schemas[msgtype] = (len(self._schemas) + 1, definition.text.encode())
                self._queue.put(('schema', msgtype))
            entry = TopicEntry(topic, msgtype, profiles, type_hash or definition.type_hash)
            added = _Topic(
                len(self._topics) + 1,
                self._schemas[msgtype][0],
                entry,
                channel_metadata(entry, self.metadata_version),
            )
            self._topics[topic] = added
            self._channel_topics[added.channel_id] = topic
            self._queue.put(('channel', topic))

    def write(
        self, topic: str, timestamp_ns: int, data: bytes, *, publish_time_ns: int | None = None
    ) -> None:
        """Append one CDR-serialised message of `topic` received at timestamp_ns (ns).

        Args:
            topic: an added topic.
            timestamp_ns: receive time (the MCAP log time) (ns).
            data: the serialised message.
            publish_time_ns: the publisher's send time (ns); default timestamp_ns.

        Raises:
            RecordingError: the bag is closed, the topic was not added, or the disk failed.
        """
        if self._closed or self.error is not None:
            self._check_open()
        added = self._topics.get(topic)
        if added is None:
            raise RecordingError(f'bag {self.path}: topic {topic} was not added')
        with self._lock:
            chunk = self._chunk
            if self._splitting and split_due(
                file_start_ns=self._file_start_ns,
                timestamp_ns=timestamp_ns,
                file_bytes=self._current_file_bytes + len(chunk.data),
                split_size=self._split_size,
                split_duration_ns=self._split_duration_ns,
            ):
                self._hand_over()
                self._files.append(FileEntry(storage_file_name(self.path, len(self._files))))
                self._current_file_bytes = 0
                self._queue.put(('split', self._files[-1].path))
                self._file_start_ns = None
                chunk = self._chunk
            if self._file_start_ns is None:
                self._file_start_ns = timestamp_ns
            now_ns = time.monotonic_ns()
            if chunk.count == 0:
                self._chunk_opened_ns = now_ns
            chunk.add(
                added.channel_id,
                timestamp_ns,
                timestamp_ns if publish_time_ns is None else publish_time_ns,
                data,
                0,  # mcap_storage.cpp: mcap_msg.sequence = 0
            )
            if (
                len(chunk.data) >= self._chunk_size
                or now_ns - self._chunk_opened_ns >= self._flush_interval_ns
            ):
                self._hand_over()

    def _hand_over(self) -> None:
        """Give the open chunk to the I/O thread (lock held)."""
        chunk = self._chunk
        if chunk.count == 0:
            return
        for channel_id, count in chunk.counts().items():
            self._handed_counts[self._channel_topics[channel_id]] += count
        entry = self._files[-1]
        if entry.message_count == 0:
            entry.starting_time_ns = chunk.start_ns
            entry.duration_ns = chunk.end_ns - chunk.start_ns
        else:
            end = max(entry.starting_time_ns + entry.duration_ns, chunk.end_ns)
            entry.starting_time_ns = min(entry.starting_time_ns, chunk.start_ns)
            entry.duration_ns = end - entry.starting_time_ns
        entry.message_count += chunk.count
        self._current_file_bytes += len(chunk.data)  # an estimate until the I/O thread counts
        self._chunk = ChunkBuilder()
        self._queue.put(('chunk', chunk))

    def update_custom_data(self, values: Mapping[str, object]) -> None:
        """Add or replace context entries (written into metadata.yaml and the MCAP records)."""
        with self._lock:
            self.custom_data.update({k: _as_text(v) for k, v in values.items()})

    def flush(self) -> None:
        """Write the open chunk now and wait until the I/O thread has written everything.

        Raises:
            RecordingError: writing failed (e.g. the disk is full).
        """
        self._check_open()
        with self._lock:
            self._hand_over()
        done = threading.Event()
        self._queue.put(('sync', done))
        while not done.wait(0.1) and self._thread.is_alive():
            pass
        self._check_open()

    def close(self) -> None:
        """Finish the bag (summary, metadata.yaml); a second call does nothing.

        Raises:
            RecordingError: writing failed before or during the close (e.g. the disk is full);
                what was written stays recoverable with `repair_bag`.
        """
        if self._closed:
            return
        self._closed = True
        with self._lock:
            self._hand_over()
        self._queue.put(('finish', None))
        self._thread.join()
        try:
            self._write_metadata_yaml()
        except OSError as err:
            if self.error is None:
                self.error = err
        if self.error is not None:
            raise self._failure()

    def _check_open(self) -> None:
        if self.error is not None:
            raise self._failure()
        if self._closed:
            raise RecordingError(f'bag {self.path} is closed')

    def _failure(self) -> RecordingError:
        return RecordingError(failure_text(self.path, self.error, self.written_bytes))

    def metadata(self) -> dict[str, Any]:
        """The bag's metadata (the mapping under `rosbag2_bagfile_information`)."""
        with self._lock:
            topics = []
            for name, topic in self._topics.items():
                topic.entry.message_count = self._handed_counts[name]
                topics.append(topic.entry)
            return bag_metadata(
                version=self.metadata_version,
                topics=topics,
                files=list(self._files),
                custom_data=dict(self.custom_data),
                ros_distro=self.ros_distro,
            )

    def _write_metadata_yaml(self) -> None:
        write_text(self.path / 'metadata.yaml', dump_metadata(self.metadata()), fsync=True)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:  # keep the first error; still finish what can be finished
            with contextlib.suppress(RecordingError):
                self.close()

    # -- the I/O thread ---------------------------------------------------------------------

    def _start_file(self, name: str) -> None:
        """Open a storage file: header, every schema and channel, the rosbag2 record."""
        stream = self._opener(self.path / name)
        self._stream = stream
        self._io_file = name
        self._file = McapFileWriter(
            stream,
            compression=self._compression,
            compression_level=self._compression_level,
            library=f'{PACKAGE}/{self.custom_data.get("package_version", "")}',
        )
        for msgtype in self._schemas:
            self._write_schema(msgtype)
        for topic in self._topics:
            self._write_channel(topic)
        write_file_records(self._file, self.metadata())
        self._sync()

    def _write_schema(self, msgtype: str) -> None:
        assert self._file is not None
        schema_id, text = self._schemas[msgtype]
        self._file.add_schema(schema_id, msgtype, 'ros2msg', text)

    def _write_channel(self, topic: str) -> None:
        assert self._file is not None
        added = self._topics[topic]
        self._file.add_channel(
            added.channel_id,
            added.schema_id,
            topic,
            SERIALIZATION_FORMAT,
            added.channel_metadata,
        )

    def _sync(self) -> None:
        assert self._stream is not None and self._file is not None
        self._stream.flush()
        if self._fsync:
            try:
                os.fsync(self._stream.fileno())
            except (AttributeError, ValueError, OSError) as err:  # a stream without a file
                if isinstance(err, OSError) and err.errno not in (errno.EINVAL, errno.EBADF):
                    raise
        self.written_bytes = self._closed_bytes + self._file.offset
        with self._lock:
            if self._io_file == self._files[-1].path:  # not yet split past this file
                self._current_file_bytes = self._file.offset

    def _finish_file(self) -> None:
        assert self._file is not None and self._stream is not None
        write_file_records(self._file, self.metadata())
        self._file.finish()
        self._sync()
        self._closed_bytes += self._file.offset
        self._stream.close()

    def _io_loop(self) -> None:
        period_s = self._flush_interval_ns / 1e9 / 10
        while True:
            try:
                op, argument = self._queue.get(timeout=period_s)
            except queue.Empty:
                with self._lock:
                    if (
                        self._chunk.count
                        and time.monotonic_ns() - self._chunk_opened_ns >= self._flush_interval_ns
                    ):
                        self._hand_over()
                continue
            if op == 'sync':
                argument.set()
                continue
            if self.error is not None:  # after a failure nothing more is written
                if op == 'finish':
                    return
                continue
            try:
                self._run(op, argument)
            except Exception as err:  # any failure: raised by the caller's next call
                self.error = err
            if op == 'finish':
                return

    def _run(self, op: str, argument: Any) -> None:
        assert self._file is not None
        if op == 'chunk':
            self._file.write_chunk(argument)
            self._sync()
        elif op == 'schema':
            self._write_schema(argument)
        elif op == 'channel':
            self._write_channel(argument)
        elif op == 'split':
            self._finish_file()
            self._start_file(argument)
            self._write_metadata_yaml()
        elif op == 'finish':
            self._finish_file()
