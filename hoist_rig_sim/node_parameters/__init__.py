"""Every executable's ROS parameters, ROS-free: the one registry of the nodes' parameter tables.

Each room keeps the schemas of what it owns (`model.parameters.RIG_SCHEMAS`, the plant classes'
field schemas, `control`'s plan, commander, controller, waveform and gate schemas, `rig`'s
engine, lockstep, marker and start-option schemas); the module of each node here says which of
them that node declares, with which defaults, and which are read-only. The nodes declare exactly
these tables (`nodes/`), their `--help` and msg_docs are made from them, and `demo` resolves the
values a node will take from the user's arguments with them, without declaring anything.

A table is imported only when asked for (`table`), so that the recorder does not import the rope
model to learn its own parameters.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import importlib

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.schema import ParameterSchema, Value

__all__ = ['NODE_NAMES', 'RENAMED_PARAMETERS', 'refuse_renamed', 'resolve', 'table']

#: The executables that are ROS nodes with parameters, each with a module of this package.
NODE_NAMES = ('rig_simulator', 'vfd_controller', 'signal_generator', 'mcap_recorder')
#: Parameters renamed so that no name is also the namespace of others (`ros2 param dump` and
#: nested params files hold every parameter): old name -> new name. The old one is refused.
RENAMED_PARAMETERS = {'lockstep': 'lockstep.enabled'}


def table(node: str) -> tuple[ParameterSchema, ...]:
    """The parameters node `node` (one of NODE_NAMES) declares, in its declaration order.

    Raises:
        ValueError: `node` is not one of NODE_NAMES.
    """
    if node not in NODE_NAMES:
        raise ValueError(f'no parameter table for {node!r}: one of {", ".join(NODE_NAMES)}')
    module = importlib.import_module(f'{__name__}.{node}')
    schemas: tuple[ParameterSchema, ...] = module.TABLE
    return schemas


def refuse_renamed(given: Mapping[str, object], declared: set[str]) -> None:
    """Raise ParameterError for a value given to a renamed parameter, naming its new name."""
    for old, new in RENAMED_PARAMETERS.items():
        if old in given and new in declared:
            value = given[old]
            shown = str(value).lower() if isinstance(value, bool) else value
            raise ParameterError(old, f'{old} is now {new}: write {new}:={shown}')


def resolve(schemas: Sequence[ParameterSchema], given: Mapping[str, object]) -> dict[str, Value]:
    """The values a node declaring `schemas` starts with: `given` checked, else the defaults.

    Names in `given` that are not in `schemas` are ignored, as a node ignores them.

    Raises:
        ParameterError: naming the first value its schema refuses, or a renamed parameter.
    """
    refuse_renamed(given, {schema.name for schema in schemas})
    return {
        schema.name: schema.check(given[schema.name]) if schema.name in given else schema.default
        for schema in schemas
    }
