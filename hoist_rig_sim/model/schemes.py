"""The rope model's Runge-Kutta schemes, and its constants as the compiled kernels take them."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.model import _tableaux

__all__ = ['SCHEMES', 'CompiledConstants', 'Integrator', 'Scheme']

FloatArray = NDArray[np.float64]
Integrator = Literal['dop853', 'rk4']


@dataclass(frozen=True)
class Scheme:
    """An explicit Runge-Kutta scheme and its sub-step rule (bounds on omega h)."""

    tableau: FloatArray
    stability_limit: float  # |lambda h| on the imaginary axis
    stability: float  # omega_n h
    accuracy: float  # omega_1 h
    accuracy_high: float  # omega_n h


# Phase error per radian at these bounds, highest mode: DOP853 1.3e-5 (omega h = 2), RK4 3.2e-5
# (0.25); first mode: DOP853 6e-8 (1.0), RK4 3.4e-7 (0.08).
SCHEMES = {
    'dop853': Scheme(_tableaux.DOP853, 5.96, 4.0, 1.0, 2.0),
    'rk4': Scheme(_tableaux.RK4, 2.0 * math.sqrt(2.0), 2.0, 0.08, 0.25),
}


@dataclass(frozen=True)
class CompiledConstants:
    """The rope model's arrays exactly as its compiled kernels take them (for other kernels).

    A kernel that steps the rope inside its own compiled loop (the rig's) packs these; the
    arrays are the model's own, not copies: never write to them.

    Attributes:
        tableau: the Runge-Kutta tableau (rows: c, then A, then b), stages columns.
        mats: the transposes of the modal matrices A, Bq, Kp (3, n, n).
        vecs: i pi, and the modal vectors b and c (3, n).
        phi: the mode shapes at the quadrature points (Nq, n).
        dphi: their slopes (Nq, n).
        consts: rho, m_car, g, EA and the nonlinearity's code.
        d: the modal vector d of the energy's cross term (n,).
        stability: bound on omega_n h.
        accuracy: bound on omega_1 h.
        accuracy_high: bound on omega_n h for the highest mode's phase.
        max_substep: upper bound on the sub-step (s), or None.
    """

    tableau: FloatArray
    mats: FloatArray
    vecs: FloatArray
    phi: FloatArray
    dphi: FloatArray
    consts: FloatArray
    d: FloatArray
    stability: float
    accuracy: float
    accuracy_high: float
    max_substep: float | None

    @property
    def stages(self) -> int:
        """Stages of the Runge-Kutta scheme."""
        return int(self.tableau.shape[1])

    def min_substeps(self, dt: float) -> int:
        """The fewest sub-steps of a step of dt (s): 1, or what max_substep asks."""
        if self.max_substep is None:
            return 1
        return math.ceil(dt / self.max_substep - 1e-9)
