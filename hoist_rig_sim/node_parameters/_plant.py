"""Schemas of the plant parameters (drive.*, exciter.*, accelerometer.*) from their classes."""

from __future__ import annotations

from collections.abc import Iterable
import dataclasses
from typing import Protocol

from hoist_rig_sim.model.schema import ParameterSchema, field_schemas
from hoist_rig_sim.plant import AccelerometerParameters, DriveParameters, ExciterParameters

DRIVE_GEOMETRY = ('drive.gear_ratio', 'drive.sheave_radius')


class FlatParameters(Protocol):
    """A parameter dataclass with flat dotted names (see `model.schema.field_schemas`)."""

    def to_flat(self) -> dict[str, float | int | str | bool]: ...


def plant_schemas(
    parameters: FlatParameters, *, only: Iterable[str] | None = None
) -> tuple[ParameterSchema, ...]:
    """Schemas of every flat parameter of `parameters` (defaults = its values), or of `only`."""
    defaults = parameters.to_flat()
    prefix = next(iter(defaults)).split('.', 1)[0]
    schemas = {schema.name: schema for schema in field_schemas(type(parameters), prefix)}
    names = list(defaults) if only is None else list(only)
    return tuple(dataclasses.replace(schemas[name], default=defaults[name]) for name in names)


def all_plant_schemas() -> tuple[ParameterSchema, ...]:
    """Schemas of drive.*, exciter.* and accelerometer.* with their default values."""
    return (
        plant_schemas(DriveParameters())
        + plant_schemas(ExciterParameters())
        + plant_schemas(AccelerometerParameters())
    )
