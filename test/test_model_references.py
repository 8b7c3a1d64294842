"""The Galerkin rope model against references that do not use sine modes (issue 3).

References (test/reference/):
- `bessel`: exact natural frequencies of the hanging string with a car, fixed at both ends (roots
  of J0(z_car) Y0(z_top) - J0(z_top) Y0(z_car)), cross-checked by a finite-difference eigenproblem
  and by the spectrum of the Chebyshev solver below.
- `moving_string`: Chebyshev collocation (24 nodes in xi = x / l(t)) of the linear moving-string
  PDE in the characteristic variables V = Dy, S = y_x, DOP853 at rtol 1e-10.

Figures measured when this file was written (errors relative to the reference's peak; Galerkin
with `model.nonlinearity: none`, the fixed stepper at 1 kHz; runs of 8.648 s + 1 s at rest):

- Frequencies vs Bessel, first one, n = 1, 2, 4, 8, 16: 1.7e-7, 3.1e-9, 5.9e-10, 9.7e-11, 1.4e-11
  at l = 0.8 m; 6.1e-6, 1.1e-7, 2.1e-8, 3.4e-9, 5.0e-10 at 4.8 m (Bessel vs the finite-difference
  eigenproblem: 1e-10; vs the Chebyshev spectrum: 2e-13).
- Free runs from 1 mm sin(pi x / l0), n = 2 / 4 / 8 / 16 / 32, against 48 nodes:
  displacement down 7.5e-4 / 9.4e-5 / 1.4e-5 / 2.4e-6 / 3.6e-7,
  up 1.3e-3 / 1.6e-4 / 3.1e-5 / 6.3e-6 / 1.2e-6;
  acceleration down 8.3e-4 / 5.0e-4 / 3.5e-4 / 1.4e-4 / 9.0e-5,
  up 4.4e-3 / 2.8e-3 / 1.9e-3 / 9.3e-4 / 5.1e-4 (against 96 nodes: n = 8 2.3e-3, n = 32 1.1e-3).
  The up run's acceleration misses 1e-3 at n = 8 for a reason of the PDE, not of the model:
  sin(pi x / l) is not a mode of the variable-tension string, so at both corners the PDE gives
  y_tt = -(g + a) y_x while the boundary conditions need y_tt = 0. The exact solution carries
  that jump of the acceleration along the characteristics (0.4 % of the local amplitude at 4.8 m,
  about 1e-3 of the final peak after hoisting); every smooth discretisation converges slowly
  there (the reference itself: 24 nodes 1.5e-3, 48 nodes 1.2e-3, 64 nodes 7.6e-4 from 96 nodes).
  Started from the exact first mode (Bessel shape), the same up run agrees to 1.6e-4 / 8.8e-5 /
  2.8e-5 at n = 4 / 8 / 16, and the reference to 9e-5 between 24 and 40 nodes.
- Forced run, paper amplitude 5e-4 m sin(2 pi f t) at f = f1(2.8 m) = 10.59 Hz, trapezoidal
  down run, n = 2 / 4 / 8 / 16 / 32, against 48 nodes: displacement 7.5e-3 / 1.4e-3 / 9.0e-5 /
  2.0e-5 / 3.3e-6; acceleration 8.8e-3 / 2.1e-3 / 1.15e-3 / 3.6e-4 / 1.0e-4. It converges
  slowly, but the same happens with an S-curve: the slow part comes from switching the sine on
  at t = 0 (the third derivative of e breaks the compatibility of the initial data), not from
  the jumps of a(t), whose fronts delta_a y_x(0) are tiny here (y_x(0) ~ e / l).
- Forced run with the sine switched on smoothly (C3 ramp over 1 s), acceleration n = 2 / 4 / 8 /
  16 / 32 against 40 nodes: trapezoidal 8.7e-3 / 1.6e-3 / 1.0e-4 / 3.1e-5 / 1.9e-5 (stalls near
  2e-5: each jump of a(t) launches a front), S-curve 8.7e-3 / 1.6e-3 / 1.0e-4 / 2.3e-5 / 3.8e-6.
- Resonance crossing at f = f1(2.8 m): the first frequency crosses f at t = 4.324 s (l = 2.8 m,
  sweep rate alpha = |d omega1/dt| = 13.05 rad/s^2, sqrt(pi / alpha) = 0.49 s); the envelope of
  the sensor displacement peaks at 4.886 s in the model and in the reference, 0.56 s =
  1.15 sqrt(pi / alpha) after the crossing (a linear sweep's Fresnel integral peaks at 1.2), and
  12 times higher than before the passage.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import itertools
import math

import numpy as np
from numpy.polynomial.legendre import leggauss
import pytest
from reference import (
    bessel_frequencies,
    bessel_mode_shape,
    finite_difference_frequencies,
    projected_accelerations,
    semi_discrete_operator,
    solve_moving_string,
)
from reference.moving_string import MovingStringResult
from scipy.optimize import brentq

from hoist_rig_sim.model import (
    ExcitationSample,
    NoExcitation,
    RigParameters,
    SCurveProfile,
    SineExcitation,
    TrapezoidalProfile,
    paper_down,
    paper_up,
)
from hoist_rig_sim.model.galerkin import RopeInputs, RopeModel, RopeState
from hoist_rig_sim.model.simulate import SimulationResult, simulate

PAPER = RigParameters()
RHO = PAPER.rope.linear_density
MASS = PAPER.car.mass
G = PAPER.gravity
SENSOR = PAPER.sensor.distance_above_car
RATE = 1000.0  # Hz
REST = 1.0  # s at rest after each run
A0 = 1e-3  # m, initial amplitude of the free runs
EXCITATION_AMPLITUDE = 5e-4  # m, Table 1
RAMP_TIME = 1.0  # s, smooth switch-on of the ramped excitation
POINTS = 24  # Chebyshev nodes of the reference


def linear(modes: int) -> RigParameters:
    return PAPER.with_overrides({'model.modes': modes, 'model.nonlinearity': 'none'})


def relative_error(value: np.ndarray, reference: np.ndarray) -> float:
    """Largest deviation relative to the reference's peak."""
    return float(np.max(np.abs(value - reference)) / np.max(np.abs(reference)))


