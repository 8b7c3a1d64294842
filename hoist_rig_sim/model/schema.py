"""One schema per parameter: name, type, unit, meaning, range and default, defined once.

The parameter dataclasses of the model and the plant carry their schema in their fields'
metadata (`schema_field`); the nodes build their ROS declarations (type, description, range on
the descriptor) from the same schema, the offline tools validate `-p NAME:=VALUE` with it, and
msg_docs are tested against it. `ParameterSchema.check` is the one place where a value is
accepted or refused, so that every executable refuses the same value with the same message.
"""

from __future__ import annotations

from collections.abc import Iterable
import dataclasses
from dataclasses import dataclass
import math
import numbers
from typing import Any

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.checks import set_field

__all__ = [
    'ParameterSchema',
    'Value',
    'check_fields',
    'enumerated_schemas',
    'field_schemas',
    'format_number',
    'schema_field',
    'schema_metadata',
]

Value = float | int | str | bool | list[str]

# The words YAML 1.1 reads as booleans (PyYAML, rcl's `-p NAME:=VALUE` and params files): an
# enumerated value that was one of them is renamed, and the old word is refused naming the new.
_YAML_BOOLEANS = {'on': True, 'yes': True, 'y': True, 'true': True}
_YAML_BOOLEANS |= {'off': False, 'no': False, 'n': False, 'false': False}
# Every schema with choices, by (name, choices), as each is made: the test that every enumerated
# value stays a string in YAML covers a new one without being told about it.
_ENUMERATED: dict[tuple[str, tuple[str, ...]], ParameterSchema] = {}


def format_number(value: float | int) -> str:
    """A number as people write it, exactly: 0.8, 1000, 1e+12, 2.5e-05 (never np.float64(0.8))."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return str(value)
    number = float(value)
    if not math.isfinite(number) or number == 0.0:
        return repr(number).replace('-0.0', '0').replace('.0', '')
    if 1e-4 <= abs(number) < 1e6:
        text = repr(number)
        return text[:-2] if text.endswith('.0') else text
    for digits in range(17):  # the shortest exponent form that reads back exactly
        text = f'{number:.{digits}e}'
        if float(text) == number:
            return text
    return repr(number)


@dataclass(frozen=True)
class ParameterSchema:
    """One parameter: what it is, what it may be, and how it is refused.

    Attributes:
        name: dotted ROS 2 name, e.g. 'rope.linear_density'.
        default: default value; its Python type is the parameter's type (float, int, str,
            bool or a list of strings).
        description: meaning, without the unit (or with it in brackets when `unit` is '').
        minimum: lower bound of a number (inclusive unless `exclusive_minimum`), or None.
        maximum: inclusive upper bound of a number, or None.
        choices: the allowed values of a string, or empty.
        unit: SI unit ('m', 'kg/m', ...), '1' for a ratio, '' for none.
        allow_empty: False when an empty string is refused.
        limit_note: appended to a refusal above the maximum: why the bound is there, what
            would be needed.
        exclusive_minimum: the minimum itself is refused (a time or rate that must be > 0).
        renamed: (old value, new value) of choices renamed because YAML read the old one as a
            bool ('off' -> 'none'); the old one, as a string or as the bool YAML made of it,
            is refused with a message that names the new one.
        read_only: the value is set at start-up only; a node refuses a change while running.
    """

    name: str
    default: Value
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    unit: str = ''
    allow_empty: bool = True
    limit_note: str = ''
    exclusive_minimum: bool = False
    renamed: tuple[tuple[str, str], ...] = ()
    read_only: bool = False

    def __post_init__(self) -> None:
        """Register an enumerated schema (see `enumerated_schemas`)."""
        if self.choices:
            _ENUMERATED.setdefault((self.name, self.choices), self)

    @property
    def kind(self) -> type:
        """The parameter's Python type: bool, int, float, str or list."""
        return type(self.default)

    @property
    def type_name(self) -> str:
        """The ROS 2 type as msg_docs name it: double, integer, string, bool, string array."""
        return {bool: 'bool', int: 'integer', float: 'double', str: 'string'}.get(
            self.kind, 'string array'
        )

    @property
    def full_description(self) -> str:
        """The description with the unit in brackets, as ROS descriptors and --help show it."""
        if self.unit and self.unit != '1':
            return f'{self.description} [{self.unit}]'
        return self.description

    def range_text(self) -> str:
        """'[1e-4, 100]', '(0, 5000]', '>= 0', '> 0', 'paper, kirchhoff, none' or ''."""
        if self.choices:
            return ', '.join(self.choices)
        if self.minimum is not None and self.maximum is not None:
            bracket = '(' if self.exclusive_minimum else '['
            return f'{bracket}{format_number(self.minimum)}, {format_number(self.maximum)}]'
        if self.minimum is not None:
            return f'{">" if self.exclusive_minimum else ">="} {format_number(self.minimum)}'
        if self.maximum is not None:
            return f'<= {format_number(self.maximum)}'
        return ''

    def check(self, value: object) -> Value:
        """Return `value` converted to the parameter's type, or raise naming the parameter.

        Integers are accepted for a double, integral numbers for an integer, and numeric strings
        for both (PyYAML reads `1e11` without a dot as a string).

        Raises:
            ParameterError: a value of the wrong type, non-finite, out of range or not one of
                the choices; the message names the parameter and prints plain numbers.
        """
        kind = self.kind
        if kind is bool:
            if not isinstance(value, bool):
                raise self._refuse(f'must be true or false, got {_show(value)}')
            return value
        if kind is str:
            return self._check_string(value)
        if kind is list:
            if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
                raise self._refuse(f'must be a list of strings, got {_show(value)}')
            return list(value)
        number = self._number(value)
        if kind is int:
            if not number.is_integer():
                raise self._refuse(f'must be an integer, got {_show(value)}')
            checked: float | int = int(number)
        else:
            checked = number
        low, high = self.minimum, self.maximum
        below = low is not None and (checked <= low if self.exclusive_minimum else checked < low)
        if below or (high is not None and checked > high):
            unit = f' {self.unit}' if self.unit and self.unit != '1' else ''
            note = f' ({self.limit_note})' if self.limit_note and not below else ''
            raise self._refuse(
                f'must be {self._bounds_phrase()}{unit}, got {format_number(checked)}{note}'
            )
        return checked

    def _check_string(self, value: object) -> str:
        self._refuse_renamed(value)
        if not isinstance(value, str):
            raise self._refuse(f'must be a string, got {_show(value)}')
        if self.choices and value not in self.choices:
            raise self._refuse(f'must be one of {", ".join(self.choices)}, got {value!r}')
        if not self.allow_empty and not value.strip():
            raise self._refuse('must not be empty')
        return value

    def _refuse_renamed(self, value: object) -> None:
        """Raise naming the new value when `value` is a renamed one (or YAML's bool of it)."""
        for old, new in self.renamed:
            as_yaml = _YAML_BOOLEANS.get(old.lower())
            if isinstance(value, bool) and value is as_yaml:
                why = f' (YAML reads a bare {old} as {str(value).lower()})'
            elif value == old:
                why = ''
            else:
                continue
            raise self._refuse(f'value {old!r} is now {new!r}{why}: write {new}')

    def _number(self, value: object) -> float:
        if isinstance(value, str):
            try:
                value = float(value.strip())
            except ValueError:
                raise self._refuse(f'must be a number, got {value!r}') from None
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise self._refuse(f'must be a number, got {_show(value)}')
        try:
            number = float(value)
        except OverflowError:  # an int beyond the range of a double
            raise self._refuse(f'must be a finite number, got {value}') from None
        if not math.isfinite(number):
            raise self._refuse(f'must be finite, got {format_number(number)}')
        return number

    def _bounds_phrase(self) -> str:
        low, high = self.minimum, self.maximum
        if low is not None and high is not None:
            return f'within {self.range_text()}'
        if low is not None:
            return self.range_text()
        return f'<= {format_number(high)}'  # type: ignore[arg-type]

    def _refuse(self, reason: str) -> ParameterError:
        return ParameterError(self.name, f'{self.name} {reason}')


