"""Validation helpers of the plant models: every failure names the offending parameter."""

from __future__ import annotations

from collections.abc import Mapping
import dataclasses
import math

from hoist_rig_sim.model.errors import ParameterError


def real(name: str, value: object) -> float:
    """Return value as a finite float, or raise ParameterError naming it."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(name, f'{name} must be a real number, got {value!r}')
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(name, f'{name} must be finite, got {number!r}')
    return number


def positive(name: str, value: object) -> float:
    """Return value as a finite float > 0, or raise ParameterError naming it."""
    number = real(name, value)
    if number <= 0.0:
        raise ParameterError(name, f'{name} must be > 0, got {number!r}')
    return number


def non_negative(name: str, value: object) -> float:
    """Return value as a finite float >= 0, or raise ParameterError naming it."""
    number = real(name, value)
    if number < 0.0:
        raise ParameterError(name, f'{name} must be >= 0, got {number!r}')
    return number


def set_field(instance: object, attribute: str, value: object) -> None:
    """Store a normalised value on a frozen dataclass during __post_init__."""
    object.__setattr__(instance, attribute, value)


def flat_parameters(instance: object, prefix: str) -> dict[str, float | int | str | bool]:
    """Return the fields of a flat parameter dataclass under dotted names ``prefix.field``."""
    return {
        f'{prefix}.{item.name}': getattr(instance, item.name)
        for item in dataclasses.fields(instance)  # type: ignore[arg-type]
    }


def parameter_descriptions(cls: type, prefix: str) -> dict[str, str]:
    """Return ``prefix.field`` -> 'description (unit)' from the fields' metadata."""
    descriptions = {}
    for item in dataclasses.fields(cls):
        unit = item.metadata.get('unit', '')
        text = item.metadata.get('description', '')
        descriptions[f'{prefix}.{item.name}'] = f'{text} ({unit})' if unit else text
    return descriptions


def overrides(cls: type, mapping: Mapping[str, object], prefix: str) -> dict[str, object]:
    """Return the keyword arguments of cls for the dotted names of mapping under prefix.

    Raises:
        ParameterError: a name under prefix that is not a field of cls.
    """
    known = {item.name for item in dataclasses.fields(cls)}
    kwargs: dict[str, object] = {}
    for name, value in mapping.items():
        group, _, attribute = name.partition('.')
        if group != prefix:
            continue
        if attribute not in known:
            raise ParameterError(
                name, f'unknown parameter {name!r}; known: {", ".join(sorted(known))}'
            )
        kwargs[attribute] = value
    return kwargs
