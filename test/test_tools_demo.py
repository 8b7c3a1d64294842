"""`demo`: the whole rig, a process per node, one run recorded, checked, and the physics shown."""

from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import subprocess
import time

import numpy as np
import pytest
from recording_support import every_message, first_difference
from ros_support import Command, Runs, installed_executable, run_in_parallel

from hoist_rig_sim import topics
from hoist_rig_sim.analysis import read_recording
from hoist_rig_sim.processes import parameter_arguments
from hoist_rig_sim.tools import demo

NODES = ('rig_simulator', 'vfd_controller', 'signal_generator', 'mcap_recorder')
DEMO_TIMEOUT_S = 300.0


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    """Run the installed demo once (about 50 s of real time); its stdout and bag."""
    from conftest import acquire_domain_env

    bag = tmp_path_factory.mktemp('demo') / 'bag'
    with acquire_domain_env() as env:
        result = subprocess.run(
            [str(installed_executable('demo')), '--bag', str(bag)],
            env=env, capture_output=True, text=True, timeout=DEMO_TIMEOUT_S, check=False,
        )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout, bag


def energy_change(output: str, kind: str, direction: str) -> float:
    match = re.search(rf'^{kind}\s+{direction} .* \(([+-]\d+) %\)$', output, re.MULTILINE)
    assert match, f'no {kind} {direction} line in:\n{output}'
    return float(match.group(1))


@pytest.mark.slow
def test_every_node_runs_in_its_own_process_and_stops_cleanly_on_sigint(
    demo_run: tuple[str, Path],
) -> None:
    output, bag = demo_run
    codes = dict(re.findall(r'(\w+) (-?\d+)', output.split('exit codes: ')[1].splitlines()[0]))
    assert codes == dict.fromkeys(NODES, '0')
    assert {path.stem for path in (bag.parent / 'bag_logs').iterdir()} == set(NODES)


@pytest.mark.slow
def test_the_summary_states_every_imu_sample_of_the_plan_and_the_end_lengths(
    demo_run: tuple[str, Path],
) -> None:
    output, _ = demo_run
    imu = re.search(
        r'^IMU: (\d+) of (\d+) samples of the ([\d.]+) s plan .* (\d+) gaps$', output, re.M
    )
    assert imu, output
    recorded, expected, duration, gaps = imu.groups()
    assert recorded == expected and gaps == '0'
    assert int(expected) == round(float(duration) * 1000.0)
    ends = re.findall(r'(down|up) \d ([\d.]+) m \(([+-][\d.]+) mm\)', output)
    assert [move for move, _, _ in ends] == ['down', 'up', 'down', 'up']
    assert all(abs(float(error)) <= 5.0 for _, _, error in ends)


@pytest.mark.slow
def test_bag_holds_every_imu_sample_one_period_apart(demo_run: tuple[str, Path]) -> None:
    _, bag = demo_run
    recording = read_recording(bag)
    spacing_ns = np.diff(recording.imu_stamp_ns)
    assert len(recording.imu_stamp_ns) > 40_000
    assert spacing_ns.min() == spacing_ns.max() == 1_000_000


@pytest.mark.slow
def test_free_cycle_loses_energy_going_down_and_gains_it_going_up(
    demo_run: tuple[str, Path],
) -> None:
    output, _ = demo_run
    assert energy_change(output, 'free', 'down') < -50
    assert energy_change(output, 'free', 'up') > +100


def resonance_passages(output: str) -> dict[str, tuple[float, float, float, float]]:
    """Forced run direction -> (f_1 crossing, fastest growth (s), amplitude before, after (mm))."""
    pattern = (
        r'^forced (down|up) .*\n\s+f_1 crosses [\d.]+ Hz at t = ([\d.]+) s; '
        r'.* grows fastest at t = ([\d.]+) s, ([\d.]+) -> ([\d.]+) mm'
    )
    found = re.findall(pattern, output, re.MULTILINE)
    passages = {m[0]: (float(m[1]), float(m[2]), float(m[3]), float(m[4])) for m in found}
    assert set(passages) == {'down', 'up'}, output
    return passages


