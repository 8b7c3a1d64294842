"""The rig's sample in compiled code: drive, exciter, rope and accelerometer in one call.

Private: `RigSimulation` validates the commands and calls `step` (one sample) or `step_block`
(many samples with the commands held). Everything the sample needs travels in three float64
arrays, so that a call from Python costs a few hundred nanoseconds:

- ``constants``: those of drive, exciter (and its coefficients for dt), the ideal exciter's
  derivative estimator, accelerometer and the rig (offsets P_*), then from PARAMS on the rope
  model's (`pack_constants`);
- ``state``: the states of those models, the sample count and the last sample's outputs
  (offsets S_* and O_*; the plant classes are views of their slices), then from STATE on the
  rope's state q, q', its inputs at the start of the step and its work space
  (`state_buffer`, `rope_views`);
- ``normals``: the accelerometer's block of pre-drawn normal variates (CHUNK, 6).

The models are the plant kernels (`hoist_rig_sim.plant._kernels`) and the rope kernels
(`hoist_rig_sim.model._kernels`); nothing is implemented twice.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from numba import njit
import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim import kernel_cache  # noqa: F401 (before the decorators: keys the cache)
from hoist_rig_sim.model import _kernels as rope_kernels
from hoist_rig_sim.plant import _kernels as plant

if TYPE_CHECKING:
    from hoist_rig_sim.model.galerkin import RopeModel

Array = NDArray[np.float64]

# No reference counting (numba's NRT) anywhere in the sample: nothing in it allocates, every
# array is a view of the three the caller passes. With NRT each view and array argument costs
# an atomic increment and decrement (a call each): the compiled sample took 3.6 us at n = 4 and
# 7.5 us at n = 16 with it, 1.7 and 6.5 us without (this machine). `_views` returns views: only
# borrowing callers may call it (an NRT caller would release them; from Python it would return
# the whole buffer).
_BORROWING: dict[str, Any] = {'_nrt': False}

# Status of a call.
OK = 0
NEED_NORMALS = 1  # nothing changed: refill the normals and call again
DIVERGED = 2  # the rope diverged: it keeps its last good state, the drive is braked

# Offsets in params.
P_DRIVE = 0
P_EXCITER = P_DRIVE + plant.DRIVE_PARAMETERS
P_EXCITER_COEFFICIENTS = P_EXCITER + plant.EXCITER_PARAMETERS
P_ESTIMATOR = P_EXCITER_COEFFICIENTS + plant.EXCITER_COEFFICIENTS
P_ESTIMATOR_COEFFICIENTS = P_ESTIMATOR + plant.EXCITER_PARAMETERS
P_SENSOR = P_ESTIMATOR_COEFFICIENTS + plant.EXCITER_COEFFICIENTS
P_DT = P_SENSOR + plant.ACCELEROMETER_PARAMETERS  # sample period (s)
P_GRAVITY = P_DT + 1  # m/s^2
P_SENSOR_DISTANCE = P_DT + 2  # sensor.distance_above_car (m)
P_TRAVEL_TOP = P_DT + 3  # travel.min_length (m), where the sheave angle is zero
P_SHEAVE_RADIUS = P_DT + 4  # m
P_ESTIMATED = P_DT + 5  # 1.0: ideal exciter, derivatives from the estimator
PARAMS = P_DT + 6

# Offsets in state.
S_DRIVE = 0
S_EXCITER = S_DRIVE + plant.DRIVE_STATE
S_ESTIMATOR = S_EXCITER + plant.EXCITER_STATE
S_SENSOR = S_ESTIMATOR + plant.EXCITER_STATE
S_INDEX = S_SENSOR + plant.ACCELEROMETER_STATE  # samples since the last reset
S_SUBSTEPS = S_INDEX + 1  # Runge-Kutta sub-steps of the last rope step
S_JERK = S_INDEX + 2  # the jerk of the rope's current inputs (m/s^3)
S_QDD_KNOWN = S_INDEX + 3  # 1.0: the rope's q'' is that of its state and start inputs
# The last sample's outputs, in this order (step_block's rows).
O_TIME = S_INDEX + 4  # s
O_MEASURED = O_TIME + 1  # 3 entries (m/s^2)
O_FORCE_X = O_TIME + 4  # m/s^2; f_y is the transverse acceleration, f_z is 0
O_TRANSVERSE = O_TIME + 5  # m/s^2
O_LENGTH = O_TIME + 6  # m
O_SPEED = O_TIME + 7  # m/s
O_ACCELERATION = O_TIME + 8  # m/s^2
O_JERK = O_TIME + 9  # m/s^3
O_EXCITATION = O_TIME + 10  # m
O_EXCITATION_VELOCITY = O_TIME + 11  # m/s
O_EXCITATION_ACCELERATION = O_TIME + 12  # m/s^2
O_SHEAVE_ANGLE = O_TIME + 13  # rad
O_SHEAVE_SPEED = O_TIME + 14  # rad/s
O_SHEAVE_TORQUE = O_TIME + 15  # N m
O_MOTOR_SPEED = O_TIME + 16  # rad/s
O_DRIVE_STATE = O_TIME + 17  # DriveState code
O_REFUSED = O_TIME + 18  # 1.0: setpoint refused
O_AT_STROKE_LIMIT = O_TIME + 19  # 1.0: exciter at a hard stop
O_MOTOR_SETPOINT = O_TIME + 20  # rad/s
O_EXCITER_COMMAND = O_TIME + 21  # m
OUTPUTS = 22
STATE = O_TIME + OUTPUTS

# Header of the packed rope model.
_M_MODES = 0
_M_STAGES = 1
_M_POINTS = 2  # quadrature points Nq
_M_STABILITY = 3
_M_ACCURACY = 4
_M_ACCURACY_HIGH = 5
_M_MIN_COUNT = 6
_M_HEADER = 7


def pack_constants(params: Array, model: RopeModel, dt: float) -> Array:
    """The rig's params (PARAMS,) followed by the rope model's constants for steps of dt (s)."""
    # The model's compiled constants are exactly what its own compiled kernels take (mats: the
    # transposes of A, Bq, Kp). numba's disk cache of this module's kernels, which contain the
    # rope and plant kernels compiled in, is keyed to this file alone: a change of those kernels
    # or of their arrays' layout must also change this file, or a stale cache runs old code.
    rope = model.compiled_constants
    header = [
        model.modes,
        rope.stages,
        model.quadrature_points,
        rope.stability,
        rope.accuracy,
        rope.accuracy_high,
        rope.min_substeps(dt),
    ]
    parts = [
        params,
        np.array(header, dtype=float),
        rope.mats.ravel(),
        rope.vecs.ravel(),
        rope.phi.ravel(),
        rope.dphi.ravel(),
        rope.consts.ravel(),
        rope.tableau.ravel(),
    ]
    return np.ascontiguousarray(np.concatenate(parts))


def state_buffer(model: RopeModel) -> Array:
    """Zeroed state of the rig: STATE entries, then the rope's (see `rope_views`)."""
    n, stages, points = model.modes, model.compiled_constants.stages, model.quadrature_points
    return np.zeros(STATE + 5 * n + 12 + (2 * stages + 2) * n + points + n)


