"""Read a rig bag into arrays: IMU, drive feedback, commands, rope state, applied inputs.

Any bag `bag_reader` reads: a rosbag2 folder written by `mcap_recorder`, by the simulator's own
`record.bag_path` or by `ros2 bag record -s mcap` (with or without metadata.yaml), a plain MCAP
file with the contract's topics, or (with `allow_truncated`) the complete chunks of a cut one.
The rope state and the applied inputs (std_msgs/Float64MultiArray) are split by the labels of
their layout (msg_docs/rig_simulator.md, `topics.APPLIED_INPUTS_LAYOUT`); IMU samples and joint
states are taken with their header stamps (exact integer ns), the commands (std_msgs/Float64,
no header) with their log times.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim import topics
from hoist_rig_sim.analysis.bag_reader import RawBag, bag_files, read_raw
from hoist_rig_sim.analysis.messages import (
    decode_float64,
    decode_imu,
    decode_joint_states,
    decode_multiarray,
)
from hoist_rig_sim.recording import RecordingError

__all__ = ['Recording', 'Series', 'read_recording']

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
IMU_TOPIC = topics.IMU
ROPE_STATE_TOPIC = topics.ROPE_STATE
READ_TOPICS = {
    topics.IMU,
    topics.ROPE_STATE,
    topics.JOINT_STATES,
    topics.SPEED_COMMAND,
    topics.EXCITER_COMMAND,
    topics.APPLIED_INPUTS,
}


@dataclass
class Series:
    """Values of one topic against time.

    Attributes:
        stamp_ns: header stamp or, for messages without a header, log time (ns).
        values: one value (or row) per message.
    """

    stamp_ns: IntArray
    values: FloatArray

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass
class Recording:
    """The arrays of one bag.

    Attributes:
        imu_stamp_ns: IMU header stamps (ns since the epoch of the clock), exact, sorted.
        imu: IMU linear acceleration (N x 3) (m/s^2), axes of the contract.
        rope: rope-state entry label -> values (per message), e.g. 'energy' (J), 'l' (m).
        counts: topic -> number of messages in the bag (readable part when truncated).
        joint_stamp_ns: sheave joint-state header stamps (ns).
        sheave_angle: sheave position (rad), positive paying out.
        sheave_speed: sheave velocity (rad/s).
        sheave_torque: sheave effort (N m).
        speed_command: motor speed setpoints (rad/s) at their log times.
        exciter_command: exciter commands (m) at their log times.
        applied: applied-input label -> values per sample (`topics.APPLIED_INPUTS_LAYOUT`:
            'stamp' s, 'motor_setpoint' rad/s, 'exciter_command' m, 'command_age' s); empty
            when the bag has none (any bag but the simulator's own).
        truncated: sentences saying where cut files end (empty for a complete bag).
        metadata: the bag's metadata.yaml (rosbag2_bagfile_information), empty without one.
    """

    imu_stamp_ns: IntArray
    imu: FloatArray
    rope: dict[str, FloatArray] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    joint_stamp_ns: IntArray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    sheave_angle: FloatArray = field(default_factory=lambda: np.empty(0))
    sheave_speed: FloatArray = field(default_factory=lambda: np.empty(0))
    sheave_torque: FloatArray = field(default_factory=lambda: np.empty(0))
    speed_command: Series = field(
        default_factory=lambda: Series(np.empty(0, dtype=np.int64), np.empty(0))
    )
    exciter_command: Series = field(
        default_factory=lambda: Series(np.empty(0, dtype=np.int64), np.empty(0))
    )
    applied: dict[str, FloatArray] = field(default_factory=dict)
    truncated: list[str] = field(default_factory=list)
    metadata: dict[str, object] = field(default_factory=dict)

    @property
    def imu_time(self) -> FloatArray:
        """IMU stamps in s from the first sample."""
        if not len(self.imu_stamp_ns):
            return np.empty(0)
        return (self.imu_stamp_ns - self.imu_stamp_ns[0]) * 1e-9

    @property
    def transverse_acceleration(self) -> FloatArray:
        """The recorded transverse accelerometer signal, linear_acceleration.y (m/s^2)."""
        return self.imu[:, 1]


def read_recording(
    path: str | Path, *, allow_truncated: bool = False, namespace: str | None = '/'
) -> Recording:
    """Read the rig's topics of the bag at `path`.

    Args:
        path: a bag folder or an MCAP file.
        allow_truncated: read the complete chunks of a cut file instead of refusing it.
        namespace: the rig's namespace ('/lab1': its topics are /lab1/hoist/...); `counts`
            keeps the names the bag holds, the series are the same as at the root. None: the
            namespace of the one IMU topic metadata.yaml lists (the root if it lists the root's,
            none or several).

    Raises:
        TruncatedBagError: a file of the bag is cut off (allow_truncated False); the message
            says what is readable.
        RecordingError: the bag cannot be read or a topic has an unexpected type; the message
            names it.
    """
    if namespace is None:
        namespace = recorded_namespace(bag_files(path)[1])
    names = {topics.in_namespace(topic, namespace): topic for topic in READ_TOPICS}
    raw = read_raw(path, topics=set(names), allow_truncated=allow_truncated)
    raw.topics = {names.get(name, name): data for name, data in raw.topics.items()}
    return recording_from_raw(raw)


def recorded_namespace(metadata: dict[str, object]) -> str:
    """The rig's namespace in a bag's metadata: that of its one IMU topic, else the root."""
    listed = metadata.get('topics_with_message_count')
    names = [
        str(entry.get('topic_metadata', {}).get('name', ''))
        for entry in (listed if isinstance(listed, list) else [])
        if isinstance(entry, dict)
    ]
    suffix = IMU_TOPIC  # '/hoist/sensor/imu': the IMU topic in any namespace ends so
    found = [name[: -len(suffix)] or '/' for name in names if name.endswith(suffix)]
    return found[0] if len(found) == 1 else '/'


def recording_from_raw(raw: RawBag) -> Recording:
    """Decode the rig's topics of a bag read by `bag_reader.read_raw`."""
    topics_read = raw.topics
    recording = Recording(
        imu_stamp_ns=np.empty(0, dtype=np.int64),
        imu=np.empty((0, 3)),
        counts=dict(raw.counts),
        truncated=list(raw.truncated),
        metadata=dict(raw.metadata),
    )
    if IMU_TOPIC in topics_read:
        stamps, accel = decode_imu(topics_read[IMU_TOPIC])
        order = np.argsort(stamps, kind='stable')
        recording.imu_stamp_ns, recording.imu = stamps[order], accel[order]
    if ROPE_STATE_TOPIC in topics_read:
        labels, rows = decode_multiarray(topics_read[ROPE_STATE_TOPIC])
        if rows.size and len(labels) != rows.shape[1]:
            raise RecordingError(
                f'{ROPE_STATE_TOPIC}: {len(labels)} labels for {rows.shape[1]} entries'
            )
        recording.rope = {label: rows[:, k].copy() for k, label in enumerate(labels)}
    if topics.JOINT_STATES in topics_read:
        stamps, angle, speed, torque = decode_joint_states(topics_read[topics.JOINT_STATES])
        order = np.argsort(stamps, kind='stable')
        recording.joint_stamp_ns = stamps[order]
        recording.sheave_angle = angle[order]
        recording.sheave_speed = speed[order]
        recording.sheave_torque = torque[order]
    for topic, name in (
        (topics.SPEED_COMMAND, 'speed_command'),
        (topics.EXCITER_COMMAND, 'exciter_command'),
    ):
        if topic in topics_read:
            message = topics_read[topic]
            series = Series(np.array(message.log_time_ns, dtype=np.int64), decode_float64(message))
            setattr(recording, name, series)
    if topics.APPLIED_INPUTS in topics_read:
        labels, rows = decode_multiarray(topics_read[topics.APPLIED_INPUTS])
        layout = list(topics.APPLIED_INPUTS_LAYOUT)
        if rows.size and rows.shape[1] != len(layout):
            raise RecordingError(
                f'{topics.APPLIED_INPUTS}: {rows.shape[1]} entries per message, expected '
                f'{len(layout)} ({",".join(layout)})'
            )
        if rows.size:
            order = np.argsort(rows[:, 0], kind='stable')
            recording.applied = {label: rows[order, k].copy() for k, label in enumerate(layout)}
    return recording
