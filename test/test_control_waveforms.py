"""Every waveform of the signal generator against its closed form, and the checks of settings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from hoist_rig_sim.control.waveforms import (
    Burst,
    Chirp,
    Noise,
    Sine,
    Square,
    Triangle,
    WaveformSettings,
    make_waveform,
)
from hoist_rig_sim.errors import ParameterError

A, F, PHI, OFFSET = 1e-3, 3.0, 0.7, 2e-4
STROKE = 5e-3
RATE = 1000.0
T = np.arange(0.0, 4.0, 1.0 / RATE)
THETA = 2 * np.pi * F * T + PHI


def build(**settings: object) -> object:
    return make_waveform(
        WaveformSettings(**settings),  # type: ignore[arg-type]
        stroke_limit=STROKE,
        output_rate=RATE,
    )


def test_sine_is_offset_plus_a_sin_theta() -> None:
    sine = Sine(A, F, PHI, OFFSET)
    np.testing.assert_allclose(sine.values(T), OFFSET + A * np.sin(THETA), atol=1e-15)
    assert sine.value(0.123) == pytest.approx(OFFSET + A * math.sin(2 * math.pi * F * 0.123 + PHI))


def test_square_takes_the_sign_of_the_sine() -> None:
    values = Square(A, F, PHI, OFFSET).values(T)
    assert set(np.round((values - OFFSET) / A, 12)) == {-1.0, 1.0}
    clear = np.abs(np.sin(THETA)) > 1e-9
    np.testing.assert_array_equal(values[clear] - OFFSET, A * np.sign(np.sin(THETA[clear])))


def test_triangle_is_the_arcsine_of_the_sine() -> None:
    values = Triangle(A, F, PHI, OFFSET).values(T)
    np.testing.assert_allclose(
        values, OFFSET + A * 2 / np.pi * np.arcsin(np.sin(THETA)), atol=1e-12
    )


def instantaneous_frequency(values: np.ndarray, rate: float) -> np.ndarray:
    """From the analytic signal (Hilbert transform): the frequency the samples show (Hz)."""
    phase = np.unwrap(np.angle(signal.hilbert(values)))
    return np.gradient(phase) * rate / (2 * np.pi)


@pytest.mark.parametrize('logarithmic', [False, True])
def test_chirp_instantaneous_frequency_is_the_closed_form(logarithmic: bool) -> None:
    f0, f1, sweep = 2.0, 40.0, 8.0
    chirp = Chirp(A, f0, f1, sweep, PHI, 0.0, logarithmic)
    t = np.arange(0.0, 10.0, 1.0 / RATE)
    tau = np.clip(t, 0.0, sweep)
    expected = f0 * (f1 / f0) ** (tau / sweep) if logarithmic else f0 + (f1 - f0) * tau / sweep
    np.testing.assert_allclose(chirp.instantaneous_frequency(t), expected, rtol=1e-12)
    # The samples themselves sweep that way (away from the ends of the Hilbert transform).
    measured = instantaneous_frequency(chirp.values(t), RATE)
    inner = (t > 1.0) & (t < 9.0) & (np.abs(t - sweep) > 0.5)  # Hilbert rings at the knee
    np.testing.assert_allclose(measured[inner], expected[inner], rtol=0.03)
    # The phase is the integral of the frequency: continuous, and f1 after the sweep.
    cycles = chirp.cycles(t)
    np.testing.assert_allclose(
        np.diff(cycles) * RATE, (expected[1:] + expected[:-1]) / 2, rtol=1e-3
    )
    np.testing.assert_allclose(chirp.values(t), A * np.sin(2 * np.pi * cycles + PHI), atol=1e-15)


def test_burst_is_n_cycles_every_period() -> None:
    cycles, frequency, period = 3, 10.0, 0.8
    burst = Burst(A, frequency, cycles, period, 0.0, OFFSET)
    t = np.arange(0.0, 4.0, 1.0 / 10000.0)
    values = burst.values(t) - OFFSET
    tau = np.mod(t, period)
    on = tau < cycles / frequency
    np.testing.assert_allclose(values[on], A * np.sin(2 * np.pi * frequency * tau[on]), atol=1e-15)
    assert np.all(values[~on] == 0.0)
    # Each burst: n positive half-waves, starting at k T_b.
    starts = np.flatnonzero(np.diff(on.astype(int)) == 1) + 1
    np.testing.assert_allclose(t[starts], period * np.arange(1, 5), atol=1e-4)
    upward_zero_crossings = np.sum((values[:-1] <= 0.0) & (values[1:] > 0.0))
    assert upward_zero_crossings == 5 * cycles


def test_noise_spectrum_is_flat_within_3_db_to_its_band_edge_and_empty_above() -> None:
    band, rate = 20.0, 200.0
    noise = Noise(A, band, seed=7, period=20.0)
    t = np.arange(0.0, 200.0, 1.0 / rate)
    values = noise.values(t)
    frequencies, psd = signal.welch(values, fs=rate, nperseg=1024)
    in_band = (frequencies >= 1.0) & (frequencies <= band - 1.0)
    level = np.median(psd[in_band])
    assert np.all(np.abs(10 * np.log10(psd[in_band] / level)) <= 3.0)
    above = frequencies >= band + 2.0
    assert np.all(psd[above] < level * 1e-3)
    # White within the band: the integral of the PSD is the variance.
    assert np.sum(psd) * (frequencies[1] - frequencies[0]) == pytest.approx(
        np.var(values), rel=0.05
    )
    assert np.std(values) == pytest.approx(noise.rms, rel=0.02)


def test_noise_peak_is_the_amplitude_and_the_values_look_gaussian() -> None:
    noise = Noise(A, 20.0, seed=3, period=20.0)
    t = np.arange(0.0, 20.0, 1.0 / 2000.0)  # one whole period, finely
    values = noise.values(t)
    assert np.max(np.abs(values)) <= A
    assert np.max(np.abs(values)) >= 0.97 * A
    kurtosis = np.mean(values**4) / np.mean(values**2) ** 2
    assert kurtosis == pytest.approx(3.0, abs=0.3)


def test_noise_is_reproducible_from_its_seed_and_differs_between_seeds() -> None:
    t = np.linspace(0.0, 3.0, 301)
    first = Noise(A, 20.0, seed=11, period=10.0).values(t)
    np.testing.assert_array_equal(first, Noise(A, 20.0, seed=11, period=10.0).values(t))
    assert not np.allclose(first, Noise(A, 20.0, seed=12, period=10.0).values(t))
    one = Noise(A, 20.0, seed=11, period=10.0)
    assert [one.value(x) for x in t[:20]] == pytest.approx(list(first[:20]), abs=1e-15)


def test_the_waveform_settings_build_each_waveform() -> None:
    assert isinstance(build(waveform='sine', amplitude=A, frequency=F), Sine)
    assert isinstance(build(waveform='square', amplitude=A, frequency=F), Square)
    assert isinstance(build(waveform='triangle', amplitude=A, frequency=F), Triangle)
    chirp = build(waveform='chirp_log', amplitude=A, frequency=1.0, chirp_end_frequency=50.0)
    assert isinstance(chirp, Chirp) and chirp.logarithmic
    assert isinstance(build(waveform='burst', amplitude=A, frequency=F), Burst)
    assert isinstance(build(waveform='noise', amplitude=A, noise_period=10.0), Noise)
    assert build(waveform='none').value(1.0) == 0.0


@pytest.mark.parametrize(
    ('settings', 'name', 'reason'),
    [
        (
            {'amplitude': 4e-3, 'offset': 2e-3},
            'amplitude',
            r'beyond the exciter stroke exciter\.stroke_limit = 0\.005 m',
        ),
        (
            {'waveform': 'chirp_linear', 'frequency': 1.0, 'chirp_end_frequency': 600.0},
            'chirp.end_frequency',
            r'chirp_linear ends at 600 Hz, above half the output rate \(1000 Hz / 2 = 500 Hz\)',
        ),
        ({'waveform': 'sine', 'frequency': 501.0}, 'frequency', 'above half the output rate'),
        ({'waveform': 'noise', 'noise_bandwidth': 800.0}, 'noise.bandwidth', 'above half'),
        (
            {'waveform': 'chirp_linear', 'chirp_sweep_time': -1.0},
            'chirp.sweep_time',
            'must be > 0',
        ),
        ({'waveform': 'chirp_log', 'frequency': 0.0}, 'frequency', 'must be > 0'),
        ({'waveform': 'burst', 'burst_period': -2.0}, 'burst.period', 'must be > 0'),
        (
            {'waveform': 'burst', 'burst_cycles': 10, 'frequency': 2.0, 'burst_period': 1.0},
            'burst.period',
            'longer than',
        ),
        ({'amplitude': -1e-3}, 'amplitude', 'must be >= 0'),
        ({'waveform': 'sawtooth'}, 'waveform', 'must be one of'),
    ],
)
def test_settings_beyond_the_exciter_or_the_output_rate_are_refused_with_the_reason(
    settings: dict[str, object], name: str, reason: str
) -> None:
    with pytest.raises(ParameterError, match=reason) as refused:
        build(**settings)
    assert refused.value.name == name
