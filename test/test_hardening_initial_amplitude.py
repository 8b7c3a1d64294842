"""The initial amplitude A0 the rig accepts is one it runs; a refused one is refused for its slope.

Issue 10: `initial_amplitude` had a fixed range [-0.1, 0.1] m, and with the default rig 0.03 and
0.1 m were accepted and diverged 20 ms later (0.01 and 0.05 m ran): the stepper took its
sub-steps from the slope of q alone and fell to one sub-step as the rope swung through its
rest shape (docs/model.md, section 6). Now the sub-steps follow the swing, and A0 is bounded by
the model's validity: the largest initial slope pi |A0| / l0 at most 0.1, the small-slope limit
of the string model, at the start length l0.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from ros_support import output_lines, run_installed

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model import ConstantLength, NoExcitation, RigParameters, simulate
from hoist_rig_sim.model.limits import (
    MAX_INITIAL_SLOPE,
    check_initial_amplitude,
    largest_initial_amplitude,
)
from hoist_rig_sim.rig import RigConfig, RigSimulation
from hoist_rig_sim.tools import offline

RUN_S = 2.0
LOWERING = 110.0  # rad/s: 0.55 m/s of rope with the default gear 10 and sheave 0.05 m


def at_limit(length: float) -> float:
    """The largest A0 (m) the refusal names for `length`: 4 digits, rounded down."""
    largest = largest_initial_amplitude(length)
    scale = 10.0 ** (math.floor(math.log10(largest)) - 3)
    return float(f'{math.floor(largest / scale) * scale:.4g}')


def run_seconds(config: RigConfig, *, setpoint: float = 0.0) -> RigSimulation:
    rig = RigSimulation(config)
    count = round(RUN_S / rig.sample_period)
    block = rig.step_block(count, motor_setpoint=setpoint, exciter_command=0.0, command_age=0.0)
    assert rig.fault is None, rig.fault
    assert len(block.time) == count
    return rig


@pytest.mark.parametrize('length', [0.8, 2.0, 4.8])
@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_the_largest_accepted_amplitude_runs_two_seconds_at_rest_without_a_fault(
    length: float, sign: float
) -> None:
    amplitude = sign * at_limit(length)
    assert math.pi * abs(amplitude) / length == pytest.approx(MAX_INITIAL_SLOPE, rel=1e-3)
    rig = run_seconds(RigConfig(initial_length=length, initial_amplitude=amplitude))
    assert rig.time == pytest.approx(RUN_S)
    assert all(math.isfinite(q) for q in rig.rope_state().q)


@pytest.mark.parametrize(
    'flat', [{}, {'model.nonlinearity': 'kirchhoff'}, {'rope.youngs_modulus': 1.0e11}]
)
def test_the_largest_accepted_amplitude_runs_two_seconds_while_the_car_is_lowered(
    flat: dict[str, object],
) -> None:
    config = RigConfig(rig=RigParameters.from_flat(flat), initial_amplitude=at_limit(0.8))
    rig = run_seconds(config, setpoint=LOWERING)
    sample = rig.last_sample
    assert sample is not None and sample.length > 1.5  # it travelled, at the cruise speed


def test_amplitudes_that_diverged_before_now_run_or_are_refused_for_their_slope() -> None:
    # The values of issue 10 at 0.8 m: 0.01 and 0.05 ran, 0.03 and 0.1 diverged.
    run_seconds(RigConfig(initial_amplitude=0.01))
    run_seconds(RigConfig(initial_amplitude=0.02))
    for amplitude in (0.03, 0.05, 0.1):
        with pytest.raises(ParameterError, match='small-slope string model') as caught:
            RigConfig(initial_amplitude=amplitude)
        assert caught.value.name == 'initial_amplitude'
    run_seconds(RigConfig(initial_amplitude=0.1, initial_length=4.0))  # slope 0.079 at 4 m


def test_just_beyond_the_limit_is_refused_with_the_slope_the_physics_and_the_largest_value() -> (
    None
):
    with pytest.raises(ParameterError) as caught:
        RigConfig(initial_amplitude=0.0255)  # slope 0.1001 at 0.8 m
    message = str(caught.value)
    assert caught.value.name == 'initial_amplitude'
    assert 'largest slope pi |A0| / l = 0.1001 at 0.8 m, above 0.1' in message
    assert 'small-slope string model' in message and 'slope^2' in message
    assert message.endswith('at 0.8 m |initial_amplitude| <= 0.02546 m')
    assert RigConfig(initial_amplitude=-0.02546).initial_amplitude == -0.02546


def test_the_limit_follows_the_start_length_whichever_parameter_sets_it() -> None:
    assert RigConfig(initial_amplitude=0.03, initial_length=1.2).initial_amplitude == 0.03
    short_top = RigParameters.from_flat(
        {'travel.min_length': 0.6, 'sensor.distance_above_car': 0.3}
    )
    with pytest.raises(ParameterError, match=r'at 0.6 m \|initial_amplitude\| <= 0.01909 m'):
        RigConfig(rig=short_top, initial_amplitude=0.02)  # l0 = travel.min_length
    with pytest.raises(ParameterError, match=r'at 1.2 m \|initial_amplitude\| <= 0.03819 m'):
        RigConfig.from_flat({'initial_amplitude': 0.04, 'initial_length': 1.2})


def test_offline_simulate_and_the_rig_refuse_with_the_same_words(tmp_path: Path) -> None:
    with pytest.raises(ParameterError) as rig:
        RigConfig(initial_amplitude=0.03)
    with pytest.raises(ParameterError) as model:
        simulate(
            RigParameters(),
            ConstantLength(0.8),
            NoExcitation(),
            duration=0.01,
            rate=1e3,
            initial_amplitude=0.03,
        )
    assert str(model.value) == str(rig.value) == _message(0.03, 0.8)
    out = tmp_path / 'r.csv'
    argv = ['--profile', 'constant', '--duration', '0.01', '--initial-amplitude', '0.03']
    assert offline.main([*argv, '--csv', str(out)]) == 1
    assert not out.exists()


def test_the_rig_simulator_refuses_to_start_with_one_error_line(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    node = run_installed(
        'rig_simulator', '--ros-args', '-p', 'initial_amplitude:=0.03', env=ros_env
    )
    result = run_installed(
        'offline',
        *('--profile', 'constant', '--duration', '0.01', '--initial-amplitude', '0.03'),
        *('--csv', str(tmp_path / 'r.csv')),
    )
    assert node.returncode == 1 and result.returncode == 1
    assert output_lines(node) == output_lines(result) == [f'ERROR: {_message(0.03, 0.8)}']
    assert 'Traceback' not in node.stderr


def _message(amplitude: float, length: float) -> str:
    with pytest.raises(ParameterError) as caught:
        check_initial_amplitude(amplitude, length)
    return str(caught.value)
