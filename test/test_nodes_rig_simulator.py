"""rig_simulator in a real ROS graph: the installed executable, probed from a second process."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time
from typing import Any

from mcap.reader import make_reader
import numpy as np
from ros_support import GraphProbe, NodeProcess
import yaml

from hoist_rig_sim.nodes.rig_simulator import REBUILD_NAMES

NODE = 'rig_simulator'
PERIOD_NS = 1_000_000  # accelerometer.rate 1 kHz


def ros_arguments(parameters: dict[str, object]) -> list[str]:
    args = ['--ros-args']
    for name, value in parameters.items():
        text = str(value).lower() if isinstance(value, bool) else repr(value)
        args += ['-p', f'{name}:={text}']
    return args


def stamp_ns(message: Any) -> int:
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


class RigProbe(GraphProbe):
    """The second process: collects the simulator's topics, publishes commands, calls it."""

    def __init__(self) -> None:
        super().__init__('rig_probe')
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64, Float64MultiArray

        self.imu: list[Any] = []
        self.joints: list[Any] = []
        self.rope: list[Any] = []
        self.clock: list[int] = []
        self.diagnostics: list[tuple[int, str, dict[str, str]]] = []
        node = self.node
        many = QoSProfile(depth=1000)
        node.create_subscription(Imu, '/hoist/sensor/imu', self.imu.append, many)
        node.create_subscription(JointState, '/hoist/drive/joint_states', self.joints.append, 100)
        node.create_subscription(Float64MultiArray, '/hoist/rope/state', self.rope.append, 100)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        node.create_subscription(
            Clock,
            '/clock',
            lambda m: self.clock.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
            QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT),
        )
        self._speed = node.create_publisher(Float64, '/hoist/motor/speed_command', 10)
        self._exciter = node.create_publisher(Float64, '/hoist/exciter/command', 10)
        self._float = Float64

    def _on_diagnostics(self, message: Any) -> None:
        for status in message.status:
            if status.name == f'/{NODE}':
                values = {item.key: item.value for item in status.values}
                self.diagnostics.append((status.level[0], status.message, values))

    def command(self, *, speed: float | None = None, exciter: float | None = None) -> None:
        if speed is not None:
            self._speed.publish(self._float(data=speed))
        if exciter is not None:
            self._exciter.publish(self._float(data=exciter))

    def spin_for(self, seconds: float, every: Callable[[], None] | None = None) -> None:
        """Spin for `seconds`, calling `every` every 20 ms."""
        now = time.monotonic()
        end, due = now + seconds, now
        while now < end:
            if every is not None and now >= due:
                every()
                due = now + 0.02
            self.executor.spin_once(timeout_sec=0.02)
            now = time.monotonic()

    def wait_for(self, condition: Callable[[], Any], timeout_s: float, **kw: Any) -> Any:
        every = kw.get('every')
        end = time.monotonic() + timeout_s
        result = condition()
        while not result and time.monotonic() < end:
            self.spin_for(0.05, every)
            result = condition()
        return result

    def diagnostics_after(
        self, count: int, every: Callable[[], None] | None = None
    ) -> dict[str, str]:
        """Values of the first diagnostics status received after `count` statuses."""
        received = self.wait_for(lambda: len(self.diagnostics) > count, 5.0, every=every)
        assert received, 'no diagnostics'
        return self.diagnostics[count][2]

    def fresh_diagnostics(self) -> tuple[int, str, dict[str, str]]:
        count = len(self.diagnostics)
        self.diagnostics_after(count)
        return self.diagnostics[count]

    def trigger(self, name: str) -> tuple[bool, str]:
        from std_srvs.srv import Trigger

        client = self.node.create_client(Trigger, f'/{NODE}/{name}')
        assert self.wait_for(client.service_is_ready, 20.0), f'no service {name}'
        future = client.call_async(Trigger.Request())
        assert self.wait_for(future.done, 10.0), f'{name} did not answer'
        self.node.destroy_client(client)
        return future.result().success, future.result().message

    def get_parameter(self, name: str) -> object:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        client = self.node.create_client(GetParameters, f'/{NODE}/get_parameters')
        assert self.wait_for(client.service_is_ready, 20.0), 'no get_parameters service'
        future = client.call_async(GetParameters.Request(names=[name]))
        assert self.wait_for(future.done, 10.0), 'get_parameters did not answer'
        self.node.destroy_client(client)
        return parameter_value_to_python(future.result().values[0])

    def set_parameter(self, name: str, value: object) -> tuple[bool, str]:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, f'/{NODE}/set_parameters')
        assert self.wait_for(client.service_is_ready, 20.0), 'no set_parameters service'
        request = SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]
        )
        future = client.call_async(request)
        assert self.wait_for(future.done, 10.0), 'set_parameters did not answer'
        self.node.destroy_client(client)
        result = future.result().results[0]
        return result.successful, result.reason