def crossing_frequency() -> float:
    """Excitation frequency (Hz): the exact first frequency at mid-travel, crossed on the way."""
    middle = 0.5 * (PAPER.travel.min_length + PAPER.travel.max_length)
    return float(
        bessel_frequencies(length=middle, linear_density=RHO, car_mass=MASS, gravity=G, count=1)[0]
    )


# ---------------------------------------------------------------------------------- inputs
def trapezoid_kinks(profile: TrapezoidalProfile) -> tuple[float, ...]:
    """Times of the jumps of a(t), from the travel limits (the limits are reached)."""
    accelerating = PAPER.travel.max_speed / PAPER.travel.max_acceleration
    return (accelerating, profile.duration - accelerating, profile.duration)


def s_curve_kinks(profile: SCurveProfile) -> tuple[float, ...]:
    """Times of the jumps of the jerk, from the travel limits (the limits are reached)."""
    travel = PAPER.travel
    jerking = travel.max_acceleration / travel.max_jerk
    accelerating = travel.max_speed / travel.max_acceleration + jerking
    end = profile.duration
    return (
        jerking,
        accelerating - jerking,
        accelerating,
        end - accelerating,
        end - accelerating + jerking,
        end - jerking,
        end,
    )


def motion_function(profile: TrapezoidalProfile | SCurveProfile) -> Callable:
    def motion(t: float) -> tuple[float, float, float]:
        sample = profile.sample(t)
        return sample.length, sample.speed, sample.acceleration

    return motion


