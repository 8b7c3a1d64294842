"""The shaker against the closed forms of a second-order system; stroke stop; ideal mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hoist_rig_sim.model import ParameterError
from hoist_rig_sim.plant import ExcitationState, Exciter, ExciterParameters

AMPLITUDE = 1e-3  # m, well inside the default 5 mm stroke


def transfer_function(frequency: float, params: ExciterParameters) -> complex:
    """H(j w) = w_n^2 / (w_n^2 - w^2 + 2 j zeta w_n w)."""
    wn, w = params.angular_frequency, 2 * math.pi * frequency
    return wn**2 / (wn**2 - w**2 + 2j * params.damping_ratio * wn * w)


def sine_response(params: ExciterParameters, frequency: float, dt: float) -> complex:
    """Steady-state complex gain of the simulated shaker, fitted over whole periods."""
    exciter = Exciter(params)
    periods = math.ceil(0.2 * frequency) + 5
    settle = 10.0 / (params.damping_ratio * params.angular_frequency)
    duration = settle + periods / frequency
    t = dt * np.arange(1, round(duration / dt) + 1)
    x = np.array(
        [exciter.step(dt, AMPLITUDE * math.sin(2 * math.pi * frequency * tk))[0] for tk in t]
    )
    window = t > t[-1] - periods / frequency
    w = 2 * math.pi * frequency
    basis = np.column_stack([np.sin(w * t[window]), np.cos(w * t[window])])
    (sin_part, cos_part), *_ = np.linalg.lstsq(basis, x[window] / AMPLITUDE, rcond=None)
    return complex(sin_part, cos_part)  # x = |H| sin(w t + phase)


@pytest.mark.parametrize('damping', [0.7, 0.2])
@pytest.mark.parametrize('frequency', [0.5, 10.0, 50.0, 120.0])
def test_frequency_response_matches_the_transfer_function(frequency, damping):
    params = ExciterParameters(damping_ratio=damping)
    measured = sine_response(params, frequency, dt=1e-4)
    expected = transfer_function(frequency, params)
    assert abs(measured) == pytest.approx(abs(expected), rel=0.01)
    assert math.atan2(measured.imag, measured.real) == pytest.approx(
        math.atan2(expected.imag, expected.real), abs=0.01
    )


@pytest.mark.parametrize('damping', [0.2, 0.5])
def test_step_response_overshoot_and_peak_time(damping):
    params = ExciterParameters(damping_ratio=damping, input_hold='zero')
    exciter = Exciter(params)
    dt = 1e-5
    x = np.array([exciter.step(dt, AMPLITUDE).displacement for _ in range(6000)]) / AMPLITUDE
    overshoot = math.exp(-damping * math.pi / math.sqrt(1 - damping**2))
    assert x.max() - 1.0 == pytest.approx(overshoot, rel=1e-3)
    damped = params.angular_frequency * math.sqrt(1 - damping**2)
    assert dt * (np.argmax(x) + 1) == pytest.approx(math.pi / damped, abs=dt)


def test_zero_hold_samples_the_exact_step_response():
    params = ExciterParameters(damping_ratio=0.3, input_hold='zero')
    exciter = Exciter(params)
    dt = 1e-3
    t = dt * np.arange(1, 61)
    x = np.array([exciter.step(dt, 1.0e-3).displacement for _ in t]) / 1e-3
    zeta, wn = 0.3, params.angular_frequency
    wd = wn * math.sqrt(1 - zeta**2)
    exact = 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    np.testing.assert_allclose(x, exact, atol=1e-12)


def test_acceleration_is_the_derivative_of_velocity():
    exciter = Exciter(ExciterParameters())
    dt = 1e-4
    states = [
        exciter.step(dt, AMPLITUDE * math.sin(2 * math.pi * 7.0 * k * dt)) for k in range(3000)
    ]
    velocity = np.array([s.velocity for s in states])
    acceleration = np.array([s.acceleration for s in states])
    displacement = np.array([s.displacement for s in states])
    np.testing.assert_allclose(
        np.gradient(velocity, dt)[1:-1], acceleration[1:-1], atol=1e-3 * np.abs(acceleration).max()
    )
    np.testing.assert_allclose(
        np.gradient(displacement, dt)[1:-1], velocity[1:-1], atol=1e-3 * np.abs(velocity).max()
    )


@pytest.mark.parametrize('dt', [0.5, 10.0])
def test_stable_and_exact_for_steps_far_beyond_the_natural_period(dt):
    exciter = Exciter(ExciterParameters(damping_ratio=0.05))
    rng = np.random.default_rng(3)
    for command in rng.uniform(-4e-3, 4e-3, 200):
        state = exciter.step(dt, float(command))
        assert abs(state.displacement) <= 5e-3
    for _ in range(3):
        state = exciter.step(dt, 2e-3)
    assert state.displacement == pytest.approx(2e-3, abs=1e-12)
    assert state.velocity == pytest.approx(0.0, abs=1e-9)


def test_stroke_limit_is_a_hard_stop():
    params = ExciterParameters()
    exciter = Exciter(params)
    states = [exciter.step(1e-4, 2 * params.stroke_limit) for _ in range(2000)]
    displacement = np.array([s.displacement for s in states])
    assert displacement.max() == params.stroke_limit
    pinned = states[-1]
    assert pinned == ExcitationState(params.stroke_limit, 0.0, 0.0, True)
    assert exciter.stroke_limit_hits > 0
    # The command ramps back over a step (linear hold): the stop releases within two steps.
    released = [exciter.step(1e-4, 0.0) for _ in range(2)][-1]
    assert released.displacement < params.stroke_limit and not released.at_stroke_limit
    assert released.velocity < 0.0


def test_ideal_mode_passes_the_command_and_its_derivatives_through():
    exciter = Exciter(ExciterParameters(ideal=True))
    state = exciter.step(1e-3, 5e-4, command_velocity=1.5e-3, command_acceleration=-4.9e-3)
    assert state == ExcitationState(5e-4, 1.5e-3, -4.9e-3, False)
    with pytest.raises(ParameterError) as caught:
        exciter.step(1e-3, 5e-4, command_velocity=0.0)
    assert caught.value.name == 'command_acceleration'
    clipped = exciter.step(1e-3, -1.0, command_velocity=2.0, command_acceleration=3.0)
    assert clipped == ExcitationState(-5e-3, 0.0, 0.0, True)


@pytest.mark.parametrize(
    ('arguments', 'name'),
    [((0.0, 1e-3), 'dt'), ((-1e-3, 1e-3), 'dt'), ((1e-3, math.nan), 'command')],
)
def test_bad_inputs_name_the_input(arguments, name):
    exciter = Exciter(ExciterParameters())
    with pytest.raises(ParameterError) as caught:
        exciter.step(*arguments)
    assert caught.value.name == name
    assert exciter.state == ExcitationState(0.0, 0.0, 0.0, False)


@pytest.mark.parametrize(
    ('field', 'value'),
    [
        ('natural_frequency', 0.0),
        ('damping_ratio', -0.1),
        ('stroke_limit', math.nan),
        ('ideal', 1),
        ('input_hold', 'cubic'),
    ],
)
def test_parameters_are_validated_by_name(field, value):
    with pytest.raises(ParameterError) as caught:
        ExciterParameters(**{field: value})
    assert caught.value.name == f'exciter.{field}'


def test_reset_and_flat_parameters():
    params = ExciterParameters().with_overrides({'exciter.natural_frequency': 80.0})
    assert params.to_flat()['exciter.natural_frequency'] == 80.0
    assert set(params.to_flat()) == set(ExciterParameters.descriptions())
    exciter = Exciter(params)
    exciter.step(1e-3, 1e-3)
    exciter.reset(displacement=2e-4)
    assert exciter.state == ExcitationState(2e-4, 0.0, 0.0, False)
    assert exciter.step(1e-3, 2e-4).displacement == pytest.approx(2e-4, abs=1e-15)
    with pytest.raises(ParameterError):
        exciter.reset(displacement=1.0)
