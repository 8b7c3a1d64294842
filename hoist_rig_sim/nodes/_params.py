"""Parameter tables shared by a node's declaration, its `--help` and its documentation."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from hoist_rig_sim.model.errors import ParameterError


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter of a node.

    Attributes:
        name: dotted ROS parameter name.
        default: default value; its Python type sets the parameter type.
        description: meaning, with the unit in brackets, e.g. 'exciter amplitude [m]'.
        minimum: inclusive lower bound for numbers, or None.
        maximum: inclusive upper bound for numbers, or None.
        choices: allowed values for strings, or empty.
        read_only: True when the value can only be set at start-up.
    """

    name: str
    default: float | int | str | bool | list[str]
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """Build the ROS descriptor, with the range that rcl enforces on every set."""
        descriptor = ParameterDescriptor(
            name=self.name, description=self.description, read_only=self.read_only
        )
        if self.choices:
            descriptor.additional_constraints = 'one of: ' + ', '.join(self.choices)
        if isinstance(self.default, bool) or self.minimum is None or self.maximum is None:
            return descriptor
        if isinstance(self.default, int):
            descriptor.integer_range = [
                IntegerRange(from_value=int(self.minimum), to_value=int(self.maximum), step=0)
            ]
        else:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=self.minimum, to_value=self.maximum, step=0.0)
            ]
        return descriptor

    def help_line(self) -> str:
        """One line for `--help`."""
        bounds = ''
        if self.minimum is not None and self.maximum is not None:
            bounds = f' range [{self.minimum:g}, {self.maximum:g}]'
        if self.choices:
            bounds = ' one of ' + '|'.join(self.choices)
        return f'  {self.name} (default {self.default!r}){bounds}: {self.description}'


def declare_parameters(node: Node, specs: Sequence[ParameterSpec]) -> None:
    """Declare every parameter of `specs` on `node`; refuse a start-up value out of its choices.

    Raises:
        ParameterError: a string parameter was given a value that is not one of its choices.
    """
    for spec in specs:
        value = node.declare_parameter(spec.name, spec.default, spec.descriptor()).value
        reason = check_choice(spec, value)
        if reason:
            raise ParameterError(spec.name, reason)


def parameters_help(specs: Sequence[ParameterSpec]) -> str:
    """Format the parameter table for an argparse epilog."""
    return 'ROS parameters (-p NAME:=VALUE or --params-file FILE):\n' + '\n'.join(
        spec.help_line() for spec in specs
    )


def check_choice(spec: ParameterSpec, value: object) -> str | None:
    """Return the reason why `value` is refused for a string parameter with choices, or None."""
    if spec.choices and value not in spec.choices:
        return f'{spec.name} must be one of {", ".join(spec.choices)}, got {value!r}'
    return None