def rope_views(state: Array, modes: int) -> tuple[Array, Array, Array, Array]:
    """q, q', and the rope's input rows at the start and end of a step, as views of state."""
    n = modes
    rope = state[STATE:]
    return rope[:n], rope[n : 2 * n], rope[5 * n : 5 * n + 6], rope[5 * n + 6 : 5 * n + 12]


@njit(cache=True, **_BORROWING)
def _views(params: Array, state: Array) -> tuple[Array, Array, Array, Array, Array, Array, Array]:
    """The rope model's matrices and the stepper's work space as N-d views (one reshape each).

    Returns (mats, vecs, phi, dphi, consts, tableau, work), made once per call of step or
    step_block (a reshape costs some 40 ns). For the borrowing kernels here only (no NRT).
    """
    model = params[PARAMS:]
    n = int(model[_M_MODES])
    stages = int(model[_M_STAGES])
    points = int(model[_M_POINTS])
    o = _M_HEADER
    mats = model[o : o + 3 * n * n].reshape((3, n, n))
    o += 3 * n * n
    # vecs, phi and dphi have rows of n: one reshape, three slices (C-contiguous views)
    rows = model[o : o + (3 + 2 * points) * n].reshape((3 + 2 * points, n))
    vecs = rows[:3]
    phi = rows[3 : 3 + points]
    dphi = rows[3 + points :]
    o += (3 + 2 * points) * n
    consts = model[o : o + 5]
    o += 5
    tableau = model[o : o + (stages + 2) * stages].reshape((stages + 2, stages))
    o = STATE + 5 * n + 12
    work = state[o : o + (2 * stages + 2) * n].reshape((2 * stages + 2, n))
    return mats, vecs, phi, dphi, consts, tableau, work


