"""bags/: the reference bags open in rosbags and mcap, and the model still reproduces them.

bags/README.md names each bag, the command that made it and the tolerance of
`compare --against-model`; these tests hold the bags to that table.
"""

from __future__ import annotations

import json
from pathlib import Path
import re

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from hoist_rig_sim import topics
from hoist_rig_sim.analysis import read_recording
from hoist_rig_sim.tools import compare
from hoist_rig_sim.tools.reference_bags import SCENARIOS, scenario, write_scenario

BAGS = Path(__file__).resolve().parents[1] / 'bags'
ROW = re.compile(
    r'^\| `(?P<bag>\w+)/` \| [^|]+ \| `python -m hoist_rig_sim\.tools\.reference_bags '
    r'--out-dir bags (?P<name>\w+)` \| (?P<tolerance>[0-9.e-]+) \|$'
)
MAX_TOTAL_BYTES = 10_000_000
# The rope energy sums squares of the modal states through numpy (BLAS, vectorised by the CPU):
# another CPU rounds some values differently by a few ulp (4e-16 relative seen); a change of
# the model or the scenario moves them by far more than this.
ENERGY_RTOL = 1e-12


def readme_rows() -> dict[str, float]:
    """Bag -> tolerance, from the table of bags/README.md (the command must name the bag)."""
    rows = {}
    for line in (BAGS / 'README.md').read_text().splitlines():
        match = ROW.match(line)
        if match:
            assert match['bag'] == match['name'], line
            rows[match['bag']] = float(match['tolerance'])
    return rows


def test_every_scenario_has_its_bag_and_a_readme_line() -> None:
    assert set(readme_rows()) == set(SCENARIOS)
    for name in SCENARIOS:
        assert (BAGS / name / 'metadata.yaml').is_file()
        assert (BAGS / name / f'{name}_0.mcap').is_file()


def test_all_together_are_under_10_mb() -> None:
    """The committed reference bags (the README's folders), not bags `make demo` added beside."""
    files = [BAGS / 'README.md']
    files += [path for name in SCENARIOS for path in (BAGS / name).rglob('*') if path.is_file()]
    size = sum(path.stat().st_size for path in files)
    assert size < MAX_TOTAL_BYTES


@pytest.mark.parametrize('name', SCENARIOS)
def test_rosbags_and_mcap_read_the_samples_analysis_reads(name: str) -> None:
    recording = read_recording(BAGS / name)
    with Reader(BAGS / name) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    with (BAGS / name / f'{name}_0.mcap').open('rb') as stream:
        mcap = make_reader(stream, decoder_factories=[DecoderFactory()])
        y = [
            message.linear_acceleration.y
            for _, _, _, message in mcap.iter_decoded_messages(topics=[topics.IMU])
        ]
    assert counts[topics.IMU] == len(recording.imu_stamp_ns) == len(y) > 9000
    assert counts[topics.APPLIED_INPUTS] == counts[topics.IMU]
    np.testing.assert_array_equal(recording.imu[:, 1], y)


@pytest.mark.parametrize('name', SCENARIOS)
def test_the_model_reproduces_each_bag_within_its_tolerance(name: str, tmp_path: Path) -> None:
    tolerance = readme_rows()[name]
    out = tmp_path / 'figures.json'
    code = compare.main([str(BAGS / name), '--against-model', '--tolerance', str(tolerance),
                         '--json', str(out)])  # fmt: skip
    figures = json.loads(out.read_text())
    assert code == 0, figures['normalised_rms_error']
    assert figures['model_inputs'] == 'applied_inputs'
    assert 'initial_amplitude' in figures['parameters']['from_bag']
    exact = tmp_path / 'exact.json'
    assert compare.main([str(BAGS / name), '--against-model', '--sensor-noise',
                         '--json', str(exact)]) == 0  # fmt: skip
    assert json.loads(exact.read_text())['rms_error'] == 0.0


@pytest.mark.parametrize('name', ['forced_down', 'forced_up'])
def test_the_forced_runs_pass_through_resonance_half_way(name: str, tmp_path: Path) -> None:
    out = tmp_path / 'figures.json'
    compare.main([str(BAGS / name), '--against-model', '--json', str(out)])
    (passage,) = json.loads(out.read_text())['resonance_passages']
    assert passage['length_m'] == pytest.approx(2.8, abs=0.01)


def test_the_command_of_the_readme_remakes_the_bag(tmp_path: Path) -> None:
    name = 'forced_up'
    write_scenario(scenario(name), tmp_path / name)
    remade, committed = read_recording(tmp_path / name), read_recording(BAGS / name)
    np.testing.assert_array_equal(remade.imu_stamp_ns, committed.imu_stamp_ns)
    np.testing.assert_array_equal(remade.imu, committed.imu)
    energy = committed.rope['energy']
    assert np.max(energy) > 0.0  # the forced run vibrates: the tolerance below is relative
    np.testing.assert_allclose(
        remade.rope['energy'], energy, rtol=ENERGY_RTOL, atol=ENERGY_RTOL * np.max(energy)
    )


def test_a_bags_mcap_file_alone_still_carries_the_runs_parameters(tmp_path: Path) -> None:
    out = tmp_path / 'figures.json'
    name = 'free_up'  # wrong without its initial amplitude: the model would rest
    code = compare.main([str(BAGS / name / f'{name}_0.mcap'), '--against-model',
                         '--tolerance', str(readme_rows()[name]), '--json', str(out)])  # fmt: skip
    assert code == 0
    assert 'initial_amplitude' in json.loads(out.read_text())['parameters']['from_bag']
