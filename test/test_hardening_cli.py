"""No traceback for a user's error, outputs checked before a run, clean stops on SIGINT/SIGTERM.

Reproductions of issue 10 through the installed executables: `--ros-args --params-file
/nope.yaml`, a params file with a YAML syntax error and `-r badremap` printed an
`RCLInvalidROSArgsError` traceback in every node; `offline --plot` into a folder it cannot
write failed after the CSV was written; `frame_id:=""` was accepted; about 5 of 12 SIGINT stops
printed "publishing ... failed ... context is invalid" and "Failed to publish log message to
rosout".

The one-shot processes (refusals and usage errors) are started by the module's `runs` fixture,
all before the first test and several at once (each node on a domain of its own): they are
independent, and each test asserts on its own processes' output.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import os
from pathlib import Path
import signal
import subprocess
import time

import pytest
from ros_support import Command, GraphProbe, NodeProcess, Runs, acquire_domain_env, output_lines

NODES = ('rig_simulator', 'vfd_controller', 'signal_generator', 'mcap_recorder')
# each tool with its required arguments, so that the unknown option is the one error
TOOLS = {
    'offline': ['--profile', 'constant', '--csv', 'unused.csv'],
    'compare': ['unused_bag', '--against-model'],
    'repair_bag': ['unused_bag'],
    'paper_figures': [],
    'demo': [],
}


def unwritable_folder(tmp_path: Path) -> Path:
    """A folder this user cannot create files in (root ignores modes: /proc refuses anyone)."""
    if os.geteuid() == 0:
        return Path('/proc')
    folder = tmp_path / 'read_only'
    folder.mkdir(exist_ok=True)
    folder.chmod(0o555)
    return folder


BAD_YAML = 'rig_simulator:\n  ros__parameters:\n    gravity: [9.81\n'
EMPTY_NAMES = ['frame_id', 'joint_name']
MALFORMED_CASES = ['missing params file', 'YAML syntax error', 'bad remap']
UNKNOWN_ARGUMENTS = [
    (['--ros-args', '--no-such-flag'], '--no-such-flag'),
    (['--bogus'], '--bogus'),
]


def malformed_ros_args(runs: Runs, case: str) -> list[str]:
    return {
        'missing params file': ['--params-file', '/nope.yaml'],
        'YAML syntax error': ['--params-file', str(runs.root / 'broken.yaml')],
        'bad remap': ['-r', 'badremap'],
    }[case]


def malformed_command(runs: Runs, name: str, case: str) -> Command:
    return Command(name, ('--ros-args', *malformed_ros_args(runs, case)), ros=True)


def params_file_commands(runs: Runs) -> tuple[Command, Command]:
    folder = runs.folder('params_file')
    params = folder / 'rig.yaml'
    params.write_text('/**:\n  ros__parameters:\n    gravity: 1000.0\n')
    offline = (
        '--params-file', str(params), '--profile', 'constant', '--csv', str(folder / 'r.csv'),
    )  # fmt: skip
    return (
        Command('rig_simulator', ('--ros-args', '--params-file', str(params)), ros=True),
        Command('offline', offline),
    )


def yaml_error_command(runs: Runs) -> Command:
    csv = runs.folder('yaml_error') / 'r.csv'
    args = ('--params-file', str(runs.root / 'broken.yaml'), '--profile', 'constant')
    return Command('offline', (*args, '--csv', str(csv)))


def plot_command(runs: Runs) -> tuple[Command, Path, Path]:
    csv = runs.folder('plot') / 'run.csv'
    plot = unwritable_folder(runs.folder('plot')) / 'run.png'
    args = ('--profile', 'constant', '--duration', '0.1', '--csv', str(csv), '--plot', str(plot))
    return Command('offline', args), csv, plot


def folder_csv_command(runs: Runs) -> tuple[Command, Path]:
    folder = runs.folder('folder_csv')
    return Command('offline', ('--profile', 'constant', '--csv', str(folder))), folder


def empty_name_command(name: str) -> Command:
    return Command('rig_simulator', ('--ros-args', '-p', f'{name}:=""'), ros=True)


@pytest.fixture(scope='module')
def runs(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Runs:
    """The one-shot processes of this module's selected tests, run in parallel up front."""
    runs = Runs(tmp_path_factory.mktemp('cli'))
    (runs.root / 'broken.yaml').write_text(BAD_YAML)
    by_test = {
        'test_malformed_ros_arguments_give_one_line_and_exit_2': [
            malformed_command(runs, name, case)
            for name in (*NODES, 'demo')
            for case in MALFORMED_CASES
        ],
        'test_an_unknown_ros_flag_and_an_unknown_option_give_one_line_and_exit_2': [
            Command(name, tuple(args), ros=True) for name in NODES for args, _ in UNKNOWN_ARGUMENTS
        ],
        'test_every_tool_reports_a_bad_option_in_one_line_with_exit_2': [
            Command(name, (*TOOLS[name], '--no-such-option'), ros=True) for name in TOOLS
        ],
        'test_a_bad_value_in_a_params_file_is_refused_in_one_line': [*params_file_commands(runs)],
        'test_a_params_file_with_a_yaml_error_is_named_by_offline_in_one_line': [
            yaml_error_command(runs)
        ],
        'test_offline_checks_the_plot_is_writable_before_it_writes_the_csv': [
            plot_command(runs)[0]
        ],
        'test_offline_refuses_a_folder_as_its_csv': [folder_csv_command(runs)[0]],
        'test_an_empty_frame_or_joint_name_is_refused': [
            empty_name_command(name) for name in EMPTY_NAMES
        ],
    }
    runs.run_selected(request, by_test)
    return runs