def test_real_time_imu_stamps_joint_states_bad_input_and_watchdog(ros_env: dict[str, str]) -> None:
    parameters = {'max_command_rate': 200.0}
    with NodeProcess(NODE, ros_arguments(parameters), ros_env) as node, RigProbe() as probe:
        assert probe.wait_for(lambda: probe.imu, 30.0), 'no IMU sample arrived'
        drive = lambda: probe.command(speed=40.0, exciter=1e-4)  # noqa: E731
        probe.spin_for(1.5, every=drive)

        stamps = [stamp_ns(m) for m in probe.imu]
        steps = Counter(np.diff(stamps).tolist())
        assert steps.most_common(1)[0][0] == PERIOD_NS
        assert all(step > 0 and step % PERIOD_NS == 0 for step in steps), steps
        assert len(probe.imu) > 1000
        covariance = probe.imu[-1].linear_acceleration_covariance
        assert covariance[0] > 0.0 and covariance[4] == covariance[0]
        assert probe.imu[-1].orientation_covariance[0] == -1.0
        assert probe.imu[-1].header.frame_id == 'rope_sensor'
        assert -10.5 < probe.imu[-1].linear_acceleration.x < -9.0  # f_x = a - g

        # the sheave joint: theta = (l - travel.min_length) / r, r = 0.05 m; speed = motor / 10
        last = probe.joints[-1]
        assert last.name == ['sheave_joint']
        assert abs(last.velocity[0] - 4.0) < 1e-6
        labels = probe.rope[-1].layout.dim[0].label.split(',')
        assert labels[:3] == ['stamp', 't', 'l'] and len(labels) == 17 + 3 * 4
        assert labels[-2:] == ['fault', 'fault_stamp']
        rope_by_stamp = {round(m.data[0] * 1e9 / PERIOD_NS): m.data for m in probe.rope}
        matched = 0
        for joint in probe.joints:
            data = rope_by_stamp.get(round(stamp_ns(joint) / PERIOD_NS))
            if data is not None:
                assert abs(joint.position[0] - (data[2] - 0.8) / 0.05) < 1e-9
                matched += 1
        assert matched > 5
        assert last.position[0] > 1.0  # lowered by more than 5 cm

        # bad input: refused, counted, never reaches the model
        seen = len(probe.diagnostics)
        for bad in (math.nan, math.inf, 1e6):
            probe.command(speed=bad)
            probe.spin_for(0.02, every=drive)
        for bad in (math.nan, 1.0):
            probe.command(exciter=bad)
            probe.spin_for(0.02, every=drive)
        for _ in range(30):  # a flood of 2000 commands/s, far above max_command_rate 200/s
            for _ in range(10):
                probe.command(exciter=1e-4)
            probe.spin_for(0.005)
        probe.spin_for(0.3, every=drive)
        values = probe.diagnostics_after(seen + 1, every=drive)
        assert int(values['refused_speed_non_finite']) == 2
        assert int(values['refused_speed_out_of_range']) == 1
        assert int(values['refused_exciter_non_finite']) == 1
        assert int(values['refused_exciter_out_of_range']) == 1
        assert int(values['refused_exciter_flood']) > 50
        assert all(math.isfinite(m.linear_acceleration.y) for m in probe.imu)
        assert probe.joints[-1].velocity[0] > 3.9  # still following 40 rad/s

        # watchdog: no speed command for longer than drive.reference_timeout (0.5 s) stops it
        probe.spin_for(2.5)
        level, message, values = probe.fresh_diagnostics()
        assert values['drive_state'] == 'stopping_no_reference'
        assert level == 1 and 'no speed command' in message
        assert float(values['speed_command_age_s']) > 0.5
        assert probe.joints[-1].velocity[0] == 0.0

        code, seconds = node.interrupt(timeout_s=10.0)
        assert code == 0, node.output()
        assert seconds < 2.0


