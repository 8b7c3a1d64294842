"""`vfd_controller` in a real graph, from its installed executable.

Real time against a fake drive (the probe), lockstep against a tiny in-test fake simulator that
publishes joint states and counts the answers, and one run with `rig_simulator` itself.
"""

from __future__ import annotations

import itertools
import json

from lockstep_fake import FakeLockstepSimulator
import pytest
from ros_support import GraphProbe, NodeProcess
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from hoist_rig_sim.plant import DriveParameters

ARGS = ['--ros-args', '-p', 'initial_wait:=0.2', '-p', 'command_rate:=200.0']
DRIVE = DriveParameters()
SPEED_TOPIC = '/hoist/motor/speed_command'
JOINT_TOPIC = '/hoist/drive/joint_states'


def motor_speed_of(rope_speed: float) -> float:
    return DRIVE.gear_ratio * rope_speed / DRIVE.sheave_radius


def call(probe: GraphProbe, service: str) -> Trigger.Response:
    client = probe.node.create_client(Trigger, service)
    assert client.wait_for_service(timeout_sec=10.0), service
    future = client.call_async(Trigger.Request())
    assert probe.spin_until(future.done, 10.0), service
    return future.result()


def test_setpoints_wait_for_the_drive_follow_the_plan_stop_ramped_and_e_stop_at_once(
    ros_env: dict[str, str],
) -> None:
    with NodeProcess('vfd_controller', ARGS, ros_env), GraphProbe() as probe:
        setpoints: list[float] = []
        statuses: list[dict[str, object]] = []
        probe.node.create_subscription(
            Float64, SPEED_TOPIC, lambda m: setpoints.append(m.data), 100
        )
        probe.node.create_subscription(
            String, '/vfd_controller/status', lambda m: statuses.append(json.loads(m.data)), 100
        )
        assert probe.spin_until(lambda: len(setpoints) >= 50, 20.0), 'no setpoints'
        assert set(setpoints) == {0.0}, 'the plan must not start before the drive reports'
        assert statuses and statuses[-1]['state'] == 'waiting_for_drive'

        drive = probe.node.create_publisher(JointState, JOINT_TOPIC, 10)
        feedback = JointState(name=['sheave_joint'], position=[0.0], velocity=[0.0], effort=[0.0])
        probe.node.create_timer(0.01, lambda: drive.publish(feedback))
        setpoints.clear()
        # 0.2 s wait, then 1.375 s of acceleration at 0.4 m/s^2 up to 0.55 m/s: see the cruise.
        assert probe.spin_until(lambda: len(setpoints) > 0 and max(setpoints) > 0, 10.0)
        probe.spin_until(lambda: False, 2.5)
        # Feed-forward while moving: the cruise setpoint is exactly v_max, although the fake
        # sheave reports l = travel.min_length throughout (feedback acts only at rest).
        # The lead term T a (T = 0.02 s) adds at most 0.02 * 0.4 m/s while accelerating.
        cruise = motor_speed_of(0.55)
        assert min(setpoints) >= 0.0
        assert max(setpoints) <= motor_speed_of(0.55 + 0.02 * 0.4) + 1e-9
        assert sum(abs(value - cruise) < 1e-9 for value in setpoints) > 50
        running = statuses[-1]
        assert (running['state'], running['plan'], running['segment']) == (
            'running',
            'paper_cycle',
            'down',
        )

        assert call(probe, '/vfd_controller/stop').success
        setpoints.clear()
        assert probe.spin_until(lambda: statuses[-1]['state'] == 'stopped', 5.0)
        # Ramped, not stepped: the setpoints fall monotonically through many values to rest
        # (at the brake's end the hold corrects towards the fake sheave's l = 0.8 m).
        braking = setpoints[: next(i for i, v in enumerate(setpoints) if v <= 1e-9) + 1]
        assert braking[0] > 0.9 * cruise
        assert all(b <= a for a, b in itertools.pairwise(braking))
        assert sum(0.1 * cruise < v < 0.9 * cruise for v in braking) >= 20

        response = call(probe, '/vfd_controller/emergency_stop')
        assert response.success and 'setpoint 0' in response.message
        setpoints.clear()
        probe.spin_until(lambda: len(setpoints) >= 20, 5.0)
        assert setpoints[-10:] == [0.0] * 10, 'emergency stop: setpoint 0'
        assert statuses[-1]['state'] == 'emergency_stop'


