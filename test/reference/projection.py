"""Galerkin accelerations by projecting the residual of Eq. (15)/(20) pointwise, by quadrature.

An independent check of the model's matrices and nonlinear terms, the printed Eq. (30) being
garbled: no integral is worked out by hand here. With zeta = x / l, Y(zeta, t) = W + h,
W = sum phi_i q_i, h = e (1 - zeta), beta = (v / l)(1 - zeta), the material acceleration is

    D^2 Y = Y_tt + 2 beta Y_zt + beta^2 Y_zz + (1 - zeta)(a / l - 2 v^2 / l^2) Y_z

(Y_t, Y_z at fixed zeta, resp. t), and Eq. (15) reads, with P = (m + rho l (1 - zeta)) g,

    rho D^2 Y + rho g Y_z / l - P Y_zz / l^2 - N = 0,
    N = (3/2) EA Y_z^2 Y_zz / l^4                          ('paper', the local cubic term),
    N = (EA / 2 l^4) (int_0^1 Y_z^2 dzeta) Y_zz            ('kirchhoff', averaged tension),
    N = 0                                                   ('none').

Multiplying by phi_j and integrating over [0, 1] with orthonormal phi_j = sqrt(2) sin(j pi zeta)
gives rho q_j'' = -int phi_j [everything but rho W_tt] dzeta, evaluated here by Gauss-Legendre
quadrature of the residual itself.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial.legendre import leggauss

__all__ = ['projected_accelerations']


def projected_accelerations(
    q: np.ndarray,
    q_dot: np.ndarray,
    *,
    length: float,
    speed: float,
    acceleration: float,
    excitation: float,
    excitation_velocity: float,
    excitation_acceleration: float,
    linear_density: float,
    car_mass: float,
    gravity: float,
    axial_stiffness: float,
    nonlinearity: str,
    points: int = 400,
) -> np.ndarray:
    """Accelerations q'' (m/s^2) of the Galerkin projection of the moving-string equation.

    Args:
        q: generalised coordinates (m).
        q_dot: their rates (m/s).
        length: l (m).
        speed: v (m/s).
        acceleration: a (m/s^2).
        excitation: e (m).
        excitation_velocity: e' (m/s).
        excitation_acceleration: e'' (m/s^2).
        linear_density: rho (kg/m).
        car_mass: m (kg).
        gravity: g (m/s^2).
        axial_stiffness: EA (N).
        nonlinearity: 'paper', 'kirchhoff' or 'none'.
        points: Gauss-Legendre points on [0, 1].

    Returns:
        The accelerations q'' (m/s^2), one per mode.
    """
    nodes, weights = leggauss(points)
    zeta, weights = 0.5 * (nodes + 1.0), 0.5 * weights
    index = np.arange(1, q.size + 1)[:, None] * np.pi
    basis = np.sqrt(2.0) * np.sin(index * zeta)
    basis_z = np.sqrt(2.0) * index * np.cos(index * zeta)
    basis_zz = -(index**2) * basis
    v, a, e = speed, acceleration, excitation
    rho, ea = linear_density, axial_stiffness
    y_z = q @ basis_z - e
    y_zz = q @ basis_zz
    y_zt = q_dot @ basis_z - excitation_velocity
    beta = v / length * (1.0 - zeta)
    # D^2 Y without the unknown sum phi_i q_i'' (h_tt = e'' (1 - zeta) is known)
    known_acceleration = (
        excitation_acceleration * (1.0 - zeta)
        + 2.0 * beta * y_zt
        + beta**2 * y_zz
        + (1.0 - zeta) * (a / length - 2.0 * v**2 / length**2) * y_z
    )
    tension = (car_mass + rho * length * (1.0 - zeta)) * gravity
    if nonlinearity == 'paper':
        cubic = 1.5 * ea * y_z**2 * y_zz / length**4
    elif nonlinearity == 'kirchhoff':
        cubic = 0.5 * ea / length**4 * (weights @ y_z**2) * y_zz
    elif nonlinearity == 'none':
        cubic = np.zeros_like(zeta)
    else:
        raise ValueError(f'unknown nonlinearity {nonlinearity!r}')
    residual = (
        rho * known_acceleration
        + rho * gravity * y_z / length
        - tension * y_zz / length**2
        - cubic
    )
    return -(basis * weights) @ residual / rho
