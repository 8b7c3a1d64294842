"""`compare`: the CONTRACT's command line, its figures, its exit codes and its refusals."""

from __future__ import annotations

import json
from pathlib import Path
import subprocess

from compare_support import SHORT_TRAVEL, copy_as_recorded, cut, mcap_file, short_bag
import numpy as np
import pytest
from ros_support import installed_executable

from hoist_rig_sim.analysis import read_recording
from hoist_rig_sim.plant import AccelerometerParameters
from hoist_rig_sim.testing import Rig
from hoist_rig_sim.tools import compare

SHORT = [f'-p{name}:={value}' for name, value in SHORT_TRAVEL.items()]
SHIFT_NS = 2_345_000_000  # a whole number of 1 ms samples
ODD_SHIFT_NS = 1_234_567_891  # not


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The simulator's own bag of a forced run, and copies as other recorders write them."""
    folder = tmp_path_factory.mktemp('compare')
    own = short_bag(folder / 'forced_down')
    return {
        'own': own,
        'recorded': copy_as_recorded(own, folder / 'recorded'),
        'bare': copy_as_recorded(own, folder / 'bare', metadata=False),
        'shifted': copy_as_recorded(own, folder / 'shifted', shift_ns=SHIFT_NS),
        'odd_shift': copy_as_recorded(own, folder / 'odd_shift', shift_ns=ODD_SHIFT_NS),
        'free_up': short_bag(folder / 'free_up', 'free_up'),
    }


def run(*args: str | Path) -> tuple[int, dict[str, object]]:
    """compare.main with --json into a temporary file; returns (exit code, figures)."""
    argv = [str(arg) for arg in args]
    json_index = argv.index('--json') + 1 if '--json' in argv else None
    code = compare.main(argv)
    figures = {}
    if json_index is not None and Path(argv[json_index]).exists():
        figures = json.loads(Path(argv[json_index]).read_text())
    return code, figures


