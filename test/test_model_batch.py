"""model.batch: many cases stepped together give, case by case, what each gives alone."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from hoist_rig_sim.errors import HoistRigSimError, ModelDivergenceError, ParameterError
from hoist_rig_sim.model import (
    ConstantLength,
    NoExcitation,
    RigParameters,
    SineExcitation,
    paper_down,
    simulate,
)
from hoist_rig_sim.model.batch import BATCH_WIDTH, BatchCase, simulate_batch

SIGNALS = ('y_sensor', 'accel_sensor', 'energy', 'tension', 'q', 'q_dot', 'l', 'e')
TOLERANCE = 1e-12  # of each signal's peak (issue 15)


@dataclass(frozen=True)
class TopJump:
    """e = height from `at` (s) on: a mean-square slope above 1, the rope model diverges."""

    at: float
    height: float

    def sample_many(self, t):
        times = np.asarray(t, dtype=float)
        return (
            np.where(times >= self.at, self.height, 0.0),
            np.zeros_like(times),
            np.zeros_like(times),
        )


def _params(**values) -> RigParameters:
    return RigParameters.from_flat(values)


def _alone(case: BatchCase, duration: float, rate: float):
    try:
        return simulate(
            case.params,
            case.profile,
            case.excitation,
            duration=duration,
            rate=rate,
            initial_amplitude=case.initial_amplitude,
        )
    except HoistRigSimError as error:
        return error


def _assert_same_outcomes(cases, duration, rate):
    batched = simulate_batch(cases, duration=duration, rate=rate)
    assert len(batched) == len(cases)
    for index, (case, outcome) in enumerate(zip(cases, batched, strict=True)):
        alone = _alone(case, duration, rate)
        if isinstance(alone, HoistRigSimError):
            assert type(outcome) is type(alone), index
            assert str(outcome) == str(alone), index
            continue
        assert not isinstance(outcome, HoistRigSimError), (index, outcome)
        for name in SIGNALS:
            ours, theirs = getattr(outcome, name), getattr(alone, name)
            assert ours.shape == theirs.shape, (index, name)
            scale = max(float(np.abs(theirs).max()), np.finfo(float).tiny)
            assert float(np.abs(ours - theirs).max()) <= TOLERANCE * scale, (index, name)
        np.testing.assert_array_equal(outcome.t, alone.t)
    return batched


def test_every_batched_case_equals_the_case_run_alone_with_faulted_cases_as_outcomes():
    base = RigParameters()
    down = paper_down(base)
    cases = [
        BatchCase(_params(**{'car.mass': mass}), down, SineExcitation(amplitude=a, frequency=f))
        for mass, a, f in [(10.0, 1e-4, 14.8), (12.0, 2e-4, 9.0), (8.0, 0.0, 3.0)]
    ]
    cases.insert(1, BatchCase(base, down, NoExcitation(), initial_amplitude=1.0))  # refused
    cases.append(BatchCase(base, ConstantLength(2.0), TopJump(at=0.02, height=3.0)))  # diverges
    cases.append(BatchCase(base, down, SineExcitation(amplitude=0.05, frequency=30.0), 1e-3))
    outcomes = _assert_same_outcomes(cases, duration=1.5, rate=1000.0)
    assert isinstance(outcomes[1], ParameterError)
    assert isinstance(outcomes[4], ModelDivergenceError)
    assert 'diverged before t = 0.02 s' in str(outcomes[4])


def test_cases_of_other_mode_counts_and_nonlinearities_are_grouped_and_kept_in_order():
    down = paper_down(RigParameters())
    cases = []
    for modes, nonlinearity in [(4, 'paper'), (8, 'kirchhoff'), (4, 'none'), (8, 'kirchhoff')]:
        for frequency in (6.0, 14.8):
            params = _params(**{'model.modes': modes, 'model.nonlinearity': nonlinearity})
            excitation = SineExcitation(amplitude=3e-4, frequency=frequency)
            cases.append(BatchCase(params, down, excitation, initial_amplitude=1e-3))
    cases.append(BatchCase(_params(**{'model.modes': 6}), down, NoExcitation(), 1e-3))  # alone
    _assert_same_outcomes(cases, duration=1.0, rate=1000.0)


def test_a_rate_below_one_kilohertz_steps_at_most_one_millisecond_as_simulate_does():
    base = RigParameters()
    cases = [
        BatchCase(base, paper_down(base), SineExcitation(amplitude=2e-4, frequency=f), 1e-3)
        for f in (5.0, 11.0, 17.0)
    ]
    _assert_same_outcomes(cases, duration=1.0, rate=300.0)


def test_more_cases_than_one_batch_holds():
    base = RigParameters()
    cases = [
        BatchCase(base, ConstantLength(1.5), SineExcitation(amplitude=1e-4, frequency=f))
        for f in np.linspace(4.0, 30.0, BATCH_WIDTH + 3)
    ]
    _assert_same_outcomes(cases, duration=0.3, rate=1000.0)


@pytest.mark.parametrize(
    'options', [{'duration': 0.0, 'rate': 1000.0}, {'duration': 1.0, 'rate': -1.0}]
)
def test_bad_run_arguments_are_every_case_s_outcome(options):
    base = RigParameters()
    cases = [BatchCase(base, ConstantLength(1.0), NoExcitation())] * 2
    outcomes = simulate_batch(cases, **options)
    assert all(isinstance(outcome, ParameterError) for outcome in outcomes)


def test_no_cases_give_no_outcomes():
    assert simulate_batch([], duration=1.0, rate=1000.0) == []
