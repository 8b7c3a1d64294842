"""The ideal exciter's derivative estimator: a critically damped state-variable filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hoist_rig_sim.model import ParameterError
from hoist_rig_sim.rig import CommandDerivativeEstimator

RATE = 1000.0


def estimates(cutoff: float, commands: np.ndarray) -> np.ndarray:
    estimator = CommandDerivativeEstimator(cutoff)
    return np.array([estimator.update(1.0 / RATE, float(u)) for u in commands])


def test_a_parabola_gives_its_exact_derivatives_once_the_transient_has_decayed() -> None:
    t = np.arange(1, 3001) / RATE
    c1, c2 = 2e-3, 5e-3
    result = estimates(20.0, c1 * t + c2 * t**2)
    # the filter's lag on a parabola is constant: u' - 2 c2 * (2 / w_c) at steady state
    lag = 2.0 / (2.0 * math.pi * 20.0)
    assert result[-1, 0] == pytest.approx(c1 + 2.0 * c2 * (t[-1] - lag), rel=1e-4)
    # the input is linear between samples: at the samples u'' is low by about (w_c dt)^2 / 12
    assert result[-1, 1] == pytest.approx(2.0 * c2, rel=2e-3)


@pytest.mark.parametrize('cutoff', [5.0, 20.0])
def test_a_sine_gives_the_second_order_gain_and_lag(cutoff: float) -> None:
    f, amplitude = 2.0, 5e-4
    t = np.arange(1, 8001) / RATE
    result = estimates(cutoff, amplitude * np.sin(2.0 * math.pi * f * t))
    ratio = f / cutoff
    gain = 1.0 / (1.0 + ratio**2)
    lag = 2.0 * math.atan(ratio)
    w = 2.0 * math.pi * f
    tail = t > 4.0  # the transient (time constant 1/w_c) is long gone
    expected_velocity = gain * amplitude * w * np.cos(w * t - lag)
    expected_acceleration = -gain * amplitude * w**2 * np.sin(w * t - lag)
    # the input is linear between samples: within (w dt)^2 of the continuous response
    np.testing.assert_allclose(result[tail, 0], expected_velocity[tail], atol=2e-3 * amplitude * w)
    np.testing.assert_allclose(
        result[tail, 1], expected_acceleration[tail], atol=2e-3 * amplitude * w**2
    )


def test_reset_puts_the_filter_at_rest_at_the_command() -> None:
    estimator = CommandDerivativeEstimator(20.0)
    for k in range(100):
        estimator.update(1e-3, 1e-3 * k)
    estimator.reset(2e-3)
    assert estimator.update(1e-3, 2e-3) == (pytest.approx(0.0, abs=1e-15),) * 2


@pytest.mark.parametrize('cutoff', [0.0, -1.0, math.nan, True])
def test_a_cutoff_that_is_not_positive_is_refused(cutoff: float) -> None:
    with pytest.raises(ParameterError) as error:
        CommandDerivativeEstimator(cutoff)
    assert error.value.name == 'ideal_exciter.derivative_cutoff'
