"""In-place stepping of a RopeModel and its sensor output, for the 1 kHz sample loop.

`RopeModel.step` validates its arguments and builds new frozen `RopeInputs` / `RopeState`
objects on every call; with n = 4 that is about 20 us of Python around 3 us of compiled RK4,
and `RopeModel.material_acceleration` costs about 50 us (general vectorised code for any x).
The rig calls both once per sample, so it keeps q and q' in its own arrays and calls the model's
compiled kernels with the model's own packed constants, exactly as `RopeModel.step` does: the
arithmetic is the same and the results are identical to the last bit (test_rig_simulation.py
checks this against `RopeModel.step` and `RopeModel.material_acceleration`, so a change of the
model's internals fails a test instead of drifting silently).

This module is the single place that reaches into RopeModel's private members (`_count`,
`_mats`, `_vecs`, `_phi`, `_dphi`, `_consts`, `_work`, `_grid`), the same ones
`RopeModel.step` and `simulate` pass to the kernels.
"""

from __future__ import annotations

import math

from numba import njit
import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.model import _kernels
from hoist_rig_sim.model.errors import ModelDivergenceError
from hoist_rig_sim.model.galerkin import RopeModel, RopeState

FloatArray = NDArray[np.float64]

_SQRT2 = math.sqrt(2.0)


@njit(cache=True)
def _sensor_outputs(
    q: FloatArray, qd: FloatArray, qdd: FloatArray, row: FloatArray, zeta: float
) -> tuple[float, float, float]:
    """Material acceleration, displacement and slope of the rope at z = zeta.

    The formula of `RopeModel.material_acceleration` at one point:
    Y_tt + 2 beta Y_zt + beta^2 Y_zz + gamma Y_z with beta = (v/l)(1 - z) and
    gamma = (1 - z)(a/l - 2 v^2/l^2), for y = sum phi_i q_i + e (1 - z).

    Returns:
        (transverse acceleration m/s^2, displacement y m, slope y_x 1).
    """
    length = row[0]
    speed = row[1]
    accel = row[2]
    e = row[3]
    e_dot = row[4]
    e_ddot = row[5]
    one_minus = 1.0 - zeta
    y_tt = e_ddot * one_minus
    y_zt = -e_dot
    y_zz = 0.0
    y_z = -e
    y = e * one_minus
    for i in range(q.shape[0]):
        k = (i + 1) * math.pi
        phi = _SQRT2 * math.sin(k * zeta)
        dphi = _SQRT2 * k * math.cos(k * zeta)
        y_tt += phi * qdd[i]
        y_zt += dphi * qd[i]
        y_zz -= phi * k * k * q[i]
        y_z += dphi * q[i]
        y += phi * q[i]
    beta = speed / length * one_minus
    gamma = one_minus * (accel / length - 2.0 * speed * speed / (length * length))
    acceleration = y_tt + 2.0 * beta * y_zt + beta * beta * y_zz + gamma * y_z
    return acceleration, y, y_z / length


class RopeStepper:
    """The rope state of a RopeModel, advanced in place sample after sample.

    Inputs are rows [l, v, a, e, e', e''] (m, m/s, m/s^2, m, m/s, m/s^2), as `RopeInputs.as_row`.
    """

    def __init__(self, model: RopeModel, state: RopeState) -> None:
        """Take the model and the state to start from (copied)."""
        self.model = model
        n = model.modes
        self._q = np.empty(n)
        self._qd = np.empty(n)
        self._q_next = np.empty(n)
        self._qd_next = np.empty(n)
        self._qdd = np.empty(n)
        self._args = (
            model._mats,
            model._vecs,
            model._phi,
            model._dphi,
            model._consts,
        )
        self._work = model._work
        self._grid = model._grid
        self.set_state(state)

    @property
    def q(self) -> FloatArray:
        """Current q (m); a live view, do not modify."""
        return self._q

    @property
    def q_dot(self) -> FloatArray:
        """Current q' (m/s); a live view, do not modify."""
        return self._qd

    def set_state(self, state: RopeState) -> None:
        """Replace the current state by a copy of `state`."""
        self._q[:] = state.q
        self._qd[:] = state.q_dot

    def state(self) -> RopeState:
        """A frozen copy of the current state."""
        return RopeState(self._q.copy(), self._qd.copy())

    def advance(self, dt: float, start: FloatArray, end: FloatArray) -> int:
        """Advance the state over dt (s) with inputs `start` and `end` at its ends.

        Returns:
            The number of RK4 sub-steps taken.

        Raises:
            ModelDivergenceError: the new state is not finite or its energy ran away; the
                current state is left at the start of the step.
        """
        q, qd = self._q_next, self._qd_next
        q[:] = self._q
        qd[:] = self._qd
        count = self.model._count(q, dt, start, end)
        mats, vecs, phi, dphi, consts = self._args
        _kernels.advance(
            q, qd, dt, count, start, end, mats, vecs, phi, dphi, consts, self._work, self._grid
        )
        if _kernels.diverged(q, qd, end[0], end[3], vecs):
            raise ModelDivergenceError(
                f'rope model diverged in a step of {dt} s ending at length {end[0]} m '
                f'({count} sub-steps): non-finite state or runaway energy'
            )
        self._q, self._q_next = q, self._q
        self._qd, self._qd_next = qd, self._qd
        return count

    def sensor(self, row: FloatArray, zeta: float) -> tuple[float, float, float]:
        """Material acceleration (m/s^2), displacement (m) and slope at z = zeta, inputs `row`.

        q'' comes from the model's right-hand side at the current state and `row`.
        """
        mats, vecs, phi, dphi, consts = self._args
        q, qd, qdd = self._q, self._qd, self._qdd
        _kernels.rhs(
            q, qd, row[0], row[1], row[2], row[3], row[4], row[5],
            mats, vecs, phi, dphi, consts, self._grid, qdd,
        )  # fmt: skip
        return _sensor_outputs(q, qd, qdd, row, zeta)
