"""The paper's motion curves (Fig. 5) as a plan: wait, down, pause, up, repeated.

A `CyclePlan` strings rest-to-rest profiles of `hoist_rig_sim.model.profiles` together in time;
a `SpeedCommander` turns the planned rope speed into the motor speed setpoint of the frequency
converter, with an optional proportional correction of the length error from drive feedback.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from typing import Literal

from numpy.typing import ArrayLike

from hoist_rig_sim.model.errors import ParameterError
from hoist_rig_sim.model.parameters import TravelParameters
from hoist_rig_sim.model.profiles import (
    ConstantLength,
    FloatArray,
    MotionProfile,
    MotionSample,
    SCurveProfile,
    TrapezoidalProfile,
)

ProfileKind = Literal['trapezoidal', 's_curve']
PROFILE_KINDS: tuple[ProfileKind, ...] = ('trapezoidal', 's_curve')


@dataclass(frozen=True)
class PlanSegment:
    """One piece of a plan: a profile that starts at `start_time` (s) on the plan's clock."""

    name: str
    start_time: float
    profile: MotionProfile


class CyclePlan:
    """Consecutive segments; at rest at the last segment's end length once they are over."""

    def __init__(self, segments: list[PlanSegment]) -> None:
        """Keep segments ordered by start time; each must start when the previous one ends."""
        if not segments:
            raise ParameterError('plan', 'a plan needs at least one segment')
        self.segments = segments
        self._starts = [segment.start_time for segment in segments]
        last = segments[-1]
        self.duration = last.start_time + last.profile.duration

    def segment_at(self, t: float) -> PlanSegment:
        """The segment in force at plan time t (s)."""
        index = max(bisect_right(self._starts, t) - 1, 0)
        return self.segments[index]

    def sample(self, t: float) -> MotionSample:
        """Planned kinematics at plan time t (s)."""
        segment = self.segment_at(t)
        return segment.profile.sample(t - segment.start_time)


def build_cycle_plan(
    travel: TravelParameters,
    *,
    kind: ProfileKind = 'trapezoidal',
    initial_wait: float = 1.0,
    pause: float = 2.0,
    cycles: int = 1,
) -> CyclePlan:
    """Plan `cycles` of: down from travel.min_length to travel.max_length, pause, up again.

    Args:
        travel: lengths (m) and limits of speed, acceleration and jerk.
        kind: 'trapezoidal' (the paper) or 's_curve' (jerk-limited by travel.max_jerk).
        initial_wait: rest at the top before the first run (s).
        pause: rest at the bottom, and at the top between cycles (s).
        cycles: number of down-pause-up cycles (>= 1).
    """
    if kind not in PROFILE_KINDS:
        raise ParameterError('profile', f'must be one of {PROFILE_KINDS}, got {kind!r}')
    if cycles < 1:
        raise ParameterError('cycles', f'must be >= 1, got {cycles}')
    for name, value in (('initial_wait', initial_wait), ('pause', pause)):
        if not value >= 0.0:
            raise ParameterError(name, f'must be >= 0 s, got {value}')

    def run(start: float, end: float) -> MotionProfile:
        if kind == 'trapezoidal':
            return TrapezoidalProfile(start, end, travel.max_speed, travel.max_acceleration)
        return SCurveProfile(
            start, end, travel.max_speed, travel.max_acceleration, travel.max_jerk
        )

    top, bottom = travel.min_length, travel.max_length
    segments = [PlanSegment('wait', 0.0, Rest(top, initial_wait))]
    t = initial_wait
    for cycle in range(cycles):
        for name, profile in (
            ('down', run(top, bottom)),
            ('pause', Rest(bottom, pause)),
            ('up', run(bottom, top)),
        ):
            segments.append(PlanSegment(name, t, profile))
            t += profile.duration
        if cycle < cycles - 1:
            segments.append(PlanSegment('pause', t, Rest(top, pause)))
            t += pause
    return CyclePlan(segments)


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

    def motor_speed(self, planned: MotionSample, measured_length: float | None) -> float:
        """Motor speed setpoint (rad/s) for the planned kinematics and the measured length (m)."""
        rope_speed = planned.speed + self.lag_compensation * planned.acceleration
        at_rest = planned.speed == 0.0 and planned.acceleration == 0.0
        if at_rest and measured_length is not None and self.position_gain > 0.0:
            error = planned.length - measured_length
            bound = self.max_correction
            rope_speed = max(-bound, min(bound, self.position_gain * error))
        return self.gear_ratio * rope_speed / self.sheave_radius
