"""Deadlines, stamps, the command flood limit and lateness statistics of the simulator."""

from __future__ import annotations

import pytest

from hoist_rig_sim.model import ParameterError
from hoist_rig_sim.rig.pacing import LagStatistics, RateLimiter, SampleClock

TEN_HOURS_AT_1KHZ = 36_000_000


def test_stamps_are_spaced_exactly_one_period_even_after_ten_hours() -> None:
    clock = SampleClock(rate=1000.0, real_time_factor=1.0)
    clock.anchor(index=0, monotonic_ns=5, stamp_ns=1_700_000_000_000_000_000)
    for j in (1, 1000, TEN_HOURS_AT_1KHZ):
        assert clock.stamp_ns(j + 1) - clock.stamp_ns(j) == 1_000_000
        assert clock.deadline_ns(j + 1) - clock.deadline_ns(j) == 1_000_000
    assert clock.stamp_ns(TEN_HOURS_AT_1KHZ) == 1_700_000_000_000_000_000 + 36_000 * 10**9
    assert clock.deadline_ns(TEN_HOURS_AT_1KHZ) == 5 + 36_000 * 10**9


def test_a_rate_that_does_not_divide_a_second_never_accumulates_rounding() -> None:
    clock = SampleClock(rate=3.0, real_time_factor=1.0)
    clock.anchor(index=0, monotonic_ns=0, stamp_ns=0)
    assert clock.stamp_ns(3 * TEN_HOURS_AT_1KHZ) == TEN_HOURS_AT_1KHZ * 10**9
    steps = {clock.stamp_ns(j + 1) - clock.stamp_ns(j) for j in range(1000)}
    assert steps == {333_333_333, 333_333_334}


def test_a_real_time_factor_scales_deadlines_but_not_stamps() -> None:
    clock = SampleClock(rate=1000.0, real_time_factor=4.0)
    clock.anchor(index=10, monotonic_ns=1_000, stamp_ns=10_000_000)
    assert clock.stamp_ns(14) == 14_000_000
    assert clock.deadline_ns(14) == 1_000 + 1_000_000
    assert clock.wall_period_ns == 250_000


def test_as_fast_as_possible_has_no_deadlines() -> None:
    clock = SampleClock(rate=1000.0, real_time_factor=0.0)
    assert not clock.paced
    with pytest.raises(ParameterError):
        clock.deadline_ns(1)


def test_reanchoring_restarts_the_deadlines_without_touching_past_stamps() -> None:
    clock = SampleClock(rate=1000.0, real_time_factor=1.0)
    clock.anchor(index=0, monotonic_ns=0, stamp_ns=0)
    clock.anchor(index=500, monotonic_ns=9_000_000_000, stamp_ns=clock.stamp_ns(500))
    assert clock.stamp_ns(501) == 501_000_000
    assert clock.deadline_ns(501) == 9_001_000_000


@pytest.mark.parametrize(('rate', 'factor'), [(0.0, 1.0), (-1.0, 1.0), (1000.0, -1.0)])
def test_invalid_rates_are_refused(rate: float, factor: float) -> None:
    with pytest.raises(ParameterError):
        SampleClock(rate=rate, real_time_factor=factor)


def test_the_rate_limiter_admits_a_burst_then_the_rate() -> None:
    limiter = RateLimiter(1000.0, burst=0.05)  # 50 tokens
    admitted = sum(limiter.admit(0.0, 0.0) for _ in range(80))
    assert admitted == 50
    assert not limiter.admit(0.0, 0.0)
    assert sum(limiter.admit(0.010, 0.0) for _ in range(20)) == 10  # 10 ms -> 10 tokens


def test_the_rate_limiter_refills_with_simulated_time_when_it_runs_faster() -> None:
    limiter = RateLimiter(1000.0, burst=0.05)
    for _ in range(50):
        limiter.admit(0.0, 0.0)
    # 1 ms of wall time but 20 ms of simulated time (20x real time): 20 tokens
    assert sum(limiter.admit(0.001, 0.020) for _ in range(30)) == 20


def test_lag_statistics_count_samples_later_than_one_period_as_caught_up() -> None:
    stats = LagStatistics()
    for lateness in (100, 900_000, 1_500_000, 3_000_000):
        stats.add(lateness, 1_000_000.0)
    assert (stats.samples, stats.late, stats.max_ns) == (4, 2, 3_000_000)
    assert stats.mean_ns == pytest.approx((100 + 900_000 + 1_500_000 + 3_000_000) / 4)
    stats.reset_window()
    stats.add(10, 1_000_000.0)
    assert (stats.samples, stats.late, stats.max_ns) == (1, 0, 10)
    assert (stats.total_samples, stats.total_late, stats.total_max_ns) == (5, 2, 3_000_000)
