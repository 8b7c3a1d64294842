"""The parameters of `rig_simulator`: the rig, its plant, its start options and its outputs.

The rig and plant parameters are the core's (`model.parameters.RIG_SCHEMAS`, the plant classes'
fields), which `offline` and `compare` validate with too; the start options are
`rig.simulation.RIG_OPTION_SCHEMAS`, which RigConfig checks; the engine's settings are
`rig.settings.ENGINE_SCHEMAS` and `LOCKSTEP_SCHEMAS`, which EngineSettings and LockstepSettings
check; frame_id and joint_name are the names in its messages (`topics`), record.bag_path the bag
sink's (`rig.bag_sink`), markers.* the rope view's (`rig.rope_view`).
"""

from __future__ import annotations

import dataclasses

from hoist_rig_sim import topics
from hoist_rig_sim.model.parameters import RIG_SCHEMAS
from hoist_rig_sim.model.schema import ParameterSchema
from hoist_rig_sim.node_parameters._plant import all_plant_schemas
from hoist_rig_sim.rig.bag_sink import BAG_PATH
from hoist_rig_sim.rig.config import RIG_OPTION_SCHEMAS
from hoist_rig_sim.rig.rope_view import MARKER_SCHEMAS
from hoist_rig_sim.rig.settings import ENGINE_SCHEMAS, LOCKSTEP_SCHEMAS

__all__ = ['ALLOW_MULTIPLE_RIGS', 'REBUILD_NAMES', 'TABLE']

_READ_ONLY = frozenset(
    {
        'start_paused',
        'thread_priority',
        'other_threads_priority',
        'lockstep.enabled',
        'lockstep.period',
        'lockstep.topics',
        'record.bag_path',
        'markers.rate',  # of the markers, only markers.exaggeration changes while running
        'markers.frame_id',
        'markers.in_lockstep',
    }
)


def _with_read_only(schemas: tuple[ParameterSchema, ...]) -> tuple[ParameterSchema, ...]:
    return tuple(
        dataclasses.replace(s, read_only=s.read_only or s.name in _READ_ONLY) for s in schemas
    )


#: Lets several rigs share a namespace of the graph (tests that want two).
ALLOW_MULTIPLE_RIGS = ParameterSchema(
    'allow_multiple_rigs',
    False,
    'start even if another rig is in this namespace of the graph (a node of the same full '
    'name, or another publisher of its IMU, joint states or rope state); otherwise exit 1 '
    'naming it. Rigs in other namespaces are no rivals',
    read_only=True,
)
_PLANT = RIG_SCHEMAS + all_plant_schemas()
_OUTPUTS = (*ENGINE_SCHEMAS, topics.IMU_FRAME_ID, topics.JOINT_NAME)
TABLE: tuple[ParameterSchema, ...] = _with_read_only(
    _PLANT
    + RIG_OPTION_SCHEMAS
    + _OUTPUTS
    + LOCKSTEP_SCHEMAS
    + (BAG_PATH,)
    + MARKER_SCHEMAS
    + (ALLOW_MULTIPLE_RIGS,)
)
#: Changing any of these rebuilds the rig in its initial state: accepted only while paused.
REBUILD_NAMES = frozenset(schema.name for schema in _PLANT + RIG_OPTION_SCHEMAS)
