"""Compiled kernels of the plant models (numba, cached on disk): the one implementation of each.

Private: `Drive`, `Exciter` and `Accelerometer` validate their arguments and call these, and
the rig's compiled sample (`hoist_rig_sim.rig._kernel`) calls them on its own state. Every
model keeps its constants in a parameter vector and its state in a state vector (float64,
C-contiguous), indexed by the names below (numba freezes these module constants); a state
vector is changed in place and never reallocated, so a Python object may be a view of a larger
buffer. Flags and codes are stored as floats (0.0 / 1.0, small integers).

The arithmetic is written as the Python models were, operation for operation (no fastmath),
so results are the same floats.
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit
import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim import kernel_cache  # noqa: F401 (before the decorators: keys the cache)

Array = NDArray[np.float64]

# No reference counting (numba's NRT): these kernels allocate nothing and return no array, they
# only borrow their arguments and make views of them; with NRT each view and array argument
# costs an atomic increment and decrement (see `hoist_rig_sim.model._kernels`).
_BORROWING: dict[str, Any] = {'_nrt': False}

# -- drive -------------------------------------------------------------------------------------
# DriveState codes (the order of hoist_rig_sim.plant.DriveState).
READY = 0
RUNNING = 1
STOPPING_NO_REFERENCE = 2
FAULT_LIMIT_UPPER = 3
FAULT_LIMIT_LOWER = 4
NO_FAULT = -1

# Motor speed (rad/s) below which the drive counts as standing still.
STANDSTILL_SPEED = 1e-3
# A decaying motor speed below this (rad/s) with a settled zero reference is set to rest.
REST_SNAP_SPEED = 1e-9
STEP_END_TOLERANCE = 1.0 + 1e-9

# Drive parameters.
DP_TAU = 0  # motor time constant (s)
DP_JERK_LIMIT = 1  # rad/s^3, 0 = off
DP_ACCELERATION_LIMIT = 2  # rad/s^2
DP_DECELERATION_LIMIT = 3  # rad/s^2
DP_REFERENCE_TIMEOUT = 4  # s
DP_ROPE_PER_RADIAN = 5  # m/rad
DP_GEAR_RATIO = 6  # 1
DP_SHEAVE_RADIUS = 7  # m
DP_HANGING_MASS = 8  # kg
DP_ROPE_DENSITY = 9  # kg/m
DP_GRAVITY = 10  # m/s^2
DP_UPPER_SWITCH = 11  # m
DP_LOWER_SWITCH = 12  # m
DRIVE_PARAMETERS = 13

# Drive state: the integrator's state, then the outputs of the last step (DriveOutput's order).
DS_REFERENCE_ACCELERATION = 0  # rad/s^2
DS_FAULT = 1  # latched fault code, NO_FAULT if none
DS_INITIAL_LENGTH = 2  # m, where sheave_angle is zero
DS_STEPS = 3  # steps and resets so far (lets a Python view know its cache is stale)
DS_LENGTH = 4  # m
DS_SPEED = 5  # m/s
DS_ACCELERATION = 6  # m/s^2
DS_JERK = 7  # m/s^3
DS_MOTOR_SPEED = 8  # rad/s
DS_REFERENCE = 9  # rad/s, the ramp generator's output
DS_SHEAVE_ANGLE = 10  # rad
DS_SHEAVE_SPEED = 11  # rad/s
DS_SHEAVE_TORQUE = 12  # N m
DS_STATE = 13  # DriveState code
DS_REFUSED = 14  # 1.0 if the setpoint was refused
DS_PLAN = 15  # 9 entries: work space of the ramp plan (3 segments x 3)
DRIVE_STATE = 24
DRIVE_OUTPUTS = slice(DS_LENGTH, DS_PLAN)


@njit(cache=True, **_BORROWING)
def _python_max(a: float, b: float) -> float:
    """max(a, b) as Python's builtin chooses (the first unless the second is greater)."""
    return b if b > a else a


