"""Exact natural frequencies of a hanging string with a car, fixed at both ends.

The string of linear density rho (kg/m) hangs from x = 0 and carries a car of mass m (kg) at
x = l; its static tension is P(x) = (m + rho (l - x)) g. Small transverse vibrations at rest obey

    (P y')' + rho omega^2 y = 0,    y(0) = y(l) = 0.

With s = m / rho + l - x (m), P = rho g s and the equation becomes
s y_ss + y_s + (omega^2 / g) y = 0, a Bessel equation of order 0 in z = 2 omega sqrt(s / g):
y = c1 J0(z) + c2 Y0(z). The two end conditions give the frequency determinant

    J0(z_car) Y0(z_top) - J0(z_top) Y0(z_car) = 0,

z_car = 2 omega sqrt(m / (rho g)), z_top = 2 omega sqrt((m / rho + l) / g), whose roots omega_k are
found with brentq. `finite_difference_frequencies` solves the same eigenproblem with a conservative
second-order finite-difference scheme and Richardson extrapolation: an independent cross-check.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import linalg, optimize, special

__all__ = ['bessel_frequencies', 'bessel_mode_shape', 'finite_difference_frequencies']


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not np.isfinite(value) or value <= 0.0:
            raise ValueError(f'{name} must be finite and > 0, got {value!r}')


def _frequency_determinant(omega: float, root_car: float, root_top: float) -> float:
    """Cross product J0(z_car) Y0(z_top) - J0(z_top) Y0(z_car), scaled to order one.

    Args:
        omega: angular frequency (rad/s).
        root_car: sqrt(s / g) at the car, s = m / rho (s).
        root_top: sqrt(s / g) at the top, s = m / rho + l (s).
    """
    z_car = 2.0 * omega * root_car
    z_top = 2.0 * omega * root_top
    cross = special.j0(z_car) * special.y0(z_top) - special.j0(z_top) * special.y0(z_car)
    # J0, Y0 decay like sqrt(2 / (pi z)): undo it so that the sign scan sees O(1) values.
    return float(cross * 0.5 * np.pi * np.sqrt(z_car * z_top))


def bessel_frequencies(
    *, length: float, linear_density: float, car_mass: float, gravity: float, count: int
) -> np.ndarray:
    """The lowest natural frequencies of the fixed-fixed hanging string, from the Bessel solution.

    Args:
        length: rope length l (m).
        linear_density: rope mass per length rho (kg/m).
        car_mass: mass m hanging at x = l (kg).
        gravity: gravitational acceleration g (m/s^2).
        count: how many frequencies to return.

    Returns:
        The first `count` natural frequencies (Hz), ascending.
    """
    _check_positive(
        length=length, linear_density=linear_density, car_mass=car_mass, gravity=gravity
    )
    if count < 1:
        raise ValueError(f'count must be >= 1, got {count}')
    root_car = np.sqrt(car_mass / linear_density / gravity)
    root_top = np.sqrt((car_mass / linear_density + length) / gravity)
    # Travel time of a wave from the top to the car is 2 (root_top - root_car); the roots lie near
    # the WKB values k pi / travel time. Scan on a grid finer than that spacing for sign changes.
    spacing = np.pi / (2.0 * (root_top - root_car))
    grid = np.linspace(0.05 * spacing, (count + 0.5) * spacing, 40 * (count + 1))
    values = np.array([_frequency_determinant(w, root_car, root_top) for w in grid])
    brackets = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)
    if brackets.size < count:
        raise RuntimeError(f'found {brackets.size} sign changes, expected {count}')
    roots = [
        optimize.brentq(
            _frequency_determinant,
            grid[k],
            grid[k + 1],
            args=(root_car, root_top),
            xtol=1e-13,
            rtol=4.0 * np.finfo(float).eps,
        )
        for k in brackets[:count]
    ]
    return np.asarray(roots) / (2.0 * np.pi)


def bessel_mode_shape(
    *, length: float, linear_density: float, car_mass: float, gravity: float, mode: int = 1
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The exact mode shape Y0(z_car) J0(z) - J0(z_car) Y0(z) of the hanging string.

    Normalised to a maximum of 1 (on a grid of 2001 points) and with a positive slope at the top,
    like sin(mode pi x / l).

    Args:
        length: rope length l (m).
        linear_density: rope mass per length rho (kg/m).
        car_mass: mass m hanging at x = l (kg).
        gravity: gravitational acceleration g (m/s^2).
        mode: which mode, 1 for the fundamental.

    Returns:
        A function x (m) -> (y(x) (1), y_x(x) (1/m)).
    """
    frequency = bessel_frequencies(
        length=length,
        linear_density=linear_density,
        car_mass=car_mass,
        gravity=gravity,
        count=mode,
    )[-1]
    omega = 2.0 * np.pi * frequency
    z_car = 2.0 * omega * np.sqrt(car_mass / linear_density / gravity)

    def raw(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        stretch = car_mass / linear_density + length - np.asarray(x, dtype=float)  # s (m)
        z = 2.0 * omega * np.sqrt(stretch / gravity)
        shape = special.y0(z_car) * special.j0(z) - special.j0(z_car) * special.y0(z)
        # d/dz J0 = -J1, d/dz Y0 = -Y1 and dz/dx = -omega / sqrt(g s)
        shape_z = -special.y0(z_car) * special.j1(z) + special.j0(z_car) * special.y1(z)
        return shape, shape_z * (-omega / np.sqrt(gravity * stretch))

    samples, slopes = raw(np.linspace(0.0, length, 2001))
    scale = np.max(np.abs(samples)) * np.sign(slopes[0])

    def shape(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values, slope = raw(x)
        return values / scale, slope / scale

    return shape


def _finite_difference_omega_squared(
    *,
    length: float,
    linear_density: float,
    car_mass: float,
    gravity: float,
    count: int,
    cells: int,
) -> np.ndarray:
    """Lowest eigenvalues omega^2 (rad^2/s^2) of the conservative 3-point scheme, `cells` cells."""
    step = length / cells
    faces = (np.arange(cells) + 0.5) * step
    tension_at_faces = (car_mass + linear_density * (length - faces)) * gravity
    # -(P y')' = rho omega^2 y  ->  symmetric tridiagonal K y = omega^2 y with K = stiffness / rho.
    diagonal = (tension_at_faces[:-1] + tension_at_faces[1:]) / (linear_density * step**2)
    off_diagonal = -tension_at_faces[1:-1] / (linear_density * step**2)
    return linalg.eigh_tridiagonal(
        diagonal, off_diagonal, select='i', select_range=(0, count - 1), eigvals_only=True
    )


def finite_difference_frequencies(
    *,
    length: float,
    linear_density: float,
    car_mass: float,
    gravity: float,
    count: int,
    cells: int = 4000,
) -> np.ndarray:
    """The same frequencies from a fine finite-difference eigenproblem of (P y')' + rho w^2 y = 0.

    The scheme is second order with an error expansion in even powers of the cell size, so one
    Richardson step on `cells` and 2 `cells` cells leaves an O(h^4) error.

    Args:
        length: rope length l (m).
        linear_density: rope mass per length rho (kg/m).
        car_mass: mass m hanging at x = l (kg).
        gravity: gravitational acceleration g (m/s^2).
        count: how many frequencies to return.
        cells: number of cells of the coarser of the two grids.

    Returns:
        The first `count` natural frequencies (Hz), ascending.
    """
    _check_positive(
        length=length, linear_density=linear_density, car_mass=car_mass, gravity=gravity
    )
    options = dict(
        length=length,
        linear_density=linear_density,
        car_mass=car_mass,
        gravity=gravity,
        count=count,
    )
    coarse = _finite_difference_omega_squared(**options, cells=cells)
    fine = _finite_difference_omega_squared(**options, cells=2 * cells)
    extrapolated = (4.0 * fine - coarse) / 3.0
    return np.sqrt(extrapolated) / (2.0 * np.pi)
