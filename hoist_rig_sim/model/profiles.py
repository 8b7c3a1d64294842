"""Prescribed motion of the rope: length l(t), speed v = dl/dt, acceleration, jerk.

The rope length l is the distance from the top (sheave, exciter) to the car. A positive speed
lowers the car: the rope pays out and l grows. Every profile is at rest at its start length for
t < 0 and at its end length after its duration.

The trapezoidal profile of the paper (Table 1: 0.8 m -> 4.8 m, v_max = 0.55 m/s,
a_max = 0.4 m/s^2) takes 2 v/a + (D - v^2/a)/v = 2.75 + 5.898 = 8.648 s; Table 1 prints a total
travel time of 8 s, which this profile does not reach within its limits, so the time is derived
from the limits rather than forced.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.checks import require_positive, require_real

if TYPE_CHECKING:
    from hoist_rig_sim.model.parameters import RigParameters

__all__ = [
    'ConstantLength',
    'MotionProfile',
    'MotionSample',
    'SCurveProfile',
    'TrapezoidalProfile',
    'paper_down',
    'paper_up',
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MotionSample:
    """Kinematics of the rope at one instant.

    Attributes:
        length: rope length l (m).
        speed: v = dl/dt (m/s), positive lowering.
        acceleration: a = dv/dt (m/s^2).
        jerk: da/dt (m/s^3); zero between the acceleration jumps of a trapezoidal profile.
    """

    length: float
    speed: float
    acceleration: float
    jerk: float


class MotionProfile(Protocol):
    """A prescribed rope motion, at rest before t = 0 and after `duration`."""

    @property
    def duration(self) -> float:
        """Time of the motion itself (s)."""
        ...

    def sample(self, t: float) -> MotionSample:
        """Kinematics at time t (s)."""
        ...

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Vectorised sample: arrays (length, speed, acceleration, jerk) at the times t (s)."""
        ...


class _PiecewiseMotion:
    """Motion made of segments of constant jerk, integrated exactly (cubic l(t)).

    Each segment starts either with the acceleration reached by the previous one or with an
    imposed acceleration (the jumps of a trapezoidal profile); l and v are always continuous.
    """

    def __init__(
        self,
        start_length: float,
        end_length: float,
        segments: list[tuple[float, float | None, float]],
    ) -> None:
        """Build the segment table.

        Args:
            start_length: l at t <= 0 (m).
            end_length: l after the motion (m).
            segments: (duration s, acceleration at start m/s^2 or None to continue,
                jerk m/s^3), for a motion towards larger l; mirrored for a smaller end length.
        """
        direction = 1.0 if end_length >= start_length else -1.0
        starts, lengths, speeds, accels, jerks = [], [], [], [], []
        t, length, v, a = 0.0, start_length, 0.0, 0.0
        for duration, accel_start, jerk in segments:
            if duration <= 0.0:
                continue
            if accel_start is not None:
                a = direction * accel_start
            j = direction * jerk
            starts.append(t)
            lengths.append(length)
            speeds.append(v)
            accels.append(a)
            jerks.append(j)
            tau = duration
            length += v * tau + a * tau**2 / 2.0 + j * tau**3 / 6.0
            v += a * tau + j * tau**2 / 2.0
            a += j * tau
            t += tau
        self._start_length = start_length
        self._end_length = end_length
        self._duration = t
        self._starts = np.array(starts, dtype=float)
        self._lengths = np.array(lengths, dtype=float)
        self._speeds = np.array(speeds, dtype=float)
        self._accels = np.array(accels, dtype=float)
        self._jerks = np.array(jerks, dtype=float)
        self._segments = list(zip(starts, lengths, speeds, accels, jerks, strict=True))
        self._starts_list = [float(start) for start in starts]

    @property
    def duration(self) -> float:
        """Time of the motion itself (s)."""
        return self._duration

    @property
    def start_length(self) -> float:
        """Rope length before the motion (m)."""
        return self._start_length

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where a segment starts or the motion ends (s): a(t) or its slope may jump."""
        return (*(float(t) for t in self._starts), self._duration)

    @property
    def end_length(self) -> float:
        """Rope length after the motion (m)."""
        return self._end_length

    def sample(self, t: float) -> MotionSample:
        """Kinematics at time t (s); the same arithmetic as sample_many, in plain floats."""
        time = require_real('t', t)
        if time < 0.0 or not self._segments:
            return MotionSample(self._start_length, 0.0, 0.0, 0.0)
        if time >= self._duration:
            return MotionSample(self._end_length, 0.0, 0.0, 0.0)
        k = bisect.bisect_right(self._starts_list, time) - 1
        start, l0, v0, a0, j = self._segments[k]
        tau = time - start
        return MotionSample(
            l0 + v0 * tau + a0 * tau**2 / 2.0 + j * tau**3 / 6.0,
            v0 + a0 * tau + j * tau**2 / 2.0,
            a0 + j * tau,
            j,
        )

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Vectorised sample: arrays (length, speed, acceleration, jerk) at the times t (s)."""
        times = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(times)):
            raise ParameterError('t', 'sample times must be finite')
        length = np.full(times.shape, self._start_length)
        speed = np.zeros(times.shape)
        acceleration = np.zeros(times.shape)
        jerk = np.zeros(times.shape)
        moving = (times >= 0.0) & (times < self._duration)
        if self._starts.size and np.any(moving):
            tm = times[moving]
            k = np.searchsorted(self._starts, tm, side='right') - 1
            tau = tm - self._starts[k]
            l0, v0, a0, j = self._lengths[k], self._speeds[k], self._accels[k], self._jerks[k]
            length[moving] = l0 + v0 * tau + a0 * tau**2 / 2.0 + j * tau**3 / 6.0
            speed[moving] = v0 + a0 * tau + j * tau**2 / 2.0
            acceleration[moving] = a0 + j * tau
            jerk[moving] = j
        length[times >= self._duration] = self._end_length
        return length, speed, acceleration, jerk