@dataclass(frozen=True)
class RampedSine:
    """e(t) = A sin(2 pi f t) s(t/T), s the C3 smoothstep: e, e', e'', e''' vanish at t = 0."""

    amplitude: float
    frequency: float
    ramp_time: float

    def values(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        tau = np.clip(t / self.ramp_time, 0.0, 1.0)
        ramp = tau**4 * (35.0 - 84.0 * tau + 70.0 * tau**2 - 20.0 * tau**3)
        ramp_1 = 140.0 * tau**3 * (1.0 - tau) ** 3 / self.ramp_time
        ramp_2 = 420.0 * tau**2 * (1.0 - tau) ** 2 * (1.0 - 2.0 * tau) / self.ramp_time**2
        omega = 2.0 * math.pi * self.frequency
        sine, cosine = np.sin(omega * t), np.cos(omega * t)
        return (
            self.amplitude * sine * ramp,
            self.amplitude * (omega * cosine * ramp + sine * ramp_1),
            self.amplitude
            * (-(omega**2) * sine * ramp + 2.0 * omega * cosine * ramp_1 + sine * ramp_2),
        )

    def sample(self, t: float) -> ExcitationSample:
        e, e_dot, e_ddot = (float(v) for v in self.values(np.array(t)))
        return ExcitationSample(e, e_dot, e_ddot)

    def sample_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.values(t)


def sine_function(frequency: float) -> Callable:
    omega = 2.0 * math.pi * frequency

    def excitation(t: float) -> tuple[float, float, float]:
        phase = omega * t
        return (
            EXCITATION_AMPLITUDE * math.sin(phase),
            EXCITATION_AMPLITUDE * omega * math.cos(phase),
            -EXCITATION_AMPLITUDE * omega**2 * math.sin(phase),
        )

    return excitation


def no_excitation(t: float) -> tuple[float, float, float]:
    return 0.0, 0.0, 0.0


def output_times(profile: TrapezoidalProfile | SCurveProfile) -> np.ndarray:
    return np.arange(round((profile.duration + REST) * RATE) + 1) / RATE


def reference_run(
    profile: TrapezoidalProfile | SCurveProfile,
    kinks: tuple[float, ...],
    excitation: Callable,
    **options: object,
) -> MovingStringResult:
    return solve_moving_string(
        linear_density=RHO,
        car_mass=MASS,
        gravity=G,
        motion=motion_function(profile),
        excitation=excitation,
        output_times=output_times(profile),
        sensor_distance=SENSOR,
        breakpoints=kinks,
        points=POINTS,
        **options,
    )


def galerkin_run(
    modes: int, profile: TrapezoidalProfile | SCurveProfile, excitation: object, **options: float
) -> SimulationResult:
    duration = profile.duration + REST
    return simulate(linear(modes), profile, excitation, duration=duration, rate=RATE, **options)


def galerkin_run_from_shape(
    modes: int, profile: TrapezoidalProfile, shape: Callable
) -> tuple[np.ndarray, np.ndarray]:
    """Sensor displacement and acceleration of `RopeModel.step`, started from y(x, 0) = shape(x).

    The initial q_j are the projections of the shape on phi_j (Gauss-Legendre, 400 points).
    """
    model = RopeModel(linear(modes))
    length = profile.sample(0.0).length
    nodes, weights = leggauss(400)
    zeta, weights = 0.5 * (nodes + 1.0), 0.5 * weights
    index = np.arange(1, modes + 1)[:, None]
    basis = math.sqrt(2.0) * np.sin(index * np.pi * zeta)
    state = RopeState(basis @ (weights * shape(zeta * length)), np.zeros(modes))
    times = output_times(profile)
    lengths, speeds, accelerations, jerks = profile.sample_many(times)
    inputs = [
        RopeInputs(
            length=lengths[k],
            speed=speeds[k],
            acceleration=accelerations[k],
            jerk=jerks[k],
            excitation=0.0,
            excitation_velocity=0.0,
            excitation_acceleration=0.0,
        )
        for k in range(times.size)
    ]
    displacement = np.empty(times.size)
    acceleration = np.empty(times.size)
    for k in range(times.size):
        if k:
            state = model.step(state, 1.0 / RATE, inputs[k - 1], inputs[k])
        sensor = lengths[k] - SENSOR
        displacement[k] = model.displacement(state, inputs[k], sensor)
        acceleration[k] = model.material_acceleration(state, inputs[k], sensor)
    return displacement, acceleration


# ------------------------------------------------------------------------ cached references
@pytest.fixture(scope='module')
def free_down() -> MovingStringResult:
    profile = paper_down(PAPER)
    return reference_run(profile, trapezoid_kinks(profile), no_excitation, initial_amplitude=A0)


@pytest.fixture(scope='module')
def free_up() -> MovingStringResult:
    profile = paper_up(PAPER)
    return reference_run(profile, trapezoid_kinks(profile), no_excitation, initial_amplitude=A0)


def first_mode_at_start(profile: TrapezoidalProfile) -> Callable:
    return bessel_mode_shape(
        length=profile.sample(0.0).length, linear_density=RHO, car_mass=MASS, gravity=G
    )


@pytest.fixture(scope='module')
def free_up_from_first_mode() -> MovingStringResult:
    profile = paper_up(PAPER)
    mode = first_mode_at_start(profile)
    return reference_run(
        profile,
        trapezoid_kinks(profile),
        no_excitation,
        initial_slope=lambda x: A0 * mode(x)[1],
    )


@pytest.fixture(scope='module')
def forced_down() -> MovingStringResult:
    profile = paper_down(PAPER)
    return reference_run(profile, trapezoid_kinks(profile), sine_function(crossing_frequency()))


def ramped_excitation() -> RampedSine:
    return RampedSine(
        amplitude=EXCITATION_AMPLITUDE, frequency=crossing_frequency(), ramp_time=RAMP_TIME
    )


def ramped_function() -> Callable:
    """The e(t) of `ramped_excitation` in scalar arithmetic (the reference calls it often)."""
    sine = sine_function(crossing_frequency())

    def excitation(t: float) -> tuple[float, float, float]:
        tau = min(max(t / RAMP_TIME, 0.0), 1.0)
        ramp = tau**4 * (35.0 - 84.0 * tau + 70.0 * tau**2 - 20.0 * tau**3)
        ramp_1 = 140.0 * tau**3 * (1.0 - tau) ** 3 / RAMP_TIME
        ramp_2 = 420.0 * tau**2 * (1.0 - tau) ** 2 * (1.0 - 2.0 * tau) / RAMP_TIME**2
        e, e_dot, e_ddot = sine(t)
        return (
            e * ramp,
            e_dot * ramp + e * ramp_1,
            e_ddot * ramp + 2.0 * e_dot * ramp_1 + e * ramp_2,
        )

    return excitation


def s_curve_down() -> SCurveProfile:
    travel = PAPER.travel
    return SCurveProfile(
        travel.min_length,
        travel.max_length,
        travel.max_speed,
        travel.max_acceleration,
        travel.max_jerk,
    )


@pytest.fixture(scope='module')
def ramped_trapezoid() -> MovingStringResult:
    profile = paper_down(PAPER)
    return reference_run(profile, (*trapezoid_kinks(profile), RAMP_TIME), ramped_function())


@pytest.fixture(scope='module')
def ramped_s_curve() -> MovingStringResult:
    profile = s_curve_down()
    return reference_run(profile, (*s_curve_kinks(profile), RAMP_TIME), ramped_function())


# ------------------------------------------------------------------ the references themselves
@pytest.mark.parametrize('length', [0.8, 4.8])
def test_bessel_frequencies_agree_with_a_finite_difference_eigenproblem(length: float) -> None:
    options = dict(length=length, linear_density=RHO, car_mass=MASS, gravity=G, count=8)
    exact = bessel_frequencies(**options)
    discrete = finite_difference_frequencies(**options)
    np.testing.assert_allclose(discrete, exact, rtol=1e-8)


@pytest.mark.parametrize('length', [0.8, 4.8])
def test_bessel_frequencies_agree_with_the_chebyshev_solver_at_rest(length: float) -> None:
    exact = bessel_frequencies(
        length=length, linear_density=RHO, car_mass=MASS, gravity=G, count=8
    )
    operator = semi_discrete_operator(
        linear_density=RHO, car_mass=MASS, gravity=G, length=length, speed=0.0, points=40
    )
    eigenvalues = np.linalg.eigvals(operator)
    frequencies = np.sort(eigenvalues.imag[eigenvalues.imag > 1e-3]) / (2.0 * np.pi)
    np.testing.assert_allclose(frequencies[:8], exact, rtol=1e-11)


@pytest.mark.parametrize('points', [24, 48])
@pytest.mark.parametrize('length', [0.8, 4.8])
def test_chebyshev_solver_has_no_spurious_growth_when_hoisting(length: float, points: int) -> None:
    """Characteristic boundary conditions: growth rates stay near |v| / l, not N^2 |v| / l."""
    speed = -PAPER.travel.max_speed
    operator = semi_discrete_operator(
        linear_density=RHO, car_mass=MASS, gravity=G, length=length, speed=speed, points=points
    )
    growth = np.max(np.linalg.eigvals(operator).real)
    assert growth < 2.0 * abs(speed) / length


def test_chebyshev_solver_keeps_the_top_at_the_excitation(forced_down: MovingStringResult) -> None:
    excitation = sine_function(crossing_frequency())
    imposed = np.array([excitation(t)[0] for t in forced_down.t])
    assert np.max(np.abs(forced_down.y_top - imposed)) < 1e-6 * EXCITATION_AMPLITUDE


def test_chebyshev_solver_is_converged_in_its_nodes(free_down: MovingStringResult) -> None:
    """24 against 32 nodes on the first 2 s of the free down run (a jump of a(t) included).

    The 24 nodes' run is the cached free down reference's first 2 s (the same solution; its
    last piece of integration ends at the next kink instead of at 2 s).
    """
    profile = paper_down(PAPER)
    times = np.arange(round(2.0 * RATE) + 1) / RATE
    fine = solve_moving_string(
        linear_density=RHO,
        car_mass=MASS,
        gravity=G,
        motion=motion_function(profile),
        excitation=no_excitation,
        output_times=times,
        initial_amplitude=A0,
        sensor_distance=SENSOR,
        breakpoints=trapezoid_kinks(profile),
        points=32,
    )
    assert POINTS < 32 and np.array_equal(free_down.t[: times.size], times)
    coarse_y = free_down.y_sensor[: times.size]
    coarse_accel = free_down.accel_sensor[: times.size]
    assert relative_error(coarse_y, fine.y_sensor) < 1e-5
    assert relative_error(coarse_accel, fine.accel_sensor) < 5e-4


# -------------------------------------------------- the projection, nonlinear terms included
@pytest.mark.parametrize('nonlinearity', ['none', 'kirchhoff', 'paper'])
@pytest.mark.parametrize('modes', [4, 8])
def test_accelerations_equal_the_projected_pde_residual(nonlinearity: str, modes: int) -> None:
    """Every term of M, C, K, S and F, e-dependent ones included, against pointwise quadrature."""
    params = PAPER.with_overrides({'model.modes': modes, 'model.nonlinearity': nonlinearity})
    model = RopeModel(params)
    generator = np.random.default_rng(modes)
    for _ in range(5):
        decay = 1.0 / np.arange(1, modes + 1) ** 2
        state = RopeState(
            1e-3 * decay * generator.standard_normal(modes),
            0.2 * decay * generator.standard_normal(modes),
        )
        inputs = RopeInputs(
            length=generator.uniform(0.8, 4.8),
            speed=generator.uniform(-0.55, 0.55),
            acceleration=generator.uniform(-0.4, 0.4),
            jerk=0.0,
            excitation=generator.uniform(-5e-4, 5e-4),
            excitation_velocity=generator.uniform(-0.03, 0.03),
            excitation_acceleration=generator.uniform(-2.0, 2.0),
        )
        expected = projected_accelerations(
            state.q,
            state.q_dot,
            length=inputs.length,
            speed=inputs.speed,
            acceleration=inputs.acceleration,
            excitation=inputs.excitation,
            excitation_velocity=inputs.excitation_velocity,
            excitation_acceleration=inputs.excitation_acceleration,
            linear_density=RHO,
            car_mass=MASS,
            gravity=G,
            axial_stiffness=params.rope.axial_stiffness,
            nonlinearity=nonlinearity,
        )
        actual = model.accelerations(state, inputs)
        assert np.max(np.abs(actual - expected)) < 1e-9 * np.max(np.abs(expected))


# ------------------------------------------------------------------- natural frequencies
@pytest.mark.parametrize('length', [0.8, 4.8])
def test_first_natural_frequency_within_0p1_percent_at_four_modes(length: float) -> None:
    exact = bessel_frequencies(
        length=length, linear_density=RHO, car_mass=MASS, gravity=G, count=1
    )
    model = RopeModel(linear(4)).natural_frequencies(length)
    assert abs(model[0] - exact[0]) < 1e-3 * exact[0]


@pytest.mark.parametrize('length', [0.8, 4.8])
def test_natural_frequencies_converge_as_modes_grow(length: float) -> None:
    exact = bessel_frequencies(
        length=length, linear_density=RHO, car_mass=MASS, gravity=G, count=4
    )
    errors = {
        modes: np.abs(
            RopeModel(linear(modes)).natural_frequencies(length)[:4] - exact[: min(4, modes)]
        )
        / exact[: min(4, modes)]
        for modes in (2, 4, 8, 16)
    }
    for k in range(4):  # the k-th frequency, for every n that has it
        sequence = [errors[modes][k] for modes in (2, 4, 8, 16) if modes > k]
        assert all(later < earlier for earlier, later in itertools.pairwise(sequence)), sequence
    assert np.all(errors[16] < 1e-9)


# ----------------------------------------------------------------------------- free runs
@pytest.mark.parametrize('direction', ['down', 'up'])
def test_free_run_sensor_displacement_matches_the_reference(
    direction: str, free_down: MovingStringResult, free_up: MovingStringResult
) -> None:
    profile, reference = (
        (paper_down(PAPER), free_down) if direction == 'down' else (paper_up(PAPER), free_up)
    )
    model = galerkin_run(8, profile, NoExcitation(), initial_amplitude=A0)
    assert relative_error(model.y_sensor, reference.y_sensor) < 1e-4


def test_free_down_run_sensor_acceleration_matches_the_reference(
    free_down: MovingStringResult,
) -> None:
    model = galerkin_run(8, paper_down(PAPER), NoExcitation(), initial_amplitude=A0)
    assert relative_error(model.accel_sensor, free_down.accel_sensor) < 1e-3


@pytest.mark.parametrize('direction', ['down', 'up'])
def test_free_run_energy_matches_the_reference(
    direction: str, free_down: MovingStringResult, free_up: MovingStringResult
) -> None:
    profile, reference = (
        (paper_down(PAPER), free_down) if direction == 'down' else (paper_up(PAPER), free_up)
    )
    model = galerkin_run(8, profile, NoExcitation(), initial_amplitude=A0)
    assert relative_error(model.energy, reference.energy) < 1e-5


def test_free_up_run_from_the_exact_first_mode_matches_in_acceleration(
    free_up_from_first_mode: MovingStringResult,
) -> None:
    """With initial data the PDE accepts at the corners, the acceleration agrees to 1e-3.

    (From sin(pi x / l0) it does not at n = 8: see the module docstring.)
    """
    profile = paper_up(PAPER)
    mode = first_mode_at_start(profile)
    displacement, acceleration = galerkin_run_from_shape(8, profile, lambda x: A0 * mode(x)[0])
    assert relative_error(displacement, free_up_from_first_mode.y_sensor) < 1e-4
    assert relative_error(acceleration, free_up_from_first_mode.accel_sensor) < 1e-3


# ---------------------------------------------------------------------------- forced runs
def test_forced_run_sensor_displacement_matches_the_reference(
    forced_down: MovingStringResult,
) -> None:
    excitation = SineExcitation(amplitude=EXCITATION_AMPLITUDE, frequency=crossing_frequency())
    model = galerkin_run(8, paper_down(PAPER), excitation)
    assert relative_error(model.y_sensor, forced_down.y_sensor) < 1e-4


def test_forced_run_acceleration_converges_as_modes_grow(forced_down: MovingStringResult) -> None:
    """Sine switched on at t = 0: errors fall slowly (2.1e-3, 1.15e-3, 3.6e-4 at n = 4, 8, 16)."""
    excitation = SineExcitation(amplitude=EXCITATION_AMPLITUDE, frequency=crossing_frequency())
    errors = [
        relative_error(
            galerkin_run(modes, paper_down(PAPER), excitation).accel_sensor,
            forced_down.accel_sensor,
        )
        for modes in (4, 8, 16)
    ]
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] < 2e-3


