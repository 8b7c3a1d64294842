"""Offline runs of the rope model: prescribed motion and excitation, sampled at a fixed rate.

Two methods integrate the same right-hand side:

- 'fixed': the real-time stepper (`RopeModel.step`, fixed-step DOP853 or RK4 with automatic
  sub-steps), run for all
  samples in one compiled loop; the arithmetic is that of calling `step` sample after sample
  (steps of at most 1 ms: below 1 kHz a sample interval is split into equal steps).
- 'reference': scipy's DOP853 at rtol 1e-10, fed with the exact profile and excitation at every
  stage, and restarted at the profile's breakpoints (the jumps of the acceleration).
"""

from __future__ import annotations

from dataclasses import dataclass
import itertools
import math
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.errors import ModelDivergenceError, ParameterError
from hoist_rig_sim.model.checks import require_positive, require_real
from hoist_rig_sim.model.excitation import Excitation
from hoist_rig_sim.model.galerkin import RopeModel

# INITIAL_AMPLITUDE is the simulator's initial_amplitude, offline's --initial-amplitude
from hoist_rig_sim.model.limits import INITIAL_AMPLITUDE, check_initial_amplitude, check_run_size
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import MotionProfile
from hoist_rig_sim.model.schemes import Integrator

__all__ = [
    'CSV_COLUMNS',
    'INITIAL_AMPLITUDE',
    'PreparedRun',
    'SimulationResult',
    'prepare_run',
    'simulate',
    'simulate_inputs',
]

FloatArray = NDArray[np.float64]

CSV_COLUMNS = ('t', 'l', 'v', 'a', 'e', 'y_sensor', 'accel_sensor', 'energy')

MAX_FIXED_STEP = 1e-3  # s, the rig's tick
REFERENCE_RTOL = 1e-10
REFERENCE_ATOL = 1e-14
_CSV_LINE_END = '\r\n'  # as csv.writer writes rows
_CSV_BLOCK_ROWS = 4096
_CSV_FORMAT = '%.12g'
_CSV_RUNS_WORTH = 4  # format runs of equal values once when there are at most 1/4 as many runs
_ENERGY_BLOCK_ROWS = 20_000  # rows per quadrature of the energy: bounds its memory


