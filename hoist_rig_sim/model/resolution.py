"""How many Galerkin modes a run sampled at a rate holds accurately.

A mode whose natural frequency lies above the Nyquist frequency R / 2 of the output cannot be
represented in the sampled sensor signal: what it carries folds back (aliases) onto lower
frequencies. The simulator's inputs also change at every sample (speed and excitation commands
held or interpolated per sample), so their per-sample kinks force the modes near R and above.
Measured in issue 15 with an independent solver on the node's own recorded inputs (lockstep,
ideal accelerometer, a resonance passage 1.0 -> 2.5 m at 14.8 Hz, R = 1 kHz): 16 modes agree to
4.1e-5 of the peak acceleration (the 16th mode at 474 Hz at 1.0 m), 36 modes only to 3e-3 and
48-64 modes to 5e-3 (their top modes at 1.07-1.9 kHz).

The rule: the top mode n must stay below R / 2 at the shortest rope length the rig can reach,
``travel.min_length``, where every frequency is highest. Its frequency is bounded by the taut
string's under the largest tension (at the top, (m + rho l) g):

    f_n(l) <= n / (2 l) sqrt((m + rho l) g / rho)

(the linear, v = 0 frequencies of Eq. 26-30 lie below it: the tension falls to m g at the car).
At the paper's Table 1 (m = 15 kg, rho = 0.042 kg/m, l_min = 0.8 m) and R = 1 kHz that allows
13 modes.

R is the rate at which the model's inputs are sampled: the simulator's accelerometer.rate (it
steps once per sample, the commands held over the step), and for `offline` and the studies the
fixed stepper's rate, --rate split into steps of at most 1 ms (`model.limits.MAX_FIXED_STEP`):
a CSV at 50 Hz still steps the model at 1 kHz and is refused only what a 1 kHz run is.
"""

from __future__ import annotations

import math

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.limits import MAX_FIXED_STEP
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.schema import format_number

__all__ = [
    'check_modes_resolved',
    'fixed_step_rate',
    'highest_resolved_mode',
    'mode_frequency_bound',
]


def fixed_step_rate(rate: float) -> float:
    """The steps per second (Hz) of an offline run sampled at `rate`: 1 ms steps at least."""
    return rate * max(1, math.ceil(1.0 / (rate * MAX_FIXED_STEP) - 1e-9))


def mode_frequency_bound(params: RigParameters, length: float, mode: int) -> float:
    """An upper bound (Hz) of the natural frequency of `mode` (1, 2, ...) at `length` (m)."""
    rho = params.rope.linear_density
    tension = (params.car.mass + rho * length) * params.gravity
    return mode / (2.0 * length) * math.sqrt(tension / rho)


def highest_resolved_mode(params: RigParameters, rate: float) -> int:
    """The largest mode count whose top mode stays below rate / 2 at travel.min_length (>= 0)."""
    first = mode_frequency_bound(params, params.travel.min_length, 1)
    return math.floor(0.5 * rate / first)


def check_modes_resolved(params: RigParameters, rate: float, *, rate_name: str = 'rate') -> None:
    """Refuse a model.modes whose top mode the output sampled at `rate` (Hz) cannot hold.

    Args:
        params: the rig; its model.modes, rope, car, gravity and travel.min_length.
        rate: the rate R (Hz) at which the model's inputs are sampled.
        rate_name: the parameter or option that sets R, named in the refusal.

    Raises:
        ParameterError: named 'model.modes', giving the top mode's frequency, R / 2 and the
            largest count allowed.
    """
    modes = params.model.modes
    allowed = highest_resolved_mode(params, rate)
    if modes <= allowed:
        return
    length = params.travel.min_length
    frequency = mode_frequency_bound(params, length, modes)
    nyquist, step = format_number(rate / 2.0), format_number(rate)
    raise ParameterError(
        'model.modes',
        f'model.modes = {modes} puts mode {modes} near {frequency:.0f} Hz at the shortest rope '
        f'length (travel.min_length = {format_number(length)} m), above {nyquist} Hz, the '
        f'Nyquist frequency of the {step} Hz at which the model is stepped and its inputs '
        f'sampled ({rate_name}): it would alias into the sensor signal; at most {allowed} modes '
        'here, more with a higher rate or a longer travel.min_length '
        "(docs/model.md, 'Modes and the output rate')",
    )