def test_ramped_forced_run_acceleration_stalls_with_a_trapezoid_not_with_an_s_curve(
    ramped_trapezoid: MovingStringResult, ramped_s_curve: MovingStringResult
) -> None:
    """Jumps of a(t) launch fronts that n modes cannot resolve; a jerk-limited profile has none.

    Measured: trapezoid 8.7e-3, 1.6e-3, 1.0e-4, 3.1e-5, 1.9e-5 for n = 2, 4, 8, 16, 32;
    S-curve 8.7e-3, 1.6e-3, 1.0e-4, 2.3e-5, 3.8e-6.
    """
    modes = (2, 4, 8, 16, 32)
    errors = {}
    for name, profile, reference in (
        ('trapezoid', paper_down(PAPER), ramped_trapezoid),
        ('s_curve', s_curve_down(), ramped_s_curve),
    ):
        errors[name] = [
            relative_error(
                galerkin_run(n, profile, ramped_excitation()).accel_sensor,
                reference.accel_sensor,
            )
            for n in modes
        ]
        displacement = galerkin_run(8, profile, ramped_excitation()).y_sensor
        assert relative_error(displacement, reference.y_sensor) < 1e-4
    for sequence in errors.values():
        assert all(later < earlier for earlier, later in itertools.pairwise(sequence[:4]))
    assert errors['trapezoid'][2] < 1e-3 and errors['s_curve'][2] < 1e-3
    assert errors['s_curve'][-1] < errors['trapezoid'][-1] / 3.0


