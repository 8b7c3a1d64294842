"""Parameter tables shared by a node's declaration, its `--help` and its documentation.

A `ParameterSpec` is the core's `ParameterSchema` (name, type, unit, meaning, range, default,
read-only) with its ROS descriptor and `--help` line. Each node declares its table of the
ROS-free registry (`hoist_rig_sim.node_parameters`), whose schemas are the rooms' own.
`ParameterSchema.check` decides what is accepted,
so a node refuses a value with the same message as `offline` and `compare`: at start-up
(`declare_parameters`) and at run time (`SchemaCheckedNode`).
"""

from __future__ import annotations

from collections.abc import Sequence
import dataclasses
from dataclasses import dataclass
import sys

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.schema import ParameterSchema, format_number
from hoist_rig_sim.node_parameters import refuse_renamed

_INT64_MAX = 2**63 - 1


@dataclass(frozen=True)
class ParameterSpec(ParameterSchema):
    """One ROS parameter of a node: its schema (see ParameterSchema) and its ROS descriptor."""

    @classmethod
    def from_schema(
        cls, schema: ParameterSchema, *, default: object = None, read_only: bool | None = None
    ) -> ParameterSpec:
        """The spec of a core schema, with another default or read-only flag if given."""
        fields = {item.name: getattr(schema, item.name) for item in dataclasses.fields(schema)}
        if default is not None:
            fields['default'] = default
        if read_only is not None:
            fields['read_only'] = read_only
        return cls(**fields)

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


def specs_of(schemas: Sequence[ParameterSchema]) -> tuple[ParameterSpec, ...]:
    """The ROS specs of a node's table (`hoist_rig_sim.node_parameters`)."""
    return tuple(ParameterSpec.from_schema(schema) for schema in schemas)


def declare_parameters(node: Node, specs: Sequence[ParameterSpec]) -> None:
    """Declare every parameter of `specs` on `node`, its start-up value checked by its schema.

    The value given on the command line or in a params file is checked (and converted: an
    integer for a double is accepted, as by `offline`) before it is declared, so that a refusal
    reads exactly as in the other executables.

    Raises:
        ParameterError: a start-up value refused by its schema, naming the parameter, or a
            value for a renamed parameter (node_parameters.RENAMED_PARAMETERS), naming the
            new name.
    """
    # rclpy keeps the values of -p and --params-file here until each parameter is declared;
    # there is no public accessor (Jazzy and Kilted alike).
    overrides = getattr(node, '_parameter_overrides', {})
    refuse_renamed(
        {name: override.value for name, override in overrides.items()},
        {spec.name for spec in specs},
    )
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


def checked_parameter(spec: ParameterSpec, parameter: Parameter) -> Parameter:
    """`parameter` with its value checked and converted by `spec` (an integer for a double).

    Raises:
        ParameterError: the value is refused by the schema, with its message.
    """
    value = spec.check(parameter.value)
    if type(value) is type(parameter.value):
        return parameter
    kind = {float: Parameter.Type.DOUBLE, int: Parameter.Type.INTEGER}.get(type(value))
    return parameter if kind is None else Parameter(parameter.name, kind, value)


class SchemaCheckedNode(Node):
    """A node whose run-time parameter changes are refused with the schema's message.

    rclpy applies a descriptor's range before any on-set-parameters callback runs, and refuses
    with its own words ('Parameter gravity out of range Min: 0.1, Max: 30.0, value: 1000.0'),
    so a callback never sees such a value. Both parameter services and `set_parameters` go
    through `set_parameters_atomically`, which is overridden here: every value of a parameter
    declared with `declare_checked` is checked by its schema first, and a refusal carries the
    line the node prints at start-up (`gravity must be within [0.1, 30] m/s^2, got 1000`).
    Values that pass (converted, e.g. an integer for a double, as at start-up) go on to rclpy's
    own checks (read-only, type, the descriptor's range) and then to the node's callbacks.
    """

    _checked_specs: dict[str, ParameterSpec]

    def declare_checked(self, specs: Sequence[ParameterSpec]) -> None:
        """`declare_parameters`, and check the run-time changes of `specs` by their schemas."""
        declare_parameters(self, specs)
        self._checked_specs = getattr(self, '_checked_specs', {}) | {s.name: s for s in specs}

    def refuse_parameters(self, reason: str) -> SetParametersResult:
        """The result of a refused change (a node may count or log it)."""
        return SetParametersResult(successful=False, reason=reason)

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """Check the values by their schemas, then set them all or none (rclpy)."""
        specs = getattr(self, '_checked_specs', {})
        checked = []
        for parameter in parameter_list:
            spec = specs.get(parameter.name)
            if spec is None or spec.read_only or parameter.type_ == Parameter.Type.NOT_SET:
                checked.append(parameter)  # rclpy's own, or refused by rclpy as it should
                continue
            try:
                checked.append(checked_parameter(spec, parameter))
            except ParameterError as error:
                return self.refuse_parameters(str(error))
        return super().set_parameters_atomically(checked)

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        """Set each parameter on its own, checked as by `set_parameters_atomically`."""
        return [self.set_parameters_atomically([parameter]) for parameter in parameter_list]
