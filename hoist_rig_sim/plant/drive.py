"""Frequency converter, motor and traction sheave: motor speed setpoint in, rope motion out.

Sign convention (CONTRACT.md): a positive motor speed lowers the car, the rope pays out and
the rope length l grows. The chain is

    setpoint -> ramp generator (acceleration / deceleration limits, optional jerk limit)
             -> speed reference -> motor, first-order lag tau -> motor speed omega_m
             -> gear ratio i, sheave radius R -> rope speed v = omega_m / i * R -> l = int v dt

Within one step the ramp generator follows its time-optimal plan exactly (segments of constant
jerk) and the first-order lag is solved in closed form for that piecewise-quadratic input, so
l, v, a and the jerk at the ends of each step are exact for the model whatever dt is: the rope
stepper gets kinematics with continuous v and a, and a jerk that only jumps.

Limit switches sit at ``travel.min_length - limit_overtravel`` (car at the top: upper limit)
and ``travel.max_length + limit_overtravel`` (car at the bottom: lower limit). Reaching one
stops the drive at once (brake: speed, acceleration and jerk zero), latches a fault, and from
then on only setpoints that move away from that limit are followed until ``reset_fault()``.

Loss of reference: when the caller reports a command age above ``reference_timeout``, the
drive ramps to a stop on its deceleration ramp and reports STOPPING_NO_REFERENCE until
commands return. The age is measured by the caller on a steady (monotonic wall) clock, so the
watchdog still fires when simulated time stalls, while the plant steps on simulated time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math
from typing import TYPE_CHECKING, ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.schema import check_fields
from hoist_rig_sim.model.schema import schema_metadata as _meta
from hoist_rig_sim.plant import _checks, _kernels
from hoist_rig_sim.plant.compiled_form import CompiledForm

if TYPE_CHECKING:
    from hoist_rig_sim.model.parameters import RigParameters

__all__ = ['DRIVE_STATES', 'Drive', 'DriveOutput', 'DriveParameters', 'DriveState']

FloatArray = NDArray[np.float64]

# Motor speed (rad/s) below which the drive counts as standing still.
STANDSTILL_SPEED = _kernels.STANDSTILL_SPEED


@dataclass(frozen=True, kw_only=True)
class DriveParameters(_checks.FlatParameters):
    """Frequency converter, motor and traction sheave (ROS names ``drive.<field>``).

    The defaults are a small geared induction-motor drive that reaches the paper's motion
    (v_max 0.55 m/s, a_max 0.4 m/s^2) with headroom: sheave radius 0.05 m and gear 10 give
    0.005 m of rope per motor radian, so 0.55 m/s is 110 rad/s (1050 rpm) at the motor.

    Attributes:
        gear_ratio: motor revolutions per sheave revolution i (1).
        sheave_radius: traction sheave radius R (m).
        max_motor_speed: largest accepted setpoint magnitude (rad/s); 150 rad/s is about the
            rated speed of a 4-pole 50 Hz induction motor (1430 rpm), 0.75 m/s at the rope.
        acceleration_limit: ramp limit while the speed magnitude grows (rad/s^2); 100 rad/s^2
            is 0.5 m/s^2 at the rope.
        deceleration_limit: ramp limit while the speed magnitude shrinks (rad/s^2).
        jerk_limit: S-curve limit of the ramp's acceleration rate (rad/s^3), 0 disables it;
            1000 rad/s^3 is 5 m/s^3 at the rope (S-rounding of 0.1 s at 100 rad/s^2), above
            travel.max_jerk so that S-curve profiles pass unchanged.
        motor_time_constant: first-order lag of motor speed behind the reference (s), 0 for
            an ideal motor; 0.02 s is the speed response of a V/f or sensorless vector drive.
        reference_timeout: command age after which the drive ramps to a stop (s).
        limit_overtravel: distance of the limit switches beyond the travel limits (m), so that
            a motion that ends exactly at a travel limit does not trip them.
    """

    PREFIX: ClassVar[str] = 'drive'

    gear_ratio: float = field(
        default=10.0, metadata=_meta('1', 'motor turns per sheave turn', 0.01, 1000.0)
    )
    sheave_radius: float = field(
        default=0.05, metadata=_meta('m', 'traction sheave radius', 1e-3, 10.0)
    )
    max_motor_speed: float = field(
        default=150.0, metadata=_meta('rad/s', 'largest accepted motor speed setpoint', 1e-3, 1e4)
    )
    acceleration_limit: float = field(
        default=100.0, metadata=_meta('rad/s^2', 'ramp limit while |speed| grows', 1e-3, 1e6)
    )
    deceleration_limit: float = field(
        default=100.0, metadata=_meta('rad/s^2', 'ramp limit while |speed| shrinks', 1e-3, 1e6)
    )
    jerk_limit: float = field(
        default=1000.0,
        metadata=_meta('rad/s^3', 'S-curve limit of the ramp, 0 disables', 0.0, 1e8),
    )
    motor_time_constant: float = field(
        default=0.02, metadata=_meta('s', 'first-order lag of the motor, 0 = ideal', 0.0, 10.0)
    )
    reference_timeout: float = field(
        default=0.5,
        metadata=_meta('s', 'command age after which the drive ramps to a stop', 1e-3, 3600.0),
    )
    limit_overtravel: float = field(
        default=0.05, metadata=_meta('m', 'limit switches beyond the travel limits', 0.0, 10.0)
    )

    def __post_init__(self) -> None:
        check_fields(self, 'drive')  # ranges of the schema, shared with the nodes
        for name in (
            'gear_ratio',
            'sheave_radius',
            'max_motor_speed',
            'acceleration_limit',
            'deceleration_limit',
            'reference_timeout',
        ):
            _checks.set_field(self, name, _checks.positive(f'drive.{name}', getattr(self, name)))
        for name in ('jerk_limit', 'motor_time_constant', 'limit_overtravel'):
            value = _checks.non_negative(f'drive.{name}', getattr(self, name))
            _checks.set_field(self, name, value)

    @property
    def rope_per_motor_radian(self) -> float:
        """Rope paid out per motor radian R / i (m/rad)."""
        return self.sheave_radius / self.gear_ratio

    def rope_speed(self, motor_speed: float) -> float:
        """Rope speed (m/s) for a motor speed (rad/s)."""
        return motor_speed * self.rope_per_motor_radian

    def motor_speed(self, rope_speed: float) -> float:
        """Motor speed (rad/s) for a rope speed (m/s)."""
        return rope_speed / self.rope_per_motor_radian

    def check_setpoint(self, setpoint: object) -> float:
        """Return a valid motor speed setpoint (rad/s) as float, or raise.

        The node calls this before the model sees a command, so that a refused command
        never reaches the plant.

        Raises:
            ParameterError: named 'setpoint'; not a finite number or beyond max_motor_speed.
        """
        value = _checks.real('setpoint', setpoint)
        if abs(value) > self.max_motor_speed:
            raise ParameterError(
                'setpoint',
                f'setpoint must lie within +/- drive.max_motor_speed '
                f'({self.max_motor_speed!r} rad/s), got {value!r}',
            )
        return value


class DriveState(enum.Enum):
    """Status of the drive, as reported in diagnostics."""

    READY = 'ready'
    """At rest with a valid reference."""
    RUNNING = 'running'
    """Following the setpoint."""
    STOPPING_NO_REFERENCE = 'stopping_no_reference'
    """Warning: no command within reference_timeout; ramping to (or held at) a stop."""
    FAULT_LIMIT_UPPER = 'fault_limit_upper'
    """Latched: the upper limit switch (shortest rope, car at the top) was reached."""
    FAULT_LIMIT_LOWER = 'fault_limit_lower'
    """Latched: the lower limit switch (longest rope, car at the bottom) was reached."""

    @property
    def is_fault(self) -> bool:
        """True for the latched limit-switch faults."""
        return self in (DriveState.FAULT_LIMIT_UPPER, DriveState.FAULT_LIMIT_LOWER)


class DriveOutput(NamedTuple):
    """State of the drive at the end of a step (a tuple: cheap to build at 1 kHz).

    Attributes:
        length: rope length l (m).
        speed: rope speed v = dl/dt (m/s), positive lowering.
        acceleration: rope acceleration a = dv/dt (m/s^2).
        jerk: da/dt (m/s^3).
        motor_speed: motor shaft speed (rad/s).
        motor_speed_reference: output of the converter's ramp generator (rad/s).
        sheave_angle: traction sheave angle (rad), zero at the initial length, positive
            paying out.
        sheave_speed: sheave angular velocity (rad/s).
        sheave_torque: torque of the car-side rope on the sheave (N m), positive in the
            pay-out direction: (m_car + rho l) (g - a) R.
        state: drive status.
        setpoint_refused: the setpoint pointed into a latched limit and was replaced by zero.
    """

    length: float
    speed: float
    acceleration: float
    jerk: float
    motor_speed: float
    motor_speed_reference: float
    sheave_angle: float
    sheave_speed: float
    sheave_torque: float
    state: DriveState
    setpoint_refused: bool


class Drive(CompiledForm):
    """The converter, motor and sheave, stepped with explicit state.

    A validated view of the compiled drive (`hoist_rig_sim.plant._kernels`): the state lives
    in a float64 vector that the rig's compiled sample advances too.

    Example:
        >>> drive = Drive(DriveParameters(), RigParameters())
        >>> out = drive.step(1e-3, setpoint=50.0, command_age=0.0)
    """

    def __init__(
        self,
        params: DriveParameters,
        rig: RigParameters,
        *,
        initial_length: float | None = None,
    ) -> None:
        """Set up the drive at rest.

        Args:
            params: drive parameters.
            rig: rig parameters: travel limits, car mass, rope density and gravity.
            initial_length: rope length at rest to start from (m); default
                travel.min_length (the car at the top, where the paper's runs start).

        Raises:
            ParameterError: initial_length outside the limit switches.
        """
        self._params = params
        self._rig = rig
        travel = rig.travel
        self._upper_switch = travel.min_length - params.limit_overtravel
        self._lower_switch = travel.max_length + params.limit_overtravel
        if self._upper_switch <= 0.0:
            raise ParameterError(
                'drive.limit_overtravel',
                f'drive.limit_overtravel must be < travel.min_length ({travel.min_length!r} m), '
                f'got {params.limit_overtravel!r}',
            )
        start = travel.min_length if initial_length is None else initial_length
        self._initial_length = self._check_length(start)
        self._max_speed = params.max_motor_speed
        constants = np.empty(_kernels.DRIVE_PARAMETERS)
        constants[_kernels.DP_TAU] = params.motor_time_constant
        constants[_kernels.DP_JERK_LIMIT] = params.jerk_limit
        constants[_kernels.DP_ACCELERATION_LIMIT] = params.acceleration_limit
        constants[_kernels.DP_DECELERATION_LIMIT] = params.deceleration_limit
        constants[_kernels.DP_REFERENCE_TIMEOUT] = params.reference_timeout
        constants[_kernels.DP_ROPE_PER_RADIAN] = params.rope_per_motor_radian
        constants[_kernels.DP_GEAR_RATIO] = params.gear_ratio
        constants[_kernels.DP_SHEAVE_RADIUS] = params.sheave_radius
        constants[_kernels.DP_HANGING_MASS] = rig.car.mass
        constants[_kernels.DP_ROPE_DENSITY] = rig.rope.linear_density
        constants[_kernels.DP_GRAVITY] = rig.gravity
        constants[_kernels.DP_UPPER_SWITCH] = self._upper_switch
        constants[_kernels.DP_LOWER_SWITCH] = self._lower_switch
        self._constants = constants
        self._state = np.zeros(_kernels.DRIVE_STATE)
        self._cached: tuple[float, DriveOutput] | None = None  # (DS_STEPS, output)
        self.reset()

    @property
    def params(self) -> DriveParameters:
        """Drive parameters."""
        return self._params

    @property
    def state(self) -> DriveState:
        """Current status."""
        return DRIVE_STATES[int(self._state[_kernels.DS_STATE])]

    @property
    def output(self) -> DriveOutput:
        """State at the end of the last step (at rest at the initial length before any)."""
        steps = float(self._state[_kernels.DS_STEPS])
        cached = self._cached
        if cached is None or cached[0] != steps:
            v = self._state[_kernels.DRIVE_OUTPUTS].tolist()
            output = DriveOutput(
                v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8],
                DRIVE_STATES[int(v[9])], v[10] != 0.0,
            )  # fmt: skip
            cached = self._cached = (steps, output)
        return cached[1]

    @property
    def limit_switch_lengths(self) -> tuple[float, float]:
        """Rope lengths (m) of the (upper, lower) limit switches."""
        return self._upper_switch, self._lower_switch

    def validate_setpoint(self, setpoint: object) -> float:
        """Return setpoint (rad/s) as float if the drive accepts it, else raise ParameterError."""
        return self._params.check_setpoint(setpoint)

    def reset(self, *, length: float | None = None) -> None:
        """Back to rest, faults cleared, at length (m) or at the initial length."""
        if length is not None:
            self._initial_length = self._check_length(length)
        _kernels.drive_reset(self._constants, self._state, self._initial_length)

    def reset_fault(self) -> None:
        """Clear a latched limit-switch fault; the drive stays at rest where it is."""
        state = self._state
        state[_kernels.DS_FAULT] = _kernels.NO_FAULT
        if self.state.is_fault:
            state[_kernels.DS_STATE] = _kernels.READY
            state[_kernels.DS_REFUSED] = 0.0
            state[_kernels.DS_STEPS] += 1.0

    def step(self, dt: float, *, setpoint: float, command_age: float = 0.0) -> DriveOutput:
        """Advance the drive by dt.

        Args:
            dt: step (s), > 0.
            setpoint: motor speed setpoint (rad/s), positive lowering; held over the step.
            command_age: time since the last valid command (s) on the caller's steady clock;
                math.inf if none was ever received.

        Returns:
            The drive at the end of the step.

        Raises:
            ParameterError: named 'dt', 'setpoint' or 'command_age' for an invalid input.
        """
        if not dt > 0.0 or not math.isfinite(dt):
            raise ParameterError('dt', f'dt must be finite and > 0, got {dt!r}')
        if type(setpoint) is not float or not abs(setpoint) <= self._max_speed:  # NaN fails
            setpoint = self._params.check_setpoint(setpoint)
        if not command_age >= 0.0:  # also refuses NaN
            raise ParameterError('command_age', f'command_age must be >= 0, got {command_age!r}')
        _kernels.drive_step(self._constants, self._state, float(dt), setpoint, float(command_age))
        return self.output

    # -- internals ---------------------------------------------------------------------------

    def _check_length(self, length: float) -> float:
        value = _checks.real('initial_length', length)
        if not self._upper_switch <= value <= self._lower_switch:
            raise ParameterError(
                'initial_length',
                f'initial_length must lie between the limit switches '
                f'[{self._upper_switch!r}, {self._lower_switch!r}] m, got {value!r}',
            )
        return value


DRIVE_STATES: tuple[DriveState, ...] = (
    DriveState.READY,
    DriveState.RUNNING,
    DriveState.STOPPING_NO_REFERENCE,
    DriveState.FAULT_LIMIT_UPPER,
    DriveState.FAULT_LIMIT_LOWER,
)
"""DriveState by its code in the compiled state (`RigBlock.drive_state`)."""
