"""`offline`: the CONTRACT's command line, its CSV, and its refusals."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
import subprocess

import numpy as np
import pytest
from ros_support import installed_executable

from hoist_rig_sim.model.excitation import SineExcitation
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import paper_up
from hoist_rig_sim.model.simulate import simulate
from hoist_rig_sim.tools import offline

CONTRACT_COLUMNS = ['t', 'l', 'v', 'a', 'e', 'y_sensor', 'accel_sensor', 'energy']


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline='') as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


def test_csv_has_the_contract_columns_one_row_per_sample(tmp_path: Path) -> None:
    out = tmp_path / 'const.csv'
    code = offline.main(
        [
            '--profile',
            'constant',
            '--length',
            '2.0',
            '--duration',
            '0.5',
            '--rate',
            '200',
            '--excitation-amplitude',
            '1e-4',
            '--excitation-frequency',
            '3',
            '--csv',
            str(out),
        ]
    )
    header, data = read_csv(out)
    assert code == 0
    assert header == CONTRACT_COLUMNS
    assert data.shape == (101, 8)
    np.testing.assert_allclose(data[:, 0], np.arange(101) / 200.0)
    np.testing.assert_allclose(data[:, 1], 2.0)
    np.testing.assert_allclose(data[:, 4], 1e-4 * np.sin(2 * np.pi * 3 * data[:, 0]), atol=1e-15)


def test_up_run_equals_the_library_run_with_the_same_parameters(tmp_path: Path) -> None:
    out = tmp_path / 'up.csv'
    args = [
        '--profile',
        'up',
        '-p',
        'model.modes:=6',
        '-p',
        'model.nonlinearity:=none',
        '--initial-amplitude',
        '1e-3',
        '--excitation-amplitude',
        '5e-4',
        '--duration',
        '2.0',
        '--csv',
        str(out),
    ]
    assert offline.main(args) == 0
    _, data = read_csv(out)
    params = RigParameters().with_overrides({'model.modes': 6, 'model.nonlinearity': 'none'})
    expected = simulate(
        params,
        paper_up(params),
        SineExcitation(amplitude=5e-4, frequency=0.5),
        duration=2.0,
        rate=1000.0,
        initial_amplitude=1e-3,
    )
    np.testing.assert_allclose(data[:, 1], expected.l, rtol=1e-11)
    np.testing.assert_allclose(data[:, 5], expected.y_sensor, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(data[:, 6], expected.accel_sensor, rtol=1e-9, atol=1e-12)
    assert data[-1, 1] < data[0, 1], 'the up run shortens the rope'


def test_csv_text_is_the_csv_modules_with_12_significant_digits(tmp_path: Path) -> None:
    out = tmp_path / 'up.csv'
    result = simulate(
        RigParameters(),
        paper_up(RigParameters()),
        SineExcitation(amplitude=5e-4, frequency=12.0),
        duration=1.5,
        rate=1000.0,
        initial_amplitude=1e-3,
    )
    result.to_csv(out)
    expected = io.StringIO(newline='')
    writer = csv.writer(expected)
    writer.writerow(CONTRACT_COLUMNS)
    for row in zip(*(getattr(result, name) for name in CONTRACT_COLUMNS), strict=True):
        writer.writerow([f'{value:.12g}' for value in row])
    assert out.read_bytes() == expected.getvalue().encode()
    assert len(out.read_text().splitlines()) == 1 + 1501


def test_default_duration_is_the_motion_plus_one_second(tmp_path: Path) -> None:
    out = tmp_path / 'down.csv'
    assert offline.main(['--profile', 'down', '--rate', '50', '--csv', str(out)]) == 0
    _, data = read_csv(out)
    travel = RigParameters().travel
    assert data[-1, 0] == pytest.approx(8.648 + 1.0, abs=0.02)
    assert data[-1, 1] == pytest.approx(travel.max_length)


def test_plot_writes_a_png_with_the_mode_the_umask_gives(tmp_path: Path) -> None:
    png = tmp_path / 'run.png'
    previous_umask = os.umask(0o022)
    args = [
        '--profile',
        'constant',
        '--duration',
        '0.2',
        '--csv',
        str(tmp_path / 'r.csv'),
        '--plot',
        str(png),
    ]
    try:
        assert offline.main(args) == 0
    finally:
        os.umask(previous_umask)
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert png.stat().st_mode & 0o777 == 0o644, 'not the 0600 of a temporary file'


@pytest.mark.parametrize(
    ('args', 'named'),
    [
        (['--profile', 'constant', '--length', '9'], '--length'),
        (['--profile', 'down', '-p', 'rope.linear_density:=-1'], 'rope.linear_density'),
        (['--profile', 'down', '-p', 'rope.bogus:=1'], 'rope.bogus'),
        (['--profile', 'down', '-p', 'model.modes:=0'], 'model.modes'),
        (['--profile', 'down', '--rate', '0'], 'rate'),
        (['--profile', 'down', '--params-file', '/nonexistent.yaml'], '/nonexistent.yaml'),
    ],
)
def test_bad_input_is_named_and_an_existing_csv_is_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], named: str
) -> None:
    out = tmp_path / 'kept.csv'
    out.write_text('previous good run\n')
    assert offline.main([*args, '--csv', str(out)]) == 1
    assert named in capsys.readouterr().err
    assert out.read_text() == 'previous good run\n'
    assert list(tmp_path.iterdir()) == [out], 'no temporary file is left behind'


def test_installed_executable_runs_as_ros2_run_would(tmp_path: Path) -> None:
    out = tmp_path / 'installed.csv'
    result = subprocess.run(
        [
            str(installed_executable('offline')),
            '--profile',
            'constant',
            '--duration',
            '0.1',
            '--csv',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert read_csv(out)[0] == CONTRACT_COLUMNS
