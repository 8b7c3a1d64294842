"""A rig's recorded run as numpy arrays on one time base (the test kit's `RigData`), and its plot.

ROS-free: `read_rig_data` reads the rig's own bag (`hoist_rig_sim.analysis`), `plot_run` draws
three small panels of a run (a failing test's report carries one).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from hoist_rig_sim.analysis import Recording

__all__ = ['RigData', 'plot_run', 'read_rig_data']

NS_PER_S = 1_000_000_000
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RigData:
    """The recorded run as numpy arrays; every `*_time` and 'time' in s of rig time.

    One time base: rig time since the simulator started (resets do not restart it), as
    `RigState.time`. The stamps as published stay beside it ('stamp': wall-clock epoch seconds
    in real time, rig time in lockstep or on simulated time); `origin` is the stamp of rig time 0.

    Attributes:
        imu_time: IMU sample times (s), exactly 1 / accelerometer.rate apart.
        imu: linear acceleration (N x 3) (m/s^2): x down the rope, y transverse, z.
        joint_time: joint-state times (s).
        joint_position: sheave angle (rad), 0 at the top, + paying out.
        joint_velocity: sheave speed (rad/s).
        joint_effort: sheave torque (N m).
        rope: rope-state entry label -> values, e.g. 'l' (m), 'energy' (J), 'fault' (code), and
            'time' (s, rig time; the entry 't' restarts at each reset).
        applied: per sample, the inputs the simulator applied: 'time' (s, rig time), 'stamp'
            (s, as published), 'motor_setpoint' (rad/s), 'exciter_command' (m), 'command_age'
            (s).
        recording: everything read from the bag (`hoist_rig_sim.analysis.Recording`).
        origin: the stamp (s) of rig time 0.
    """

    imu_time: FloatArray
    imu: FloatArray
    joint_time: FloatArray
    joint_position: FloatArray
    joint_velocity: FloatArray
    joint_effort: FloatArray
    rope: dict[str, FloatArray]
    applied: dict[str, FloatArray]
    recording: Recording
    origin: float = 0.0


def read_rig_data(bag: Path, *, namespace: str = '/') -> RigData:
    """The rig's recorded run (its own bag, the rig in `namespace`) as RigData."""
    from hoist_rig_sim.analysis import read_recording

    recording = read_recording(bag, namespace=namespace)
    rope = dict(recording.rope)
    applied = dict(recording.applied)
    origin_ns = 0  # the stamp of rig time 0: the first rope state's stamp minus its time
    if len(rope.get('stamp', ())):
        origin_ns = round((rope['stamp'][0] - rope['t'][0]) * NS_PER_S)
    origin_s = origin_ns / NS_PER_S
    for entries in (rope, applied):
        if 'stamp' in entries:
            entries['time'] = _rig_time(entries['stamp'], origin_ns)

    def seconds(stamps_ns: NDArray[np.int64]) -> FloatArray:
        return (stamps_ns - origin_ns) / NS_PER_S

    return RigData(
        imu_time=seconds(recording.imu_stamp_ns),
        imu=recording.imu,
        joint_time=seconds(recording.joint_stamp_ns),
        joint_position=recording.sheave_angle,
        joint_velocity=recording.sheave_speed,
        joint_effort=recording.sheave_torque,
        rope=rope,
        applied=applied,
        recording=recording,
        origin=origin_s,
    )


def _rig_time(stamps_s: FloatArray, origin_ns: int) -> FloatArray:
    """Stamps (s, float64) as rig time (s): to the ns, then from the origin (no 0.2 us loss)."""
    return (np.round(stamps_s * NS_PER_S).astype(np.int64) - origin_ns) / NS_PER_S


def plot_run(series: Mapping[str, FloatArray], path: Path) -> Path:
    """Three small panels over rig time: transverse acceleration, length, both commands."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    figure, (accel, length, commands) = plt.subplots(3, 1, figsize=(6.4, 5.6), sharex=True)
    try:
        accel.plot(series['imu_time'], series['accel'], linewidth=0.5)
        accel.set_ylabel('a_y (m/s^2)')
        length.plot(series['rope_time'], series['length'])
        length.set_ylabel('l (m)')
        commands.plot(series['command_time'], series['motor_setpoint'], label='motor (rad/s)')
        commands.set_ylabel('motor (rad/s)')
        exciter = commands.twinx()
        exciter.plot(
            series['command_time'], 1e3 * series['exciter_command'], color='C1', linewidth=0.5
        )
        exciter.set_ylabel('exciter (mm)')
        commands.set_xlabel('rig time (s)')
        figure.tight_layout()
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=72)
    finally:
        plt.close(figure)
    return path
