"""`signal_generator` in a real graph, from its installed executable.

Run-time parameter changes are validated with the reason; in lockstep it answers each joint
state of a tiny in-test fake simulator exactly once, deterministically, and its gate follows
the rope's motion as the joint states report it.
"""

from __future__ import annotations

from collections.abc import Callable
import os
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lockstep_fake import FakeLockstepSimulator
import numpy as np
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from ros_support import GraphProbe, NodeProcess
from std_msgs.msg import Float64

from hoist_rig_sim.control.waveforms import Sine, Square
from hoist_rig_sim.plant import DriveParameters

COMMAND_TOPIC = '/hoist/exciter/command'
DRIVE = DriveParameters()


def set_parameters(probe: GraphProbe, **values: object) -> tuple[bool, str]:
    """Set the values atomically on /signal_generator; return (successful, reason)."""
    client = probe.node.create_client(
        SetParametersAtomically, '/signal_generator/set_parameters_atomically'
    )
    assert client.wait_for_service(timeout_sec=10.0)
    request = SetParametersAtomically.Request(
        parameters=[
            Parameter(name.replace('__', '.'), value=value).to_parameter_msg()
            for name, value in values.items()
        ]
    )
    future = client.call_async(request)
    assert probe.spin_until(future.done, 10.0)
    result = future.result().result
    return result.successful, result.reason


def test_run_time_changes_are_validated_with_the_reason(ros_env: dict[str, str]) -> None:
    args = ['--ros-args', '-p', 'publish_rate:=200.0', '-p', 'gate.fade_time:=0.0']
    with NodeProcess('signal_generator', args, ros_env), GraphProbe() as probe:
        values: list[float] = []
        probe.node.create_subscription(
            Float64, COMMAND_TOPIC, lambda m: values.append(m.data), 100
        )
        assert probe.spin_until(lambda: len(values) >= 10, 20.0), 'no output'

        refusals = {
            'amplitude beyond the stroke': (
                {'amplitude': 6e-3},
                'beyond the exciter stroke exciter.stroke_limit = 0.005 m',
            ),
            'offset pushing it beyond': (
                {'amplitude': 4e-3, 'offset': 2e-3},
                'amplitude + |offset| = 0.006 m',
            ),
            'chirp ending above half the output rate': (
                {'waveform': 'chirp_linear', 'chirp__end_frequency': 150.0},
                'chirp_linear ends at 150 Hz, above half the output rate (200 Hz / 2 = 100 Hz)',
            ),
            'negative duration': ({'duration': -1.0}, 'duration must be >= 0 s, got -1'),
            'frequency beyond its schema': (
                {'frequency': 6000.0},
                'frequency must be within [0, 5000] Hz, got 6000 (half the highest publish_rate',
            ),
            'an integer seed below the schema': ({'noise__seed': -1}, 'noise.seed must be >= 0'),
            'negative fade': ({'gate__fade_time': -0.5}, 'gate.fade_time must be >= 0'),
            'unknown waveform': ({'waveform': 'sawtooth'}, 'waveform must be one of'),
        }
        for what, (change, reason) in refusals.items():
            successful, message = set_parameters(probe, **change)
            assert not successful, what
            assert reason in message, (what, message)

        # Nothing of the refused changes applies: still the default sine, 5e-4 m at 0.5 Hz.
        assert max(abs(v) for v in values) <= 5e-4
        amplitude, frequency = 1e-3, 2.0
        assert set_parameters(probe, waveform='square', amplitude=amplitude, frequency=frequency)[
            0
        ]
        # What was queued before the change may still arrive (seen in CI, both cores loaded):
        # from the first square value on, every value is the new square wave.
        assert probe.spin_until(
            lambda: bool(values) and round(abs(values[-1]) / amplitude, 9) == 1.0, 10.0
        )
        values.clear()
        assert probe.spin_until(lambda: len(values) >= 50, 10.0)
        assert set(np.round(np.array(values) / amplitude, 9)) <= {-1.0, 1.0}


def moving_between(
    start: float, end: float, rope_speed: float = 0.3
) -> Callable[[float, list[float]], tuple[float, float]]:
    """A fake sheave that turns at `rope_speed` (m/s) for start <= t < end (s)."""

    def sheave(t: float, _answers: list[float]) -> tuple[float, float]:
        velocity = rope_speed / DRIVE.sheave_radius if start <= t < end else 0.0
        return 0.0, velocity

    return sheave


