"""`signal_generator`: the rig's signal generator, driving the exciter at the rope's top.

Publishes the commanded exciter displacement e(t) (m) on /hoist/exciter/command at a fixed
rate, on the node's clock (so it follows /clock with use_sim_time). Swap it for your own node
publishing std_msgs/Float64 on the same topic.
"""

from __future__ import annotations

from collections.abc import Sequence
import sys

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from hoist_rig_sim import topics
from hoist_rig_sim.model.excitation import SineExcitation
from hoist_rig_sim.nodes import _diagnostics as diag
from hoist_rig_sim.nodes._cli import parse_node_arguments, spin_node
from hoist_rig_sim.nodes._params import (
    ParameterSpec,
    check_choice,
    declare_parameters,
    parameters_help,
)

NODE_NAME = 'signal_generator'
COMMAND_TOPIC = topics.EXCITER_COMMAND
WAVEFORMS = ('sine', 'off')

PARAMETERS = (
    ParameterSpec('waveform', 'sine', 'output waveform; off publishes 0 m', choices=WAVEFORMS),
    ParameterSpec('amplitude', 5e-4, 'sine amplitude A [m] (paper: 5e-4)', 0.0, 0.05),
    ParameterSpec('frequency', 0.5, 'sine frequency F [Hz] (paper: pi t -> 0.5)', 0.0, 500.0),
    ParameterSpec('start_delay', 0.0, 'output stays 0 for this long after start [s]', 0.0, 3600.0),
    ParameterSpec(
        'duration', 0.0, 'output returns to 0 this long after t0 [s]; 0 = forever', 0.0, 1e6
    ),
    ParameterSpec(
        'publish_rate', 1000.0, 'command publication rate [Hz]', 1.0, 10000.0, read_only=True
    ),
)
DESCRIPTION = (
    'Signal generator of the hoisting rig: publishes e(t) = A sin(2 pi F (t - t0)) [m] on\n'
    f'{COMMAND_TOPIC} (std_msgs/Float64) at publish_rate, where t0 is the first tick plus\n'
    'start_delay on the node clock (sim time with use_sim_time:=true), for duration seconds\n'
    '(0 = forever); 0 m before and after.'
)


class SignalGenerator(Node):
    """Publishes the exciter command on a timer; waveform changes apply at the next tick."""

    def __init__(self, **node_options: object) -> None:
        super().__init__(NODE_NAME, **node_options)  # type: ignore[arg-type]
        declare_parameters(self, PARAMETERS)
        self._waveform = self._build_waveform(self._current_values())
        self._duration_s = float(self.get_parameter('duration').value)
        self._start_ns: int | None = None
        self._published = 0
        self._publisher = self.create_publisher(Float64, COMMAND_TOPIC, 10)
        self._diagnostics = diag.create_diagnostics_publisher(self)
        rate = self.get_parameter('publish_rate').value
        self._timer = self.create_timer(1.0 / rate, self._on_tick)
        self._diag_timer = self.create_timer(diag.DIAGNOSTICS_PERIOD_S, self._on_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def _current_values(self) -> dict[str, object]:
        return {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS}

    @staticmethod
    def _build_waveform(values: dict[str, object]) -> SineExcitation | None:
        if values['waveform'] == 'off':
            return None
        return SineExcitation(
            amplitude=float(values['amplitude']), frequency=float(values['frequency'])
        )

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        values = self._current_values()
        for parameter in parameters:
            spec = next((s for s in PARAMETERS if s.name == parameter.name), None)
            reason = check_choice(spec, parameter.value) if spec else None
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            values[parameter.name] = parameter.value
        try:
            self._waveform = self._build_waveform(values)
            self._duration_s = float(values['duration'])
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _elapsed_s(self) -> float | None:
        """Seconds since t0 on the node clock, or None while the clock has not started."""
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:  # sim time before the first /clock message
            return None
        if self._start_ns is None:
            delay_s = self.get_parameter('start_delay').value
            self._start_ns = now_ns + int(delay_s * 1e9)
        return (now_ns - self._start_ns) * 1e-9

    def _on_tick(self) -> None:
        elapsed_s = self._elapsed_s()
        if elapsed_s is None:
            return
        value = 0.0
        ended = 0.0 < self._duration_s <= elapsed_s
        if self._waveform is not None and elapsed_s >= 0.0 and not ended:
            value = self._waveform.sample(elapsed_s).displacement
        self._publisher.publish(Float64(data=value))
        self._published += 1

    def _on_diagnostics(self) -> None:
        values = self._current_values()
        values['messages_published'] = self._published
        status = diag.diagnostic_status(self, diag.OK, 'publishing', values)
        diag.publish_status(self, self._diagnostics, status)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim signal_generator`."""
    _, ros_args = parse_node_arguments(
        argv, description=DESCRIPTION, epilog=parameters_help(PARAMETERS)
    )
    return spin_node(SignalGenerator, ros_args)


if __name__ == '__main__':
    sys.exit(main())
