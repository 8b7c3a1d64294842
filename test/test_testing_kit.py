"""The test kit (`hoist_rig_sim.testing`): the rig under a controller's tests, as a user has it.

These tests use `vfd_controller`, `signal_generator`, the participant of
msg_docs/controller_guide.md (read from there) and small scripts through the `rig` fixture
exactly as a user's tests use their own nodes.
"""

from __future__ import annotations

from collections.abc import Callable
import fcntl
import os
from pathlib import Path
import random
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from recording_support import every_message, first_difference

from hoist_rig_sim import topics
from hoist_rig_sim.control.motion_plan import build_cycle_plan
from hoist_rig_sim.model.parameters import TravelParameters
from hoist_rig_sim.testing import LOCK_DIR, Rig, RigError, domain_ids

SHEAVE_RADIUS_M = 0.05  # drive.sheave_radius default
GEAR_RATIO = 10.0  # drive.gear_ratio default
TOP_M = 0.8  # travel.min_length default

GUIDE = Path(__file__).resolve().parents[1] / 'msg_docs' / 'controller_guide.md'
PERIOD_S = 0.01  # lockstep.period

SPEED_PUBLISHER = textwrap.dedent(f"""
    # A user's minimal controller: a constant motor speed setpoint at 50 Hz (README's stop).
    import signal
    import sys
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    stop = []
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda received, _frame: stop.append(received))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('constant_speed')
    publisher = node.create_publisher(Float64, {topics.SPEED_COMMAND!r}, 10)
    node.create_timer(0.02, lambda: publisher.publish(Float64(data=float(sys.argv[1]))))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
""")


def guide_participant(directory: Path) -> Path:
    """controller_guide.md's participant ('A participant in full'), as the user copies it."""
    text = GUIDE.read_text()
    start = text.index('```python\n#!/usr/bin/env python3\n"""my_controller.py')
    code = text[start + len('```python\n') : text.index('```\n', start + 10)]
    path = directory / 'my_controller.py'
    path.write_text(code)
    return path


def run_participant(rig: Rig, script: Path, target_m: float, node: str) -> None:
    """The guide's participant to `target_m` as node `node`, once it has joined the graph."""
    rig.run(
        [sys.executable, str(script), str(target_m), '--ros-args', '-r', f'__node:={node}'],
        name=node,
        node_name=node,
    )


def test_the_plugin_comes_from_its_pytest11_entry_point(pytestconfig: pytest.Config) -> None:
    plugin = pytestconfig.pluginmanager.get_plugin('hoist_rig_sim')
    assert plugin is not None and plugin.__name__ == 'hoist_rig_sim.testing'


def test_the_suite_and_the_kit_share_one_domain_lock_scheme() -> None:
    import ros_support

    from hoist_rig_sim import testing

    assert ros_support.acquire_domain is testing.acquire_domain


@pytest.mark.slow
def test_vfd_controller_moves_the_car_down_and_back_to_its_plan(rig: Rig) -> None:
    plan_parameters = {'cycles': 1, 'initial_wait': 0.2, 'pause': 0.5, 'travel.max_length': 1.8}
    travel = TravelParameters(min_length=TOP_M, max_length=1.8)
    plan = build_cycle_plan(travel, initial_wait=0.2, pause=0.5, cycles=1)
    rig.run_node('vfd_controller', parameters=plan_parameters)
    bottom = rig.wait_until(lambda state: state.length > 1.79)
    up_run = plan.segments[-1].profile.duration
    rig.wait_until_time(bottom.time + 0.5 + up_run + 1.0)
    data = rig.stop()

    lowest_m = TOP_M + data.joint_position.max() * SHEAVE_RADIUS_M
    final_m = TOP_M + data.joint_position[-1] * SHEAVE_RADIUS_M
    assert lowest_m == pytest.approx(1.8, abs=5e-3)
    assert final_m == pytest.approx(TOP_M, abs=1e-3), 'the controller ends at rest on its plan'
    assert abs(data.joint_velocity[-1]) * SHEAVE_RADIUS_M < 1e-3, 'at rest: under 1 mm/s'
    spacing_ns = np.diff(data.recording.imu_stamp_ns)
    assert spacing_ns.min() == spacing_ns.max() == 1_000_000, 'every IMU sample is recorded'
    assert data.imu.shape == (len(data.imu_time), 3)
    assert data.imu[:, 0].mean() == pytest.approx(-9.81, abs=0.05), 'x reads -g at rest'
    assert data.joint_time[-1] >= rig.time - 0.1


