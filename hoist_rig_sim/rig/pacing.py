"""Timing arithmetic of a simulator that runs sample by sample against the wall clock.

Plain integer arithmetic, no clocks read here: the caller passes monotonic and stamp times in
nanoseconds, so every rule is testable without a ROS graph or a real clock.
"""

from __future__ import annotations

from fractions import Fraction
import math

from hoist_rig_sim.errors import ParameterError

__all__ = ['LagStatistics', 'RateLimiter', 'SampleClock']

NS_PER_S = 1_000_000_000


class SampleClock:
    """Deadlines and stamps of samples, computed from an anchor and never accumulated.

    Sample j (a count that only grows) has

        stamp(j)    = anchor_stamp + round((j - anchor_index) * 1e9 / rate)           (ns)
        deadline(j) = anchor_monotonic + round((j - anchor_index) * 1e9 / (rate * rtf))  (ns)

    so stamps are spaced exactly 1 / rate and deadlines are absolute: a late sample does not
    delay the next ones, and sim time stays locked to the monotonic clock over any duration.
    With real_time_factor 0 (as fast as possible) there are no deadlines.
    """

    def __init__(self, *, rate: float, real_time_factor: float) -> None:
        """Set the sample rate (Hz) and the real-time factor (0 = as fast as possible)."""
        if not rate > 0.0 or not math.isfinite(rate):
            raise ParameterError('rate', f'rate must be finite and > 0, got {rate!r}')
        if not real_time_factor >= 0.0 or not math.isfinite(real_time_factor):
            raise ParameterError(
                'real_time_factor',
                f'real_time_factor must be finite and >= 0, got {real_time_factor!r}',
            )
        self.rate = float(rate)
        self.real_time_factor = float(real_time_factor)
        self.period_ns = NS_PER_S / self.rate
        self.wall_period_ns = (
            math.inf if self.real_time_factor == 0.0 else self.period_ns / self.real_time_factor
        )
        # Exact rationals of the floats: j * 1e9 / rate is rounded once, never accumulated.
        samples_per_s = Fraction(self.rate)
        self._stamp_ratio = (samples_per_s.denominator * NS_PER_S, samples_per_s.numerator)
        wall = samples_per_s * Fraction(self.real_time_factor)
        self._wall_ratio = (wall.denominator * NS_PER_S, max(wall.numerator, 1))
        self._index = 0
        self._monotonic_ns = 0
        self._stamp_ns = 0

    @property
    def paced(self) -> bool:
        """True when samples wait for their deadline (real_time_factor > 0)."""
        return self.real_time_factor > 0.0

    def anchor(self, *, index: int, monotonic_ns: int, stamp_ns: int) -> None:
        """Sample `index` is due at monotonic_ns and stamped stamp_ns; later ones follow."""
        self._index = index
        self._monotonic_ns = monotonic_ns
        self._stamp_ns = stamp_ns

    def stamp_ns(self, index: int) -> int:
        """Stamp of sample `index` (ns)."""
        return self._stamp_ns + _scaled(index - self._index, self._stamp_ratio)

    def deadline_ns(self, index: int) -> int:
        """Monotonic time (ns) at which sample `index` is due; only when paced."""
        if not self.paced:
            raise ParameterError('real_time_factor', 'no deadlines as fast as possible')
        return self._monotonic_ns + _scaled(index - self._index, self._wall_ratio)


def _scaled(count: int, ratio: tuple[int, int]) -> int:
    """round(count * numerator / denominator) in exact integer arithmetic (halves up)."""
    numerator, denominator = ratio
    return (2 * count * numerator + denominator) // (2 * denominator)


class RateLimiter:
    """A token bucket: at most `rate` events per second, in bursts of `rate * burst` at most.

    The bucket refills with whichever advanced more since the last event, wall time or
    simulated time: a command stream produced on simulated time runs faster than the wall
    clock when the simulation does, and is no flood for it.
    """

    def __init__(self, rate: float, *, burst: float = 0.05) -> None:
        """Admit `rate` events per second (> 0), with a bucket of rate * burst (s) tokens."""
        if not rate > 0.0 or not math.isfinite(rate):
            raise ParameterError('max_command_rate', f'rate must be finite and > 0, got {rate}')
        self.rate = float(rate)
        self.capacity = max(1.0, self.rate * burst)
        self._tokens = self.capacity
        self._wall_s: float | None = None
        self._sim_s = 0.0

    def admit(self, wall_s: float, sim_s: float) -> bool:
        """Take one token at wall time wall_s and simulated time sim_s (s); False if empty."""
        if self._wall_s is not None:
            elapsed = max(wall_s - self._wall_s, sim_s - self._sim_s, 0.0)
            self._tokens = min(self.capacity, self._tokens + elapsed * self.rate)
        self._wall_s, self._sim_s = wall_s, sim_s
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False


class LagStatistics:
    """Lateness of samples against their deadlines, over a window and in total.

    A sample counts as late (it was caught up) when it left more than one wall period after its
    deadline.
    """

    def __init__(self) -> None:
        self.total_samples = 0
        self.total_late = 0
        self.total_max_ns = 0
        self.reset_window()

    def reset_window(self) -> None:
        """Start a new window (the diagnostics period)."""
        self.samples = 0
        self.late = 0
        self.max_ns = 0
        self.sum_ns = 0

    def add(self, lateness_ns: int, wall_period_ns: float) -> None:
        """Record one sample that left lateness_ns after its deadline."""
        self.samples += 1
        self.sum_ns += lateness_ns
        if lateness_ns > self.max_ns:
            self.max_ns = lateness_ns
        if lateness_ns > wall_period_ns:
            self.late += 1
            self.total_late += 1
        self.total_samples += 1
        if lateness_ns > self.total_max_ns:
            self.total_max_ns = lateness_ns

    @property
    def mean_ns(self) -> float:
        """Mean lateness over the window (ns), 0 without samples."""
        return self.sum_ns / self.samples if self.samples else 0.0
