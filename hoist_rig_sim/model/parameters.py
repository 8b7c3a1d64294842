"""Parameters of the hoisting rig, validated, with the paper's Table 1 as defaults.

The defaults reproduce Table 1 of Bao, Zhang and Zhu (2015). The OCR of the table lost the
minus signs of exponents: the rope diameter is 3.2e-3 m (printed 3.2x10^3). Young's modulus is
printed as 1e12 Pa and kept as the default to reproduce the paper, although a steel wire rope is
nearer 1e11 Pa (see ``config/steel_rope.yaml``).

Every parameter has a dotted ROS 2 name (``rope.linear_density``, ``model.modes``, ...), the
names of CONTRACT.md plus ``travel.max_jerk`` (our extension for jerk-limited profiles).
"""

from __future__ import annotations

from collections.abc import Mapping
import dataclasses
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Literal, cast, get_args

from hoist_rig_sim.errors import ParameterError, ParameterFileError
from hoist_rig_sim.model.checks import require_real
from hoist_rig_sim.model.schema import (
    ParameterSchema,
    check_fields,
    field_schemas,
    format_number,
    schema_field,
)

__all__ = [
    'PARAMETER_NAMES',
    'PARAMETER_SCHEMAS',
    'RIG_SCHEMAS',
    'CarParameters',
    'ModelOptions',
    'Nonlinearity',
    'RigParameters',
    'RopeParameters',
    'SensorPlacement',
    'TravelParameters',
    'load_parameter_file',
]

Nonlinearity = Literal['paper', 'kirchhoff', 'none']
NONLINEARITIES: tuple[str, ...] = get_args(Nonlinearity)


MODES_LIMIT_NOTE = (
    'a step costs O(n^2) and 128 modes already run far below real time in the simulator: '
    'more modes are refused to protect the machine'
)


@dataclass(frozen=True, kw_only=True)
class RopeParameters:
    """The hoisting rope.

    Attributes:
        linear_density: mass per unit length rho (kg/m).
        youngs_modulus: Young's modulus E (Pa); the paper prints 1e12, steel ropes ~1e11.
        diameter: rope diameter d (m).
    """

    linear_density: float = schema_field(
        0.042, 'kg/m', 'rope mass per unit length rho', 1e-4, 100.0
    )
    youngs_modulus: float = schema_field(
        1.0e12,
        'Pa',
        "rope Young's modulus E (paper prints 1e12; steel rope is nearer 1e11)",
        1e6,
        1e13,
    )
    diameter: float = schema_field(3.2e-3, 'm', 'rope diameter d', 1e-4, 0.1)

    def __post_init__(self) -> None:
        check_fields(self, 'rope')

    @property
    def area(self) -> float:
        """Cross-section area A = pi d^2 / 4 (m^2)."""
        return math.pi * self.diameter**2 / 4.0

    @property
    def axial_stiffness(self) -> float:
        """Axial stiffness EA (N)."""
        return self.youngs_modulus * self.area


@dataclass(frozen=True, kw_only=True)
class CarParameters:
    """The car (hoisting mass) at the lower end of the rope, guided by rigid rails.

    Attributes:
        mass: car mass m (kg).
    """

    mass: float = schema_field(15.0, 'kg', 'car (hoisted) mass m', 1e-3, 1e4)

    def __post_init__(self) -> None:
        check_fields(self, 'car')


@dataclass(frozen=True, kw_only=True)
class TravelParameters:
    """Limits of the car's travel; the rope length l is the distance sheave to car.

    Attributes:
        min_length: shortest rope length, car at the top (m).
        max_length: longest rope length, car at the bottom (m).
        max_speed: speed limit |dl/dt| (m/s).
        max_acceleration: acceleration limit (m/s^2).
        max_jerk: jerk limit of S-curve profiles (m/s^3); not in the paper.
    """

    min_length: float = schema_field(
        0.8, 'm', 'rope length with the car at the top (upper limit switch)', 0.05, 100.0
    )
    max_length: float = schema_field(
        4.8, 'm', 'rope length with the car at the bottom (lower limit switch)', 0.05, 100.0
    )
    max_speed: float = schema_field(0.55, 'm/s', 'rope speed limit of motion plans', 1e-3, 20.0)
    max_acceleration: float = schema_field(
        0.4, 'm/s^2', 'acceleration limit of motion plans', 1e-3, 50.0
    )
    max_jerk: float = schema_field(
        2.0, 'm/s^3', 'jerk limit of S-curve motion plans', 1e-3, 1000.0
    )

    def __post_init__(self) -> None:
        check_fields(self, 'travel')
        if self.max_length <= self.min_length:
            raise ParameterError(
                'travel.max_length',
                'travel.max_length must be > travel.min_length '
                f'({format_number(self.min_length)} m), got {format_number(self.max_length)}',
            )

    def check_length(self, length: float, *, name: str = 'length') -> float:
        """Return length (m) if it lies within [min_length, max_length], else raise."""
        value = require_real(name, length)
        if not self.min_length <= value <= self.max_length:
            raise ParameterError(
                name,
                f'{name} must lie within the travel limits '
                f'[{format_number(self.min_length)}, {format_number(self.max_length)}] m, '
                f'got {format_number(value)}',
            )
        return value


