"""The transverse shaker at the rope's top: commanded displacement in, e, e', e'' out.

Dynamic mode: a second-order position-controlled shaker

    x'' + 2 zeta w_n x' + w_n^2 x = w_n^2 u(t),

integrated exactly over each step for an input u that is linear between the previous command
and the current one (``input_hold='linear'``, the default, which keeps e'' continuous across
steps) or held at the current command (``input_hold='zero'``). The discrete-time solution comes
from one matrix exponential per distinct dt (cached), so the update is stable for any dt.
e and e' are states; e'' = w_n^2 (u - e) - 2 zeta w_n e' is the model's own acceleration, so
none of the three is differentiated from samples.

Stroke limit: a hard stop, chosen over a saturated input because a shaker's armature does hit
its end stops. When the armature reaches +/- stroke_limit within a step it ends the step at
rest at the stop (an inelastic stop, resolved at the step's end); while the force presses it
against the stop its acceleration is zero, and it leaves as soon as the force turns inwards.
In ideal mode a command beyond the stroke gives e = +/- stroke_limit, e' = e'' = 0.

Ideal mode: e = u, with e' and e'' supplied by the caller (for the paper's comparisons the
signal generator provides an analytic sine and its derivatives).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import ClassVar, Literal, NamedTuple, get_args

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.schema import check_fields, schema_metadata
from hoist_rig_sim.model.schema import schema_metadata as _meta
from hoist_rig_sim.plant import _checks, _kernels
from hoist_rig_sim.plant.compiled_form import CompiledForm

__all__ = ['ExcitationState', 'Exciter', 'ExciterParameters', 'InputHold']

InputHold = Literal['linear', 'zero']
INPUT_HOLDS: tuple[str, ...] = get_args(InputHold)
_CACHE_SIZE = 8

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class ExciterParameters(_checks.FlatParameters):
    """The shaker (ROS names ``exciter.<field>``).

    The defaults are a small permanent-magnet shaker in a position loop (our choice; the paper
    does not describe its exciter): a closed-loop natural frequency of 50 Hz with damping 0.7
    follows the paper's 0.5 Hz excitation with a gain error of 2e-6 and 0.8 degrees of lag, and
    lies above the rope's first natural frequency over the whole travel (about 6 Hz at 4.8 m to
    37 Hz at 0.8 m); a +/- 5 mm stroke is ten times the paper's 0.5 mm amplitude.

    Attributes:
        natural_frequency: undamped natural frequency f_n = w_n / (2 pi) (Hz).
        damping_ratio: damping ratio zeta (1), >= 0.
        stroke_limit: hard stop at +/- this displacement (m).
        ideal: follow the command exactly (e = u) with caller-supplied derivatives.
        input_hold: 'linear' (command interpolated from the previous one) or 'zero' (held).
    """

    PREFIX: ClassVar[str] = 'exciter'

    natural_frequency: float = field(
        default=50.0, metadata=_meta('Hz', 'natural frequency', 0.01, 1e5)
    )
    damping_ratio: float = field(default=0.7, metadata=_meta('1', 'damping ratio', 0.0, 100.0))
    stroke_limit: float = field(default=5e-3, metadata=_meta('m', 'hard stop at +/- stroke', 1e-6))
    ideal: bool = field(default=False, metadata=_meta('', 'ideal exciter: e = command'))
    input_hold: InputHold = field(
        default='linear',
        metadata=schema_metadata('', 'command between steps', choices=INPUT_HOLDS),
    )

    def __post_init__(self) -> None:
        check_fields(self, 'exciter')  # ranges of the schema, shared with the nodes
        value = _checks.positive('exciter.natural_frequency', self.natural_frequency)
        _checks.set_field(self, 'natural_frequency', value)
        value = _checks.non_negative('exciter.damping_ratio', self.damping_ratio)
        _checks.set_field(self, 'damping_ratio', value)
        _checks.set_field(
            self, 'stroke_limit', _checks.positive('exciter.stroke_limit', self.stroke_limit)
        )
        if not isinstance(self.ideal, bool):
            raise ParameterError(
                'exciter.ideal', f'exciter.ideal must be a bool, got {self.ideal!r}'
            )

    @property
    def angular_frequency(self) -> float:
        """w_n = 2 pi f_n (rad/s)."""
        return 2.0 * math.pi * self.natural_frequency


class ExcitationState(NamedTuple):
    """The excitation at the rope's top at one instant.

    Attributes:
        displacement: e (m).
        velocity: e' (m/s).
        acceleration: e'' (m/s^2).
        at_stroke_limit: the armature is at a hard stop.
    """

    displacement: float
    velocity: float
    acceleration: float
    at_stroke_limit: bool


class Exciter(CompiledForm):
    """The shaker, stepped with explicit state.

    A validated view of the compiled shaker (`hoist_rig_sim.plant._kernels`): the state lives
    in a float64 vector that the rig's compiled sample advances too.
    """

    def __init__(self, params: ExciterParameters) -> None:
        """Set up the shaker at rest at zero displacement.

        Args:
            params: exciter parameters.
        """
        self._params = params
        self._wn2 = params.angular_frequency**2
        self._two_zeta_wn = 2.0 * params.damping_ratio * params.angular_frequency
        self._stroke = params.stroke_limit
        constants = np.empty(_kernels.EXCITER_PARAMETERS)
        constants[_kernels.EP_WN2] = self._wn2
        constants[_kernels.EP_TWO_ZETA_WN] = self._two_zeta_wn
        constants[_kernels.EP_STROKE] = self._stroke
        constants[_kernels.EP_LINEAR_HOLD] = 1.0 if params.input_hold == 'linear' else 0.0
        constants[_kernels.EP_IDEAL] = 1.0 if params.ideal else 0.0
        self._constants = constants
        self._cache: dict[float, FloatArray] = {}
        self._state = np.zeros(_kernels.EXCITER_STATE)
        self._cached: tuple[float, ExcitationState] | None = None  # (ES_STEPS, state)
        self.reset()

    @property
    def params(self) -> ExciterParameters:
        """Exciter parameters."""
        return self._params

    @property
    def state(self) -> ExcitationState:
        """Excitation at the end of the last step (at rest before any)."""
        steps = float(self._state[_kernels.ES_STEPS])
        cached = self._cached
        if cached is None or cached[0] != steps:
            x, v, a, at_limit = self._state[: _kernels.ES_AT_LIMIT + 1].tolist()
            cached = self._cached = (steps, ExcitationState(x, v, a, at_limit != 0.0))
        return cached[1]

    @property
    def stroke_limit_hits(self) -> int:
        """Number of steps that ended at a hard stop since the last reset."""
        return int(self._state[_kernels.ES_LIMIT_HITS])

    def reset(self, *, displacement: float = 0.0) -> None:
        """At rest at displacement (m), with the previous command equal to it."""
        value = _checks.real('displacement', displacement)
        if abs(value) > self._stroke:
            raise ParameterError(
                'displacement',
                f'displacement must lie within +/- exciter.stroke_limit '
                f'({self._stroke!r} m), got {value!r}',
            )
        _kernels.exciter_reset(self._state, value)

    def step(
        self,
        dt: float,
        command: float,
        *,
        command_velocity: float | None = None,
        command_acceleration: float | None = None,
    ) -> ExcitationState:
        """Advance the shaker by dt towards command.

        Args:
            dt: step (s), > 0.
            command: commanded displacement u at the end of the step (m).
            command_velocity: u' (m/s); required in ideal mode, ignored otherwise.
            command_acceleration: u'' (m/s^2); required in ideal mode, ignored otherwise.

        Returns:
            e, e', e'' at the end of the step.

        Raises:
            ParameterError: named 'dt', 'command', 'command_velocity' or
                'command_acceleration' for a missing or non-finite input.
        """
        if not dt > 0.0 or not math.isfinite(dt):
            raise ParameterError('dt', f'dt must be finite and > 0, got {dt!r}')
        if not math.isfinite(command):
            raise ParameterError('command', f'command must be finite, got {command!r}')
        velocity = acceleration = 0.0
        if self._params.ideal:
            velocity = _required('command_velocity', command_velocity)
            acceleration = _required('command_acceleration', command_acceleration)
        _kernels.exciter_step(
            self._constants,
            self.kernel_coefficients(float(dt)),
            self._state,
            float(command),
            velocity,
            acceleration,
        )
        return self.state

    # -- internals ---------------------------------------------------------------------------

    def kernel_coefficients(self, dt: float) -> FloatArray:
        """Exact discrete-time coefficients for dt, from the cache or one matrix exponential.

        x(dt) = Phi x(0) + Gamma_0 u(0) + Gamma_1 (u(dt) - u(0)) / dt for u linear over dt,
        from the exponential of the system augmented with u and u' as states:
        (Phi_00, Phi_01, Phi_10, Phi_11, Gamma_0x, Gamma_0v, Gamma_1x, Gamma_1v).
        """
        cached = self._cache.get(dt)
        if cached is not None:
            return cached
        augmented = np.zeros((4, 4))
        augmented[0, 1] = 1.0
        augmented[1, 0] = -self._wn2
        augmented[1, 1] = -self._two_zeta_wn
        augmented[1, 2] = self._wn2
        augmented[2, 3] = 1.0
        transition = expm(augmented * dt)
        coefficients = np.array(
            [
                transition[0, 0],
                transition[0, 1],
                transition[1, 0],
                transition[1, 1],
                transition[0, 2],
                transition[1, 2],
                transition[0, 3] / dt,
                transition[1, 3] / dt,
            ]
        )
        if len(self._cache) >= _CACHE_SIZE:
            self._cache.pop(next(iter(self._cache)))
        self._cache[dt] = coefficients
        return coefficients


def _required(name: str, value: float | None) -> float:
    if value is None:
        raise ParameterError(name, f'{name} is required in ideal mode (exciter.ideal)')
    if not math.isfinite(value):
        raise ParameterError(name, f'{name} must be finite, got {value!r}')
    return float(value)
