"""The emulated rig: drive, exciter, rope model and accelerometer, stepped sample by sample.

One call of `RigSimulation.step_sample` advances the whole rig over one accelerometer sample
period dt = 1 / accelerometer.rate, from t_k to t_{k+1} = (k + 1) dt:

1. the drive follows the motor speed setpoint (held over the sample) -> l, v, a, jerk at
   t_{k+1};
2. the exciter follows its command (held over the sample; in ideal mode e = u and e', e''
   come from `CommandDerivativeEstimator`) -> e, e', e'' at t_{k+1};
3. the rope model (`RopeModel.step`) advances from t_k to t_{k+1} with the inputs
   [l, v, a, e, e', e''] at both ends (its sub-steps inside the sample follow quintic
   interpolants of l and e through both ends; the model chooses their number from the fastest
   wave);
4. at t_{k+1}: the transverse material acceleration at the sensor point
   x_s = l - sensor.distance_above_car, the axial specific force a - g, and the
   accelerometer's sample of that specific force.

The whole sample is one compiled call (`hoist_rig_sim.rig._kernel`) on preallocated state:
Python only checks the commands and packs the outputs into a RigSample. `step_block` advances
many samples with the commands held in one call (as fast as possible, between command polls).
The drive, exciter and accelerometer objects are views of the compiled state (one
implementation of each model, in `hoist_rig_sim.plant._kernels`).

A numerical divergence of the rope model puts the rig in FAULT: the rope keeps its last good
state (that of t_k), the drive is braked to rest where it stands, `fault` holds the message, and
every further `step_sample` raises until `reset()`. No sample with a non-finite value is ever
returned.
"""

from __future__ import annotations

import math

import numba
from numba.core.types import float64
import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.errors import ModelDivergenceError, ParameterError
from hoist_rig_sim.model.galerkin import RopeInputs, RopeModel, RopeState
from hoist_rig_sim.plant import (
    Accelerometer,
    Drive,
    DriveState,
    Exciter,
)
from hoist_rig_sim.rig import _kernel
from hoist_rig_sim.rig.config import (
    INITIAL_LENGTH,
    RIG_OPTION_SCHEMAS,
    SEED,
    RigConfig,
)
from hoist_rig_sim.rig.estimator import CommandDerivativeEstimator
from hoist_rig_sim.rig.samples import RigBlock, RigSample, RopeSnapshot, sample_of

__all__ = [
    'INITIAL_LENGTH',
    'RIG_OPTION_SCHEMAS',
    'SEED',
    'RigBlock',
    'RigConfig',
    'RigSample',
    'RigSimulation',
    'RopeSnapshot',
]

FloatArray = NDArray[np.float64]


