"""The parameters of `vfd_controller`: its plan, its commander and the travel it keeps within.

The plan, commander and controller parameters are `control`'s schemas (PLAN_SCHEMAS,
COMMANDER_SCHEMAS, CONTROLLER_SCHEMAS), which VfdCore, SpeedCommander and cycle_spec check with;
travel.* and the drive geometry are the rig's own (`model.parameters`, `plant.drive`), with the
same names, ranges and defaults as on the simulator.
"""

from __future__ import annotations

from collections.abc import Mapping
import dataclasses

from hoist_rig_sim.control import COMMANDER_SCHEMAS, CONTROLLER_SCHEMAS, PLAN_SCHEMAS
from hoist_rig_sim.model.parameters import RIG_SCHEMAS, RigParameters, TravelParameters
from hoist_rig_sim.model.schema import ParameterSchema
from hoist_rig_sim.node_parameters._plant import DRIVE_GEOMETRY, plant_schemas
from hoist_rig_sim.plant import DriveParameters
from hoist_rig_sim.topics import JOINT_STATES

__all__ = ['PLAN', 'TABLE', 'TRAVEL', 'travel_limits']

_READ_ONLY = frozenset({'command_rate', 'status_rate'})
#: What the plan is and how it is played.
PLAN: tuple[ParameterSchema, ...] = (
    *(
        dataclasses.replace(schema, read_only=schema.name in _READ_ONLY)
        for schema in PLAN_SCHEMAS + COMMANDER_SCHEMAS + CONTROLLER_SCHEMAS
    ),
    ParameterSchema(
        'autostart', True, 'start the plan at launch (else on ~/start)', read_only=True
    ),
    ParameterSchema(
        'lockstep.enabled',
        False,
        f'answer each {JOINT_STATES} message with one setpoint (no timer)',
        read_only=True,
    ),
)
#: The travel limits a plan must keep within (travel.*, shared with the simulator).
TRAVEL = tuple(schema for schema in RIG_SCHEMAS if schema.name.startswith('travel.'))
TABLE: tuple[ParameterSchema, ...] = (
    PLAN + TRAVEL + plant_schemas(DriveParameters(), only=DRIVE_GEOMETRY)
)


def travel_limits(values: Mapping[str, object]) -> TravelParameters:
    """The checked travel limits of the controller's values (travel.*, the rest ignored).

    Raises:
        ParameterError: naming the first refused value, or limits that contradict each other.
    """
    return RigParameters.from_flat(
        {s.name: values[s.name] for s in TRAVEL if s.name in values}
    ).travel
