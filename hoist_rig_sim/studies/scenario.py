"""A study's scenario as `offline` runs it: the same options, schemas, profiles and excitation.

`offline`'s own checks (`check_options`, by the schemas of the signal generator and the
simulator) and its profile building (`build_profile`) are used as they are, so that a study
refuses a scenario value with the line `offline` prints and runs the motion `offline` runs.
They are imported where used: a Dask worker that unpickles a case needs neither.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import functools
from typing import Any

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.excitation import Excitation
from hoist_rig_sim.model.limits import check_initial_amplitude, check_run_size
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import MotionProfile
from hoist_rig_sim.model.resolution import check_modes_resolved, fixed_step_rate
from hoist_rig_sim.studies.config import PROFILES, SPEED_PROFILES, Scenario, StudyConfigError

__all__ = ['ScenarioRun', 'check_scenario', 'scenario_run', 'with_axis']

#: The Scenario field of each scenario axis (config.SCENARIO_AXES).
_FIELDS = {
    'excitation.amplitude': 'excitation_amplitude',
    'excitation.frequency': 'excitation_frequency',
    'initial_amplitude': 'initial_amplitude',
    'length': 'length',
    'profile': 'profile',
    'speed_profile': 'speed_profile',
}


class ScenarioRun:
    """One case's motion, excitation, initial amplitude (m) and duration (s), checked."""

    def __init__(
        self,
        profile: MotionProfile,
        excitation: Excitation,
        initial_amplitude: float,
        duration: float,
        rate: float,
    ) -> None:
        self.profile = profile
        self.excitation = excitation
        self.initial_amplitude = initial_amplitude
        self.duration = duration
        self.rate = rate


def _options(scenario: Scenario) -> argparse.Namespace:
    """The scenario as the parsed options of `offline` (the names of its command line)."""
    return argparse.Namespace(
        profile=scenario.profile,
        length=scenario.length,
        speed_profile=scenario.speed_profile,
        excitation_amplitude=scenario.excitation_amplitude,
        excitation_frequency=scenario.excitation_frequency,
        initial_amplitude=scenario.initial_amplitude,
        duration=scenario.duration,
        rate=scenario.rate,
    )


def check_scenario(scenario: Scenario) -> argparse.Namespace:
    """Check the scenario's values by `offline`'s schemas; return them converted.

    Raises:
        StudyConfigError: named after the scenario key, in offline's words.
    """
    if scenario.profile not in PROFILES:
        raise StudyConfigError(
            'profile', f'profile must be one of {", ".join(PROFILES)}, got {scenario.profile!r}'
        )
    if scenario.speed_profile not in SPEED_PROFILES:
        raise StudyConfigError(
            'speed_profile',
            f'speed_profile must be one of {", ".join(SPEED_PROFILES)}, '
            f'got {scenario.speed_profile!r}',
        )
    from hoist_rig_sim.tools.offline import check_options

    options = _options(scenario)
    try:
        check_options(options)
    except ParameterError as error:
        raise StudyConfigError(error.name, f'scenario: {error}') from None
    return options


def with_axis(scenario: Scenario, name: str, value: Any) -> Scenario:
    """The scenario with the scenario axis `name` set to `value`."""
    return replace(scenario, **{_FIELDS[name]: value})


@functools.lru_cache(maxsize=1024)
def _check_run_size(duration: float, rate: float, modes: int) -> None:
    """`check_run_size` once per size (it reads /proc/meminfo): cases share a few sizes."""
    check_run_size(duration=duration, rate=rate, modes=modes)


def scenario_run(params: RigParameters, scenario: Scenario) -> ScenarioRun:
    """The checked run of `scenario` on `params`, exactly as `offline` would make it.

    Raises:
        ParameterError, StudyConfigError: a value refused by offline's checks, the travel
            limits, the initial shape's slope or the run's size.
    """
    from hoist_rig_sim.tools.offline import build_excitation, build_profile, run_duration

    options = check_scenario(scenario)
    profile = build_profile(params, options)
    excitation = build_excitation(options)
    duration = run_duration(options, profile)
    _check_run_size(duration, options.rate, params.model.modes)
    check_modes_resolved(params, fixed_step_rate(options.rate), rate_name='scenario.rate')
    start_length = float(getattr(profile, 'start_length', profile.sample(0.0).length))
    check_initial_amplitude(options.initial_amplitude, start_length)
    return ScenarioRun(profile, excitation, options.initial_amplitude, duration, options.rate)
