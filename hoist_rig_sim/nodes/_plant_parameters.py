"""ROS parameters of the plant models (drive.*, exciter.*, accelerometer.*) from their classes.

Names, units, meanings, ranges and defaults are the schemas in the parameter classes' field
metadata (`model.schema`); their validation (in `__post_init__`) decides what a node accepts, and
its message names the parameter.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

from hoist_rig_sim.model.schema import field_schemas
from hoist_rig_sim.nodes._params import ParameterSpec
from hoist_rig_sim.plant import AccelerometerParameters, DriveParameters, ExciterParameters

DRIVE_GEOMETRY = ('drive.gear_ratio', 'drive.sheave_radius')


class _FlatParameters(Protocol):
    def to_flat(self) -> dict[str, float | int | str | bool]: ...


def plant_parameter_specs(
    parameters: _FlatParameters, *, only: Iterable[str] | None = None
) -> tuple[ParameterSpec, ...]:
    """Specs of every flat parameter of `parameters` (defaults = its values), or of `only`."""
    defaults = parameters.to_flat()
    prefix = next(iter(defaults)).split('.', 1)[0]
    schemas = {schema.name: schema for schema in field_schemas(type(parameters), prefix)}
    names = list(defaults) if only is None else list(only)
    return tuple(
        ParameterSpec.from_schema(schemas[name], default=defaults[name]) for name in names
    )


def drive_geometry_specs() -> tuple[ParameterSpec, ...]:
    """The drive parameters a controller needs to turn rope speed into motor speed."""
    return plant_parameter_specs(DriveParameters(), only=DRIVE_GEOMETRY)


def all_plant_specs() -> tuple[ParameterSpec, ...]:
    """Specs of drive.*, exciter.* and accelerometer.* with their default values."""
    return (
        plant_parameter_specs(DriveParameters())
        + plant_parameter_specs(ExciterParameters())
        + plant_parameter_specs(AccelerometerParameters())
    )
