"""The offline model re-run on the inputs of a recording.

Two sources of inputs, in this order of preference:

- 'applied_inputs': the simulator's own bag holds, per sample, the motor setpoint, exciter
  command and command age it applied (`topics.APPLIED_INPUTS`). They are replayed through the
  rig's drive and exciter models (`plant.Drive`, `plant.Exciter`, with the ideal exciter's
  derivative estimator; their compiled kernels in one loop, `_replay_kernel`) exactly as
  `RigSimulation.step_sample` steps them, and the rope model
  runs over the resulting inputs in one compiled loop (`model.simulate.simulate_inputs`,
  the arithmetic of `RopeModel.step` sample after sample): the noise-free transverse
  acceleration of the run, sample for sample.
- 'drive_feedback': any other bag (`mcap_recorder`, `ros2 bag record`, the real rig). The
  sheave joint state gives the rope length l = travel.min_length + r theta and speed
  v = r theta' (r = drive.sheave_radius); a cubic Hermite curve through both gives l, v and
  a = dv/dt at every IMU sample. The exciter commands, held from their log times, go through
  the same exciter model.

Times: the model's sample k is at t_k = k dt from the rig's start, dt = 1 / accelerometer.rate;
IMU sample k (k >= 1) has the stamp of t_k.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from hoist_rig_sim.analysis import _replay_kernel
from hoist_rig_sim.analysis.recording import Recording
from hoist_rig_sim.model.simulate import SimulationResult, simulate_inputs
from hoist_rig_sim.plant import Accelerometer, Drive, Exciter
from hoist_rig_sim.recording import RecordingError
from hoist_rig_sim.rig.estimator import CommandDerivativeEstimator
from hoist_rig_sim.rig.simulation import RigConfig

__all__ = ['ModelRun', 'replay']

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Source = Literal['applied_inputs', 'drive_feedback']
ENERGY_STRIDE = 10  # samples: the energy curve at 100 Hz of a 1 kHz run
_Run = tuple[Source, int, float, SimulationResult, FloatArray]


@dataclass(frozen=True)
class ModelRun:
    """The model's run on a recording's inputs.

    Attributes:
        source: 'applied_inputs' or 'drive_feedback'.
        start_ns: stamp (ns) of the rig's start t_0, on the recording's clock.
        dt: sample period (s).
        result: the model's samples t_k = k dt, k = 0 .. N (row 0: the start).
        excitation_command: the exciter command held over each sample (m), N + 1 entries.
        sensor: the accelerometer model's output (N + 1) x 3 (m/s^2) for the model's specific
            force (row 0, the start, has no sample: NaN); noise-free unless asked for.
    """

    source: Source
    start_ns: int
    dt: float
    result: SimulationResult
    excitation_command: FloatArray
    sensor: FloatArray

    def stamps_ns(self) -> IntArray:
        """Stamp of each model sample (ns)."""
        return self.start_ns + np.round(self.result.t * 1e9).astype(np.int64)


def replay(recording: Recording, config: RigConfig, *, sensor_noise: bool = False) -> ModelRun:
    """Run the model on the recording's applied inputs, or else its drive feedback.

    The model's specific force goes through the accelerometer model (anti-alias filter, range,
    quantisation): noise-free, or with sensor_noise the noise stream of accelerometer seed
    `config.seed` (a simulator run's own, replayed sample for sample).

    Raises:
        RecordingError: the recording lacks what the model needs (IMU, joint states); named.
        HoistRigSimError: the model refused the inputs or diverged (message from the model).
    """
    if len(recording.imu_stamp_ns) < 2:
        raise RecordingError('the recording has fewer than 2 IMU samples: nothing to compare')
    if recording.applied and len(recording.applied['stamp']) >= 2:
        source, start_ns, dt, result, commands = _from_applied(recording, config)
    else:
        source, start_ns, dt, result, commands = _from_feedback(recording, config)
    return ModelRun(
        source, start_ns, dt, result, commands, _sensor(config, result, sensor_noise=sensor_noise)
    )


def _sensor(config: RigConfig, result: SimulationResult, *, sensor_noise: bool) -> FloatArray:
    params = config.accelerometer
    if not sensor_noise:
        params = params.with_overrides(
            {
                'accelerometer.noise_density': 0.0,
                'accelerometer.bias_mean': 0.0,
                'accelerometer.bias_stddev': 0.0,
                'accelerometer.dynamic_bias_stddev': 0.0,
            }
        )
    sensor = Accelerometer(params, seed=config.seed)
    force = np.column_stack(
        [result.a[1:] - config.rig.gravity, result.accel_sensor[1:], np.zeros(len(result.t) - 1)]
    )
    out = np.full((len(result.t), 3), np.nan)
    out[1:] = sensor.measure_block(result.t[1:], force)
    return out


def _start_length(recording: Recording, config: RigConfig, start_ns: int) -> float:
    if config.initial_length is not None:
        return config.initial_length
    rope = recording.rope
    if 'l' in rope and len(rope['l']) and 'stamp' in rope:
        first = int(np.argmin(rope['stamp']))
        return float(rope['l'][first])
    if len(recording.joint_stamp_ns):
        return config.rig.travel.min_length + config.drive.sheave_radius * float(
            recording.sheave_angle[0]
        )
    return config.start_length


def _from_applied(recording: Recording, config: RigConfig) -> _Run:
    applied = recording.applied
    dt = 1.0 / config.accelerometer.rate
    stamps = applied['stamp']
    periods = np.diff(stamps)
    if np.any(np.abs(periods - dt) > 1e-3 * dt):
        worst = float(periods[np.argmax(np.abs(periods - dt))])
        raise RecordingError(
            f'applied inputs: sample spacing {worst:.9g} s where accelerometer.rate gives '
            f'{dt:.9g} s (missing samples, or another rate: pass -p accelerometer.rate:=...)'
        )
    start_ns = round((float(stamps[0]) - dt) * 1e9)
    length = _start_length(recording, config, start_ns)
    drive = Drive(config.drive, config.rig, initial_length=length)
    setpoints = applied['motor_setpoint']
    ages = applied['command_age']
    count = len(stamps)
    rows = np.empty((count + 1, 6))
    rows[0] = (length, 0.0, 0.0, 0.0, 0.0, 0.0)
    if not (np.all(np.isfinite(setpoints)) and np.all(ages >= 0.0)):
        raise RecordingError('applied inputs: non-finite setpoints or negative command ages')
    _replay_kernel.drive_run(
        drive.kernel_constants,
        drive.kernel_state,
        dt,
        np.ascontiguousarray(setpoints, dtype=float),
        np.ascontiguousarray(ages, dtype=float),
        rows[1:, 0:3],
    )
    commands = np.concatenate([[0.0], applied['exciter_command']])
    result = _simulate(config, rows, commands, dt)
    return 'applied_inputs', start_ns, dt, result, commands


def _simulate(
    config: RigConfig, rows: FloatArray, commands: FloatArray, dt: float
) -> SimulationResult:
    """The model over `rows` (l, v, a given; e, e', e'' of the exciter driven by `commands`)."""
    rows[:, 3:6] = _excitation(config, commands, dt)
    return simulate_inputs(
        config.rig,
        rows,
        rate=config.accelerometer.rate,
        initial_amplitude=config.initial_amplitude,
        energy_stride=ENERGY_STRIDE,
    )


def _excitation(config: RigConfig, commands: FloatArray, dt: float) -> FloatArray:
    """e, e', e'' (m, m/s, m/s^2) at t_k for the command held over (t_{k-1}, t_k] (entry k).

    Entry 0 is the exciter at rest. The exciter is stepped as `RigSimulation.step_sample`
    steps it; the samples before the first non-zero command stay at rest without stepping.
    """
    out = np.zeros((len(commands), 3))
    moving = np.flatnonzero(commands[1:])
    if not len(moving):
        return out
    exciter = Exciter(config.exciter)
    estimator = (
        CommandDerivativeEstimator(config.derivative_cutoff) if config.exciter.ideal else None
    )
    first = int(moving[0]) + 1  # linear filters at rest under zero input stay at exact zero
    if not np.all(np.isfinite(commands)):
        raise RecordingError('exciter commands: non-finite values')
    filter_exciter = estimator.derivative_filter if estimator is not None else exciter
    result = np.empty((len(commands) - first, 3))
    _replay_kernel.exciter_run(
        exciter.kernel_constants,
        exciter.kernel_coefficients(dt),
        exciter.kernel_state,
        filter_exciter.kernel_constants,
        filter_exciter.kernel_coefficients(dt),
        filter_exciter.kernel_state,
        estimator is not None,
        np.ascontiguousarray(commands[first:], dtype=float),
        result,
    )
    out[first:] = result
    return out


def _from_feedback(recording: Recording, config: RigConfig) -> _Run:
    if len(recording.joint_stamp_ns) < 2:
        raise RecordingError(
            'the recording has neither applied inputs nor joint states (at least 2) to drive '
            'the model'
        )
    dt = 1.0 / config.accelerometer.rate
    imu = recording.imu_stamp_ns
    start_ns = int(imu[0]) - round(dt * 1e9)
    count = round((int(imu[-1]) - start_ns) * 1e-9 / dt)
    t = np.arange(count + 1, dtype=np.float64) * dt
    rows = np.zeros((count + 1, 6))
    rows[:, 0:3] = kinematics(recording, config, start_ns, t)
    commands = _held(
        recording.exciter_command.stamp_ns, recording.exciter_command.values, start_ns, t
    )
    result = _simulate(config, rows, commands, dt)
    return 'drive_feedback', start_ns, dt, result, commands


def kinematics(
    recording: Recording, config: RigConfig, start_ns: int, t: FloatArray
) -> FloatArray:
    """L (m), v (m/s), a (m/s^2) at the times t (s after start_ns) from the joint states.

    A cubic Hermite curve through the sheave's position and velocity (r theta + travel
    .min_length, r theta'); before the first and after the last joint state the car rests.
    """
    if len(recording.joint_stamp_ns) < 2:
        raise RecordingError('the recording has fewer than 2 joint states: no drive feedback')
    joint_t = (recording.joint_stamp_ns - start_ns) * 1e-9
    keep = np.concatenate([[True], np.diff(joint_t) > 0])  # drop repeated stamps
    joint_t = joint_t[keep]
    radius = config.drive.sheave_radius
    length = config.rig.travel.min_length + radius * recording.sheave_angle[keep]
    speed = radius * recording.sheave_speed[keep]
    if not np.all(np.isfinite(speed)):
        speed = np.gradient(length, joint_t)  # a joint state without velocity
    curve = CubicHermiteSpline(joint_t, length, speed, extrapolate=False)
    inside = (t >= joint_t[0]) & (t <= joint_t[-1])
    rows = np.zeros((len(t), 3))
    rows[:, 0] = np.where(t < joint_t[0], length[0], length[-1])
    rows[inside, 0] = curve(t[inside])
    rows[inside, 1] = curve(t[inside], 1)
    rows[inside, 2] = curve(t[inside], 2)
    return rows


def _held(stamp_ns: IntArray, values: FloatArray, start_ns: int, t: FloatArray) -> FloatArray:
    """The command held over (t_{k-1}, t_k]: the latest one logged at or before t_{k-1}."""
    commands = np.zeros(len(t))
    if not len(stamp_ns):
        return commands
    times = (stamp_ns - start_ns) * 1e-9
    index = np.searchsorted(times, t[:-1] + 1e-9, side='right') - 1
    commands[1:] = np.where(index >= 0, values[np.maximum(index, 0)], 0.0)
    return commands


def sample_index(model: ModelRun, stamps_ns: IntArray) -> IntArray:
    """Index of the model sample of each stamp (ns), -1 where none lies within dt / 2."""
    k = np.round((stamps_ns - model.start_ns) * 1e-9 / model.dt).astype(np.int64)
    valid = (k >= 0) & (k < len(model.result.t))
    exact = np.abs((stamps_ns - model.start_ns) * 1e-9 - k * model.dt) <= 0.5 * model.dt
    return np.where(valid & exact, k, -1)


def natural_frequency_curve(
    config: RigConfig, length: FloatArray, *, modes: int = 3
) -> FloatArray:
    """f_1 .. f_modes (Hz) at each length (m), interpolated from 64 eigenproblems (len x modes)."""
    from hoist_rig_sim.model.galerkin import RopeModel

    travel = config.rig.travel
    model = RopeModel(config.rig)
    modes = min(modes, model.modes)
    clipped = np.clip(length, travel.min_length, travel.max_length)
    low, high = float(clipped.min()), float(clipped.max())
    grid = np.linspace(low, high, 64) if high > low else np.array([low])
    table = np.array([model.natural_frequencies(float(value))[:modes] for value in grid])
    if len(grid) == 1:
        return np.repeat(table, len(length), axis=0)
    return np.column_stack([np.interp(clipped, grid, table[:, i]) for i in range(modes)])


def dominant_frequency(commands: FloatArray, dt: float) -> float | None:
    """Frequency (Hz) of the strongest line of an exciter command (None if it is all zero).

    Found in the spectrum of the command's sample-to-sample changes (Hann window, zero padded
    8x, the peak interpolated on the log of the magnitude).
    """
    moving = np.flatnonzero(commands)
    if len(moving) < 16:
        return None
    # the changes of the command: a sine keeps its frequency, a held value (the generator
    # stopped before the rig) or a start step no longer dominates the low end
    part = np.diff(commands[moving[0] : moving[-1] + 1])
    size = 1 << math.ceil(math.log2(8 * len(part)))
    spectrum = np.abs(np.fft.rfft(part * np.hanning(len(part)), size))
    peak = int(np.argmax(spectrum[1:])) + 1
    if 1 <= peak < len(spectrum) - 1:  # parabolic interpolation of the peak
        a, b, c = np.log(spectrum[peak - 1 : peak + 2] + 1e-300)
        peak_f = peak + 0.5 * (a - c) / (a - 2 * b + c)
    else:
        peak_f = float(peak)
    return float(peak_f / (size * dt))