@dataclass(frozen=True, kw_only=True)
class ModelOptions:
    """Options of the Galerkin model.

    Attributes:
        modes: number n of sine trial functions (Eq. 26-27).
        nonlinearity: 'paper' (local 3/2 EA y_x^2 y_xx of Eq. 15), 'kirchhoff' (dynamic
            tension averaged along the rope) or 'none' (linear).
    """

    modes: int = schema_field(
        4, '', 'number n of Galerkin sine modes', 1, 128, limit_note=MODES_LIMIT_NOTE
    )
    nonlinearity: Nonlinearity = schema_field(  # noqa: RUF009 (a field, like field())
        'paper',
        '',
        'cubic rope term: paper | kirchhoff | none',
        choices=NONLINEARITIES,
    )

    def __post_init__(self) -> None:
        if isinstance(self.modes, float):  # an integer is required here, not a whole float
            raise ParameterError(
                'model.modes', f'model.modes must be an integer, got {float(self.modes)}'
            )
        check_fields(self, 'model')


@dataclass(frozen=True, kw_only=True)
class SensorPlacement:
    """Where the accelerometer sits on the rope.

    Attributes:
        distance_above_car: distance from the car up to the sensor, along the rope (m).
    """

    distance_above_car: float = schema_field(
        0.5, 'm', 'accelerometer position above the car, along the rope', 0.0, 10.0
    )

    def __post_init__(self) -> None:
        check_fields(self, 'sensor')


@dataclass(frozen=True, kw_only=True)
class RigParameters:
    """All parameters of the rig; the defaults are the paper's Table 1.

    Attributes:
        rope: the hoisting rope.
        car: the car at the rope's lower end.
        gravity: gravitational acceleration g (m/s^2).
        model: options of the Galerkin model.
        sensor: accelerometer placement.
        travel: travel limits of the car.
    """

    rope: RopeParameters = field(default_factory=RopeParameters)
    car: CarParameters = field(default_factory=CarParameters)
    gravity: float = schema_field(9.81, 'm/s^2', 'gravitational acceleration g', 0.1, 30.0)
    model: ModelOptions = field(default_factory=ModelOptions)
    sensor: SensorPlacement = field(default_factory=SensorPlacement)
    travel: TravelParameters = field(default_factory=TravelParameters)

    def __post_init__(self) -> None:
        check_fields(self, '')
        if self.sensor.distance_above_car >= self.travel.min_length:
            raise ParameterError(
                'sensor.distance_above_car',
                'sensor.distance_above_car must be < travel.min_length '
                f'({format_number(self.travel.min_length)} m) so that the sensor is on the '
                f'rope, got {format_number(self.sensor.distance_above_car)}',
            )

    @classmethod
    def from_flat(cls, mapping: Mapping[str, object]) -> RigParameters:
        """Build parameters from dotted ROS 2 names; missing names keep the defaults.

        Args:
            mapping: dotted name -> value, e.g. ``{'rope.youngs_modulus': 1e11}``. Numeric
                strings are accepted (PyYAML reads ``1e11`` without a dot as a string).

        Raises:
            ParameterError: an unknown name, a value of the wrong type or out of range.
        """
        return cls().with_overrides(mapping)

    def with_overrides(self, mapping: Mapping[str, object]) -> RigParameters:
        """Return a copy with the dotted names of mapping replaced (see from_flat)."""
        flat: dict[str, object] = dict(self.to_flat())
        for name, value in mapping.items():
            if name not in PARAMETER_SCHEMAS:
                raise ParameterError(
                    str(name),
                    f'unknown parameter {name!r}; known: {", ".join(PARAMETER_NAMES)}',
                )
            flat[name] = PARAMETER_SCHEMAS[name].check(value)
        return _from_complete_flat(flat)

    def to_flat(self) -> dict[str, float | int | str]:
        """Return every parameter under its dotted ROS 2 name."""
        flat: dict[str, float | int | str] = {'gravity': self.gravity}
        for group in ('rope', 'car', 'model', 'sensor', 'travel'):
            for item in dataclasses.fields(getattr(self, group)):
                flat[f'{group}.{item.name}'] = getattr(getattr(self, group), item.name)
        return {name: flat[name] for name in PARAMETER_NAMES}


