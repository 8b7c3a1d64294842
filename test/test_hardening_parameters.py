"""One schema per parameter: every executable accepts or refuses a value alike, in one line.

Reproductions of issue 10 through the installed executables: `offline -p gravity:=1000` ran
although the nodes refuse it; `--rate 1e9` filled the disk and memory; `--duration 1e9` ended in
a numpy traceback; a refusal printed `np.float64(0.8)`.

Each test's processes (the installed executables, each node on a domain of its own) are started
by the module's `runs` fixture, all of them before the first test and several at once: they are
independent, and each test asserts on its own processes' output.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from ros_support import Command, Runs, output_lines

from hoist_rig_sim import topics
from hoist_rig_sim.control import (
    COMMANDER_SCHEMAS,
    CONTROLLER_SCHEMAS,
    PLAN_SCHEMAS,
    PlanError,
    SpeedCommander,
    VfdCore,
    cycle_spec,
)
from hoist_rig_sim.control.waveforms import check_below_nyquist
from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.limits import check_run_size, run_memory
from hoist_rig_sim.model.parameters import (
    PARAMETER_SCHEMAS,
    RIG_SCHEMAS,
    RigParameters,
    TravelParameters,
)
from hoist_rig_sim.model.schema import field_schemas
from hoist_rig_sim.nodes.rig_simulator import PARAMETERS as SIMULATOR_PARAMETERS
from hoist_rig_sim.nodes.vfd_controller import PARAMETERS as CONTROLLER_PARAMETERS
from hoist_rig_sim.plant import DriveParameters, ExciterParameters
from hoist_rig_sim.rig import RigConfig
from hoist_rig_sim.rig.engine import EngineSettings
from hoist_rig_sim.rig.estimator import CommandDerivativeEstimator
from hoist_rig_sim.rig.simulation import RIG_OPTION_SCHEMAS

RIG_OPTIONS = {schema.name: schema for schema in RIG_OPTION_SCHEMAS}

OUT_OF_RANGE = [
    ('gravity', '1000'),
    ('model.modes', '129'),
    ('model.modes', '10000'),
    ('rope.youngs_modulus', '1'),
    ('car.mass', '-15.0'),
]


def offline_args(tmp_path: Path, *extra: str) -> list[str]:
    return [
        '--profile',
        'constant',
        '--duration',
        '0.05',
        '--csv',
        str(tmp_path / 'r.csv'),
        *extra,
    ]


def offline(folder: Path, *extra: str) -> Command:
    """`offline` writing its CSV into `folder`, with `extra` arguments."""
    return Command('offline', tuple(offline_args(folder, *extra)))


def node(name: str, *parameters: str) -> Command:
    """The node `name` with `-p` parameters, on a domain of its own."""
    args = ['--ros-args'] + [arg for parameter in parameters for arg in ('-p', parameter)]
    return Command(name, tuple(args), ros=True)


def out_of_range_commands(runs: Runs, name: str, value: str) -> tuple[Command, Command]:
    folder = runs.folder('out_of_range', name, value)
    return offline(folder, '-p', f'{name}:={value}'), node('rig_simulator', f'{name}:={value}')


def travel_commands(runs: Runs) -> tuple[Command, Command]:
    folder = runs.folder('travel')
    parameter = 'travel.max_speed:=100'
    return offline(folder, '-p', parameter), node('vfd_controller', parameter)


def integer_command(runs: Runs) -> Command:
    return offline(runs.folder('integer'), '-p', 'gravity:=10')


def too_large_command(runs: Runs, args: list[str]) -> tuple[Command, Path]:
    out = runs.folder('too_large', *args) / 'big.csv'
    args = ['--profile', 'constant', *args, '--csv', str(out)]
    return Command('offline', tuple(args), timeout=30.0), out


def plain_numbers_command(runs: Runs) -> Command:
    return offline(
        runs.folder('plain_numbers'), '-p', 'travel.min_length:=0.1', '-p', 'model.modes:=1',
        '-p', 'sensor.distance_above_car:=0.05', '--initial-amplitude', '0.1',
    )  # fmt: skip


def generator_commands(runs: Runs, option: str, name: str, value: str) -> tuple[Command, Command]:
    folder = runs.folder('generator', option, value)
    return offline(folder, f'{option}={value}'), node('signal_generator', f'{name}:={value}')


def schema_line_commands(runs: Runs) -> tuple[Command, Command, Command]:
    folder = runs.folder('schema_line')
    return (
        offline(folder, '--excitation-frequency', '6000'),
        offline(folder, '--initial-amplitude', '1'),
        offline(folder, '--rate', '0'),
    )


def nyquist_commands(runs: Runs) -> tuple[Command, Command, Command]:
    folder = runs.folder('nyquist')
    return (
        offline(folder, '--excitation-amplitude', '1e-4', '--excitation-frequency', '600'),
        node('signal_generator', 'frequency:=600.0', 'publish_rate:=1000.0'),
        offline(runs.folder('nyquist_quiet'), '--excitation-frequency', '600'),
    )


def demo_amplitude_commands(runs: Runs, amplitude: str) -> tuple[Command, Command, Path]:
    bag = runs.folder('demo_amplitude', amplitude) / 'bag'
    demo = Command('demo', ('--bag', str(bag), '--excitation-amplitude', amplitude), ros=True)
    return node('signal_generator', f'amplitude:={amplitude}'), demo, bag


@pytest.mark.parametrize(('name', 'value'), OUT_OF_RANGE)
def test_offline_and_the_simulator_refuse_an_out_of_range_value_with_the_same_line(
    name: str, value: str, runs: Runs
) -> None:
    expected = f'ERROR: {PARAMETER_SCHEMAS[name].name} must be within'
    offline_run, node_run = (runs[c] for c in out_of_range_commands(runs, name, value))
    assert offline_run.returncode == 1 and node_run.returncode == 1
    assert output_lines(offline_run) == output_lines(node_run)
    assert len(output_lines(node_run)) == 1 and output_lines(node_run)[0].startswith(expected)
    assert 'Traceback' not in node_run.stderr
    assert not (runs.folder('out_of_range', name, value) / 'r.csv').exists()


def test_the_controller_refuses_travel_limits_like_offline(runs: Runs) -> None:
    offline_run, node_run = (runs[c] for c in travel_commands(runs))
    assert node_run.returncode == offline_run.returncode == 1
    assert output_lines(node_run) == output_lines(offline_run)
    assert output_lines(node_run) == [
        'ERROR: travel.max_speed must be within [0.001, 20] m/s, got 100'
    ]


def test_an_integer_for_a_double_is_accepted_by_offline_as_by_the_schema(runs: Runs) -> None:
    result = runs[integer_command(runs)]
    assert result.returncode == 0, result.stderr
    assert RigParameters.from_flat({'gravity': 10}).gravity == 10.0


def test_the_nodes_declare_the_core_schemas_ranges_on_their_descriptors() -> None:
    by_name = {spec.name: spec for spec in SIMULATOR_PARAMETERS}
    for schema in RIG_SCHEMAS:
        descriptor = by_name[schema.name].descriptor()
        if schema.kind is float:
            (bounds,) = descriptor.floating_point_range
            assert (bounds.from_value, bounds.to_value) == (schema.minimum, schema.maximum)
        elif schema.kind is int:
            (bounds,) = descriptor.integer_range
            assert (bounds.from_value, bounds.to_value) == (schema.minimum, schema.maximum)
        assert schema.unit in descriptor.description or schema.unit in ('', '1')
    shared = SIMULATOR_PARAMETERS[: len(RIG_SCHEMAS)]
    assert [spec.name for spec in shared] == [s.name for s in RIG_SCHEMAS]


TOO_LARGE = [
    (['--duration', '0.2', '--rate', '1e9'], 'rate'),
    (['--duration', '1e9'], 'duration'),
    (['--duration', '1', '--rate', '1e300'], 'rate'),
]


@pytest.mark.parametrize(('args', 'name'), TOO_LARGE)
def test_offline_refuses_a_run_too_large_for_the_machine_before_it_starts(
    args: list[str], name: str, runs: Runs
) -> None:
    command, out = too_large_command(runs, args)
    result = runs[command]
    assert result.returncode == 1
    (line,) = output_lines(result)
    assert line.startswith('ERROR: duration ') and 'samples fit' in line, line
    assert 'Traceback' not in result.stderr and not out.exists()
    with pytest.raises(ParameterError) as caught:
        check_run_size(
            duration=float(args[1]), rate=float(args[3]) if len(args) > 2 else 1000.0, modes=4
        )
    assert caught.value.name == name


def test_a_run_that_fits_is_counted_exactly() -> None:
    assert check_run_size(duration=0.5, rate=200.0, modes=4, memory=2**30) == 101
    with pytest.raises(ParameterError, match='at most 5 samples fit'):
        memory = 2 * 5 * run_memory(1.0, 1, 4)  # half of it holds 5 samples of 1 step
        check_run_size(duration=10.0, rate=1000.0, modes=4, memory=round(memory))


def test_a_refusal_prints_plain_numbers(runs: Runs) -> None:
    result = runs[plain_numbers_command(runs)]
    assert result.returncode == 1
    assert 'np.float64' not in result.stderr
    assert 'at 0.1 m' in result.stderr  # too steep for the small-slope model at that length


GENERATOR_REFUSALS = [
    ('--excitation-frequency', 'frequency', '6000'),
    ('--excitation-frequency', 'frequency', '-1'),
    ('--excitation-frequency', 'frequency', 'abc'),
    ('--excitation-frequency', 'frequency', 'nan'),
    ('--excitation-amplitude', 'amplitude', '-0.001'),
]


@pytest.mark.parametrize(('option', 'name', 'value'), GENERATOR_REFUSALS)
def test_offline_and_the_signal_generator_refuse_an_excitation_with_the_same_line(
    option: str, name: str, value: str, runs: Runs
) -> None:
    offline_run, node_run = (runs[c] for c in generator_commands(runs, option, name, value))
    assert offline_run.returncode == node_run.returncode == 1
    (line,) = output_lines(node_run)
    assert output_lines(offline_run) == [line]
    assert line.startswith(f'ERROR: {name} must be '), line
    assert not (runs.folder('generator', option, value) / 'r.csv').exists()


def test_the_out_of_range_line_is_the_schemas(runs: Runs) -> None:
    frequency, amplitude, rate = (runs[c] for c in schema_line_commands(runs))
    assert output_lines(frequency) == [
        'ERROR: frequency must be within [0, 5000] Hz, got 6000 '
        '(half the highest publish_rate, 10000 Hz)'
    ]
    (line,) = output_lines(amplitude)  # the bound is the slope's at l(0): model.limits
    assert line.startswith('ERROR: initial_amplitude 1 m gives the initial shape a largest slope')
    assert line.endswith('at 0.8 m |initial_amplitude| <= 0.02546 m')
    assert output_lines(rate) == ['ERROR: rate must be > 0 Hz, got 0']


def test_offline_refuses_an_excitation_above_half_its_rate_as_the_generator_does(
    runs: Runs,
) -> None:
    expected = ['ERROR: sine reaches 600 Hz, above half the output rate (1000 Hz / 2 = 500 Hz)']
    offline_run, node_run, quiet = (runs[c] for c in nyquist_commands(runs))
    assert offline_run.returncode == node_run.returncode == 1
    assert output_lines(offline_run) == output_lines(node_run) == expected
    assert not (runs.folder('nyquist') / 'r.csv').exists()
    # Without an excitation the frequency samples nothing: only its schema applies.
    assert quiet.returncode == 0, quiet.stderr


def test_the_nyquist_refusal_is_one_core_function() -> None:
    check_below_nyquist('frequency', 'sine', 500.0, 1000.0)  # at half the rate: accepted
    with pytest.raises(ParameterError, match=r'^sine reaches 500.5 Hz, above half') as caught:
        check_below_nyquist('frequency', 'sine', 500.5, 1000.0)
    assert caught.value.name == 'frequency'
    chirp = r'^chirp_log ends at 30 Hz, .* \(50 Hz / 2 = 25 Hz\)$'
    with pytest.raises(ParameterError, match=chirp):
        check_below_nyquist('chirp.end_frequency', 'chirp_log', 30.0, 50.0)


DEMO_AMPLITUDES = ['-0.001', '0.01']


@pytest.mark.parametrize('amplitude', DEMO_AMPLITUDES)
def test_the_demo_refuses_an_excitation_amplitude_with_the_generators_line(
    amplitude: str, runs: Runs
) -> None:
    node_command, demo_command, bag = demo_amplitude_commands(runs, amplitude)
    node_run, demo = runs[node_command], runs[demo_command]
    assert node_run.returncode == 1 and demo.returncode == 2  # 2: the demo's usage error
    (line,) = output_lines(node_run)
    assert output_lines(demo) == [f'{line} (see demo --help)']
    assert not bag.exists() and not bag.with_name('bag_logs').exists()


def _core_refusal(name: str, value: object) -> str:
    """The line the controller's ROS-free core refuses `name` = `value` with."""
    commander = {'sheave_radius': 0.05, 'gear_ratio': 10.0}
    with pytest.raises(PlanError) as caught:
        if name in ('profile', 'initial_wait', 'pause', 'cycles'):
            cycle_spec(**{'kind' if name == 'profile' else name: value})
        elif name in ('position_gain', 'lag_compensation'):
            SpeedCommander(**commander, **{name: value})
        else:
            VfdCore(SpeedCommander(**commander), TravelParameters(), **{name: value})
    assert caught.value.name == name
    return str(caught.value)