@pytest.mark.slow
@pytest.mark.rig(lockstep=True)
def test_in_lockstep_a_move_ends_within_a_millimetre_and_every_period_is_answered(
    rig: Rig,
) -> None:
    target_m = 1.5
    rig.run_node(
        'vfd_controller',
        parameters={'lockstep.enabled': True, 'plan.type': 'move', 'plan.target_length': target_m},
    )
    rig.wait_until(lambda state: abs(state.length - target_m) < 1e-3 and abs(state.speed) < 1e-4)
    data = rig.stop()

    assert TOP_M + data.joint_position[-1] * SHEAVE_RADIUS_M == pytest.approx(target_m, abs=1e-3)
    period_s = 0.01  # lockstep.period: one joint state per period, stamped at its end
    assert np.allclose(np.diff(data.joint_time), period_s, rtol=0, atol=1e-9)
    assert data.joint_time[0] == 0.0, 'the t = 0 joint state opens the run'
    assert np.all(data.applied['command_age'] == 0.0), (
        'every period applied the answer to the joint state before it'
    )


@pytest.mark.slow
@pytest.mark.rig(lockstep=True, namespace='/lab1')
def test_a_rig_in_a_namespace_runs_its_nodes_there_and_records_its_topics(rig: Rig) -> None:
    target_m = 1.2
    rig.run_node(
        'vfd_controller',
        parameters={'lockstep.enabled': True, 'plan.type': 'move', 'plan.target_length': target_m},
    )
    rig.wait_until(lambda state: abs(state.length - target_m) < 1e-3 and abs(state.speed) < 1e-4)
    rig.pause()  # the simulator's service in /lab1
    data = rig.stop()

    assert rig.ros_args == ['--ros-args', '-r', '__ns:=/lab1']
    assert TOP_M + data.joint_position[-1] * SHEAVE_RADIUS_M == pytest.approx(target_m, abs=1e-3)
    recorded = set(data.recording.counts)
    assert {topics.in_namespace(topics.IMU, '/lab1'), '/lab1/hoist/drive/joint_states'} <= recorded
    assert not [name for name in recorded if name.startswith('/hoist/')]


@pytest.mark.slow
@pytest.mark.rig(parameters={'travel.max_length': 1.0})
def test_a_limit_switch_latches_a_fault_that_reset_clears_and_a_new_command_restarts(
    rig: Rig, tmp_path: Path
) -> None:
    script = tmp_path / 'constant_speed.py'
    script.write_text(SPEED_PUBLISHER)
    down = 0.5 * GEAR_RATIO / SHEAVE_RADIUS_M  # motor speed for 0.5 m/s down (rad/s)
    controller = rig.run([sys.executable, str(script), str(down)], name='constant_speed')
    assert 'lower limit switch' in rig.wait_for_fault()
    faulted = rig.state
    assert faulted is not None and faulted.length > 1.0
    controller.stop()

    after_reset = rig.reset()
    assert after_reset is not None and after_reset.time > faulted.time
    assert after_reset.fault is None and after_reset.length == pytest.approx(TOP_M, abs=1e-6)
    at_rest = rig.wait_until_time(after_reset.time + 1.0)
    assert at_rest.length == pytest.approx(TOP_M, abs=1e-9), 'no new command: it stays put'

    rig.run([sys.executable, str(script), str(down)], name='constant_speed')
    assert rig.wait_until(lambda state: state.length > TOP_M + 0.05).speed > 0.0
    rig.stop()


@pytest.mark.slow
def test_signal_generator_drives_the_exciter_at_its_frequency_and_amplitude(rig: Rig) -> None:
    amplitude_m, frequency_hz = 1e-3, 5.0
    rig.run_node(
        'signal_generator',
        parameters={'amplitude': amplitude_m, 'frequency': frequency_hz, 'publish_rate': 200.0},
    )
    start = rig.wait_until(lambda state: abs(state.values['exciter_command']) > 0.0)
    rig.wait_until_time(start.time + 3.0)
    data = rig.stop()

    command = data.applied['exciter_command']
    t = data.applied['time']
    # one time base: rig time (the applied stamps are float64 epoch s in real time: 0.2 us)
    assert t[0] == pytest.approx(data.imu_time[0], abs=1e-6)
    # the rope state's stamp is float64 epoch s as well: rig time from it holds to 0.25 us
    assert data.rope['time'][0] == pytest.approx(data.rope['t'][0], abs=1e-6), 'no reset'

    running = np.flatnonzero(command != 0.0)
    command, t = command[running[0] : running[-1]], t[running[0] : running[-1]]
    rising = np.flatnonzero((command[:-1] < 0.0) & (command[1:] >= 0.0))
    # The median period over windows of 5 cycles: the generator runs on wall time beside a busy
    # core, and a stalled output moves a crossing, which spoils only the two windows it ends.
    span = 5
    assert len(rising) > 2 * span, rising
    measured_hz = span / np.median(t[rising[span:]] - t[rising[:-span]])
    assert measured_hz == pytest.approx(frequency_hz, rel=0.01)
    assert np.abs(command).max() == pytest.approx(amplitude_m, rel=0.02)
    assert np.abs(data.rope['e']).max() > 0.5 * amplitude_m, 'the exciter follows its command'