def _check_lengths(start_length: float, end_length: float) -> tuple[float, float]:
    return (
        require_positive('start_length', start_length),
        require_positive('end_length', end_length),
    )


class TrapezoidalProfile(_PiecewiseMotion):
    """Trapezoidal speed: constant acceleration, cruise at max_speed, constant deceleration.

    When the distance is too short to reach max_speed, the speed profile is a triangle. The
    acceleration jumps at the corners (the jerk is impulsive there and reported as zero).
    """

    def __init__(
        self,
        start_length: float,
        end_length: float,
        max_speed: float,
        max_acceleration: float,
    ) -> None:
        """Plan the motion.

        Args:
            start_length: rope length at rest before the motion (m).
            end_length: rope length at rest after the motion (m).
            max_speed: speed limit (m/s).
            max_acceleration: acceleration limit (m/s^2).
        """
        start_length, end_length = _check_lengths(start_length, end_length)
        speed_limit = require_positive('max_speed', max_speed)
        accel_limit = require_positive('max_acceleration', max_acceleration)
        distance = abs(end_length - start_length)
        peak_speed = min(speed_limit, math.sqrt(distance * accel_limit))
        accel_time = peak_speed / accel_limit
        cruise_time = (distance - peak_speed * accel_time) / peak_speed if distance > 0 else 0.0
        super().__init__(
            start_length,
            end_length,
            [
                (accel_time, accel_limit, 0.0),
                (max(cruise_time, 0.0), 0.0, 0.0),
                (accel_time, -accel_limit, 0.0),
            ],
        )
        self.max_speed = speed_limit
        self.max_acceleration = accel_limit
        self.peak_speed = peak_speed