@njit(cache=True, **_BORROWING)
def _sample(
    setpoint: float,
    command: float,
    command_age: float,
    params: Array,
    state: Array,
    normals: Array,
    mats: Array,
    vecs: Array,
    phi: Array,
    dphi: Array,
    consts: Array,
    tableau: Array,
    work: Array,
) -> int:
    """Advance the rig by one sample period with the commands held; returns a status.

    The arrays after normals are the views of `_views`.
    """
    model = params[PARAMS:]
    rope = state[STATE:]
    sensor_state = state[S_SENSOR : S_SENSOR + plant.ACCELEROMETER_STATE]
    if int(sensor_state[plant.AS_NEXT_ROW]) >= normals.shape[0]:
        return NEED_NORMALS
    dt = params[P_DT]
    drive_params = params[P_DRIVE : P_DRIVE + plant.DRIVE_PARAMETERS]
    drive = state[S_DRIVE : S_DRIVE + plant.DRIVE_STATE]
    exciter = state[S_EXCITER : S_EXCITER + plant.EXCITER_STATE]

    # 1. the drive: l, v, a, jerk at t_{k+1}
    plant.drive_step(drive_params, drive, dt, setpoint, command_age)
    # 2. the exciter: e, e', e'' at t_{k+1}
    command_velocity = 0.0
    command_acceleration = 0.0
    if params[P_ESTIMATED] != 0.0:
        estimator = state[S_ESTIMATOR : S_ESTIMATOR + plant.EXCITER_STATE]
        plant.exciter_step(
            params[P_ESTIMATOR : P_ESTIMATOR + plant.EXCITER_PARAMETERS],
            params[P_ESTIMATOR_COEFFICIENTS : P_ESTIMATOR_COEFFICIENTS + 8],
            estimator,
            command,
            0.0,
            0.0,
        )
        command_velocity = estimator[plant.ES_VELOCITY]
        command_acceleration = estimator[plant.ES_ACCELERATION]
    plant.exciter_step(
        params[P_EXCITER : P_EXCITER + plant.EXCITER_PARAMETERS],
        params[P_EXCITER_COEFFICIENTS : P_EXCITER_COEFFICIENTS + 8],
        exciter,
        command,
        command_velocity,
        command_acceleration,
    )

    # 3. the rope from t_k to t_{k+1}
    n = int(model[_M_MODES])
    stages = int(model[_M_STAGES])
    points = int(model[_M_POINTS])
    q = rope[:n]
    qd = rope[n : 2 * n]
    q_saved = rope[2 * n : 3 * n]
    qd_saved = rope[3 * n : 4 * n]
    qdd = rope[4 * n : 5 * n]
    start = rope[5 * n : 5 * n + 6]
    end = rope[5 * n + 6 : 5 * n + 12]
    o = 5 * n + 12 + (2 * stages + 2) * n  # after the work space
    grid = rope[o : o + points + n]
    length = drive[plant.DS_LENGTH]
    end[0] = length
    end[1] = drive[plant.DS_SPEED]
    end[2] = drive[plant.DS_ACCELERATION]
    end[3] = exciter[plant.ES_POSITION]
    end[4] = exciter[plant.ES_VELOCITY]
    end[5] = exciter[plant.ES_ACCELERATION]
    for i in range(n):
        q_saved[i] = q[i]
        qd_saved[i] = qd[i]
    count = rope_kernels.substeps(
        q, qd, start, end, dt, vecs, dphi, consts, model[_M_STABILITY], model[_M_ACCURACY],
        model[_M_ACCURACY_HIGH],
    )  # fmt: skip
    count = max(count, int(model[_M_MIN_COUNT]))
    state[S_SUBSTEPS] = count
    # the last sample's q'' (its output) is the first stage of this step's (FSAL)
    rope_kernels.advance(
        q, qd, dt, count, start, end, mats, vecs, phi, dphi, consts, tableau, work, grid, qdd,
        state[S_QDD_KNOWN] != 0.0,
    )  # fmt: skip
    transverse = 0.0
    diverged = rope_kernels.diverged(q, qd, end[0], end[3], vecs)
    if not diverged:
        # 4. at t_{k+1}: the transverse material acceleration at the sensor
        rope_kernels.rhs(
            q, qd, end[0], end[1], end[2], end[3], end[4], end[5], mats, vecs, phi, dphi,
            consts, grid, qdd,
        )  # fmt: skip
        sensor_position = max(length - params[P_SENSOR_DISTANCE], 0.0)
        transverse = rope_kernels.material_acceleration(q, qd, qdd, end, sensor_position / length)
        diverged = not np.isfinite(transverse)
    if diverged:
        for i in range(n):
            q[i] = q_saved[i]
            qd[i] = qd_saved[i]
        state[S_QDD_KNOWN] = 0.0
        plant.drive_reset(drive_params, drive, length)  # the brake: at rest where it stands
        return DIVERGED
    for i in range(6):
        start[i] = end[i]
    state[S_QDD_KNOWN] = 1.0
    state[S_JERK] = drive[plant.DS_JERK]
    index = state[S_INDEX] + 1.0
    state[S_INDEX] = index
    time = index * dt

    # ... and the accelerometer's sample of the specific force
    force_x = drive[plant.DS_ACCELERATION] - params[P_GRAVITY]
    plant.accelerometer_measure(
        params[P_SENSOR : P_SENSOR + plant.ACCELEROMETER_PARAMETERS],
        sensor_state,
        normals,
        time,
        force_x,
        transverse,
        0.0,
        state[O_MEASURED : O_MEASURED + 3],
    )
    state[O_TIME] = time
    state[O_FORCE_X] = force_x
    state[O_TRANSVERSE] = transverse
    state[O_LENGTH] = length
    state[O_SPEED] = drive[plant.DS_SPEED]
    state[O_ACCELERATION] = drive[plant.DS_ACCELERATION]
    state[O_JERK] = drive[plant.DS_JERK]
    state[O_EXCITATION] = exciter[plant.ES_POSITION]
    state[O_EXCITATION_VELOCITY] = exciter[plant.ES_VELOCITY]
    state[O_EXCITATION_ACCELERATION] = exciter[plant.ES_ACCELERATION]
    state[O_SHEAVE_ANGLE] = (length - params[P_TRAVEL_TOP]) / params[P_SHEAVE_RADIUS]
    state[O_SHEAVE_SPEED] = drive[plant.DS_SHEAVE_SPEED]
    state[O_SHEAVE_TORQUE] = drive[plant.DS_SHEAVE_TORQUE]
    state[O_MOTOR_SPEED] = drive[plant.DS_MOTOR_SPEED]
    state[O_DRIVE_STATE] = drive[plant.DS_STATE]
    state[O_REFUSED] = drive[plant.DS_REFUSED]
    state[O_AT_STROKE_LIMIT] = exciter[plant.ES_AT_LIMIT]
    state[O_MOTOR_SETPOINT] = setpoint
    state[O_EXCITER_COMMAND] = command
    return OK


