"""`identify`: it finds a known car mass in a recorded bag; usage errors exit 2 before any run."""

from __future__ import annotations

import json
from pathlib import Path
import subprocess

from compare_support import short_config
import pytest
from ros_support import installed_executable

from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.rig.simulation import RigConfig
from hoist_rig_sim.studies import cluster
from hoist_rig_sim.tools import identify
from hoist_rig_sim.tools.reference_bags import scenario, write_scenario

RECORDED_MASS = 12.0  # kg; the default is 15 kg
TOLERANCE = 0.02  # of the mass, with the default sensor noise (issue 15)


@pytest.fixture(scope='module')
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The simulator's own bag of a forced run on the short travel, car.mass:=12, noise on."""
    base = short_config()
    rig = RigParameters.from_flat(base.rig.to_flat() | {'car.mass': RECORDED_MASS})
    path = tmp_path_factory.mktemp('identify') / 'mass_12'
    write_scenario(scenario('forced_down'), path, config=RigConfig(rig=rig))
    return path


@pytest.mark.slow
def test_the_recorded_car_mass_is_found_from_the_default_on_two_workers(
    bag: Path, tmp_path: Path
) -> None:
    out, report = tmp_path / 'fit.json', tmp_path / 'report'
    code = identify.main(
        [str(bag), '--fit', 'car.mass', '--workers', '2', '--json', str(out), '--report',
         str(report)]
    )  # fmt: skip
    assert code == 0
    figures = json.loads(out.read_text())
    assert figures['start'] == {'car.mass': 15.0}  # the default, not the bag's recorded 12
    assert abs(figures['fitted']['car.mass'] - RECORDED_MASS) <= TOLERANCE * RECORDED_MASS
    assert figures['standard_error']['car.mass'] > 0.0
    rms = figures['normalised_rms_error']
    assert rms['after'] < 0.1 * rms['before']
    assert figures['converged'] is True
    for name in ('report.md', 'fit.png', 'progress.png'):
        assert (report / name).stat().st_size > 0
    assert 'car.mass' in (report / 'report.md').read_text()


@pytest.fixture
def no_cluster(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if identify gets as far as starting a cluster (and so a model run)."""

    def refuse(**_: object) -> None:
        raise AssertionError('a cluster was started')

    monkeypatch.setattr(cluster, 'open_client', refuse)


@pytest.mark.parametrize(
    ('args', 'words'),
    [
        (['--fit', 'car.colour'], 'car.colour'),
        (['--fit', 'model.modes'], 'not a real-valued rig parameter'),
        (['--fit', 'car.mass,car.mass'], 'twice'),
        (['--fit', 'car.mass', '--bounds', 'car.mass=20:10'], 'LO < HI'),
        (['--fit', 'car.mass', '--bounds', 'car.mass=5'], 'NAME=LO:HI'),
        (['--fit', 'car.mass', '--bounds', 'car.mass=a:b'], 'numbers'),
        (['--fit', 'car.mass', '--bounds', 'car.mass=-5:20'], 'car.mass'),
        (['--fit', 'car.mass', '--bounds', 'rope.diameter=1:2'], 'does not name'),
        (['--fit', 'car.mass', '-p', 'car.mass:=-1'], 'car.mass'),
    ],
)
def test_bad_names_and_bounds_exit_2_before_any_model_run(
    bag: Path,
    no_cluster: None,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    words: str,
) -> None:
    code = identify.main([str(bag), *args])
    error = capsys.readouterr().err.strip()
    assert code == 2
    assert words in error
    assert len(error.splitlines()) == 1


def test_an_unreadable_bag_exits_2(
    tmp_path: Path, no_cluster: None, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / 'empty').mkdir()
    for path in (tmp_path / 'empty', tmp_path / 'missing'):
        assert identify.main([str(path), '--fit', 'car.mass']) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    'args', [[], ['{bag}'], ['{bag}', '--fit', 'car.mass', '--workers', '0'],
             ['{bag}', '--fit', 'car.mass', '--workers', '2', '--scheduler', 'tcp://x:1']]
)  # fmt: skip
def test_usage_errors_exit_2(bag: Path, no_cluster: None, args: list[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        identify.main([arg.format(bag=bag) for arg in args])
    assert caught.value.code == 2


def test_installed_executable_answers_help() -> None:
    result = subprocess.run(
        [str(installed_executable('identify')), '--help'],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert '--fit' in result.stdout
    assert '--scheduler' in result.stdout