def test_processes_are_always_stopped_and_the_domain_released(tmp_path: Path) -> None:
    with Rig(tmp_path) as rig:
        sleeper = rig.run([sys.executable, '-c', 'import time; time.sleep(600)'], name='sleeper')
        lock = os.open(LOCK_DIR / f'{rig.domain_id}.lock', os.O_RDWR)
        with pytest.raises(BlockingIOError):
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert rig.env['ROS_DOMAIN_ID'] == str(rig.domain_id)
        assert rig.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == os.environ.get(
            'ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'
        )
    assert sleeper.poll() is not None and rig.simulator.poll() is not None
    fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # free again
    os.close(lock)


def test_a_process_that_dies_is_reported_with_the_end_of_its_log(rig: Rig) -> None:
    rig.run([sys.executable, '-c', 'import sys; print("no drive found"); sys.exit(3)'], name='c')
    with pytest.raises(RigError, match=r'(?s)c exited with code 3.*no drive found'):
        rig.wait_until_time(1e6, timeout_s=60.0)


@pytest.mark.slow
# duration at the start (as run_until's docstring says): the participant drives the rig from its
# first answer, and a fast machine passes t = 5 s before a later run_until(5.0) could land.
@pytest.mark.rig(lockstep=True, duration=5.0)
def test_a_participant_written_the_obvious_way_runs_in_lockstep_without_a_republish(
    rig: Rig, tmp_path: Path
) -> None:
    # controller_guide.md's node: it answers each joint state at once, no wait for the match.
    run_participant(rig, guide_participant(tmp_path), 1.2, 'my_controller')
    end = rig.run_until(5.0)
    data = rig.stop()

    assert end.time == pytest.approx(5.0, abs=1e-9)
    assert data.imu_time[-1] == pytest.approx(5.0, abs=1e-9), 'the run ended at run_until'
    assert TOP_M + data.joint_position[-1] * SHEAVE_RADIUS_M == pytest.approx(1.2, abs=1e-3)
    log = (rig.directory / 'logs' / 'rig_simulator.log').read_text()
    assert 'no answer on' not in log, 'never waited for lockstep.timeout nor republished'
    assert 'every participant answered t = 0' in log
    assert data.joint_time[0] == 0.0
    assert np.allclose(np.diff(data.joint_time), PERIOD_S, rtol=0, atol=1e-9), 'no repeat'
    assert np.all(data.applied['command_age'] == 0.0), 'each period: the answer before it'


@pytest.mark.slow
def test_two_participants_give_the_same_bag_twice(
    rig_factory: Callable[..., Rig], tmp_path: Path
) -> None:
    script = guide_participant(tmp_path)
    generator = {
        'lockstep.enabled': True,
        'waveform': 'sine',
        'amplitude': 5e-4,
        'frequency': 8.0,
        'publish_rate': 1 / PERIOD_S,
    }
    bags = []
    for _ in range(2):
        rig = rig_factory(
            lockstep=True,
            lockstep_topics=[topics.SPEED_COMMAND, topics.EXCITER_COMMAND],
            duration=2.0,
            parameters={'seed': 3},  # noise on, seeded
        )
        rig.run_node('signal_generator', parameters=generator)
        run_participant(rig, script, 1.2, 'my_controller')
        rig.wait_until_time(2.0)
        rig.stop()  # the rig is one domain at a time: ROS_DOMAIN_ID may name a single one
        bags.append(rig.bag)

    assert first_difference(*bags) == '', 'the same messages on every topic, in order'
    messages = every_message(bags[0])
    assert len(messages[topics.IMU]) == 2000
    assert len(messages[topics.JOINT_STATES]) == 201, 't = 0 once, then one per period'