@pytest.mark.slow
def test_forced_cycle_amplitude_grows_fastest_near_the_resonance_crossing(
    demo_run: tuple[str, Path],
) -> None:
    output, _ = demo_run
    passages = resonance_passages(output)
    crossing, growth, before, after = passages['down']
    assert abs(growth - crossing) < 1.0, output
    assert after > 3.0 * before, output
    # The up run starts with the free vibration the down passage left, and its own passage adds
    # to it with a relative phase of the integral of 2 pi (f_1 - F) over the time between the
    # passages (at the bottom f_1 - F is about 4.4 Hz: 2 pi every 0.23 s). Real-time timing moves
    # that phase, and so the amplitude after the up run: offline, a bottom pause of 1.90 ..
    # 2.10 s gives 0.87x .. 5.0x. Only the passage itself is asserted here; the lockstep test
    # asserts the growth, where the timing is exact.
    up_crossing, _, _, _ = passages['up']
    assert crossing < up_crossing, output


@pytest.fixture(scope='module')
def lockstep_runs(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[str, Path]]:
    """Two lockstep demos at once, each on a domain of its own: their stdout and bags.

    Lockstep makes each run's data independent of its timing, so the two need not wait for
    each other (each is mostly one core's chain of handshakes).
    """
    bags = [tmp_path_factory.mktemp(f'lockstep{k}') / 'bag' for k in range(2)]
    commands = [
        Command('demo', ('--lockstep', '--bag', str(bag)), ros=True, timeout=DEMO_TIMEOUT_S)
        for bag in bags
    ]
    results = run_in_parallel(commands)
    runs = []
    for command, bag in zip(commands, bags, strict=True):
        result = results[command]
        assert result.returncode == 0, result.stdout + result.stderr
        runs.append((result.stdout, bag))
    return runs


@pytest.mark.slow
def test_the_lockstep_demo_passes_the_same_checks_with_the_same_summary(
    lockstep_runs: list[tuple[str, Path]],
) -> None:
    output, _ = lockstep_runs[0]
    codes = dict(re.findall(r'(\w+) (-?\d+)', output.split('exit codes: ')[1].splitlines()[0]))
    assert codes == dict.fromkeys(('rig_simulator', 'vfd_controller', 'signal_generator'), '0')
    imu = re.search(r'^IMU: (\d+) of (\d+) samples .* (\d+) gaps$', output, re.MULTILINE)
    assert imu and imu[1] == imu[2] and imu[3] == '0', output
    assert energy_change(output, 'free', 'down') < -50
    assert energy_change(output, 'free', 'up') > +100
    passages = resonance_passages(output)
    crossing, growth, before, after = passages['down']
    assert abs(growth - crossing) < 1.0 and after > 3.0 * before, output
    # With lockstep timing the interference of the two passages is fixed (see the real-time test
    # above): with the demo's 2 s pause the up run leaves about 3x the amplitude it started with.
    _, _, before, after = passages['up']
    assert after > 1.5 * before, output


@pytest.mark.slow
def test_two_lockstep_demos_give_the_same_bag_message_for_message(
    lockstep_runs: list[tuple[str, Path]],
) -> None:
    (_, first), (_, second) = lockstep_runs
    # The rig stops at lockstep.duration (the plan and its margin), wherever SIGINT lands.
    assert first_difference(first, second) == ''
    messages = every_message(first)
    assert len(messages[topics.IMU]) >= 42_000, 'the plan and its margin'
    joints = [stamp for stamp, _ in messages[topics.JOINT_STATES]]
    assert joints == sorted(set(joints)), 'one joint state per stamp: no repeat recorded'


def children(pid: int) -> dict[str, int]:
    """Node name -> pid of each child process of `pid` that runs a node's executable."""
    found = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        for child in (task / 'children').read_text().split():
            argv = Path(f'/proc/{child}/cmdline').read_bytes().decode().split('\0')
            names = [Path(arg).name for arg in argv[:2]]  # the script, or python and the script
            found.update({name: int(child) for name in names if name in NODES})
    return found


