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

from hoist_rig_sim.model.checks import require_positive, require_real, set_field
from hoist_rig_sim.model.errors import ParameterError, ParameterFileError

__all__ = [
    'PARAMETER_NAMES',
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


@dataclass(frozen=True, kw_only=True)
class RopeParameters:
    """The hoisting rope.

    Attributes:
        linear_density: mass per unit length rho (kg/m).
        youngs_modulus: Young's modulus E (Pa); the paper prints 1e12, steel ropes ~1e11.
        diameter: rope diameter d (m).
    """

    linear_density: float = 0.042
    youngs_modulus: float = 1.0e12
    diameter: float = 3.2e-3

    def __post_init__(self) -> None:
        for attribute in ('linear_density', 'youngs_modulus', 'diameter'):
            value = require_positive(f'rope.{attribute}', getattr(self, attribute))
            set_field(self, attribute, value)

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

    mass: float = 15.0

    def __post_init__(self) -> None:
        set_field(self, 'mass', require_positive('car.mass', self.mass))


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

    min_length: float = 0.8
    max_length: float = 4.8
    max_speed: float = 0.55
    max_acceleration: float = 0.4
    max_jerk: float = 2.0

    def __post_init__(self) -> None:
        for attribute in ('min_length', 'max_length', 'max_speed', 'max_acceleration', 'max_jerk'):
            value = require_positive(f'travel.{attribute}', getattr(self, attribute))
            set_field(self, attribute, value)
        if self.max_length <= self.min_length:
            raise ParameterError(
                'travel.max_length',
                f'travel.max_length must be > travel.min_length ({self.min_length!r}), '
                f'got {self.max_length!r}',
            )

    def check_length(self, length: float, *, name: str = 'length') -> float:
        """Return length (m) if it lies within [min_length, max_length], else raise."""
        value = require_real(name, length)
        if not self.min_length <= value <= self.max_length:
            raise ParameterError(
                name,
                f'{name} must lie within the travel limits '
                f'[{self.min_length!r}, {self.max_length!r}] m, got {value!r}',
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

    modes: int = 4
    nonlinearity: Nonlinearity = 'paper'

    def __post_init__(self) -> None:
        if isinstance(self.modes, bool) or not isinstance(self.modes, int):
            raise ParameterError(
                'model.modes', f'model.modes must be an integer, got {self.modes!r}'
            )
        if self.modes < 1:
            raise ParameterError('model.modes', f'model.modes must be >= 1, got {self.modes!r}')
        if self.nonlinearity not in NONLINEARITIES:
            raise ParameterError(
                'model.nonlinearity',
                f'model.nonlinearity must be one of {", ".join(NONLINEARITIES)}, '
                f'got {self.nonlinearity!r}',
            )


@dataclass(frozen=True, kw_only=True)
class SensorPlacement:
    """Where the accelerometer sits on the rope.

    Attributes:
        distance_above_car: distance from the car up to the sensor, along the rope (m).
    """

    distance_above_car: float = 0.5

    def __post_init__(self) -> None:
        value = require_real('sensor.distance_above_car', self.distance_above_car)
        if value < 0.0:
            raise ParameterError(
                'sensor.distance_above_car',
                f'sensor.distance_above_car must be >= 0, got {value!r}',
            )
        set_field(self, 'distance_above_car', value)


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
    gravity: float = 9.81
    model: ModelOptions = field(default_factory=ModelOptions)
    sensor: SensorPlacement = field(default_factory=SensorPlacement)
    travel: TravelParameters = field(default_factory=TravelParameters)

    def __post_init__(self) -> None:
        set_field(self, 'gravity', require_positive('gravity', self.gravity))
        if self.sensor.distance_above_car >= self.travel.min_length:
            raise ParameterError(
                'sensor.distance_above_car',
                'sensor.distance_above_car must be < travel.min_length '
                f'({self.travel.min_length!r} m) so that the sensor is on the rope, '
                f'got {self.sensor.distance_above_car!r}',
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
            if name not in _PARAMETER_KINDS:
                raise ParameterError(
                    str(name),
                    f'unknown parameter {name!r}; known: {", ".join(PARAMETER_NAMES)}',
                )
            flat[name] = _coerce(name, value)
        return _from_complete_flat(flat)

    def to_flat(self) -> dict[str, float | int | str]:
        """Return every parameter under its dotted ROS 2 name."""
        flat: dict[str, float | int | str] = {'gravity': self.gravity}
        for group in ('rope', 'car', 'model', 'sensor', 'travel'):
            for item in dataclasses.fields(getattr(self, group)):
                flat[f'{group}.{item.name}'] = getattr(getattr(self, group), item.name)
        return {name: flat[name] for name in PARAMETER_NAMES}


_PARAMETER_KINDS: dict[str, type] = {
    'rope.linear_density': float,
    'rope.youngs_modulus': float,
    'rope.diameter': float,
    'car.mass': float,
    'gravity': float,
    'model.modes': int,
    'model.nonlinearity': str,
    'sensor.distance_above_car': float,
    'travel.min_length': float,
    'travel.max_length': float,
    'travel.max_speed': float,
    'travel.max_acceleration': float,
    'travel.max_jerk': float,
}
PARAMETER_NAMES: tuple[str, ...] = tuple(_PARAMETER_KINDS)


def _coerce(name: str, value: object) -> object:
    """Convert a flat value to the parameter's type; validation of ranges comes later."""
    kind = _PARAMETER_KINDS[name]
    if kind is str:
        if not isinstance(value, str):
            raise ParameterError(name, f'{name} must be a string, got {value!r}')
        return value
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError:
            raise ParameterError(name, f'{name} must be a number, got {value!r}') from None
    number = require_real(name, value)
    if kind is int:
        if not number.is_integer():
            raise ParameterError(name, f'{name} must be an integer, got {value!r}')
        return int(number)
    return number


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
    import yaml  # local import: only the file loader needs PyYAML

    file_name = str(path)
    try:
        text = Path(path).read_text(encoding='utf-8')
        document = yaml.safe_load(text)
    except OSError as err:
        raise ParameterFileError(file_name, f'{file_name}: cannot read: {err}') from err
    except yaml.YAMLError as err:
        raise ParameterFileError(file_name, f'{file_name}: invalid YAML: {err}') from err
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
