"""The signal generator's waveforms w(t) (m), closed forms of time, ROS-free.

Every waveform is a pure function of the time t (s) since its start: the same t gives the same
value, whatever the output rate or the order of the calls, so a generator answering lockstep
messages is deterministic. With amplitude A (m, the peak deviation from the offset), frequency
f (Hz), phase phi (rad) and offset o (m), theta(t) = 2 pi f t + phi:

- sine: o + A sin(theta) (`hoist_rig_sim.model.excitation.SineExcitation`).
- square: o + A for frac(theta / 2 pi) < 1/2, else o - A.
- triangle: o + A (1 - 4 |frac(theta / 2 pi + 1/4) - 1/2|), in phase with the sine.
- chirp_linear: o + A sin(phi + 2 pi (f0 t + (f1 - f0) t^2 / 2T)) for 0 <= t <= T, the
  instantaneous frequency f0 + (f1 - f0) t / T; f1 after T (phase continuous), f0 before 0.
- chirp_log: o + A sin(phi + 2 pi f0 T (k^(t/T) - 1) / ln k), k = f1 / f0, the instantaneous
  frequency f0 k^(t/T) (exponential sweep); f1 after T.
- burst: n cycles of the sine every period T_b: o + A sin(2 pi f tau + phi) for
  tau = t mod T_b < n / f, else o.
- noise: band-limited white noise, a random-phase multisine: lines of equal amplitude at
  k df, k = 1 .. floor(B / df), df = 1 / noise period, phases drawn from `seed`; the power
  spectrum is flat from df to the band edge B and zero above, the values are close to Gaussian,
  the signal repeats after the noise period, and it is scaled so that its peak is A (the RMS is
  A / crest factor, `Noise.rms`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.checks import require_real, set_field
from hoist_rig_sim.model.excitation import SineExcitation
from hoist_rig_sim.model.schema import ParameterSchema, format_number

__all__ = [
    'MAX_OUTPUT_RATE',
    'OUTPUT_RATE',
    'WAVEFORMS',
    'WAVEFORM_SCHEMAS',
    'Burst',
    'Chirp',
    'Noise',
    'Off',
    'Sine',
    'Square',
    'Triangle',
    'Waveform',
    'WaveformSettings',
    'check_below_nyquist',
    'make_waveform',
]

FloatArray = NDArray[np.float64]
WAVEFORMS = ('none', 'sine', 'square', 'triangle', 'chirp_linear', 'chirp_log', 'burst', 'noise')
TWO_PI = 2.0 * math.pi
# The noise peak is found on a grid this many times finer than the band edge's period.
_NOISE_OVERSAMPLING = 32
MAX_NOISE_LINES = 20_000
#: The highest output rate (Hz) of the generator; half of it bounds every frequency.
MAX_OUTPUT_RATE = 10_000.0
_NYQUIST_NOTE = f'half the highest publish_rate, {MAX_OUTPUT_RATE:g} Hz'

#: The generator's output rate (`publish_rate`): every frequency stays at or below its half.
OUTPUT_RATE = ParameterSchema(
    'publish_rate',
    1000.0,
    'output rate; in lockstep set it to 1 / lockstep.period',
    1.0,
    MAX_OUTPUT_RATE,
    unit='Hz',
)


def _frequency(name: str, default: float, description: str, **options: object) -> ParameterSchema:
    return ParameterSchema(
        name,
        default,
        description,
        0.0,
        MAX_OUTPUT_RATE / 2.0,
        unit='Hz',
        limit_note=_NYQUIST_NOTE,
        **options,  # type: ignore[arg-type]
    )


def _time(name: str, default: float, description: str) -> ParameterSchema:
    return ParameterSchema(name, default, description, 0.0, unit='s', exclusive_minimum=True)


#: One schema per waveform parameter (the generator's ROS names): type, unit, range, default.
#: What depends on other parameters (the stroke, the output rate in use, a burst that fits its
#: period, the noise's line count) is checked by `make_waveform`.
WAVEFORM_SCHEMAS: tuple[ParameterSchema, ...] = (
    ParameterSchema(
        'waveform',
        'sine',
        'output waveform; none publishes 0 m',
        choices=WAVEFORMS,
        renamed=(('off', 'none'),),  # YAML reads off as false
    ),
    ParameterSchema(
        'amplitude',
        5e-4,
        'peak A (paper: 5e-4); A + |offset| <= exciter.stroke_limit',
        0.0,
        unit='m',
    ),
    _frequency('frequency', 0.5, 'f (paper: 0.5); chirp start f0; burst sine'),
    ParameterSchema('phase', 0.0, 'phase phi of sine, square, triangle, chirp, burst', unit='rad'),
    ParameterSchema('offset', 0.0, 'offset o', unit='m'),
    _frequency('chirp.end_frequency', 20.0, 'chirp end f1'),
    _time('chirp.sweep_time', 10.0, 'chirp sweep time T, f1 after it'),
    ParameterSchema('burst.cycles', 5, 'burst: sine cycles n per burst', 1),
    _time('burst.period', 2.0, 'burst: a burst starts every T_b'),
    _frequency('noise.bandwidth', 20.0, 'noise: band edge B', exclusive_minimum=True),
    ParameterSchema('noise.seed', 0, 'noise: seed of the phases', 0),
    _time('noise.period', 100.0, 'noise: repeats after this; lines 1 / period apart'),
)
_SCHEMAS = {schema.name: schema for schema in WAVEFORM_SCHEMAS}


def _default(name: str) -> Any:
    return _SCHEMAS[name].default


class Waveform(Protocol):
    """A waveform w(t) (m)."""

    @property
    def max_frequency(self) -> float:
        """Highest (fundamental) frequency it produces (Hz): the chirp's end, the band edge."""
        ...

    def value(self, t: float) -> float:
        """W at time t (s) since the start."""
        ...

    def values(self, t: ArrayLike) -> FloatArray:
        """Vectorised value: w at the times t (s)."""
        ...