@njit(cache=True, **_BORROWING)
def _drive_plan(p: Array, s: Array, target: float, plan: Array) -> int:
    """Time-optimal ramp from the current reference to target, into plan rows.

    Rows are (duration s, acceleration at the segment's start rad/s^2, jerk rad/s^3) whose end
    is the target with zero acceleration. Returns the number of segments (0: already there).
    """
    r0 = s[DS_REFERENCE]
    a0 = s[DS_REFERENCE_ACCELERATION]
    error = target - r0
    if error == 0.0 and a0 == 0.0:
        return 0
    speeding_up = r0 == 0.0 or (error > 0.0) == (r0 > 0.0)
    limit = p[DP_ACCELERATION_LIMIT] if speeding_up else p[DP_DECELERATION_LIMIT]
    jerk = p[DP_JERK_LIMIT]
    if jerk == 0.0:
        direction = 1.0 if error > 0.0 else -1.0
        plan[0, 0], plan[0, 1], plan[0, 2] = abs(error) / limit, direction * limit, 0.0
        return 1
    # Velocity change if the acceleration were brought to zero now at full jerk.
    stopping = a0 * abs(a0) / (2.0 * jerk)
    if error == stopping:
        plan[0, 0], plan[0, 1], plan[0, 2] = abs(a0) / jerk, a0, -math.copysign(jerk, a0)
        return 1
    sign = 1.0 if error > stopping else -1.0
    a0s = sign * a0  # the frame where the motion goes up
    errors = sign * error
    peak = math.sqrt(_python_max(jerk * errors + 0.5 * a0s * a0s, 0.0))
    if peak <= limit:
        rise = _python_max((peak - a0s) / jerk, 0.0)
        plan[0, 0], plan[0, 1], plan[0, 2] = rise, a0, sign * jerk
        plan[1, 0], plan[1, 1], plan[1, 2] = peak / jerk, sign * peak, -sign * jerk
        return 2
    rise_jerk = jerk if limit >= a0s else -jerk
    rise = abs(limit - a0s) / jerk
    rise_change = (limit * limit - a0s * a0s) / (2.0 * rise_jerk)
    fall_change = limit * limit / (2.0 * jerk)
    cruise = _python_max((errors - rise_change - fall_change) / limit, 0.0)
    plan[0, 0], plan[0, 1], plan[0, 2] = rise, a0, sign * rise_jerk
    plan[1, 0], plan[1, 1], plan[1, 2] = cruise, sign * limit, 0.0
    plan[2, 0], plan[2, 1], plan[2, 2] = limit / jerk, sign * limit, -sign * jerk
    return 3


@njit(cache=True, **_BORROWING)
def _drive_lag_segment(p: Array, s: Array, acceleration: float, jerk: float, h: float) -> float:
    """Advance reference and motor over h with reference r0 + a t + j t^2 / 2, exactly.

    Returns the motor angle travelled (rad).
    """
    r0 = s[DS_REFERENCE]
    w0 = s[DS_MOTOR_SPEED]
    b = acceleration
    c = 0.5 * jerk
    tau = p[DP_TAU]
    reference = r0 + (b + c * h) * h
    reference_acceleration = b + 2.0 * c * h
    s[DS_REFERENCE] = reference
    s[DS_REFERENCE_ACCELERATION] = reference_acceleration
    if tau == 0.0:
        s[DS_MOTOR_SPEED] = reference
        return (r0 + (0.5 * b + c * h / 3.0) * h) * h
    # Particular solution w_p = r - tau r' + tau^2 r'' plus the decaying homogeneous part.
    wp0 = r0 - tau * b + 2.0 * c * tau * tau
    wp1 = reference - tau * reference_acceleration + 2.0 * c * tau * tau
    decay = math.exp(-h / tau)
    offset = w0 - wp0
    s[DS_MOTOR_SPEED] = wp1 + offset * decay
    particular_integral = (wp0 + (0.5 * (b - 2.0 * c * tau) + c * h / 3.0) * h) * h
    return particular_integral - offset * tau * math.expm1(-h / tau)


