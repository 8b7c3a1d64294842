"""`vfd_controller`: the frequency-converter controller of the rig.

Plays motion plans - the paper's down - pause - up cycle (Fig. 5), a single move to a target
length, or a plan file (config/plans/paper_cycle.yaml) - and publishes the motor shaft speed
setpoint (rad/s, positive lowers the car) on /hoist/motor/speed_command. The logic is
`hoist_rig_sim.control.VfdCore`; this node feeds it the drive's feedback from
/hoist/drive/joint_states and its time: the node clock on a timer, or, with
`lockstep.enabled:=true`, the stamp of each joint-state message, answered with exactly one
setpoint.
Swap it for your own controller publishing std_msgs/Float64 on the same topic.
"""

from __future__ import annotations

from collections.abc import Sequence
import json
import math
import sys
import threading

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from hoist_rig_sim import node_parameters, topics
from hoist_rig_sim.control import (
    ControllerState,
    SpeedCommander,
    VfdCore,
    load_plan_file,
    plan_spec_from_parameters,
)
from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.node_parameters.vfd_controller import travel_limits
from hoist_rig_sim.nodes import _diagnostics as diag
from hoist_rig_sim.nodes._cli import parse_node_arguments, spin_node
from hoist_rig_sim.nodes._lockstep import LockstepParticipant
from hoist_rig_sim.nodes._params import SchemaCheckedNode, parameters_help, specs_of

NODE_NAME = 'vfd_controller'
COMMAND_TOPIC = topics.SPEED_COMMAND
FEEDBACK_TOPIC = topics.JOINT_STATES
STATUS_TOPIC = '~/status'

# The table (node_parameters.vfd_controller) is the core's schemas; what depends on other
# parameters (a target within the travel limits in use, a plan file's limits) is checked when the
# plan is built.
PARAMETERS = specs_of(node_parameters.table(NODE_NAME))
DESCRIPTION = (
    "Frequency-converter controller of the hoisting rig: plays a motion plan (the paper's\n"
    'cycle, a move to a length, or a plan file) and publishes the motor speed setpoint\n'
    f'[rad/s] on {COMMAND_TOPIC}; status (JSON) on {STATUS_TOPIC}. Services\n'
    '(std_srvs/Trigger): ~/start the configured plan, ~/stop (ramped to rest),\n'
    '~/emergency_stop (setpoint 0 at once). See msg_docs/vfd_controller.md.'
)


def status_json(core: VfdCore) -> str:
    """The status as a JSON object; NaN (unknown) as null."""
    status = vars(core.status())
    return json.dumps(
        {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in status.items()}
    )


