"""`study` on Dask: the same table whatever the workers, a lost worker, a killed study.

Every run is the installed executable, started outside the source tree; the two-worker runs
use a LocalCluster of the test's own on loopback (study_support.local_cluster), always stopped.
The cases are short; a user metric pauses METRIC_PAUSE_S so that a batch is still running when
the test kills something.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import textwrap

import numpy as np
import pandas as pd
import pytest
from ros_support import run_installed
from study_support import (
    HEAVY_MASS_KG,
    kill_group,
    local_cluster,
    read_table,
    run_study,
    start_study,
    wait_for_parts,
    worker_pids,
)
import xarray as xr

from hoist_rig_sim.model.excitation import SineExcitation
from hoist_rig_sim.model.galerkin import RopeModel
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import TrapezoidalProfile
from hoist_rig_sim.model.simulate import simulate

pytestmark = pytest.mark.slow

SPEEDS = (0.3, 0.55)
MASSES = (10.0, 15.0, 20.0, 25.0)
FREQUENCY = 25.0  # Hz: f_1 falls through it in the fast runs (2 s from 0.8 m)
DURATION = 2.0
MODES = 6


def study_text(batch_size: int) -> str:
    return textwrap.dedent(
        f"""
        seed: 9
        base: {{parameters: {{model.modes: {MODES}}}}}
        scenario:
          profile: down
          excitation: {{amplitude: 5.0e-4, frequency: {FREQUENCY}}}
          initial_amplitude: 1.0e-3
          duration: {DURATION}
        axes:
          travel.max_speed: {{values: {list(SPEEDS)}}}
          car.mass: {{values: {list(MASSES)}}}
        metrics: ['study_support:slow_duration', 'study_support:refuses_heavy_cars']
        batch_size: {batch_size}
        """
    )


@pytest.fixture(scope='module')
def configs(tmp_path_factory: pytest.TempPathFactory) -> dict[int, Path]:
    folder = tmp_path_factory.mktemp('configs')
    paths = {}
    for size in (1, 3):
        paths[size] = folder / f'study_{size}.yaml'
        paths[size].write_text(study_text(size))
    return paths


@pytest.fixture(scope='module')
def reference(configs: dict[int, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One worker, batches of one case, uninterrupted."""
    out = tmp_path_factory.mktemp('reference') / 'out'
    result = run_study(str(configs[1]), '--out', str(out), '--workers', '1')
    assert result.returncode == 0, result.stderr
    return out


def test_an_uninterrupted_study_writes_every_case_and_its_summary(reference: Path) -> None:
    table = read_table(reference)
    summary = json.loads((reference / 'summary.json').read_text())
    csv = pd.read_csv(reference / 'results.csv')
    assert list(table['case']) == list(range(8))
    assert summary['cases'] == summary['completed'] == 8
    assert summary['retried_batches'] == 0
    assert summary['scheduler']['kind'] == 'LocalCluster'
    assert summary['scheduler']['scheduler'].startswith('tcp://127.0.0.1:')
    assert list(csv.columns) == list(table.columns)
    pd.testing.assert_frame_equal(csv, table, check_dtype=False, check_exact=True)
    assert (reference / 'resonance_map.png').is_file()
    with xr.open_dataset(reference / 'results.nc') as grid:
        assert grid['peak_accel'].dims == ('travel.max_speed', 'car.mass')
        assert list(grid['car.mass'].values) == list(MASSES)
        np.testing.assert_array_equal(
            grid['peak_accel'].values.ravel(), table['peak_accel'].to_numpy()
        )
        assert list(grid['status'].values.ravel()) == list(table['status'])


def test_each_row_has_the_metrics_of_the_same_case_run_alone(reference: Path) -> None:
    table = read_table(reference)
    for values in table.to_dict('records'):
        params = RigParameters.from_flat(
            {
                'model.modes': MODES,
                'travel.max_speed': values['travel.max_speed'],
                'car.mass': values['car.mass'],
            }
        )
        travel = params.travel
        run = simulate(
            params,
            TrapezoidalProfile(
                travel.min_length, travel.max_length, travel.max_speed, travel.max_acceleration
            ),
            SineExcitation(amplitude=5e-4, frequency=FREQUENCY),
            duration=DURATION,
            rate=1000.0,
            initial_amplitude=1e-3,
        )
        peak = int(np.argmax(np.abs(run.accel_sensor)))
        expected = {
            'peak_accel': abs(run.accel_sensor[peak]),
            'rms_accel': np.sqrt(np.mean(run.accel_sensor**2)),
            'peak_displacement': np.max(np.abs(run.y_sensor)),
            'peak_time': run.t[peak],
            'peak_length': run.l[peak],
            'energy_start': run.energy[0],
            'energy_end': run.energy[-1],
            'slow_duration': DURATION,
        }
        for name, value in expected.items():
            assert values[name] == pytest.approx(value, rel=1e-9), name
        model = RopeModel(params)
        assert values['peak_f1'] == pytest.approx(model.natural_frequencies(run.l[peak])[0])
        assert values['f1_start'] == pytest.approx(model.natural_frequencies(0.8)[0])
        if values['f1_crossings']:
            length = np.interp(values['f1_crossing_time'], run.t, run.l)
            assert model.natural_frequencies(length)[0] == pytest.approx(FREQUENCY, rel=1e-3)
        heavy = values['car.mass'] > HEAVY_MASS_KG
        assert values['status'] == (
            f'fault: metric refuses_heavy_cars: ValueError: no metric for {values["car.mass"]} kg'
            if heavy
            else 'ok'
        )
    assert table['f1_crossings'].sum() > 0  # the fast runs pass through F