class SCurveProfile(_PiecewiseMotion):
    """Jerk-limited (S-curve) speed: seven segments of constant jerk, continuous acceleration.

    Limits that the distance does not allow to reach are lowered: the peak speed solves
    v T_acc(v) = D with T_acc the time to reach v under the acceleration and jerk limits.
    """

    def __init__(
        self,
        start_length: float,
        end_length: float,
        max_speed: float,
        max_acceleration: float,
        max_jerk: float,
    ) -> None:
        """Plan the motion.

        Args:
            start_length: rope length at rest before the motion (m).
            end_length: rope length at rest after the motion (m).
            max_speed: speed limit (m/s).
            max_acceleration: acceleration limit (m/s^2).
            max_jerk: jerk limit (m/s^3).
        """
        start_length, end_length = _check_lengths(start_length, end_length)
        speed_limit = require_positive('max_speed', max_speed)
        accel_limit = require_positive('max_acceleration', max_acceleration)
        jerk_limit = require_positive('max_jerk', max_jerk)
        distance = abs(end_length - start_length)
        peak_speed = _s_curve_peak_speed(distance, speed_limit, accel_limit, jerk_limit)
        if peak_speed >= accel_limit**2 / jerk_limit:
            jerk_time = accel_limit / jerk_limit
            hold_time = peak_speed / accel_limit - jerk_time
        else:
            jerk_time = math.sqrt(peak_speed / jerk_limit)
            hold_time = 0.0
        accel_time = 2.0 * jerk_time + hold_time
        cruise_time = distance / peak_speed - accel_time if peak_speed > 0 else 0.0
        super().__init__(
            start_length,
            end_length,
            [
                (jerk_time, 0.0, jerk_limit),
                (hold_time, None, 0.0),
                (jerk_time, None, -jerk_limit),
                (max(cruise_time, 0.0), 0.0, 0.0),
                (jerk_time, 0.0, -jerk_limit),
                (hold_time, None, 0.0),
                (jerk_time, None, jerk_limit),
            ],
        )
        self.max_speed = speed_limit
        self.max_acceleration = accel_limit
        self.max_jerk = jerk_limit
        self.peak_speed = peak_speed


def _s_curve_peak_speed(distance: float, v_max: float, a_max: float, j_max: float) -> float:
    """Highest speed (m/s) reachable over distance (m) with rest at both ends."""

    def travel_distance(v: float) -> float:
        if v >= a_max**2 / j_max:
            return v * (v / a_max + a_max / j_max)
        return 2.0 * v * math.sqrt(v / j_max)

    if travel_distance(v_max) <= distance:
        return v_max
    v_corner = a_max**2 / j_max
    if travel_distance(v_corner) <= distance:
        # v^2 / a + v a / j = D, the root above the corner speed
        return (-(a_max**2) / j_max + math.sqrt(a_max**4 / j_max**2 + 4.0 * distance * a_max)) / 2
    # 2 v^(3/2) / sqrt(j) = D
    return float((distance * math.sqrt(j_max) / 2.0) ** (2.0 / 3.0))


class ConstantLength:
    """A rope at rest at a fixed length."""

    def __init__(self, length: float) -> None:
        """Hold the rope at length (m)."""
        self.length = require_positive('length', length)

    @property
    def duration(self) -> float:
        """Time of the motion itself: zero (s)."""
        return 0.0

    @property
    def start_length(self) -> float:
        """Rope length (m)."""
        return self.length

    @property
    def end_length(self) -> float:
        """Rope length (m)."""
        return self.length

    def sample(self, t: float) -> MotionSample:
        """Kinematics at time t (s): at rest."""
        require_real('t', t)
        return MotionSample(self.length, 0.0, 0.0, 0.0)

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Vectorised sample: arrays (length, speed, acceleration, jerk) at the times t (s)."""
        times = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(times)):
            raise ParameterError('t', 'sample times must be finite')
        zeros = np.zeros(times.shape)
        return np.full(times.shape, self.length), zeros, zeros.copy(), zeros.copy()


def paper_down(params: RigParameters) -> TrapezoidalProfile:
    """The paper's downward run: travel.min_length -> travel.max_length, trapezoidal."""
    travel = params.travel
    return TrapezoidalProfile(
        travel.min_length, travel.max_length, travel.max_speed, travel.max_acceleration
    )


def paper_up(params: RigParameters) -> TrapezoidalProfile:
    """The paper's upward run: travel.max_length -> travel.min_length, trapezoidal."""
    travel = params.travel
    return TrapezoidalProfile(
        travel.max_length, travel.min_length, travel.max_speed, travel.max_acceleration
    )
