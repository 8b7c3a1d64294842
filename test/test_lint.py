"""The code is ruff clean (ament style: 99 columns, single quotes) and passes mypy (mypy.ini)."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parents[1]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, '-m', *args], cwd=REPO, capture_output=True, text=True, check=False
    )


def test_ruff_check_is_clean() -> None:
    result = run('ruff', 'check', '.')
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format_leaves_every_file_unchanged() -> None:
    result = run('ruff', 'format', '--check', '.')
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_accepts_the_whole_package() -> None:
    # mypy.ini: the numerical core strictly, nodes and tools with mypy's defaults.
    result = run('mypy', '--config-file', 'mypy.ini', 'hoist_rig_sim')
    assert result.returncode == 0, result.stdout + result.stderr