@dataclass(frozen=True)
class SimulationResult:
    """A run sampled at a fixed rate; every array has one entry (row) per sample.

    Attributes:
        t: time (s).
        l: rope length (m).
        v: speed dl/dt (m/s), positive lowering.
        a: acceleration (m/s^2).
        e: top excitation (m).
        y_sensor: transverse displacement at the sensor point (m).
        accel_sensor: transverse material acceleration at the sensor point (m/s^2).
        energy: transverse vibration energy of Eq. 17 (J).
        q: generalised coordinates (N x n) (m).
        q_dot: their rates (N x n) (m/s).
        tension: dynamic tension change at the top (N), see `RopeModel.top_tension_change`.
        method: 'fixed' or 'reference'.
    """

    t: FloatArray
    l: FloatArray  # noqa: E741 (the CONTRACT's column name)
    v: FloatArray
    a: FloatArray
    e: FloatArray
    y_sensor: FloatArray
    accel_sensor: FloatArray
    energy: FloatArray
    q: FloatArray
    q_dot: FloatArray
    tension: FloatArray
    method: str

    def to_csv(self, path: str | Path) -> None:
        """Write the CONTRACT's columns t,l,v,a,e,y_sensor,accel_sensor,energy (SI) to path.

        Values as '%.12g', rows ended by CRLF (the csv module's dialect 'excel'). The rows are
        formatted in blocks by one %-operation each: C speed, not a Python loop per row. A column
        that mostly repeats its value (the length at rest, a zero excitation) is formatted once
        per run of equal values and enters the rows as text.
        """
        width = len(CSV_COLUMNS)
        cells = np.empty((self.t.size, width), dtype=object)
        formats = []
        for j, name in enumerate(CSV_COLUMNS):
            column = np.asarray(getattr(self, name), dtype=np.float64)
            texts = _texts_of_runs(column)
            cells[:, j] = column if texts is None else texts
            formats.append(_CSV_FORMAT if texts is None else '%s')
        values = cells.ravel().tolist()
        row = ','.join(formats) + _CSV_LINE_END
        block = _CSV_BLOCK_ROWS * width
        with Path(path).open('w', newline='', encoding='utf-8') as stream:
            stream.write(','.join(CSV_COLUMNS) + _CSV_LINE_END)
            for start in range(0, len(values), block):
                chunk = tuple(values[start : start + block])
                stream.write((row * (len(chunk) // width)) % chunk)


def _texts_of_runs(column: FloatArray) -> NDArray[np.object_] | None:
    """The column's texts (_CSV_FORMAT), formatted once per run of equal values.

    Equal means bit for bit (-0.0 is not 0.0: '-0' and '0'). None when the column has too many
    runs for that to pay.
    """
    bits = np.ascontiguousarray(column).view(np.int64)
    starts = np.flatnonzero(np.concatenate(([True], bits[1:] != bits[:-1])))
    if starts.size * _CSV_RUNS_WORTH > column.size:
        return None
    texts = np.array([_CSV_FORMAT % value for value in column[starts].tolist()], dtype=object)
    return np.repeat(texts, np.diff(np.append(starts, column.size)))


def simulate(
    params: RigParameters,
    profile: MotionProfile,
    excitation: Excitation,
    *,
    duration: float,
    rate: float,
    initial_amplitude: float = 0.0,
    method: Literal['fixed', 'reference'] = 'fixed',
    max_step: float | None = None,
    integrator: Integrator = 'dop853',
) -> SimulationResult:
    """Run the rope model from t = 0 to duration, sampled at rate.

    Args:
        params: rig parameters.
        profile: prescribed motion l(t); its lengths must stay within the travel limits.
        excitation: top displacement e(t).
        duration: end time T (s), > 0; samples at t = k / rate, k = 0 .. round(T rate).
        rate: sample rate R (Hz), > 0; the 'fixed' method steps 1 / R, split into equal steps of
            at most 1 ms (the rig's tick) when R is below 1 kHz, so that the inputs it
            interpolates inside a step stay as close to the profile as on the rig.
        initial_amplitude: A0 (m) of the initial shape y(x, 0) = A0 sin(pi x / l(0)), at rest;
            |A0| <= 0.1 l(0) / pi (`limits.check_initial_amplitude`).
        method: 'fixed' (the real-time stepper) or 'reference' (DOP853, rtol 1e-10).
        max_step: upper bound of the sub-step ('fixed') or of the solver step ('reference') (s).
        integrator: Runge-Kutta scheme of the 'fixed' stepper, 'dop853' or 'rk4'.

    Returns:
        The sampled run.

    Raises:
        ParameterError: a bad argument or a profile leaving the travel limits.
        ModelDivergenceError: the integration diverged; the message gives the time.
    """
    run = prepare_run(
        params, profile, excitation, duration=duration, rate=rate,
        initial_amplitude=initial_amplitude, max_step=max_step, integrator=integrator,
        method=method,
    )  # fmt: skip
    if method == 'fixed':
        return run.run()
    q, qd, qdd = _run_reference(
        run.model, run.q0, run.qd0, profile, excitation, run.t, run.rows, run.max_step
    )
    return _result(run.model, run.t, run.rows, q, qd, qdd, method)


@dataclass(frozen=True)
class PreparedRun:
    """A run whose arguments are checked: its model, sample times, inputs and initial state.

    Attributes:
        model: the rope model of the run's parameters.
        t: sample times (s); rows: the inputs (N x 6) at them.
        step: the fixed stepper's step (s); step_rows: the inputs at every step (rows itself,
            or a finer grid of `split` steps per sample below 1 kHz).
        split: steps per sample; step_rate: steps per second (Hz).
        q0, qd0: the initial state.
        max_step: the caller's bound on the (sub-)step (s), or None.
    """

    model: RopeModel
    t: FloatArray
    rows: FloatArray
    step: float
    step_rows: FloatArray
    split: int
    step_rate: float
    q0: FloatArray
    qd0: FloatArray
    max_step: float | None

    def run(self) -> SimulationResult:
        """Step the run alone with the fixed stepper (one compiled loop).

        Raises:
            ModelDivergenceError: the integration diverged; the message gives the time.
        """
        status, q, qd, qdd = self.model.run_rows(self.q0, self.qd0, self.step, self.step_rows)
        return self.result(status, q, qd, qdd)

    def result(
        self,
        status: int,
        q: FloatArray,
        qd: FloatArray,
        qdd: FloatArray,
        outputs: dict[str, FloatArray] | None = None,
    ) -> SimulationResult:
        """The 'fixed' run from the stepper's (status, q, q', q'') at step_rows.

        outputs: the outputs at the samples (t) if the caller computed them (as
        `RopeModel.outputs_of_rows` does), else they are computed here.

        Raises:
            ModelDivergenceError: status >= 0, the row where the state diverged.
        """
        if status >= 0:
            raise ModelDivergenceError(
                f'rope model diverged before t = {status / self.step_rate:.6g} s (length '
                f'{self.step_rows[status, 0]:.6g} m): non-finite state or runaway energy'
            )
        if self.split > 1:
            q, qd, qdd = (np.ascontiguousarray(part[:: self.split]) for part in (q, qd, qdd))
        return _result(self.model, self.t, self.rows, q, qd, qdd, 'fixed', outputs=outputs)


def prepare_run(
    params: RigParameters,
    profile: MotionProfile,
    excitation: Excitation,
    *,
    duration: float,
    rate: float,
    initial_amplitude: float = 0.0,
    max_step: float | None = None,
    integrator: Integrator = 'dop853',
    method: Literal['fixed', 'reference'] = 'fixed',
) -> PreparedRun:
    """Check the arguments of `simulate` and set its run up (see there for them and the errors).

    The study engine's batches (`model.batch`) step many prepared runs together.
    """
    duration = require_positive('duration', duration)
    rate = require_positive('rate', rate)
    amplitude = require_real('initial_amplitude', initial_amplitude)
    if method not in ('fixed', 'reference'):
        raise ParameterError('method', f"method must be 'fixed' or 'reference', got {method!r}")
    if max_step is not None:
        max_step = require_positive('max_step', max_step)
    count = check_run_size(duration=duration, rate=rate, modes=params.model.modes)
    t = np.arange(count) / rate
    rows = _input_rows(profile, excitation, t)
    _check_travel(params, rows[:, 0])
    model = RopeModel(
        params, integrator=integrator, max_substep=max_step if method == 'fixed' else None
    )
    check_initial_amplitude(amplitude, float(rows[0, 0]))
    state = model.initial_state(length=float(rows[0, 0]), amplitude=amplitude)
    split = max(1, math.ceil(1.0 / (rate * MAX_FIXED_STEP) - 1e-9)) if method == 'fixed' else 1
    if split == 1:
        step, step_rows = 1.0 / rate, rows
    else:
        fine_t = np.arange((count - 1) * split + 1) / (rate * split)
        step, step_rows = float(fine_t[1]), _input_rows(profile, excitation, fine_t)
    return PreparedRun(
        model=model, t=t, rows=rows, step=step, step_rows=step_rows, split=split,
        step_rate=rate * split, q0=np.array(state.q), qd0=np.array(state.q_dot), max_step=max_step,
    )  # fmt: skip


def simulate_inputs(
    params: RigParameters,
    rows: FloatArray,
    *,
    rate: float,
    initial_amplitude: float = 0.0,
    integrator: Integrator = 'dop853',
    energy_stride: int = 1,
) -> SimulationResult:
    """Run the real-time stepper over given inputs sampled at t = k / rate, k = 0 .. N - 1.

    The fast path of `simulate(method='fixed')` at 1 kHz (one compiled loop), for inputs that
    come from a recording instead of a profile: the drive's l, v, a and the exciter's e, e', e''.

    Args:
        params: rig parameters.
        rows: (N x 6) inputs [l (m), v (m/s), a (m/s^2), e (m), e' (m/s), e'' (m/s^2)] per
            sample, N >= 2; the rope is at rest in its initial shape at row 0.
        rate: sample rate (Hz), > 0; steps of 1 / rate (sub-stepped by the model as needed).
        initial_amplitude: A0 (m) of the initial shape y(x, 0) = A0 sin(pi x / l(0)), at rest;
            |A0| <= 0.1 l(0) / pi (`limits.check_initial_amplitude`).
        integrator: Runge-Kutta scheme of the stepper, 'dop853' or 'rk4'.
        energy_stride: evaluate the energy (Eq. 17, a quadrature of the paper's quartic term
            per sample) at every energy_stride-th sample and the last, linearly interpolated
            between: for long runs, where it would cost more than the run itself.

    Raises:
        ParameterError: bad inputs (shape, non-finite values, lengths short of the sensor).
        ModelDivergenceError: the integration diverged; the message gives the time.
    """
    rate = require_positive('rate', rate)
    amplitude = require_real('initial_amplitude', initial_amplitude)
    rows = np.ascontiguousarray(rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 6 or rows.shape[0] < 2:
        raise ParameterError('rows', f'rows must be N x 6 with N >= 2, got shape {rows.shape}')
    if not np.all(np.isfinite(rows)):
        raise ParameterError('rows', 'the inputs hold non-finite values')
    # No travel check: a drive stops a little beyond the travel limits (its limit switches).
    shortest = float(rows[:, 0].min())
    if shortest <= params.sensor.distance_above_car:
        raise ParameterError(
            'rows', f'rope length {shortest!r} m does not reach the sensor point (model inputs)'
        )
    t = np.arange(rows.shape[0]) / rate
    model = RopeModel(params, integrator=integrator)
    check_initial_amplitude(amplitude, float(rows[0, 0]))
    state = model.initial_state(length=float(rows[0, 0]), amplitude=amplitude)
    q, qd, qdd = _run_fixed(model, state.q, state.q_dot, 1.0 / rate, rows, t)
    if isinstance(energy_stride, bool) or not isinstance(energy_stride, int) or energy_stride < 1:
        raise ParameterError(
            'energy_stride', f'energy_stride must be an integer >= 1, got {energy_stride!r}'
        )
    return _result(model, t, rows, q, qd, qdd, 'fixed', energy_stride=energy_stride)


def _result(
    model: RopeModel,
    t: FloatArray,
    rows: FloatArray,
    q: FloatArray,
    qd: FloatArray,
    qdd: FloatArray,
    method: str,
    *,
    energy_stride: int = 1,
    outputs: dict[str, FloatArray] | None = None,
) -> SimulationResult:
    if outputs is None and energy_stride == 1:
        outputs = model.outputs_of_rows(q, qd, qdd, rows)
    elif outputs is None:
        length = rows[:, 0]
        zeta = 1.0 - model.params.sensor.distance_above_car / length
        picked = np.unique(np.append(np.arange(0, len(t), energy_stride), len(t) - 1))
        energy = np.concatenate(
            [
                model.energies(q[part], qd[part], rows[part])
                for part in np.array_split(picked, max(1, len(picked) // _ENERGY_BLOCK_ROWS))
            ]
        )
        outputs = {
            'y_sensor': np.einsum('ki,ki->k', model.basis(zeta), q) + rows[:, 3] * (1.0 - zeta),
            'accel_sensor': model.material_accelerations(q, qd, qdd, rows, zeta),
            'energy': np.interp(t, t[picked], energy),
            'tension': model.top_tensions(q, rows),
        }
    return SimulationResult(
        t=t,
        l=rows[:, 0].copy(),
        v=rows[:, 1].copy(),
        a=rows[:, 2].copy(),
        e=rows[:, 3].copy(),
        y_sensor=outputs['y_sensor'],
        accel_sensor=outputs['accel_sensor'],
        energy=outputs['energy'],
        q=q,
        q_dot=qd,
        tension=outputs['tension'],
        method=method,
    )


def _input_rows(profile: MotionProfile, excitation: Excitation, t: FloatArray) -> FloatArray:
    length, speed, accel, _ = profile.sample_many(t)
    e, e_dot, e_ddot = excitation.sample_many(t)
    rows = np.ascontiguousarray(np.column_stack([length, speed, accel, e, e_dot, e_ddot]))
    if not np.all(np.isfinite(rows)):
        raise ParameterError('profile', 'the profile or the excitation gave non-finite values')
    return rows


def _check_travel(params: RigParameters, length: FloatArray) -> None:
    travel = params.travel
    tolerance = 1e-9 * travel.max_length
    if (
        length.min() < travel.min_length - tolerance
        or length.max() > travel.max_length + tolerance
    ):
        raise ParameterError(
            'profile.length',
            f'the profile reaches lengths [{length.min()}, {length.max()}] m outside the travel '
            f'limits [{travel.min_length}, {travel.max_length}] m',
        )


def _run_fixed(
    model: RopeModel, q0: FloatArray, qd0: FloatArray, dt: float, rows: FloatArray, t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    status, q_out, qd_out, qdd_out = model.run_rows(q0, qd0, dt, rows)
    if status >= 0:
        raise ModelDivergenceError(
            f'rope model diverged before t = {t[status]:.6g} s (length {rows[status, 0]:.6g} m): '
            'non-finite state or runaway energy'
        )
    return q_out, qd_out, qdd_out


def _run_reference(
    model: RopeModel,
    q0: FloatArray,
    qd0: FloatArray,
    profile: MotionProfile,
    excitation: Excitation,
    t: FloatArray,
    rows: FloatArray,
    max_step: float | None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    n = model.modes
    breaks = [float(b) for b in getattr(profile, 'breakpoints', ()) if 0.0 < b < t[-1]]
    edges = [0.0, *sorted(set(breaks)), float(t[-1])]
    y = np.concatenate([q0, qd0])
    states = np.empty((t.size, 2 * n))
    states[0] = y
    for left, right in itertools.pairwise(edges):
        inside = np.flatnonzero((t > left) & (t <= right))
        y, samples = _integrate_piece(
            model, profile, excitation, y, left, right, t[inside], max_step
        )
        states[inside] = samples
    q = np.ascontiguousarray(states[:, :n])
    qd = np.ascontiguousarray(states[:, n:])
    qdd = np.array([model.accelerations_of(q[k], qd[k], rows[k]) for k in range(t.size)])
    return q, qd, qdd


def _integrate_piece(
    model: RopeModel,
    profile: MotionProfile,
    excitation: Excitation,
    y0: FloatArray,
    left: float,
    right: float,
    t_inside: FloatArray,
    max_step: float | None,
) -> tuple[FloatArray, FloatArray]:
    """Integrate one smooth piece [left, right]: the state at right and at the times t_inside."""
    n = model.modes
    # the motion inside the piece: at its right edge take the left-sided limit of a(t)
    inner_right = right - 1e-12 * max(1.0, abs(right))

    def fun(time: float, y: FloatArray) -> FloatArray:
        motion = profile.sample(min(time, inner_right))
        exc = excitation.sample(time)
        row = np.array(
            [motion.length, motion.speed, motion.acceleration,
             exc.displacement, exc.velocity, exc.acceleration]
        )  # fmt: skip
        return np.concatenate([y[n:], model.accelerations_of(y[:n], y[n:], row)])

    from scipy.integrate import solve_ivp  # here: importing scipy costs `offline` ~0.15 s

    t_eval = np.unique(np.append(t_inside, right))
    solution = solve_ivp(
        fun,
        (left, right),
        y0,
        method='DOP853',
        t_eval=t_eval,
        rtol=REFERENCE_RTOL,
        atol=REFERENCE_ATOL,
        max_step=np.inf if max_step is None else max_step,
    )
    if solution.status != 0 or not np.all(np.isfinite(solution.y)):
        raise ModelDivergenceError(
            f'reference integration failed between t = {left:.6g} and {right:.6g} s: '
            f'{solution.message}'
        )
    samples = solution.y.T[np.searchsorted(t_eval, t_inside)]
    return solution.y[:, -1].copy(), samples
