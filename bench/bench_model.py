"""Speed of the Galerkin rope model at a fixed accuracy, measured side by side in one run.

Scenario: the paper's down run (Table 1, 0.8 m -> 4.8 m, trapezoidal, 8.648 s) plus 1 s at rest,
free vibration from y(x, 0) = 1 mm sin(pi x / l0), output at 1 kHz. Accuracy is fixed: the sensor
acceleration of every timed run must stay within 1e-3 of its peak from a converged reference of
the same n modes (the model's DOP853 path at rtol 1e-10); the error is measured and printed in the
same run, and the fixed stepper's sub-step is halved until the run passes.

Compared:
- `simulate(method='fixed')`: the real-time stepper (RK4 with automatic sub-steps) in one
  compiled loop, for n = 4, 8, 16, 32, 64;
- `RopeModel.step` + `material_acceleration` called once per 1 ms tick from Python, as the
  simulator node does;
- the direct transcription a researcher would write first, for n = 4: scipy's solve_ivp (RK45)
  with every modal integral of the Eq. 30 layout (with the derived, corrected signs) evaluated by
  scipy.integrate.quad inside the right-hand side at every call, its tolerance tightened until
  it meets the same accuracy. It is far too slow for the whole run: it runs on two windows
  (the start, where the rope is shortest and stiffest, and mid-travel), starting from the
  reference state, and its cost is extrapolated per simulated second.

One core: BLAS and numba threads are pinned to 1 before numpy is imported.

Run from the repository root: python bench/bench_model.py [--quick] [--nonlinearity NAME]
[--modes N ...]
"""

from __future__ import annotations

import os

for _variable in (
    'OMP_NUM_THREADS',
    'OPENBLAS_NUM_THREADS',
    'MKL_NUM_THREADS',
    'NUMBA_NUM_THREADS',
):
    os.environ.setdefault(_variable, '1')

import argparse  # noqa: E402
from dataclasses import dataclass  # noqa: E402
import itertools  # noqa: E402
import math  # noqa: E402
from pathlib import Path  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.integrate import quad, solve_ivp  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hoist_rig_sim.model import (  # noqa: E402
    NoExcitation,
    RigParameters,
    TrapezoidalProfile,
    paper_down,
)
from hoist_rig_sim.model.galerkin import RopeInputs, RopeModel  # noqa: E402
from hoist_rig_sim.model.simulate import SimulationResult, simulate  # noqa: E402

RATE = 1000.0  # Hz, output rate
REST = 1.0  # s at rest after the run
AMPLITUDE = 1e-3  # m, initial first-mode amplitude
ACCURACY = 1e-3  # sensor acceleration error / its peak
TARGETS = {4: 100.0, 16: 20.0, 64: 1.0}  # x real time, issue 3
NAIVE_TARGET = 100.0  # speed-up over the direct transcription


def sensor_error(run: np.ndarray, reference: np.ndarray) -> float:
    return float(np.max(np.abs(run - reference)) / np.max(np.abs(reference)))


def best_time(function, repeats: int) -> float:
    """Best wall time of `repeats` calls (s)."""
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


# ------------------------------------------------------------------------ the fixed stepper
@dataclass(frozen=True)
class FixedStepperFigures:
    modes: int
    seconds: float  # wall time of the whole run (s)
    error: float
    max_step: float | None  # s, None for the automatic sub-steps
    substeps: int  # sub-steps per 1 ms tick at the start (shortest rope)
    tick_seconds: float  # wall time of the per-tick Python loop (s)
    tick_error: float
    reference_seconds: float  # wall time of the DOP853 reference (s)


def automatic_substeps(params: RigParameters, profile: TrapezoidalProfile) -> int:
    """Sub-steps the stepper takes in the first tick (the stiffest: shortest rope, largest A0)."""
    model = RopeModel(params)
    state = model.initial_state(length=profile.sample(0.0).length, amplitude=AMPLITUDE)
    start, end = (tick_inputs(profile, t) for t in (0.0, 1.0 / RATE))
    return model.substeps(state, 1.0 / RATE, start, end)