def test_a_row_matches_the_offline_executable(reference: Path, tmp_path: Path) -> None:
    row = read_table(reference).iloc[-1]
    csv = tmp_path / 'case.csv'
    result = run_installed(
        'offline',
        '--profile', 'down',
        '-p', f'model.modes:={MODES}',
        '-p', f'travel.max_speed:={float(row["travel.max_speed"])!r}',
        '-p', f'car.mass:={float(row["car.mass"])!r}',
        '--excitation-amplitude', '5e-4',
        '--excitation-frequency', str(FREQUENCY),
        '--initial-amplitude', '1e-3',
        '--duration', str(DURATION),
        '--csv', str(csv),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    samples = pd.read_csv(csv)
    assert row['peak_accel'] == pytest.approx(samples['accel_sensor'].abs().max(), rel=1e-9)
    assert row['peak_displacement'] == pytest.approx(samples['y_sensor'].abs().max(), rel=1e-9)


def test_two_workers_and_other_batches_give_the_same_table(
    configs: dict[int, Path], reference: Path, tmp_path: Path
) -> None:
    out = tmp_path / 'two'
    with local_cluster(2) as address:
        result = run_study(str(configs[3]), '--out', str(out), '--scheduler', address)
    summary = json.loads((out / 'summary.json').read_text())
    assert result.returncode == 0, result.stderr
    assert summary['scheduler'] == {
        'scheduler': address, 'kind': 'external', 'workers': 2, 'dashboard': '',
    }  # fmt: skip
    assert summary['batches'] == 3  # batch_size 3 (the reference: 8 of 1 case)
    pd.testing.assert_frame_equal(read_table(out), read_table(reference), check_exact=True)
    assert (out / 'results.csv').read_bytes() == (reference / 'results.csv').read_bytes()


def test_a_worker_killed_mid_study_costs_no_case(
    configs: dict[int, Path], reference: Path, tmp_path: Path
) -> None:
    out = tmp_path / 'lost_worker'
    with local_cluster(2) as address:
        victim = worker_pids(address, count=2)[0]
        study = start_study(str(configs[1]), '--out', str(out), '--scheduler', address)
        try:
            wait_for_parts(out, at_least=1, process=study)
            os.kill(victim, signal.SIGKILL)
            _, errors = study.communicate(timeout=240)
        finally:
            if study.poll() is None:
                kill_group(study)
    summary = json.loads((out / 'summary.json').read_text())
    assert study.returncode == 0, errors
    assert summary['completed'] == summary['cases'] == 8
    assert summary['retried_batches'] >= 1
    pd.testing.assert_frame_equal(read_table(out), read_table(reference), check_exact=True)


def test_a_study_killed_and_resumed_gives_the_uninterrupted_table(
    configs: dict[int, Path], reference: Path, tmp_path: Path
) -> None:
    out = tmp_path / 'resumed'
    study = start_study(str(configs[1]), '--out', str(out), '--workers', '1')
    try:
        written = wait_for_parts(out, at_least=2, process=study)
    finally:
        kill_group(study)  # SIGKILL: the study and its LocalCluster's workers
    assert not (out / 'results.parquet').exists()
    result = run_study(str(configs[1]), '--out', str(out), '--resume', '--workers', '1')
    summary = json.loads((out / 'summary.json').read_text())
    assert result.returncode == 0, result.stderr
    assert summary['resumed'] is True
    assert summary['ran_batches'] <= 8 - written
    pd.testing.assert_frame_equal(read_table(out), read_table(reference), check_exact=True)
    assert (out / 'results.csv').read_bytes() == (reference / 'results.csv').read_bytes()


def test_ctrl_c_stops_with_what_finished_written_and_the_resume_command(
    configs: dict[int, Path], tmp_path: Path
) -> None:
    out = tmp_path / 'interrupted'
    study = start_study(str(configs[1]), '--out', str(out), '--workers', '1')
    try:
        wait_for_parts(out, at_least=1, process=study)
        study.send_signal(signal.SIGINT)
        _, errors = study.communicate(timeout=60)
    finally:
        if study.poll() is None:
            kill_group(study)
    summary = json.loads((out / 'summary.json').read_text())
    parts = len(list((out / 'parts').glob('batch-*.parquet')))
    assert study.returncode == 1
    assert summary['interrupted'] is True
    assert summary['completed'] == parts < 8
    assert f'resume with: study {configs[1]} --out {out} --resume' in errors
