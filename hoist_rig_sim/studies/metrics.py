"""What a study measures in each case, from the noise-free sensor signal and the rope state.

The sensor signal is `offline`'s: the transverse material acceleration `accel_sensor` and
displacement `y_sensor` at the sensor point, the vibration energy of Eq. 17, the rope length.
The natural frequencies are the model's linear ones at rest (`RopeModel.natural_frequencies`),
tabulated over the run's lengths and interpolated; the one at the peak is solved exactly.
`METRICS` names every column with its unit; msg_docs/study.md documents them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.simulate import SimulationResult

__all__ = ['FAULT_PREFIX', 'METRICS', 'Metric', 'case_metrics', 'crossing_times', 'fault_status']

FloatArray = NDArray[np.float64]
FAULT_PREFIX = 'fault: '
FREQUENCY_TABLE_POINTS = 128  # lengths at which f_1, f_2 are solved over a run's range


@dataclass(frozen=True)
class Metric:
    """A results column: its name, unit and meaning."""

    name: str
    unit: str
    description: str
    integer: bool = False


METRICS: tuple[Metric, ...] = (
    Metric('peak_accel', 'm/s^2', 'largest |transverse acceleration| at the sensor'),
    Metric('rms_accel', 'm/s^2', 'RMS of the transverse acceleration at the sensor'),
    Metric('peak_displacement', 'm', 'largest |transverse displacement| at the sensor'),
    Metric('rms_displacement', 'm', 'RMS of the transverse displacement at the sensor'),
    Metric('peak_time', 's', 'time of peak_accel'),
    Metric('peak_length', 'm', 'rope length at peak_time'),
    Metric('peak_f1', 'Hz', 'first natural frequency f_1 at peak_length'),
    Metric('energy_start', 'J', 'transverse vibration energy (Eq. 17) at t = 0'),
    Metric('energy_end', 'J', 'transverse vibration energy at the end of the run'),
    Metric('energy_ratio', '1', 'energy_end / energy_start; NaN when energy_start is 0'),
    Metric('f1_start', 'Hz', 'f_1 at the start length'),
    Metric('f1_end', 'Hz', 'f_1 at the end length'),
    Metric('f1_crossing_time', 's', 'first time f_1 = F (the excitation frequency); NaN: none'),
    Metric('f1_crossings', '', 'how often f_1 crosses F during the run', integer=True),
    Metric('f2_crossing_time', 's', 'first time f_2 = F; NaN: none (or one mode)'),
    Metric('f2_crossings', '', 'how often f_2 crosses F during the run', integer=True),
)


def fault_status(error: BaseException) -> str:
    """'fault: <reason>' on one line."""
    return FAULT_PREFIX + ' '.join(str(error).split())


def case_metrics(
    outcome: SimulationResult | HoistRigSimError,
    params: RigParameters,
    excitation_frequency: float,
) -> tuple[dict[str, float | int], str]:
    """Every metric of `METRICS` and the status ('ok' or 'fault: ...') of one case.

    Args:
        outcome: the run, or the error that ended it (all metrics NaN, crossings 0).
        params: the case's rig parameters (its natural frequencies).
        excitation_frequency: F (Hz); 0 (no excitation): no crossing.
    """
    if isinstance(outcome, HoistRigSimError):
        return _nothing(), fault_status(outcome)
    run = outcome
    accel, displacement = run.accel_sensor, run.y_sensor
    peak = int(np.argmax(np.abs(accel)))
    frequencies = frequency_curves(params, run.l)
    values: dict[str, float | int] = {
        'peak_accel': float(abs(accel[peak])),
        'rms_accel': _rms(accel),
        'peak_displacement': float(np.max(np.abs(displacement))),
        'rms_displacement': _rms(displacement),
        'peak_time': float(run.t[peak]),
        'peak_length': float(run.l[peak]),
        'peak_f1': _first_frequency(params, float(run.l[peak])),
        'energy_start': float(run.energy[0]),
        'energy_end': float(run.energy[-1]),
        'f1_start': float(frequencies[0][0]),
        'f1_end': float(frequencies[0][-1]),
    }
    start = values['energy_start']
    values['energy_ratio'] = values['energy_end'] / start if start > 0.0 else math.nan
    for mode in (1, 2):
        times = (
            crossing_times(run.t, frequencies[mode - 1], excitation_frequency)
            if mode <= len(frequencies) and excitation_frequency > 0.0
            else np.empty(0)
        )
        values[f'f{mode}_crossing_time'] = float(times[0]) if times.size else math.nan
        values[f'f{mode}_crossings'] = int(times.size)
    return {metric.name: values[metric.name] for metric in METRICS}, 'ok'


def user_metrics(
    functions: Sequence[tuple[str, Callable[..., Any]]], run: SimulationResult, case: object
) -> tuple[dict[str, float], str]:
    """The user's metrics of one run, and 'ok' or the fault of the first that failed."""
    values: dict[str, float] = {}
    status = 'ok'
    for name, function in functions:
        try:
            values[name] = float(function(run, case))
        except Exception as error:
            values[name] = math.nan
            if status == 'ok':
                status = f'{FAULT_PREFIX}metric {name}: {type(error).__name__}: ' + ' '.join(
                    str(error).split()
                )
    return values, status