def tick_inputs(profile: TrapezoidalProfile, t: float) -> RopeInputs:
    sample = profile.sample(t)
    return RopeInputs(
        length=sample.length,
        speed=sample.speed,
        acceleration=sample.acceleration,
        jerk=sample.jerk,
        excitation=0.0,
        excitation_velocity=0.0,
        excitation_acceleration=0.0,
    )


def run_ticks(
    params: RigParameters, profile: TrapezoidalProfile, times: np.ndarray, max_step: float | None
) -> tuple[float, np.ndarray]:
    """Wall time (s) and sensor acceleration of the per-tick loop of the simulator node."""
    model = RopeModel(params, max_substep=max_step)
    inputs = [tick_inputs(profile, t) for t in times]
    sensor = params.sensor.distance_above_car
    acceleration = np.empty(times.size)
    start = time.perf_counter()
    state = model.initial_state(length=inputs[0].length, amplitude=AMPLITUDE)
    acceleration[0] = model.material_acceleration(state, inputs[0], inputs[0].length - sensor)
    for k in range(1, times.size):
        state = model.step(state, 1.0 / RATE, inputs[k - 1], inputs[k])
        acceleration[k] = model.material_acceleration(state, inputs[k], inputs[k].length - sensor)
    return time.perf_counter() - start, acceleration


def measure_fixed_stepper(
    params: RigParameters, profile: TrapezoidalProfile, duration: float, *, ticks: bool
) -> tuple[FixedStepperFigures, SimulationResult]:
    def run(method: str, max_step: float | None = None) -> SimulationResult:
        return simulate(
            params,
            profile,
            NoExcitation(),
            duration=duration,
            rate=RATE,
            initial_amplitude=AMPLITUDE,
            method=method,
            max_step=max_step,
        )

    simulate(
        params, profile, NoExcitation(), duration=0.01, rate=RATE, initial_amplitude=AMPLITUDE
    )
    start = time.perf_counter()
    reference = run('reference')
    reference_seconds = time.perf_counter() - start
    substeps = automatic_substeps(params, profile)
    max_step: float | None = None
    for halvings in range(7):
        if halvings:
            max_step = 1.0 / (RATE * substeps * 2**halvings)
        fixed = run('fixed', max_step)
        error = sensor_error(fixed.accel_sensor, reference.accel_sensor)
        if error < ACCURACY:
            break
    repeats = 5 if params.model.modes <= 16 else (3 if params.model.modes <= 32 else 1)
    seconds = best_time(lambda: run('fixed', max_step), repeats)
    tick_seconds, tick_error = math.nan, math.nan
    if ticks:
        run_ticks(params, profile, reference.t[:100], max_step)  # compile the per-call kernels
        tick_seconds, tick_acceleration = min(
            (run_ticks(params, profile, reference.t, max_step) for _ in range(min(repeats, 2))),
            key=lambda timed: timed[0],
        )
        tick_error = sensor_error(tick_acceleration, reference.accel_sensor)
    figures = FixedStepperFigures(
        modes=params.model.modes,
        seconds=seconds,
        error=error,
        max_step=max_step,
        substeps=substeps if max_step is None else math.ceil(1.0 / (RATE * max_step)),
        tick_seconds=tick_seconds,
        tick_error=tick_error,
        reference_seconds=reference_seconds,
    )
    return figures, reference


# ---------------------------------------------------------------- the direct transcription
def phi(i: int, z: float) -> float:
    return math.sqrt(2.0) * math.sin(i * math.pi * z)


def phi_z(i: int, z: float) -> float:
    return math.sqrt(2.0) * i * math.pi * math.cos(i * math.pi * z)


def phi_zz(i: int, z: float) -> float:
    return -math.sqrt(2.0) * (i * math.pi) ** 2 * math.sin(i * math.pi * z)


