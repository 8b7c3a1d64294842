"""Derivatives of a sampled command stream, for the ideal exciter.

In ideal mode the exciter follows its command exactly (e = u), but the rope model also needs
e' and e''. A ROS command stream (`std_msgs/Float64`) carries only values, so the rig estimates
u' and u'' from the commands it holds at each sample with a state-variable filter: the
critically damped second-order low-pass

    x'' + 2 w_c x' + w_c^2 x = w_c^2 u(t),   w_c = 2 pi f_c,

whose states give the estimates u' ~ x', u'' ~ x'' = w_c^2 (u - x) - 2 w_c x'. It is the shaker
model of `hoist_rig_sim.plant.Exciter` with damping 1 (the same exact discretisation, input
linear between samples), reused as a filter. Its properties:

- exact at steady state for ramps and parabolas (u' and u'' of u = c0 + c1 t + c2 t^2 are
  recovered once the transient, time constant 1 / w_c, has decayed);
- for a sine of frequency f the estimates lag by 2 atan(f / f_c) with gain
  1 / (1 + (f / f_c)^2): at the paper's 0.5 Hz and the default f_c = 20 Hz, 2.9 degrees and
  -0.06 %;
- a command that arrives one sample late (a step of the held value delta = u' dt) gives an
  error of order w_c^2 delta in u'': a lower f_c trades lag for robustness to jitter.
"""

from __future__ import annotations

from dataclasses import fields

from hoist_rig_sim.model.schema import ParameterSchema
from hoist_rig_sim.plant import Exciter, ExciterParameters

__all__ = ['DERIVATIVE_CUTOFF', 'CommandDerivativeEstimator']

_NATURAL_FREQUENCY = next(f for f in fields(ExciterParameters) if f.name == 'natural_frequency')
#: f_c of the estimator (the simulator's `ideal_exciter.derivative_cutoff`): the filter is the
#: exciter model with f_c as its natural frequency, so f_c has exciter.natural_frequency's range.
DERIVATIVE_CUTOFF = ParameterSchema(
    'ideal_exciter.derivative_cutoff',
    20.0,
    "cutoff f_c of the estimator of e' and e'' from the command stream (exciter.ideal); the "
    'range of exciter.natural_frequency (the same filter)',
    _NATURAL_FREQUENCY.metadata['minimum'],
    _NATURAL_FREQUENCY.metadata['maximum'],
    unit='Hz',
)

# The filter must never touch a stroke limit: the command itself is bounded by the node.
_UNBOUNDED_STROKE = 1e30


class CommandDerivativeEstimator:
    """u' and u'' of a command sampled at a fixed period, by a state-variable filter."""

    def __init__(self, cutoff: float) -> None:
        """Set up the filter at rest at u = 0.

        Args:
            cutoff: f_c (Hz), within DERIVATIVE_CUTOFF's range.

        Raises:
            ParameterError: named 'ideal_exciter.derivative_cutoff', in its schema's words.
        """
        self.cutoff = float(DERIVATIVE_CUTOFF.check(cutoff))  # type: ignore[arg-type]
        self._filter = Exciter(
            ExciterParameters(
                natural_frequency=self.cutoff,
                damping_ratio=1.0,
                stroke_limit=_UNBOUNDED_STROKE,
                input_hold='linear',
            )
        )

    @property
    def derivative_filter(self) -> Exciter:
        """The critically damped second-order filter (an exciter model) that estimates u', u''."""
        return self._filter

    def reset(self, command: float = 0.0) -> None:
        """At rest at `command` (m): both derivative estimates zero."""
        self._filter.reset(displacement=command)

    def update(self, dt: float, command: float) -> tuple[float, float]:
        """Take the command held over the next dt (s); return (u' m/s, u'' m/s^2)."""
        state = self._filter.step(dt, command)
        return state.velocity, state.acceleration