@pytest.mark.slow
def test_stop_ends_the_guides_participant_with_exit_0_in_20_of_20(
    rig: Rig, tmp_path: Path
) -> None:
    script = guide_participant(tmp_path)
    jitter = random.Random(19)
    codes = []
    for pair in range(10):  # two at a time, each stopped at a different moment of its spin
        nodes = [f'stop_{pair}_{k}' for k in range(2)]
        for node in nodes:
            run_participant(rig, script, TOP_M, node)  # at the top already: it holds 0
        processes = [p for p in rig.processes if p.name in nodes]
        for process in processes:
            rig.wait_until_time(rig.time + jitter.uniform(0.0, 0.2))
            result = process.stop()
            codes.append(result.code)
            assert result.code == 0, process.log_tail()
    assert codes == [0] * 20


@pytest.mark.slow
@pytest.mark.rig(lockstep=True, parameters={'travel.max_length': 1.0})
def test_a_limit_switch_in_lockstep_is_seen_by_rig_fault_at_its_sample(
    rig: Rig, tmp_path: Path
) -> None:
    run_participant(rig, guide_participant(tmp_path), 1.5, 'my_controller')  # past 1.05 m
    assert rig.wait_for_fault() == 'lower limit switch'
    state = rig.state  # the participant goes on answering: maybe a later state already
    assert state is not None and state.fault_time is not None
    data = rig.stop()

    fault = data.rope['fault']
    first = int(np.flatnonzero(fault == 2)[0])
    assert np.all(fault[:first] == 0), 'no fault before it'
    assert data.rope['fault_stamp'][first] - data.origin == pytest.approx(state.fault_time)
    reported = data.rope['time'][first] - state.fault_time
    assert 0.0 <= reported < PERIOD_S, 'a rope state within the period it latched in'
    at = np.searchsorted(data.imu_time, state.fault_time)
    lengths = np.interp(data.imu_time[at - 1 : at + 1], data.rope['time'], data.rope['l'])
    assert lengths[-1] == pytest.approx(1.05, abs=2e-3), 'the switch at max_length + 0.05 m'


def test_stop_says_why_a_node_did_not_exit_0_with_the_end_of_its_log(rig: Rig) -> None:
    failing = textwrap.dedent("""
        import signal, sys, time
        def leave(*_):
            print('cleanup failed: the drive did not answer', flush=True)
            sys.exit(1)
        signal.signal(signal.SIGINT, leave)
        print('ready', flush=True)
        time.sleep(600)
    """)
    process = rig.run([sys.executable, '-c', failing], name='mine')
    while 'ready' not in process.log_tail():
        rig.wait_until_time(rig.time + 0.05)
    with pytest.raises(RigError, match=r'(?s)mine exited with code 1.*cleanup failed'):
        rig.stop()


def test_the_domain_comes_from_the_option_then_ros_domain_id(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv('ROS_DOMAIN_ID', '42')
    assert domain_ids() == [42]
    assert domain_ids('30-32') == [30, 31, 32] and domain_ids('7,9') == [7, 9]
    monkeypatch.delenv('ROS_DOMAIN_ID')
    assert domain_ids() == list(range(1, 101))
    with pytest.raises(RigError, match='rig_domain_ids'):
        domain_ids('300')


FAILING_TEST = textwrap.dedent("""
    import sys

    def test_my_controller(rig):
        rig.run([sys.executable, '-c', 'import time; print("hello from my node", flush=True);'
                 ' time.sleep(600)'], name='mine')
        rig.wait_until_time(0.5)
        assert rig.state.length > 2.0, 'the car never went down'
""")


@pytest.mark.slow
def test_a_failing_test_reports_the_bag_the_log_tails_and_a_plot(tmp_path: Path) -> None:
    (tmp_path / 'test_mine.py').write_text(FAILING_TEST)
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'pytest',
            '-q',
            '-p',
            'no:cacheprovider',
            f'--basetemp={tmp_path / "inner"}',
            str(tmp_path / 'test_mine.py'),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    output = result.stdout + result.stderr
    assert result.returncode == 1, output
    assert 'the car never went down' in output
    bag = next((tmp_path / 'inner').glob('**/rig1/bag'), None)
    assert bag is not None and f'{bag}' in output, output
    assert 'rig rig1: rig_simulator log' in output and 'rig rig1: mine log' in output
    assert 'hello from my node' in output
    plot = bag.parent / 'failure.png'
    assert f'{plot}' in output and plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