def _nothing() -> dict[str, float | int]:
    return {metric.name: 0 if metric.integer else math.nan for metric in METRICS}


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def crossing_times(t: FloatArray, curve: FloatArray, level: float) -> FloatArray:
    """The times (s) at which `curve` crosses `level`, linearly interpolated between samples.

    A sample exactly at the level counts once; touching it without changing side does not.
    """
    side = np.sign(curve - level)
    nonzero = np.flatnonzero(side)
    if nonzero.size < 2:
        return np.empty(0)
    changes = nonzero[:-1][side[nonzero[:-1]] != side[nonzero[1:]]]
    following = nonzero[np.searchsorted(nonzero, changes) + 1]
    left, right = curve[changes] - level, curve[following] - level
    return t[changes] + (t[following] - t[changes]) * left / (left - right)


def frequency_curves(params: RigParameters, length: FloatArray) -> list[FloatArray]:
    """f_1 and f_2 (Hz; f_1 alone for one mode) at every sample's length (m)."""
    low, high = float(length.min()), float(length.max())
    grid, table = _frequency_table(_frequency_key(params), low, high)
    if grid.size == 1:
        return [np.full(length.shape, value) for value in table[0]]
    return [np.interp(length, grid, table[:, mode]) for mode in range(table.shape[1])]


def _first_frequency(params: RigParameters, length: float) -> float:
    return float(_solve(_frequency_key(params), length)[0])


def _frequency_key(params: RigParameters) -> RigParameters:
    """The parameters f_i depend on, others at their defaults: one table serves many cases."""
    return RigParameters.from_flat(
        {
            name: value
            for name, value in params.to_flat().items()
            if name.split('.')[0] in ('rope', 'car', 'gravity', 'travel') or name == 'model.modes'
        }
    )


@functools.lru_cache(maxsize=256)
def _frequency_table(key: RigParameters, low: float, high: float) -> tuple[FloatArray, FloatArray]:
    grid = np.array([low]) if high <= low else np.linspace(low, high, FREQUENCY_TABLE_POINTS)
    return grid, np.array([_solve(key, float(value)) for value in grid])


@functools.lru_cache(maxsize=4096)
def _solve(key: RigParameters, length: float) -> FloatArray:
    return _model(key).natural_frequencies(length)[:2]


@functools.lru_cache(maxsize=64)
def _model(key: RigParameters) -> Any:
    from hoist_rig_sim.model.galerkin import RopeModel

    return RopeModel(key)
