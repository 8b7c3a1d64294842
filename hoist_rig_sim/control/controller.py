"""The frequency-converter controller's logic, ROS-free: plans in, motor speed setpoints out.

`VfdCore` is a state machine advanced by `update(t, measured_length, measured_speed)`, where t
is the controller's time (s): the node clock in real time, the joint-state stamp in lockstep.
It holds no clock of its own, so the same inputs give the same setpoints (lockstep) and every
rule can be tested against the drive model in a plain Python loop.

States (`ControllerState`):

- ``idle``: no plan has run; setpoint 0.
- ``waiting_for_drive``: a start was requested; the plan starts at the first update that has a
  measured length (or at once without `wait_for_drive`).
- ``running``: the plan plays; feed-forward while it moves, length feedback at rest.
- ``settling``: the plan is over; the car is held at the end length until it lies within
  `tolerance` at rest, then ``done``; after `settle_timeout` without: ``off_target``.
- ``stopping``: a stop ramps the planned speed to rest at the plan's deceleration, then
  ``stopped`` (held there with feedback).
- ``emergency_stop``: setpoint 0 at once, until the next start; the drive's deceleration ramp
  brings the motor to rest.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math
from typing import cast

from hoist_rig_sim.control.motion_plan import (
    MotionPlan,
    PlanError,
    PlanSpec,
    SpeedCommander,
    build_plan,
    check_plan_value,
)
from hoist_rig_sim.model.parameters import TravelParameters
from hoist_rig_sim.model.profiles import MotionSample
from hoist_rig_sim.model.schema import ParameterSchema, Value

__all__ = [
    'CONTROLLER_SCHEMAS',
    'Braking',
    'ControllerState',
    'ControllerStatus',
    'VfdCore',
    'check_controller_value',
]

#: One schema per parameter of the controller's core and its clocks (the controller's ROS
#: names). A tolerance or rest speed of 0 could never be met by a measured float (every target
#: would be missed): both are > 0 from 1 um and 1 um/s; a wait >= 0 s; the rates > 0.
CONTROLLER_SCHEMAS: tuple[ParameterSchema, ...] = (
    ParameterSchema('tolerance', 1e-3, 'end-of-move tolerance at rest', 1e-6, 1.0, unit='m'),
    ParameterSchema(
        'rest_speed',
        5e-3,
        'rope speed below which the car counts as at rest',
        1e-6,
        1.0,
        unit='m/s',
    ),
    ParameterSchema(
        'settle_timeout', 10.0, 'longest wait at the plan end for the tolerance', 0.0, unit='s'
    ),
    ParameterSchema(
        'wait_for_drive', True, 'hold a started plan until the first joint_states message'
    ),
    ParameterSchema(
        'command_rate', 100.0, 'setpoint rate without lockstep', 1.0, 2000.0, unit='Hz'
    ),
    ParameterSchema('status_rate', 10.0, '~/status rate', 0.1, 1000.0, unit='Hz'),
)
_SCHEMAS = {schema.name: schema for schema in CONTROLLER_SCHEMAS}


def check_controller_value(name: str, value: object) -> Value:
    """`value` checked (and converted) by the schema of the controller parameter `name`.

    Raises:
        PlanError: refused by the schema, in its words (as the node refuses it).
    """
    return check_plan_value(name, value, _SCHEMAS)


class ControllerState(enum.Enum):
    """What the controller is doing (the `state` of its status)."""

    IDLE = 'idle'
    WAITING_FOR_DRIVE = 'waiting_for_drive'
    RUNNING = 'running'
    SETTLING = 'settling'
    DONE = 'done'
    OFF_TARGET = 'off_target'
    STOPPING = 'stopping'
    STOPPED = 'stopped'
    EMERGENCY_STOP = 'emergency_stop'


class Braking:
    """Constant deceleration from (length, speed) to rest: the profile of a ramped stop."""

    def __init__(self, length: float, speed: float, deceleration: float) -> None:
        """Brake from speed (m/s) at length (m) at deceleration (m/s^2, > 0)."""
        self._length = length
        self._speed = speed
        self._decel = math.copysign(deceleration, speed) if speed else 0.0
        self._duration = abs(speed) / deceleration if speed else 0.0
        self.end_length = length + speed * self._duration / 2.0

    @property
    def duration(self) -> float:
        """Time to rest (s)."""
        return self._duration

    def sample(self, t: float) -> MotionSample:
        """Kinematics t (s) after the stop began."""
        if t >= self._duration:
            return MotionSample(self.end_length, 0.0, 0.0, 0.0)
        tau = max(t, 0.0)
        return MotionSample(
            self._length + self._speed * tau - self._decel * tau * tau / 2.0,
            self._speed - self._decel * tau,
            -self._decel,
            0.0,
        )


@dataclass(frozen=True)
class ControllerStatus:
    """The controller at one instant (published as the status topic).

    Attributes:
        state: `ControllerState` value.
        plan: name of the plan (empty before any).
        segment: name of the segment in force ('' outside a plan, 'stop' while stopping).
        segment_index: 0-based index of that segment (-1 outside a plan).
        segments: number of segments of the plan.
        progress: plan time / plan duration, within [0, 1].
        plan_time: seconds into the plan (s); 0 before it starts.
        planned_length: length the plan asks for now (m), NaN when none.
        measured_length: length from the drive's feedback (m), NaN when none.
        position_error: planned - measured length (m), NaN when either is unknown.
        setpoint: last motor speed setpoint (rad/s).
        targets_reached: moves that reached their target within tolerance at rest.
        targets_missed: moves that did not before the next move began (or settle_timeout).
        last_target_error: target - measured length when the last move was checked (m).
    """

    state: str
    plan: str
    segment: str
    segment_index: int
    segments: int
    progress: float
    plan_time: float
    planned_length: float
    measured_length: float
    position_error: float
    setpoint: float
    targets_reached: int
    targets_missed: int
    last_target_error: float


class VfdCore:
    """Plays motion plans through a `SpeedCommander`; see the module docstring for states."""

    def __init__(
        self,
        commander: SpeedCommander,
        travel: TravelParameters,
        *,
        tolerance: float = 1e-3,
        rest_speed: float = 5e-3,
        settle_timeout: float = 10.0,
        wait_for_drive: bool = True,
    ) -> None:
        """Set up idle.

        Args:
            commander: rope kinematics -> motor speed setpoint.
            travel: travel limits every plan is checked against.
            tolerance: end-of-move tolerance |target - measured| (m).
            rest_speed: measured rope speed (m/s) below which the car counts as at rest.
            settle_timeout: longest wait at the plan's end for the tolerance (s).
            wait_for_drive: a requested plan waits for the first measured length.

        Raises:
            PlanError: a value refused by its schema (CONTROLLER_SCHEMAS), naming it.
        """
        self.commander = commander
        self.travel = travel
        self.tolerance = cast(float, check_controller_value('tolerance', tolerance))
        self.rest_speed = cast(float, check_controller_value('rest_speed', rest_speed))
        self.settle_timeout = cast(float, check_controller_value('settle_timeout', settle_timeout))
        self.wait_for_drive = cast(bool, check_controller_value('wait_for_drive', wait_for_drive))
        self._spec: PlanSpec | None = None
        self._plan: MotionPlan | None = None
        self._plan_start = 0.0
        self._braking: Braking | None = None
        self._braking_start = 0.0
        self._stop_requested = False
        self._state = ControllerState.IDLE
        self._time = 0.0
        self._measured: float | None = None
        self._setpoint = 0.0
        self._pending_move = 0
        self._targets: list[tuple[float, float]] = []
        self._reached = 0
        self._missed = 0
        self._last_error = math.nan
        self.events: list[str] = []

    @property
    def state(self) -> ControllerState:
        """Current state."""
        return self._state

    @property
    def plan(self) -> MotionPlan | None:
        """The plan that runs or ran last."""
        return self._plan

    @property
    def spec(self) -> PlanSpec | None:
        """The plan that a start plays."""
        return self._spec

    def check(self, spec: PlanSpec, start_length: float | None = None) -> MotionPlan:
        """Build `spec` from `start_length` (default: the measured length, else the top).

        Raises:
            PlanError: the plan would leave the travel limits (the message names the limit).
        """
        start = start_length if start_length is not None else self._measured
        return build_plan(spec, self.travel, self.travel.min_length if start is None else start)

    def load(self, spec: PlanSpec) -> None:
        """Make `spec` the plan that the next start plays (checked now; PlanError if refused)."""
        self.check(spec)
        self._spec = spec

    def request_start(self) -> None:
        """Start the loaded plan at the next update (once the drive reports, if asked to).

        Raises:
            PlanError: no plan is loaded, or it would leave the travel limits from here.
        """
        if self._spec is None:
            raise PlanError('plan', 'no plan is loaded')
        self.check(self._spec)
        self._plan = None
        self._braking = None
        self._stop_requested = False
        self._state = ControllerState.WAITING_FOR_DRIVE

    def stop(self) -> str:
        """Ramp to rest at the plan's deceleration from the next update on; say what it does."""
        if self._state is ControllerState.RUNNING and self._plan is not None:
            self._stop_requested = True
            return f'stopping at {self._deceleration():g} m/s^2'
        if self._state is ControllerState.WAITING_FOR_DRIVE:
            self._state = ControllerState.IDLE
            return 'start cancelled'
        return f'nothing to stop ({self._state.value})'

    def _begin_braking(self, t: float) -> None:
        """Brake from the plan's kinematics at time t (s)."""
        assert self._plan is not None
        self._stop_requested = False
        planned = self._plan.sample(t - self._plan_start)
        self._braking = Braking(planned.length, planned.speed, self._deceleration())
        self._braking_start = t
        self._state = ControllerState.STOPPING
        self.events.append(
            f'stopping from {planned.speed:.3f} m/s at t = {t:.3f} s, '
            f'rest at {self._braking.end_length:.4f} m'
        )

    def emergency_stop(self) -> str:
        """Setpoint 0 at once and until the next start; return what it does."""
        self._state = ControllerState.EMERGENCY_STOP
        self._braking = None
        self._stop_requested = False
        self._setpoint = 0.0
        return 'emergency stop: setpoint 0 rad/s until the next start'

    def _deceleration(self) -> float:
        spec = self._spec
        if spec is not None and spec.acceleration is not None:
            return min(spec.acceleration, self.travel.max_acceleration)
        return self.travel.max_acceleration

    def update(
        self, t: float, measured_length: float | None, measured_speed: float | None = None
    ) -> float:
        """Advance to time t (s) with the drive's feedback; return the setpoint (rad/s).

        Args:
            t: controller time (s), not decreasing.
            measured_length: rope length from the drive (m), None while unknown.
            measured_speed: rope speed from the drive (m/s), None while unknown.
        """
        self._time = t
        if measured_length is not None:
            self._measured = measured_length
        if self._state is ControllerState.WAITING_FOR_DRIVE:
            if self._measured is None and self.wait_for_drive:
                self._setpoint = 0.0
                return 0.0
            self._begin(t)
        if self._stop_requested and self._state is ControllerState.RUNNING:
            self._begin_braking(t)
        planned = self._planned()
        if self._state is ControllerState.EMERGENCY_STOP or planned is None:
            self._setpoint = 0.0
            return 0.0
        self._setpoint = self.commander.motor_speed(planned, self._measured)
        self._advance_state(t, planned, measured_speed)
        return self._setpoint

    def _begin(self, t: float) -> None:
        assert self._spec is not None
        try:
            self._plan = self.check(self._spec)
        except PlanError as error:  # refused from where the car now is
            self.events.append(f'plan refused at start: {error}')
            self._state = ControllerState.IDLE
            return
        self._plan_start = t
        self._targets = self._plan.move_targets()
        self._pending_move = 0
        self._reached = self._missed = 0
        self._last_error = math.nan
        self._stop_requested = False
        self._state = ControllerState.RUNNING
        self.events.append(f'plan {self._plan.name!r} started at t = {t:.3f} s')

    def _planned(self) -> MotionSample | None:
        state = self._state
        if state in (ControllerState.STOPPING, ControllerState.STOPPED):
            assert self._braking is not None
            return self._braking.sample(self._time - self._braking_start)
        if self._plan is not None and state in (
            ControllerState.RUNNING,
            ControllerState.SETTLING,
            ControllerState.DONE,
            ControllerState.OFF_TARGET,
        ):
            return self._plan.sample(self._time - self._plan_start)
        return None

    def _advance_state(self, t: float, planned: MotionSample, speed: float | None) -> None:
        state = self._state
        if state is ControllerState.STOPPING:
            assert self._braking is not None
            if t - self._braking_start >= self._braking.duration:
                self._state = ControllerState.STOPPED
            return
        if state not in (ControllerState.RUNNING, ControllerState.SETTLING):
            return
        assert self._plan is not None
        plan_time = t - self._plan_start
        at_rest = self._measured is not None and (speed is None or abs(speed) <= self.rest_speed)
        moving_now = self._plan.segment_at(plan_time).is_move and plan_time < self._plan.duration
        while self._pending_move < len(self._targets):
            end_time, target = self._targets[self._pending_move]
            if plan_time < end_time:
                break
            if self._measured is None:  # open loop: nothing to check against
                self._pending_move += 1
                continue
            error = target - self._measured
            if abs(error) <= self.tolerance and at_rest:
                self._reached += 1
            elif moving_now or (plan_time >= self._plan.duration + self.settle_timeout):
                self._missed += 1
                self.events.append(
                    f'move {self._pending_move + 1} of plan {self._plan.name!r} missed its '
                    f'target {target:.4f} m by {error:+.4f} m (tolerance {self.tolerance:g} m)'
                )
            else:
                break
            self._last_error = error
            self._pending_move += 1
        if plan_time < self._plan.duration:
            return
        if self._pending_move < len(self._targets):
            self._state = ControllerState.SETTLING
        elif self._missed:
            self._state = ControllerState.OFF_TARGET
        else:
            self._state = ControllerState.DONE

    def status(self) -> ControllerStatus:
        """The controller now (after the last update)."""
        planned = self._planned()
        plan = self._plan
        segment, index, progress, plan_time = '', -1, 0.0, 0.0
        if plan is not None and self._state not in (
            ControllerState.IDLE,
            ControllerState.WAITING_FOR_DRIVE,
        ):
            plan_time = max(self._time - self._plan_start, 0.0)
            index = plan.segment_index(plan_time)
            segment = plan.segments[index].name
            progress = min(plan_time / plan.duration, 1.0) if plan.duration > 0 else 1.0
            if self._state in (ControllerState.STOPPING, ControllerState.STOPPED):
                segment = 'stop'
        planned_length = planned.length if planned is not None else math.nan
        measured = self._measured if self._measured is not None else math.nan
        return ControllerStatus(
            state=self._state.value,
            plan=plan.name if plan is not None else (self._spec.name if self._spec else ''),
            segment=segment,
            segment_index=index,
            segments=len(plan.segments) if plan is not None else 0,
            progress=progress,
            plan_time=plan_time,
            planned_length=planned_length,
            measured_length=measured,
            position_error=planned_length - measured,
            setpoint=self._setpoint,
            targets_reached=self._reached,
            targets_missed=self._missed,
            last_target_error=self._last_error,
        )

    def take_events(self) -> list[str]:
        """Messages of what happened since the last call (plan started, targets missed)."""
        events, self.events = self.events, []
        return events
