"""ROS-free logic of the rig's devices: motion plans and the controller, waveforms, gating.

The names below load their module on first use (PEP 562): `control.waveforms`, which `offline`
imports for its checks, must not bring in the controller and the motion plans, whose plant
models import numba and scipy (a second of `offline`'s start).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hoist_rig_sim.control.controller import (
        CONTROLLER_SCHEMAS,
        Braking,
        ControllerState,
        ControllerStatus,
        VfdCore,
    )
    from hoist_rig_sim.control.motion_plan import (
        COMMANDER_SCHEMAS,
        PLAN_SCHEMAS,
        PLAN_TYPES,
        PROFILE_KINDS,
        CyclePlan,
        MotionPlan,
        MoveStep,
        PlanError,
        PlanSegment,
        PlanSpec,
        ProfileKind,
        Rest,
        RestStep,
        SpeedCommander,
        build_cycle_plan,
        build_plan,
        cycle_spec,
        move_spec,
    )
    from hoist_rig_sim.control.plan_files import (
        load_plan_file,
        plan_spec_from_mapping,
        plan_spec_from_parameters,
    )

_MODULES = {
    'CONTROLLER_SCHEMAS': 'controller',
    'Braking': 'controller',
    'ControllerState': 'controller',
    'ControllerStatus': 'controller',
    'VfdCore': 'controller',
    'COMMANDER_SCHEMAS': 'motion_plan',
    'PLAN_SCHEMAS': 'motion_plan',
    'PLAN_TYPES': 'motion_plan',
    'PROFILE_KINDS': 'motion_plan',
    'CyclePlan': 'motion_plan',
    'MotionPlan': 'motion_plan',
    'MoveStep': 'motion_plan',
    'PlanError': 'motion_plan',
    'PlanSegment': 'motion_plan',
    'PlanSpec': 'motion_plan',
    'ProfileKind': 'motion_plan',
    'Rest': 'motion_plan',
    'RestStep': 'motion_plan',
    'SpeedCommander': 'motion_plan',
    'build_cycle_plan': 'motion_plan',
    'build_plan': 'motion_plan',
    'cycle_spec': 'motion_plan',
    'load_plan_file': 'plan_files',
    'move_spec': 'motion_plan',
    'plan_spec_from_mapping': 'plan_files',
    'plan_spec_from_parameters': 'plan_files',
}


def __getattr__(name: str) -> Any:
    """The exported name, importing its module now (AttributeError for any other name)."""
    if name not in _MODULES:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(importlib.import_module(f'{__name__}.{_MODULES[name]}'), name)


__all__ = [
    'COMMANDER_SCHEMAS',
    'CONTROLLER_SCHEMAS',
    'PLAN_SCHEMAS',
    'PLAN_TYPES',
    'PROFILE_KINDS',
    'Braking',
    'ControllerState',
    'ControllerStatus',
    'CyclePlan',
    'MotionPlan',
    'MoveStep',
    'PlanError',
    'PlanSegment',
    'PlanSpec',
    'ProfileKind',
    'Rest',
    'RestStep',
    'SpeedCommander',
    'VfdCore',
    'build_cycle_plan',
    'build_plan',
    'cycle_spec',
    'load_plan_file',
    'move_spec',
    'plan_spec_from_mapping',
    'plan_spec_from_parameters',
]
