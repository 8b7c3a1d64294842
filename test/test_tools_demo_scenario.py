"""The demonstration's scenario, resolved without ROS from the values each node will start with."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from pathlib import Path

import pytest

from hoist_rig_sim import node_parameters
from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.frequencies import crossing_frequency
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.schema import Value
from hoist_rig_sim.tools import _demo_scenario as scenario_module
from hoist_rig_sim.tools._demo_scenario import node_arguments, resolve_scenario


def user_values(given: Mapping[str, Mapping[str, object]]):  # type: ignore[no-untyped-def]
    """A `values_of` of the user's arguments `given` per node name (as the demo reads them)."""

    def values_of(
        name: str, overrides: Mapping[str, object], only: Collection[str] | None
    ) -> dict[str, Value]:
        schemas = [s for s in node_parameters.table(name) if only is None or s.name in only]
        return node_parameters.resolve(schemas, {**given.get(name, {}), **overrides})

    return values_of


def test_the_default_scenario_is_two_cycles_forced_at_f1_until_the_pause_between_them() -> None:
    scenario = resolve_scenario(user_values({}), 3e-5)
    names = [segment.name for segment in scenario.plan.segments]
    assert names.count('down') == scenario_module.CYCLES == names.count('up')
    between = scenario.plan.segments[names.index('up') + 1]
    assert between.start_time < scenario.excitation_end < between.end_time
    assert scenario.excitation_frequency == pytest.approx(crossing_frequency(RigParameters()))
    assert scenario.imu_rate == 1000.0


def test_the_users_rig_parameters_move_the_excitation_frequency() -> None:
    heavy = resolve_scenario(user_values({'rig_simulator': {'car.mass': 24.0}}), 3e-5)
    light = resolve_scenario(user_values({}), 3e-5)
    assert heavy.excitation_frequency > light.excitation_frequency  # more tension, higher f_1
    assert heavy.excitation_frequency == pytest.approx(
        crossing_frequency(RigParameters.from_flat({'car.mass': 24.0}))
    )


def test_the_users_travel_limits_shape_the_plan() -> None:
    given = {'vfd_controller': {'travel.max_length': 1.5}}
    scenario = resolve_scenario(user_values(given), 3e-5)
    assert max(segment.end_length for segment in scenario.plan.segments) == pytest.approx(1.5)


def test_a_value_a_node_refuses_is_refused_naming_it() -> None:
    with pytest.raises(ParameterError, match=r'car\.mass'):
        resolve_scenario(user_values({'rig_simulator': {'car.mass': -1.0}}), 3e-5)


def test_an_amplitude_beyond_the_stroke_is_refused_by_the_generators_own_check() -> None:
    with pytest.raises(ParameterError, match='stroke'):
        resolve_scenario(user_values({'signal_generator': {'exciter.stroke_limit': 1e-5}}), 3e-5)


def test_in_lockstep_the_simulator_ends_the_run_and_records_it_itself(tmp_path: Path) -> None:
    scenario = resolve_scenario(user_values({}), 3e-5, lockstep=True)
    bag = tmp_path / 'bag'
    rig = node_arguments('rig_simulator', scenario, bag, lockstep=True)
    assert rig['lockstep.enabled'] is True and rig['record.bag_path'] == str(bag)
    assert rig['lockstep.duration'] == pytest.approx(scenario.duration + 1.0)
    generator = node_arguments('signal_generator', scenario, bag, lockstep=True)
    assert generator['duration'] == scenario.excitation_end and generator['waveform'] == 'sine'
    assert node_arguments('rig_simulator', scenario, bag, lockstep=False) == {'start_paused': True}
