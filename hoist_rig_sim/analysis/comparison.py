"""Figures of merit of one transverse acceleration signal against a reference, on one time grid.

`compare_signals` takes the recorded signal (the bag's IMU linear_acceleration.y), the
reference (the model's accelerometer output, or a second run aligned in time) and the motion
(l, v, a) on the same samples, and returns:

- `rms_error` (m/s^2) = RMS(recorded - reference) and `normalised_rms_error` = that / RMS of
  the recorded signal (0 for identical signals; about 1.4 for two unrelated ones of equal power);
- per phase of the motion (accelerating, cruising, decelerating, at rest): duration, RMS error,
  peaks of both and their difference, and the largest and mean difference of their envelopes
  (running maximum of |signal| over ENVELOPE_WINDOW_S);
- the spectrogram of both, with the model's first natural frequencies f_i(l(t)) beside it, and
  how far the strongest line of each moves apart;
- the resonance passages: the times where f_1(l(t)) crosses the excitation frequency, with the
  time and size of the largest envelope of each signal in the next PASSAGE_WINDOW_S;
- the vibration energy (Eq. 17) of both where known: start, end, peak.

Every array result (for plots) is in `Comparison`; `Comparison.figures()` is the JSON.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.analysis.runs import envelope

__all__ = ['PHASES', 'Comparison', 'EnergyCurve', 'compare_signals', 'phase_of']

FloatArray = NDArray[np.float64]
Phase = Literal['accelerating', 'cruising', 'decelerating', 'at_rest']
PHASES: tuple[Phase, ...] = ('accelerating', 'cruising', 'decelerating', 'at_rest')
REST_SPEED = 1e-3  # m/s: below it (and below REST_ACCELERATION) the car is at rest
REST_ACCELERATION = 1e-2  # m/s^2: below it (and above REST_SPEED) the car cruises
ENVELOPE_WINDOW_S = 0.25  # s, about 1.5 periods of the lowest first frequency (6 Hz)
PASSAGE_WINDOW_S = 2.0  # s after a crossing in which the amplitude peak is looked for
SPECTROGRAM_SEGMENT_S = 1.0  # s per spectrogram segment (1 Hz resolution), 75 % overlap


@dataclass
class EnergyCurve:
    """A vibration energy record: time (s, on the comparison's grid) and energy (J)."""

    label: str
    t: FloatArray
    energy: FloatArray


@dataclass
class Comparison:
    """Everything computed; `figures()` gives the JSON-ready summary.

    Attributes:
        t: time of each compared sample (s).
        recorded: the recorded signal (m/s^2).
        reference: the reference signal (m/s^2).
        length, speed, acceleration: the motion l (m), v (m/s), a (m/s^2) at the samples.
        phase: index into PHASES per sample.
        natural_frequencies: f_1 .. f_m (Hz) per sample (samples x m).
        excitation_frequency: of the exciter command (Hz), None without excitation.
        labels: names of the recorded and the reference signal.
        energy: energy curves (recorded, reference) where known.
        spectrogram: (f (Hz), segment times (s), power of recorded, power of reference).
        envelopes: running maxima of |recorded| and |reference| over ENVELOPE_WINDOW_S (m/s^2).
    """

    t: FloatArray
    recorded: FloatArray
    reference: FloatArray
    length: FloatArray
    speed: FloatArray
    acceleration: FloatArray
    phase: NDArray[np.int8]
    natural_frequencies: FloatArray
    excitation_frequency: float | None
    labels: tuple[str, str]
    energy: list[EnergyCurve] = field(default_factory=list)
    spectrogram: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None
    envelopes: tuple[FloatArray, FloatArray] | None = None
    _figures: dict[str, object] = field(default_factory=dict)

    def figures(self) -> dict[str, object]:
        """The figures of merit, JSON-ready (floats, lists, dicts)."""
        return self._figures

    @property
    def error(self) -> FloatArray:
        """The error, recorded - reference (m/s^2)."""
        return self.recorded - self.reference


def phase_of(speed: FloatArray, acceleration: FloatArray) -> NDArray[np.int8]:
    """Index into PHASES per sample, from v (m/s) and a (m/s^2)."""
    resting = (np.abs(speed) < REST_SPEED) & (np.abs(acceleration) < REST_ACCELERATION)
    steady = np.abs(acceleration) < REST_ACCELERATION
    # speeding up when a has the sign of v, or leaves rest (|v| tiny) with a push
    direction = np.where(np.abs(speed) >= REST_SPEED, np.sign(speed), np.sign(acceleration))
    speeding_up = acceleration * direction > 0
    phase = np.where(speeding_up, 0, 2).astype(np.int8)
    phase[steady] = 1
    phase[resting] = 3
    return phase


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else 0.0


def _ratio(numerator: float, denominator: float) -> float:
    if denominator > 0.0:
        return numerator / denominator
    return 0.0 if numerator == 0.0 else float('inf')


def compare_signals(
    t: FloatArray,
    recorded: FloatArray,
    reference: FloatArray,
    *,
    length: FloatArray,
    speed: FloatArray,
    acceleration: FloatArray,
    natural_frequencies: FloatArray,
    excitation_frequency: float | None,
    labels: tuple[str, str] = ('recorded', 'model'),
    energy: list[EnergyCurve] | None = None,
) -> Comparison:
    """Compare `recorded` with `reference` (m/s^2), both sampled at the times t (s).

    Args:
        t: sample times (s), increasing, uniformly spaced where no sample is missing.
        recorded: the bag's transverse acceleration (m/s^2).
        reference: the model's (or the other run's) at the same times (m/s^2).
        length, speed, acceleration: the motion at the same times (m, m/s, m/s^2).
        natural_frequencies: f_1 .. f_m (Hz) at the same times (samples x m).
        excitation_frequency: the exciter's frequency (Hz), None if it did not run.
        labels: names of the two signals in plots and JSON.
        energy: vibration energy curves (J) of the signals' runs, where recorded.
    """
    error = recorded - reference
    phase = phase_of(speed, acceleration)
    comparison = Comparison(
        t=t,
        recorded=recorded,
        reference=reference,
        length=length,
        speed=speed,
        acceleration=acceleration,
        phase=phase,
        natural_frequencies=natural_frequencies,
        excitation_frequency=excitation_frequency,
        labels=labels,
        energy=list(energy or []),
    )
    rms_error = _rms(error)
    signal_rms = _rms(recorded)
    envelope_recorded = envelope(t, recorded, ENVELOPE_WINDOW_S)
    envelope_reference = envelope(t, reference, ENVELOPE_WINDOW_S)
    comparison.envelopes = (envelope_recorded, envelope_reference)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    phases: dict[str, object] = {}
    for index, name in enumerate(PHASES):
        inside = phase == index
        if not np.any(inside):
            phases[name] = {'samples': 0, 'duration_s': 0.0}
            continue
        a, b = recorded[inside], reference[inside]
        difference = np.abs(envelope_recorded[inside] - envelope_reference[inside])
        peak_a, peak_b = float(np.max(np.abs(a))), float(np.max(np.abs(b)))
        phases[name] = {
            'samples': int(np.count_nonzero(inside)),
            'duration_s': float(np.count_nonzero(inside) * dt),
            'rms_error': _rms(a - b),
            'normalised_rms_error': _ratio(_rms(a - b), _rms(a)),
            f'peak_{labels[0]}': peak_a,
            f'peak_{labels[1]}': peak_b,
            'peak_difference': peak_a - peak_b,
            'envelope_difference_max': float(np.max(difference)),
            'envelope_difference_mean': float(np.mean(difference)),
        }
    comparison.spectrogram = _spectrograms(recorded, reference, dt)
    comparison._figures = {
        'rms_error': rms_error,
        'normalised_rms_error': _ratio(rms_error, signal_rms),
        'signal_rms': signal_rms,
        'reference_rms': _rms(reference),
        'max_abs_error': float(np.max(np.abs(error))) if len(error) else 0.0,
        'samples': len(t),
        'duration_s': float(t[-1] - t[0]) if len(t) else 0.0,
        'signals': {'recorded': labels[0], 'reference': labels[1]},
        'phases': phases,
        'excitation_frequency_hz': excitation_frequency,
        'resonance_passages': _passages(comparison, envelope_recorded, envelope_reference),
        'spectrogram': _spectrogram_figures(comparison),
        'energy': _energy(comparison.energy),
        'natural_frequencies_hz': {
            f'f_{i + 1}': [
                float(natural_frequencies[:, i].min()),
                float(natural_frequencies[:, i].max()),
            ]
            for i in range(natural_frequencies.shape[1])
        },
    }
    return comparison


def _passages(
    comparison: Comparison, envelope_recorded: FloatArray, envelope_reference: FloatArray
) -> list[dict[str, float]]:
    """Crossings of f_1(l(t)) with the excitation frequency while the car moves."""
    frequency = comparison.excitation_frequency
    if frequency is None or not len(comparison.t):
        return []
    t = comparison.t
    detuning = comparison.natural_frequencies[:, 0] - frequency
    above = detuning > 0.0
    sign_change = np.flatnonzero(above[1:] != above[:-1])  # a zero counts once
    passages = []
    for k in sign_change:
        # linear interpolation of the crossing between samples k and k + 1
        d0, d1 = detuning[k], detuning[k + 1]
        share = d0 / (d0 - d1) if d0 != d1 else 0.0
        time = float(t[k] + share * (t[k + 1] - t[k]))
        after = (t >= time) & (t <= time + PASSAGE_WINDOW_S)
        passage = {
            'time_s': time,
            'length_m': float(np.interp(time, t, comparison.length)),
            'speed_m_s': float(np.interp(time, t, comparison.speed)),
            'frequency_hz': frequency,
        }
        for label, values in zip(
            comparison.labels, (envelope_recorded, envelope_reference), strict=True
        ):
            peak = int(np.argmax(np.where(after, values, -np.inf)))
            passage[f'{label}_peak_time_s'] = float(t[peak])
            passage[f'{label}_peak_envelope'] = float(values[peak])
        passages.append(passage)
    return passages


def _spectrograms(
    recorded: FloatArray, reference: FloatArray, dt: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None:
    if dt <= 0.0:
        return None
    from scipy.signal import spectrogram

    rate = 1.0 / dt
    segment = round(SPECTROGRAM_SEGMENT_S * rate)
    if len(recorded) < segment:
        segment = max(16, len(recorded) // 4)
    if len(recorded) < segment:
        return None
    overlap = 3 * segment // 4
    f, times, power_recorded = spectrogram(recorded, rate, nperseg=segment, noverlap=overlap)
    _, _, power_reference = spectrogram(reference, rate, nperseg=segment, noverlap=overlap)
    return f, times, power_recorded, power_reference


def _spectrogram_figures(comparison: Comparison) -> dict[str, object]:
    if comparison.spectrogram is None:
        return {}
    f, times, power_recorded, power_reference = comparison.spectrogram
    usable = f >= 1.0  # leave out the mean and the motion's own slow acceleration
    if not np.any(usable) or not len(times):
        return {}
    line_recorded = f[usable][np.argmax(power_recorded[usable], axis=0)]
    line_reference = f[usable][np.argmax(power_reference[usable], axis=0)]
    first = np.interp(times + comparison.t[0], comparison.t, comparison.natural_frequencies[:, 0])
    return {
        'segment_s': SPECTROGRAM_SEGMENT_S,
        'resolution_hz': float(f[1] - f[0]) if len(f) > 1 else 0.0,
        'segments': len(times),
        'strongest_line_rms_difference_hz': _rms(line_recorded - line_reference),
        'strongest_line_rms_distance_to_f1_hz': {
            comparison.labels[0]: _rms(line_recorded - first),
            comparison.labels[1]: _rms(line_reference - first),
        },
    }


def _energy(curves: list[EnergyCurve]) -> dict[str, object]:
    figures: dict[str, object] = {
        curve.label: _energy_figures(curve) for curve in curves if len(curve.t)
    }
    if len(curves) == 2 and all(len(curve.t) > 1 for curve in curves):
        first, second = curves
        inside = (first.t >= second.t[0]) & (first.t <= second.t[-1])
        if np.any(inside):
            other = np.interp(first.t[inside], second.t, second.energy)
            figures['rms_difference_j'] = _rms(first.energy[inside] - other)
            figures['normalised_rms_difference'] = _ratio(
                figures['rms_difference_j'],  # type: ignore[arg-type]
                _rms(first.energy[inside]),
            )
    return figures


def _energy_figures(curve: EnergyCurve) -> dict[str, float]:
    return {
        'start_j': float(curve.energy[0]),
        'end_j': float(curve.energy[-1]),
        'peak_j': float(np.max(curve.energy)),
        'peak_time_s': float(curve.t[int(np.argmax(curve.energy))]),
    }