@njit(cache=True, **_BORROWING)
def _drive_motor_acceleration(p: Array, s: Array) -> float:
    tau = p[DP_TAU]
    if tau == 0.0:
        return s[DS_REFERENCE_ACCELERATION]
    return (s[DS_REFERENCE] - s[DS_MOTOR_SPEED]) / tau


@njit(cache=True, **_BORROWING)
def _drive_advance(p: Array, s: Array, target: float, dt: float) -> tuple[float, float]:
    """Run ramp generator and motor over dt; return (motor angle travelled, motor jerk)."""
    plan = s[DS_PLAN : DS_PLAN + 9].reshape((3, 3))
    segments = _drive_plan(p, s, target, plan)
    remaining = dt
    angle = 0.0
    segment_jerk = 0.0
    complete = True
    for k in range(segments):
        duration = plan[k, 0]
        segment_jerk = plan[k, 2]
        # A segment ending within rounding of the step's end completes in this step.
        h = duration if duration <= remaining * STEP_END_TOLERANCE else remaining
        angle += _drive_lag_segment(p, s, plan[k, 1], segment_jerk, h)
        remaining -= h
        if h < duration:
            complete = False
            break
    if complete:
        # The plan is complete within the step: the reference holds the target.
        s[DS_REFERENCE] = target
        s[DS_REFERENCE_ACCELERATION] = 0.0
        segment_jerk = 0.0
        if remaining > 0.0:
            angle += _drive_lag_segment(p, s, 0.0, 0.0, remaining)
    if (
        s[DS_REFERENCE] == 0.0
        and s[DS_REFERENCE_ACCELERATION] == 0.0
        and abs(s[DS_MOTOR_SPEED]) < REST_SNAP_SPEED
    ):
        s[DS_MOTOR_SPEED] = 0.0
    tau = p[DP_TAU]
    if tau == 0.0:
        return angle, segment_jerk
    return angle, (s[DS_REFERENCE_ACCELERATION] - _drive_motor_acceleration(p, s)) / tau


@njit(cache=True, **_BORROWING)
def _drive_outputs(
    p: Array, s: Array, motor_acceleration: float, motor_jerk: float, state: int, refused: bool
) -> None:
    k = p[DP_ROPE_PER_RADIAN]
    length = s[DS_LENGTH]
    motor_speed = s[DS_MOTOR_SPEED]
    acceleration = motor_acceleration * k
    tension = (p[DP_HANGING_MASS] + p[DP_ROPE_DENSITY] * length) * (p[DP_GRAVITY] - acceleration)
    s[DS_SPEED] = motor_speed * k
    s[DS_ACCELERATION] = acceleration
    s[DS_JERK] = motor_jerk * k
    s[DS_SHEAVE_ANGLE] = (length - s[DS_INITIAL_LENGTH]) / p[DP_SHEAVE_RADIUS]
    s[DS_SHEAVE_SPEED] = motor_speed / p[DP_GEAR_RATIO]
    s[DS_SHEAVE_TORQUE] = tension * p[DP_SHEAVE_RADIUS]
    s[DS_STATE] = state
    s[DS_REFUSED] = 1.0 if refused else 0.0
    s[DS_STEPS] += 1.0


@njit(cache=True, **_BORROWING)
def drive_reset(p: Array, s: Array, length: float) -> None:
    """At rest at length (m), which becomes the sheave angle's zero; faults cleared."""
    s[DS_INITIAL_LENGTH] = length
    s[DS_LENGTH] = length
    s[DS_REFERENCE] = 0.0
    s[DS_REFERENCE_ACCELERATION] = 0.0
    s[DS_MOTOR_SPEED] = 0.0
    s[DS_FAULT] = NO_FAULT
    _drive_outputs(p, s, 0.0, 0.0, READY, False)


