"""A batch run here (no Dask): its rows, a faulted case as a row, and the progress lines."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
import textwrap

import numpy as np
import pytest

from hoist_rig_sim.errors import ModelDivergenceError
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.simulate import simulate
from hoist_rig_sim.studies.batches import Batch, run_batch
from hoist_rig_sim.studies.cases import build_cases
from hoist_rig_sim.studies.config import load_study
from hoist_rig_sim.studies.metrics import METRICS, case_metrics
from hoist_rig_sim.studies.progress import Progress


def test_a_batch_gives_each_case_the_metrics_of_its_own_run(tmp_path: Path) -> None:
    path = tmp_path / 'study.yaml'
    path.write_text(
        textwrap.dedent(
            """
            scenario:
              profile: constant
              length: 2.0
              excitation: {amplitude: 1.0e-4, frequency: 9.0}
              initial_amplitude: 1.0e-3
              duration: 0.5
            axes:
              car.mass: {values: [10.0, 20.0]}
              length: {values: [1.0, 2.0]}
            """
        )
    )
    cases = build_cases(load_study(path))
    output = run_batch(Batch(0, tuple(cases)))
    assert [row['case'] for row in output.rows] == [0, 1, 2, 3]
    for case, row in zip(cases, output.rows, strict=True):
        run = simulate(
            case.run.params,
            case.run.profile,
            case.run.excitation,
            duration=0.5,
            rate=1000.0,
            initial_amplitude=1e-3,
        )
        assert row['car.mass'] == case.run.params.car.mass
        assert row['length'] == run.l[0]
        assert row['peak_accel'] == pytest.approx(np.max(np.abs(run.accel_sensor)), rel=1e-12)
        assert row['energy_start'] == pytest.approx(run.energy[0], rel=1e-12)
        assert row['energy_ratio'] == pytest.approx(run.energy[-1] / run.energy[0], rel=1e-12)
        assert row['f1_crossings'] == 0  # a constant length: f_1 never moves
        assert row['seed'] == case.seed
        assert row['status'] == 'ok'
    assert output.compute_seconds > 0.0


def test_a_faulted_case_is_a_row_with_its_reason_and_no_values() -> None:
    error = ModelDivergenceError('rope model diverged before t = 1.5 s\n(length 2 m)')
    values, status = case_metrics(error, RigParameters(), 10.0)
    assert status == 'fault: rope model diverged before t = 1.5 s (length 2 m)'
    assert set(values) == {metric.name for metric in METRICS}
    assert all(math.isnan(values[m.name]) for m in METRICS if not m.integer)
    assert values['f1_crossings'] == values['f2_crossings'] == 0


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_without_a_terminal_progress_is_a_line_every_interval() -> None:
    stream, clock = io.StringIO(), FakeClock()
    progress = Progress(stream, bar=False, interval=5.0, clock=clock)
    progress.start(total=100, done=20)  # 20 written by an earlier run (--resume)
    for _ in range(4):
        clock.now += 2.0
        progress.advance(10)
    lines = stream.getvalue().splitlines()
    assert lines == [
        'study: 50/100 cases (50 %), 5 cases/s, ETA 10 s',  # after 6 s: 30 cases in 6 s
    ]
    clock.now += 4.0
    progress.advance(40)
    assert stream.getvalue().splitlines()[-1].startswith('study: 100/100 cases (100 %)')


def table_of(path: Path) -> tuple[object, object]:
    """The study's config and its table, every case run here in one batch."""
    import pandas as pd

    config = load_study(path)
    cases = build_cases(config)
    rows = run_batch(Batch(0, tuple(cases))).rows
    return config, pd.DataFrame(rows)


def test_a_sobol_study_writes_its_indices_and_plots(tmp_path: Path) -> None:
    from hoist_rig_sim.studies.outputs import write_extras

    path = tmp_path / 'sobol.yaml'
    path.write_text(
        textwrap.dedent(
            """
            seed: 1
            scenario: {profile: constant, excitation: {amplitude: 1.0e-4, frequency: 20.0},
                       duration: 0.3}
            sampling: {method: sobol, samples: 4}
            axes:
              car.mass: {range: [10.0, 20.0]}
              excitation.frequency: {range: [15.0, 25.0]}
            """
        )
    )
    config, frame = table_of(path)
    written = write_extras(config, frame, tmp_path)
    indices = json.loads((tmp_path / 'sobol.json').read_text())
    assert sorted(p.name for p in written) == ['scatter.png', 'sobol.json', 'sobol.png']
    assert set(indices) == {'peak_accel', 'peak_displacement'}
    assert set(indices['peak_accel']) == {'car.mass', 'excitation.frequency'}
    assert set(indices['peak_accel']['car.mass']) == {'S1', 'S1_conf', 'ST', 'ST_conf'}


def test_a_one_axis_grid_writes_line_plots_and_its_grid(tmp_path: Path) -> None:
    from hoist_rig_sim.studies.outputs import write_extras

    path = tmp_path / 'line.yaml'
    path.write_text(
        'scenario: {profile: constant, initial_amplitude: 1.0e-3, duration: 0.2}\n'
        'axes:\n  car.mass: {linspace: [10.0, 20.0, 3]}\n'
    )
    config, frame = table_of(path)
    written = write_extras(config, frame, tmp_path)
    assert sorted(p.name for p in written) == ['lines.png', 'results.nc']


def test_on_a_terminal_progress_is_a_bar_with_done_total_and_rate() -> None:
    stream = io.StringIO()
    progress = Progress(stream, bar=True)
    progress.start(total=10, done=4)
    progress.advance(6)
    progress.close()
    final = stream.getvalue().split('\r')[-1]
    assert '10/10' in final
    assert 'case/s' in final
