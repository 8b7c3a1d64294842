"""The signal generator's logic, ROS-free: waveform, output window, gating and fades.

`GeneratorCore.output(t, rope_speed)` gives the exciter command (m) at the generator's time t
(s): the node clock in real time, the joint-state stamp in lockstep. It keeps no clock of its
own, so the same calls give the same outputs.

- Output window: t0 = the first call's t + `start_delay`; the waveform runs on tau = t - t0
  and the window is open for 0 <= tau < `duration` (`duration` 0: for ever).
- Gate (`gate.mode`): `always` (open within the window), `never` (closed), or `moving`: open within
  the window while the rope moves, |rope speed| > `gate.speed_threshold` (m/s), from the drive's
  joint states; closed while no speed has been received.
- Fades: the output is g x w(tau). The gain g = (1 - cos(pi p)) / 2 is a raised cosine of the
  fade position p, which runs from 0 to 1 at the rate 1 / `gate.fade_time` while the gate is
  open and back while it is closed, so a gate that opens or closes mid-fade turns around
  smoothly; `gate.fade_time` 0 steps. The position at a call moves by the time since the
  previous call in the gate state of the previous call: the gain is 0 at the call that finds
  the gate open and rises from there as (1 - cos(pi (t - t_open) / fade_time)) / 2.
  `waveform: none` closes the gate too: the previous waveform fades out, and the next one
  fades in. The waveform runs on through the closed gate (a free
  running generator with its output gated), so reopening continues it where it is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any

from hoist_rig_sim.control.waveforms import Off, Waveform, WaveformSettings, make_waveform
from hoist_rig_sim.model.checks import set_field
from hoist_rig_sim.model.schema import ParameterSchema
from hoist_rig_sim.plant import ExciterParameters

__all__ = [
    'GATE_MODES',
    'GATE_SCHEMAS',
    'GateSettings',
    'GeneratorCore',
    'generator_settings',
    'raised_cosine',
]

GATE_MODES = ('always', 'never', 'moving')

#: One schema per gate parameter (the generator's ROS names): type, unit, range, default.
GATE_SCHEMAS: tuple[ParameterSchema, ...] = (
    ParameterSchema(
        'gate.mode',
        'always',
        'always, never, or moving (while the rope moves)',
        choices=GATE_MODES,
        renamed=(('on', 'always'), ('off', 'never')),  # YAML reads on and off as bools
    ),
    ParameterSchema(
        'gate.fade_time', 0.2, 'raised-cosine fade in and out; 0 = step', 0.0, unit='s'
    ),
    ParameterSchema(
        'gate.speed_threshold', 0.02, '|rope speed| above which the rope moves', 0.0, unit='m/s'
    ),
    ParameterSchema(
        'start_delay', 0.0, 'waveform starts this long after the first tick', 0.0, unit='s'
    ),
    ParameterSchema(
        'duration', 0.0, 'window closes this long after t0; 0 = forever', 0.0, unit='s'
    ),
)
_SCHEMAS = {schema.name: schema for schema in GATE_SCHEMAS}
_ROS_NAMES = {
    'mode': 'gate.mode',
    'fade_time': 'gate.fade_time',
    'speed_threshold': 'gate.speed_threshold',
    'start_delay': 'start_delay',
    'duration': 'duration',
}


def _default(attribute: str) -> Any:
    return _SCHEMAS[_ROS_NAMES[attribute]].default


def raised_cosine(p: float) -> float:
    """Gain (1 - cos(pi p)) / 2 of a fade position p in [0, 1]."""
    return 0.5 - 0.5 * math.cos(math.pi * min(max(p, 0.0), 1.0))


@dataclass(frozen=True, kw_only=True)
class GateSettings:
    """When the output is on (ROS names in brackets).

    Attributes:
        mode: 'always', 'never' or 'moving' (`gate.mode`).
        fade_time: raised-cosine fade in and out (s), 0 = step (`gate.fade_time`).
        speed_threshold: |rope speed| above which the rope counts as moving (m/s)
            (`gate.speed_threshold`).
        start_delay: t0 - first call (s) (`start_delay`).
        duration: window length from t0 (s), 0 = for ever (`duration`).
    """

    mode: str = _default('mode')
    fade_time: float = _default('fade_time')
    speed_threshold: float = _default('speed_threshold')
    start_delay: float = _default('start_delay')
    duration: float = _default('duration')

    def __post_init__(self) -> None:
        """Check (and convert) every field by its schema (GATE_SCHEMAS), naming it."""
        for attribute, name in _ROS_NAMES.items():
            set_field(self, attribute, _SCHEMAS[name].check(getattr(self, attribute)))


class GeneratorCore:
    """Waveform x gate x fade; see the module docstring."""

    def __init__(self, waveform: Waveform | None = None, gate: GateSettings | None = None) -> None:
        """Set up before the first call (no t0 yet, gate closed, gain 0)."""
        self.waveform: Waveform = waveform if waveform is not None else Off()
        self.gate = gate if gate is not None else GateSettings()
        self._t0: float | None = None
        self._last_t: float | None = None
        self._fade = 0.0
        self._open = False
        self._fading: Waveform | None = None  # the waveform that fades out after `none`
        self.outputs = 0

    @property
    def t0(self) -> float | None:
        """Start of the waveform on the caller's time (s), None before the first call."""
        return self._t0

    @property
    def gate_open(self) -> bool:
        """Whether the gate was open at the last call."""
        return self._open

    @property
    def gain(self) -> float:
        """Fade gain g at the last call, in [0, 1]."""
        return raised_cosine(self._fade)

    def configure(self, waveform: Waveform, gate: GateSettings) -> None:
        """New settings from the next call on; t0, the fade position and the time stay.

        Switching to `Off` closes the gate: the previous waveform fades out; a waveform that
        follows fades in.
        """
        if isinstance(waveform, Off) and not isinstance(self.waveform, Off):
            self._fading = self.waveform
        elif not isinstance(waveform, Off):
            self._fading = None
        self.waveform = waveform
        self.gate = gate

    def _window_open(self, tau: float) -> bool:
        duration = self.gate.duration
        return tau >= 0.0 and (duration == 0.0 or tau < duration)

    def output(self, t: float, rope_speed: float | None) -> float:
        """Exciter command (m) at time t (s), with the rope speed (m/s) or None if unknown."""
        if self._t0 is None:
            self._t0 = t + self.gate.start_delay
        dt = 0.0 if self._last_t is None else max(t - self._last_t, 0.0)
        self._last_t = t
        tau = t - self._t0
        gate = self.gate
        if gate.mode == 'moving':
            moving = rope_speed is not None and abs(rope_speed) > gate.speed_threshold
        else:
            moving = gate.mode == 'always'
        was_open = self._open
        off = isinstance(self.waveform, Off)
        self._open = moving and not off and self._window_open(tau)
        if gate.fade_time == 0.0:
            self._fade = 1.0 if self._open else 0.0
        else:  # the fade moves by the time the gate has been open (closed) since the last call
            step = dt / gate.fade_time
            self._fade = min(self._fade + step, 1.0) if was_open else max(self._fade - step, 0.0)
        self.outputs += 1
        gain = raised_cosine(self._fade)
        if gain == 0.0:
            return 0.0
        source = self._fading if off and self._fading is not None else self.waveform
        return gain * source.value(tau)


