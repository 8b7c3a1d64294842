"""Offline runs: sampling, fixed stepper against the reference, outputs, CSV, errors."""

from __future__ import annotations

import csv
import dataclasses
import io

import numpy as np
import pytest

from hoist_rig_sim.model import (
    CSV_COLUMNS,
    ConstantLength,
    ModelDivergenceError,
    NoExcitation,
    ParameterError,
    RigParameters,
    RopeInputs,
    RopeModel,
    SCurveProfile,
    SineExcitation,
    paper_down,
    paper_up,
    simulate,
)
from hoist_rig_sim.model.simulate import _texts_of_runs


def _params(modes: int, nonlinearity: str = 'none') -> RigParameters:
    return RigParameters.from_flat(
        {'rope.youngs_modulus': 1.0e11, 'model.modes': modes, 'model.nonlinearity': nonlinearity}
    )


def _relative(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_samples_at_the_rate_carry_the_prescribed_inputs():
    params = _params(4)
    profile = paper_down(params)
    excitation = SineExcitation()
    result = simulate(params, profile, excitation, duration=1.0, rate=500.0)
    assert result.t.size == 501
    assert result.t[-1] == pytest.approx(1.0, abs=1e-15)
    length, speed, accel, _ = profile.sample_many(result.t)
    np.testing.assert_array_equal(result.l, length)
    np.testing.assert_array_equal(result.v, speed)
    np.testing.assert_array_equal(result.a, accel)
    np.testing.assert_array_equal(result.e, excitation.sample_many(result.t)[0])
    assert result.q.shape == (501, 4)
    assert result.method == 'fixed'
    # the top moves: the sensor moves with the rope's h part and the excited modes
    assert np.abs(result.y_sensor).max() > 0.1 * 5e-4 * 0.5 / 0.8


def test_low_rates_keep_the_rigs_1_ms_step():
    params = _params(6)
    profile = paper_down(params)
    runs = {
        rate: simulate(
            params, profile, SineExcitation(), duration=2.0, rate=rate, initial_amplitude=1e-3
        )
        for rate in (100.0, 1000.0)
    }
    assert runs[100.0].t.size == 201
    np.testing.assert_array_equal(runs[100.0].q, runs[1000.0].q[::10])
    np.testing.assert_array_equal(runs[100.0].accel_sensor, runs[1000.0].accel_sensor[::10])


def test_a_rope_at_rest_without_excitation_stays_straight():
    params = _params(4, 'paper')
    result = simulate(params, paper_down(params), NoExcitation(), duration=2.0, rate=100.0)
    assert not np.any(result.q)
    assert not np.any(result.accel_sensor)
    assert not np.any(result.energy)


@pytest.mark.parametrize(
    ('nonlinearity', 'amplitude', 'direction'),
    [
        ('none', 1e-3, 'down'),
        ('kirchhoff', 1e-3, 'up'),
        ('paper', 2e-4, 'down'),
    ],
)
def test_fixed_stepper_agrees_with_the_reference_path(nonlinearity, amplitude, direction):
    params = _params(4, nonlinearity)
    profile = paper_down(params) if direction == 'down' else paper_up(params)
    runs = {
        method: simulate(
            params,
            profile,
            NoExcitation(),
            duration=3.0,
            rate=1000.0,
            initial_amplitude=amplitude,
            method=method,
        )
        for method in ('fixed', 'reference')
    }
    fixed, reference = runs['fixed'], runs['reference']
    assert reference.method == 'reference'
    assert _relative(fixed.y_sensor, reference.y_sensor) < 1e-4
    assert _relative(fixed.accel_sensor, reference.accel_sensor) < 1e-3
    assert _relative(fixed.energy, reference.energy) < 1e-4


@pytest.mark.parametrize('integrator', ['dop853', 'rk4'])
def test_forced_run_agrees_with_the_reference_path(integrator):
    params = _params(6)
    profile = SCurveProfile(0.8, 4.8, 0.55, 0.4, 2.0)
    runs = {
        method: simulate(
            params,
            profile,
            SineExcitation(),
            duration=2.5,
            rate=1000.0,
            method=method,
            integrator=integrator,
        )
        for method in ('fixed', 'reference')
    }
    assert _relative(runs['fixed'].y_sensor, runs['reference'].y_sensor) < 1e-4
    assert _relative(runs['fixed'].accel_sensor, runs['reference'].accel_sensor) < 1e-3


def test_simulate_fixed_is_step_called_sample_after_sample():
    params = _params(5, 'paper')
    profile = paper_up(params)
    excitation = SineExcitation(amplitude=2e-4, frequency=3.0)
    rate, samples = 1000.0, 400
    result = simulate(
        params, profile, excitation, duration=samples / rate, rate=rate, initial_amplitude=1e-4
    )
    model = RopeModel(params)
    state = model.initial_state(length=4.8, amplitude=1e-4)
    times = np.arange(samples + 1) / rate
    length, speed, accel, jerk = profile.sample_many(times)
    e, e_dot, e_ddot = excitation.sample_many(times)
    inputs = [
        RopeInputs(
            length=length[k],
            speed=speed[k],
            acceleration=accel[k],
            jerk=jerk[k],
            excitation=e[k],
            excitation_velocity=e_dot[k],
            excitation_acceleration=e_ddot[k],
        )
        for k in range(samples + 1)
    ]
    for k in range(samples):
        state = model.step(state, 1 / rate, inputs[k], inputs[k + 1])
    np.testing.assert_array_equal(state.q, result.q[-1])
    np.testing.assert_array_equal(state.q_dot, result.q_dot[-1])
    x_sensor = model.sensor_position(length[-1])
    assert model.material_acceleration(state, inputs[-1], x_sensor) == pytest.approx(
        result.accel_sensor[-1], rel=1e-12
    )
    assert model.energy(state, inputs[-1]) == pytest.approx(result.energy[-1], rel=1e-12)
    assert model.top_tension_change(state, inputs[-1]) == pytest.approx(
        result.tension[-1], rel=1e-12
    )


def test_sensor_acceleration_is_the_second_derivative_of_the_sensor_displacement():
    # the sensor sits a fixed distance above the car: it moves with the rope at speed v, so its
    # transverse acceleration is d^2/dt^2 of its displacement
    params = _params(6)
    rate = 4000.0
    result = simulate(
        params,
        paper_down(params),
        SineExcitation(amplitude=5e-4, frequency=2.0),
        duration=2.0,
        rate=rate,
        initial_amplitude=5e-4,
    )
    y = result.y_sensor
    second = (-y[:-4] + 16 * y[1:-3] - 30 * y[2:-2] + 16 * y[3:-1] - y[4:]) / (12 / rate**2)
    assert _relative(second, result.accel_sensor[2:-2]) < 1e-3


def test_csv_has_the_contract_columns_and_round_trips(tmp_path):
    params = _params(4)
    result = simulate(
        params, paper_down(params), SineExcitation(), duration=0.5, rate=200.0,
        initial_amplitude=1e-3,
    )  # fmt: skip
    path = tmp_path / 'run.csv'
    result.to_csv(path)
    header = path.read_text().splitlines()[0]
    assert header == 't,l,v,a,e,y_sensor,accel_sensor,energy'
    assert tuple(header.split(',')) == CSV_COLUMNS
    table = np.loadtxt(path, delimiter=',', skiprows=1)
    assert table.shape == (101, 8)
    for k, name in enumerate(CSV_COLUMNS):
        np.testing.assert_allclose(table[:, k], getattr(result, name), rtol=1e-11, atol=1e-300)


def test_csv_text_is_the_csv_modules_with_12_digits_for_repeated_and_signed_zeros(tmp_path):
    result = simulate(
        _params(4), ConstantLength(1.0), NoExcitation(), duration=0.05, rate=1000.0,
        initial_amplitude=1e-3,
    )  # fmt: skip
    count = result.t.size
    # runs of repeated values (formatted once per run), -0.0 beside 0.0, and a column of
    # distinct values, each written as the csv module writes '%.12g' texts
    signed = np.where(np.arange(count) % 20 < 10, 0.0, -0.0)
    signed[-3:] = [1.0 / 3.0, 1.0 / 3.0, 2e-300]
    result = dataclasses.replace(result, v=signed, e=np.full(count, -1.25e-7))
    assert _texts_of_runs(result.v) is not None and _texts_of_runs(result.t) is None
    path = tmp_path / 'run.csv'
    result.to_csv(path)
    expected = io.StringIO(newline='')
    writer = csv.writer(expected)
    writer.writerow(CSV_COLUMNS)
    columns = [getattr(result, name) for name in CSV_COLUMNS]
    writer.writerows([[f'{value:.12g}' for value in row] for row in zip(*columns, strict=True)])
    assert path.read_bytes() == expected.getvalue().encode()
    assert b',-0,' in path.read_bytes() and b',0,' in path.read_bytes()


@pytest.mark.parametrize(
    ('options', 'name'),
    [
        ({'duration': 0.0}, 'duration'),
        ({'duration': float('nan')}, 'duration'),
        ({'rate': -1.0}, 'rate'),
        ({'method': 'rk45'}, 'method'),
        ({'initial_amplitude': float('nan')}, 'initial_amplitude'),
        ({'max_step': 0.0}, 'max_step'),
    ],
)
def test_bad_arguments_raise_parameter_error_naming_them(options, name):
    arguments = {'duration': 1.0, 'rate': 100.0, **options}
    with pytest.raises(ParameterError) as caught:
        simulate(_params(4), ConstantLength(1.0), NoExcitation(), **arguments)
    assert caught.value.name == name


def test_profile_outside_the_travel_limits_is_refused():
    with pytest.raises(ParameterError) as caught:
        simulate(_params(4), ConstantLength(5.0), NoExcitation(), duration=1.0, rate=100.0)
    assert caught.value.name == 'profile.length'


def test_divergence_raises_with_the_time(monkeypatch):
    # defeat the sub-step rule (one Runge-Kutta step per 1 ms at n = 64, omega_n h ~ 15): the
    # scheme goes unstable, and the compiled loop must stop and report instead of returning NaN
    monkeypatch.setattr(RopeModel, '_factors', property(lambda self: (50.0, 50.0, 50.0)))
    with pytest.raises(ModelDivergenceError, match=r'diverged before t = '):
        simulate(
            _params(64),
            ConstantLength(0.8),
            NoExcitation(),
            duration=1.0,
            rate=1000.0,
            initial_amplitude=1e-3,
        )


def test_initial_shape_beyond_small_slopes_is_refused():
    with pytest.raises(ParameterError) as caught:
        simulate(
            _params(4),
            ConstantLength(0.8),
            NoExcitation(),
            duration=1.0,
            rate=100.0,
            initial_amplitude=0.5,  # mean-square slope above 1: outside the string model
        )
    assert caught.value.name == 'initial_amplitude'