CONTROLLER_REFUSALS = [
    ('pause', '-1', -1.0, 'pause must be >= 0 s, got -1'),
    ('initial_wait', '-0.5', -0.5, 'initial_wait must be >= 0 s, got -0.5'),
    ('cycles', '0', 0, 'cycles must be within [1, 100000], got 0'),
    ('profile', 'jerky', 'jerky', "profile must be one of trapezoidal, s_curve, got 'jerky'"),
    ('position_gain', '-1.0', -1.0, 'position_gain must be within [0, 50] 1/s, got -1'),
    ('lag_compensation', '11.0', 11.0, 'lag_compensation must be within [0, 10] s, got 11'),
    ('tolerance', '0.0', 0.0, 'tolerance must be within [1e-06, 1] m, got 0'),
    ('rest_speed', '2.0', 2.0, 'rest_speed must be within [1e-06, 1] m/s, got 2'),
    ('settle_timeout', '-1.0', -1.0, 'settle_timeout must be >= 0 s, got -1'),
]


@pytest.mark.parametrize(('name', 'text', 'value', 'line'), CONTROLLER_REFUSALS)
def test_the_controller_and_its_core_refuse_a_plan_value_with_the_schemas_line(
    name: str, text: str, value: object, line: str, runs: Runs
) -> None:
    node_run = runs[node('vfd_controller', f'{name}:={text}')]
    assert node_run.returncode == 1
    assert output_lines(node_run) == [f'ERROR: {line}']
    assert _core_refusal(name, value) == line


