"""Parameter tables shared by a node's declaration, its `--help` and its documentation.

A `ParameterSpec` is the core's `ParameterSchema` (name, type, unit, meaning, range, default)
plus what only ROS knows (read-only). The shared rig and plant parameters are built from the
schemas of the ROS-free core (`_rig_parameters`, `_plant_parameters`); a node's own parameters
are written as specs in its module. Either way `ParameterSchema.check` decides what is accepted,
so a node refuses a value with the same message as `offline` and `compare`.
"""

from __future__ import annotations

from collections.abc import Sequence
import dataclasses
from dataclasses import dataclass
import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from hoist_rig_sim.model.errors import ParameterError
from hoist_rig_sim.model.schema import ParameterSchema, format_number

_INT64_MAX = 2**63 - 1


@dataclass(frozen=True)
class ParameterSpec(ParameterSchema):
    """One ROS parameter of a node: its schema (see ParameterSchema) and its ROS options.

    Attributes:
        read_only: True when the value can only be set at start-up.
    """

    read_only: bool = False

    @classmethod
    def from_schema(
        cls, schema: ParameterSchema, *, default: object = None, read_only: bool = False
    ) -> ParameterSpec:
        """The spec of a core schema, with another default (e.g. a node's own) if given."""
        fields = {item.name: getattr(schema, item.name) for item in dataclasses.fields(schema)}
        if default is not None:
            fields['default'] = default
        return cls(**fields, read_only=read_only)

    def descriptor(self) -> ParameterDescriptor:
        """Build the ROS descriptor, with the range that rcl enforces on every set."""
        descriptor = ParameterDescriptor(
            name=self.name, description=self.full_description, read_only=self.read_only
        )
        if self.choices:
            descriptor.additional_constraints = 'one of: ' + ', '.join(self.choices)
        elif not self.allow_empty:
            descriptor.additional_constraints = 'not empty'
        if self.kind not in (int, float) or (self.minimum is None and self.maximum is None):
            return descriptor
        if self.kind is int:
            low = -_INT64_MAX - 1 if self.minimum is None else int(self.minimum)
            high = _INT64_MAX if self.maximum is None else int(self.maximum)
            descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=0)]
        else:
            low_f = -sys.float_info.max if self.minimum is None else float(self.minimum)
            high_f = sys.float_info.max if self.maximum is None else float(self.maximum)
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=low_f, to_value=high_f, step=0.0)
            ]
        return descriptor

    def help_line(self) -> str:
        """One line for `--help`."""
        bounds = self.range_text()
        if bounds and not self.choices:
            bounds = f' range {bounds}'
        elif bounds:
            bounds = ' one of ' + '|'.join(self.choices)
        default = (
            format_number(self.default)
            if isinstance(self.default, int | float)
            else repr(self.default)
        )
        return f'  {self.name} (default {default}){bounds}: {self.full_description}'


def declare_parameters(node: Node, specs: Sequence[ParameterSpec]) -> None:
    """Declare every parameter of `specs` on `node`, its start-up value checked by its schema.

    The value given on the command line or in a params file is checked (and converted: an
    integer for a double is accepted, as by `offline`) before it is declared, so that a refusal
    reads exactly as in the other executables.

    Raises:
        ParameterError: a start-up value refused by its schema, naming the parameter.
    """
    # rclpy keeps the values of -p and --params-file here until each parameter is declared;
    # there is no public accessor (Jazzy and Kilted alike).
    overrides = getattr(node, '_parameter_overrides', {})
    for spec in specs:
        value: object = spec.default
        override = overrides.get(spec.name)
        if override is not None:
            value = spec.check(override.value)
        node.declare_parameter(spec.name, value, spec.descriptor(), ignore_override=True)


def parameters_help(specs: Sequence[ParameterSpec]) -> str:
    """Format the parameter table for an argparse epilog."""
    return 'ROS parameters (-p NAME:=VALUE or --params-file FILE):\n' + '\n'.join(
        spec.help_line() for spec in specs
    )


def check_value(spec: ParameterSpec, value: object) -> str | None:
    """Return the reason why `value` is refused for `spec` (type, range, choices), or None."""
    try:
        spec.check(value)
    except ParameterError as error:
        return str(error)
    return None


# The name under which the nodes imported it first; it checks more than choices now.
check_choice = check_value
