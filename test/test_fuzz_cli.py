"""Fuzz: random parameter values and random options never give a traceback or a hang.

Seeded and bounded. `offline` runs in this process (its `main`, as the installed script calls
it) for many cases and as the installed executable for a few; the nodes start from their
installed executables with random `-p` values (start-up only: they either refuse in one line and
exit 1, or start and stop cleanly on SIGINT), several at once, each on a domain of its own.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import os
from pathlib import Path
import random
import signal
import subprocess

import pytest
from ros_support import Command, acquire_domain_env, installed_executable, run_in_parallel

from hoist_rig_sim.model.parameters import RIG_SCHEMAS
from hoist_rig_sim.nodes.rig_simulator import PARAMETERS as SIMULATOR_PARAMETERS
from hoist_rig_sim.nodes.vfd_controller import PARAMETERS as CONTROLLER_PARAMETERS
from hoist_rig_sim.tools import offline

SEED = 20261215
OFFLINE_CASES = 60
OFFLINE_EXECUTABLE_CASES = 4
NODE_CASES = 4
START_TIMEOUT_S = 8.0  # a refusal comes within the start-up; a node still up has started


def random_value(rng: random.Random, schema: object) -> str:
    """A value as a user might type it after NAME:=, often wrong."""
    minimum = getattr(schema, 'minimum', None)
    maximum = getattr(schema, 'maximum', None)
    choices = getattr(schema, 'choices', ())
    candidates = [
        'nan', '.inf', '-.inf', 'abc', '""', 'true', '[1, 2]', '1e400', '-1', '0',
        str(rng.choice([-1, 1]) * 10 ** rng.uniform(-12, 12)), str(rng.randint(-10**6, 10**6)),
    ]  # fmt: skip
    if minimum is not None and maximum is not None:
        low, high = float(minimum), float(maximum)
        candidates += [repr(rng.uniform(low, high))] * 4  # often valid
        candidates += [repr(high * 1.5 + 1), repr(low - 1.0)]
    if choices:
        candidates += list(choices) * 2 + ['not_a_choice']
    return rng.choice(candidates)


def random_offline_arguments(rng: random.Random, csv: Path) -> list[str]:
    args = ['--profile', rng.choice(['down', 'up', 'constant', 'sideways'])]
    numbers = ['0', '-1', '1e-3', '0.05', '2', '1e9', 'nan', 'inf', '1e308', 'x', '']
    options = {
        '--length': [*numbers, '1.5'],
        '--excitation-amplitude': [*numbers, '5e-4'],
        '--excitation-frequency': [*numbers, '10'],
        '--initial-amplitude': [*numbers, '1e-3', '0.03'],
        '--duration': [*numbers, '0.05', '0.1'],
        '--rate': [*numbers, '200', '1000'],
        '--speed-profile': ['trapezoidal', 's_curve', 'cubic'],
        '--method': ['fixed', 'reference', 'euler'],
    }
    for option in rng.sample(sorted(options), rng.randint(0, 4)):
        args += [option, rng.choice(options[option])]
    if '--duration' not in args or rng.random() < 0.5:
        args += ['--duration', '0.05']  # keep most runs short
    for schema in rng.sample(RIG_SCHEMAS, rng.randint(0, 3)):
        args += ['-p', f'{schema.name}:={random_value(rng, schema)}']
    if rng.random() < 0.1:
        args += ['-p', rng.choice(['gravity', 'nope:=1', ':=3', 'gravity:=[9.8'])]
    if rng.random() < 0.1:
        args += [rng.choice(['--bogus', '-x', '--params-file'])]
    return [*args, '--csv', str(csv)]


def check_one_line_or_success(code: int, output: str, *, command: list[str]) -> None:
    assert 'Traceback' not in output, (command, output)
    lines = [line for line in output.splitlines() if line.strip()]
    if code == 0:
        return
    assert code in (1, 2), (command, code, output)
    errors = [line for line in lines if line.startswith('ERROR: ')]
    assert len(errors) == 1, (command, output)


def test_offline_never_gives_a_traceback_for_random_arguments(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = random.Random(SEED)
    outcomes = {0: 0, 1: 0, 2: 0}
    for case in range(OFFLINE_CASES):
        args = random_offline_arguments(rng, tmp_path / f'run_{case}.csv')
        try:
            code = offline.main(args)
        except SystemExit as stop:  # argparse: usage errors
            code = int(stop.code or 0)
        captured = capsys.readouterr()
        check_one_line_or_success(code, captured.out + captured.err, command=args)
        outcomes[code] += 1
    assert outcomes[0] and outcomes[1] and outcomes[2], outcomes  # the fuzz reached all three


def test_the_installed_offline_never_gives_a_traceback(tmp_path: Path) -> None:
    rng = random.Random(SEED + 1)
    cases = [
        random_offline_arguments(rng, tmp_path / f'run_{case}.csv')
        for case in range(OFFLINE_EXECUTABLE_CASES)
    ]
    commands = [Command('offline', tuple(args)) for args in cases]
    results = run_in_parallel(commands)  # independent: several at once
    for args, command in zip(cases, commands, strict=True):
        result = results[command]
        check_one_line_or_success(result.returncode, result.stdout + result.stderr, command=args)


def start_up(command: list[str]) -> tuple[int, str, bool]:
    """Run a node until it refuses or has started (then SIGINT); exit code, output, started.

    On a ROS_DOMAIN_ID of its own, so that several start at once without meeting.
    """
    with acquire_domain_env() as env:
        env['PYTHONUNBUFFERED'] = '1'
        process = subprocess.Popen(
            command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        started = False
        try:
            out, err = process.communicate(timeout=START_TIMEOUT_S)
        except subprocess.TimeoutExpired:  # it started: a clean stop is required
            started = True
            process.send_signal(signal.SIGINT)
            out, err = process.communicate(timeout=15.0)
        finally:
            if process.poll() is None:
                process.kill()
                process.communicate()
    return process.returncode, out + err, started


@pytest.mark.parametrize(
    ('name', 'specs'),
    [('rig_simulator', SIMULATOR_PARAMETERS), ('vfd_controller', CONTROLLER_PARAMETERS)],
)
def test_nodes_refuse_random_parameters_in_one_line_or_start_and_stop_cleanly(
    name: str, specs: tuple
) -> None:
    rng = random.Random(f'{SEED}-{name}')
    tunable = [spec for spec in specs if spec.kind in (int, float, str, bool)]
    cases = []
    for _ in range(NODE_CASES):
        args = ['--ros-args']
        for spec in rng.sample(tunable, rng.randint(1, 3)):
            args += ['-p', f'{spec.name}:={random_value(rng, spec)}']
        cases.append(args)
    commands = [[str(installed_executable(name)), *args] for args in cases]
    with ThreadPoolExecutor(max_workers=len(os.sched_getaffinity(0))) as pool:
        outcomes = list(pool.map(start_up, commands))  # independent: several at once
    for args, (code, output, started) in zip(cases, outcomes, strict=True):
        if started:
            assert code == 0, (args, output)
        check_one_line_or_success(code, output, command=args)