def test_the_controllers_descriptors_are_the_core_schemas() -> None:
    by_name = {spec.name: spec for spec in CONTROLLER_PARAMETERS}
    for schema in PLAN_SCHEMAS + COMMANDER_SCHEMAS + CONTROLLER_SCHEMAS:
        spec = by_name[schema.name]
        assert (spec.default, spec.minimum, spec.maximum, spec.choices) == (
            schema.default, schema.minimum, schema.maximum, schema.choices,
        )  # fmt: skip
    lead = by_name['lag_compensation']  # it compensates the drive's motor lag: same range
    (motor_lag,) = (
        s for s in field_schemas(DriveParameters, 'drive') if 'time_constant' in s.name
    )
    assert (lead.minimum, lead.maximum) == (motor_lag.minimum, motor_lag.maximum)


RIG_OPTION_REFUSALS = [
    ('initial_length', '200.0', 'initial_length must be within [0, 100] m, got 200'),
    ('initial_length', '5.0', 'initial_length must lie within the travel limits [0.8, 4.8] m'),
    ('seed', '-2', 'seed must be within [-1, 2147483647], got -2'),
    ('ideal_exciter.derivative_cutoff', '0.0', 'ideal_exciter.derivative_cutoff must be within'),
]


@pytest.mark.parametrize(('name', 'value', 'start'), RIG_OPTION_REFUSALS)
def test_the_simulator_and_rig_config_refuse_a_start_option_with_the_same_line(
    name: str, value: str, start: str, runs: Runs
) -> None:
    node_run = runs[node('rig_simulator', f'{name}:={value}')]
    assert node_run.returncode == 1
    (line,) = output_lines(node_run)
    with pytest.raises(ParameterError) as caught:
        RigConfig.from_flat({name: float(value) if '.' in value else int(value)})
    assert caught.value.name == name
    assert line == f'ERROR: {caught.value}' and line.startswith(f'ERROR: {start}'), line


