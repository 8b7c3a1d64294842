"""`signal_generator`: the rig's function generator, driving the exciter at the rope's top.

Publishes the commanded exciter displacement (m) on /hoist/exciter/command: sine, square,
triangle, linear or logarithmic chirp, burst or band-limited white noise
(`hoist_rig_sim.control.waveforms`), gated always, never or only while the rope moves, with raised
cosine fades (`hoist_rig_sim.control.GeneratorCore`). Its time is, in real time, the system
time of absolute deadlines every 1 / `publish_rate`, kept by an output thread of its own that
also takes the joint states (`_paced_output.PacedOutput`: no executor callback per output);
with use_sim_time the node clock (sim time) on an executor timer at `publish_rate`; with
`lockstep.enabled:=true` the stamp of each /hoist/drive/joint_states message, answered with
exactly one command. Swap it for your own node publishing std_msgs/Float64 on the same topic.
"""

from __future__ import annotations

from collections.abc import Sequence
import sys
import threading

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hoist_rig_sim import node_parameters, topics
from hoist_rig_sim.control.generator import GeneratorCore, generator_settings
from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.nodes import _diagnostics as diag
from hoist_rig_sim.nodes._cli import parse_node_arguments, spin_node
from hoist_rig_sim.nodes._lockstep import LockstepParticipant
from hoist_rig_sim.nodes._paced_output import PacedOutput
from hoist_rig_sim.nodes._params import SchemaCheckedNode, parameters_help, specs_of

NODE_NAME = 'signal_generator'
COMMAND_TOPIC = topics.EXCITER_COMMAND
FEEDBACK_TOPIC = topics.JOINT_STATES

# The table (node_parameters.signal_generator) is the core's schemas; what depends on other
# parameters is checked by control.generator.generator_settings.
PARAMETERS = specs_of(node_parameters.table(NODE_NAME))
NS_PER_S = 1_000_000_000
# An output interval longer than both is a gap in the schedule: reported, never hidden.
LATE_PERIODS = 2.0  # periods of publish_rate
LATE_FLOOR_NS = 10_000_000  # 10 ms: shorter hiccups of a 1 kHz timer are scheduling jitter
DESCRIPTION = (
    'Function generator of the hoisting rig: publishes the exciter command [m] on\n'
    f'{COMMAND_TOPIC} (std_msgs/Float64): sine, square, triangle, linear or log chirp,\n'
    'burst, band-limited noise; gated always, never or while the rope moves, with raised-cosine\n'
    'fades. Real time: every 1/publish_rate from an output thread (system time); sim time\n'
    '(use_sim_time): on a timer at publish_rate; lockstep: one command per\n'
    f'{FEEDBACK_TOPIC} message at its stamp. See msg_docs/signal_generator.md.'
)


class OutputTiming:
    """Gaps in the output schedule: intervals over LATE_PERIODS periods and LATE_FLOOR_NS.

    rcl skips the periods a late timer missed, so a starved process shows as long intervals,
    not as a burst. A clock that goes back (a reset on simulated time) starts afresh.
    """

    def __init__(self, period_ns: int) -> None:
        self._late_ns = max(LATE_PERIODS * period_ns, LATE_FLOOR_NS)
        self._last_ns = 0
        self._reported = 0
        self.gaps = 0
        self.longest_gap_ns = 0

    def tick(self, now_ns: int) -> None:
        """One output at `now_ns` (ns: the node's clock on a timer, monotonic in real time)."""
        interval = now_ns - self._last_ns
        if self._last_ns and interval > self._late_ns:
            self.gaps += 1
            self.longest_gap_ns = max(self.longest_gap_ns, interval)
        self._last_ns = now_ns

    def new_gaps(self) -> int:
        """Gaps since the last call."""
        new, self._reported = self.gaps - self._reported, self.gaps
        return new


