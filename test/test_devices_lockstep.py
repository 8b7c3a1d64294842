"""The controller and the generator with `rig_simulator` in lockstep, each its own process.

The simulator waits for one speed command and one exciter command per period; the controller
plays a move and the generator excites only while the rope moves. The move ends within 1 mm at
rest, every joint state is answered exactly once on both topics, and the exciter commands are
non-zero only while (and a fade after) the joint states report motion.
"""

from __future__ import annotations

import json

from rclpy.qos import QoSProfile
from ros_support import GraphProbe, NodeProcess
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from hoist_rig_sim import topics
from hoist_rig_sim.plant import DriveParameters

DRIVE = DriveParameters()
TOP = 0.8  # travel.min_length
TARGET = 2.0
FADE = 0.1
THRESHOLD = 0.02


def ros_args(**parameters: object) -> list[str]:
    args = ['--ros-args']
    for name, value in parameters.items():
        args += ['-p', f'{name.replace("__", ".")}:={value}']
    return args


def test_a_move_in_lockstep_ends_within_1_mm_and_the_gate_follows_the_motion(
    ros_env: dict[str, str],
) -> None:
    lockstep_topics = f"['{topics.SPEED_COMMAND}','{topics.EXCITER_COMMAND}']"
    simulator = ros_args(lockstep='true', lockstep__period=0.01, lockstep__topics=lockstep_topics)
    controller = ros_args(
        lockstep='true', plan__type='move', plan__target_length=TARGET, status_rate=100.0
    )
    generator = ros_args(
        lockstep='true',
        publish_rate=100.0,
        amplitude=5e-4,
        frequency=8.0,
        gate__mode='moving',
        gate__fade_time=FADE,
        gate__speed_threshold=THRESHOLD,
    )
    with GraphProbe() as probe:
        qos = QoSProfile(depth=100)
        joints: list[tuple[float, float, float]] = []  # stamp s, length m, rope speed m/s
        speeds: list[float] = []
        excitation: list[float] = []
        statuses: list[dict[str, object]] = []

        def on_joint(message: JointState) -> None:
            stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
            length = TOP + message.position[0] * DRIVE.sheave_radius
            joints.append((stamp, length, message.velocity[0] * DRIVE.sheave_radius))

        node = probe.node
        node.create_subscription(JointState, topics.JOINT_STATES, on_joint, qos)
        node.create_subscription(
            Float64, topics.SPEED_COMMAND, lambda m: speeds.append(m.data), qos
        )
        node.create_subscription(
            Float64, topics.EXCITER_COMMAND, lambda m: excitation.append(m.data), qos
        )
        node.create_subscription(
            String, '/vfd_controller/status', lambda m: statuses.append(json.loads(m.data)), 100
        )
        with (
            NodeProcess('vfd_controller', controller, ros_env),
            NodeProcess('signal_generator', generator, ros_env),
            NodeProcess('rig_simulator', simulator, ros_env) as sim,
        ):
            finished = probe.spin_until(
                lambda: statuses and statuses[-1]['state'] in ('done', 'off_target'), 120.0
            )
            assert finished, statuses[-1:] or sim.output()
            # A second of simulated rest after the end: answered and still within the tolerance.
            end = joints[-1][0]
            assert probe.spin_until(lambda: joints[-1][0] >= end + 1.0, 60.0)
            sim.interrupt(timeout_s=20.0)
        probe.spin_until(lambda: False, 0.5)

    status = statuses[-1]
    assert status['state'] == 'done', status
    assert status['targets_reached'] == 1 and status['targets_missed'] == 0
    assert abs(joints[-1][1] - TARGET) <= 1e-3
    assert abs(joints[-1][2]) < 1e-3
    # One answer per joint state on each lockstep topic (the last one may still be in flight).
    assert len(joints) - 1 <= len(speeds) <= len(joints)
    assert len(joints) - 1 <= len(excitation) <= len(joints)
    # The answer to joint state k is the command k: the gate opens and closes with the motion.
    moving = [abs(v) > THRESHOLD for _, _, v in joints]
    first_moving = moving.index(True)
    last_moving = len(moving) - 1 - moving[::-1].index(True)
    stamps = [t for t, _, _ in joints]
    assert all(value == 0.0 for value in excitation[: first_moving + 1])
    assert any(value != 0.0 for value in excitation[first_moving + 1 : last_moving + 1])
    faded = next(k for k, t in enumerate(stamps) if t >= stamps[last_moving] + FADE + 0.01)
    assert all(value == 0.0 for value in excitation[faded:])
