"""`vfd_controller`: the frequency-converter controller of the rig.

Runs the paper's motion curves (Fig. 5): wait at the top, down to travel.max_length, pause, up
to travel.min_length, for `cycles` cycles, and publishes the motor shaft speed setpoint (rad/s,
positive lowers the car) on /hoist/motor/speed_command. With drive feedback on
/hoist/drive/joint_states it corrects the length error; without it, it is pure feed-forward.
Swap it for your own controller publishing std_msgs/Float64 on the same topic.
"""

from __future__ import annotations

from collections.abc import Sequence
import sys

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from hoist_rig_sim import topics
from hoist_rig_sim.control.motion_plan import (
    PROFILE_KINDS,
    CyclePlan,
    SpeedCommander,
    build_cycle_plan,
)
from hoist_rig_sim.model.errors import HoistRigSimError
from hoist_rig_sim.nodes import _diagnostics as diag
from hoist_rig_sim.nodes._cli import parse_node_arguments, spin_node
from hoist_rig_sim.nodes._params import ParameterSpec, declare_parameters, parameters_help
from hoist_rig_sim.nodes._plant_parameters import drive_geometry_specs
from hoist_rig_sim.nodes._rig_parameters import rig_parameter_specs, rig_parameters_from_node
from hoist_rig_sim.plant import DriveParameters

NODE_NAME = 'vfd_controller'
COMMAND_TOPIC = topics.SPEED_COMMAND
FEEDBACK_TOPIC = topics.JOINT_STATES

PLAN_PARAMETERS = (
    ParameterSpec('profile', 'trapezoidal', 'speed profile of each run', choices=PROFILE_KINDS),
    ParameterSpec('initial_wait', 1.0, 'rest at the top before the first run [s]', 0.0, 3600.0),
    ParameterSpec('pause', 2.0, 'rest at the bottom and between cycles [s]', 0.0, 3600.0),
    ParameterSpec('cycles', 1, 'number of down-pause-up cycles', 1, 100000),
    ParameterSpec(
        'position_gain', 1.0, 'length error feedback at rest [1/s]; 0 = open loop', 0.0, 50.0
    ),
    ParameterSpec(
        'lag_compensation',
        DriveParameters().motor_time_constant,
        'lead on the planned speed, v + T a, for the drive motor lag [s]',
        0.0,
        1.0,
    ),
    ParameterSpec(
        'command_rate', 100.0, 'setpoint publication rate [Hz]', 1.0, 2000.0, read_only=True
    ),
    ParameterSpec('autostart', True, 'start the plan once the drive reports (or at once)'),
    ParameterSpec(
        'wait_for_drive', True, 'hold the plan until the first joint_states message arrives'
    ),
)
TRAVEL_PARAMETERS = rig_parameter_specs(prefixes=('travel.',))
PARAMETERS = PLAN_PARAMETERS + TRAVEL_PARAMETERS + drive_geometry_specs()
DESCRIPTION = (
    'Frequency-converter controller of the hoisting rig: plays the down - pause - up motion\n'
    f'plan and publishes the motor speed setpoint [rad/s] on {COMMAND_TOPIC}. Services:\n'
    '~/start (std_srvs/Trigger) restarts the plan now, ~/stop holds the car (setpoint 0).'
)