class RigSimulation:
    """The rig, advanced one accelerometer sample at a time (see the module docstring).

    The sample is compiled (`hoist_rig_sim.rig._kernel`): drive, exciter, rope model and
    accelerometer advance on preallocated state in one call; `Drive`, `Exciter` and
    `Accelerometer` are views of that state, so there is one implementation of each model.

    Example:
        >>> rig = RigSimulation(RigConfig())
        >>> sample = rig.step_sample(motor_setpoint=50.0, exciter_command=1e-4, command_age=0.0)
        >>> block = rig.step_block(100, motor_setpoint=50.0, exciter_command=0.0, command_age=0.0)
    """

    _fault: str | None
    _last_sample: RigSample | None
    _last_block: RigBlock | None  # gives last_sample after a step_block, when asked for

    def __init__(self, config: RigConfig | None = None) -> None:
        """Build every model from `config` and put the rig in its initial state.

        Raises:
            ParameterError: an inconsistent configuration (e.g. limit switches off the rope).
        """
        self._config = config = config if config is not None else RigConfig()
        rig = config.rig
        self._dt = 1.0 / config.accelerometer.rate
        self._stroke_limit = config.exciter.stroke_limit
        self._max_speed = config.drive.max_motor_speed
        self._sensor_distance = rig.sensor.distance_above_car
        self._model = model = RopeModel(rig)
        self._initial_state = model.initial_state(
            length=config.start_length, amplitude=config.initial_amplitude
        )
        self._drive = Drive(config.drive, rig, initial_length=config.start_length)
        self._exciter = Exciter(config.exciter)
        self._estimator = (
            CommandDerivativeEstimator(config.derivative_cutoff) if config.exciter.ideal else None
        )
        self._sensor = Accelerometer(config.accelerometer, seed=config.seed)
        self._frequencies: tuple[float, tuple[float, ...]] | None = None  # (length, Hz)
        self._mode_numbers = math.pi * np.arange(1, model.modes + 1)  # i pi
        self._build_compiled_state(config)
        self.reset()

    def _build_compiled_state(self, config: RigConfig) -> None:
        """The kernel's arrays; the plant objects become views of their slices of the state."""
        k, dt = _kernel, self._dt
        params = np.zeros(k.PARAMS)
        params[k.P_DRIVE : k.P_EXCITER] = self._drive.kernel_constants
        params[k.P_EXCITER : k.P_EXCITER_COEFFICIENTS] = self._exciter.kernel_constants
        params[k.P_EXCITER_COEFFICIENTS : k.P_ESTIMATOR] = self._exciter.kernel_coefficients(dt)
        if self._estimator is not None:
            shaker = self._estimator.derivative_filter
            params[k.P_ESTIMATOR : k.P_ESTIMATOR_COEFFICIENTS] = shaker.kernel_constants
            params[k.P_ESTIMATOR_COEFFICIENTS : k.P_SENSOR] = shaker.kernel_coefficients(dt)
            params[k.P_ESTIMATED] = 1.0
        params[k.P_SENSOR : k.P_DT] = self._sensor.kernel_constants
        params[k.P_DT] = dt
        params[k.P_GRAVITY] = config.rig.gravity
        params[k.P_SENSOR_DISTANCE] = self._sensor_distance
        params[k.P_TRAVEL_TOP] = config.rig.travel.min_length
        params[k.P_SHEAVE_RADIUS] = config.drive.sheave_radius
        self._constants = k.pack_constants(params, self._model, dt)
        state = self._state = k.state_buffer(self._model)
        self._drive.adopt_state(state[k.S_DRIVE : k.S_EXCITER])
        self._exciter.adopt_state(state[k.S_EXCITER : k.S_ESTIMATOR])
        if self._estimator is not None:
            self._estimator.derivative_filter.adopt_state(state[k.S_ESTIMATOR : k.S_SENSOR])
        self._sensor.adopt_state(state[k.S_SENSOR : k.S_INDEX])
        self._normals = self._sensor.kernel_normals
        self._outputs = state[k.O_TIME : k.STATE]
        # The compiled sample for exactly these arrays (the rig's own: their types never change),
        # called without numba's dispatch on the argument types (some 0.2-0.4 us per call).
        arrays = (self._constants, state, self._normals)
        self._step = k.step.compile((float64,) * 3 + tuple(numba.typeof(a) for a in arrays))
        self._q, self._q_dot, self._inputs_row, self._end_row = k.rope_views(
            state, self._model.modes
        )

    # -- state -------------------------------------------------------------------------------

    @property
    def config(self) -> RigConfig:
        """The configuration the rig was built from."""
        return self._config

    @property
    def model(self) -> RopeModel:
        """The rope model."""
        return self._model

    @property
    def sample_period(self) -> float:
        """The sample period dt = 1 / accelerometer.rate (s)."""
        return self._dt

    @property
    def index(self) -> int:
        """Samples since the last reset."""
        return self._index

    @property
    def time(self) -> float:
        """Time since the last reset (s)."""
        return self._index * self._dt

    @property
    def fault(self) -> str | None:
        """The divergence that stopped the rig, or None."""
        return self._fault

    @property
    def last_sample(self) -> RigSample | None:
        """The last sample returned by step_sample (or step_block), or None since the reset."""
        if self._last_sample is None and self._last_block is not None:
            self._last_sample = self._last_block.sample(-1)  # made when asked for
        return self._last_sample

    @property
    def drive_state(self) -> DriveState:
        """Status of the drive."""
        return self._drive.state

    @property
    def sheave(self) -> tuple[float, float, float]:
        """The sheave now: angle (rad), speed (rad/s), torque (N m); at rest before a sample.

        The angle as in every sample: (l - travel.min_length) / drive.sheave_radius.
        """
        output = self._drive.output
        top = self._config.rig.travel.min_length
        angle = (output.length - top) / self._config.drive.sheave_radius
        return angle, output.sheave_speed, output.sheave_torque

    @property
    def linear_acceleration_covariance(self) -> tuple[float, ...]:
        """The accelerometer's row-major 3x3 covariance ((m/s^2)^2), see Accelerometer."""
        return self._sensor.linear_acceleration_covariance

    @property
    def exciter_stroke_limit_hits(self) -> int:
        """Samples that ended with the exciter at a hard stop since the last reset."""
        return self._exciter.stroke_limit_hits

    def reset(self) -> None:
        """Back to the initial state, faults cleared.

        The drive is at rest at the initial length, the exciter at rest at 0, the rope in its
        initial shape, the accelerometer restarted from its seed.
        """
        start = self._config.start_length
        self._drive.reset(length=start)
        self._exciter.reset()
        if self._estimator is not None:
            self._estimator.reset()
        self._sensor.reset()
        self._q[:] = self._initial_state.q
        self._q_dot[:] = self._initial_state.q_dot
        self._inputs_row[:] = (start, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._state[_kernel.S_INDEX] = 0.0
        self._state[_kernel.S_JERK] = 0.0
        self._state[_kernel.S_QDD_KNOWN] = 0.0
        self._index = 0
        self._fault = None
        self._last_sample = None
        self._last_block = None

    # -- inputs ------------------------------------------------------------------------------

    def validate_motor_setpoint(self, value: object) -> float:
        """Return a motor speed setpoint (rad/s) the drive accepts, or raise ParameterError.

        Refused: non-numbers, NaN, inf, |value| > drive.max_motor_speed.
        """
        return self._drive.validate_setpoint(value)

    def validate_exciter_command(self, value: object) -> float:
        """Return an exciter command (m) the exciter accepts, or raise ParameterError.

        Refused: non-numbers, NaN, inf, |value| > exciter.stroke_limit.
        """
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError('exciter_command', f'command must be a number, got {value!r}')
        number = float(value)
        if not abs(number) <= self._stroke_limit:  # also refuses NaN
            raise ParameterError(
                'exciter_command',
                f'command must be finite and within +/- exciter.stroke_limit '
                f'({self._stroke_limit!r} m), got {number!r}',
            )
        return number

    def _checked_inputs(
        self, motor_setpoint: float, exciter_command: float, command_age: float
    ) -> tuple[float, float, float]:
        """The inputs as floats, validated; raises as step_sample documents."""
        if self._fault is not None:
            raise ModelDivergenceError(f'the rig is in FAULT until reset: {self._fault}')
        if type(exciter_command) is not float or not abs(exciter_command) <= self._stroke_limit:
            exciter_command = self.validate_exciter_command(exciter_command)
        if type(motor_setpoint) is not float or not abs(motor_setpoint) <= self._max_speed:
            motor_setpoint = self._drive.validate_setpoint(motor_setpoint)
        if type(command_age) is not float or not command_age >= 0.0:
            command_age = _checked_age(command_age)
        return motor_setpoint, exciter_command, command_age

    # -- stepping ----------------------------------------------------------------------------

    def step_sample(
        self, *, motor_setpoint: float, exciter_command: float, command_age: float
    ) -> RigSample:
        """Advance the rig by one sample period with the commands held over it.

        Args:
            motor_setpoint: motor speed setpoint (rad/s), positive lowering.
            exciter_command: commanded exciter displacement (m).
            command_age: age of the last valid speed command (s) on the caller's steady clock,
                math.inf if none was received; above drive.reference_timeout the drive stops.

        Returns:
            The rig at t_{k+1}.

        Raises:
            ParameterError: an invalid input (see the validate_* methods); nothing moved.
            ModelDivergenceError: the rope model diverged in this sample or earlier (FAULT
                until reset()).
        """
        # The checks of _checked_inputs, inline: this runs at 1 kHz and more.
        if self._fault is not None:
            raise ModelDivergenceError(f'the rig is in FAULT until reset: {self._fault}')
        command = exciter_command
        if type(command) is not float or not abs(command) <= self._stroke_limit:
            command = self.validate_exciter_command(command)
        setpoint = motor_setpoint
        if type(setpoint) is not float or not abs(setpoint) <= self._max_speed:
            setpoint = self._drive.validate_setpoint(setpoint)
        age = command_age
        if type(age) is not float or not age >= 0.0:
            age = _checked_age(age)
        constants, state, normals, step = self._constants, self._state, self._normals, self._step
        status = step(setpoint, command, age, constants, state, normals)
        while status:
            self._handle(status)
            status = step(setpoint, command, age, constants, state, normals)
        self._index = index = self._index + 1
        sample = sample_of(index, self._outputs.tolist(), motor_setpoint, command)
        self._last_sample = sample
        self._last_block = None
        return sample

    def step_block(
        self, count: int, *, motor_setpoint: float, exciter_command: float, command_age: float
    ) -> RigBlock:
        """Advance the rig by `count` sample periods with the commands held, in compiled code.

        The same samples as `count` calls of step_sample with these arguments (command_age is
        held as well). A divergence stops the block: the samples before it are returned, the
        rig is in FAULT and `fault` says why.

        Args:
            count: samples to advance, >= 0.
            motor_setpoint: motor speed setpoint (rad/s), positive lowering.
            exciter_command: commanded exciter displacement (m).
            command_age: age of the last valid speed command (s), see step_sample.

        Returns:
            The samples done, as arrays.

        Raises:
            ParameterError: an invalid count or input; nothing moved.
            ModelDivergenceError: the rig was already in FAULT.
        """
        if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 0:
            raise ParameterError('count', f'count must be an integer >= 0, got {count!r}')
        count = int(count)
        setpoint, command, age = self._checked_inputs(motor_setpoint, exciter_command, command_age)
        out = np.empty((_kernel.OUTPUTS, count))
        done = 0
        fault = None
        while done < count:
            done, status = _kernel.step_block(
                count,
                setpoint,
                command,
                age,
                self._constants,
                self._state,
                self._normals,
                out,
                done,
            )
            if status == _kernel.DIVERGED:
                fault = self._divergence()
                break
            if status != _kernel.OK:
                self._handle(status)
        block = RigBlock(out[:, :done], self._index + 1, fault)
        self._index += done
        if done:
            self._last_sample = None
            self._last_block = block
        return block

    def _handle(self, status: int) -> None:
        """Act on a status of the kernel other than OK: refill the normals or raise."""
        if status == _kernel.NEED_NORMALS:
            self._sensor.refill_normals()
            return
        raise ModelDivergenceError(self._divergence())

    def _divergence(self) -> str:
        """Put the rig in FAULT after a divergence (the kernel braked the drive)."""
        dt = self._dt
        count = int(self._state[_kernel.S_SUBSTEPS])
        self._fault = (
            f'rope model diverged in a step of {dt} s ending at length {self._end_row[0]!r} m '
            f'({count} sub-steps): non-finite state or runaway energy '
            f'(t = {(self._index + 1) * dt:.6f} s)'
        )
        return self._fault

    # -- outputs on demand -------------------------------------------------------------------

    def rope_inputs(self) -> RopeInputs:
        """The rope model's inputs at the current time."""
        length, speed, acceleration, e, e_dot, e_ddot = self._inputs_row.tolist()
        return RopeInputs(
            length=length,
            speed=speed,
            acceleration=acceleration,
            jerk=float(self._state[_kernel.S_JERK]),
            excitation=e,
            excitation_velocity=e_dot,
            excitation_acceleration=e_ddot,
        )

    def rope_state(self) -> RopeState:
        """The rope model's state at the current time (a copy)."""
        return RopeState(self._q, self._q_dot)

    def rope_snapshot(self) -> RopeSnapshot:
        """Energy, top tension change, modal coordinates and natural frequencies, now.

        The natural frequencies are those at the length clamped to the travel limits:
        `RopeModel.natural_frequencies` refuses lengths beyond them, and the limit switches sit
        drive.limit_overtravel beyond.
        """
        state, inputs, model = self.rope_state(), self.rope_inputs(), self._model
        length = _clamped_length(inputs.length, model)
        if self._frequencies is None or self._frequencies[0] != length:  # an eigenproblem
            self._frequencies = (length, tuple(model.natural_frequencies(length).tolist()))
        return RopeSnapshot(
            self.time,
            self._sensor_displacement(inputs),
            model.top_tension_change(state, inputs),
            model.energy(state, inputs),
            tuple(state.q.tolist()),
            tuple(state.q_dot.tolist()),
            self._frequencies[1],
        )

    def _sensor_displacement(self, inputs: RopeInputs) -> float:
        """Transverse displacement at the sensor (m): y = sum phi_i(z) q_i + e (1 - z) (Eq. 26).

        `RopeModel.displacement` evaluates the same expansion for any x at ten times the cost.
        """
        zeta = 1.0 - self._sensor_distance / inputs.length
        phi = math.sqrt(2.0) * np.sin(self._mode_numbers * zeta)
        return float(phi @ self._q) + inputs.excitation * (1.0 - zeta)


def _checked_age(value: object) -> float:
    """command_age (s) as a float >= 0 (inf allowed), or raise ParameterError."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError('command_age', f'command_age must be a number, got {value!r}')
    age = float(value)
    if not age >= 0.0:  # also refuses NaN
        raise ParameterError('command_age', f'command_age must be >= 0, got {age!r}')
    return age


def _clamped_length(length: float, model: RopeModel) -> float:
    """The length within the travel limits (the limit switches sit a little beyond them)."""
    travel = model.params.travel
    return min(max(length, travel.min_length), travel.max_length)