@njit(cache=True, **_BORROWING)
def drive_step(p: Array, s: Array, dt: float, setpoint: float, command_age: float) -> None:
    """Advance the drive by dt (s) with the setpoint (rad/s) held; the inputs are valid."""
    fault = int(s[DS_FAULT])
    target = setpoint
    refused = False
    if (fault == FAULT_LIMIT_LOWER and setpoint > 0.0) or (
        fault == FAULT_LIMIT_UPPER and setpoint < 0.0
    ):
        target, refused = 0.0, True  # it points into the latched limit
    reference_lost = command_age > p[DP_REFERENCE_TIMEOUT]
    if reference_lost:
        target = 0.0
    travelled_angle, jerk = _drive_advance(p, s, target, dt)
    length = s[DS_LENGTH] + travelled_angle * p[DP_ROPE_PER_RADIAN]
    tripped = NO_FAULT
    if travelled_angle > 0.0 and length >= p[DP_LOWER_SWITCH]:
        tripped = FAULT_LIMIT_LOWER
    elif travelled_angle < 0.0 and length <= p[DP_UPPER_SWITCH]:
        tripped = FAULT_LIMIT_UPPER
    if tripped != NO_FAULT:
        fault = tripped
        s[DS_FAULT] = tripped
        length = p[DP_UPPER_SWITCH] if tripped == FAULT_LIMIT_UPPER else p[DP_LOWER_SWITCH]
        s[DS_REFERENCE] = 0.0
        s[DS_REFERENCE_ACCELERATION] = 0.0
        s[DS_MOTOR_SPEED] = 0.0
        jerk = 0.0
    s[DS_LENGTH] = length
    if fault != NO_FAULT:
        state = fault
    elif reference_lost:
        state = STOPPING_NO_REFERENCE
    elif target != 0.0 or abs(s[DS_MOTOR_SPEED]) > STANDSTILL_SPEED or s[DS_REFERENCE] != 0.0:
        state = RUNNING
    else:
        state = READY
    _drive_outputs(p, s, _drive_motor_acceleration(p, s), jerk, state, refused)


# -- exciter -----------------------------------------------------------------------------------
# Exciter parameters; the discrete-time coefficients of one dt travel separately (8 values:
# p00, p01, p10, p11, gamma_x, gamma_v, slope_x, slope_v, see Exciter._coefficients).
EP_WN2 = 0  # w_n^2 (1/s^2)
EP_TWO_ZETA_WN = 1  # 2 zeta w_n (1/s)
EP_STROKE = 2  # m
EP_LINEAR_HOLD = 3  # 1.0: input linear between commands, 0.0: held
EP_IDEAL = 4  # 1.0: e = u
EXCITER_PARAMETERS = 5
EXCITER_COEFFICIENTS = 8

# Exciter state.
ES_POSITION = 0  # e (m)
ES_VELOCITY = 1  # e' (m/s)
ES_ACCELERATION = 2  # e'' (m/s^2)
ES_AT_LIMIT = 3  # 1.0 at a hard stop
ES_COMMAND = 4  # the previous command (m)
ES_LIMIT_HITS = 5  # steps that ended at a hard stop since the last reset
ES_STEPS = 6  # steps and resets so far
EXCITER_STATE = 7


@njit(cache=True, **_BORROWING)
def exciter_reset(s: Array, displacement: float) -> None:
    """At rest at displacement (m), with the previous command equal to it."""
    s[ES_POSITION] = displacement
    s[ES_VELOCITY] = 0.0
    s[ES_ACCELERATION] = 0.0
    s[ES_AT_LIMIT] = 0.0
    s[ES_COMMAND] = displacement
    s[ES_LIMIT_HITS] = 0.0
    s[ES_STEPS] += 1.0