def test_rig_config_takes_the_simulators_encodings_and_schemas() -> None:
    assert RigConfig(seed=-1).seed is None and RigConfig(initial_length=0.0).initial_length is None
    assert [spec.name for spec in SIMULATOR_PARAMETERS if spec.name in RIG_OPTIONS] == list(
        RIG_OPTIONS
    )
    with pytest.raises(ParameterError, match=r'^seed must be an integer, got 1.5$'):
        RigConfig(seed=1.5)  # type: ignore[arg-type]
    cutoff = RIG_OPTIONS['ideal_exciter.derivative_cutoff']
    (natural,) = (s for s in field_schemas(ExciterParameters, 'exciter') if 'natural' in s.name)
    assert (cutoff.minimum, cutoff.maximum) == (natural.minimum, natural.maximum)
    with pytest.raises(ParameterError, match=r'^ideal_exciter\.derivative_cutoff must be within'):
        CommandDerivativeEstimator(0.0)


ENGINE_REFUSALS = [
    ('lockstep.timeout', '0.0', 'lockstep.timeout must be within [0.01, 3600] s, got 0'),
    ('lockstep.period', '1e-06', 'lockstep.period must be within [1e-05, 10] s, got 1e-06'),
    ('lockstep.on_timeout', 'later', "lockstep.on_timeout must be one of wait, stop, got 'later'"),
    ('samples_per_wakeup', '51', 'samples_per_wakeup must be within [1, 50], got 51 (the most'),
    ('joint_states_rate', '2e5', 'joint_states_rate must be within [0.1, 100000] Hz, got 200000'),
    ('real_time_factor', '-1.0', 'real_time_factor must be within [0, 1000], got -1'),
]


