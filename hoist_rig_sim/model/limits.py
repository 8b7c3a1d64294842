"""Limits that protect the machine: a run that cannot fit is refused before it starts.

An offline run holds every sample in memory (inputs, generalised coordinates, outputs), so its
size is known before the first step: `check_run_size` estimates it and refuses a run that would
need more than half of the memory available now, saying how many samples would fit.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import cast

from hoist_rig_sim.model.errors import ParameterError
from hoist_rig_sim.model.schema import ParameterSchema, format_number

__all__ = ['RUN_DURATION', 'SAMPLE_RATE', 'available_memory', 'check_run_size', 'run_memory']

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