def _times(t: ArrayLike) -> FloatArray:
    times = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(times)):
        raise ParameterError('t', 'times must be finite')
    return times


@dataclass(frozen=True)
class Off:
    """w = 0."""

    max_frequency: float = 0.0

    def value(self, t: float) -> float:
        """Zero at every time t (s)."""
        return 0.0

    def values(self, t: ArrayLike) -> FloatArray:
        """Zeros shaped like t."""
        return np.zeros(np.shape(t))


@dataclass(frozen=True)
class _Periodic:
    amplitude: float
    frequency: float
    phase: float = 0.0
    offset: float = 0.0

    @property
    def max_frequency(self) -> float:
        return self.frequency

    def _cycles(self, t: FloatArray) -> FloatArray:
        """Theta / 2 pi."""
        return self.frequency * t + self.phase / TWO_PI

    def value(self, t: float) -> float:
        return float(self.values(np.array([t]))[0])

    def values(self, t: ArrayLike) -> FloatArray:  # pragma: no cover - each subclass has one
        raise NotImplementedError


@dataclass(frozen=True)
class Sine(_Periodic):
    """o + A sin(2 pi f t + phi): the model's `SineExcitation`, shifted and offset."""

    def value(self, t: float) -> float:
        """W at time t (s)."""
        if self.frequency == 0.0:
            return self.offset + self.amplitude * math.sin(self.phase)
        shift = self.phase / (TWO_PI * self.frequency)
        sine = SineExcitation(amplitude=self.amplitude, frequency=self.frequency)
        return self.offset + sine.sample(t + shift).displacement

    def values(self, t: ArrayLike) -> FloatArray:
        """W at the times t (s)."""
        times = _times(t)
        if self.frequency == 0.0:
            return np.full(times.shape, self.offset + self.amplitude * math.sin(self.phase))
        shift = self.phase / (TWO_PI * self.frequency)
        sine = SineExcitation(amplitude=self.amplitude, frequency=self.frequency)
        return self.offset + sine.sample_many(times + shift)[0]


@dataclass(frozen=True)
class Square(_Periodic):
    """o + A in the first half of each cycle (where the sine is positive), o - A in the second."""

    def values(self, t: ArrayLike) -> FloatArray:
        """W at the times t (s)."""
        fraction = np.mod(self._cycles(_times(t)), 1.0)
        return self.offset + np.where(fraction < 0.5, self.amplitude, -self.amplitude)


