"""A chirp across the rope's first natural frequency shows the resonance (lockstep, graph).

`rig_simulator` holds the rope at rest at 3 m (first natural frequency f1 = 9.9 Hz, the second
19.8 Hz) and waits in lockstep for `signal_generator`, which sweeps the exciter linearly from
5 Hz to 15 Hz in 20 s. The accelerometer's transverse signal grows fastest where the chirp's
instantaneous frequency crosses f1 (passage through resonance), and is several times larger a
second after the crossing than a second before.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rclpy.qos import QoSProfile
from ros_support import GraphProbe, NodeProcess, ros_args
from scipy import signal
from sensor_msgs.msg import JointState

from hoist_rig_sim import topics
from hoist_rig_sim.control.waveforms import Chirp
from hoist_rig_sim.model.galerkin import RopeModel
from hoist_rig_sim.model.parameters import RigParameters

LENGTH = 3.0
F0, F1, SWEEP, AMPLITUDE = 5.0, 15.0, 20.0, 2e-4
PERIOD = 0.01


def transverse_accelerations(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """(stamp s, linear_acceleration.y m/s^2) of every IMU sample, read with rosbags."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    stamps, values = [], []
    with Reader(bag) as reader:
        imu = [c for c in reader.connections if c.topic == topics.IMU]
        for connection, _timestamp, data in reader.messages(connections=imu):
            message = typestore.deserialize_cdr(data, connection.msgtype)
            stamps.append(message.header.stamp.sec + message.header.stamp.nanosec * 1e-9)
            values.append(message.linear_acceleration.y)
    return np.array(stamps), np.array(values)


def test_a_chirp_across_the_first_natural_frequency_shows_the_resonance(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    natural = RopeModel(RigParameters()).natural_frequencies(LENGTH)
    assert F0 < natural[0] < F1 < natural[1]
    bag = tmp_path / 'chirp'
    simulator = ros_args(
        lockstep__enabled='true',
        lockstep__period=PERIOD,
        lockstep__topics=f"['{topics.EXCITER_COMMAND}']",
        initial_length=LENGTH,
        record__bag_path=str(bag),
    )
    generator = ros_args(
        lockstep__enabled='true',
        publish_rate=1 / PERIOD,
        waveform='chirp_linear',
        amplitude=AMPLITUDE,
        frequency=F0,
        chirp__end_frequency=F1,
        chirp__sweep_time=SWEEP,
        gate__fade_time=0.5,
    )
    with GraphProbe() as probe:
        latest = [0.0]

        def on_joint(message: JointState) -> None:
            latest[0] = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9

        probe.node.create_subscription(
            JointState, topics.JOINT_STATES, on_joint, QoSProfile(depth=100)
        )
        with (
            NodeProcess('signal_generator', generator, ros_env),
            NodeProcess('rig_simulator', simulator, ros_env) as sim,
        ):
            assert probe.spin_until(lambda: latest[0] >= SWEEP + 0.5, 240.0), sim.output()
            code, _ = sim.interrupt(timeout_s=20.0)
            assert code == 0

    t, accel = transverse_accelerations(bag)
    rate = 1.0 / np.median(np.diff(t))
    frequency = Chirp(AMPLITUDE, F0, F1, SWEEP).instantaneous_frequency(t)
    # Envelope of the response (Hilbert), smoothed over 1 s; its growth rate d ln(env) / dt
    # over 1 s. The undamped rope keeps ringing after the passage and approaches its second
    # mode at the end of the sweep, so the level alone does not peak at f1: the growth does.
    window = round(rate)
    envelope = np.convolve(np.abs(signal.hilbert(accel)), np.ones(window) / window, 'same')
    half = window // 2
    growth = np.full(t.shape, -np.inf)
    growth[half:-half] = np.log(envelope[2 * half :] / envelope[: -2 * half]) * rate / (2 * half)
    growth[(t < 1.5) | (t > SWEEP - 0.5)] = -np.inf  # past the fade-in, within the sweep
    fastest = int(np.argmax(growth))
    assert abs(frequency[fastest] - natural[0]) <= 0.1 * natural[0], (
        f'the response grows fastest at {frequency[fastest]:.2f} Hz, f1 = {natural[0]:.2f} Hz'
    )
    elsewhere = np.abs(frequency - natural[0]) > 0.15 * natural[0]
    assert growth[fastest] >= 1.3 * np.max(growth[elsewhere])
    crossing = int(np.argmin(np.abs(frequency - natural[0])))
    before, after = envelope[crossing - window], envelope[crossing + window]
    assert after >= 3.0 * before, 'the passage through resonance multiplies the response'
