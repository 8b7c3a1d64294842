"""Motion plans of the frequency-converter controller: rests and moves strung together in time.

A plan is written as steps (`PlanSpec`): rest for a time, or move to a target length with a
trapezoidal or jerk-limited (S-curve) speed curve of `hoist_rig_sim.model.profiles`, the whole
sequence repeated `repeat` times. `build_plan` turns the steps into a `MotionPlan` from the
length the car stands at, and refuses, before anything moves, a plan that would leave the travel
limits (a target beyond travel.min_length or travel.max_length, a speed, acceleration or jerk
above travel.max_speed, travel.max_acceleration, travel.max_jerk), naming the limit.

The paper's motion curves (Fig. 5) are one such plan (`cycle_spec`, and the file
config/plans/paper_cycle.yaml, read by `control.plan_files`): wait at the top, down to
travel.max_length, pause, up to travel.min_length. A `SpeedCommander` turns the planned rope
speed into the motor speed setpoint of the frequency converter, with a correction of the length
error at rest.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, cast

from numpy.typing import ArrayLike

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model import checks
from hoist_rig_sim.model.parameters import TravelParameters
from hoist_rig_sim.model.profiles import (
    ConstantLength,
    FloatArray,
    MotionProfile,
    MotionSample,
    SCurveProfile,
    TrapezoidalProfile,
)
from hoist_rig_sim.model.schema import ParameterSchema, Value, field_schemas
from hoist_rig_sim.plant.drive import DriveParameters

__all__ = [
    'COMMANDER_SCHEMAS',
    'PLAN_SCHEMAS',
    'PLAN_TYPES',
    'PROFILE_KINDS',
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
    'Step',
    'build_cycle_plan',
    'build_plan',
    'check_plan_value',
    'cycle_spec',
    'move_spec',
]

ProfileKind = Literal['trapezoidal', 's_curve']
PROFILE_KINDS: tuple[ProfileKind, ...] = ('trapezoidal', 's_curve')
# Symbolic targets of a move: the travel limits themselves.
NAMED_TARGETS = {'top': 'travel.min_length', 'bottom': 'travel.max_length'}
MAX_REPEAT = 100000
PLAN_TYPES = ('cycle', 'move', 'file')

_TRAVEL = {schema.name: schema for schema in field_schemas(TravelParameters, 'travel')}
_DRIVE = {schema.name: schema for schema in field_schemas(DriveParameters, 'drive')}

#: One schema per plan parameter (the controller's ROS names). Ranges are what the plans need:
#: rests >= 0, at least one cycle and at most MAX_REPEAT (as a plan file's repeat), a target
#: no longer than the longest travel.max_length; where the target lies within the travel
#: limits in use is `build_plan`'s to check.
PLAN_SCHEMAS: tuple[ParameterSchema, ...] = (
    ParameterSchema(
        'plan.type',
        'cycle',
        'plan a start plays: cycle (the paper), move (to plan.target_length), file (plan.file)',
        choices=PLAN_TYPES,
    ),
    ParameterSchema('plan.file', '', 'plan file (YAML) for plan.type file; loaded when set'),
    ParameterSchema(
        'plan.target_length',
        0.0,
        'target of plan.type move, within the travel limits; 0 = travel.max_length',
        0.0,
        _TRAVEL['travel.max_length'].maximum,
        unit='m',
        limit_note='the longest travel.max_length',
    ),
    ParameterSchema(
        'profile', 'trapezoidal', 'speed curve of cycle and move', choices=PROFILE_KINDS
    ),
    ParameterSchema(
        'initial_wait', 1.0, 'cycle: rest at the top before the first run', 0.0, unit='s'
    ),
    ParameterSchema('pause', 2.0, 'cycle: rest at the bottom and between cycles', 0.0, unit='s'),
    ParameterSchema(
        'cycles',
        1,
        'cycle: number of down-pause-up cycles',
        1,
        MAX_REPEAT,
        limit_note='the most repetitions a plan may have',
    ),
)
#: The speed commander's own parameters: the lead compensates the drive's motor lag, so it has
#: the range of drive.motor_time_constant; a negative gain would push the error further.
COMMANDER_SCHEMAS: tuple[ParameterSchema, ...] = (
    ParameterSchema(
        'position_gain',
        1.0,
        'length error feedback at rest; 0 = open loop',
        0.0,
        50.0,
        unit='1/s',
    ),
    ParameterSchema(
        'lag_compensation',
        _DRIVE['drive.motor_time_constant'].default,
        "lead on the planned speed, v + T a, for the drive's motor lag (its range: "
        'drive.motor_time_constant)',
        _DRIVE['drive.motor_time_constant'].minimum,
        _DRIVE['drive.motor_time_constant'].maximum,
        unit='s',
    ),
)
_SCHEMAS = {schema.name: schema for schema in PLAN_SCHEMAS + COMMANDER_SCHEMAS} | _DRIVE


def check_plan_value(
    name: str, value: object, schemas: Mapping[str, ParameterSchema] | None = None
) -> Value:
    """`value` checked (and converted) by the schema `name` of `schemas` (default: the plan's).

    Raises:
        PlanError: refused by the schema, in its words (as the node refuses it).
    """
    try:
        return (_SCHEMAS if schemas is None else schemas)[name].check(value)
    except ParameterError as error:
        raise PlanError(error.name, str(error)) from None


class PlanError(ParameterError):
    """A plan is malformed or would leave the travel limits; the message names the limit."""


def require_real(name: str, value: object) -> float:
    """Return value as a finite float, or raise PlanError naming it."""
    try:
        return checks.require_real(name, value)
    except ParameterError as error:
        raise PlanError(error.name, str(error)) from None


def require_positive(name: str, value: object) -> float:
    """Return value as a finite float > 0, or raise PlanError naming it."""
    if require_real(name, value) <= 0.0:
        raise PlanError(name, f'{name} must be > 0, got {value!r}')
    return float(value)  # type: ignore[arg-type]


def require_non_negative(name: str, value: object) -> float:
    """Return value as a finite float >= 0, or raise PlanError naming it."""
    if require_real(name, value) < 0.0:
        raise PlanError(name, f'{name} must be >= 0, got {value!r}')
    return float(value)  # type: ignore[arg-type]


@dataclass(frozen=True)
class RestStep:
    """Stay at rest where the previous step ended.

    Attributes:
        duration: time at rest (s), >= 0.
        name: segment name in the status (default 'rest').
    """

    duration: float
    name: str = 'rest'


@dataclass(frozen=True)
class MoveStep:
    """Move to a target length, from rest to rest.

    Attributes:
        target: rope length to reach (m), or 'top' / 'bottom' for travel.min_length /
            travel.max_length.
        name: segment name in the status; empty = 'down' or 'up' by the direction.
        speed: speed limit of this move (m/s); None = the plan's.
        acceleration: acceleration limit of this move (m/s^2); None = the plan's.
        jerk: jerk limit of this move (m/s^3, S-curve only); None = the plan's.
        profile: speed curve of this move; None = the plan's.
    """

    target: float | str
    name: str = ''
    speed: float | None = None
    acceleration: float | None = None
    jerk: float | None = None
    profile: ProfileKind | None = None


Step = RestStep | MoveStep


@dataclass(frozen=True)
class PlanSpec:
    """A plan as written: steps, repeated, with default limits of every move.

    Attributes:
        name: the plan's name (status, logs).
        steps: the steps of one repetition.
        repeat: how many times the steps run (>= 1).
        profile: speed curve of the moves.
        speed: speed limit of the moves (m/s); None = travel.max_speed.
        acceleration: acceleration limit (m/s^2); None = travel.max_acceleration.
        jerk: jerk limit of S-curve moves (m/s^3); None = travel.max_jerk.
    """

    name: str
    steps: tuple[Step, ...]
    repeat: int = 1
    profile: ProfileKind = 'trapezoidal'
    speed: float | None = None
    acceleration: float | None = None
    jerk: float | None = None


@dataclass(frozen=True)
class PlanSegment:
    """One piece of a plan: a profile that starts at `start_time` (s) on the plan's clock.

    Attributes:
        name: 'down', 'up', 'rest', 'wait', 'pause' or the step's own name.
        start_time: when the segment starts on the plan's clock (s).
        profile: the segment's motion (`Rest` for a rest).
        is_move: True for a move, False for a rest.
    """

    name: str
    start_time: float
    profile: MotionProfile
    is_move: bool = False

    @property
    def end_time(self) -> float:
        """When the segment ends on the plan's clock (s)."""
        return self.start_time + self.profile.duration

    @property
    def end_length(self) -> float:
        """Rope length at the end of the segment (m)."""
        return self.profile.sample(self.profile.duration).length


class MotionPlan:
    """Consecutive segments; at rest at the last segment's end length once they are over."""

    def __init__(self, segments: list[PlanSegment], *, name: str = 'plan') -> None:
        """Keep segments ordered by start time; each must start when the previous one ends."""
        if not segments:
            raise PlanError('plan', 'a plan needs at least one segment')
        self.name = name
        self.segments = segments
        self._starts = [segment.start_time for segment in segments]
        self.duration = segments[-1].end_time

    def segment_index(self, t: float) -> int:
        """Index of the segment in force at plan time t (s)."""
        return min(max(bisect_right(self._starts, t) - 1, 0), len(self.segments) - 1)

    def segment_at(self, t: float) -> PlanSegment:
        """The segment in force at plan time t (s)."""
        return self.segments[self.segment_index(t)]

    def sample(self, t: float) -> MotionSample:
        """Planned kinematics at plan time t (s)."""
        segment = self.segment_at(t)
        return segment.profile.sample(t - segment.start_time)

    @property
    def start_length(self) -> float:
        """Rope length at the start (m)."""
        return self.sample(0.0).length

    @property
    def end_length(self) -> float:
        """Rope length once the plan is over (m)."""
        return self.segments[-1].end_length

    def move_targets(self) -> list[tuple[float, float]]:
        """(end time s, target length m) of every move, in order."""
        return [(s.end_time, s.end_length) for s in self.segments if s.is_move]


# The name the first plan of the package had; a cycle plan is a MotionPlan.
CyclePlan = MotionPlan


class Rest:
    """At rest at one length for a given time: a profile of `duration` with zero speed."""

    def __init__(self, length: float, duration: float) -> None:
        """Rest at length (m) for duration (s)."""
        self._still = ConstantLength(length)
        self._duration = duration

    @property
    def duration(self) -> float:
        """Time at rest (s)."""
        return self._duration

    def sample(self, t: float) -> MotionSample:
        """Kinematics at time t (s): at rest."""
        return self._still.sample(t)

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Vectorised sample: arrays (length, speed, acceleration, jerk) at the times t (s)."""
        return self._still.sample_many(t)


def _limit(
    what: str, value: float | None, default: float | None, limit: float, limit_name: str
) -> float:
    """The limit a move uses: its own, else the plan's, else travel's; refused above travel's."""
    chosen = value if value is not None else default if default is not None else limit
    number = require_positive(what, chosen)
    if number > limit * (1.0 + 1e-12):
        raise PlanError(
            limit_name, f'{what} {number!r} would exceed {limit_name} ({limit!r}): refused'
        )
    return number


def _target_length(step: MoveStep, travel: TravelParameters, label: str) -> float:
    if isinstance(step.target, str):
        if step.target not in NAMED_TARGETS:
            raise PlanError(
                'plan',
                f'{label}: target must be a length in m or one of {", ".join(NAMED_TARGETS)}, '
                f'got {step.target!r}',
            )
        return float(getattr(travel, NAMED_TARGETS[step.target].split('.')[1]))
    target = require_real(f'{label} target', step.target)
    if target < travel.min_length:
        raise PlanError(
            'travel.min_length',
            f'{label}: target {target!r} m would leave the travel limits: above the top, '
            f'travel.min_length = {travel.min_length!r} m; refused',
        )
    if target > travel.max_length:
        raise PlanError(
            'travel.max_length',
            f'{label}: target {target!r} m would leave the travel limits: below the bottom, '
            f'travel.max_length = {travel.max_length!r} m; refused',
        )
    return target


def build_plan(spec: PlanSpec, travel: TravelParameters, start_length: float) -> MotionPlan:
    """Lay the steps of `spec` out in time from rest at `start_length` (m).

    Raises:
        PlanError: a target beyond travel.min_length / travel.max_length, a limit above the
            travel limit of the same name, a negative rest, no steps; the message names it.
    """
    if not spec.steps:
        raise PlanError('plan', f'plan {spec.name!r} has no steps')
    if isinstance(spec.repeat, bool) or not isinstance(spec.repeat, int):
        raise PlanError('plan', f'repeat must be an integer, got {spec.repeat!r}')
    if not 1 <= spec.repeat <= MAX_REPEAT:
        raise PlanError('plan', f'repeat must lie within [1, {MAX_REPEAT}], got {spec.repeat}')
    length = require_real('start_length', start_length)
    segments: list[PlanSegment] = []
    t = 0.0
    for repetition in range(spec.repeat):
        for index, step in enumerate(spec.steps, start=1):
            label = f'plan {spec.name!r} step {index}'
            if spec.repeat > 1:
                label += f' (repetition {repetition + 1})'
            if isinstance(step, RestStep):
                duration = require_non_negative(f'{label} rest', step.duration)
                profile: MotionProfile = Rest(length, duration)
                segments.append(PlanSegment(step.name, t, profile))
            else:
                profile = _move_profile(spec, step, travel, length, label)
                target = profile.sample(profile.duration).length
                name = step.name or ('down' if target >= length else 'up')
                segments.append(PlanSegment(name, t, profile, is_move=True))
                length = target
            t += profile.duration
    return MotionPlan(segments, name=spec.name)


def _move_profile(
    spec: PlanSpec, step: MoveStep, travel: TravelParameters, start: float, label: str
) -> MotionProfile:
    target = _target_length(step, travel, label)
    kind = step.profile or spec.profile
    if kind not in PROFILE_KINDS:
        raise PlanError(
            'profile', f'{label}: profile must be one of {PROFILE_KINDS}, got {kind!r}'
        )
    speed = _limit(f'{label} speed', step.speed, spec.speed, travel.max_speed, 'travel.max_speed')
    acceleration = _limit(
        f'{label} acceleration',
        step.acceleration,
        spec.acceleration,
        travel.max_acceleration,
        'travel.max_acceleration',
    )
    if kind == 'trapezoidal':
        return TrapezoidalProfile(start, target, speed, acceleration)
    jerk = _limit(f'{label} jerk', step.jerk, spec.jerk, travel.max_jerk, 'travel.max_jerk')
    return SCurveProfile(start, target, speed, acceleration, jerk)


def cycle_spec(
    *,
    kind: ProfileKind = 'trapezoidal',
    initial_wait: float = 1.0,
    pause: float = 2.0,
    cycles: int = 1,
    name: str = 'paper_cycle',
) -> PlanSpec:
    """The paper's cycle (Fig. 5): wait at the top, then `cycles` x (down, pause, up, pause).

    The pause after the last up run is left out: the plan ends when the car is back at the top.

    Raises:
        PlanError: a value refused by its schema (PLAN_SCHEMAS), in the controller's words.
    """
    kind = cast(ProfileKind, check_plan_value('profile', kind))
    initial_wait = cast(float, check_plan_value('initial_wait', initial_wait))
    pause = cast(float, check_plan_value('pause', pause))
    cycles = cast(int, check_plan_value('cycles', cycles))
    steps: list[Step] = [RestStep(initial_wait, 'wait')]
    for cycle in range(cycles):
        steps += [MoveStep('bottom', 'down'), RestStep(pause, 'pause'), MoveStep('top', 'up')]
        if cycle < cycles - 1:
            steps.append(RestStep(pause, 'pause'))
    return PlanSpec(name=name, steps=tuple(steps), profile=kind)


def move_spec(target_length: float, *, kind: ProfileKind = 'trapezoidal') -> PlanSpec:
    """A single move to `target_length` (m), checked against the travel limits when built."""
    kind = cast(ProfileKind, check_plan_value('profile', kind))
    return PlanSpec(name='move', steps=(MoveStep(target_length),), profile=kind)


def build_cycle_plan(
    travel: TravelParameters,
    *,
    kind: ProfileKind = 'trapezoidal',
    initial_wait: float = 1.0,
    pause: float = 2.0,
    cycles: int = 1,
) -> MotionPlan:
    """Plan `cycles` of: down from travel.min_length to travel.max_length, pause, up again.

    Args:
        travel: lengths (m) and limits of speed, acceleration and jerk.
        kind: 'trapezoidal' (the paper) or 's_curve' (jerk-limited by travel.max_jerk).
        initial_wait: rest at the top before the first run (s).
        pause: rest at the bottom, and at the top between cycles (s).
        cycles: number of down-pause-up cycles (>= 1).
    """
    spec = cycle_spec(kind=kind, initial_wait=initial_wait, pause=pause, cycles=cycles)
    return build_plan(spec, travel, travel.min_length)


# -- setpoints -------------------------------------------------------------------------------


@dataclass(frozen=True)
class SpeedCommander:
    """Planned rope kinematics -> motor shaft speed setpoint (rad/s, positive lowers the car).

    While the plan moves: pure feed-forward, omega = gear_ratio (v + lag_compensation a) / r,
    where the a-term cancels the drive's first-order motor lag. At rest (v = a = 0) the measured
    length error is corrected: omega = gear_ratio k (l_plan - l_measured) / r, the correction
    clipped to `max_correction`. Feedback during the motion would fight the drive's ramp lag and
    overshoot the end length (about 2 cm at k = 1/s on the paper's run).

    Attributes:
        sheave_radius: traction sheave radius r (m).
        gear_ratio: motor turns per sheave turn (-).
        lag_compensation: lead on the planned speed (s), the drive's motor time constant.
        position_gain: length error feedback k at rest (1/s); 0 = no feedback.
        max_correction: bound of the feedback term (m/s).
    """

    sheave_radius: float
    gear_ratio: float
    lag_compensation: float = 0.0
    position_gain: float = 1.0
    max_correction: float = 0.05

    def __post_init__(self) -> None:
        """Check the parameters by their schemas (COMMANDER_SCHEMAS, drive.*), naming them."""
        for attribute, name in (
            ('sheave_radius', 'drive.sheave_radius'),
            ('gear_ratio', 'drive.gear_ratio'),
            ('lag_compensation', 'lag_compensation'),
            ('position_gain', 'position_gain'),
        ):
            checks.set_field(self, attribute, check_plan_value(name, getattr(self, attribute)))
        if not self.max_correction > 0.0:
            raise PlanError(
                'max_correction', f'max_correction must be > 0 m/s, got {self.max_correction!r}'
            )

    def motor_speed(self, planned: MotionSample, measured_length: float | None) -> float:
        """Motor speed setpoint (rad/s) for the planned kinematics and the measured length (m)."""
        rope_speed = planned.speed + self.lag_compensation * planned.acceleration
        at_rest = planned.speed == 0.0 and planned.acceleration == 0.0
        if at_rest and measured_length is not None and self.position_gain > 0.0:
            error = planned.length - measured_length
            bound = self.max_correction
            rope_speed = max(-bound, min(bound, self.position_gain * error))
        return self.gear_ratio * rope_speed / self.sheave_radius

    def rope_speed(self, motor_speed: float) -> float:
        """Rope speed (m/s) of a motor speed (rad/s)."""
        return motor_speed * self.sheave_radius / self.gear_ratio
