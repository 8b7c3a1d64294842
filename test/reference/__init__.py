"""Independent references for the rope model, written from the PDE (not from sine modes).

- ``bessel``: exact natural frequencies of the fixed-fixed string under its own weight plus a
  car (Bessel J0, Y0), and a finite-difference eigenproblem that cross-checks them.
- ``moving_string``: a Chebyshev collocation solver of the linear moving-string equation
  (Eq. 15 with the cubic term dropped) on the moving domain 0 < x < l(t).
- ``projection``: the Galerkin accelerations obtained by projecting the pointwise PDE residual
  (nonlinear terms included) by quadrature: checks the model's matrices term by term.
"""

from __future__ import annotations

from .bessel import bessel_frequencies, bessel_mode_shape, finite_difference_frequencies
from .moving_string import MovingStringResult, semi_discrete_operator, solve_moving_string
from .projection import projected_accelerations

__all__ = [
    'MovingStringResult',
    'bessel_frequencies',
    'bessel_mode_shape',
    'finite_difference_frequencies',
    'projected_accelerations',
    'semi_discrete_operator',
    'solve_moving_string',
]