def _rig_schemas() -> tuple[ParameterSchema, ...]:
    schemas = field_schemas(RigParameters, '')
    for group, cls in (
        ('rope', RopeParameters),
        ('car', CarParameters),
        ('model', ModelOptions),
        ('sensor', SensorPlacement),
        ('travel', TravelParameters),
    ):
        schemas += field_schemas(cls, group)
    order = [
        'rope.linear_density', 'rope.youngs_modulus', 'rope.diameter', 'car.mass', 'gravity',
        'model.modes', 'model.nonlinearity', 'sensor.distance_above_car', 'travel.min_length',
        'travel.max_length', 'travel.max_speed', 'travel.max_acceleration', 'travel.max_jerk',
    ]  # fmt: skip
    by_name = {schema.name: schema for schema in schemas}
    return tuple(by_name[name] for name in order)


#: The schema of every shared rig parameter, in the order of CONTRACT.md.
RIG_SCHEMAS: tuple[ParameterSchema, ...] = _rig_schemas()
PARAMETER_SCHEMAS: dict[str, ParameterSchema] = {schema.name: schema for schema in RIG_SCHEMAS}
PARAMETER_NAMES: tuple[str, ...] = tuple(PARAMETER_SCHEMAS)


def _from_complete_flat(flat: Mapping[str, object]) -> RigParameters:
    def group(prefix: str) -> dict[str, object]:
        return {
            name.split('.', 1)[1]: value
            for name, value in flat.items()
            if name.startswith(prefix + '.')
        }

    return RigParameters(
        rope=RopeParameters(**cast(dict[str, float], group('rope'))),
        car=CarParameters(**cast(dict[str, float], group('car'))),
        gravity=cast(float, flat['gravity']),
        model=ModelOptions(**group('model')),  # type: ignore[arg-type]
        sensor=SensorPlacement(**cast(dict[str, float], group('sensor'))),
        travel=TravelParameters(**cast(dict[str, float], group('travel'))),
    )


def load_parameter_file(path: str | Path) -> dict[str, object]:
    """Read a ROS 2 parameter YAML file and flatten it to dotted names.

    The file holds ``<node name or /**>: {ros__parameters: {nested dicts}}``; the parameters of
    every node section are merged, later sections overriding earlier ones.

    Args:
        path: the YAML file.

    Returns:
        Dotted name -> value, e.g. ``{'rope.linear_density': 0.042, 'model.modes': 4}``.

    Raises:
        ParameterFileError: the file cannot be read or is not a ROS 2 parameter file; the
            message names the file and the problem.
    """
    from hoist_rig_sim.files import read_yaml_file  # here: hoist_rig_sim.files imports model

    file_name = str(path)
    document = read_yaml_file(path, what='')
    if not isinstance(document, dict) or not document:
        raise ParameterFileError(
            file_name, f'{file_name}: expected a mapping of node names to ros__parameters'
        )
    flat: dict[str, object] = {}
    for node_name, section in document.items():
        if not isinstance(section, dict) or 'ros__parameters' not in section:
            raise ParameterFileError(
                file_name, f'{file_name}: section {node_name!r} has no ros__parameters mapping'
            )
        parameters = section['ros__parameters']
        if not isinstance(parameters, dict):
            raise ParameterFileError(
                file_name, f'{file_name}: {node_name}.ros__parameters is not a mapping'
            )
        _flatten_into(flat, parameters, prefix='')
    return flat


def _flatten_into(
    flat: dict[str, object], nested: Mapping[object, object], *, prefix: str
) -> None:
    for key, value in nested.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            _flatten_into(flat, value, prefix=name + '.')
        else:
            flat[name] = value
