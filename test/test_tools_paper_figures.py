"""`paper_figures`: the runs behind Figs. 5-10 show the paper's findings; the PNGs are written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hoist_rig_sim.model.galerkin import RopeModel
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.tools import paper_figures

FIGURES = [
    'fig5_motion.png',
    'fig6_free_down.png',
    'fig7_free_up.png',
    'fig8_energy.png',
    'fig9_forced_down.png',
    'fig10_forced_up.png',
]


@pytest.fixture(scope='module')
def runs() -> paper_figures.PaperRuns:
    params = RigParameters().with_overrides({'model.nonlinearity': 'kirchhoff'})
    return paper_figures.run_all(params, initial_amplitude=1e-3, rest=0.5, rate=500.0)


def test_free_runs_lose_energy_going_down_and_gain_it_going_up(
    runs: paper_figures.PaperRuns,
) -> None:
    assert runs.free_down.energy[-1] < 0.5 * runs.free_down.energy[0]
    assert runs.free_up.energy[-1] > 2.0 * runs.free_up.energy[0]


def test_forcing_frequency_is_crossed_by_the_first_natural_frequency(
    runs: paper_figures.PaperRuns,
) -> None:
    model = RopeModel(RigParameters())
    travel = RigParameters().travel
    f_top = model.natural_frequencies(travel.min_length)[0]
    f_bottom = model.natural_frequencies(travel.max_length)[0]
    assert f_bottom < runs.excitation_frequency < f_top
    assert 0.5 * 5e-4 < np.max(np.abs(runs.forced_down.e)) <= 5e-4


def test_command_writes_the_six_figures(tmp_path: Path) -> None:
    code = paper_figures.main(
        ['--out-dir', str(tmp_path), '--rate', '200', '--rest', '0.2', '-p', 'model.modes:=2']
    )
    assert code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(FIGURES)
    for name in FIGURES:
        assert (tmp_path / name).read_bytes()[:4] == b'\x89PNG'


def test_bad_parameter_is_named_and_nothing_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert paper_figures.main(['--out-dir', str(tmp_path), '-p', 'car.mass:=0']) == 1
    assert 'car.mass' in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
