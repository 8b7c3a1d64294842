"""CDR messages of the rig's topics -> numpy arrays, vectorised where the rate is high.

A 10-minute run holds about 600 000 IMU samples (and as many exciter commands and applied
inputs): deserialising each one costs seconds. Messages of one topic whose variable-length parts
(frame_id, layout labels) have the same lengths put every fixed-size field at the same byte
offset, so such a group is read as one (count x length) byte array. The offsets follow the CDR
rules (little-endian, alignment relative to the 4-byte encapsulation header); each group is
checked against rosbags' deserialiser on its first and last message, and decoded message by
message where that check fails or the encoding is not little-endian CDR.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
import struct
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.analysis.bag_reader import RawTopic
from hoist_rig_sim.recording import RecordingError

__all__ = ['decode_float64', 'decode_imu', 'decode_joint_states', 'decode_multiarray']

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
_CDR_LE = (b'\x00\x01', b'\x00\x03')
_TYPESTORE: Any = None


def _typestore() -> Any:
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore

        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def deserialize(raw: RawTopic, data: bytes) -> Any:
    """One message of `raw` as a rosbags message object."""
    store = _typestore()
    if raw.msgtype not in store.types:
        raise RecordingError(f'{raw.topic}: unknown message type {raw.msgtype!r}')
    try:
        return store.deserialize_cdr(data, raw.msgtype)
    except Exception as err:  # rosbags raises assorted errors on a corrupt buffer
        raise RecordingError(f'{raw.topic}: cannot deserialise a {raw.msgtype}: {err}') from err


def _expect(raw: RawTopic, msgtype: str) -> None:
    if raw.msgtype and raw.msgtype != msgtype:
        raise RecordingError(f'{raw.topic}: expected {msgtype}, the bag has {raw.msgtype}')


def _align8(offset: int) -> int:
    """Offset (from the buffer's start) aligned to 8 relative to the CDR payload at 4."""
    return 4 + ((offset - 4 + 7) & ~7)


def _length_groups(data: Sequence[bytes]) -> list[NDArray[np.int64]]:
    """Indices of the buffers of each length (one group for a topic of fixed-size messages)."""
    lengths = np.fromiter(map(len, data), dtype=np.int64, count=len(data))
    values, inverse = np.unique(lengths, return_inverse=True)
    if len(values) == 1:
        return [np.arange(len(data))]
    return [np.flatnonzero(inverse == k) for k in range(len(values))]


def _little_endian(matrix: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Rows whose CDR encapsulation is little-endian (CDR_LE or PL_CDR_LE)."""
    return (matrix[:, 0] == 0) & ((matrix[:, 1] == 1) | (matrix[:, 1] == 3))


def _matrix(data: Sequence[bytes], indices: NDArray[np.int64]) -> NDArray[np.uint8]:
    joined = b''.join([data[k] for k in indices.tolist()])
    return np.frombuffer(joined, dtype=np.uint8).reshape(len(indices), -1)


def _doubles(matrix: NDArray[np.uint8], offset: int, count: int) -> FloatArray:
    return np.ascontiguousarray(matrix[:, offset : offset + 8 * count]).view('<f8')


def _uint32(matrix: NDArray[np.uint8], offset: int) -> NDArray[np.int64]:
    return np.ascontiguousarray(matrix[:, offset : offset + 4]).view('<u4')[:, 0].astype(np.int64)


def decode_imu(raw: RawTopic) -> tuple[IntArray, FloatArray]:
    """Header stamps (ns, exact integers) and linear_acceleration (N x 3) (m/s^2)."""
    _expect(raw, 'sensor_msgs/msg/Imu')
    count = len(raw.data)
    stamps = np.empty(count, dtype=np.int64)
    accel = np.empty((count, 3))

    for group in _length_groups(raw.data):
        if len(raw.data[group[0]]) < 16:
            _deserialize_imu(raw, group, stamps, accel)
            continue
        whole = _matrix(raw.data, group)
        usable = _little_endian(whole)
        names = _uint32(whole, 12)
        _deserialize_imu(raw, group[~usable], stamps, accel)
        for name_length in np.unique(names[usable]).tolist():
            inside = usable & (names == name_length)
            if inside.all():  # the usual case: no copy of the whole matrix (~0.5 s for 10 min)
                indices, matrix = group, whole
            else:
                indices, matrix = group[inside], whole[inside]
            offset = _align8(16 + int(name_length)) + 200  # orientation, 2 covariances, gyro
            if offset + 24 > matrix.shape[1]:
                _deserialize_imu(raw, indices, stamps, accel)
                continue
            sec = np.ascontiguousarray(matrix[:, 4:8]).view('<i4')[:, 0].astype(np.int64)
            nanosec = _uint32(matrix, 8)
            values = _doubles(matrix, offset, 3)
            if all(
                _imu_matches(deserialize(raw, raw.data[indices[k]]), sec[k], nanosec[k], values[k])
                for k in (0, -1)
            ):
                stamps[indices] = sec * 1_000_000_000 + nanosec
                accel[indices] = values
            else:
                _deserialize_imu(raw, indices, stamps, accel)
    return stamps, accel


def _deserialize_imu(
    raw: RawTopic, indices: NDArray[np.int64], stamps: IntArray, accel: FloatArray
) -> None:
    """The slow path: rosbags' deserialiser, message by message."""
    for k in indices.tolist():
        message = deserialize(raw, raw.data[k])
        stamps[k] = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        a = message.linear_acceleration
        accel[k] = (a.x, a.y, a.z)


def _imu_matches(message: Any, sec: int, nanosec: int, values: FloatArray) -> bool:
    a = message.linear_acceleration
    return (
        message.header.stamp.sec == sec
        and message.header.stamp.nanosec == nanosec
        and np.array_equal(np.array([a.x, a.y, a.z]), values, equal_nan=True)
    )


def decode_float64(raw: RawTopic) -> FloatArray:
    """The `data` of std_msgs/msg/Float64 messages."""
    _expect(raw, 'std_msgs/msg/Float64')
    values = np.empty(len(raw.data))
    for group in _length_groups(raw.data):
        usable = np.zeros(len(group), dtype=bool)
        if len(raw.data[group[0]]) >= 12:
            matrix = _matrix(raw.data, group)
            usable = _little_endian(matrix)
            values[group[usable]] = _doubles(matrix[usable], 4, 1)[:, 0]
        for k in group[~usable].tolist():
            values[k] = deserialize(raw, raw.data[k]).data
    return values


def decode_multiarray(raw: RawTopic) -> tuple[list[str], FloatArray]:
    """std_msgs/msg/Float64MultiArray: the labels of dim[0] (split at ',') and the rows.

    Every message must have the same number of entries; the labels are those of the first
    message (empty when it has no layout).
    """
    _expect(raw, 'std_msgs/msg/Float64MultiArray')
    if not raw.data:
        return [], np.empty((0, 0))
    first = deserialize(raw, raw.data[0])
    width = len(first.data)
    labels = first.layout.dim[0].label.split(',') if first.layout.dim else []
    rows = np.empty((len(raw.data), width))
    for index in _length_groups(raw.data):
        indices = index.tolist()
        start = len(raw.data[indices[0]]) - 8 * width
        sample = deserialize(raw, raw.data[indices[0]])
        if raw.data[indices[0]][:2] in _CDR_LE and len(sample.data) == width and start >= 8:
            matrix = _matrix(raw.data, index)
            # the entry count precedes the data, maybe with 4 bytes of padding between
            count_at = start - 4 if _uint32(matrix[:1], start - 4)[0] == width else start - 8
            if np.all(_uint32(matrix, count_at) == width):
                values = _doubles(matrix, start, width)
                last = deserialize(raw, raw.data[indices[-1]])
                if np.array_equal(values[0], sample.data, equal_nan=True) and np.array_equal(
                    values[-1], last.data, equal_nan=True
                ):
                    rows[index] = values
                    continue
        for k in indices:
            data = deserialize(raw, raw.data[k]).data
            if len(data) != width:
                raise RecordingError(
                    f'{raw.topic}: message {k} has {len(data)} entries, the first has {width}'
                )
            rows[k] = data
    return labels, rows


def decode_joint_states(raw: RawTopic) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
    """Header stamps (ns) and position, velocity, effort of the first joint (NaN if absent)."""
    _expect(raw, 'sensor_msgs/msg/JointState')
    count = len(raw.data)
    stamps = np.empty(count, dtype=np.int64)
    columns = np.full((3, count), np.nan)
    for group in _length_groups(raw.data):
        layout = _joint_layout(raw.data[group[0]]) if len(raw.data[group[0]]) >= 16 else None
        if layout is not None:
            matrix = _matrix(raw.data, group)
            counts_at, values_at = layout
            same = _little_endian(matrix) & np.all(
                [_uint32(matrix, at) == 1 for at in counts_at], axis=0
            )
            same &= _uint32(matrix, 12) == _uint32(matrix[:1], 12)[0]  # frame_id length
            if np.all(same):
                sec = np.ascontiguousarray(matrix[:, 4:8]).view('<i4')[:, 0].astype(np.int64)
                group_stamps = sec * 1_000_000_000 + _uint32(matrix, 8)
                group_values = [_doubles(matrix, at, 1)[:, 0] for at in values_at]
                checks = [
                    _joint_values(deserialize(raw, raw.data[group[k]]))
                    == (int(group_stamps[k]), *(float(v[k]) for v in group_values))
                    for k in (0, -1)
                ]
                if all(checks):
                    stamps[group] = group_stamps
                    for row, values in enumerate(group_values):
                        columns[row, group] = values
                    continue
        for k in group.tolist():
            stamp, *joint = _joint_values(deserialize(raw, raw.data[k]))
            stamps[k] = stamp
            columns[:, k] = joint
    return stamps, columns[0], columns[1], columns[2]


def _joint_values(message: Any) -> tuple[float, ...]:
    """(stamp ns, position, velocity, effort of the first joint; NaN where absent)."""
    stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
    values = [float(v[0]) if len(v) else math.nan for v in (
        message.position, message.velocity, message.effort
    )]  # fmt: skip
    return (stamp, *values)


def _joint_layout(buffer: bytes) -> tuple[list[int], list[int]] | None:
    """Offsets of the three arrays' counts and first values in a one-joint JointState buffer.

    None unless position, velocity and effort each hold exactly one value (then a buffer of
    the same length, frame_id length and counts has them at the same offsets).
    """
    if buffer[:2] not in _CDR_LE:
        return None
    (name_length,) = struct.unpack_from('<I', buffer, 12)
    at = _align4(16 + name_length)
    (names,) = struct.unpack_from('<I', buffer, at)
    at += 4
    for _ in range(names):
        at = _align4(at)
        (length,) = struct.unpack_from('<I', buffer, at)
        at += 4 + length
    counts_at, values_at = [], []
    for _ in range(3):
        at = _align4(at)
        if at + 4 > len(buffer) or struct.unpack_from('<I', buffer, at)[0] != 1:
            return None
        counts_at.append(at)
        at = _align8(at + 4)
        values_at.append(at)
        at += 8
    return (counts_at, values_at) if at == len(buffer) else None


def _align4(offset: int) -> int:
    """Offset aligned to 4 relative to the CDR payload at 4."""
    return 4 + ((offset - 4 + 3) & ~3)
