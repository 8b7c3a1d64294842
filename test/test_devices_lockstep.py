"""The controller and the generator with `rig_simulator` in lockstep, each its own process.

The simulator waits for one speed command and one exciter command per period; the controller
plays a move and the generator excites only while the rope moves. The move ends within 1 mm at
rest, every joint state is answered exactly once on both topics, and the exciter commands the
simulator applied (its own bag) are non-zero only while (and a fade after) its joint states
report motion.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from ros_support import GraphProbe, NodeProcess, ros_args
from std_msgs.msg import String

from hoist_rig_sim import topics
from hoist_rig_sim.plant import DriveParameters

DRIVE = DriveParameters()
TOP = 0.8  # travel.min_length
TARGET = 2.0
FADE = 0.1
THRESHOLD = 0.02
PERIOD = 0.01


def read_bag(path: Path) -> dict[str, list[Any]]:
    """Every message of a bag by topic, with an independent reader (rosbags)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    messages: dict[str, list[Any]] = {}
    with Reader(path) as reader:
        for connection, _timestamp, data in reader.messages():
            message = typestore.deserialize_cdr(data, connection.msgtype)
            messages.setdefault(connection.topic, []).append(message)
    return messages


def test_a_move_in_lockstep_ends_within_1_mm_and_the_gate_follows_the_motion(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    bag = tmp_path / 'lockstep'
    lockstep_topics = f"['{topics.SPEED_COMMAND}','{topics.EXCITER_COMMAND}']"
    simulator = ros_args(
        lockstep__enabled='true',
        lockstep__period=PERIOD,
        lockstep__topics=lockstep_topics,
        record__bag_path=str(bag),
    )
    controller = ros_args(
        lockstep__enabled='true', plan__type='move', plan__target_length=TARGET, status_rate=100.0
    )
    generator = ros_args(
        lockstep__enabled='true',
        publish_rate=1 / PERIOD,
        amplitude=5e-4,
        frequency=8.0,
        gate__mode='moving',
        gate__fade_time=FADE,
        gate__speed_threshold=THRESHOLD,
    )
    with GraphProbe() as probe:
        statuses: list[dict[str, object]] = []
        diagnostics: list[dict[str, str]] = []

        def on_diagnostics(message: DiagnosticArray) -> None:
            for status in message.status:
                if status.name == '/rig_simulator':
                    diagnostics.append({item.key: item.value for item in status.values})

        probe.node.create_subscription(
            String, '/vfd_controller/status', lambda m: statuses.append(json.loads(m.data)), 100
        )
        probe.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 10)
        with (
            NodeProcess('vfd_controller', controller, ros_env),
            NodeProcess('signal_generator', generator, ros_env),
            NodeProcess('rig_simulator', simulator, ros_env) as sim,
        ):
            finished = probe.spin_until(
                lambda: statuses and statuses[-1]['state'] in ('done', 'off_target'), 120.0
            )
            assert finished, statuses[-1:] or sim.output()
            # Another second of simulated rest after the end, then the simulator's diagnostics.
            end = float(statuses[-1]['plan_time'])
            assert probe.spin_until(lambda: float(statuses[-1]['plan_time']) >= end + 1.0, 60.0)
            count = len(diagnostics)
            assert probe.spin_until(lambda: len(diagnostics) > count, 10.0)
            code, _ = sim.interrupt(timeout_s=20.0)
            assert code == 0

    status = statuses[-1]
    assert status['state'] == 'done', status
    assert status['targets_reached'] == 1 and status['targets_missed'] == 0
    # Exactly one answer per joint state on both topics: no protocol errors, no stalls.
    assert diagnostics[-1]['lockstep_extra_messages'] == '0'
    assert diagnostics[-1]['lockstep_timeouts'] == '0'

    recorded = read_bag(bag)
    joints = recorded[topics.JOINT_STATES]
    length = [TOP + m.position[0] * DRIVE.sheave_radius for m in joints]
    rope_speed = [m.velocity[0] * DRIVE.sheave_radius for m in joints]
    assert abs(length[-1] - TARGET) <= 1e-3
    assert abs(rope_speed[-1]) < 1e-3
    # What the simulator applied over period k+1 is the answer to joint state k (stamp kP).
    applied = recorded[topics.APPLIED_INPUTS]
    per_period = round(PERIOD * 1000)
    exciter = [applied[k * per_period].data[2] for k in range(len(applied) // per_period)]
    for k in range(len(exciter)):  # held over the whole period (zero-order hold)
        held = {m.data[2] for m in applied[k * per_period : (k + 1) * per_period]}
        assert held == {exciter[k]}
    moving = [abs(v) > THRESHOLD for v in rope_speed[: len(exciter)]]
    first = moving.index(True)
    last = len(moving) - 1 - moving[::-1].index(True)
    assert all(value == 0.0 for value in exciter[: first + 1]), 'at rest: the gate is closed'
    assert all(value != 0.0 for value in exciter[first + 1 : last + 1][::4][1:]), 'open'
    faded = last + 1 + round(FADE / PERIOD)
    assert all(value == 0.0 for value in exciter[faded:]), 'stopped: faded out'
    assert any(value != 0.0 for value in exciter[last + 1 : faded]), 'a fade, not a step'