AFAP = {
    'real_time_factor': 0.0,
    'start_paused': True,
    'accelerometer.noise_density': 0.0,
    'accelerometer.precision': 0.0,
    'drive.reference_timeout': 600.0,
    'initial_length': 2.0,
}
SPEED, EXCITATION = 40.0, 2e-4


OFFLINE_RIG = """
import json, sys
from mcap.reader import make_reader
import numpy as np
from hoist_rig_sim.rig import RigConfig, RigSimulation
flat, count, speed, exciter, out = json.loads(sys.argv[1])
rig = RigSimulation(RigConfig.from_flat(flat))
samples = [
    rig.step_sample(motor_setpoint=speed, exciter_command=exciter, command_age=0.0).measured
    for _ in range(count)
]
np.save(out, np.array(samples))
"""


def installed_rig_samples(
    flat: dict[str, object], count: int, env: dict[str, str], tmp_path: Path
) -> np.ndarray:
    """The ROS-free RigSimulation's sensor samples, from the same installed code as the node."""
    out = tmp_path / 'offline.npy'
    arguments = json.dumps([flat, count, SPEED, EXCITATION, str(out)])
    subprocess.run(
        [sys.executable, '-c', OFFLINE_RIG, arguments], env=env, cwd=tmp_path, check=True
    )
    return np.load(out)