def enumerated_schemas() -> list[ParameterSchema]:
    """Every schema with choices made so far (import a module to have its schemas here)."""
    return list(_ENUMERATED.values())


def _show(value: object) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return format_number(float(value) if not isinstance(value, int) else value)
    if hasattr(value, 'item'):  # a numpy scalar: show the number, not its repr
        return _show(value.item())
    return repr(value)


def schema_metadata(
    unit: str,
    description: str,
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    choices: Iterable[str] = (),
    limit_note: str = '',
) -> dict[str, object]:
    """The metadata of a dataclass field that makes it a parameter (see `field_schemas`)."""
    return {
        'unit': unit,
        'description': description,
        'minimum': minimum,
        'maximum': maximum,
        'choices': tuple(choices),
        'limit_note': limit_note,
    }


def schema_field(
    default: Value,
    unit: str,
    description: str,
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    choices: Iterable[str] = (),
    limit_note: str = '',
) -> Any:
    """A dataclass field that is a parameter: its default and its schema's metadata."""
    metadata = schema_metadata(
        unit, description, minimum, maximum, choices=choices, limit_note=limit_note
    )
    return dataclasses.field(default=default, metadata=metadata)


def field_schemas(cls: type, prefix: str) -> tuple[ParameterSchema, ...]:
    """The schemas of the parameter fields of dataclass `cls`, named `prefix.field`.

    A field is a parameter when its metadata has a description (`schema_metadata`); its default
    is the schema's default. An empty prefix names the fields by themselves ('gravity').
    """
    schemas = []
    for item in dataclasses.fields(cls):
        meta = item.metadata
        if 'description' not in meta or item.default is dataclasses.MISSING:
            continue
        schemas.append(
            ParameterSchema(
                f'{prefix}.{item.name}' if prefix else item.name,
                item.default,
                meta['description'],
                meta.get('minimum'),
                meta.get('maximum'),
                choices=tuple(meta.get('choices', ())),
                unit=meta.get('unit', ''),
                limit_note=meta.get('limit_note', ''),
            )
        )
    return tuple(schemas)


def check_fields(instance: object, prefix: str) -> None:
    """Validate (and normalise) every parameter field of a frozen dataclass in `__post_init__`.

    Raises:
        ParameterError: the first field refused by its schema, named `prefix.field`.
    """
    for schema in field_schemas(type(instance), prefix):
        attribute = schema.name.rsplit('.', 1)[-1] if prefix else schema.name
        set_field(instance, attribute, schema.check(getattr(instance, attribute)))
