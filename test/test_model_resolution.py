"""model.resolution: a mode count is refused when its top mode passes the Nyquist frequency.

Issue 15 measured the node against an independent solver on its own inputs at 1 kHz: 16 modes
agree to 4.1e-5 of the peak on a 1.0 -> 2.5 m passage, 36 and more only to 3e-3 - 5e-3.
"""

from __future__ import annotations

from pathlib import Path
import textwrap

import pytest

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model import RigParameters
from hoist_rig_sim.model.galerkin import RopeModel
from hoist_rig_sim.model.resolution import (
    check_modes_resolved,
    fixed_step_rate,
    highest_resolved_mode,
    mode_frequency_bound,
)
from hoist_rig_sim.rig import RigConfig
from hoist_rig_sim.studies.cases import build_cases
from hoist_rig_sim.studies.config import load_study
from hoist_rig_sim.tools import offline


def _params(**values: object) -> RigParameters:
    return RigParameters.from_flat(values)


def test_the_paper_rig_at_one_kilohertz_holds_thirteen_modes() -> None:
    # f_1(0.8 m) <= 1 / 1.6 * sqrt((15 + 0.042 * 0.8) 9.81 / 0.042) = 37.0 Hz; 13 * 37.0 < 500
    assert mode_frequency_bound(RigParameters(), 0.8, 1) == pytest.approx(37.04, abs=0.01)
    assert highest_resolved_mode(RigParameters(), 1000.0) == 13
    assert highest_resolved_mode(RigParameters(), 2000.0) == 27


def test_the_measured_counts_the_one_accurate_allowed_the_inaccurate_refused() -> None:
    from_one_metre = _params(**{'travel.min_length': 1.0})
    check_modes_resolved(from_one_metre.with_overrides({'model.modes': 16}), 1000.0)
    for modes in (36, 48, 64):
        with pytest.raises(ParameterError) as caught:
            check_modes_resolved(from_one_metre.with_overrides({'model.modes': modes}), 1000.0)
        assert caught.value.name == 'model.modes'


@pytest.mark.parametrize('length', [0.8, 2.0, 4.8])
def test_the_bound_lies_above_the_galerkin_frequencies_of_every_mode(length: float) -> None:
    # the v = 0 eigenvalues of Eq. 26-30 (16 modes: the lower ones converged) against the
    # taut string under the top tension
    params = _params(**{'model.modes': 16})
    galerkin = RopeModel(params).natural_frequencies(length)
    for mode, frequency in enumerate(galerkin[:8], start=1):
        bound = mode_frequency_bound(params, length, mode)
        assert frequency <= bound
        assert frequency >= 0.95 * bound  # a bound that is also near: the rope is light


def test_the_refusal_names_the_frequency_the_limit_and_the_rate() -> None:
    with pytest.raises(ParameterError) as caught:
        check_modes_resolved(_params(**{'model.modes': 14}), 1000.0, rate_name='--rate')
    message = str(caught.value)
    assert message.startswith('model.modes = 14 puts mode 14 near 519 Hz')
    assert 'above 500 Hz, the Nyquist frequency of the 1000 Hz at which' in message
    assert '(--rate)' in message
    assert 'at most 13 modes here' in message


def test_the_simulator_refuses_what_its_accelerometer_rate_cannot_hold() -> None:
    with pytest.raises(ParameterError, match=r'\(accelerometer\.rate\)'):
        RigConfig.from_flat({'model.modes': 20})
    config = RigConfig.from_flat({'model.modes': 20, 'accelerometer.rate': 2000.0})
    assert config.rig.model.modes == 20


def test_offline_refuses_it_in_one_line_and_keeps_an_existing_csv(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / 'kept.csv'
    out.write_text('previous good run\n')
    args = ['--profile', 'down', '-p', 'model.modes:=36', '--csv', str(out)]
    assert offline.main(args) == 1
    error = capsys.readouterr().err
    assert 'model.modes = 36' in error and '(--rate)' in error
    assert out.read_text() == 'previous good run\n'
    assert (
        offline.main([*args[:-2], '--rate', '4000', '--duration', '0.01', '--csv', str(out)]) == 0
    )


def test_offline_below_one_kilohertz_is_judged_by_its_one_millisecond_steps(
    tmp_path: Path,
) -> None:
    assert fixed_step_rate(50.0) == 1000.0
    assert fixed_step_rate(300.0) == 1200.0
    args = ['--profile', 'constant', '--duration', '0.2', '--rate', '50']
    assert offline.main([*args, '-p', 'model.modes:=13', '--csv', str(tmp_path / 'a.csv')]) == 0
    assert offline.main([*args, '-p', 'model.modes:=14', '--csv', str(tmp_path / 'b.csv')]) == 1


def test_a_study_refuses_the_mode_counts_its_rate_cannot_hold_by_axis(tmp_path: Path) -> None:
    path = tmp_path / 'study.yaml'
    path.write_text(
        textwrap.dedent(
            """
            scenario: {profile: constant, duration: 0.1}
            axes:
              model.modes: {values: [4, 13, 36]}
            """
        )
    )
    with pytest.raises(ParameterError) as caught:
        build_cases(load_study(path))
    assert str(caught.value).startswith('axis model.modes = 36: model.modes = 36 puts mode 36')
    assert '(scenario.rate)' in str(caught.value)
