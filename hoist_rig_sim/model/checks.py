"""Validation of parameter values for the model and the plant: failures name the parameter."""

from __future__ import annotations

import math

from hoist_rig_sim.errors import ParameterError


def require_real(name: str, value: object) -> float:
    """Return value as a finite float, or raise ParameterError naming it."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(name, f'{name} must be a real number, got {value!r}')
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(name, f'{name} must be finite, got {number!r}')
    return number


def require_positive(name: str, value: object) -> float:
    """Return value as a finite float > 0, or raise ParameterError naming it."""
    number = require_real(name, value)
    if number <= 0.0:
        raise ParameterError(name, f'{name} must be > 0, got {number!r}')
    return number


def require_non_negative(name: str, value: object) -> float:
    """Return value as a finite float >= 0, or raise ParameterError naming it."""
    number = require_real(name, value)
    if number < 0.0:
        raise ParameterError(name, f'{name} must be >= 0, got {number!r}')
    return number


def set_field(instance: object, attribute: str, value: object) -> None:
    """Store a normalised value on a frozen dataclass during __post_init__."""
    object.__setattr__(instance, attribute, value)
