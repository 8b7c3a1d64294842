"""A study's YAML: axes, sampling, seeds and every refusal, before any case runs (no Dask)."""

from __future__ import annotations

from pathlib import Path
import re
import textwrap

import numpy as np
import pytest

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.studies.batches import plan_batches
from hoist_rig_sim.studies.cases import axis_points, build_cases, case_seed
from hoist_rig_sim.studies.config import StudyConfigError, StudyFileError, load_study
from hoist_rig_sim.studies.metrics import crossing_times

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((REPO / 'config' / 'studies').glob('*.yaml'))


def study_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'study.yaml'
    path.write_text(textwrap.dedent(text))
    return path


def refusal(tmp_path: Path, text: str) -> str:
    with pytest.raises(ParameterError) as caught:
        build_cases(load_study(study_file(tmp_path, text)))
    return str(caught.value)


@pytest.mark.parametrize('path', EXAMPLES, ids=lambda path: path.stem)
def test_every_example_study_builds_its_cases(path: Path) -> None:
    cases = build_cases(load_study(path))
    assert cases
    assert [case.index for case in cases] == list(range(len(cases)))


def test_the_resonance_map_is_the_contracts_thousand_cases() -> None:
    config = load_study(REPO / 'config' / 'studies' / 'resonance_map.yaml')
    cases = build_cases(config)
    speeds = {case.values['travel.max_speed'] for case in cases}
    frequencies = {case.values['excitation.frequency'] for case in cases}
    assert len(cases) == 1000
    assert (min(speeds), max(speeds)) == (0.1, 0.55)
    assert (min(frequencies), max(frequencies)) == (5.0, 25.0)
    assert {case.modes for case in cases} == {4}
    assert all(case.run.profile.start_length == 0.8 for case in cases)  # the down run


def test_a_grid_is_the_full_factorial_with_the_last_axis_fastest(tmp_path: Path) -> None:
    config = load_study(
        study_file(
            tmp_path,
            """
            axes:
              car.mass: {values: [10.0, 20.0]}
              excitation.frequency: {linspace: [5, 15, 3]}
            """,
        )
    )
    points = axis_points(config)
    assert [(p['car.mass'], p['excitation.frequency']) for p in points] == [
        (10.0, 5.0), (10.0, 10.0), (10.0, 15.0), (20.0, 5.0), (20.0, 10.0), (20.0, 15.0),
    ]  # fmt: skip


def test_inline_base_values_and_axis_values_reach_each_case(tmp_path: Path) -> None:
    cases = build_cases(
        load_study(
            study_file(
                tmp_path,
                """
                base:
                  parameters: {model: {modes: 6}, car.mass: 12.0}
                scenario: {profile: constant, length: 2.0, excitation: {amplitude: 1.0e-4}}
                axes:
                  rope.youngs_modulus: {logspace: [1.0e+11, 1.0e+12, 2]}
                """,
            )
        )
    )
    assert [case.run.params.rope.youngs_modulus for case in cases] == [1e11, 1e12]
    assert {case.run.params.car.mass for case in cases} == {12.0}
    assert {case.modes for case in cases} == {6}
    assert {case.run.profile.start_length for case in cases} == {2.0}


@pytest.mark.parametrize('method', ['random', 'latin_hypercube', 'sobol'])
def test_sampled_axes_stay_in_their_ranges_and_repeat_with_the_seed(
    tmp_path: Path, method: str
) -> None:
    text = f"""
        seed: 5
        sampling: {{method: {method}, samples: 8}}
        axes:
          car.mass: {{range: [10.0, 20.0]}}
          rope.youngs_modulus: {{log_range: [1.0e+11, 1.0e+12]}}
        """
    first = axis_points(load_study(study_file(tmp_path, text)))
    again = axis_points(load_study(study_file(tmp_path, text)))
    masses = np.array([point['car.mass'] for point in first])
    moduli = np.array([point['rope.youngs_modulus'] for point in first])
    assert first == again
    assert len(first) == (8 * 4 if method == 'sobol' else 8)  # Saltelli: N (D + 2)
    assert np.all((masses >= 10.0) & (masses <= 20.0))
    assert np.all((moduli >= 1e11) & (moduli <= 1e12))


def test_case_seeds_depend_on_the_study_seed_and_the_index_alone() -> None:
    seeds = [case_seed(3, index) for index in range(100)]
    assert len(set(seeds)) == 100
    assert seeds[42] == case_seed(3, 42)
    assert case_seed(4, 42) != seeds[42]
    assert all(0 <= seed < 2**31 for seed in seeds)