class SignalGenerator(LockstepParticipant, SchemaCheckedNode):
    """Feeds a `GeneratorCore` with time and rope speed and publishes its output."""

    _paced: PacedOutput | None = None  # real time: the output thread

    def __init__(self, **node_options: object) -> None:
        super().__init__(NODE_NAME, **node_options)  # type: ignore[arg-type]
        self.declare_checked(PARAMETERS)
        self._core = GeneratorCore(*generator_settings(self._values()))
        self._lock = threading.Lock()  # the core is shared by the executor and lockstep threads
        self._rate = float(self.get_parameter('publish_rate').value)
        self._sheave_radius = float(self.get_parameter('drive.sheave_radius').value)
        self._rope_speed: float | None = None
        self._last_stamp_ns = -1
        self._stamp_period: float | None = None
        self._published = 0
        self._output_timing = OutputTiming(round(NS_PER_S / self._rate))
        lockstep = bool(self.get_parameter('lockstep.enabled').value)
        if not lockstep and self.get_parameter('use_sim_time').value:
            feedback, command = topics.relative(FEEDBACK_TOPIC), topics.relative(COMMAND_TOPIC)
            self.create_subscription(JointState, feedback, self._on_joint_states, 10)
            self._publisher = self.create_publisher(Float64, command, 10)
            self.create_timer(1.0 / self._rate, self._on_tick)
        elif not lockstep:
            self._paced = PacedOutput(
                self,
                rate=self._rate,
                output_topic=topics.relative(COMMAND_TOPIC),
                feedback_topic=topics.relative(FEEDBACK_TOPIC),
                qos=QoSProfile(depth=10),
                value_at=self._value_at,
                on_output=self._output_timing.tick,
            )
        self._diagnostics = diag.create_diagnostics_publisher(self)
        self.create_timer(diag.DIAGNOSTICS_PERIOD_S, self._on_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self._paced is not None:  # last: its thread publishes at once
            self._paced.start()
        if lockstep:  # last: its thread answers at once
            self.start_lockstep(topics.relative(COMMAND_TOPIC), self._answer)

    def _values(self) -> dict[str, object]:
        return {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS}

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate the changed set as a whole; a refusal says why and changes nothing."""
        values = self._values()  # each value passed its schema (SchemaCheckedNode)
        values.update((parameter.name, parameter.value) for parameter in parameters)
        try:
            waveform, gate = generator_settings(values)
        except (HoistRigSimError, TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        with self._lock:
            self._core.configure(waveform, gate)
            self._sheave_radius = float(values['drive.sheave_radius'])  # type: ignore[arg-type]
        return SetParametersResult(successful=True)

    def _rope_speed_of(self, message: JointState) -> None:
        if message.velocity:
            self._follow_sheave(message.velocity[0])

    def _follow_sheave(self, sheave_speed: float) -> None:
        """The rope speed (m/s) from the sheave's angular velocity (rad/s); under the lock."""
        self._rope_speed = sheave_speed * self._sheave_radius

    def _output_at(self, stamp_ns: int) -> float:
        """The command at stamp_ns (ns), counted as published; under the lock."""
        self._published += 1
        return self._core.output(stamp_ns * 1e-9, self._rope_speed)

    def _on_joint_states(self, message: JointState) -> None:
        with self._lock:
            self._rope_speed_of(message)

    def _value_at(self, stamp_ns: int, joint_velocity: float | None) -> float:
        """Real time (output thread): the command at stamp_ns, after the latest joint state."""
        with self._lock:
            if joint_velocity is not None:
                self._follow_sheave(joint_velocity)
            return self._output_at(stamp_ns)

    def _on_tick(self) -> None:
        """Sim time (executor timer): the command at the node clock's now."""
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:  # sim time before the first /clock message
            return
        self._output_timing.tick(now_ns)
        with self._lock:
            value = self._core.output(now_ns * 1e-9, self._rope_speed)
        self._publisher.publish(Float64(data=value))
        self._published += 1

    def _answer(self, message: JointState, stamp_ns: int) -> float:
        """Lockstep (answering thread): the command for this joint state, at its stamp."""
        with self._lock:
            if self._last_stamp_ns >= 0 and self._stamp_period is None:
                self._check_lockstep_rate((stamp_ns - self._last_stamp_ns) * 1e-9)
            self._last_stamp_ns = stamp_ns
            self._rope_speed_of(message)
            return self._output_at(stamp_ns)

    def stop(self) -> None:
        """End the output thread and the lockstep thread, if any (the `_cli.spin_node` hook)."""
        if self._paced is not None:
            self._paced.stop()
        super().stop()

    def _check_lockstep_rate(self, period: float) -> None:
        """The lockstep output rate is the simulator's: an error if the waveform exceeds it."""
        self._stamp_period = period
        top = self._core.waveform.max_frequency
        if top > 0.5 / period:
            self.get_logger().error(
                f'the waveform reaches {top:g} Hz, above half the lockstep output rate '
                f'({1.0 / period:g} Hz / 2): it is aliased; set publish_rate to '
                f'1 / lockstep.period to have such settings refused'
            )

    def _on_diagnostics(self) -> None:
        values = self._values()
        with self._lock:
            values['messages_published'] = self._published
            values['gate_open'] = self._core.gate_open
            values['gain'] = self._core.gain
            rms = getattr(self._core.waveform, 'rms', None)
        if rms is not None:
            values['noise_rms_m'] = rms
        level = diag.OK
        state = 'publishing' if self._published else 'waiting for the clock or joint states'
        timing = self._output_timing
        values['output_gaps'] = timing.gaps
        values['longest_output_gap_s'] = timing.longest_gap_ns / NS_PER_S
        late = timing.new_gaps()
        if late:
            level = diag.WARN
            state = (
                f'output late: {late} intervals of more than {LATE_PERIODS:g} periods of '
                f'publish_rate {self._rate:g} Hz (and {LATE_FLOOR_NS / 1e6:g} ms) since the '
                f'last report, the longest '
                f'{timing.longest_gap_ns / 1e6:.1f} ms so far; the exciter held its last '
                f'command meanwhile (is this process short of CPU?)'
            )
            self.get_logger().warning(state)
        if self._paced is not None:
            values['outputs_skipped'] = self._paced.skipped
            if self._paced.error:
                level, state = diag.ERROR, self._paced.error
        if self._lockstep is not None:
            values['lockstep_repeated_stamps'] = self._lockstep.repeated
            if self._lockstep.error:
                level, state = diag.ERROR, self._lockstep.error
        status = diag.diagnostic_status(self, level, state, values)
        diag.publish_status(self, self._diagnostics, status)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim signal_generator`."""
    _, ros_args = parse_node_arguments(
        argv, description=DESCRIPTION, epilog=parameters_help(PARAMETERS)
    )
    return spin_node(SignalGenerator, ros_args)


if __name__ == '__main__':
    sys.exit(main())
