"""The rig's shared ROS parameters (CONTRACT.md), declared alike by every node that needs them."""

from __future__ import annotations

from collections.abc import Iterable

from rclpy.node import Node

from hoist_rig_sim.model.parameters import NONLINEARITIES, RigParameters
from hoist_rig_sim.nodes._params import ParameterSpec

# name -> (description with unit, minimum, maximum); defaults come from RigParameters.
_TABLE: dict[str, tuple[str, float | None, float | None]] = {
    'rope.linear_density': ('rope mass per unit length rho [kg/m]', 1e-4, 100.0),
    'rope.youngs_modulus': (
        "rope Young's modulus E [Pa] (paper prints 1e12; steel rope is nearer 1e11)",
        1e6,
        1e13,
    ),
    'rope.diameter': ('rope diameter d [m]', 1e-4, 0.1),
    'car.mass': ('car (hoisted) mass m [kg]', 1e-3, 1e4),
    'gravity': ('gravitational acceleration g [m/s^2]', 0.1, 30.0),
    'model.modes': ('number n of Galerkin sine modes', 1, 128),
    'model.nonlinearity': ('cubic rope term: paper | kirchhoff | none', None, None),
    'sensor.distance_above_car': (
        'accelerometer position above the car, along the rope [m]',
        0.0,
        10.0,
    ),
    'travel.min_length': (
        'rope length with the car at the top (upper limit switch) [m]',
        0.05,
        100.0,
    ),
    'travel.max_length': (
        'rope length with the car at the bottom (lower limit switch) [m]',
        0.05,
        100.0,
    ),
    'travel.max_speed': ('rope speed limit of motion plans [m/s]', 1e-3, 20.0),
    'travel.max_acceleration': ('acceleration limit of motion plans [m/s^2]', 1e-3, 50.0),
    'travel.max_jerk': ('jerk limit of S-curve motion plans [m/s^3]', 1e-3, 1000.0),
}


def rig_parameter_specs(prefixes: Iterable[str] | None = None) -> tuple[ParameterSpec, ...]:
    """Specs of the shared rig parameters, optionally only those starting with `prefixes`."""
    defaults = RigParameters().to_flat()
    wanted = tuple(prefixes) if prefixes is not None else None
    specs = []
    for name, (description, minimum, maximum) in _TABLE.items():
        if wanted is not None and not name.startswith(wanted):
            continue
        choices = NONLINEARITIES if name == 'model.nonlinearity' else ()
        specs.append(
            ParameterSpec(
                name, defaults[name], description, minimum, maximum, choices=tuple(choices)
            )
        )
    return tuple(specs)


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