class VfdController(Node):
    """Publishes the speed setpoint of the current plan on a timer."""

    def __init__(self, **node_options: object) -> None:
        super().__init__(NODE_NAME, **node_options)  # type: ignore[arg-type]
        declare_parameters(self, PARAMETERS)
        self._plan, self._commander = self._build(self._values())
        self._plan_start_ns: int | None = None
        self._running = bool(self.get_parameter('autostart').value)
        self._measured_length: float | None = None
        self._published = 0
        self._publisher = self.create_publisher(Float64, COMMAND_TOPIC, 10)
        self.create_subscription(JointState, FEEDBACK_TOPIC, self._on_joint_states, 10)
        self._diagnostics = diag.create_diagnostics_publisher(self)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        rate = self.get_parameter('command_rate').value
        self.create_timer(1.0 / rate, self._on_tick)
        self.create_timer(diag.DIAGNOSTICS_PERIOD_S, self._on_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def _values(self) -> dict[str, object]:
        return {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS}

    def _build(self, values: dict[str, object]) -> tuple[CyclePlan, SpeedCommander]:
        """Validated plan and commander from parameter values; raises HoistRigSimError."""
        travel_values = {spec.name: values[spec.name] for spec in TRAVEL_PARAMETERS}
        travel = rig_parameters_from_node(self, TRAVEL_PARAMETERS, travel_values).travel
        plan = build_cycle_plan(
            travel,
            kind=str(values['profile']),  # type: ignore[arg-type]
            initial_wait=float(values['initial_wait']),
            pause=float(values['pause']),
            cycles=int(values['cycles']),
        )
        commander = SpeedCommander(
            sheave_radius=float(values['drive.sheave_radius']),
            gear_ratio=float(values['drive.gear_ratio']),
            position_gain=float(values['position_gain']),
            lag_compensation=float(values['lag_compensation']),
        )
        return plan, commander

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        values = self._values()
        values.update({parameter.name: parameter.value for parameter in parameters})
        try:
            self._plan, self._commander = self._build(values)
        except HoistRigSimError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _on_joint_states(self, message: JointState) -> None:
        if not message.position:
            return
        travel_top = float(self.get_parameter('travel.min_length').value)
        self._measured_length = travel_top + message.position[0] * self._commander.sheave_radius

    def _on_start(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._running = True
        self._plan_start_ns = None
        response.success, response.message = True, 'plan restarted'
        return response

    def _on_stop(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._running = False
        response.success, response.message = True, 'holding: setpoint 0 rad/s'
        return response

    def _plan_time_s(self) -> float | None:
        """Seconds into the plan, or None while it has not started."""
        if not self._running or self._plan_start_ns is None:
            return None
        return (self.get_clock().now().nanoseconds - self._plan_start_ns) * 1e-9

    def _start_when_ready(self) -> None:
        """Start the plan clock once the clock runs and, if asked, the drive has reported."""
        now_ns = self.get_clock().now().nanoseconds
        if not self._running or self._plan_start_ns is not None or now_ns == 0:
            return  # not asked to run, already running, or sim time before the first /clock
        if self.get_parameter('wait_for_drive').value and self._measured_length is None:
            return
        self._plan_start_ns = now_ns

    def _on_tick(self) -> None:
        self._start_when_ready()
        plan_time = self._plan_time_s()
        setpoint = 0.0
        if plan_time is not None:
            planned = self._plan.sample(plan_time)
            setpoint = self._commander.motor_speed(planned, self._measured_length)
        self._publisher.publish(Float64(data=setpoint))
        self._published += 1

    def _on_diagnostics(self) -> None:
        plan_time = self._plan_time_s()
        if plan_time is None:
            state = 'holding' if not self._running else 'waiting for the drive'
        elif plan_time >= self._plan.duration:
            state = 'plan finished'
        else:
            state = f'running: {self._plan.segment_at(plan_time).name}'
        values = {
            'plan_time_s': plan_time if plan_time is not None else 'not started',
            'plan_duration_s': self._plan.duration,
            'measured_length_m': self._measured_length
            if self._measured_length is not None
            else 'none',
            'setpoints_published': self._published,
        }
        status = diag.diagnostic_status(self, diag.OK, state, values)
        diag.publish_status(self, self._diagnostics, status)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim vfd_controller`."""
    _, ros_args = parse_node_arguments(
        argv, description=DESCRIPTION, epilog=parameters_help(PARAMETERS)
    )
    return spin_node(VfdController, ros_args)


if __name__ == '__main__':
    sys.exit(main())
