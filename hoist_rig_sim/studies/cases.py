"""The cases of a study: its axes expanded (grid or samples), each case built and checked.

Every case is built before any runs: its rig parameters by the schema of `offline`
(`RigParameters.with_overrides`, cross-checks included) and its scenario by `offline`'s checks,
so that a refused axis value is one line naming the axis, not a faulted row.

A case's seed comes from the study seed and the case's index alone (`case_seed`): a study
gives the same seeds, and so the same results, whatever the number of workers, the batch size
or the order in which batches complete.
"""

from __future__ import annotations

from dataclasses import dataclass
import itertools
from typing import Any

import numpy as np

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.batch import BatchCase
from hoist_rig_sim.model.parameters import PARAMETER_SCHEMAS, RigParameters
from hoist_rig_sim.studies.config import Axis, StudyConfig, StudyConfigError, describe_value
from hoist_rig_sim.studies.scenario import scenario_run, with_axis

__all__ = ['StudyCase', 'axis_points', 'build_cases', 'case_seed']

#: The axis of each name that offline's checks refuse a scenario value under.
_SCHEMA_AXES = {
    'amplitude': 'excitation.amplitude',
    'frequency': 'excitation.frequency',
    'excitation_amplitude': 'excitation.amplitude',
    'excitation_frequency': 'excitation.frequency',
}


@dataclass(frozen=True)
class StudyCase:
    """One case: where it sits in the study and what runs.

    Attributes:
        index: position in the study (0 ..), the results' row order.
        values: the axes' values of this case, by axis name.
        seed: the case's seed (`case_seed`).
        run: the model run (parameters, motion, excitation, initial amplitude).
        duration: end time (s).
        rate: sample rate (Hz).
    """

    index: int
    values: dict[str, Any]
    seed: int
    run: BatchCase
    duration: float
    rate: float

    @property
    def modes(self) -> int:
        """The case's mode count: cases of one count run together."""
        return self.run.params.model.modes

    @property
    def excitation_frequency(self) -> float:
        """F (Hz) of the case's excitation, 0 without one."""
        return float(getattr(self.run.excitation, 'frequency', 0.0))


def case_seed(study_seed: int, index: int) -> int:
    """The seed of case `index`: numpy's SeedSequence of (study seed, index), 31 bits.

    31 bits: a seed fits every integer type of the outputs (NetCDF 3 has int32 only).
    """
    sequence = np.random.SeedSequence(entropy=study_seed, spawn_key=(index,))
    return int(sequence.generate_state(1, dtype=np.uint32)[0]) >> 1


def axis_points(config: StudyConfig) -> list[dict[str, Any]]:
    """The axes' values of every case, in case order.

    A grid is the full factorial, the last axis varying fastest (C order, as the NetCDF
    dataset's dimensions). A sampled study draws its points with the study seed: `random`
    uniform (numpy), `latin_hypercube` and `sobol` (Saltelli's scheme, first and total order)
    through SALib.
    """
    if config.sampling is None:
        names = [axis.name for axis in config.axes]
        product = itertools.product(*(axis.values for axis in config.axes))
        return [dict(zip(names, combination, strict=True)) for combination in product]
    unit = _unit_samples(config)
    points = []
    for row in unit:
        point = {}
        for axis, u in zip(config.axes, row, strict=True):
            point[axis.name] = _scaled(axis, float(u))
        points.append(point)
    return points


def _unit_samples(config: StudyConfig) -> np.ndarray:
    """Samples in the unit cube, one column per axis (sobol: N (D + 2) rows)."""
    assert config.sampling is not None
    dimensions = len(config.axes)
    count = config.sampling.samples
    method = config.sampling.method
    if method == 'random':
        return np.random.default_rng(config.seed).random((count, dimensions))
    problem = unit_problem(config)
    if method == 'latin_hypercube':
        from SALib.sample import latin

        return np.asarray(latin.sample(problem, count, seed=config.seed))
    from SALib.sample import sobol

    return np.asarray(sobol.sample(problem, count, calc_second_order=False, seed=config.seed))


def unit_problem(config: StudyConfig) -> dict[str, Any]:
    """SALib's problem of a sampled study, each axis on [0, 1] (scaled by `_scaled`)."""
    return {
        'num_vars': len(config.axes),
        'names': [axis.name for axis in config.axes],
        'bounds': [[0.0, 1.0]] * len(config.axes),
    }


def _scaled(axis: Axis, u: float) -> float:
    if axis.log:
        return float(np.exp(np.log(axis.low) + u * (np.log(axis.high) - np.log(axis.low))))
    return axis.low + u * (axis.high - axis.low)


def build_cases(config: StudyConfig) -> list[StudyCase]:
    """Every case of the study, built and checked.

    Raises:
        StudyConfigError: the first refused case, naming its axes' values and the reason.
    """
    base = RigParameters.from_flat(config.base)
    cases = []
    for index, point in enumerate(axis_points(config)):
        cases.append(_case(config, base, index, point))
    return cases


def _case(
    config: StudyConfig, base: RigParameters, index: int, point: dict[str, Any]
) -> StudyCase:
    overrides = {name: value for name, value in point.items() if name in PARAMETER_SCHEMAS}
    scenario = config.scenario
    for name, value in point.items():
        if name not in PARAMETER_SCHEMAS:
            scenario = with_axis(scenario, name, value)
    try:
        params = base.with_overrides(overrides)
        run = scenario_run(params, scenario)
    except ParameterError as error:
        raise StudyConfigError(error.name, _refusal(point, error)) from None
    return StudyCase(
        index=index,
        values=point,
        seed=case_seed(config.seed, index),
        run=BatchCase(params, run.profile, run.excitation, run.initial_amplitude),
        duration=run.duration,
        rate=run.rate,
    )


def _refusal(point: dict[str, Any], error: ParameterError) -> str:
    """'axis travel.max_length = 0.5: travel.max_length must be > ...' (the axis at fault)."""
    name = error.name.removeprefix('--').replace('-', '_')
    name = _SCHEMA_AXES.get(name, name)
    at_fault = [axis for axis in point if axis == name]
    shown = at_fault or list(point)
    values = ', '.join(f'{axis} = {describe_value(point[axis])}' for axis in shown)
    message = str(error).removeprefix('scenario: ')
    return f'axis {values}: {message}'
