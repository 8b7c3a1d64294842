"""The controller's plan from its parameters, or from a plan file (YAML) read and checked.

A plan file holds `steps` (each `rest: {duration}` or `move: {to, speed, acceleration, jerk,
profile}`, `to` a length in m or `top`/`bottom`), and optionally `name`, `repeat` and the move
defaults `profile`, `speed`, `acceleration`, `jerk`. It is read as parameter files are read
(`hoist_rig_sim.files`: size, encoding, depth), and every key and value is checked before a plan
is built (`motion_plan.build_plan` then checks it against the travel limits).
`plan_spec_from_parameters` is the plan the controller's parameters select: the paper's cycle,
a move, or a plan file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import cast

from hoist_rig_sim.control.motion_plan import (
    PROFILE_KINDS,
    MoveStep,
    PlanError,
    PlanSpec,
    ProfileKind,
    RestStep,
    Step,
    check_plan_value,
    cycle_spec,
    move_spec,
    require_real,
)
from hoist_rig_sim.model.parameters import TravelParameters

__all__ = ['load_plan_file', 'plan_spec_from_mapping', 'plan_spec_from_parameters']

_PLAN_KEYS = {'name', 'steps', 'repeat', 'profile', 'speed', 'acceleration', 'jerk'}
_MOVE_KEYS = {'to', 'name', 'speed', 'acceleration', 'jerk', 'profile'}
_REST_KEYS = {'duration', 'name'}


def _optional_number(mapping: Mapping[str, object], key: str, where: str) -> float | None:
    value = mapping.get(key)
    if value is None:
        return None
    return require_real(f'{where} {key}', value)


def _check_keys(mapping: Mapping[str, object], allowed: set[str], where: str) -> None:
    unknown = sorted(set(mapping) - allowed)
    if unknown:
        raise PlanError(
            'plan', f'{where}: unknown key(s) {unknown}; allowed: {", ".join(sorted(allowed))}'
        )


def _step_from(entry: object, where: str) -> Step:
    if not isinstance(entry, Mapping) or len(entry) != 1:
        raise PlanError('plan', f'{where}: a step is a mapping with one key, rest or move')
    ((kind, body),) = entry.items()
    if kind == 'rest':
        if isinstance(body, Mapping):
            _check_keys(body, _REST_KEYS, where)
            return RestStep(
                require_real(f'{where} duration', body.get('duration')),
                str(body.get('name', 'rest')),
            )
        return RestStep(require_real(f'{where} rest', body))
    if kind == 'move':
        if not isinstance(body, Mapping):
            body = {'to': body}
        _check_keys(body, _MOVE_KEYS, where)
        target = body.get('to')
        if not isinstance(target, str):
            target = require_real(f'{where} to', target)
        profile = body.get('profile')
        if profile is not None and profile not in PROFILE_KINDS:
            raise PlanError(
                'profile', f'{where}: profile must be one of {PROFILE_KINDS}, got {profile!r}'
            )
        return MoveStep(
            target,
            str(body.get('name', '')),
            speed=_optional_number(body, 'speed', where),
            acceleration=_optional_number(body, 'acceleration', where),
            jerk=_optional_number(body, 'jerk', where),
            profile=cast(ProfileKind | None, profile),
        )
    raise PlanError('plan', f'{where}: a step is rest or move, got {kind!r}')


def plan_spec_from_mapping(data: object, *, source: str = 'plan') -> PlanSpec:
    """A `PlanSpec` from the mapping of a plan file (see config/plans/paper_cycle.yaml).

    Raises:
        PlanError: naming the key or step that is wrong.
    """
    if not isinstance(data, Mapping):
        raise PlanError('plan', f'{source}: a plan is a mapping with a list of steps')
    _check_keys(data, _PLAN_KEYS, source)
    steps = data.get('steps')
    if not isinstance(steps, Sequence) or isinstance(steps, str) or not steps:
        raise PlanError('plan', f'{source}: steps must be a non-empty list')
    profile = data.get('profile', 'trapezoidal')
    if profile not in PROFILE_KINDS:
        raise PlanError(
            'profile', f'{source}: profile must be one of {PROFILE_KINDS}, got {profile!r}'
        )
    repeat = data.get('repeat', 1)
    if isinstance(repeat, bool) or not isinstance(repeat, int):
        raise PlanError('plan', f'{source}: repeat must be an integer, got {repeat!r}')
    return PlanSpec(
        name=str(data.get('name', Path(source).stem)),
        steps=tuple(_step_from(entry, f'{source} step {i}') for i, entry in enumerate(steps, 1)),
        repeat=repeat,
        profile=cast(ProfileKind, profile),
        speed=_optional_number(data, 'speed', source),
        acceleration=_optional_number(data, 'acceleration', source),
        jerk=_optional_number(data, 'jerk', source),
    )


def load_plan_file(path: str | Path) -> PlanSpec:
    """Read a plan file (YAML), as parameter files are read (`hoist_rig_sim.files`).

    Raises:
        ParameterFileError: the file cannot be read, is larger than 1 MiB, is not UTF-8, is
            not YAML or is nested too deep (one line naming the file).
        PlanError: the plan in it is malformed.
    """
    from hoist_rig_sim.files import read_yaml_file

    file = Path(path)
    data = read_yaml_file(file, what='plan file')
    return plan_spec_from_mapping(data, source=str(file))


def plan_spec_from_parameters(values: Mapping[str, object], travel: TravelParameters) -> PlanSpec:
    """The plan the controller's parameter values (PLAN_SCHEMAS names) select.

    Raises:
        PlanError: a value refused by its schema, or plan.type file with no plan.file; a plan
            file that is malformed (ParameterFileError when it cannot be read).
    """
    plan_type = check_plan_value('plan.type', values['plan.type'])
    kind = cast(ProfileKind, check_plan_value('profile', values['profile']))
    if plan_type == 'file':
        path = str(check_plan_value('plan.file', values['plan.file']))
        if not path:
            raise PlanError('plan.file', 'plan.type is file but plan.file is empty')
        return load_plan_file(path)
    if plan_type == 'move':
        target = cast(float, check_plan_value('plan.target_length', values['plan.target_length']))
        return move_spec(target or travel.max_length, kind=kind)
    return cycle_spec(
        kind=kind,
        initial_wait=cast(float, values['initial_wait']),
        pause=cast(float, values['pause']),
        cycles=cast(int, values['cycles']),
    )
