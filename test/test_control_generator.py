"""The generator's gate and fades: on, off, only while the rope moves, raised-cosine edges."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hoist_rig_sim.control.generator import GateSettings, GeneratorCore, raised_cosine
from hoist_rig_sim.control.waveforms import Off, Sine
from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.profiles import TrapezoidalProfile

A = 1e-3
PERIOD = 0.001
CONSTANT = Sine(A, 0.0, math.pi / 2)  # w = A: the output is A x the gain


def run(core: GeneratorCore, times: np.ndarray, speeds: np.ndarray | None = None) -> np.ndarray:
    return np.array(
        [
            core.output(float(t), None if speeds is None else float(v))
            for t, v in zip(times, speeds if speeds is not None else times, strict=True)
        ]
    )


def test_gate_on_fades_in_with_a_raised_cosine_then_is_the_waveform() -> None:
    fade = 0.2
    core = GeneratorCore(Sine(A, 5.0), GateSettings(mode='always', fade_time=fade))
    t = np.arange(0.0, 1.0, PERIOD)
    out = run(core, t)
    gain = 0.5 - 0.5 * np.cos(np.pi * np.clip(t / fade, 0.0, 1.0))
    np.testing.assert_allclose(out, gain * A * np.sin(2 * np.pi * 5.0 * t), atol=1e-15)


def test_gate_off_gives_zero() -> None:
    core = GeneratorCore(CONSTANT, GateSettings(mode='never'))
    assert set(run(core, np.arange(0.0, 1.0, PERIOD))) == {0.0}


def test_gate_moving_follows_the_rope_speed_with_fades() -> None:
    """A trapezoidal run from rest to rest: output only while |v| > the threshold, faded."""
    threshold, fade = 0.02, 0.1
    run_profile = TrapezoidalProfile(0.8, 2.0, 0.55, 0.4)
    t = np.arange(-1.0, run_profile.duration + 1.0, PERIOD)
    speed = run_profile.sample_many(t)[1]
    core = GeneratorCore(
        CONSTANT, GateSettings(mode='moving', fade_time=fade, speed_threshold=threshold)
    )
    out = run(core, t, speed)
    moving = np.abs(speed) > threshold
    opened = t[np.argmax(moving)]
    closed = t[len(moving) - np.argmax(moving[::-1])]
    # Closed at rest before the run, open (full) once faded in, zero again a fade after.
    assert np.all(out[t < opened] == 0.0)
    full = (t >= opened + fade + PERIOD) & (t < closed)
    np.testing.assert_allclose(out[full], A, rtol=1e-12)
    assert np.all(out[t >= closed + fade] == 0.0)
    # The edges are the raised cosine of the time since the gate changed.
    rising = (t >= opened) & (t < opened + fade)
    expected = A * (0.5 - 0.5 * np.cos(np.pi * (t[rising] - opened) / fade))
    np.testing.assert_allclose(out[rising], expected, atol=1e-12)
    falling = (t >= closed) & (t < closed + fade)
    expected = A * (0.5 + 0.5 * np.cos(np.pi * (t[falling] - closed) / fade))
    np.testing.assert_allclose(out[falling], expected, atol=1e-12)


def test_a_gate_that_closes_mid_fade_turns_back_smoothly() -> None:
    core = GeneratorCore(CONSTANT, GateSettings(mode='moving', fade_time=0.2, speed_threshold=0.0))
    t = np.arange(0.0, 0.5, PERIOD)
    speed = np.where(t < 0.1, 1.0, 0.0)  # open for half the fade, then closed
    out = run(core, t, speed)
    assert np.max(out) == pytest.approx(A * raised_cosine(0.5), rel=0.02)
    assert np.max(np.abs(np.diff(out))) < A * np.pi / 2 * PERIOD / 0.2 * 1.01  # no step
    assert out[-1] == 0.0


def test_switching_the_waveform_off_and_on_fades_instead_of_stepping() -> None:
    fade = 0.1
    sine = Sine(A, 5.0)
    core = GeneratorCore(Off(), GateSettings(mode='always', fade_time=fade))
    t = np.arange(0.0, 1.5, PERIOD)
    out = []
    for time in t:
        if abs(time - 0.5) < PERIOD / 2:
            core.configure(sine, core.gate)  # on at 0.5 s
        if abs(time - 1.0) < PERIOD / 2:
            core.configure(Off(), core.gate)  # off at 1.0 s
        out.append(core.output(float(time), None))
    out = np.array(out)
    assert np.all(out[t < 0.5 + PERIOD / 2] == 0.0)
    gain = np.clip((t - 0.5) / fade, 0.0, 1.0)
    rising = (t > 0.5) & (t < 1.0 - PERIOD / 2)
    expected = (0.5 - 0.5 * np.cos(np.pi * gain)) * sine.values(t)
    np.testing.assert_allclose(out[rising], expected[rising], atol=1e-15)
    falling = (t > 1.0 - PERIOD / 2) & (t < 1.0 + fade)
    expected = (0.5 + 0.5 * np.cos(np.pi * (t - 1.0) / fade)) * sine.values(t)
    np.testing.assert_allclose(out[falling], expected[falling], atol=1e-12)
    assert np.all(out[t >= 1.0 + fade - PERIOD / 2] == 0.0)


def test_without_a_rope_speed_the_moving_gate_stays_closed() -> None:
    core = GeneratorCore(CONSTANT, GateSettings(mode='moving', fade_time=0.0))
    assert [core.output(t, None) for t in (0.0, 0.1, 0.2)] == [0.0, 0.0, 0.0]


def test_the_window_opens_after_start_delay_and_closes_after_duration() -> None:
    core = GeneratorCore(
        CONSTANT, GateSettings(mode='always', fade_time=0.0, start_delay=0.5, duration=1.0)
    )
    t = np.arange(10.0, 12.0, PERIOD)  # any clock: t0 is the first call + start_delay
    out = run(core, t)
    tau = t - (t[0] + 0.5)
    np.testing.assert_array_equal(out, np.where((tau >= 0.0) & (tau < 1.0), A, 0.0))


def test_identical_inputs_give_identical_outputs() -> None:
    t = np.arange(0.0, 2.0, 0.01)
    speed = np.sin(t)
    outs = [
        run(
            GeneratorCore(Sine(A, 3.0), GateSettings(mode='moving', speed_threshold=0.3)), t, speed
        )
        for _ in range(2)
    ]
    np.testing.assert_array_equal(outs[0], outs[1])


@pytest.mark.parametrize(
    ('settings', 'name'),
    [
        ({'duration': -1.0}, 'duration'),
        ({'start_delay': -0.5}, 'start_delay'),
        ({'fade_time': -0.1}, 'gate.fade_time'),
        ({'mode': 'sometimes'}, 'gate.mode'),
    ],
)
def test_negative_times_and_unknown_modes_are_refused(
    settings: dict[str, object], name: str
) -> None:
    with pytest.raises(ParameterError, match=name.replace('.', r'\.')) as refused:
        GateSettings(**settings)  # type: ignore[arg-type]
    assert refused.value.name == name
