"""analysis.replay and analysis.comparison: the model on a recording's inputs, and the figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hoist_rig_sim.analysis.comparison import PHASES, compare_signals, phase_of
from hoist_rig_sim.analysis.replay import dominant_frequency, natural_frequency_curve
from hoist_rig_sim.model.excitation import SineExcitation
from hoist_rig_sim.model.galerkin import RopeModel
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import paper_down
from hoist_rig_sim.model.simulate import simulate, simulate_inputs
from hoist_rig_sim.rig.simulation import RigConfig

RATE = 1000.0


@pytest.fixture(scope='module')
def down_run() -> object:
    params = RigParameters()
    return simulate(
        params,
        paper_down(params),
        SineExcitation(amplitude=2e-4, frequency=9.0),
        duration=4.0,
        rate=RATE,
        initial_amplitude=1e-3,
    )


def test_simulate_inputs_on_a_profiles_inputs_is_simulate(down_run: object) -> None:
    run = down_run
    rows = np.column_stack([run.l, run.v, run.a, run.e, *_excitation_derivatives(run.t)])
    again = simulate_inputs(RigParameters(), rows, rate=RATE, initial_amplitude=1e-3)
    np.testing.assert_array_equal(again.accel_sensor, run.accel_sensor)
    np.testing.assert_array_equal(again.energy, run.energy)


def _excitation_derivatives(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    _, velocity, acceleration = SineExcitation(amplitude=2e-4, frequency=9.0).sample_many(t)
    return velocity, acceleration


def test_energy_stride_keeps_the_energy_of_the_samples_it_evaluates(down_run: object) -> None:
    run = down_run
    rows = np.column_stack([run.l, run.v, run.a, run.e, *_excitation_derivatives(run.t)])
    strided = simulate_inputs(
        RigParameters(), rows, rate=RATE, initial_amplitude=1e-3, energy_stride=10
    )
    np.testing.assert_allclose(strided.energy[::10], run.energy[::10], rtol=1e-12)
    np.testing.assert_allclose(strided.energy[-1], run.energy[-1], rtol=1e-12)
    np.testing.assert_array_equal(strided.accel_sensor, run.accel_sensor)
    assert np.max(np.abs(strided.energy - run.energy)) < 0.05 * np.max(run.energy)


def test_phases_follow_speed_and_acceleration() -> None:
    speed = np.array([0.0, 0.1, 0.55, 0.3, 0.0, -0.1, -0.55, -0.3, 0.0])
    acceleration = np.array([0.0, 0.4, 0.0, -0.4, 0.0, -0.4, 0.0, 0.4, 0.0])
    names = [PHASES[k] for k in phase_of(speed, acceleration)]
    assert names == [
        'at_rest', 'accelerating', 'cruising', 'decelerating', 'at_rest',
        'accelerating', 'cruising', 'decelerating', 'at_rest',
    ]  # fmt: skip


def test_the_exciters_frequency_is_found_between_fft_bins() -> None:
    t = np.arange(3000) / RATE
    command = np.where(t > 0.5, 3e-4 * np.sin(2 * math.pi * 10.59 * t), 0.0)
    assert dominant_frequency(command, 1 / RATE) == pytest.approx(10.59, abs=0.01)
    held = command.copy()
    held[2000:] = held[1999]  # the generator stopped first: its last command is held
    assert dominant_frequency(held, 1 / RATE) == pytest.approx(10.59, abs=0.05)
    assert dominant_frequency(np.zeros(100), 1 / RATE) is None


def test_natural_frequencies_along_a_run_are_the_models() -> None:
    config = RigConfig()
    lengths = np.array([0.8, 1.7, 2.8, 4.8])
    curve = natural_frequency_curve(config, lengths, modes=3)
    model = RopeModel(config.rig)
    for k, length in enumerate(lengths):
        np.testing.assert_allclose(curve[k], model.natural_frequencies(length)[:3], rtol=1e-3)


def test_identical_signals_have_no_error_and_a_passage_where_f1_meets_the_excitation(
    down_run: object,
) -> None:
    run = down_run
    config = RigConfig()
    frequencies = natural_frequency_curve(config, run.l)
    excitation = float(frequencies[2500, 0])  # f_1 falls through it at t = 2.5 s
    comparison = compare_signals(
        run.t, run.accel_sensor, run.accel_sensor.copy(), length=run.l, speed=run.v,
        acceleration=run.a, natural_frequencies=frequencies, excitation_frequency=excitation,
    )  # fmt: skip
    figures = comparison.figures()
    assert figures['rms_error'] == 0.0
    assert figures['normalised_rms_error'] == 0.0
    (passage,) = figures['resonance_passages']
    assert passage['time_s'] == pytest.approx(2.5, abs=1e-3)
    assert passage['frequency_hz'] == excitation
    shifted = compare_signals(
        run.t, run.accel_sensor, -run.accel_sensor, length=run.l, speed=run.v,
        acceleration=run.a, natural_frequencies=frequencies, excitation_frequency=excitation,
    )  # fmt: skip
    assert shifted.figures()['normalised_rms_error'] == pytest.approx(2.0)