def test_the_simulators_own_bag_matches_the_model_down_to_the_sensor_noise(
    bags: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / 'figures.json'
    code, figures = run(bags['own'], '--against-model', *SHORT, '--json', out)
    recording = read_recording(bags['own'])
    assert code == 0
    assert figures['model_inputs'] == 'applied_inputs'
    assert figures['samples'] == len(recording.imu_stamp_ns)
    assert isinstance(figures['rms_error'], float) and isinstance(
        figures['normalised_rms_error'], float
    )
    # what is left is the accelerometer's white noise: 25 ug/sqrt(Hz) at 1 kHz, 7.8 mm/s^2
    assert figures['rms_error'] == pytest.approx(AccelerometerParameters().stddev, rel=0.15)
    assert figures['normalised_rms_error'] < 1e-3


def test_with_the_sensor_noise_replayed_the_run_is_reproduced_exactly(
    bags: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / 'figures.json'
    code, figures = run(bags['own'], '--against-model', *SHORT, '--sensor-noise', '--json', out)
    assert code == 0
    assert figures['rms_error'] == 0.0
    assert figures['normalised_rms_error'] == 0.0


def test_json_has_the_figures_per_phase_passage_energy_and_spectrogram(
    bags: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / 'figures.json'
    _, figures = run(bags['own'], '--against-model', *SHORT, '--json', out)
    phases = figures['phases']
    assert list(phases) == ['accelerating', 'cruising', 'decelerating', 'at_rest']
    for name in phases:
        assert phases[name]['samples'] > 0
        for key in ('rms_error', 'peak_difference', 'envelope_difference_max'):
            assert np.isfinite(phases[name][key])
    assert sum(phase['samples'] for phase in phases.values()) == figures['samples']
    # the forced run passes through resonance once, half-way (f_1 of 1.2 m is excited)
    (passage,) = figures['resonance_passages']
    assert passage['length_m'] == pytest.approx(1.2, abs=0.01)
    assert figures['excitation_frequency_hz'] == pytest.approx(passage['frequency_hz'])
    assert set(figures['energy']) >= {'recorded', 'model', 'rms_difference_j'}
    assert figures['spectrogram']['strongest_line_rms_difference_hz'] < 1.0
    assert figures['natural_frequencies_hz']['f_1'][0] < passage['frequency_hz']


def test_tolerance_gates_the_exit_code(bags: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / 'figures.json'
    code, figures = run(bags['own'], '--against-model', *SHORT, '--json', out)
    error = figures['normalised_rms_error']
    assert run(bags['own'], '--against-model', *SHORT, '--tolerance', 2 * error)[0] == 0
    code, figures = run(
        bags['own'], '--against-model', *SHORT, '--tolerance', error / 2, '--json', out
    )
    assert code == 1
    assert figures['within_tolerance'] is False


def test_report_folder_has_markdown_and_the_plots(bags: dict[str, Path], tmp_path: Path) -> None:
    report = tmp_path / 'report'
    code, _ = run(bags['own'], '--against-model', *SHORT, '--report', report)
    text = (report / 'report.md').read_text()
    assert code == 0
    for name in ('signals.png', 'spectrogram.png', 'energy.png'):
        assert (report / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert f']({name})' in text
    assert 'normalised_rms_error' in text and 'Resonance passages' in text
    assert not [path for path in report.iterdir() if path.name.endswith('.tmp')]


@pytest.mark.parametrize('kind', ['recorded', 'bare'])
def test_a_bag_of_ros2_bag_record_is_compared_through_the_drive_feedback(
    bags: dict[str, Path], tmp_path: Path, kind: str
) -> None:
    out = tmp_path / 'figures.json'
    code, figures = run(bags[kind], '--against-model', *SHORT, '--json', out)
    assert code == 0
    assert figures['model_inputs'] == 'drive_feedback'
    assert figures['normalised_rms_error'] < 0.01  # the joint states carry the motion well


def test_a_plain_mcap_file_is_a_bag_too(bags: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / 'figures.json'
    code, figures = run(mcap_file(bags['bare']), '--against-model', *SHORT, '--json', out)
    assert code == 0
    assert figures['samples'] == len(read_recording(bags['own']).imu_stamp_ns)


def test_another_run_is_aligned_by_its_motion_start(bags: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / 'figures.json'
    code, figures = run(bags['own'], '--against', bags['shifted'], *SHORT, '--json', out)
    assert code == 0
    assert figures['alignment']['offset_s'] == pytest.approx(SHIFT_NS * 1e-9, abs=1e-9)
    assert figures['alignment']['whole_samples'] is True
    assert figures['rms_error'] == 0.0
    assert figures['samples'] == len(read_recording(bags['own']).imu_stamp_ns)


def test_a_shift_of_a_fraction_of_a_sample_is_found_to_the_nanosecond(
    bags: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / 'figures.json'
    code, figures = run(bags['own'], '--against', bags['odd_shift'], *SHORT, '--json', out)
    assert code == 0
    assert figures['alignment']['offset_s'] == pytest.approx(ODD_SHIFT_NS * 1e-9, abs=2e-9)
    assert figures['alignment']['whole_samples'] is False  # BAG2 is interpolated at BAG's times
    assert figures['normalised_rms_error'] < 1e-6


def test_two_different_runs_are_far_apart(bags: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / 'figures.json'
    code, figures = run(
        bags['own'], '--against', bags['free_up'], *SHORT, '--json', out, '--tolerance', '0.5'
    )
    assert code == 1
    assert figures['normalised_rms_error'] > 0.5


def test_a_cut_bag_is_refused_saying_what_is_readable_unless_allowed(
    bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut(mcap_file(bags['own']), 0.6, tmp_path / 'cut' / 'cut_0.mcap')
    out = tmp_path / 'figures.json'
    code, _ = run(tmp_path / 'cut', '--against-model', *SHORT, '--json', out)
    message = capsys.readouterr().err
    assert code == 2
    assert not out.exists()
    assert 'cut_0.mcap is cut off' in message and '/hoist/sensor/imu:' in message
    assert 'Traceback' not in message
    code, figures = run(
        tmp_path / 'cut', '--against-model', *SHORT, '--allow-truncated', '--json', out
    )
    assert code == 0
    assert 0 < figures['samples'] < len(read_recording(bags['own']).imu_stamp_ns)
    assert figures['truncated']


@pytest.mark.parametrize(
    ('args', 'words'),
    [
        (['nowhere', '--against-model'], 'no such file'),
        (['{own}', '--against-model', '-p', 'rope.diameter:=-1'], 'rope.diameter'),
        (['{own}', '--against-model', '-p', 'no.such:=1'], 'no.such'),
        (['{own}', '--against-model', '--json', '{own}'], 'is a folder'),
        (['{own}', '--against-model', '--report', '{own}/metadata.yaml'], 'not a folder'),
        (['{own}', '--against', '{empty}'], 'no .mcap'),
    ],
)
def test_bad_input_exits_2_with_one_line_naming_it(
    bags: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    words: str,
) -> None:
    (tmp_path / 'empty').mkdir()
    argv = [arg.format(own=bags['own'], empty=tmp_path / 'empty') for arg in args]
    code = compare.main(argv)
    error = capsys.readouterr().err.strip()
    assert code == 2
    assert words in error
    assert len(error.splitlines()) == 1


@pytest.mark.parametrize(
    'args',
    [
        [],
        ['{own}'],
        ['{own}', '--against-model', '--against', '{own}'],
        ['{own}', '--against-model', '--tolerance', '-1'],
        ['{own}', '--against-model', '--tolerance', 'nan'],
    ],
)
def test_usage_errors_exit_2(bags: dict[str, Path], args: list[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        compare.main([arg.format(own=bags['own']) for arg in args])
    assert caught.value.code == 2


def test_an_unwritable_output_is_refused_before_the_run(
    bags: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / 'file'
    blocker.write_text('')
    code = compare.main([str(bags['own']), '--against-model', '--json', str(blocker / 'x.json')])
    assert code == 2
    assert 'is not a folder' in capsys.readouterr().err
    assert not (tmp_path / 'x.json').exists()


def test_installed_executable_runs_as_ros2_run_would(
    bags: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / 'figures.json'
    result = subprocess.run(
        [str(installed_executable('compare')), str(bags['bare']), '--against-model', *SHORT,
         '--json', str(out), '--tolerance', '0.01'],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert 'normalised_rms_error' in result.stdout
    assert json.loads(out.read_text())['model_inputs'] == 'drive_feedback'


RIG_RUN = {'travel.max_length': 1.4, 'seed': 7, 'initial_amplitude': 1e-3}


@pytest.mark.slow
@pytest.mark.rig(parameters=RIG_RUN)
def test_the_simulators_own_bag_replays_to_the_same_samples(rig: Rig, tmp_path: Path) -> None:
    rig.run_node('signal_generator', parameters={'amplitude': 2e-4, 'frequency': 25.0})
    rig.wait_until(lambda state: state.values.get('exciter_command', 0.0) != 0.0)
    rig.run_node('vfd_controller', parameters={'initial_wait': 0.2, 'travel.max_length': 1.4})
    bottom = rig.wait_until(lambda state: state.length > 1.39)
    rig.wait_until_time(bottom.time + 0.5)
    rig.stop()
    given = [f'-p{name}:={value}' for name, value in RIG_RUN.items()]
    out = tmp_path / 'figures.json'
    code, figures = run(rig.bag, '--against-model', *given, '--sensor-noise', '--json', out)
    assert code == 0
    assert figures['model_inputs'] == 'applied_inputs'
    assert figures['samples'] > 1500
    assert figures['rms_error'] == 0.0  # interface 2: the applied inputs reproduce the run
    assert figures['excitation_frequency_hz'] == pytest.approx(25.0, abs=0.05)