# ---------------------------------------------------------------- passage through resonance
def test_response_peaks_after_the_first_frequency_crosses_the_excitation(
    forced_down: MovingStringResult,
) -> None:
    frequency = crossing_frequency()
    profile = paper_down(PAPER)
    model = RopeModel(linear(8))

    def detuning(t: float) -> float:
        return float(model.natural_frequencies(profile.sample(t).length)[0]) - frequency

    crossing = brentq(detuning, 0.0, profile.duration, xtol=1e-6)
    step = 1e-3
    sweep_rate = (
        2.0 * np.pi * abs(detuning(crossing + step) - detuning(crossing - step)) / (2 * step)
    )
    resonance_time = math.sqrt(math.pi / sweep_rate)  # s, width of the passage

    excitation = SineExcitation(amplitude=EXCITATION_AMPLITUDE, frequency=frequency)
    run = galerkin_run(8, profile, excitation)
    times, envelope = sliding_envelope(run.t, run.y_sensor, frequency)
    peak_time = times[np.argmax(envelope)]
    reference_times, reference_envelope = sliding_envelope(
        forced_down.t, forced_down.y_sensor, frequency
    )

    # a linear sweep through resonance peaks 1.2 resonance_time after the crossing (Fresnel)
    assert 0.3 * resonance_time < peak_time - crossing < 2.5 * resonance_time
    assert abs(reference_times[np.argmax(reference_envelope)] - peak_time) < 1.0 / frequency
    before = envelope[times < crossing - 3.0 * resonance_time]
    assert np.max(envelope) > 5.0 * np.max(before)


def sliding_envelope(
    t: np.ndarray, signal: np.ndarray, frequency: float
) -> tuple[np.ndarray, np.ndarray]:
    """Largest |signal| over one period of the excitation, at the period's centre time."""
    window = round(RATE / frequency)
    windows = np.lib.stride_tricks.sliding_window_view(np.abs(signal), window)
    return t[window // 2 : window // 2 + windows.shape[0]], windows.max(axis=1)