@njit(cache=True, **_BORROWING)
def _exciter_finish(p: Array, s: Array, x: float, v: float, acceleration: float) -> None:
    """Apply the hard stop and store the state."""
    stroke = p[EP_STROKE]
    at_limit = abs(x) >= stroke
    if at_limit:
        # Inelastic stop: no motion into it, and the stop takes any force pressing on it.
        x = math.copysign(stroke, x)
        if v * x > 0.0:
            v = 0.0
        if v == 0.0 and acceleration * x > 0.0:
            acceleration = 0.0
        s[ES_LIMIT_HITS] += 1.0
    s[ES_POSITION] = x
    s[ES_VELOCITY] = v
    s[ES_ACCELERATION] = acceleration
    s[ES_AT_LIMIT] = 1.0 if at_limit else 0.0
    s[ES_STEPS] += 1.0


@njit(cache=True, **_BORROWING)
def exciter_step(
    p: Array,
    c: Array,
    s: Array,
    command: float,
    command_velocity: float,
    command_acceleration: float,
) -> None:
    """Advance the shaker over the dt of the coefficients c towards command (m).

    The derivatives of the command are used in ideal mode only.
    """
    stroke = p[EP_STROKE]
    if p[EP_IDEAL] != 0.0:
        s[ES_COMMAND] = command
        if abs(command) > stroke:
            _exciter_finish(p, s, command, 0.0, 0.0)
        else:
            _exciter_finish(p, s, command, command_velocity, command_acceleration)
        return
    start = s[ES_COMMAND] if p[EP_LINEAR_HOLD] != 0.0 else command
    x0 = s[ES_POSITION]
    v0 = s[ES_VELOCITY]
    slope_term = command - start
    x = c[0] * x0 + c[1] * v0 + c[4] * start + c[6] * slope_term
    v = c[2] * x0 + c[3] * v0 + c[5] * start + c[7] * slope_term
    s[ES_COMMAND] = command
    if abs(x) > stroke:
        # It reached the stop within the step: an inelastic stop leaves it at rest there.
        x = math.copysign(stroke, x)
        v = 0.0
    acceleration = p[EP_WN2] * (command - x) - p[EP_TWO_ZETA_WN] * v
    _exciter_finish(p, s, x, v, acceleration)


# -- accelerometer -----------------------------------------------------------------------------
NORMALS_PER_ROW = 6  # 3 white + 3 bias-drive normal variates per output sample

# Accelerometer parameters.
AP_STDDEV = 0  # white noise per sample (m/s^2)
AP_MEAN = 1  # m/s^2
AP_RANGE = 2  # saturation (m/s^2)
AP_PRECISION = 3  # LSB (m/s^2), 0 = off
AP_DYNAMIC = 4  # 1.0: Gauss-Markov drift on
AP_TAU = 5  # correlation time (s)
AP_SIGMA_B = 6  # m/s^2/sqrt(s)
AP_FILTER = 7  # 1.0: anti-alias biquad on
AP_B0 = 8  # biquad (b0, b1, b2, a1, a2)
AP_B1 = 9
AP_B2 = 10
AP_A1 = 11
AP_A2 = 12
ACCELEROMETER_PARAMETERS = 13

# Accelerometer state.
AS_NEXT_ROW = 0  # next unused row of the normals buffer
AS_HAS_TIME = 1  # 1.0 once a sample was taken
AS_LAST_TIME = 2  # s
AS_LAST_DT = 3  # s, the dt of the drift coefficients (-1 before any)
AS_PHI = 4  # exp(-dt / tau)
AS_DRIVE_STDDEV = 5  # m/s^2
AS_BIAS = 6  # 3 entries (m/s^2)
AS_FILTER_READY = 9  # 1.0 once the biquad was started
AS_FILTER = 10  # 6 entries: (z0, z1) of x, y, z (DF2T)
ACCELEROMETER_STATE = 16

OK = 0
NEED_NORMALS = 1


@njit(cache=True, **_BORROWING)
def _digitise(p: Array, value: float) -> float:
    """Saturate at the range, then round to the precision (halves away from zero)."""
    limit = p[AP_RANGE]
    if value > limit:
        value = limit
    elif value < -limit:
        value = -limit
    precision = p[AP_PRECISION]
    if precision > 0.0:
        value = math.copysign(np.floor(abs(value) / precision + 0.5), value) * precision
    return value