@dataclass(frozen=True)
class Triangle(_Periodic):
    """o + A (1 - 4 |frac(theta / 2 pi + 1/4) - 1/2|): zero and rising where the sine is."""

    def values(self, t: ArrayLike) -> FloatArray:
        """W at the times t (s)."""
        fraction = np.mod(self._cycles(_times(t)) + 0.25, 1.0)
        return self.offset + self.amplitude * (1.0 - 4.0 * np.abs(fraction - 0.5))


@dataclass(frozen=True)
class Chirp:
    """A sine sweeping from f0 to f1 over T, linearly or exponentially (`logarithmic`)."""

    amplitude: float
    start_frequency: float
    end_frequency: float
    sweep_time: float
    phase: float = 0.0
    offset: float = 0.0
    logarithmic: bool = False

    @property
    def max_frequency(self) -> float:
        """The higher of f0 and f1 (Hz)."""
        return max(self.start_frequency, self.end_frequency)

    def instantaneous_frequency(self, t: ArrayLike) -> FloatArray:
        """D theta / dt / 2 pi (Hz) at the times t (s)."""
        tau = np.clip(_times(t), 0.0, self.sweep_time) / self.sweep_time
        f0, f1 = self.start_frequency, self.end_frequency
        if self.logarithmic:
            return f0 * (f1 / f0) ** tau
        return f0 + (f1 - f0) * tau

    def cycles(self, t: ArrayLike) -> FloatArray:
        """(theta - phi) / 2 pi at the times t (s): the integral of the frequency."""
        times = _times(t)
        f0, f1, sweep = self.start_frequency, self.end_frequency, self.sweep_time
        tau = np.clip(times, 0.0, sweep)
        if self.logarithmic and f1 != f0:
            ratio = f1 / f0
            swept = f0 * sweep * (ratio ** (tau / sweep) - 1.0) / math.log(ratio)
            total = f0 * sweep * (ratio - 1.0) / math.log(ratio)
        else:
            swept = f0 * tau + (f1 - f0) * tau**2 / (2.0 * sweep)
            total = (f0 + f1) * sweep / 2.0
        before = np.minimum(times, 0.0) * f0
        after = np.maximum(times - sweep, 0.0) * f1
        return np.where(times > sweep, total + after, swept + before)

    def value(self, t: float) -> float:
        """W at time t (s)."""
        return float(self.values(np.array([t]))[0])

    def values(self, t: ArrayLike) -> FloatArray:
        """W at the times t (s)."""
        return self.offset + self.amplitude * np.sin(TWO_PI * self.cycles(t) + self.phase)


@dataclass(frozen=True)
class Burst:
    """`cycles` cycles of the sine at f, starting every `period` s; the offset in between."""

    amplitude: float
    frequency: float
    cycles: int
    period: float
    phase: float = 0.0
    offset: float = 0.0

    @property
    def max_frequency(self) -> float:
        """The sine's frequency (Hz)."""
        return self.frequency

    @property
    def on_time(self) -> float:
        """Length of one burst n / f (s)."""
        return self.cycles / self.frequency

    def value(self, t: float) -> float:
        """W at time t (s)."""
        return float(self.values(np.array([t]))[0])

    def values(self, t: ArrayLike) -> FloatArray:
        """W at the times t (s)."""
        times = _times(t)
        tau = np.mod(times, self.period)
        on = (times >= 0.0) & (tau < self.on_time)
        sine = np.sin(TWO_PI * self.frequency * tau + self.phase)
        return self.offset + np.where(on, self.amplitude * sine, 0.0)


