"""The rig's shared ROS parameters (CONTRACT.md), declared alike by every node that needs them.

Names, types, units, meanings, ranges and defaults are the core's schemas
(`model.parameters.RIG_SCHEMAS`), which `offline` and `compare` validate with too.
"""

from __future__ import annotations

from collections.abc import Iterable

from rclpy.node import Node

from hoist_rig_sim.model.parameters import RIG_SCHEMAS, RigParameters
from hoist_rig_sim.nodes._params import ParameterSpec


def rig_parameter_specs(prefixes: Iterable[str] | None = None) -> tuple[ParameterSpec, ...]:
    """Specs of the shared rig parameters, optionally only those starting with `prefixes`."""
    wanted = tuple(prefixes) if prefixes is not None else None
    return tuple(
        ParameterSpec.from_schema(schema)
        for schema in RIG_SCHEMAS
        if wanted is None or schema.name.startswith(wanted)
    )


def rig_parameters_from_node(
    node: Node, specs: Iterable[ParameterSpec], overrides: dict[str, object] | None = None
) -> RigParameters:
    """Validated RigParameters from the node's current values of `specs`, plus `overrides`.

    Raises:
        ParameterError: naming the first invalid parameter.
    """
    values: dict[str, object] = {spec.name: node.get_parameter(spec.name).value for spec in specs}
    values.update(overrides or {})
    return RigParameters.from_flat(values)