def test_a_plan_beyond_the_travel_is_refused_at_start_up_naming_the_limit(
    ros_env: dict[str, str],
) -> None:
    args = ['--ros-args', '-p', 'plan.type:=move', '-p', 'plan.target_length:=6.0']
    with NodeProcess('vfd_controller', args, ros_env) as node:
        code = node.process.wait(timeout=30.0)
        output = node.output()
    assert code == 1
    assert 'travel.max_length' in output and 'refused' in output


def ideal_sheave(t: float, answers: list[float]) -> tuple[float, float]:
    """A sheave that follows every setpoint exactly over its period of 0.01 s."""
    rope = sum(answers) * DRIVE.rope_per_motor_radian * 0.01
    speed = answers[-1] if answers else 0.0
    return rope / DRIVE.sheave_radius, speed / DRIVE.gear_ratio


def test_lockstep_answers_each_joint_state_once_deterministically(
    ros_env: dict[str, str],
) -> None:
    args = ['--ros-args', '-p', 'lockstep.enabled:=true', '-p', 'initial_wait:=0.1']
    runs = []
    for _ in range(2):
        with NodeProcess('vfd_controller', args, ros_env), GraphProbe() as probe:
            fake = FakeLockstepSimulator(probe, SPEED_TOPIC, sheave=ideal_sheave)
            # Nothing before the t = 0 joint state: no timer drives the output.
            probe.spin_until(lambda: False, 1.0)
            assert fake.answers == []
            answers = list(fake.run(150))
            # A repeated stamp (a timeout's republication) is not answered.
            fake.publish(fake.k - 1)
            probe.spin_until(lambda: False, 0.5)
            assert len(fake.answers) == 150, 'exactly one answer per new joint state'
            runs.append(answers)
    assert runs[0] == runs[1], 'the same joint states give the same setpoints'
    # 0.1 s wait (stamps 0 .. 0.09 s: 10 zero setpoints), then the acceleration feed-forward.
    assert runs[0][:10] == [0.0] * 10
    assert runs[0][10] == pytest.approx(motor_speed_of(0.02 * 0.4))  # v = 0: the lead T a
    assert runs[0][11] > runs[0][10]


def test_with_the_simulator_a_move_ends_within_1_mm_of_its_target(ros_env: dict[str, str]) -> None:
    target = 2.0
    controller_args = [
        '--ros-args',
        '-p',
        'plan.type:=move',
        '-p',
        f'plan.target_length:={target}',
    ]
    with (
        NodeProcess('rig_simulator', [], ros_env),
        NodeProcess('vfd_controller', controller_args, ros_env),
        GraphProbe() as probe,
    ):
        statuses: list[dict[str, object]] = []
        lengths: list[float] = []
        probe.node.create_subscription(
            String, '/vfd_controller/status', lambda m: statuses.append(json.loads(m.data)), 100
        )
        probe.node.create_subscription(
            JointState,
            JOINT_TOPIC,
            lambda m: lengths.append(0.8 + m.position[0] * DRIVE.sheave_radius),
            100,
        )
        # 1.2 m at 0.55 m/s, 0.4 m/s^2: 3.56 s of motion, then at rest within the tolerance.
        done = probe.spin_until(
            lambda: statuses and statuses[-1]['state'] in ('done', 'off_target'), 40.0
        )
        assert done, statuses[-1:] or 'no status'
        assert statuses[-1]['state'] == 'done', statuses[-1]
        assert statuses[-1]['targets_reached'] == 1
        probe.spin_until(lambda: False, 0.5)
        assert abs(lengths[-1] - target) <= 1e-3