@pytest.mark.parametrize('name', (*NODES, 'demo'))
@pytest.mark.parametrize('case', MALFORMED_CASES)
def test_malformed_ros_arguments_give_one_line_and_exit_2(
    name: str, case: str, runs: Runs
) -> None:
    ros_args = malformed_ros_args(runs, case)
    result = runs[malformed_command(runs, name, case)]
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr
    (line,) = output_lines(result)
    assert line.startswith('ERROR: invalid ROS arguments: ')
    assert ros_args[-1] in line  # it names what is wrong
    assert ', at /' not in line  # no rcl source locations


@pytest.mark.parametrize('name', NODES)
def test_an_unknown_ros_flag_and_an_unknown_option_give_one_line_and_exit_2(
    name: str, runs: Runs
) -> None:
    for args, named in UNKNOWN_ARGUMENTS:
        result = runs[Command(name, tuple(args), ros=True)]
        assert result.returncode == 2
        (line,) = output_lines(result)
        assert line.startswith('ERROR: ') and named in line


@pytest.mark.parametrize('name', TOOLS)
def test_every_tool_reports_a_bad_option_in_one_line_with_exit_2(name: str, runs: Runs) -> None:
    result = runs[Command(name, (*TOOLS[name], '--no-such-option'), ros=True)]
    assert result.returncode == 2
    (line,) = output_lines(result)
    assert line.startswith('ERROR: ') and '--no-such-option' in line and '--help' in line


def test_a_bad_value_in_a_params_file_is_refused_in_one_line(runs: Runs) -> None:
    node, offline = (runs[command] for command in params_file_commands(runs))
    assert node.returncode == offline.returncode == 1
    assert (
        output_lines(node)
        == output_lines(offline)
        == ['ERROR: gravity must be within [0.1, 30] m/s^2, got 1000']
    )


def test_a_params_file_with_a_yaml_error_is_named_by_offline_in_one_line(runs: Runs) -> None:
    result = runs[yaml_error_command(runs)]
    assert result.returncode == 1
    (line,) = output_lines(result)
    assert line.startswith(f'ERROR: {runs.root / "broken.yaml"}: invalid YAML at line ')


