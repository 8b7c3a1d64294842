"""The accelerometer's statistics, filter, saturation and quantisation against closed forms.

Long seeded samples (200k) make the statistical tolerances several standard errors wide.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from hoist_rig_sim.model import ParameterError
from hoist_rig_sim.plant import (
    STANDARD_GRAVITY,
    Accelerometer,
    AccelerometerParameters,
    specific_force,
)

RATE = 1000.0
N = 200_000
QUIET = {'anti_alias_cutoff': 0.0, 'precision': 0.0, 'measurement_range': 1e3}


def noise_only(**overrides) -> AccelerometerParameters:
    """Noise model alone: no filter, no quantisation, no saturation in reach."""
    options = QUIET | {'noise_density': 0.0} | overrides
    return AccelerometerParameters(**options)


def noiseless(**overrides) -> AccelerometerParameters:
    return AccelerometerParameters(**({'noise_density': 0.0} | overrides))


def at_rest(count: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(count) / RATE
    forces = np.tile([-9.81, 0.0, 0.0], (count, 1))
    return t, forces


def test_white_noise_mean_and_variance_match_the_parameters():
    density = 0.05 / math.sqrt(RATE)
    params = noise_only(noise_density=density, noise_mean=0.01, bias_mean=0.2)
    sensor = Accelerometer(params, seed=11)
    bias = np.array(sensor.bias)
    assert np.allclose(np.abs(bias), 0.2)
    t, forces = at_rest(N)
    error = sensor.measure_block(t, forces) - forces
    standard_error = params.stddev / math.sqrt(N)
    assert params.stddev == pytest.approx(0.05)
    np.testing.assert_array_less(np.abs(error.mean(axis=0) - (bias + 0.01)), 4 * standard_error)
    np.testing.assert_allclose(error.var(axis=0), params.stddev**2, rtol=0.02)


def test_white_noise_psd_level_is_the_density_squared():
    density = 2e-3
    sensor = Accelerometer(noise_only(noise_density=density), seed=5)
    t, forces = at_rest(N)
    error = sensor.measure_block(t, forces)[:, 1]
    _, psd = signal.welch(error, fs=RATE, nperseg=1024, return_onesided=False)
    assert psd.mean() == pytest.approx(density**2, rel=0.03)


def test_gauss_markov_bias_has_gazebos_variance_and_correlation_time():
    sigma_b, tau = 0.02, 0.05
    params = noise_only(dynamic_bias_stddev=sigma_b, dynamic_bias_correlation_time=tau)
    sensor = Accelerometer(params, seed=7)
    t, forces = at_rest(N)
    drift = (sensor.measure_block(t, forces) - forces)[round(10 * tau * RATE) :, 0]
    variance = sigma_b**2 * tau / 2.0
    assert params.dynamic_bias_variance == pytest.approx(variance)
    assert drift.var() == pytest.approx(variance, rel=0.1)
    lag = round(tau * RATE)
    centred = drift - drift.mean()
    autocorrelation = np.mean(centred[:-lag] * centred[lag:]) / centred.var()
    assert autocorrelation == pytest.approx(math.exp(-1.0), abs=0.05)
    assert sensor.bias[0] == pytest.approx(drift[-1], abs=1e-12)


def test_turn_on_bias_sign_is_random_as_in_gazebo():
    params = noise_only(bias_mean=1.0)
    signs = [Accelerometer(params, seed=seed).bias[0] for seed in range(400)]
    assert set(np.abs(signs)) == {1.0}
    assert np.mean(np.array(signs) < 0.0) == pytest.approx(0.5, abs=0.1)


def test_saturation_clamps_at_the_range():
    params = noiseless(precision=0.0)
    sensor = Accelerometer(params, seed=0)
    reading = sensor.measure(0.0, (100.0, -100.0, 3.0))
    full_scale = 8.192 * STANDARD_GRAVITY
    assert reading == (full_scale, -full_scale, pytest.approx(3.0))


def test_quantisation_rounds_to_the_precision_half_away_from_zero():
    sensor = Accelerometer(noise_only(precision=0.01), seed=0)
    inputs = [0.003, 0.006, -0.006, 0.005, -0.005, 0.123]
    readings = [sensor.measure(0.001 * k, (x, 0.0, 0.0))[0] for k, x in enumerate(inputs)]
    assert readings == pytest.approx([0.0, 0.01, -0.01, 0.01, -0.01, 0.12], abs=1e-15)
    default = AccelerometerParameters()
    assert default.precision == pytest.approx(2 * 8.192 * STANDARD_GRAVITY / 2**20)
    noisy = Accelerometer(AccelerometerParameters(), seed=1)
    t, forces = at_rest(1000)
    codes = noisy.measure_block(t, forces) / default.precision
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-6)


def test_quantisation_adds_lsb_squared_over_twelve_to_the_variance():
    stddev = 0.01
    params = noise_only(noise_density=stddev / math.sqrt(RATE), precision=stddev)
    sensor = Accelerometer(params, seed=3)
    t = np.arange(N) / RATE
    forces = np.tile([0.0, 0.3 * stddev, 0.0], (N, 1))
    variance = sensor.measure_block(t, forces).var(axis=0)
    expected = stddev**2 + stddev**2 / 12.0
    assert params.measurement_variance == pytest.approx(expected)
    np.testing.assert_allclose(variance, expected, rtol=0.03)
    covariance = np.array(sensor.linear_acceleration_covariance).reshape(3, 3)
    np.testing.assert_array_equal(covariance, np.diag([expected] * 3))


def test_same_seed_repeats_the_stream_and_another_seed_does_not():
    params = AccelerometerParameters(dynamic_bias_stddev=0.01, dynamic_bias_correlation_time=1.0)
    t, forces = at_rest(2000)
    first = Accelerometer(params, seed=42).measure_block(t, forces)
    again = Accelerometer(params, seed=42)
    np.testing.assert_array_equal(again.measure_block(t, forces), first)
    again.reset()
    np.testing.assert_array_equal(again.measure_block(t, forces), first)
    other = Accelerometer(params, seed=43).measure_block(t, forces)
    assert np.mean(other != first) > 0.99


def test_block_and_sample_by_sample_give_the_same_stream():
    params = AccelerometerParameters(
        bias_mean=0.05, dynamic_bias_stddev=0.01, dynamic_bias_correlation_time=0.2
    )
    count = 5000  # longer than one chunk of pre-drawn normals
    t = np.arange(count) / RATE
    forces = np.column_stack([-9.81 + np.sin(t), np.sin(2 * np.pi * 30 * t), np.zeros(count)])
    block = Accelerometer(params, seed=9)
    mixed = np.vstack([block.measure_block(t[:1234], forces[:1234]), np.zeros((0, 3))])
    mixed = np.vstack([mixed, block.measure_block(t[1234:], forces[1234:])])
    single = Accelerometer(params, seed=9)
    one_by_one = np.array([single.measure(float(t[k]), forces[k]) for k in range(count)])
    np.testing.assert_allclose(mixed, one_by_one, rtol=0, atol=1e-12)
    assert single.bias == pytest.approx(block.bias, abs=1e-15)


def digital_butterworth_gain(frequency: float, cutoff: float, rate: float) -> float:
    """|H| of a bilinear-prewarped 2nd-order Butterworth low-pass."""
    ratio = math.tan(math.pi * frequency / rate) / math.tan(math.pi * cutoff / rate)
    return 1.0 / math.sqrt(1.0 + ratio**4)


@pytest.mark.parametrize('frequency', [50.0, 250.0, 400.0])
def test_anti_alias_filter_attenuates_as_the_butterworth_response(frequency):
    params = noiseless(precision=0.0)
    sensor = Accelerometer(params, seed=0)
    count = 4000
    t = np.arange(count) / RATE
    w = 2 * np.pi * frequency
    forces = np.column_stack([np.zeros(count), np.sin(w * t), np.zeros(count)])
    y = sensor.measure_block(t, forces)[:, 1]
    window = slice(count // 2, None)
    basis = np.column_stack([np.sin(w * t[window]), np.cos(w * t[window])])
    (sin_part, cos_part), *_ = np.linalg.lstsq(basis, y[window], rcond=None)
    gain = math.hypot(sin_part, cos_part)
    expected = digital_butterworth_gain(frequency, params.anti_alias_cutoff, RATE)
    assert gain == pytest.approx(expected, rel=0.01)
    b, a = signal.butter(2, params.anti_alias_cutoff, fs=RATE)
    _, response = signal.freqz(b, a, worN=[frequency], fs=RATE)
    assert gain == pytest.approx(abs(response[0]), rel=0.01)
    assert math.atan2(cos_part, sin_part) == pytest.approx(np.angle(response[0]), abs=0.01)
    if frequency > params.anti_alias_cutoff:
        analog = 1.0 / math.sqrt(1.0 + (frequency / params.anti_alias_cutoff) ** 4)
        assert gain < analog  # the bilinear map steepens the roll-off towards Nyquist


def test_sensor_at_rest_reads_minus_g_on_x():
    assert specific_force(axial_acceleration=0.0, transverse_acceleration=0.0, gravity=9.81) == (
        -9.81,
        0.0,
        0.0,
    )
    free_fall = specific_force(axial_acceleration=9.81, transverse_acceleration=0.2, gravity=9.81)
    assert free_fall == (0.0, 0.2, 0.0)
    f_x, f_y, _ = specific_force(
        axial_acceleration=0.0, transverse_acceleration=0.0, gravity=9.81, slope=0.01
    )
    angle = math.atan(0.01)
    assert (f_x, f_y) == pytest.approx((-9.81 * math.cos(angle), 9.81 * math.sin(angle)))
    params = noiseless()
    reading = Accelerometer(params, seed=0).measure(0.0, (-9.81, 0.0, 0.0))
    assert reading[0] == pytest.approx(-9.81, abs=params.precision / 2)
    assert reading[1:] == (0.0, 0.0)


def test_gazebo_numbers_carry_over():
    params = AccelerometerParameters.from_gazebo(
        rate=400.0, stddev=0.02, bias_mean=0.1, dynamic_bias_stddev=0.004, precision=0.001
    )
    assert params.noise_density == pytest.approx(0.02 / math.sqrt(400.0))
    assert params.stddev == pytest.approx(0.02)
    assert (params.bias_mean, params.precision) == (0.1, 0.001)
    assert params.anti_alias_cutoff == 0.0  # Gazebo filters nothing
    assert not params.dynamic_bias_enabled  # gz needs a correlation time as well


@pytest.mark.parametrize(
    ('field', 'value'),
    [
        ('rate', 0.0),
        ('anti_alias_cutoff', 500.0),
        ('noise_density', -1.0),
        ('bias_mean', math.nan),
        ('dynamic_bias_correlation_time', -1.0),
        ('measurement_range', 0.0),
        ('precision', 1e6),
    ],
)
def test_parameters_are_validated_by_name(field, value):
    with pytest.raises(ParameterError) as caught:
        AccelerometerParameters(**{field: value})
    assert caught.value.name == f'accelerometer.{field}'


def test_bad_samples_are_refused_by_name():
    sensor = Accelerometer(AccelerometerParameters(), seed=0)
    with pytest.raises(ParameterError) as caught:
        sensor.measure(0.0, (math.nan, 0.0, 0.0))
    assert caught.value.name == 'true_specific_force'
    with pytest.raises(ParameterError) as caught:
        sensor.measure(0.0, (1.0, 2.0))
    assert caught.value.name == 'true_specific_force'
    sensor.measure(1.0, (0.0, 0.0, 0.0))
    with pytest.raises(ParameterError) as caught:
        sensor.measure(0.5, (0.0, 0.0, 0.0))
    assert caught.value.name == 't'


def test_flat_parameters_round_trip():
    params = AccelerometerParameters()
    flat = params.to_flat()
    assert flat['accelerometer.rate'] == RATE
    assert set(flat) == set(AccelerometerParameters.descriptions())
    assert params.with_overrides({'accelerometer.rate': 2000.0}).rate == 2000.0