def test_lockstep_answers_once_per_joint_state_and_gates_on_motion(
    ros_env: dict[str, str],
) -> None:
    amplitude, frequency, fade, period = 1e-3, 5.0, 0.1, 0.01
    args = [
        '--ros-args',
        '-p', 'lockstep.enabled:=true',
        '-p', 'gate.mode:=moving',
        '-p', f'gate.fade_time:={fade}',
        '-p', f'amplitude:={amplitude}',
        '-p', f'frequency:={frequency}',
        '-p', 'publish_rate:=100.0',
    ]  # fmt: skip
    runs = []
    for _ in range(2):
        with NodeProcess('signal_generator', args, ros_env), GraphProbe() as probe:
            fake = FakeLockstepSimulator(probe, COMMAND_TOPIC, sheave=moving_between(0.5, 1.0))
            fake.wait_for_participant()
            probe.spin_until(lambda: False, 0.5)
            assert fake.answers == [], 'nothing before the t = 0 joint state'
            answers = list(fake.run(160))
            fake.publish(fake.k - 1)  # a repeated stamp is ignored
            probe.spin_until(lambda: False, 0.5)
            assert len(fake.answers) == 160
            runs.append(answers)
    assert runs[0] == runs[1], 'identical joint states give identical commands'

    out = np.array(runs[0])
    t = np.arange(160) * period
    assert np.all(out[t < 0.5 - 1e-9] == 0.0), 'at rest: the gate is closed'
    # Open from the joint state stamped 0.5 s: a raised cosine of the time since then.
    opened = (t >= 0.5 - 1e-9) & (t < 1.0 - 1e-9)
    gain = 0.5 - 0.5 * np.cos(np.pi * np.clip((t - 0.5) / fade, 0.0, 1.0))
    expected = gain * Sine(amplitude, frequency).values(t)
    np.testing.assert_allclose(out[opened], expected[opened], atol=1e-12)
    assert np.all(out[t >= 1.0 + fade - 1e-9] == 0.0), 'stopped: faded out'
    assert np.any(out[(t > 1.0) & (t < 1.0 + fade - 1e-9)] != 0.0), 'a fade, not a step'


def test_square_in_lockstep_is_the_closed_form_at_the_stamps(ros_env: dict[str, str]) -> None:
    args = [
        '--ros-args',
        '-p', 'lockstep.enabled:=true',
        '-p', 'waveform:=square',
        '-p', 'gate.fade_time:=0.0',
        '-p', 'amplitude:=2e-3',
        '-p', 'frequency:=3.0',
        '-p', 'publish_rate:=100.0',
    ]  # fmt: skip
    with NodeProcess('signal_generator', args, ros_env), GraphProbe() as probe:
        fake = FakeLockstepSimulator(probe, COMMAND_TOPIC)
        out = np.array(fake.run(100))
    t = np.arange(100) * 0.01
    np.testing.assert_allclose(out, Square(2e-3, 3.0).values(t), atol=0.0)


def test_a_starved_generator_reports_the_gap_in_its_output_in_diagnostics(
    ros_env: dict[str, str],
) -> None:
    args = ['--ros-args', '-p', 'publish_rate:=200.0']
    with NodeProcess('signal_generator', args, ros_env) as generator, GraphProbe() as probe:
        statuses: list[DiagnosticStatus] = []
        values: list[float] = []
        probe.node.create_subscription(
            DiagnosticArray,
            '/diagnostics',
            lambda m: statuses.extend(s for s in m.status if 'signal_generator' in s.name),
            10,
        )
        probe.node.create_subscription(Float64, COMMAND_TOPIC, lambda m: values.append(0.0), 100)
        assert probe.spin_until(lambda: len(values) >= 10 and statuses, 20.0), 'no output'
        statuses.clear()  # a loaded machine may have late outputs of its own before this
        os.killpg(generator.process.pid, signal.SIGSTOP)  # as if the scheduler starved it
        time.sleep(0.3)
        os.killpg(generator.process.pid, signal.SIGCONT)

        def reported_gap() -> dict[str, str] | None:
            for status in statuses:
                keyed = {v.key: v.value for v in status.values}
                if float(keyed['longest_output_gap_s']) >= 0.3:
                    return {'level': status.level, 'message': status.message, **keyed}
            return None

        reported = probe.spin_until(reported_gap, 10.0)
        assert reported, [s.message for s in statuses]
        assert reported['level'] == DiagnosticStatus.WARN
        assert reported['message'].startswith('output late: ')
        assert int(reported['output_gaps']) >= 1


def test_in_real_time_the_output_thread_gates_on_the_joint_states_it_takes(
    ros_env: dict[str, str],
) -> None:
    from sensor_msgs.msg import JointState

    amplitude = 1e-3
    args = [
        '--ros-args',
        '-p', 'gate.mode:=moving',
        '-p', 'gate.fade_time:=0.0',
        '-p', 'waveform:=square',
        '-p', f'amplitude:={amplitude}',
        '-p', 'frequency:=7.0',
    ]  # fmt: skip
    with NodeProcess('signal_generator', args, ros_env), GraphProbe() as probe:
        values: list[float] = []
        probe.node.create_subscription(
            Float64, COMMAND_TOPIC, lambda m: values.append(m.data), 1000
        )
        joints = probe.node.create_publisher(JointState, '/hoist/drive/joint_states', 10)
        velocity = [0.0]

        def publish_joint_state() -> None:
            joints.publish(JointState(name=['sheave'], position=[0.0], velocity=velocity))

        probe.node.create_timer(0.02, publish_joint_state)
        assert probe.spin_until(lambda: len(values) >= 200, 20.0), 'no output'
        assert set(values) == {0.0}, 'closed before a joint state and at rest'
        velocity[0] = 0.3 / DRIVE.sheave_radius  # 0.3 m/s, above gate.speed_threshold
        probe.spin_until(lambda: False, 0.3)
        values.clear()
        assert probe.spin_until(lambda: len(values) >= 300, 10.0)
        assert set(np.round(np.array(values) / amplitude, 9)) == {-1.0, 1.0}, 'open: the square'
        velocity[0] = 0.0
        probe.spin_until(lambda: False, 0.3)
        values.clear()
        assert probe.spin_until(lambda: len(values) >= 200, 10.0)
        assert set(values) == {0.0}, 'at rest again: closed'
