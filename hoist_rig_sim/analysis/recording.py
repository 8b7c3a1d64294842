"""Read a rig bag (rosbag2, MCAP or SQLite storage) into arrays, with rosbags.

The rope state (`/hoist/rope/state`, std_msgs/Float64MultiArray) is split by the labels of its
layout (msg_docs/rig_simulator.md); IMU samples are taken with their header stamps.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.typesys import Stores, get_typestore

from hoist_rig_sim import topics
from hoist_rig_sim.recording import RecordingError

FloatArray = NDArray[np.float64]
IMU_TOPIC = topics.IMU
ROPE_STATE_TOPIC = topics.ROPE_STATE


@dataclass
class Recording:
    """The arrays of one bag.

    Attributes:
        imu_stamp_ns: IMU header stamps (ns since the epoch of the clock), exact.
        imu: IMU linear acceleration (N x 3) (m/s^2), axes of the contract.
        rope: rope-state entry label -> values (per message), e.g. 'energy' (J), 'l' (m).
        counts: topic -> number of messages in the bag.
    """

    imu_stamp_ns: NDArray[np.int64]
    imu: FloatArray
    rope: dict[str, FloatArray] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)


def read_recording(path: str | Path) -> Recording:
    """Read the IMU samples and the rope state of the bag at `path`.

    Raises:
        RecordingError: the bag cannot be read; the message names it.
    """
    typestore = get_typestore(Stores.ROS2_JAZZY)
    stamps: list[int] = []
    accelerations: list[tuple[float, float, float]] = []
    rope_rows: list[list[float]] = []
    labels: list[str] = []
    counts: dict[str, int] = defaultdict(int)
    try:
        with Reader(Path(path)) as reader:
            for connection, _, raw in reader.messages():
                counts[connection.topic] += 1
                if connection.topic == IMU_TOPIC:
                    imu = typestore.deserialize_cdr(raw, connection.msgtype)
                    stamps.append(imu.header.stamp.sec * 1_000_000_000 + imu.header.stamp.nanosec)
                    a = imu.linear_acceleration
                    accelerations.append((a.x, a.y, a.z))
                elif connection.topic == ROPE_STATE_TOPIC:
                    state = typestore.deserialize_cdr(raw, connection.msgtype)
                    labels = state.layout.dim[0].label.split(',')
                    rope_rows.append(list(state.data))
    except (ReaderError, OSError) as err:
        raise RecordingError(f'bag {path}: cannot read: {err}') from err
    rope = np.array(rope_rows, dtype=float).reshape(len(rope_rows), len(labels))
    return Recording(
        imu_stamp_ns=np.array(stamps, dtype=np.int64),
        imu=np.array(accelerations, dtype=float).reshape(-1, 3),
        rope={label: rope[:, k] for k, label in enumerate(labels)},
        counts=dict(counts),
    )
