"""`demo`: one whole run of the rig in one process, recorded, and the physics it shows."""

from __future__ import annotations

from pathlib import Path
import re
import subprocess

import numpy as np
import pytest
from ros_support import installed_executable

from hoist_rig_sim.analysis import read_recording


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    """Run the installed demo once (about 45 s of real time)."""
    from conftest import acquire_domain_env

    bag = tmp_path_factory.mktemp('demo') / 'bag'
    with acquire_domain_env() as env:
        result = subprocess.run(
            [str(installed_executable('demo')), '--bag', str(bag)],
            env=env, capture_output=True, text=True, timeout=240, check=False,
        )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout, bag


def energy_change(output: str, kind: str, direction: str) -> float:
    match = re.search(rf'^{kind}\s+{direction} .* \(([+-]\d+) %\)$', output, re.MULTILINE)
    assert match, f'no {kind} {direction} line in:\n{output}'
    return float(match.group(1))


@pytest.mark.slow
def test_free_cycle_loses_energy_going_down_and_gains_it_going_up(
    demo_run: tuple[str, Path],
) -> None:
    output, _ = demo_run
    assert energy_change(output, 'free', 'down') < -50
    assert energy_change(output, 'free', 'up') > +100


@pytest.mark.slow
def test_forced_cycle_amplitude_grows_fastest_near_the_resonance_crossing(
    demo_run: tuple[str, Path],
) -> None:
    output, _ = demo_run
    pattern = (
        r'^forced (down|up) .*\n\s+f_1 crosses [\d.]+ Hz at t = ([\d.]+) s; '
        r'.* grows fastest at t = ([\d.]+) s, ([\d.]+) -> ([\d.]+) mm'
    )
    passages = {m[0]: tuple(map(float, m[1:])) for m in re.findall(pattern, output, re.MULTILINE)}
    assert set(passages) == {'down', 'up'}, output
    crossing, growth, before, after = passages['down']
    assert abs(growth - crossing) < 1.0, f'down: crossing {crossing} s, growth {growth} s'
    assert after > 3.0 * before
    # Going up, the rope also gains energy from the hoisting itself, most where it is short, and
    # the fastest growth lands anywhere from before the crossing (beats near resonance) to the
    # top: only the growth is asserted.
    _, _, before, after = passages['up']
    assert after > 1.5 * before


@pytest.mark.slow
def test_bag_holds_every_imu_sample_one_period_apart(demo_run: tuple[str, Path]) -> None:
    _, bag = demo_run
    recording = read_recording(bag)
    spacing_ns = np.diff(recording.imu_stamp_ns)
    assert len(recording.imu_stamp_ns) > 40_000
    assert spacing_ns.min() == spacing_ns.max() == 1_000_000


def test_faster_than_real_time_is_refused_with_the_reason() -> None:
    result = subprocess.run(
        [str(installed_executable('demo')), '--real-time-factor', '5'],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert result.returncode == 2
    assert '--real-time-factor must lie in (0, 1]' in result.stderr


def test_runs_are_found_from_rest_to_rest_and_settling_moves_are_not_runs() -> None:
    from hoist_rig_sim.analysis import find_runs

    t = np.linspace(0.0, 10.0, 1001)
    speed = np.where((t > 1) & (t < 4), 0.5, 0.0) - np.where((t > 6) & (t < 9), 0.5, 0.0)
    speed += np.where((t > 4.5) & (t < 4.6), 0.05, 0.0)  # a 5 mm correction at the bottom
    length = 1.0 + np.concatenate([[0.0], np.cumsum(speed[:-1] * np.diff(t))])
    runs = find_runs(speed, length=length, min_distance=0.5)
    assert [run.direction for run in runs] == ['down', 'up']
    assert t[runs[0].start] == pytest.approx(1.01) and t[runs[1].stop] == pytest.approx(9.0)
    assert len(find_runs(speed)) == 3, 'without a minimum distance the correction is a run'
