"""The Galerkin rope model: projection, energy, frequencies, shocks, resonance, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from hoist_rig_sim.model import (
    ConstantLength,
    ModelDivergenceError,
    NoExcitation,
    ParameterError,
    RigParameters,
    RopeInputs,
    RopeModel,
    RopeState,
    SineExcitation,
    paper_down,
    paper_up,
    simulate,
)
from hoist_rig_sim.model.modal_integrals import modal_integrals

STEEL = {'rope.youngs_modulus': 1.0e11}


def _params(modes: int, nonlinearity: str = 'none', **extra: object) -> RigParameters:
    flat = {**STEEL, 'model.modes': modes, 'model.nonlinearity': nonlinearity, **extra}
    return RigParameters.from_flat(flat)


def _phi(i: int, z: float) -> float:
    return math.sqrt(2.0) * math.sin(i * math.pi * z)


def _dphi(i: int, z: float) -> float:
    return math.sqrt(2.0) * i * math.pi * math.cos(i * math.pi * z)


# ------------------------------------------------------------------------- modal integrals
def _integral(weight, left, right, i, j):
    def integrand(z):
        return weight(z) * left(i, z) * right(j, z)

    return quad(integrand, 0.0, 1.0, limit=200)[0]


def _one(*_: float) -> float:
    return 1.0


def test_closed_form_integrals_match_adaptive_quadrature():
    n = 6
    ints = modal_integrals(n)

    def linear(z):
        return 1.0 - z

    def square(z):
        return (1.0 - z) ** 2

    for j in range(1, n + 1):
        for i in range(1, n + 1):
            expected = {
                'A': _integral(linear, _dphi, _phi, i, j),
                'Bq': _integral(square, _dphi, _dphi, i, j),
                'Kp': _integral(linear, _dphi, _dphi, i, j),
            }
            for name, value in expected.items():
                assert ints[name][j - 1, i - 1] == pytest.approx(value, abs=1e-12), name
        assert ints['b'][j - 1] == pytest.approx(_integral(linear, _one, _phi, j, j), abs=1e-14)
        assert ints['c'][j - 1] == pytest.approx(_integral(_one, _one, _phi, j, j), abs=1e-14)
        assert ints['d'][j - 1] == pytest.approx(_integral(square, _dphi, _one, j, j), abs=1e-13)


# ------------------------------------------------------------------------- PDE residual
# An independent check of the projection: build y(x, t) = w + h around the instant from the
# state and the inputs, differentiate it numerically in x and t, form the residual of Eq. 15 and
# project it on phi_j(x / l) over [0, l]. The Galerkin accelerations make the projection vanish.

GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(160)


class _Trajectory:
    """y(x, tau) with q, l, e following their Taylor polynomials of second order in tau."""

    def __init__(self, q, qd, qdd, inputs: RopeInputs):
        self.q, self.qd, self.qdd = q, qd, qdd
        self.inputs = inputs
        self.index = np.arange(1, q.size + 1)

    def y(self, x, tau):
        i = self.inputs
        length = i.length + i.speed * tau + 0.5 * i.acceleration * tau**2
        e = i.excitation + i.excitation_velocity * tau + 0.5 * i.excitation_acceleration * tau**2
        q = self.q + self.qd * tau + 0.5 * self.qdd * tau**2
        modes = math.sqrt(2.0) * np.sin(np.pi * np.outer(x / length, self.index))
        return modes @ q + e * (1.0 - x / length)


def _projected_residual(params, model, trajectory: _Trajectory) -> np.ndarray:
    inputs = trajectory.inputs
    length, v, a = inputs.length, inputs.speed, inputs.acceleration
    x = 0.5 * length * (GAUSS_X + 1.0)
    weights = 0.5 * length * GAUSS_W
    dx, dt = 1e-5 * length, 2e-5

    def y(xs, tau):
        return trajectory.y(xs, tau)

    y_x = (y(x + dx, 0) - y(x - dx, 0)) / (2 * dx)
    y_xx = (y(x + dx, 0) - 2 * y(x, 0) + y(x - dx, 0)) / dx**2
    y_tt = (y(x, dt) - 2 * y(x, 0) + y(x, -dt)) / dt**2
    y_xt = (y(x + dx, dt) - y(x - dx, dt) - y(x + dx, -dt) + y(x - dx, -dt)) / (4 * dx * dt)
    rho, g, mass = params.rope.linear_density, params.gravity, params.car.mass
    ea = params.rope.axial_stiffness
    tension = (mass + rho * (length - x)) * g
    tension_x = -rho * g
    if params.model.nonlinearity == 'paper':
        cubic = 1.5 * ea * y_x**2 * y_xx
    elif params.model.nonlinearity == 'kirchhoff':
        cubic = ea / (2 * length) * np.sum(weights * y_x**2) * y_xx
    else:
        cubic = 0.0
    residual = (
        rho * (y_tt + 2 * v * y_xt + a * y_x + v**2 * y_xx)
        - tension_x * y_x
        - tension * y_xx
        - cubic
    )
    test_functions = math.sqrt(2.0) * np.sin(np.pi * np.outer(x / length, trajectory.index))
    return (weights * residual) @ test_functions / length  # projection over z in [0, 1]


def _moving_forced_case(modes: int):
    rng = np.random.default_rng(modes)
    q = rng.normal(size=modes) * 1e-3 / np.arange(1, modes + 1) ** 2
    qd = rng.normal(size=modes) * 0.05 / np.arange(1, modes + 1)
    inputs = RopeInputs(
        length=1.7,
        speed=0.45,
        acceleration=-0.35,
        excitation=4e-4,
        excitation_velocity=-2.5e-3,
        excitation_acceleration=0.03,
    )
    return RopeState(q, qd), inputs


@pytest.mark.parametrize('nonlinearity', ['paper', 'kirchhoff', 'none'])
def test_accelerations_make_the_projected_residual_of_eq_15_vanish(nonlinearity):
    params = _params(5, nonlinearity)
    model = RopeModel(params)
    state, inputs = _moving_forced_case(5)
    qdd = model.accelerations(state, inputs)
    residual = _projected_residual(params, model, _Trajectory(state.q, state.q_dot, qdd, inputs))
    scale = params.rope.linear_density * np.abs(qdd).max()
    assert np.abs(residual).max() < 1e-6 * scale


def _printed_eq_30_variants(params, state: RopeState, inputs: RopeInputs) -> dict:
    """Generalised forces by which the printed Eq. 30 differs from the derived model (N/m)."""
    n = state.q.size
    ints = modal_integrals(n)
    rho, g = params.rope.linear_density, params.gravity
    ea = params.rope.axial_stiffness
    length, v, a = inputs.length, inputs.speed, inputs.acceleration
    e, ed, edd = inputs.excitation, inputs.excitation_velocity, inputs.excitation_acceleration
    b, c = ints['b'], ints['c']
    derived_f = -rho * (edd - 2 * v / length * ed - a / length * e + 2 * v**2 / length**2 * e) * b
    derived_f += rho * g / length * e * c
    printed_f = -rho * (edd + 2 * v / length * ed + a / length * e - 2 * v**2 / length**2 * e) * b
    printed_f -= rho * g / length * e * c
    # e-linear term of S: +(3 EA / l^4) e int W_z W_zz phi_j here, printed with a minus sign
    index = np.arange(1, n + 1)

    def slope_curvature(z, j):
        w_z = np.sum(math.sqrt(2.0) * np.pi * index * np.cos(np.pi * index * z) * state.q)
        w_zz = -np.sum(math.sqrt(2.0) * (np.pi * index) ** 2 * np.sin(np.pi * index * z) * state.q)
        return w_z * w_zz * _phi(j, z)

    integral = np.array([quad(slope_curvature, 0, 1, args=(j,), limit=200)[0] for j in index])
    derived_s = 3 * ea / length**4 * e * integral
    # C printed as 2 (v/l) A, without rho: the difference in C q' moves to the right-hand side
    c_term = 2 * v / length * ints['A'] @ state.q_dot
    return {
        "printed F (signs of e', a e, v^2 e, g e)": printed_f - derived_f,
        'printed e-linear term of S': derived_s - (-derived_s),
        'printed C without rho': rho * c_term - c_term,
    }


def test_printed_eq_30_leaves_a_residual_that_the_derived_model_does_not():
    params = _params(4, 'paper')
    model = RopeModel(params)
    state, inputs = _moving_forced_case(4)
    qdd = model.accelerations(state, inputs)
    scale = params.rope.linear_density * np.abs(qdd).max()
    derived = _projected_residual(params, model, _Trajectory(state.q, state.q_dot, qdd, inputs))
    assert np.abs(derived).max() < 1e-6 * scale
    for name, extra_force in _printed_eq_30_variants(params, state, inputs).items():
        qdd_printed = qdd + extra_force / params.rope.linear_density
        trajectory = _Trajectory(state.q, state.q_dot, qdd_printed, inputs)
        printed = _projected_residual(params, model, trajectory)
        assert np.abs(printed).max() > 1e3 * np.abs(derived).max(), name


# ------------------------------------------------------------------------- frequencies
def test_first_frequency_is_near_the_taut_string_estimate():
    model = RopeModel(_params(4))
    for length in (0.8, 4.8):
        tension = (15.0 + 0.042 * length / 2) * 9.81  # mid-length tension
        estimate = math.sqrt(tension / 0.042) / (2 * length)
        assert model.natural_frequencies(length)[0] == pytest.approx(estimate, rel=2e-3)


def test_frequencies_are_ascending_and_ritz_upper_bounds_that_decrease_with_n():
    for length in (0.8, 4.8):
        previous = np.inf * np.ones(3)
        for modes in (3, 4, 8, 16):
            f = RopeModel(_params(modes)).natural_frequencies(length)
            assert np.all(np.diff(f) > 0)
            assert np.all(f[:3] <= previous * (1 + 1e-12))
            previous = f[:3]
        assert RopeModel(_params(4)).natural_frequencies(length)[0] == pytest.approx(
            previous[0], rel=1e-5
        )


# ------------------------------------------------------------------------- energy
def _energy_by_quadrature(params, state: RopeState, inputs: RopeInputs) -> float:
    """Eq. 17 integrated directly from y = w + h (car term zero on rails)."""
    length, v = inputs.length, inputs.speed
    e, ed = inputs.excitation, inputs.excitation_velocity
    rho, g, ea = params.rope.linear_density, params.gravity, params.rope.axial_stiffness
    index = np.arange(1, state.q.size + 1)

    def parts(x):
        z = x / length
        phi = math.sqrt(2.0) * np.sin(np.pi * index * z)
        dphi = math.sqrt(2.0) * np.pi * index * np.cos(np.pi * index * z)
        y_x = dphi @ state.q / length - e / length
        # partial y_t at fixed x: d/dt of phi(x / l(t)) brings -z v / l phi'
        y_t = (
            phi @ state.q_dot
            - z * v / length * (dphi @ state.q)
            + ed * (1 - z)
            + e * z * v / length
        )
        return y_t, y_x

    def density(x):
        y_t, y_x = parts(x)
        tension = (params.car.mass + rho * (length - x)) * g
        local = 0.5 * rho * (y_t + v * y_x) ** 2 + 0.5 * tension * y_x**2
        if params.model.nonlinearity == 'paper':
            local += ea / 8 * y_x**4
        return local

    total = quad(density, 0, length, limit=400, epsabs=0, epsrel=1e-13)[0]
    if params.model.nonlinearity == 'kirchhoff':
        slope_sq = quad(lambda x: parts(x)[1] ** 2, 0, length, limit=400, epsrel=1e-13)[0]
        total += ea / (8 * length) * slope_sq**2
    return total


@pytest.mark.parametrize('nonlinearity', ['paper', 'kirchhoff', 'none'])
def test_closed_form_energy_equals_eq_17_by_quadrature(nonlinearity):
    params = _params(5, nonlinearity)
    state, inputs = _moving_forced_case(5)
    model = RopeModel(params)
    assert model.energy(state, inputs) == pytest.approx(
        _energy_by_quadrature(params, state, inputs), rel=1e-10
    )


@pytest.mark.parametrize('nonlinearity', ['none', 'kirchhoff', 'paper'])
def test_energy_is_conserved_at_fixed_length(nonlinearity):
    params = _params(4, nonlinearity)
    result = simulate(
        params,
        ConstantLength(0.8),
        NoExcitation(),
        duration=10.0,
        rate=100.0,
        initial_amplitude=1e-3,
        method='reference',
    )
    drift = np.abs(result.energy - result.energy[0]).max() / result.energy[0]
    assert drift < 1e-6
    # the quartic term matters: without it the 'paper' energy would not be conserved
    assert result.energy[0] > 1e-5


@pytest.mark.parametrize(
    ('nonlinearity', 'amplitude'), [('none', 1e-3), ('kirchhoff', 1e-3), ('paper', 1e-4)]
)
@pytest.mark.parametrize('integrator', ['dop853', 'rk4'])
def test_fixed_stepper_conserves_energy_at_fixed_length(nonlinearity, amplitude, integrator):
    # 'paper' at 0.1 mm: the shock time grows as 1 / A0^2, to ~27 s, beyond this run
    params = _params(8, nonlinearity)
    result = simulate(
        params,
        ConstantLength(0.8),
        NoExcitation(),
        duration=10.0,
        rate=1000.0,
        initial_amplitude=amplitude,
        integrator=integrator,
    )
    drift = np.abs(result.energy - result.energy[0]).max() / result.energy[0]
    assert drift < (1e-6 if integrator == 'dop853' else 1e-4)


def _five_point_derivative(values, step):
    derivative = np.full_like(values, np.nan)
    derivative[2:-2] = (values[:-4] - 8 * values[1:-3] + 8 * values[3:-1] - values[4:]) / (
        12 * step
    )
    return derivative


def _predicted_power(params, result):
    """dE/dt for e = 0 from the energy balance of the moving string (docs/model.md)."""
    n = result.q.shape[1]
    rho, ea = params.rope.linear_density, params.rope.axial_stiffness
    ipi = np.pi * np.arange(1, n + 1)
    slope_top = result.q @ (math.sqrt(2.0) * ipi) / result.l
    tension_top = (params.car.mass + rho * result.l) * params.gravity
    power = -(result.v / 2) * (tension_top - rho * result.v**2) * slope_top**2
    if params.model.nonlinearity == 'paper':
        power -= 3 / 8 * result.v * ea * slope_top**4
    elif params.model.nonlinearity == 'kirchhoff':
        slope_sq = (result.q**2 @ ipi**2) / result.l  # int_0^l y_x^2 dx
        dynamic = ea * slope_sq / (2 * result.l)
        power -= result.v / 2 * dynamic * slope_top**2 + result.v * dynamic * slope_sq / (
            4 * result.l
        )
    return power


@pytest.mark.parametrize('nonlinearity', ['none', 'paper', 'kirchhoff'])
def test_energy_balance_during_travel(nonlinearity):
    errors = {}
    for modes in (4, 16):
        params = _params(modes, nonlinearity)
        for name, profile in (('down', paper_down(params)), ('up', paper_up(params))):
            rate = 2000.0
            result = simulate(
                params, profile, NoExcitation(), duration=3.0, rate=rate, initial_amplitude=2e-4
            )
            measured = _five_point_derivative(result.energy, 1 / rate)[10:-10]
            predicted = _predicted_power(params, result)[10:-10]
            errors[modes, name] = np.abs(measured - predicted).max() / np.abs(predicted).max()
            if name == 'down':
                assert result.energy[-1] < 0.5 * result.energy[0]  # going down loses energy
                assert predicted.max() <= 0.0
            else:
                assert result.energy[-1] > 1.2 * result.energy[0]  # going up gains energy
                assert predicted.min() >= 0.0
    for name in ('down', 'up'):
        assert errors[16, name] < 2e-3
        assert errors[16, name] < 0.6 * errors[4, name]  # the Galerkin flux at x = 0 converges


# ------------------------------------------------------------------------- shocks of 'paper'
def _sensor_runs(nonlinearity, modes_list, **options):
    return {
        modes: simulate(
            _params(modes, nonlinearity),
            ConstantLength(0.8),
            NoExcitation(),
            duration=0.6,
            rate=2000.0,
            initial_amplitude=1e-3,
            **options,
        )
        for modes in modes_list
    }


def _difference(runs, a, b, start, end):
    window = slice(int(start * 2000), int(end * 2000))
    peak = np.abs(runs[b].y_sensor).max()
    return np.abs(runs[a].y_sensor[window] - runs[b].y_sensor[window]).max() / peak


def test_paper_nonlinearity_depends_on_n_after_the_shock():
    runs = _sensor_runs('paper', (16, 32))
    early = _difference(runs, 16, 32, 0.0, 0.05)
    late = _difference(runs, 16, 32, 0.3, 0.6)
    assert early < 1e-5
    assert late > 1e-2  # slopes steepen into a shock: the truncation decides what follows
    # not an artefact of the time step: a 25x finer step changes far less than n does
    fine = _sensor_runs('paper', (16,), max_step=1e-3 / 50)
    assert (
        np.abs(fine[16].y_sensor - runs[16].y_sensor).max()
        < 0.1 * late * np.abs(runs[32].y_sensor).max()
    )
    # the strain energy reaches the upper half of the modes
    q = runs[32].q[int(0.5 * 2000)]
    strain = q**2 * np.arange(1, 33) ** 2
    assert strain[16:].sum() / strain.sum() > 1e-3


@pytest.mark.parametrize('nonlinearity', ['kirchhoff', 'none'])
def test_kirchhoff_and_linear_models_converge_in_n(nonlinearity):
    runs = _sensor_runs(nonlinearity, (8, 16, 32))
    coarse = _difference(runs, 8, 32, 0.0, 0.6)
    fine = _difference(runs, 16, 32, 0.0, 0.6)
    assert fine < 1e-5
    assert fine < 0.5 * coarse
    q = runs[32].q[int(0.5 * 2000)]
    strain = q**2 * np.arange(1, 33) ** 2
    assert strain[16:].sum() / strain.sum() < 1e-6


# ------------------------------------------------------------------------- resonance
def test_resonance_at_fixed_length_grows_linearly_in_time():
    params = _params(4, 'none')
    model = RopeModel(params)
    frequency = float(model.natural_frequencies(2.0)[0])
    result = simulate(
        params,
        ConstantLength(2.0),
        SineExcitation(amplitude=1e-5, frequency=frequency),
        duration=3.0,
        rate=2000.0,
    )
    period = round(2000.0 / frequency)
    envelope = np.array(
        [
            np.abs(result.q[k : k + period, 0]).max()
            for k in range(0, result.t.size - period, period)
        ]
    )
    times = result.t[: envelope.size * period : period] + 0.5 * period / 2000.0
    slope, intercept = np.polyfit(times, envelope, 1)
    fit = slope * times + intercept
    assert np.abs(envelope - fit)[5:].max() < 0.03 * envelope.max()
    assert envelope[-1] > 10 * envelope[2]
    assert abs(intercept) < 0.05 * envelope.max()


def test_response_peaks_when_the_first_frequency_crosses_the_excitation():
    params = _params(4, 'none')
    model = RopeModel(params)
    profile = paper_down(params)
    crossing_time = 4.0
    crossing_length = profile.sample(crossing_time).length
    frequency = float(model.natural_frequencies(crossing_length)[0])
    result = simulate(
        params,
        profile,
        SineExcitation(amplitude=2e-4, frequency=frequency),
        duration=profile.duration,
        rate=1000.0,
    )
    q1 = np.abs(result.q[:, 0])
    peak_time = result.t[np.argmax(q1)]
    assert abs(peak_time - crossing_time) < 0.6
    assert q1.max() > 5 * q1[result.t < 1.5].max()


# ------------------------------------------------------------------------- outputs
def test_displacement_meets_the_boundary_conditions_and_the_initial_shape():
    model = RopeModel(_params(6))
    state = model.initial_state(length=1.2, amplitude=2e-3)
    inputs = RopeInputs(length=1.2, excitation=3e-4)
    x = np.linspace(0.0, 1.2, 7)
    y = model.displacement(state, inputs, x)
    assert y[0] == pytest.approx(3e-4, abs=1e-15)  # y(0, t) = e(t)
    assert y[-1] == pytest.approx(0.0, abs=1e-15)  # y(l, t) = 0 on the rails
    expected = 2e-3 * np.sin(np.pi * x / 1.2) + 3e-4 * (1 - x / 1.2)
    np.testing.assert_allclose(y, expected, atol=1e-15)
    assert isinstance(model.displacement(state, inputs, 0.6), float)


@pytest.mark.parametrize('nonlinearity', ['paper', 'kirchhoff', 'none'])
def test_top_tension_change_is_the_strain_of_the_displacement(nonlinearity):
    params = _params(5, nonlinearity)
    model = RopeModel(params)
    state, inputs = _moving_forced_case(5)
    ea, length = params.rope.axial_stiffness, inputs.length
    dx = 1e-5

    def y(x):
        return model.displacement(state, inputs, x)

    if nonlinearity == 'kirchhoff':

        def slope(x):
            centre = min(max(x, dx), length - dx)
            return (y(centre + dx) - y(centre - dx)) / (2 * dx)

        slope_sq = quad(lambda x: slope(x) ** 2, 0.0, length, limit=200)[0]
        expected = ea / (2 * length) * slope_sq
    else:
        slope_top = (-3 * y(0.0) + 4 * y(dx) - y(2 * dx)) / (2 * dx)
        expected = 0.5 * ea * slope_top**2
    assert model.top_tension_change(state, inputs) == pytest.approx(expected, rel=1e-5)


def test_material_acceleration_at_rest_is_the_modal_acceleration():
    model = RopeModel(_params(4))
    state = RopeState(np.array([1e-3, 0.0, 2e-4, 0.0]), np.zeros(4))
    inputs = RopeInputs(length=0.8)
    qdd = model.accelerations(state, inputs)
    x = np.array([0.2, 0.3, 0.55])
    expected = math.sqrt(2.0) * np.sin(np.pi * np.outer(x / 0.8, np.arange(1, 5))) @ qdd
    np.testing.assert_allclose(model.material_acceleration(state, inputs, x), expected, rtol=1e-12)


def test_material_acceleration_of_one_point_equals_the_vectorised_one():
    model = RopeModel(_params(7, 'paper'))
    state, inputs = _moving_forced_case(7)
    x = np.array([0.0, 0.3, 1.2, 1.7])
    many = model.material_acceleration(state, inputs, x)
    for k, point in enumerate(x):
        assert model.material_acceleration(state, inputs, float(point)) == pytest.approx(
            many[k], rel=1e-12, abs=1e-12
        )


# ------------------------------------------------------------------------- stepper and errors
@pytest.mark.parametrize('nonlinearity', ['kirchhoff', 'none'])
def test_step_follows_the_reference_integration(nonlinearity):
    params = _params(6, nonlinearity)
    model = RopeModel(params)
    profile = paper_down(params)
    excitation = SineExcitation(amplitude=3e-4, frequency=7.0)
    duration, rate = 2.0, 1000.0
    reference = simulate(
        params, profile, excitation, duration=duration, rate=rate, initial_amplitude=5e-4,
        method='reference',
    )  # fmt: skip
    state = model.initial_state(length=0.8, amplitude=5e-4)

    def inputs_at(t):
        return RopeInputs.from_samples(profile.sample(t), excitation.sample(t))

    y = [model.displacement(state, inputs_at(0.0), model.sensor_position(0.8))]
    for k in range(int(duration * rate)):
        start, end = inputs_at(k / rate), inputs_at((k + 1) / rate)
        state = model.step(state, 1 / rate, start, end)
        y.append(model.displacement(state, end, model.sensor_position(end.length)))
    error = np.abs(np.array(y) - reference.y_sensor).max() / np.abs(reference.y_sensor).max()
    assert error < 2e-5


def test_substeps_follow_the_highest_mode():
    def count(modes, length):
        model = RopeModel(_params(modes))
        state = model.initial_state(length=length)
        inputs = RopeInputs(length=length)
        return model.substeps(state, 1e-3, inputs, inputs)

    assert count(64, 0.8) >= 3 * count(16, 0.8)
    assert count(64, 0.8) >= 3 * count(64, 4.8)
    assert count(4, 4.8) == 1


PAPER_RIG = {'rope.youngs_modulus': 1.0e12}  # Table 1 as printed: the stiffest nonlinearity


@pytest.mark.parametrize('nonlinearity', ['paper', 'kirchhoff'])
def test_a_rope_swinging_through_its_rest_shape_keeps_the_sub_steps_of_its_swing(nonlinearity):
    # A 20 mm swing at 0.8 m: the dynamic tension (~3/2 EA slope^2) is ~300 times the static one,
    # so the fastest wave depends on the slope the rope reaches. Through the rest shape q ~ 0
    # and the slope is all in q'; a count from q alone fell to 1 there and the step blew up.
    model = RopeModel(RigParameters.from_flat({**PAPER_RIG, 'model.nonlinearity': nonlinearity}))
    inputs = RopeInputs(length=0.8)
    state = model.initial_state(length=0.8, amplitude=0.02)
    at_extreme = model.substeps(state, 1e-3, inputs, inputs)
    counts, signs = [], set()
    for _ in range(30):  # 3 ms: more than a period (~1.5 ms) of the swing
        state = model.step(state, 1e-4, inputs, inputs)
        counts.append(model.substeps(state, 1e-3, inputs, inputs))
        signs.add(bool(state.q[0] > 0.0))
    assert signs == {True, False}  # it did pass through the rest shape
    assert at_extreme > 3
    assert min(counts) >= 0.8 * at_extreme


@pytest.mark.parametrize('nonlinearity', ['paper', 'kirchhoff'])
def test_a_large_swing_runs_without_diverging_or_gaining_energy(nonlinearity):
    # 25 mm at 0.8 m is the largest initial slope the rig accepts (pi A0 / l = 0.098); the
    # sub-step rule from q alone diverged within 10 ms here.
    params = RigParameters.from_flat({**PAPER_RIG, 'model.nonlinearity': nonlinearity})
    run = simulate(
        params,
        ConstantLength(0.8),
        NoExcitation(),
        duration=0.5,
        rate=1e3,
        initial_amplitude=0.025,
    )
    assert np.all(np.isfinite(run.accel_sensor))
    assert run.energy.max() <= run.energy[0] * (1.0 + 1e-6)
    assert run.energy[-1] >= 0.99 * run.energy[0]


def test_runaway_raises_and_keeps_the_previous_state():
    model = RopeModel(_params(16))
    state = model.initial_state(length=0.8, amplitude=1e-3)
    inputs = RopeInputs(length=0.8)
    model._count = lambda q, qd, dt, row0, row1: (
        1
    )  # defeat the sub-step rule: the scheme goes unstable
    with pytest.raises(ModelDivergenceError):
        for _ in range(200):
            state = model.step(state, 1e-2, inputs, inputs)
    assert np.all(np.isfinite(state.q))
    assert np.all(np.isfinite(state.q_dot))


def test_a_rope_beyond_small_slopes_is_a_divergence():
    model = RopeModel(_params(4))
    state = RopeState(np.array([0.3, 0.0, 0.0, 0.0]), np.zeros(4))  # rms slope > 1 at 0.8 m
    inputs = RopeInputs(length=0.8)
    with pytest.raises(ModelDivergenceError):
        model.step(state, 1e-3, inputs, inputs)


@pytest.mark.parametrize(
    ('call', 'name'),
    [
        (lambda m, s, i: m.step(s, 0.0, i, i), 'dt'),
        (lambda m, s, i: m.step(s, -1e-3, i, i), 'dt'),
        (lambda m, s, i: m.step(s, float('nan'), i, i), 'dt'),
        (lambda m, s, i: m.step(RopeState(np.zeros(3), np.zeros(3)), 1e-3, i, i), 'state.q'),
        (lambda m, s, i: m.displacement(s, i, 0.9), 'x'),
        (lambda m, s, i: m.material_acceleration(s, i, -0.1), 'x'),
        (lambda m, s, i: m.initial_state(length=5.0), 'length'),
        (lambda m, s, i: m.initial_state(length=0.5), 'length'),
        (lambda m, s, i: m.initial_state(length=1.0, amplitude=float('nan')), 'amplitude'),
        (lambda m, s, i: m.natural_frequencies(0.1), 'length'),
        (lambda m, s, i: RopeInputs(length=float('nan')), 'inputs.length'),
        (lambda m, s, i: RopeInputs(length=-0.8), 'inputs.length'),
        (lambda m, s, i: RopeInputs(length=0.8, excitation=float('inf')), 'inputs.excitation'),
        (lambda m, s, i: RopeState(np.array([np.nan]), np.zeros(1)), 'state.q'),
        (lambda m, s, i: RopeState(np.zeros(2), np.zeros(3)), 'state.q_dot'),
        (lambda m, s, i: RopeModel(_params(4), stability_factor=6.0), 'stability_factor'),
        (
            lambda m, s, i: RopeModel(_params(4), integrator='rk4', stability_factor=3.0),
            'stability_factor',
        ),
        (lambda m, s, i: RopeModel(_params(4), integrator='euler'), 'integrator'),  # type: ignore[arg-type]
    ],
)
def test_bad_inputs_raise_parameter_error_naming_them(call, name):
    model = RopeModel(_params(4))
    state = model.initial_state(length=0.8)
    inputs = RopeInputs(length=0.8)
    with pytest.raises(ParameterError) as caught:
        call(model, state, inputs)
    assert caught.value.name == name
