"""Limits refused before a run starts: what the machine cannot hold, what the model cannot be.

An offline run holds every sample in memory (inputs, generalised coordinates, outputs), so its
size is known before the first step: `check_run_size` estimates it and refuses a run that would
need more than half of the memory available now, saying how many samples would fit.

The initial rope shape y(x, 0) = A0 sin(pi x / l) has its largest slope pi |A0| / l at the ends;
`check_initial_amplitude` refuses a shape steeper than `MAX_INITIAL_SLOPE`, where the
small-slope string model stops describing a rope (docs/model.md, section 6), and names the
largest amplitude the length allows. The rig simulator, `offline`, `compare` and the model's
`simulate` all check it with this function, so they refuse the same value with the same words.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import cast

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.checks import require_positive
from hoist_rig_sim.model.schema import ParameterSchema, format_number

__all__ = [
    'INITIAL_AMPLITUDE',
    'MAX_INITIAL_SLOPE',
    'RUN_DURATION',
    'SAMPLE_RATE',
    'available_memory',
    'check_initial_amplitude',
    'check_run_size',
    'largest_initial_amplitude',
    'run_memory',
]

#: The rig's tick (s): below 1 kHz an offline sample interval is split into steps of this.
MAX_FIXED_STEP = 1e-3
#: Share of the available memory an offline run may take (the message says 'half').
MEMORY_SHARE = 0.5
#: Bytes held per integration step and mode (q, q', q'' and the outputs' work arrays, doubled
#: for numpy's temporaries) and per step for the inputs (t, l, v, a, e, e', e'' and outputs).
_BYTES_PER_MODE = 2 * 8 * 4
_BYTES_PER_STEP = 2 * 8 * 16
_FALLBACK_MEMORY = 2 * 1024**3

#: An offline run's end time T and sample rate R (offline's --duration and --rate); how many
#: samples fit is `check_run_size`'s to say.
RUN_DURATION = ParameterSchema(
    'duration', 10.0, 'end time T of the run', 0.0, unit='s', exclusive_minimum=True
)
SAMPLE_RATE = ParameterSchema(
    'rate',
    1000.0,
    'sample rate R of the run; below 1 kHz each interval is split into 1 ms steps',
    0.0,
    unit='Hz',
    exclusive_minimum=True,
)
#: Largest slope |y_x| = pi |A0| / l of the initial shape (1). The string model keeps the slope
#: to third order (strain y_x^2 / 2, transverse force P y_x + EA/2 y_x^3); the exact string's
#: next terms, -P y_x^3 / 2 and -3/8 EA y_x^5, are y_x^2 / 2 and 3/4 y_x^2 of the kept ones:
#: 0.5-0.75 % at 0.1, where the dynamic strain y_x^2 / 2 (0.5 %) approaches the elastic limit
#: of a steel wire.
MAX_INITIAL_SLOPE = 0.1
_SLOPE_PHYSICS = (
    'the limit of the small-slope string model (it keeps the slope to third order; the terms '
    'it drops are of relative order slope^2, under 1 % at 0.1, where the dynamic strain '
    "slope^2 / 2 approaches a steel wire's elastic limit)"
)
#: The schema of A0: a number; its bound depends on the length, see check_initial_amplitude.
INITIAL_AMPLITUDE = ParameterSchema(
    'initial_amplitude',
    0.0,
    'A0 of the initial rope shape y(x, 0) = A0 sin(pi x / l), at rest; '
    f'|A0| <= {format_number(MAX_INITIAL_SLOPE)} l / pi (largest initial slope '
    f'{format_number(MAX_INITIAL_SLOPE)}, small-slope string)',
    unit='m',
)


def available_memory() -> int:
    """Bytes of memory available to a new allocation now (MemAvailable), or 2 GiB if unknown."""
    try:
        for line in Path('/proc/meminfo').read_text(encoding='ascii').splitlines():
            if line.startswith('MemAvailable:'):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return _FALLBACK_MEMORY


def run_memory(samples: float, steps_per_sample: int, modes: int) -> float:
    """Estimated peak memory (bytes) of an offline run of `samples` samples."""
    steps = samples * steps_per_sample
    return steps * (_BYTES_PER_STEP + _BYTES_PER_MODE * modes)


def check_run_size(*, duration: float, rate: float, modes: int, memory: int | None = None) -> int:
    """Return the number of samples of a run, or refuse a run too large for this machine.

    Args:
        duration: end time T (s), > 0 (RUN_DURATION).
        rate: sample rate R (Hz), > 0 (SAMPLE_RATE); below 1 kHz each interval is split into
            1 ms steps.
        modes: number n of Galerkin modes.
        memory: bytes available (default: MemAvailable now).

    Raises:
        ParameterError: named 'duration' or 'rate' (whichever is outside the ordinary: a rate
            above 1 kHz is blamed first); the message gives the estimate, the memory available
            and how many samples would fit.
    """
    duration = cast(float, RUN_DURATION.check(duration))
    rate = cast(float, SAMPLE_RATE.check(rate))
    samples = duration * rate + 1.0
    split = max(1, math.ceil(1.0 / (rate * MAX_FIXED_STEP) - 1e-9))
    available = available_memory() if memory is None else memory
    budget = MEMORY_SHARE * available
    needed = run_memory(samples, split, modes)
    if math.isfinite(needed) and needed <= budget:
        if round(duration * rate) < 1:
            raise ParameterError(
                'duration',
                f'duration {format_number(duration)} s at rate {format_number(rate)} Hz holds no '
                'sample after t = 0: give a duration of at least one sample interval '
                f'({format_number(1.0 / rate)} s)',
            )
        return round(duration * rate) + 1
    fit = budget / run_memory(1.0, split, modes)
    name = 'rate' if rate > 1.0 / MAX_FIXED_STEP else 'duration'
    raise ParameterError(
        name,
        f'duration {format_number(duration)} s at rate {format_number(rate)} Hz is '
        f'{_count(samples)} samples and needs about {_bytes(needed)} of memory with {modes} '
        f'modes; {_bytes(budget)} may be used (half of the {_bytes(available)} available): '
        f'at most {_count(fit)} samples fit, so shorten the duration or lower the rate',
    )


def _count(value: float) -> str:
    if not math.isfinite(value):
        return 'infinitely many'
    return f'{value:.3g}' if value >= 1e6 else str(math.floor(value))


def _bytes(value: float) -> str:
    if not math.isfinite(value):
        return 'infinite amounts'
    for unit, size in (('TB', 1e12), ('GB', 1e9), ('MB', 1e6)):
        if value >= size:
            return f'{value / size:.3g} {unit}'
    return f'{value / 1e3:.3g} kB'


def largest_initial_amplitude(length: float) -> float:
    """The largest |A0| (m) accepted on a rope of `length` (m): MAX_INITIAL_SLOPE l / pi."""
    return MAX_INITIAL_SLOPE * require_positive('length', length) / math.pi


def check_initial_amplitude(amplitude: object, length: float) -> float:
    """Return A0 (m) as a float if the initial shape on a rope of `length` (m) is small-sloped.

    Raises:
        ParameterError: named 'initial_amplitude': not a finite number, or a largest slope
            pi |A0| / l above MAX_INITIAL_SLOPE; the message gives the slope, the physics and
            the largest amplitude for this length (rounded down, so that it is accepted).
    """
    value = float(INITIAL_AMPLITUDE.check(amplitude))  # type: ignore[arg-type]
    largest = largest_initial_amplitude(length)
    if abs(value) <= largest:
        return value
    slope = math.pi * abs(value) / length
    raise ParameterError(
        INITIAL_AMPLITUDE.name,
        f'initial_amplitude {format_number(value)} m gives the initial shape a largest slope '
        f'pi |A0| / l = {slope:.4g} at {format_number(length)} m, above '
        f'{format_number(MAX_INITIAL_SLOPE)}, {_SLOPE_PHYSICS}: at {format_number(length)} m '
        f'|initial_amplitude| <= {format_number(_round_down(largest))} m',
    )


def _round_down(value: float) -> float:
    """`value` > 0 rounded down to 4 significant digits (a bound that stays inside)."""
    scale = 10.0 ** (math.floor(math.log10(value)) - 3)
    return float(f'{math.floor(value / scale) * scale:.4g}')