def test_as_fast_as_possible_equals_the_offline_rig_and_pauses_steps_refuses(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    flat = {name: value for name, value in AFAP.items() if name in REBUILD_NAMES}
    with NodeProcess(NODE, ros_arguments(AFAP), ros_env), RigProbe() as probe:
        hold = lambda: probe.command(speed=SPEED, exciter=EXCITATION)  # noqa: E731

        def accepted() -> bool:
            return bool(probe.diagnostics) and all(
                int(probe.diagnostics[-1][2][f'{topic}_commands_accepted']) > 0
                for topic in ('speed', 'exciter')
            )

        assert probe.wait_for(accepted, 30.0, every=hold), 'the commands never arrived'
        assert not probe.imu, 'it ran while paused'
        assert probe.trigger('step')[0]  # the first sample, with the held commands
        assert probe.trigger('resume') == (True, 'running from t = 0.001000 s')
        refused = probe.set_parameter('rope.youngs_modulus', 1e11)
        probe.spin_for(0.4, every=hold)
        success, message = probe.trigger('pause')
        assert success and message.startswith('paused at t = ')
        count = round(float(message.split()[-2]) * 1000)  # samples until the pause
        assert count > 100

        assert not refused[0] and 'paused' in refused[1]
        probe.spin_for(0.5)  # the last samples arrive
        steps = [probe.trigger('step')[0] for _ in range(3)]
        assert steps == [True, True, True]
        probe.spin_for(0.3)
        received = {stamp_ns(m) // PERIOD_NS: m.linear_acceleration for m in probe.imu}
        assert all(stamp_ns(m) % PERIOD_NS == 0 for m in probe.imu)
        assert max(received) == count + 3
        assert {count + 1, count + 2, count + 3} <= set(received)

        expected = installed_rig_samples(flat, count + 3, ros_env, tmp_path)
        numbers = sorted(received)
        got = np.array([[received[j].x, received[j].y, received[j].z] for j in numbers])
        want = expected[np.array(numbers) - 1]
        assert np.max(np.abs(want[:, 1])) > 1e-4  # the rope vibrates
        np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-12)

        # /clock follows the samples in simulated time
        assert probe.clock and probe.clock == sorted(probe.clock)
        assert probe.clock[-1] == (count + 3) * PERIOD_NS

        # parameters: validated, refused with the reason, or applied at a sample boundary
        success, reason = probe.set_parameter('travel.max_length', 0.5)
        assert not success and 'travel.max_length' in reason
        assert not probe.set_parameter('model.nonlinearity', 'bogus')[0]
        success, reason = probe.set_parameter('rope.linear_density', -1.0)  # the schema's line
        assert (success, reason) == (
            False,
            'rope.linear_density must be within [0.0001, 100] kg/m, got -1',
        )
        success, reason = probe.set_parameter('real_time_factor', 1.0)
        assert not success and 'restart' in reason
        assert probe.set_parameter('rope_state_rate', 10.0) == (True, '')
        assert probe.set_parameter('car.mass', 20.0) == (True, '')  # paused: rebuilt at rest
        # the initial shape's slope limit at the start length (2 m here): |A0| <= 0.2 / pi m
        success, reason = probe.set_parameter('initial_amplitude', 0.07)  # slope 0.11
        assert not success and 'small-slope string model' in reason
        assert reason.endswith('at 2 m |initial_amplitude| <= 0.06366 m')
        assert probe.set_parameter('initial_amplitude', 0.06) == (True, '')
        success, reason = probe.set_parameter('initial_length', 1.5)  # the same A0, steeper
        assert not success and reason.endswith('at 1.5 m |initial_amplitude| <= 0.04774 m')
        assert probe.get_parameter('initial_length') == 2.0
        success, message = probe.trigger('reset')  # to the accepted shape, which runs
        assert success and 'l = 2 m' in message
        values = probe.fresh_diagnostics()[2]
        assert float(values['sim_time_s']) == 0.0
        assert int(values['refused_parameter_changes']) == 7
        assert probe.trigger('resume')[0]


def test_limit_switch_and_divergence_faults_and_reset(ros_env: dict[str, str]) -> None:
    from ament_index_python.packages import get_package_share_directory

    parameters = {
        'initial_length': 0.82,
        'exciter.ideal': True,
        'exciter.stroke_limit': 1.0,
        'drive.reference_timeout': 600.0,  # a held command stays valid: the interlock stops it
    }
    steel = Path(get_package_share_directory('hoist_rig_sim')) / 'config' / 'steel_rope.yaml'
    arguments = [*ros_arguments(parameters), '--params-file', str(steel)]
    with NodeProcess(NODE, arguments, ros_env), RigProbe() as probe:
        assert probe.wait_for(lambda: probe.joints, 30.0)
        assert probe.get_parameter('rope.youngs_modulus') == 1e11  # from the file
        assert probe.get_parameter('initial_length') == 0.82
        assert abs(probe.joints[-1].position[0] - 0.4) < 1e-6  # (0.82 - 0.8) / 0.05
        raise_car = lambda: probe.command(speed=-100.0, exciter=0.0)  # noqa: E731
        assert probe.wait_for(
            lambda: probe.diagnostics and probe.diagnostics[-1][0] == 2, 10.0, every=raise_car
        )
        level, message, values = probe.diagnostics[-1]
        assert 'upper limit switch' in message
        assert values['drive_state'] == 'fault_limit_upper'
        assert 'upper limit switch' in values['fault']  # not 'none' beside a FAULT message
        assert abs(probe.joints[-1].position[0] - (-1.0)) < 1e-9  # the switch at 0.75 m
        assert probe.joints[-1].velocity[0] == 0.0

        probe.spin_for(0.7)  # commands stop
        accepted = int(probe.fresh_diagnostics()[2]['speed_commands_accepted'])
        probe.command(speed=100.0)  # issue 10: a command received before the reset, held
        assert probe.wait_for(
            lambda: int(probe.diagnostics[-1][2]['speed_commands_accepted']) > accepted, 10.0
        ), 'the +100 rad/s command never arrived'
        success, message = probe.trigger('reset')  # the car back at 0.82 m
        assert success and 'new speed command' in message
        probe.spin_for(0.3)
        # restart interlock: the held +100 rad/s does not move the car after the reset
        joints_after = [j for j in probe.joints if j.header.stamp.sec > 0]
        assert abs(probe.joints[-1].position[0] - 0.4) < 1e-6
        assert probe.joints[-1].velocity[0] == 0.0 and joints_after
        level, message, values = probe.fresh_diagnostics()
        assert level != 2 and values['drive_state'] != 'fault_limit_upper'

        # an exciter displacement larger than the rope length makes the model diverge
        diverge = lambda: probe.command(exciter=0.95)  # noqa: E731
        assert probe.wait_for(
            lambda: probe.diagnostics and 'diverged' in probe.diagnostics[-1][2]['fault'],
            5.0,
            every=diverge,
        )
        level, message, _ = probe.diagnostics[-1]
        assert level == 2 and 'diverged' in message
        probe.spin_for(0.3)  # samples still in flight arrive
        stopped_at = len(probe.imu)
        probe.spin_for(0.5)
        assert len(probe.imu) == stopped_at, 'it published after the fault'
        assert all(math.isfinite(m.linear_acceleration.y) for m in probe.imu)
        success, message = probe.trigger('resume')
        assert not success and 'FAULT' in message
        probe.spin_for(0.2, every=lambda: probe.command(exciter=0.0))
        assert probe.trigger('reset')[0]
        probe.spin_for(0.5)
        assert len(probe.imu) > stopped_at + 200
        # the time spent in FAULT (over 1 s) is not caught up after the reset
        assert len(probe.imu) < stopped_at + 1000
        assert abs(time.time_ns() - stamp_ns(probe.imu[-1])) < 200_000_000
        assert probe.fresh_diagnostics()[2]['fault'] == 'none'


def test_invalid_start_up_parameters_stop_the_node_with_an_error(
    ros_env: dict[str, str],
) -> None:
    arguments = ros_arguments({'travel.max_length': 0.5})
    with NodeProcess(NODE, arguments, ros_env) as node:
        code = node.process.wait(timeout=60.0)
        output = node.output()
    assert code == 1
    assert 'ERROR' in output and 'travel.max_length' in output


def read_bag(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every message of a bag by topic: (log time ns, message), with an independent reader."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    messages: dict[str, list[tuple[int, Any]]] = {}
    with Reader(path) as reader:
        for connection, timestamp, data in reader.messages():
            message = typestore.deserialize_cdr(data, connection.msgtype)
            messages.setdefault(connection.topic, []).append((timestamp, message))
    return messages


def test_the_simulator_records_its_own_run_losslessly_and_its_inputs_replay_it_exactly(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    from hoist_rig_sim import topics
    from hoist_rig_sim.rig import RigConfig, RigSimulation

    bag = tmp_path / 'own_run'
    parameters = {
        'real_time_factor': 0.0,
        'seed': 11,  # noise on, seeded
        'initial_length': 2.0,
        'record.bag_path': str(bag),
    }
    with NodeProcess(NODE, ros_arguments(parameters), ros_env) as node, RigProbe() as probe:
        assert probe.wait_for(lambda: probe.imu, 30.0), 'no IMU sample arrived'
        state = {'k': 0}

        def vary() -> None:  # commands that change while it runs
            state['k'] += 1
            probe.command(speed=30.0 + state['k'] % 7, exciter=1e-4 * (state['k'] % 5))

        probe.spin_for(1.5, every=vary)
        code, _ = node.interrupt(timeout_s=20.0)
        assert code == 0, node.output()

    # the run's context: the simulator's parameters, as mcap_recorder stores each node's
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    context = yaml.safe_load(info['custom_data'][f'parameters./{NODE}'])
    assert (context['seed'], context['initial_length']) == (11, 2.0)
    assert info['custom_data']['recording.clock'] == 'simulated'  # real_time_factor 0
    assert 'ros_distro' not in info['custom_data'], 'metadata.yaml has its own ros_distro'
    assert info['ros_distro'] == os.environ['ROS_DISTRO']
    assert info['starting_time']['nanoseconds_since_epoch'] == PERIOD_NS  # the first sample
    offered = {
        t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
        for t in info['topics_with_message_count']
    }
    assert offered.keys() == {
        topics.IMU,
        topics.JOINT_STATES,
        topics.ROPE_STATE,
        topics.APPLIED_INPUTS,
        topics.CLOCK,
    }
    kinds = {name: [(q['reliability'], q['depth']) for q in qos] for name, qos in offered.items()}
    assert kinds[topics.IMU] == [('reliable', 5000)]  # 5 s at 1 kHz, as published
    assert kinds[topics.JOINT_STATES] == kinds[topics.ROPE_STATE] == [('reliable', 500)]
    assert kinds[topics.CLOCK] == [('best_effort', 1)]
    with next(bag.glob('*.mcap')).open('rb') as stream:
        channels = make_reader(stream).get_summary().channels.values()
    assert {c.topic: yaml.safe_load(c.metadata['offered_qos_profiles']) for c in channels} == {
        name: yaml.safe_load(yaml.safe_dump(qos)) for name, qos in offered.items()
    }

    recorded = read_bag(bag)
    assert set(recorded) == {
        topics.IMU,
        topics.JOINT_STATES,
        topics.ROPE_STATE,
        topics.APPLIED_INPUTS,
        topics.CLOCK,
    }
    imu = recorded[topics.IMU]
    count = len(imu)
    assert count > 1000
    # exactly one IMU message per sample, spaced exactly 1 / rate, log time = stamp
    assert [stamp_ns(m) for _, m in imu] == [k * PERIOD_NS for k in range(1, count + 1)]
    assert all(log == stamp_ns(m) for log, m in imu)
    applied = recorded[topics.APPLIED_INPUTS]
    assert len(applied) == count
    assert applied[0][1].layout.dim[0].label == ','.join(topics.APPLIED_INPUTS_LAYOUT)
    assert [round(m.data[0] * 1e9) for _, m in applied] == [stamp_ns(m) for _, m in imu]
    assert len(recorded[topics.JOINT_STATES]) == count // 10  # joint_states_rate 100 Hz

    # the applied inputs through a ROS-free rig reproduce the IMU bit for bit
    flat = {'seed': 11, 'initial_length': 2.0}
    rig = RigSimulation(RigConfig.from_flat(flat))
    replayed = [
        rig.step_sample(
            motor_setpoint=m.data[1], exciter_command=m.data[2], command_age=m.data[3]
        ).measured
        for _, m in applied
    ]
    got = [
        (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) for _, m in imu
    ]
    setpoints = {m.data[1] for _, m in applied}
    assert len(setpoints) > 3  # the commands did change during the run
    assert got == replayed


class Participant(GraphProbe):
    """A lockstep participant: one speed command per new joint-state stamp, until `last_s`."""

    def __init__(self, last_s: float) -> None:
        super().__init__('lockstep_participant')
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        self.last_ns = round(last_s * 1e9)
        self.answered = -1
        self.answers = 0
        self.diagnostics: list[tuple[int, str, dict[str, str]]] = []
        qos = QoSProfile(depth=100)  # reliable, keep last 100: the protocol's QoS
        # the joint-state subscription first, then the output publisher (the protocol's order)
        self.node.create_subscription(JointState, '/hoist/drive/joint_states', self._on_joint, qos)
        self._speed = self.node.create_publisher(Float64, '/hoist/motor/speed_command', qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self._float = Float64

    def _on_joint(self, message: Any) -> None:
        stamp = stamp_ns(message)
        if stamp < self.answered or stamp >= self.last_ns:
            return  # an old one, or the participant has stalled on purpose
        # A copy of the last one is answered again, as msg_docs/controller_guide.md asks: the
        # rig re-sends t = 0 until it has an answer, and an answer published before the rig's
        # reader has matched this publisher is lost. `answers` counts the stamps answered.
        if stamp > self.answered or self.answers == 0:
            self.answers += 1
        self.answered = stamp
        t = stamp / 1e9  # its time is the joint state's stamp
        position = message.position[0]
        self._speed.publish(self._float(data=60.0 * math.sin(3.0 * t) - 2.0 * position))

    def _on_diagnostics(self, message: Any) -> None:
        for status in message.status:
            if status.name == f'/{NODE}':
                values = {item.key: item.value for item in status.values}
                self.diagnostics.append((status.level[0], status.message, values))

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)


def stalled_at_the_stall(diagnostic: tuple[int, str, dict[str, str]]) -> bool:
    """An ERROR status of the rig after it has run (not one of a slow start)."""
    level, _, values = diagnostic
    return level == 2 and values.get('lockstep_periods', '0') != '0'


def test_two_lockstep_runs_are_bit_identical_and_a_stalled_participant_is_reported(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    from hoist_rig_sim import topics

    stall_s = 0.6  # the participant answers the joint states of t < 0.6 s only
    runs = []
    for on_timeout in ('wait', 'stop'):
        bag = tmp_path / f'lockstep_{on_timeout}'
        parameters = {
            'lockstep.enabled': True,
            'lockstep.period': 0.01,
            'lockstep.timeout': 5.0,  # the default: under load DDS took > 2 s to match both ends
            'lockstep.on_timeout': on_timeout,
            'seed': 5,  # noise on, seeded
            'initial_length': 1.5,
            'record.bag_path': str(bag),
        }
        with (
            NodeProcess(NODE, ros_arguments(parameters), ros_env) as node,
            Participant(stall_s) as participant,
        ):
            assert participant.spin_until(lambda: participant.answers, 30.0), node.output()
            # an ERROR in diagnostics ('wait'), or the exit ('stop' ends before reporting one)
            participant.spin_until(
                lambda: (
                    any(stalled_at_the_stall(d) for d in participant.diagnostics)
                    or node.process.poll() is not None
                ),
                30.0,
            )
            if on_timeout == 'wait':
                stall = [d for d in participant.diagnostics if stalled_at_the_stall(d)]
                assert stall, participant.diagnostics
                _, message, values = stall[0]
                assert 'lockstep: waiting for /hoist/motor/speed_command' in message
                assert values['lockstep_waiting_for'] == '/hoist/motor/speed_command'
                assert int(values['lockstep_periods']) == round(stall_s / 0.01), (values, message)
                assert int(values['samples_since_start']) == round(stall_s * 1000)
                code, _ = node.interrupt(timeout_s=20.0)
                assert code == 0, node.output()
            else:
                code = node.process.wait(timeout=20.0)
                output = node.output()
                assert code == 1, output
                assert 'no answer on /hoist/motor/speed_command' in output
        assert participant.answers == round(stall_s / 0.01)
        runs.append(read_bag(bag))

    first, second = runs
    samples = round(stall_s * 1000)
    imu = first[topics.IMU]
    # nothing was advanced on a guess: exactly the answered periods' samples
    assert [stamp_ns(m) for _, m in imu] == [k * PERIOD_NS for k in range(1, samples + 1)]
    joints = first[topics.JOINT_STATES]
    assert stamp_ns(joints[0][1]) == 0  # the t = 0 joint state of the handshake
    assert sorted({stamp_ns(m) for _, m in joints}) == [k * 10 * PERIOD_NS for k in range(61)]

    def content(messages: list[tuple[int, Any]], topic: str) -> list[tuple[Any, ...]]:
        if topic == topics.IMU:
            return [
                (stamp_ns(m), m.linear_acceleration.x, m.linear_acceleration.y)
                for _, m in messages
            ]
        if topic == topics.JOINT_STATES:
            return [
                (stamp_ns(m), tuple(m.position), tuple(m.velocity), tuple(m.effort))
                for _, m in messages
            ]
        return [tuple(m.data.tolist()) for _, m in messages]

    for topic in (topics.IMU, topics.JOINT_STATES, topics.ROPE_STATE):
        if topic == topics.JOINT_STATES:  # the 'wait' run republished the last one
            a = sorted(set(content(first[topic], topic)))
            b = sorted(set(content(second[topic], topic)))
        else:
            a, b = content(first[topic], topic), content(second[topic], topic)
        assert a == b, topic
    speeds = {m.data[1] for _, m in first[topics.APPLIED_INPUTS]}
    assert len(speeds) > 10  # the participant's answers were applied


def test_a_simulator_that_cannot_keep_its_pace_reports_an_error_of_its_own(
    ros_env: dict[str, str],
) -> None:
    # 1000 x real time asks for a sample every microsecond: no machine keeps that pace
    parameters = {'real_time_factor': 1000.0, 'thread_priority': 0}
    with NodeProcess(NODE, ros_arguments(parameters), ros_env) as node, RigProbe() as probe:
        hold = lambda: probe.command(speed=0.0)  # noqa: E731  the watchdog stays quiet
        assert probe.wait_for(
            lambda: any('falling behind' in message for _, message, _ in probe.diagnostics),
            30.0,
            every=hold,
        ), probe.diagnostics[-3:]
        level, message, values = next(d for d in probe.diagnostics if 'falling behind' in d[1])
        assert level == 2
        assert 'model.modes (now 4)' in message and 'real_time_factor' in message
        assert float(values['achieved_real_time_factor']) < 1000.0
        code, _ = node.interrupt(timeout_s=10.0)
        assert code == 0
        assert 'falling behind real time' in node.output()  # and the log says it too
