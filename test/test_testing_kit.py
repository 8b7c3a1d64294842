"""The test kit (`hoist_rig_sim.testing`): the rig under a controller's tests, as a user has it.

These tests use `vfd_controller`, `signal_generator` and small scripts through the `rig`
fixture exactly as a user's tests use their own nodes.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
import sys
import textwrap

import numpy as np
import pytest

from hoist_rig_sim import topics
from hoist_rig_sim.control.motion_plan import build_cycle_plan
from hoist_rig_sim.model.parameters import TravelParameters
from hoist_rig_sim.testing import LOCK_DIR, Rig, RigError

SHEAVE_RADIUS_M = 0.05  # drive.sheave_radius default
GEAR_RATIO = 10.0  # drive.gear_ratio default
TOP_M = 0.8  # travel.min_length default

SPEED_PUBLISHER = textwrap.dedent(f"""
    # A user's minimal controller: a constant motor speed setpoint at 50 Hz.
    import sys
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from std_msgs.msg import Float64

    rclpy.init()
    node = rclpy.create_node('constant_speed')
    publisher = node.create_publisher(Float64, {topics.SPEED_COMMAND!r}, 10)
    node.create_timer(0.02, lambda: publisher.publish(Float64(data=float(sys.argv[1]))))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):  # SIGINT in the wait: the latter
        pass
    except _rclpy.RCLError:  # Jazzy: SIGINT between two waits ("context is not valid")
        if rclpy.ok():
            raise
""")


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
    controller.stop()

    assert 'faults cleared' in rig.reset()
    after_reset = rig.wait_until(lambda state: state.fault is None)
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
    t = data.applied['stamp']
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
