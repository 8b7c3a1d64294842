"""Validation helpers of the plant models: every failure names the offending parameter."""

from __future__ import annotations

from collections.abc import Mapping
import dataclasses
from typing import ClassVar, Self

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.checks import require_non_negative as non_negative
from hoist_rig_sim.model.checks import require_positive as positive
from hoist_rig_sim.model.checks import require_real as real
from hoist_rig_sim.model.checks import set_field

__all__ = [
    'FlatParameters',
    'flat_parameters',
    'non_negative',
    'overrides',
    'parameter_descriptions',
    'positive',
    'real',
    'set_field',
]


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


class FlatParameters:
    """The dotted ROS 2 names of a plant parameter dataclass, ``PREFIX.<field>``.

    A mixin of the frozen parameter dataclasses (drive, exciter, accelerometer): `PREFIX` is
    their group ('drive', ...).
    """

    PREFIX: ClassVar[str]

    def to_flat(self) -> dict[str, float | int | str | bool]:
        """Return every parameter under its dotted ROS 2 name ``PREFIX.<field>``."""
        return flat_parameters(self, self.PREFIX)

    def with_overrides(self, mapping: Mapping[str, object]) -> Self:
        """Return a copy with the ``PREFIX.*`` names of mapping replaced; others are ignored."""
        return type(self)(**(self.__dict__ | overrides(type(self), mapping, self.PREFIX)))

    @classmethod
    def descriptions(cls) -> dict[str, str]:
        """Return ``PREFIX.<field>`` -> 'description (unit)'."""
        return parameter_descriptions(cls, cls.PREFIX)