@njit(cache=True, **_BORROWING)
def step(
    setpoint: float,
    command: float,
    command_age: float,
    constants: Array,
    state: Array,
    normals: Array,
) -> int:
    """One sample (see `_sample`); the outputs are state[O_TIME : O_TIME + OUTPUTS]."""
    mats, vecs, phi, dphi, consts, tableau, work = _views(constants, state)
    return _sample(
        setpoint, command, command_age, constants, state, normals, mats, vecs, phi, dphi,
        consts, tableau, work,
    )  # fmt: skip


@njit(cache=True, **_BORROWING)
def step_block(
    count: int,
    setpoint: float,
    command: float,
    command_age: float,
    constants: Array,
    state: Array,
    normals: Array,
    out: Array,
    done: int,
) -> tuple[int, int]:
    """Samples done .. count - 1 with the commands held; row k of out (OUTPUTS, count) column k.

    Returns (samples done, status of the sample that stopped the block or OK).
    """
    mats, vecs, phi, dphi, consts, tableau, work = _views(constants, state)
    for k in range(done, count):
        status = _sample(
            setpoint, command, command_age, constants, state, normals, mats, vecs, phi, dphi,
            consts, tableau, work,
        )  # fmt: skip
        if status != OK:
            return k, status
        for field in range(OUTPUTS):
            out[field, k] = state[O_TIME + field]
    return count, OK