def test_batches_hold_one_mode_count_and_cover_every_case_once(tmp_path: Path) -> None:
    cases = build_cases(
        load_study(
            study_file(
                tmp_path,
                """
                scenario: {duration: 1.0}
                axes:
                  model.modes: {values: [2, 4]}
                  car.mass: {linspace: [10.0, 20.0, 5]}
                """,
            )
        )
    )
    for size in (None, 1, 3):
        layout = plan_batches(cases, size)
        assert sorted(index for batch in layout for index in batch) == list(range(10))
        for batch in layout:
            assert len({cases[index].modes for index in batch}) == 1


def test_an_unknown_axis_is_refused_by_name(tmp_path: Path) -> None:
    message = refusal(tmp_path, 'axes:\n  car.weight: {values: [1.0]}\n')
    assert message.startswith("axis 'car.weight': unknown parameter")


def test_an_axis_value_out_of_its_schemas_range_is_refused(tmp_path: Path) -> None:
    message = refusal(tmp_path, 'axes:\n  car.mass: {values: [10.0, -1.0]}\n')
    assert message == 'axis car.mass: car.mass must be within [0.001, 10000] kg, got -1'


def test_a_case_the_travel_limits_refuse_names_its_axis(tmp_path: Path) -> None:
    message = refusal(tmp_path, 'axes:\n  travel.max_length: {values: [4.8, 0.5]}\n')
    assert message.startswith('axis travel.max_length = 0.5: travel.max_length must be >')


def test_a_scenario_axis_is_refused_as_offline_refuses_its_option(tmp_path: Path) -> None:
    message = refusal(
        tmp_path,
        """
        scenario: {excitation: {amplitude: 1.0e-4}, rate: 100.0}
        axes:
          excitation.frequency: {values: [10, 60]}
        """,
    )
    assert message.startswith('axis excitation.frequency = 60: sine reaches 60 Hz, above half')


@pytest.mark.parametrize(
    ('text', 'start'),
    [
        ('axes: {car.mass: {range: [1.0, 2.0]}}\n', "axis car.mass: 'range' needs a sampling"),
        ('sampling: {method: sobol, samples: 6}\naxes: {car.mass: {range: [1, 2]}}\n',
         'sampling.samples of sobol must be a power of 2'),
        ('axes: {}\n', 'axes: expected a mapping'),
        ('axis: {car.mass: {values: [1.0]}}\n', "study: unknown key 'axis'"),
        ('metrics: [no_such_module:f]\naxes: {car.mass: {values: [1.0]}}\n',
         'metrics: cannot load no_such_module:f'),
        ('axes: {duration: {values: [1.0]}}\n', "axis 'duration': unknown parameter"),
    ],
)  # fmt: skip
def test_every_malformed_study_is_refused_in_one_line(
    tmp_path: Path, text: str, start: str
) -> None:
    with pytest.raises(StudyConfigError) as caught:
        build_cases(load_study(study_file(tmp_path, text)))
    assert str(caught.value).startswith(start) or start in str(caught.value)
    assert '\n' not in str(caught.value)


def test_text_that_is_not_yaml_is_a_file_error(tmp_path: Path) -> None:
    with pytest.raises(StudyFileError, match=r'not valid YAML at line 2, column 1'):
        load_study(study_file(tmp_path, 'axes: {car.mass: [1, 2\n'))


def test_crossing_times_interpolate_between_samples() -> None:
    t = np.arange(5.0)
    curve = np.array([40.0, 30.0, 20.0, 10.0, 20.0])
    np.testing.assert_allclose(crossing_times(t, curve, 15.0), [2.5, 3.5])
    assert crossing_times(t, curve, 50.0).size == 0


def test_msg_docs_name_every_column_axis_and_output() -> None:
    text = (REPO / 'msg_docs' / 'study.md').read_text()
    documented = set(re.findall(r'^\| `([^`]+)`', text, re.MULTILINE))
    from hoist_rig_sim.studies.config import SCENARIO_AXES
    from hoist_rig_sim.studies.metrics import METRICS

    names = {metric.name for metric in METRICS} | set(SCENARIO_AXES)
    names |= {'case', 'seed', 'status', 'results.nc', 'summary.json', 'resonance_map.png'}
    assert sorted(names - documented) == []


def test_the_example_studies_are_installed_beside_the_paper_rig() -> None:
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory('hoist_rig_sim')) / 'config'
    for path in EXAMPLES:
        assert (share / 'studies' / path.name).read_text() == path.read_text()
    assert (share / 'paper_rig.yaml').is_file()  # their params_file: ../paper_rig.yaml