@pytest.mark.slow
def test_a_node_that_dies_stops_the_demo_which_exits_1_naming_it(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    process = subprocess.Popen(
        [str(installed_executable('demo')), '--bag', str(tmp_path / 'bag')],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120.0
        while set(children(process.pid)) != set(NODES) and time.monotonic() < deadline:
            time.sleep(0.2)
        generator = children(process.pid)['signal_generator']
        os.kill(generator, signal.SIGKILL)
        out, err = process.communicate(timeout=60.0)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 1, out + err
    assert 'FAILED: signal_generator exited with code -9 before the plan ended' in err
    codes = dict(re.findall(r'(\w+) (-?\d+)', out.split('exit codes: ')[1].splitlines()[0]))
    assert set(codes) == set(NODES), 'every other node was stopped, and its exit code reported'


USAGE_ERRORS = [
    # --excitation-amplitude is the generator's amplitude, refused in the generator's words
    (['--excitation-amplitude', '-1'], 'ERROR: amplitude must be >= 0 m, got -1'),
    (['--excitation-amplitude', 'x'], "ERROR: amplitude must be a number, got 'x'"),
    (
        ['--excitation-amplitude', '0.01'],
        'ERROR: amplitude + |offset| = 0.01 m is beyond the exciter stroke '
        'exciter.stroke_limit = 0.005 m',
    ),
    (  # the generator's own parameters of the user's ROS arguments count
        ['--excitation-amplitude', '0.004', '--ros-args', '-p', 'offset:=0.002'],
        'ERROR: amplitude + |offset| = 0.006 m is beyond the exciter stroke',
    ),
    (
        ['--excitation-amplitude', '0.004', '--ros-args', '-p', 'exciter.stroke_limit:=0.003'],
        'exciter.stroke_limit = 0.003 m',
    ),
    (['--ros-args', '-p', 'model.modes:=0'], 'model.modes'),
    (['--no-such-option'], 'unrecognized arguments: --no-such-option'),
]


def usage_error_command(runs: Runs, arguments: list[str]) -> tuple[Command, Path]:
    folder = runs.folder('usage', *arguments)
    return Command('demo', ('--bag', str(folder / 'bag'), *arguments), ros=True), folder


def refused_parameters_command(runs: Runs) -> Command:
    bag = runs.folder('refused_parameters') / 'bag'
    arguments = ('--bag', str(bag), '--ros-args', '-p', 'exciter.damping_ratio:=-1.0')
    return Command('demo', arguments, ros=True, timeout=DEMO_TIMEOUT_S)


def existing_bag_command(runs: Runs) -> Command:
    bag = runs.folder('existing_bag') / 'bag'
    bag.mkdir(exist_ok=True)
    return Command('demo', ('--bag', str(bag)), ros=True)


@pytest.fixture(scope='module')
def runs(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Runs:
    """The demos that end at their start (usage errors, a refusing node), run at once up front."""
    runs = Runs(tmp_path_factory.mktemp('demo_errors'))
    by_test = {
        'test_usage_errors_exit_2_with_the_reason_and_start_nothing': [
            usage_error_command(runs, arguments)[0] for arguments, _ in USAGE_ERRORS
        ],
        'test_a_node_that_refuses_its_parameters_fails_the_demo_with_exit_1_naming_it': [
            refused_parameters_command(runs)
        ],
        'test_an_existing_bag_is_a_usage_error': [existing_bag_command(runs)],
    }
    runs.run_selected(request, by_test)
    return runs


def test_a_node_that_refuses_its_parameters_fails_the_demo_with_exit_1_naming_it(
    runs: Runs,
) -> None:
    result = runs[refused_parameters_command(runs)]
    assert result.returncode == 1, result.stdout + result.stderr
    assert 'FAILED: rig_simulator exited with code 1 before the plan ended' in result.stderr
    assert 'exciter.damping_ratio' in result.stderr


@pytest.mark.parametrize(('arguments', 'reason'), USAGE_ERRORS)
def test_usage_errors_exit_2_with_the_reason_and_start_nothing(
    runs: Runs, arguments: list[str], reason: str
) -> None:
    command, folder = usage_error_command(runs, arguments)
    result = runs[command]
    assert result.returncode == 2, result.stdout + result.stderr
    assert reason in result.stderr
    assert not (folder / 'bag_logs').exists()


def test_an_existing_bag_is_a_usage_error(runs: Runs) -> None:
    result = runs[existing_bag_command(runs)]
    assert result.returncode == 2
    assert 'exists already' in result.stderr


def test_ros_arguments_are_passed_on_and_strings_stay_strings() -> None:
    args = ['demo', '--bag', 'b', '--ros-args', '-p', 'a:=1', '--', '--x', '--ros-args', '-r', 'q']
    assert demo.ros_arguments(args) == ['--ros-args', '-p', 'a:=1', '--ros-args', '-r', 'q']
    assert parameter_arguments({'waveform': 'none', 'on': True, 'n': 2, 'x': 0.5}) == [
        '--ros-args', '-p', "waveform:='none'", '-p', 'on:=true', '-p', 'n:=2', '-p', 'x:=0.5',
    ]  # fmt: skip