def generator_settings(values: Mapping[str, object]) -> tuple[Waveform, GateSettings]:
    """The checked waveform and gate of the generator's parameter values (its whole table).

    Raises:
        ParameterError: naming what is refused, including what depends on other parameters
            (the stroke, half the publish_rate, a burst that fits its period).
    """
    waveform = make_waveform(
        WaveformSettings(
            waveform=str(values['waveform']),
            amplitude=values['amplitude'],  # type: ignore[arg-type]
            frequency=values['frequency'],  # type: ignore[arg-type]
            phase=values['phase'],  # type: ignore[arg-type]
            offset=values['offset'],  # type: ignore[arg-type]
            chirp_end_frequency=values['chirp.end_frequency'],  # type: ignore[arg-type]
            chirp_sweep_time=values['chirp.sweep_time'],  # type: ignore[arg-type]
            burst_cycles=values['burst.cycles'],  # type: ignore[arg-type]
            burst_period=values['burst.period'],  # type: ignore[arg-type]
            noise_bandwidth=values['noise.bandwidth'],  # type: ignore[arg-type]
            noise_seed=values['noise.seed'],  # type: ignore[arg-type]
            noise_period=values['noise.period'],  # type: ignore[arg-type]
        ),
        stroke_limit=ExciterParameters(
            stroke_limit=values['exciter.stroke_limit']  # type: ignore[arg-type]
        ).stroke_limit,
        output_rate=float(values['publish_rate']),  # type: ignore[arg-type]
    )
    gate = GateSettings(
        mode=str(values['gate.mode']),
        fade_time=values['gate.fade_time'],  # type: ignore[arg-type]
        speed_threshold=values['gate.speed_threshold'],  # type: ignore[arg-type]
        start_delay=values['start_delay'],  # type: ignore[arg-type]
        duration=values['duration'],  # type: ignore[arg-type]
    )
    return waveform, gate
