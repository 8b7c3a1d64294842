"""The installed layout, exactly as `ros2 run hoist_rig_sim <exe>` resolves it."""

from __future__ import annotations

import os
from pathlib import Path

from ament_index_python.packages import get_package_prefix, get_package_share_directory
from contract import EXECUTABLES, EXTRA_EXECUTABLES
import pytest
from ros_support import PACKAGE, Command, Runs, installed_executable

REPO = Path(__file__).resolve().parents[1]


def test_the_ament_index_knows_the_package() -> None:
    prefix = Path(get_package_prefix(PACKAGE))
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file()


@pytest.mark.parametrize('name', EXECUTABLES + EXTRA_EXECUTABLES)
def test_every_contract_executable_is_installed_in_lib_package(name: str) -> None:
    path = installed_executable(name)
    assert path.is_file(), f'{path} is missing'
    assert os.access(path, os.X_OK), f'{path} is not executable'


@pytest.fixture(scope='module')
def runs(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Runs:
    """Every executable's --help, run in parallel up front (each on a domain of its own)."""
    runs = Runs(tmp_path_factory.mktemp('help'))
    helps = [Command(name, ('--help',), ros=True) for name in EXECUTABLES + EXTRA_EXECUTABLES]
    runs.run_selected(request, {'test_every_executable_answers_help': helps})
    return runs


@pytest.mark.parametrize('name', EXECUTABLES + EXTRA_EXECUTABLES)
def test_every_executable_answers_help(name: str, runs: Runs) -> None:
    result = runs[Command(name, ('--help',), ros=True)]
    assert result.returncode == 0, result.stderr
    assert 'usage:' in result.stdout


def test_package_xml_and_config_are_installed_in_share() -> None:
    share = Path(get_package_share_directory(PACKAGE))
    assert (share / 'package.xml').read_text() == (REPO / 'package.xml').read_text()
    configs = sorted(p.name for p in (REPO / 'config').glob('*.yaml'))
    assert configs, 'config/ holds no parameter file'
    for name in configs:
        assert (share / 'config' / name).read_text() == (REPO / 'config' / name).read_text()


def test_msg_docs_are_installed_in_share() -> None:
    share = Path(get_package_share_directory(PACKAGE))
    docs = sorted(p.name for p in (REPO / 'msg_docs').glob('*.md'))
    assert docs, 'msg_docs/ is empty'
    assert sorted(p.name for p in (share / 'msg_docs').glob('*.md')) == docs