@njit(cache=True, **_BORROWING)
def _biquad_start(p: Array, s: Array, axis: int, x: float) -> None:
    """DF2T state of the biquad of one axis after an input held at x forever (output x)."""
    second = (p[AP_B2] - p[AP_A2]) * x
    s[AS_FILTER + 2 * axis] = (p[AP_B1] - p[AP_A1]) * x + second
    s[AS_FILTER + 2 * axis + 1] = second


@njit(cache=True, **_BORROWING)
def _biquad(p: Array, s: Array, axis: int, x: float) -> float:
    """One sample of the anti-alias biquad of one axis (transposed direct form II)."""
    z = AS_FILTER + 2 * axis
    y = p[AP_B0] * x + s[z]
    s[z] = p[AP_B1] * x - p[AP_A1] * y + s[z + 1]
    s[z + 1] = p[AP_B2] * x - p[AP_A2] * y
    return y


@njit(cache=True, **_BORROWING)
def accelerometer_measure(
    p: Array, s: Array, normals: Array, t: float, f_x: float, f_y: float, f_z: float, out: Array
) -> int:
    """One output sample at t (s) of the specific force (m/s^2) into out[0:3].

    Returns NEED_NORMALS, with nothing changed, when the normals buffer is used up (the caller
    refills it from its generator and sets AS_NEXT_ROW to 0), else OK. t is not earlier than the
    previous sample's, and the force is finite (the callers check).
    """
    row = int(s[AS_NEXT_ROW])
    if row >= normals.shape[0]:
        return NEED_NORMALS
    dt = t - s[AS_LAST_TIME] if s[AS_HAS_TIME] != 0.0 else 0.0
    s[AS_HAS_TIME] = 1.0
    s[AS_LAST_TIME] = t
    if p[AP_FILTER] != 0.0:
        if s[AS_FILTER_READY] == 0.0:
            # Started at the steady state of the first sample (its output is that sample).
            _biquad_start(p, s, 0, f_x)
            _biquad_start(p, s, 1, f_y)
            _biquad_start(p, s, 2, f_z)
            s[AS_FILTER_READY] = 1.0
        out[0] = _biquad(p, s, 0, f_x)
        out[1] = _biquad(p, s, 1, f_y)
        out[2] = _biquad(p, s, 2, f_z)
    else:
        out[0] = f_x
        out[1] = f_y
        out[2] = f_z
    s[AS_NEXT_ROW] = row + 1
    if p[AP_DYNAMIC] != 0.0 and dt > 0.0:
        if dt != s[AS_LAST_DT]:
            tau = p[AP_TAU]
            sigma_b = p[AP_SIGMA_B]
            s[AS_LAST_DT] = dt
            s[AS_PHI] = math.exp(-dt / tau)
            s[AS_DRIVE_STDDEV] = math.sqrt(
                -sigma_b * sigma_b * tau / 2.0 * math.expm1(-2.0 * dt / tau)
            )
        phi = s[AS_PHI]
        drive = s[AS_DRIVE_STDDEV]
        for axis in range(3):
            s[AS_BIAS + axis] = phi * s[AS_BIAS + axis] + drive * normals[row, 3 + axis]
    mean = p[AP_MEAN]
    stddev = p[AP_STDDEV]
    for axis in range(3):
        noisy = out[axis] + s[AS_BIAS + axis] + mean + stddev * normals[row, axis]
        out[axis] = _digitise(p, noisy)
    return OK


@njit(cache=True, **_BORROWING)
def accelerometer_block(
    p: Array, s: Array, normals: Array, times: Array, forces: Array, out: Array, start: int
) -> int:
    """measure() for rows start.. of times (N,) and forces (N, 3) into out (N, 3).

    Returns the first row not done: N when complete, earlier when the normals ran out.
    """
    for k in range(start, times.shape[0]):
        status = accelerometer_measure(
            p, s, normals, times[k], forces[k, 0], forces[k, 1], forces[k, 2], out[k]
        )
        if status != OK:
            return k
    return times.shape[0]
