"""`vfd_controller` in a real graph: holds until the drive reports, then plays the down run."""

from __future__ import annotations

from ros_support import GraphProbe, NodeProcess
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from hoist_rig_sim.plant import DriveParameters

ARGS = ['--ros-args', '-p', 'initial_wait:=0.2', '-p', 'command_rate:=200.0']


def motor_speed_of(rope_speed: float) -> float:
    drive = DriveParameters()
    return drive.gear_ratio * rope_speed / drive.sheave_radius


def test_setpoints_wait_for_the_drive_then_follow_the_down_run(ros_env: dict[str, str]) -> None:
    with NodeProcess('vfd_controller', ARGS, ros_env), GraphProbe() as probe:
        setpoints: list[float] = []
        probe.node.create_subscription(
            Float64, '/hoist/motor/speed_command', lambda m: setpoints.append(m.data), 100
        )
        assert probe.spin_until(lambda: len(setpoints) >= 50, 20.0), 'no setpoints'
        assert set(setpoints) == {0.0}, 'the plan must not start before the drive reports'

        drive = probe.node.create_publisher(JointState, '/hoist/drive/joint_states', 10)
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

        client = probe.node.create_client(Trigger, '/vfd_controller/stop')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert probe.spin_until(future.done, 10.0)
        assert future.result().success
        setpoints.clear()
        probe.spin_until(lambda: len(setpoints) >= 20, 5.0)
        assert setpoints[-10:] == [0.0] * 10, 'stop holds the car'