def test_offline_checks_the_plot_is_writable_before_it_writes_the_csv(runs: Runs) -> None:
    command, csv, plot = plot_command(runs)
    result = runs[command]
    assert result.returncode == 1
    (line,) = output_lines(result)
    assert line.startswith(f'ERROR: --plot {plot}: cannot write in ')
    assert not csv.exists()


def test_offline_refuses_a_folder_as_its_csv(runs: Runs) -> None:
    command, folder = folder_csv_command(runs)
    result = runs[command]
    assert result.returncode == 1
    assert output_lines(result) == [f'ERROR: --csv {folder}: is a folder, expected a file']


@pytest.mark.parametrize('name', EMPTY_NAMES)
def test_an_empty_frame_or_joint_name_is_refused(name: str, runs: Runs) -> None:
    result = runs[empty_name_command(name)]
    assert result.returncode == 1
    assert output_lines(result) == [f'ERROR: {name} must not be empty']


# What a node logs while it runs short of CPU (the suite runs beside a busy core): reported, as it
# must be, and not an error of the stop.
LOAD_WARNINGS = ('output late: ',)  # signal_generator, msg_docs/signal_generator.md
STOPS = [(name, sig) for name in NODES for sig in (signal.SIGINT, signal.SIGTERM)]
STOPS += [('rig_simulator', signal.SIGINT)] * 4 + [('rig_simulator', signal.SIGTERM)] * 2


def stop_once(name: str, sig: signal.Signals, folder: Path) -> tuple[bool, int | None, str]:
    """Start `name` on a domain of its own; once it is in the graph and publishing, send `sig`.

    Returns whether it joined the graph, its exit code (None: it did not end within 10 s of the
    signal and was killed) and its output.
    """
    args = ['--ros-args', '-p', f'bag_path:={folder / "bag"}'] if name == 'mcap_recorder' else []
    with acquire_domain_env() as env:
        env['PYTHONUNBUFFERED'] = '1'
        with NodeProcess(name, args, env) as node:
            with GraphProbe(domain_id=int(env['ROS_DOMAIN_ID'])) as probe:
                joined = bool(probe.spin_until(lambda: name in probe.node_names(), 20.0))
            code: int | None = None
            if joined:
                time.sleep(0.5)  # publishing, its threads running
                node.process.send_signal(sig)
                try:
                    code = node.process.wait(timeout=10.0)
                except subprocess.TimeoutExpired:
                    code = None
            if code is None:
                node.process.kill()
                node.process.wait()
            return joined, code, node.output()


@pytest.fixture(scope='module')
def stops(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> dict[int, tuple[bool, int | None, str]]:
    """The selected cases of STOPS, as many at once as this process may use cores."""
    folder = tmp_path_factory.mktemp('stops')
    cases = sorted(
        item.callspec.params['case']
        for item in request.session.items
        if getattr(item, 'module', None) is request.module
        and getattr(item, 'originalname', '') == STOP_TEST
    )
    with ThreadPoolExecutor(max_workers=len(os.sched_getaffinity(0))) as pool:
        results = pool.map(lambda k: stop_once(*STOPS[k], folder / str(k)), cases)
        return dict(zip(cases, results, strict=True))


STOP_TEST = 'test_sigint_and_sigterm_stop_every_node_with_exit_0_and_no_error_line'


@pytest.mark.parametrize(
    ('case', 'name', 'sig'),
    [(k, name, sig) for k, (name, sig) in enumerate(STOPS)],
    ids=[f'{name}-{sig.name}-{k}' for k, (name, sig) in enumerate(STOPS)],
)
def test_sigint_and_sigterm_stop_every_node_with_exit_0_and_no_error_line(
    case: int, name: str, sig: signal.Signals, stops: dict[int, tuple[bool, int | None, str]]
) -> None:
    joined, code, output = stops[case]
    assert joined, output
    assert code == 0, output
    noisy = [
        line
        for line in output.splitlines()
        if not line.startswith('[INFO]')
        and not (line.startswith('[WARN]') and any(w in line for w in LOAD_WARNINGS))
    ]
    assert noisy == [], output
