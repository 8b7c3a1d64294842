"""Parameters: validation naming the parameter, flat round trip, the paper preset file."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hoist_rig_sim.model import (
    PARAMETER_NAMES,
    ModelOptions,
    ParameterError,
    ParameterFileError,
    RigParameters,
    RopeParameters,
    load_parameter_file,
)

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def test_defaults_are_the_papers_table_1():
    params = RigParameters()
    assert params.rope.linear_density == 0.042
    assert params.rope.youngs_modulus == 1.0e12
    assert params.rope.diameter == 3.2e-3
    assert params.car.mass == 15.0
    assert (params.travel.min_length, params.travel.max_length) == (0.8, 4.8)
    assert (params.travel.max_speed, params.travel.max_acceleration) == (0.55, 0.4)
    assert (params.model.modes, params.model.nonlinearity) == (4, 'paper')
    assert params.sensor.distance_above_car == 0.5


def test_axial_stiffness_is_e_times_circular_area():
    rope = RopeParameters(youngs_modulus=1.0e11, diameter=3.2e-3)
    assert rope.area == pytest.approx(8.0425e-6, rel=1e-4)
    assert rope.axial_stiffness == pytest.approx(1.0e11 * math.pi * 3.2e-3**2 / 4, rel=1e-12)


@pytest.mark.parametrize(
    ('name', 'value'),
    [
        ('rope.linear_density', 0.0),
        ('rope.linear_density', -1.0),
        ('rope.youngs_modulus', 0.0),
        ('rope.diameter', -3.2e-3),
        ('car.mass', 0.0),
        ('car.mass', -15.0),
        ('gravity', 0.0),
        ('model.modes', 0),
        ('model.nonlinearity', 'cubic'),
        ('sensor.distance_above_car', -0.1),
        ('sensor.distance_above_car', 0.9),  # above the top at the shortest length
        ('travel.max_length', 0.5),  # below min_length
        ('travel.max_speed', 0.0),
        ('travel.max_jerk', -2.0),
        ('rope.linear_density', math.nan),
        ('car.mass', math.inf),
        ('travel.min_length', 'nan'),
    ],
)
def test_bad_values_raise_parameter_error_naming_the_parameter(name, value):
    with pytest.raises(ParameterError) as caught:
        RigParameters.from_flat({name: value})
    assert caught.value.name == name
    assert name in str(caught.value)


def test_unknown_name_is_refused_by_name():
    with pytest.raises(ParameterError) as caught:
        RigParameters.from_flat({'rope.density': 0.042})
    assert caught.value.name == 'rope.density'


def test_modes_must_be_an_integer():
    with pytest.raises(ParameterError, match=r'model\.modes'):
        ModelOptions(modes=2.5)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r'model\.modes'):
        RigParameters.from_flat({'model.modes': 2.5})
    assert RigParameters.from_flat({'model.modes': 8.0}).model.modes == 8


def test_flat_round_trip_over_every_name():
    changed = RigParameters.from_flat(
        {
            'rope.linear_density': 0.05,
            'rope.youngs_modulus': '1e11',  # as PyYAML reads 1e11 without a decimal point
            'model.modes': 12,
            'model.nonlinearity': 'kirchhoff',
            'travel.max_jerk': 1.5,
        }
    )
    flat = changed.to_flat()
    assert tuple(flat) == PARAMETER_NAMES
    assert flat['rope.youngs_modulus'] == 1.0e11
    assert RigParameters.from_flat(flat) == changed
    assert changed.with_overrides({'car.mass': 20.0}).car.mass == 20.0
    assert changed.with_overrides({'car.mass': 20.0}).model.modes == 12


def test_paper_rig_yaml_equals_the_defaults():
    flat = load_parameter_file(CONFIG / 'paper_rig.yaml')
    assert set(flat) == set(PARAMETER_NAMES)
    assert RigParameters.from_flat(flat) == RigParameters()


def test_steel_rope_yaml_differs_only_in_youngs_modulus():
    flat = load_parameter_file(CONFIG / 'steel_rope.yaml')
    params = RigParameters.from_flat(flat)
    assert params.rope.youngs_modulus == 1.0e11
    assert params.with_overrides({'rope.youngs_modulus': 1.0e12}) == RigParameters()


def test_parameter_file_with_node_name_is_flattened(tmp_path):
    path = tmp_path / 'rig.yaml'
    path.write_text(
        'rig_simulator:\n  ros__parameters:\n    car: {mass: 20.0}\n    gravity: 9.8\n'
    )
    assert load_parameter_file(path) == {'car.mass': 20.0, 'gravity': 9.8}


@pytest.mark.parametrize(
    'text',
    [
        'just text',
        '/**:\n  parameters: {gravity: 9.8}\n',
        '/**:\n  ros__parameters: [1, 2]\n',
        ':',
    ],
)
def test_bad_parameter_file_names_the_file(tmp_path, text):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ParameterFileError) as caught:
        load_parameter_file(path)
    assert str(path) in str(caught.value)
    assert isinstance(caught.value, ParameterError)


def test_missing_parameter_file_names_the_file(tmp_path):
    path = tmp_path / 'absent.yaml'
    with pytest.raises(ParameterFileError, match=r'absent\.yaml'):
        load_parameter_file(path)
