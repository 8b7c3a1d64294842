"""`study`'s refusals through the installed executable, each before any case runs.

One line, the contract's exit code, and nothing run (no cluster started, no part written).
"""

from __future__ import annotations

from pathlib import Path
import subprocess
import textwrap

import pytest
from ros_support import Command, run_in_parallel
from study_support import study_command, study_env

GOOD = """
scenario: {profile: constant, duration: 0.1}
axes:
  car.mass: {values: [10.0, 20.0]}
"""

CASES = {
    'not_yaml': ('axes: {car.mass: [1, 2\n', [], 2, 'not valid YAML at line 2'),
    'unknown_parameter': (
        'axes:\n  car.weight: {values: [1.0]}\n',
        [],
        1,
        "axis 'car.weight': unknown parameter",
    ),
    'out_of_range': (
        'axes:\n  car.mass: {values: [10.0, 2.0e+4]}\n',
        [],
        1,
        'axis car.mass: car.mass must be within [0.001, 10000] kg, got 20000',
    ),
    'unwritable_out': (GOOD, ['under_a_file'], 1, 'is not a folder'),
    'existing_out': (GOOD, ['existing'], 1, 'exists and is not empty; give --resume'),
    'resume_nothing': (GOOD, ['--resume'], 1, '--resume: no study to resume in'),
    'both_places': (
        GOOD,
        ['--workers', '1', '--scheduler', 'tcp://127.0.0.1:1'],
        2,
        'not allowed',
    ),
    'no_workers': (GOOD, ['--workers', '0'], 2, 'expected an integer >= 1, got 0'),
    'no_scheduler': (
        GOOD,
        ['--scheduler', 'tcp://127.0.0.1:9'],
        1,
        'cannot reach the Dask scheduler at',
    ),
}


def command(tmp_path: Path, name: str) -> Command:
    text, extra, _, _ = CASES[name]
    config = tmp_path / name / 'study.yaml'
    config.parent.mkdir()
    config.write_text(textwrap.dedent(text))
    out = tmp_path / name / 'out'
    if 'under_a_file' in extra:
        (tmp_path / name / 'file').write_text('')
        out = tmp_path / name / 'file' / 'out'
        extra = []
    if 'existing' in extra:
        out.mkdir()
        (out / 'results.csv').write_text('earlier work\n')
        extra = []
    return Command('study', (str(config), '--out', str(out), *extra))


@pytest.fixture(scope='module')
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp('refusals')


@pytest.fixture(scope='module')
def results(folder: Path) -> dict[str, subprocess.CompletedProcess[str]]:
    """Every refusal's run, in parallel (each is a process's start-up)."""
    commands = {name: command(folder, name) for name in CASES}
    outputs = run_in_parallel(commands.values())
    return {name: outputs[cmd] for name, cmd in commands.items()}


@pytest.mark.parametrize('name', CASES)
def test_a_refused_study_says_why_in_one_line_and_runs_nothing(
    name: str, results: dict[str, subprocess.CompletedProcess[str]], folder: Path
) -> None:
    result = results[name]
    _, _, code, expected = CASES[name]
    folder = folder / name
    assert result.returncode == code, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert result.stderr.startswith('ERROR: ')
    assert expected in result.stderr
    assert 'cases in' not in result.stdout  # no cluster was started
    assert not list(folder.glob('**/batch-*.parquet'))


def test_an_existing_folder_keeps_what_it_held(
    results: dict[str, subprocess.CompletedProcess[str]], folder: Path
) -> None:
    folder = folder / 'existing_out' / 'out'
    assert results['existing_out'].returncode == 1
    assert (folder / 'results.csv').read_text() == 'earlier work\n'
    assert sorted(path.name for path in folder.iterdir()) == ['results.csv']


def test_help_names_the_options_and_exit_codes() -> None:
    result = subprocess.run(
        [*study_command('--help')], capture_output=True, text=True, env=study_env(), check=False
    )
    assert result.returncode == 0
    text = ' '.join(result.stdout.split())
    for option in ('--out', '--workers', '--scheduler', '--resume', 'Exit 0: every case ran'):
        assert option in text