@pytest.mark.parametrize(('name', 'value', 'start'), ENGINE_REFUSALS)
def test_the_simulator_and_its_engine_refuse_a_setting_with_the_same_line(
    name: str, value: str, start: str, runs: Runs
) -> None:
    node_run = runs[node('rig_simulator', f'{name}:={value}')]
    assert node_run.returncode == 1
    (line,) = output_lines(node_run)
    values = {spec.name: spec.default for spec in SIMULATOR_PARAMETERS}
    setting = value if name == 'lockstep.on_timeout' else float(value)
    values |= {'lockstep.enabled': True, name: setting}
    with pytest.raises(ParameterError) as caught:
        # the default lockstep.topics is the relative name, which the node resolves
        known = [topics.relative(topics.SPEED_COMMAND)]
        EngineSettings.from_values(values, 1000.0, known_topics=known)
    assert caught.value.name == name
    assert line == f'ERROR: {caught.value}' and line.startswith(f'ERROR: {start}'), line


@pytest.fixture(scope='module')
def runs(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Runs:
    """The processes of this module's selected tests, run in parallel before the first test."""
    runs = Runs(tmp_path_factory.mktemp('refusals'))
    by_test = {
        'test_offline_and_the_simulator_refuse_an_out_of_range_value_with_the_same_line': [
            c for name, value in OUT_OF_RANGE for c in out_of_range_commands(runs, name, value)
        ],
        'test_the_controller_refuses_travel_limits_like_offline': [*travel_commands(runs)],
        'test_an_integer_for_a_double_is_accepted_by_offline_as_by_the_schema': [
            integer_command(runs)
        ],
        'test_offline_refuses_a_run_too_large_for_the_machine_before_it_starts': [
            too_large_command(runs, args)[0] for args, _ in TOO_LARGE
        ],
        'test_a_refusal_prints_plain_numbers': [plain_numbers_command(runs)],
        'test_offline_and_the_signal_generator_refuse_an_excitation_with_the_same_line': [
            c
            for option, name, value in GENERATOR_REFUSALS
            for c in generator_commands(runs, option, name, value)
        ],
        'test_the_out_of_range_line_is_the_schemas': [*schema_line_commands(runs)],
        'test_offline_refuses_an_excitation_above_half_its_rate_as_the_generator_does': [
            *nyquist_commands(runs)
        ],
        'test_the_demo_refuses_an_excitation_amplitude_with_the_generators_line': [
            c
            for amplitude in DEMO_AMPLITUDES
            for c in demo_amplitude_commands(runs, amplitude)[:2]
        ],
        'test_the_controller_and_its_core_refuse_a_plan_value_with_the_schemas_line': [
            node('vfd_controller', f'{name}:={text}') for name, text, *_ in CONTROLLER_REFUSALS
        ],
        'test_the_simulator_and_rig_config_refuse_a_start_option_with_the_same_line': [
            node('rig_simulator', f'{name}:={value}') for name, value, _ in RIG_OPTION_REFUSALS
        ],
        'test_the_simulator_and_its_engine_refuse_a_setting_with_the_same_line': [
            node('rig_simulator', f'{name}:={value}') for name, value, _ in ENGINE_REFUSALS
        ],
    }
    runs.run_selected(request, by_test)
    return runs