class VfdController(LockstepParticipant, SchemaCheckedNode):
    """Feeds a `VfdCore` with time and feedback, publishes its setpoints and status."""

    def __init__(self, **node_options: object) -> None:
        super().__init__(NODE_NAME, **node_options)  # type: ignore[arg-type]
        self.declare_checked(PARAMETERS)
        self._core = self._build_core(self._values())
        self._lock = threading.Lock()  # the core is shared by the executor and lockstep threads
        self._length: float | None = None
        self._speed: float | None = None
        self._published = 0
        self._status_period = 1.0 / float(self.get_parameter('status_rate').value)
        self._last_status: tuple[float, str] | None = None
        if not self.get_parameter('lockstep.enabled').value:
            feedback, command = topics.relative(FEEDBACK_TOPIC), topics.relative(COMMAND_TOPIC)
            self.create_subscription(JointState, feedback, self._on_joint_states, 10)
            self._publisher = self.create_publisher(Float64, command, 10)
            rate = float(self.get_parameter('command_rate').value)
            self.create_timer(1.0 / rate, self._on_tick)
        self._status = self.create_publisher(String, STATUS_TOPIC, 10)
        self._diagnostics = diag.create_diagnostics_publisher(self)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.create_service(Trigger, '~/emergency_stop', self._on_emergency_stop)
        self.create_timer(diag.DIAGNOSTICS_PERIOD_S, self._on_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.get_parameter('autostart').value:
            with self._lock:
                self._core.request_start()  # PlanError (exit 1, the reason printed) if refused
        if self.get_parameter('lockstep.enabled').value:  # last: its thread answers at once
            self.start_lockstep(topics.relative(COMMAND_TOPIC), self._answer)

    # -- configuration -----------------------------------------------------------------------

    def _values(self) -> dict[str, object]:
        return {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS}

    def _build_core(self, values: dict[str, object]) -> VfdCore:
        """A core for the parameter values, with the selected plan loaded (HoistRigSimError)."""
        travel = travel_limits(values)
        commander = SpeedCommander(
            sheave_radius=float(values['drive.sheave_radius']),  # type: ignore[arg-type]
            gear_ratio=float(values['drive.gear_ratio']),  # type: ignore[arg-type]
            position_gain=float(values['position_gain']),  # type: ignore[arg-type]
            lag_compensation=float(values['lag_compensation']),  # type: ignore[arg-type]
        )
        core = VfdCore(
            commander,
            travel,
            tolerance=float(values['tolerance']),  # type: ignore[arg-type]
            rest_speed=float(values['rest_speed']),  # type: ignore[arg-type]
            settle_timeout=float(values['settle_timeout']),  # type: ignore[arg-type]
            wait_for_drive=bool(values['wait_for_drive']),
        )
        core.load(plan_spec_from_parameters(values, travel))
        return core

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate a change; plan changes apply at the next ~/start, tuning at once."""
        values = self._values()  # each value passed its schema (SchemaCheckedNode)
        values.update((parameter.name, parameter.value) for parameter in parameters)
        try:
            new = self._build_core(values)
            changed_file = next((p.value for p in parameters if p.name == 'plan.file'), '')
            if changed_file and values['plan.type'] != 'file':  # checked when set (msg_docs)
                new.check(load_plan_file(str(changed_file)))
        except HoistRigSimError as error:
            return SetParametersResult(successful=False, reason=str(error))
        assert new.spec is not None
        with self._lock:
            core = self._core
            core.commander, core.travel = new.commander, new.travel
            core.tolerance, core.rest_speed = new.tolerance, new.rest_speed
            core.settle_timeout, core.wait_for_drive = new.settle_timeout, new.wait_for_drive
            core.load(new.spec)
        return SetParametersResult(successful=True)

    # -- feedback and setpoints --------------------------------------------------------------

    def _feedback(self, message: JointState) -> None:
        radius = self._core.commander.sheave_radius
        if message.position:
            self._length = self._core.travel.min_length + message.position[0] * radius
        if message.velocity:
            self._speed = message.velocity[0] * radius

    def _on_joint_states(self, message: JointState) -> None:
        with self._lock:
            self._feedback(message)

    def _on_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:  # sim time before the first /clock message
            return
        with self._lock:
            setpoint = self._step(now_ns * 1e-9)
        self._publisher.publish(Float64(data=setpoint))

    def _answer(self, message: JointState, stamp_ns: int) -> float:
        """Lockstep (answering thread): the setpoint for this joint state, at its stamp."""
        with self._lock:
            self._feedback(message)
            return self._step(stamp_ns * 1e-9)

    def _step(self, t: float) -> float:
        """The core at time t (s): setpoint (rad/s); status and events published (lock held)."""
        setpoint = self._core.update(t, self._length, self._speed)
        self._published += 1
        for event in self._core.take_events():
            if 'missed' in event or 'refused' in event:
                self.get_logger().error(event)
            else:
                self.get_logger().info(event)
        state = self._core.state.value
        last = self._last_status
        if last is None or last[1] != state or t - last[0] >= self._status_period:
            self._last_status = (t, state)
            self._status.publish(String(data=status_json(self._core)))
        return setpoint

    # -- services ----------------------------------------------------------------------------

    def _on_start(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            with self._lock:
                self._core.request_start()
        except HoistRigSimError as error:
            response.success, response.message = False, f'refused: {error}'
            return response
        name = self._core.spec.name if self._core.spec else ''
        response.success, response.message = True, f'plan {name!r} starts'
        return response

    def _on_stop(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            response.success, response.message = True, self._core.stop()
        return response

    def _on_emergency_stop(
        self, _request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        with self._lock:
            response.success, response.message = True, self._core.emergency_stop()
        self.get_logger().warning(response.message)
        return response

    def _on_diagnostics(self) -> None:
        with self._lock:
            status = self._core.status()
        level = diag.OK
        if status.targets_missed or status.state == ControllerState.OFF_TARGET.value:
            level = diag.ERROR
        elif status.state == ControllerState.EMERGENCY_STOP.value:
            level = diag.WARN
        message = status.state
        if self._lockstep is not None and self._lockstep.error:
            level, message = diag.ERROR, self._lockstep.error
        values = {
            'plan': status.plan,
            'segment': status.segment,
            'progress': status.progress,
            'position_error_m': status.position_error,
            'targets_reached': status.targets_reached,
            'targets_missed': status.targets_missed,
            'setpoints_published': self._published,
            'lockstep': self._lockstep is not None,
        }
        if self._lockstep is not None:
            values['lockstep_answers'] = self._lockstep.answered
            values['lockstep_repeated_stamps'] = self._lockstep.repeated
        diag.publish_status(
            self, self._diagnostics, diag.diagnostic_status(self, level, message, values)
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim vfd_controller`."""
    _, ros_args = parse_node_arguments(
        argv, description=DESCRIPTION, epilog=parameters_help(PARAMETERS)
    )
    return spin_node(VfdController, ros_args)


if __name__ == '__main__':
    sys.exit(main())
