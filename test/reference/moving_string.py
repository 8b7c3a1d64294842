"""A second discretisation of the linear moving-string equation: Chebyshev collocation in y itself.

The linear part of Eq. (15), with the car on rigid rails and the excitation at the top (Eq. 18),

    rho (y_tt + 2 v y_xt + a y_x + v^2 y_xx) + rho g y_x - P y_xx = 0,   0 < x < l(t),
    y(0, t) = e(t),   y(l(t), t) = 0,   P = (m + rho (l - x)) g,

is D^2 y = (c^2 y_x)_x with the material derivative D = d/dt + v d/dx and c^2 = P / rho. It is
solved here as the first-order system of the material transverse velocity V = Dy and the slope
S = y_x,

    DV = (c^2 S)_x,    DS = V_x,

whose characteristic variables V -+ c S travel at v +- c. The boundary conditions become
V - v S = e' at the top (y_t(0, t) = e') and V = 0 at the car (d/dt y(l(t), t) = 0): one incoming
characteristic at each end, whose equation the boundary condition replaces, while the outgoing
one is kept.

Stabilisation: a collocation of the second-order equation in y with Dirichlet rows has spurious
boundary modes that grow like N^2 |v| / l when hoisting and needs a filter. This characteristic
formulation needs none: the eigenvalues of the semi-discrete operator, hoisting at full speed,
have real parts of the order of the physical |v| / l for every N (checked by the tests of this
module), and an exponential filter was tried and rejected: it made the operator less stable and
the frequencies less accurate.

Space: Chebyshev-Lobatto collocation in xi = x / l(t) on [0, 1] (the domain moves, the grid is
fixed in xi). Time: scipy's DOP853 at tight tolerance, restarted at every time where the motion
or excitation has a kink (the jumps of a(t) of a trapezoidal profile), so that each piece is
smooth; inside a piece the motion is replaced by its interpolating polynomial (checked against
the motion to 1e-11, the piece is halved until it is), which is exact for the piecewise
polynomial profiles and makes the right-hand side cheap.

Outputs at the sensor x_s = l - d: the displacement y = -int_{x_s}^{l} S dx (spectral
integration; it equals e(t) at x = 0 because the top condition holds), the material acceleration
DV = (c^2 S)_x = c^2 S_x - g S, which by the PDE equals y_tt + 2 v y_xt + a y_x + v^2 y_xx and
(P y_xx - rho g y_x) / rho, and the transverse vibration energy of Eq. (17),
(1/2) int rho V^2 + P S^2 dx (the car term vanishes on rails).

The initial state is the Galerkin model's: y(x, 0) = A0 sin(pi x / l0) + e(0) (1 - x / l0) and
dy/dt at fixed xi equal to e'(0) (1 - xi) (at rest in the moving frame).

Weak discontinuities: these initial data do not satisfy the PDE at the corner x = 0, t = 0
(y_tt(0, 0) = e''(0) but the PDE gives -(g + a) y_x(0)), and every jump of a(t) breaks the same
compatibility. The exact solution then carries a jump of the acceleration along the
characteristics, about (g + a) y_x(0) in size (8e-4 of the peak in the paper's free down run). Any
smooth discretisation (this one and the Galerkin model alike) rings there; the acceleration
therefore converges only algebraically in N, the displacement stays spectrally accurate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import itertools
import math

import numpy as np
from numpy.polynomial import chebyshev, polynomial
from scipy.integrate import solve_ivp

__all__ = ['MovingStringResult', 'semi_discrete_operator', 'solve_moving_string']

MotionFunction = Callable[[float], tuple[float, float, float]]
"""t (s) -> (length l (m), speed v (m/s, positive lowering), acceleration a (m/s^2))."""
ExcitationFunction = Callable[[float], tuple[float, float, float]]
"""t (s) -> (top displacement e (m), e' (m/s), e'' (m/s^2))."""

_MOTION_FIT_DEGREE = 5
_MOTION_FIT_TOLERANCE = 1e-11  # m, m/s, m/s^2


@dataclass(frozen=True)
class MovingStringResult:
    """Sampled outputs of the reference solver, one entry per output time.

    Attributes:
        t: output times (s).
        length: rope length l(t) (m).
        y_sensor: transverse displacement at x = l - d (m).
        accel_sensor: transverse material acceleration at x = l - d (m/s^2).
        energy: transverse vibration energy of Eq. (17) (J).
        y_top: displacement at x = 0 rebuilt from the slope; equals e(t) (m).
    """

    t: np.ndarray
    length: np.ndarray
    y_sensor: np.ndarray
    accel_sensor: np.ndarray
    energy: np.ndarray
    y_top: np.ndarray


def _basis(u: np.ndarray, degree: int, *, operation: str) -> np.ndarray:
    """Values (len(u), degree + 1) of T_k, T_k' or int_{-1}^{u} T_k at the points u of [-1, 1]."""
    identity = np.eye(degree + 1)
    if operation == 'value':
        coefficients = identity
    elif operation == 'derivative':
        coefficients = chebyshev.chebder(identity, axis=0)
    else:
        coefficients = chebyshev.chebint(identity, lbnd=-1.0, axis=0)
    return np.atleast_2d(chebyshev.chebval(np.atleast_1d(u), coefficients)).T


@dataclass(frozen=True)
class _Grid:
    """Chebyshev-Lobatto grid on xi in [0, 1] (xi = 0 at the top) and its linear functionals."""

    xi: np.ndarray
    derivative: np.ndarray  # d/dxi on the nodes
    to_coefficients: np.ndarray  # nodal values -> Chebyshev coefficients in u = 2 xi - 1
    weights: np.ndarray  # Clenshaw-Curtis weights of int_0^1 f dxi

    @classmethod
    def make(cls, points: int) -> _Grid:
        degree = points - 1
        u = -np.cos(np.pi * np.arange(points) / degree)  # ascending in [-1, 1]
        to_coefficients = np.linalg.inv(chebyshev.chebvander(u, degree))
        derivative = 2.0 * _basis(u, degree, operation='derivative') @ to_coefficients
        at_end = _basis(np.array([1.0]), degree, operation='integral')
        return cls(
            xi=0.5 * (u + 1.0),
            derivative=derivative,
            to_coefficients=to_coefficients,
            weights=0.5 * at_end[0] @ to_coefficients,
        )

    def derivative_rows(self, xi: np.ndarray) -> np.ndarray:
        """Rows r with r @ f = df/dxi at each xi."""
        degree = self.xi.size - 1
        return 2.0 * _basis(2.0 * xi - 1.0, degree, operation='derivative') @ self.to_coefficients

    def integral_to_end_rows(self, xi: np.ndarray) -> np.ndarray:
        """Rows r with r @ f = int_xi^1 f dxi' at each xi."""
        degree = self.xi.size - 1
        antiderivative = _basis(2.0 * xi - 1.0, degree, operation='integral')
        at_end = _basis(np.array([1.0]), degree, operation='integral')
        return 0.5 * (at_end - antiderivative) @ self.to_coefficients


@dataclass(frozen=True)
class _Operator:
    """The interior operator of d(V, S)/dt as G + (1/l) B + (v/l) C, and the boundary closure.

    With c^2 = g (m / rho + l (1 - xi)):
    V_t = (v/l) (xi - 1) V_xi + (g m / rho / l) S_xi + g ((1 - xi) S)_xi,
    S_t = (v/l) (xi - 1) S_xi + (1/l) V_xi.
    """

    grid: _Grid
    static_length: float  # m / rho (m)
    gravity: float  # m/s^2
    constant: np.ndarray  # G (1/s)
    per_length: np.ndarray  # B (m/s)
    per_speed_over_length: np.ndarray  # C (1)
    stacked: np.ndarray  # G, B, C one above the other: one product gives G y, B y and C y

    @classmethod
    def make(cls, grid: _Grid, *, linear_density: float, car_mass: float, gravity: float):
        points = grid.xi.size
        d = grid.derivative
        zero = np.zeros((points, points))
        convection = (grid.xi - 1.0)[:, None] * d
        static_length = car_mass / linear_density
        constant = np.block([[zero, gravity * d * (1.0 - grid.xi)], [zero, zero]])
        per_length = np.block([[zero, gravity * static_length * d], [d, zero]])
        per_speed_over_length = np.block([[convection, zero], [zero, convection]])
        return cls(
            grid=grid,
            static_length=static_length,
            gravity=gravity,
            constant=constant,
            per_length=per_length,
            per_speed_over_length=per_speed_over_length,
            stacked=np.vstack([constant, per_length, per_speed_over_length]),
        )

    def rates(
        self,
        state: np.ndarray,
        length: float,
        speed: float,
        acceleration: float,
        excitation_acceleration: float,
    ) -> np.ndarray:
        """Time derivative at fixed xi of the nodal values (V, S).

        (G + B / l + C v / l) y is formed as G y + (B y) / l + (C y) (v / l): one product with
        the stacked matrices instead of a new matrix per call (the same sum, rounded in
        another order).
        """
        constant, per_length, per_speed = (self.stacked @ state).reshape(3, -1)
        rates = constant + per_length / length + per_speed * (speed / length)
        points = self.grid.xi.size
        top_slope_index, car_slope_index = points, 2 * points - 1
        # Top (xi = 0): keep the outgoing V + c S, impose d/dt (V - v S) = e''.
        c_top = math.sqrt(self.gravity * (self.static_length + length))
        outgoing = rates[0] + c_top * rates[top_slope_index]
        forcing = excitation_acceleration + acceleration * state[top_slope_index]
        slope_rate = (outgoing - forcing) / (c_top + speed)
        rates[top_slope_index] = slope_rate
        rates[0] = forcing + speed * slope_rate
        # Car (xi = 1): keep the outgoing V - c S, impose dV/dt = 0.
        c_car = math.sqrt(self.gravity * self.static_length)
        rates[car_slope_index] -= rates[points - 1] / c_car
        rates[points - 1] = 0.0
        return rates


def semi_discrete_operator(
    *,
    linear_density: float,
    car_mass: float,
    gravity: float,
    length: float,
    speed: float,
    points: int,
) -> np.ndarray:
    """The matrix A of d(V, S)/dt = A (V, S), frozen at one (l, v), with a = e = 0.

    Its eigenvalues show whether the scheme has spurious growing modes (real parts far above the
    physical |v| / l) and, at v = 0, give the natural frequencies.

    Args:
        linear_density: rope mass per length rho (kg/m).
        car_mass: car mass m (kg).
        gravity: g (m/s^2).
        length: rope length l (m).
        speed: axial speed v (m/s), negative when hoisting.
        points: number of Chebyshev-Lobatto nodes.

    Returns:
        The (2 points) x (2 points) matrix A (1/s).
    """
    operator = _Operator.make(
        _Grid.make(points), linear_density=linear_density, car_mass=car_mass, gravity=gravity
    )
    identity = np.eye(2 * points)
    return np.column_stack(
        [operator.rates(column, length, speed, 0.0, 0.0) for column in identity]
    )


def solve_moving_string(
    *,
    linear_density: float,
    car_mass: float,
    gravity: float,
    motion: MotionFunction,
    excitation: ExcitationFunction,
    output_times: np.ndarray,
    initial_amplitude: float = 0.0,
    initial_slope: Callable[[np.ndarray], np.ndarray] | None = None,
    sensor_distance: float = 0.5,
    breakpoints: Sequence[float] = (),
    points: int = 24,
    rtol: float = 1e-10,
    atol: float = 1e-13,
) -> MovingStringResult:
    """Integrate the linear moving string from t = 0 to the last output time.

    Args:
        linear_density: rope mass per length rho (kg/m).
        car_mass: car mass m (kg).
        gravity: g (m/s^2).
        motion: t -> (l (m), v (m/s), a (m/s^2)); smooth between breakpoints.
        excitation: t -> (e (m), e' (m/s), e'' (m/s^2)) at the top; smooth between breakpoints.
        output_times: ascending times (s), the first one 0.
        initial_amplitude: A0 (m) of the initial shape A0 sin(pi x / l0).
        initial_slope: x (m) -> y_x(x, 0) of another initial shape at rest, added to the above
            (it must belong to a shape vanishing at both ends).
        sensor_distance: d (m), the sensor sits at x = l - d.
        breakpoints: times (s) of the kinks of motion or excitation; integration restarts there.
        points: number of Chebyshev-Lobatto nodes.
        rtol: relative tolerance of DOP853.
        atol: absolute tolerance of DOP853 (m/s and slope).

    Returns:
        The sampled outputs.
    """
    output_times = np.asarray(output_times, dtype=float)
    if output_times[0] != 0.0 or np.any(np.diff(output_times) <= 0.0):
        raise ValueError('output_times must start at 0 and increase')
    operator = _Operator.make(
        _Grid.make(points), linear_density=linear_density, car_mass=car_mass, gravity=gravity
    )
    state = _initial_state(operator.grid, motion, excitation, initial_amplitude, initial_slope)
    end_time = float(output_times[-1])
    edges = [0.0, *sorted(t for t in breakpoints if 0.0 < t < end_time), end_time]
    states = np.empty((output_times.size, state.size))
    states[0] = state
    for start, stop in itertools.pairwise(edges):
        for piece_start, piece_stop, fitted in _polynomial_pieces(motion, start, stop):
            wanted = (output_times > piece_start) & (output_times <= piece_stop)
            times = np.union1d(output_times[wanted], [piece_stop])
            piece = _integrate_piece(
                operator, fitted, excitation, state, piece_start, times, rtol, atol
            )
            states[wanted] = piece[np.isin(times, output_times[wanted])]
            state = piece[-1]
    lengths = np.array([motion(t)[0] for t in output_times])
    return _outputs(operator, lengths, output_times, states, sensor_distance, linear_density)


def _polynomial_pieces(
    motion: MotionFunction, start: float, stop: float
) -> list[tuple[float, float, np.ndarray]]:
    """Split [start, stop] into pieces where l(t) is a polynomial, with its coefficients.

    The coefficients are those of l in powers of s = (t - piece start) / piece duration; v and a,
    its derivatives, are checked against the motion too (to _MOTION_FIT_TOLERANCE in SI units).
    """
    duration = stop - start
    margin = 1e-9
    nodes = 0.5 * (1.0 - np.cos(np.pi * np.arange(_MOTION_FIT_DEGREE + 1) / _MOTION_FIT_DEGREE))
    nodes = margin + nodes * (1.0 - 2.0 * margin)
    lengths = np.array([motion(start + s * duration)[0] for s in nodes])
    coefficients = polynomial.polyfit(nodes, lengths, _MOTION_FIT_DEGREE)
    for s in (0.13, 0.37, 0.61, 0.89):
        actual = np.array(motion(start + s * duration))
        fitted = np.array(
            [
                polynomial.polyval(s, polynomial.polyder(coefficients, k)) / duration**k
                for k in range(3)
            ]
        )
        if np.max(np.abs(actual - fitted)) > _MOTION_FIT_TOLERANCE:
            if duration < 1e-3:
                raise ValueError(
                    f'motion is not smooth near t = {start + s * duration} s: add a breakpoint'
                )
            middle = 0.5 * (start + stop)
            return [
                *_polynomial_pieces(motion, start, middle),
                *_polynomial_pieces(motion, middle, stop),
            ]
    return [(start, stop, coefficients)]


def _integrate_piece(
    operator: _Operator,
    length_coefficients: np.ndarray,
    excitation: ExcitationFunction,
    state: np.ndarray,
    start: float,
    times: np.ndarray,
    rtol: float,
    atol: float,
) -> np.ndarray:
    """States at `times` (the last one the end of the piece)."""
    stop = float(times[-1])
    duration = stop - start
    margin = 1e-12 * duration
    length_coefficients = [float(c) for c in length_coefficients]
    degree = len(length_coefficients) - 1

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        # Inputs strictly inside the piece: one-sided values at the kinks.
        inside = min(max(t, start + margin), stop - margin)
        s = (inside - start) / duration
        length = speed = acceleration = 0.0
        for k in range(degree, -1, -1):  # Horner for l(s) and its first two derivatives
            acceleration = acceleration * s + 2.0 * speed
            speed = speed * s + length
            length = length * s + length_coefficients[k]
        return operator.rates(
            y, length, speed / duration, acceleration / duration**2, excitation(inside)[2]
        )

    solution = solve_ivp(
        rhs, (start, stop), state, method='DOP853', t_eval=times, rtol=rtol, atol=atol
    )
    if not solution.success:
        raise RuntimeError(f'reference integration failed after t = {start} s: {solution.message}')
    return solution.y.T


def _initial_state(
    grid: _Grid,
    motion: MotionFunction,
    excitation: ExcitationFunction,
    initial_amplitude: float,
    initial_slope: Callable[[np.ndarray], np.ndarray] | None,
) -> np.ndarray:
    length, speed, _ = motion(0.0)
    top, top_velocity, _ = excitation(0.0)
    slope = initial_amplitude * np.pi / length * np.cos(np.pi * grid.xi) - top / length
    if initial_slope is not None:
        slope = slope + initial_slope(grid.xi * length)
    # dy/dt at fixed xi is e'(0) (1 - xi); V = y_t|_x + v y_x = y_t|_xi + v (1 - xi) y_x.
    velocity = (1.0 - grid.xi) * (top_velocity + speed * slope)
    return np.concatenate([velocity, slope])


def _outputs(
    operator: _Operator,
    lengths: np.ndarray,
    times: np.ndarray,
    states: np.ndarray,
    sensor_distance: float,
    linear_density: float,
) -> MovingStringResult:
    grid = operator.grid
    points = grid.xi.size
    velocity, slope = states[:, :points], states[:, points:]
    xi_sensor = 1.0 - sensor_distance / lengths
    c_squared = operator.gravity * (operator.static_length + np.outer(lengths, 1.0 - grid.xi))
    y_sensor = -lengths * np.sum(grid.integral_to_end_rows(xi_sensor) * slope, axis=1)
    y_top = -lengths * (slope @ grid.integral_to_end_rows(np.array([0.0]))[0])
    accel_sensor = np.sum(grid.derivative_rows(xi_sensor) * (c_squared * slope), axis=1) / lengths
    energy = 0.5 * linear_density * lengths * ((velocity**2 + c_squared * slope**2) @ grid.weights)
    return MovingStringResult(
        t=times,
        length=lengths,
        y_sensor=y_sensor,
        accel_sensor=accel_sensor,
        energy=energy,
        y_top=y_top,
    )