class Noise:
    """Band-limited white noise: a seeded random-phase multisine with its peak at `amplitude`."""

    def __init__(
        self,
        amplitude: float,
        bandwidth: float,
        *,
        seed: int = 0,
        period: float = 100.0,
        offset: float = 0.0,
    ) -> None:
        """Draw the phases.

        Args:
            amplitude: peak |w - offset| (m).
            bandwidth: band edge B (Hz).
            seed: seed of the phases (numpy's default generator).
            period: the noise repeats after this (s); its line spacing is 1 / period.
            offset: o (m).
        """
        lines = math.floor(bandwidth * period + 1e-9)
        if lines < 1:
            raise ParameterError(
                'noise.bandwidth',
                f'noise.bandwidth x noise.period must be >= 1 (one spectral line), got '
                f'{bandwidth!r} Hz x {period!r} s',
            )
        if lines > MAX_NOISE_LINES:
            raise ParameterError(
                'noise.period',
                f'noise.bandwidth x noise.period gives {lines} spectral lines, more than '
                f'{MAX_NOISE_LINES}: lower either',
            )
        self.amplitude = amplitude
        self.bandwidth = bandwidth
        self.period = period
        self.offset = offset
        self.seed = seed
        self._frequencies = np.arange(1, lines + 1) / period
        self._phases = np.random.default_rng(seed).uniform(0.0, TWO_PI, lines)
        # Peak of the unit-amplitude sum over one period, on a fine grid (inverse FFT); the
        # grid misses a peak by at most 1 - cos(pi / oversampling), allowed for.
        grid = 1 << math.ceil(math.log2(2 * _NOISE_OVERSAMPLING * lines))
        spectrum = np.zeros(grid // 2 + 1, dtype=complex)
        spectrum[1 : lines + 1] = np.exp(1j * (self._phases - math.pi / 2.0))
        raw = np.fft.irfft(spectrum, grid) * grid / 2.0
        peak = float(np.max(np.abs(raw))) / math.cos(math.pi / _NOISE_OVERSAMPLING)
        self._scale = amplitude / peak if amplitude else 0.0
        self.rms = self._scale * math.sqrt(lines / 2.0)

    @property
    def max_frequency(self) -> float:
        """The band edge B (Hz)."""
        return self.bandwidth

    @property
    def line_frequencies(self) -> FloatArray:
        """The frequencies of the multisine's lines (Hz)."""
        return self._frequencies.copy()

    def value(self, t: float) -> float:
        """W at time t (s)."""
        time = require_real('t', t)
        phases = TWO_PI * self._frequencies * math.fmod(time, self.period) + self._phases
        return self.offset + self._scale * float(np.sum(np.sin(phases)))

    def values(self, t: ArrayLike) -> FloatArray:
        """W at the times t (s), in chunks to bound the memory."""
        times = np.fmod(_times(t), self.period)
        flat = times.reshape(-1)
        out = np.empty(flat.shape)
        chunk = max(1, 2_000_000 // len(self._frequencies))
        for start in range(0, flat.size, chunk):
            block = flat[start : start + chunk, None]
            phases = TWO_PI * self._frequencies[None, :] * block + self._phases[None, :]
            out[start : start + chunk] = np.sin(phases).sum(axis=1)
        return self.offset + self._scale * out.reshape(times.shape)


@dataclass(frozen=True, kw_only=True)
class WaveformSettings:
    """What the generator's parameters say about the waveform (ROS names in brackets).

    Attributes:
        waveform: one of WAVEFORMS (`waveform`).
        amplitude: peak deviation from the offset A (m) (`amplitude`).
        frequency: f (Hz); the chirp's start f0 (`frequency`).
        phase: phi (rad) (`phase`).
        offset: o (m) (`offset`).
        chirp_end_frequency: f1 (Hz) (`chirp.end_frequency`).
        chirp_sweep_time: T (s) (`chirp.sweep_time`).
        burst_cycles: n (`burst.cycles`).
        burst_period: T_b (s) (`burst.period`).
        noise_bandwidth: band edge B (Hz) (`noise.bandwidth`).
        noise_seed: seed (`noise.seed`).
        noise_period: repetition period (s) (`noise.period`).
    """

    waveform: str = _default('waveform')
    amplitude: float = _default('amplitude')
    frequency: float = _default('frequency')
    phase: float = _default('phase')
    offset: float = _default('offset')
    chirp_end_frequency: float = _default('chirp.end_frequency')
    chirp_sweep_time: float = _default('chirp.sweep_time')
    burst_cycles: int = _default('burst.cycles')
    burst_period: float = _default('burst.period')
    noise_bandwidth: float = _default('noise.bandwidth')
    noise_seed: int = _default('noise.seed')
    noise_period: float = _default('noise.period')

    def __post_init__(self) -> None:
        """Check (and convert) every field by its schema (WAVEFORM_SCHEMAS), naming it."""
        for attribute in self.__dataclass_fields__:
            schema = _SCHEMAS[_ros_name(attribute)]
            set_field(self, attribute, schema.check(getattr(self, attribute)))


def _ros_name(attribute: str) -> str:
    """The parameter name of a WaveformSettings field: chirp_end_frequency -> chirp.end_..."""
    if attribute.startswith(('chirp_', 'burst_', 'noise_')):
        return attribute.replace('_', '.', 1)
    return attribute


def _positive(name: str, value: float, waveform: str) -> None:
    if not value > 0.0:
        raise ParameterError(
            name, f'{name} must be > 0 Hz for {waveform}, got {format_number(value)}'
        )


def check_below_nyquist(name: str, waveform: str, top: float, output_rate: float) -> None:
    """Refuse a frequency `top` (Hz) of `waveform` above half the output rate (Hz).

    The one Nyquist refusal of the generator and of `offline` (whose output rate is --rate):
    `sine reaches 600 Hz, above half the output rate (1000 Hz / 2 = 500 Hz)`.

    Raises:
        ParameterError: named `name`.
    """
    nyquist = output_rate / 2.0
    if top > nyquist:
        reaches = 'ends at' if waveform.startswith('chirp') else 'reaches'
        raise ParameterError(
            name,
            f'{waveform} {reaches} {format_number(top)} Hz, above half the output rate '
            f'({format_number(output_rate)} Hz / 2 = {format_number(nyquist)} Hz)',
        )


def make_waveform(
    settings: WaveformSettings, *, stroke_limit: float, output_rate: float
) -> Waveform:
    """The waveform of `settings`, checked against the exciter and the output rate.

    Args:
        settings: the waveform's parameters.
        stroke_limit: the exciter's hard stop +/- (m): |offset| + amplitude must stay within.
        output_rate: samples per second of the output (Hz): every frequency must stay at or
            below half of it.

    Raises:
        ParameterError: naming the parameter, with the reason (beyond the stroke, above half
            the output rate, a zero frequency of chirp_log or burst, a burst longer than its
            period, too few or too many noise lines); each value by itself has passed its
            schema in WaveformSettings.
    """
    s = settings  # each value passed its schema (WaveformSettings)
    if s.waveform == 'none':
        return Off()
    amplitude, offset, phase, frequency = s.amplitude, s.offset, s.phase, s.frequency
    if amplitude + abs(offset) > stroke_limit:
        raise ParameterError(
            'amplitude',
            f'amplitude + |offset| = {amplitude + abs(offset):g} m is beyond the exciter stroke '
            f'exciter.stroke_limit = {stroke_limit:g} m',
        )

    def below_nyquist(name: str, top: float) -> None:
        check_below_nyquist(name, s.waveform, top, output_rate)

    waveform: Waveform
    if s.waveform in ('sine', 'square', 'triangle'):
        below_nyquist('frequency', frequency)
        cls = {'sine': Sine, 'square': Square, 'triangle': Triangle}[s.waveform]
        waveform = cls(amplitude, frequency, phase, offset)
    elif s.waveform in ('chirp_linear', 'chirp_log'):
        logarithmic = s.waveform == 'chirp_log'
        end, sweep = s.chirp_end_frequency, s.chirp_sweep_time
        if logarithmic:
            _positive('frequency', frequency, s.waveform)
            _positive('chirp.end_frequency', end, s.waveform)
        below_nyquist('chirp.end_frequency', end)
        below_nyquist('frequency', frequency)
        waveform = Chirp(amplitude, frequency, end, sweep, phase, offset, logarithmic)
    elif s.waveform == 'burst':
        period, cycles = s.burst_period, s.burst_cycles
        _positive('frequency', frequency, s.waveform)
        below_nyquist('frequency', frequency)
        if cycles / frequency > period:
            raise ParameterError(
                'burst.period',
                f'{cycles} cycles at {frequency:g} Hz last {cycles / frequency:g} s, longer than '
                f'burst.period = {period:g} s',
            )
        waveform = Burst(amplitude, frequency, cycles, period, phase, offset)
    else:
        bandwidth = s.noise_bandwidth
        below_nyquist('noise.bandwidth', bandwidth)
        waveform = Noise(
            amplitude, bandwidth, seed=s.noise_seed, period=s.noise_period, offset=offset
        )
    return waveform