class DirectTranscription:
    """rho q'' + C q' + K q + S(q) = F with every integral of Eq. 30 by quad at every call.

    The physics is the derived one (docs/model.md), in the printed layout of Eq. 30:
    C_ji = 2 rho (v/l) int (1-z) phi_i' phi_j,
    K_ji = rho (a/l) int (1-z) phi_i' phi_j - rho (v/l)^2 int (1-z)^2 phi_i' phi_j'
           + (rho g / l) int (1-z) phi_i' phi_j' - (m g / l^2) int phi_i'' phi_j,
    F_j = -rho [e'' - (2v/l) e' - (a/l) e + (2 v^2 / l^2) e] int (1-z) phi_j
          + (rho g / l) e int phi_j,
    S_j = -(3 EA / 2 l^4) int (W' - e)^2 W'' phi_j ('paper'),
          -(EA / 2 l^4) int (W' - e)^2 * int W'' phi_j ('kirchhoff'), 0 ('none').
    """

    def __init__(self, params: RigParameters, profile: TrapezoidalProfile) -> None:
        self.params = params
        self.profile = profile
        self.modes = params.model.modes
        self.excitation = NoExcitation()

    def accelerations(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        p = self.params
        rho, mass, g, ea = p.rope.linear_density, p.car.mass, p.gravity, p.rope.axial_stiffness
        motion = self.profile.sample(t)
        length, v, a = motion.length, motion.speed, motion.acceleration
        exc = self.excitation.sample(t)
        e, e_dot, e_ddot = exc.displacement, exc.velocity, exc.acceleration
        n = self.modes
        modes = range(1, n + 1)
        damping = np.empty((n, n))
        stiffness = np.empty((n, n))
        for j in modes:
            for i in modes:
                coriolis = quad(lambda z, i=i, j=j: (1 - z) * phi_z(i, z) * phi(j, z), 0, 1)[0]
                centripetal = quad(
                    lambda z, i=i, j=j: (1 - z) ** 2 * phi_z(i, z) * phi_z(j, z), 0, 1
                )[0]
                weight = quad(lambda z, i=i, j=j: (1 - z) * phi_z(i, z) * phi_z(j, z), 0, 1)[0]
                car = quad(lambda z, i=i, j=j: phi_zz(i, z) * phi(j, z), 0, 1)[0]
                damping[j - 1, i - 1] = 2.0 * rho * v / length * coriolis
                stiffness[j - 1, i - 1] = (
                    rho * a / length * coriolis
                    - rho * (v / length) ** 2 * centripetal
                    + rho * g / length * weight
                    - mass * g / length**2 * car
                )
        base = e_ddot - 2.0 * v * e_dot / length - a * e / length + 2.0 * v * v * e / length**2
        force = np.array(
            [
                -rho * base * quad(lambda z, j=j: (1 - z) * phi(j, z), 0, 1)[0]
                + rho * g * e / length * quad(lambda z, j=j: phi(j, z), 0, 1)[0]
                for j in modes
            ]
        )
        nonlinear = self.nonlinear_term(q, e, length, ea)
        return (force - damping @ q_dot - stiffness @ q - nonlinear) / rho

    def nonlinear_term(self, q: np.ndarray, e: float, length: float, ea: float) -> np.ndarray:
        kind = self.params.model.nonlinearity
        modes = range(1, self.modes + 1)
        if kind == 'none':
            return np.zeros(self.modes)

        def slope(z: float) -> float:
            return sum(phi_z(i, z) * q[i - 1] for i in modes) - e

        def curvature(z: float) -> float:
            return sum(phi_zz(i, z) * q[i - 1] for i in modes)

        if kind == 'paper':
            return np.array(
                [
                    -1.5
                    * ea
                    / length**4
                    * quad(lambda z, j=j: slope(z) ** 2 * curvature(z) * phi(j, z), 0, 1)[0]
                    for j in modes
                ]
            )
        stretch = quad(lambda z: slope(z) ** 2, 0, 1)[0]
        return np.array(
            [
                -0.5
                * ea
                / length**4
                * stretch
                * quad(lambda z, j=j: curvature(z) * phi(j, z), 0, 1)[0]
                for j in modes
            ]
        )

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        n = self.modes
        return np.concatenate([y[n:], self.accelerations(t, y[:n], y[n:])])

    def sensor_acceleration(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> float:
        """y_tt + 2 v y_xt + a y_x + v^2 y_xx at x = l - d (e = 0 here)."""
        motion = self.profile.sample(t)
        length, v, a = motion.length, motion.speed, motion.acceleration
        z = 1.0 - self.params.sensor.distance_above_car / length
        q_ddot = self.accelerations(t, q, q_dot)
        modes = range(1, self.modes + 1)
        beta = v / length * (1.0 - z)
        return sum(
            phi(i, z) * q_ddot[i - 1]
            + 2.0 * beta * phi_z(i, z) * q_dot[i - 1]
            + beta**2 * phi_zz(i, z) * q[i - 1]
            + (1.0 - z) * (a / length - 2.0 * v * v / length**2) * phi_z(i, z) * q[i - 1]
            for i in modes
        )

    def run_window(self, reference: SimulationResult, start: int, samples: int, rtol: float):
        """Integrate from the reference state at sample `start` over `samples` samples."""
        n = self.modes
        times = reference.t[start : start + samples]
        y0 = np.concatenate([reference.q[start], reference.q_dot[start]])
        solution = solve_ivp(
            self.rhs,
            (times[0], times[-1]),
            y0,
            method='RK45',
            t_eval=times,
            rtol=rtol,
            atol=rtol * 1e-3 * AMPLITUDE,
        )
        if not solution.success:
            raise RuntimeError(f'direct transcription failed: {solution.message}')
        return np.array(
            [
                self.sensor_acceleration(t, solution.y[:n, k], solution.y[n:, k])
                for k, t in enumerate(times)
            ]
        )


@dataclass(frozen=True)
class NaiveFigures:
    rtol: float
    error: float
    seconds_per_simulated_second: float
    simulated: float  # s of simulated time measured
    verified: bool  # the accurate tolerance met the accuracy on every window


def measure_naive(
    params: RigParameters,
    profile: TrapezoidalProfile,
    reference: SimulationResult,
    window: float,
) -> NaiveFigures:
    naive = DirectTranscription(params, profile)
    samples = round(window * RATE) + 1
    starts = [0, round(0.5 * profile.duration * RATE)]
    peak = np.max(np.abs(reference.accel_sensor))
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        seconds = 0.0
        error = 0.0
        for start in starts:
            begin = time.perf_counter()
            acceleration = naive.run_window(reference, start, samples, rtol)
            seconds += time.perf_counter() - begin
            expected = reference.accel_sensor[start : start + samples]
            error = max(error, float(np.max(np.abs(acceleration - expected)) / peak))
        if error < ACCURACY:
            break
    simulated = len(starts) * window
    return NaiveFigures(
        rtol=rtol,
        error=error,
        seconds_per_simulated_second=seconds / simulated,
        simulated=simulated,
        verified=error < ACCURACY,
    )


# --------------------------------------------------------------------------------- report
def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='n = 4, 16 and a short naive window')
    parser.add_argument(
        '--nonlinearity',
        default='kirchhoff',
        choices=('kirchhoff', 'none', 'paper'),
        help="model.nonlinearity (default kirchhoff; 'paper' needs tiny steps, see README)",
    )
    parser.add_argument('--modes', type=int, nargs='+', help='numbers of modes to time')
    parser.add_argument('--window', type=float, help='naive window length (s), two windows')
    parser.add_argument('--no-ticks', action='store_true', help='skip the per-tick step() loop')
    options = parser.parse_args()
    modes = options.modes or ([4, 16] if options.quick else [4, 8, 16, 32, 64])
    window = options.window or (0.05 if options.quick else 0.2)

    base = RigParameters().with_overrides({'model.nonlinearity': options.nonlinearity})
    profile = paper_down(base)
    duration = profile.duration + REST
    print(
        f"Paper's down run {base.travel.min_length} -> {base.travel.max_length} m "
        f'({profile.duration:.3f} s) + {REST} s at rest, output {RATE:.0f} Hz, '
        f'A0 = {AMPLITUDE} m, nonlinearity {options.nonlinearity}, '
        f'E = {base.rope.youngs_modulus:g} Pa.'
    )
    print(
        f'Accuracy: sensor acceleration error < {ACCURACY:g} of its peak against DOP853 '
        '(rtol 1e-10) of the same n; one core.\n'
    )
    header = (
        f'{"n":>3} {"fixed s":>9} {"x real":>8} {"target":>7} {"error":>9} {"sub/tick":>8} '
        f'{"cost/n^2":>9} {"step() s":>9} {"x real":>7} {"error":>9} {"DOP853 s":>9}'
    )
    print(header)
    print('-' * len(header))
    figures: dict[int, FixedStepperFigures] = {}
    references: dict[int, SimulationResult] = {}
    for n in modes:
        params = base.with_overrides({'model.modes': n})
        result, reference = measure_fixed_stepper(
            params, profile, duration, ticks=not options.no_ticks
        )
        figures[n], references[n] = result, reference
        target = TARGETS.get(n)
        ok = (
            ''
            if target is None
            else ('>=' if duration / result.seconds >= target else '<') + (f'{target:g}')
        )
        ticks = (
            f'{result.tick_seconds:>9.3f} {duration / result.tick_seconds:>7.1f} '
            f'{result.tick_error:>9.2e}'
            if math.isfinite(result.tick_seconds)
            else f'{"-":>9} {"-":>7} {"-":>9}'
        )
        print(
            f'{n:>3} {result.seconds:>9.3f} {duration / result.seconds:>8.1f} {ok:>7} '
            f'{result.error:>9.2e} {result.substeps:>8d} '
            f'{result.seconds / n**2 * 1e3:>8.3f}m {ticks} {result.reference_seconds:>9.1f}',
            flush=True,
        )
    growth = [
        f'{b}/{a}: x{figures[b].seconds / figures[a].seconds:.1f}'
        for a, b in itertools.pairwise(modes)
    ]
    print('\nCost growth of the fixed stepper:', ', '.join(growth))
    print(
        'sub/tick: RK4 sub-steps per 1 ms tick at the start (stiffest); cost/n^2: wall time / n^2 '
        '(ms); step(): RopeModel.step + material_acceleration per tick from Python.'
    )

    naive_modes = 4 if 4 in modes else modes[0]
    params = base.with_overrides({'model.modes': naive_modes})
    naive = measure_naive(params, profile, references[naive_modes], window)
    fixed_per_second = figures[naive_modes].seconds / duration
    ratio = naive.seconds_per_simulated_second / fixed_per_second
    print(
        f'\nDirect transcription (solve_ivp RK45 + quad in the RHS), n = {naive_modes}: '
        f'rtol {naive.rtol:g}, error {naive.error:.2e} '
        f'({"meets" if naive.verified else "MISSES"} {ACCURACY:g}), measured on 2 windows of '
        f'{window} s (start and mid-travel, from the reference state) = {naive.simulated} s '
        'simulated, extrapolated:'
    )
    print(
        f'  {naive.seconds_per_simulated_second:.1f} s per simulated second '
        f'(x{1.0 / naive.seconds_per_simulated_second:.3f} real time) vs fixed stepper '
        f'{fixed_per_second * 1e3:.2f} ms per simulated second: fixed stepper {ratio:.0f}x faster '
        f'(target >= {NAIVE_TARGET:g}x).'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
