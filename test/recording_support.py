"""Bags for the recording tests: a 1 kHz IMU run, a disk that fills up, what is on disk."""

from __future__ import annotations

from collections.abc import Iterator
import errno
import io
import os
from pathlib import Path
import struct
from typing import Any

import lz4.frame
import numpy as np
from rosbags.typesys import Stores, get_typestore
import zstandard

from hoist_rig_sim import topics
from hoist_rig_sim.recording import BagWriter, OfferedQos
from hoist_rig_sim.recording.mcap_file import Op, scan_records

STORE = get_typestore(Stores.ROS2_JAZZY)
Float64 = STORE.types['std_msgs/msg/Float64']
Imu = STORE.types['sensor_msgs/msg/Imu']
Header = STORE.types['std_msgs/msg/Header']
Time = STORE.types['builtin_interfaces/msg/Time']
Quaternion = STORE.types['geometry_msgs/msg/Quaternion']
Vector3 = STORE.types['geometry_msgs/msg/Vector3']
START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 1_000_000  # 1 kHz
RELIABLE = OfferedQos(reliability='reliable')
BEST_EFFORT = OfferedQos(reliability='best_effort')


def imu_bytes(k: int) -> bytes:
    stamp = START_NS + k * PERIOD_NS
    message = Imu(
        Header(Time(stamp // 1_000_000_000, stamp % 1_000_000_000), 'sensor'),
        Quaternion(0.0, 0.0, 0.0, 1.0),
        np.array([-1.0] + [0.0] * 8),
        Vector3(0.0, 0.0, 0.0),
        np.array([-1.0] + [0.0] * 8),
        Vector3(9.81, 0.001 * k, 0.0),
        np.zeros(9),
    )
    return bytes(STORE.serialize_cdr(message, 'sensor_msgs/msg/Imu'))


def float_bytes(value: float) -> bytes:
    return bytes(STORE.serialize_cdr(Float64(data=value), 'std_msgs/msg/Float64'))


def write_run(path: Path, count: int, **options: Any) -> BagWriter:
    """A 1 kHz IMU and a 100 Hz command: `count` IMU samples."""
    bag = BagWriter(path, **options)
    bag.add_topic(topics.IMU, 'sensor_msgs/msg/Imu', offered_qos=RELIABLE)
    bag.add_topic(topics.EXCITER_COMMAND, 'std_msgs/msg/Float64', offered_qos=[BEST_EFFORT])
    for k in range(count):
        bag.write(topics.IMU, START_NS + k * PERIOD_NS, imu_bytes(k))
        if k % 10 == 0:
            bag.write(topics.EXCITER_COMMAND, START_NS + k * PERIOD_NS, float_bytes(k * 1e-6))
    return bag


class FullDisk(io.RawIOBase):
    """A file that takes `capacity` bytes, then fails as a full disk does (ENOSPC)."""

    def __init__(self, path: Path, capacity: int) -> None:
        self._file = path.open('xb')
        self.capacity = capacity

    def writable(self) -> bool:
        return True

    def write(self, data: Any) -> int:
        room = self.capacity - self._file.tell()
        if room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        written = self._file.write(bytes(data[:room]))
        self._file.flush()
        return written

    def fileno(self) -> int:
        return self._file.fileno()

    def close(self) -> None:
        self._file.close()
        super().close()


def scanned_messages(path: Path) -> int:
    """Messages in the complete chunks on disk now (what a stream scan of the file finds)."""
    with path.open('rb') as stream:
        return sum(
            len(list(_chunk_messages(r.body)))
            for r in scan_records(stream, path.stat().st_size)
            if r.op == Op.CHUNK
        )


def _chunk_messages(body: bytes) -> Iterator[int]:
    (compression_length,) = struct.unpack_from('<I', body, 28)
    compression = body[32 : 32 + compression_length].decode()
    data = body[32 + compression_length + 8 :]
    if compression == 'zstd':
        records = zstandard.ZstdDecompressor().decompress(data)
    elif compression == 'lz4':
        records = lz4.frame.decompress(data)
    else:
        records = data
    offset = 0
    while offset < len(records):
        op, length = struct.unpack_from('<BQ', records, offset)
        if op == Op.MESSAGE:
            yield offset
        offset += 9 + length


def every_message(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """Every message of a bag by topic, as (log time ns, CDR bytes), read with rosbags."""
    from rosbags.rosbag2 import Reader

    messages: dict[str, list[tuple[int, bytes]]] = {}
    with Reader(bag) as reader:
        for connection, timestamp, data in reader.messages():
            messages.setdefault(connection.topic, []).append((timestamp, bytes(data)))
    return messages


def first_difference(a: Path, b: Path) -> str:
    """'' when two bags hold the same messages, in order, on every topic; else the first one."""
    first, second = every_message(a), every_message(b)
    if first.keys() != second.keys():
        return f'topics differ: {sorted(first)} vs {sorted(second)}'
    for topic in sorted(first):
        x, y = first[topic], second[topic]
        for k, (one, other) in enumerate(zip(x, y, strict=False)):
            if one != other:
                return f'{topic}: message {k} differs (log times {one[0]} and {other[0]} ns)'
        if len(x) != len(y):
            return f'{topic}: {len(x)} vs {len(y)} messages'
    return ''
