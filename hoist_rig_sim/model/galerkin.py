"""Galerkin model of the hoisting rope with time-varying length (Eq. 15-29, derived anew).

The transverse displacement is y(x, t) = w + h with h = e(t) (1 - x/l) (Eq. 19, 25) and
w = sum_i phi_i(x / l) q_i(t), phi_i(z) = sqrt(2) sin(i pi z) (Eq. 26-27). Projecting Eq. 15 on
phi_j over z in [0, 1] gives (docs/model.md has the derivation and the differences from the
printed Eq. 30)::

    rho q'' + C q' + K q + S(q) = F
    C = 2 rho (v/l) A
    K = rho (a/l) A - rho (v/l)^2 Bq + (rho g / l) Kp + (m g / l^2) diag((i pi)^2)
    F = -rho [e'' - (2v/l) e' - (a/l) e + (2 v^2/l^2) e] b + (rho g / l) e c

with A_ji = int (1-z) phi_i' phi_j, Bq_ji = int (1-z)^2 phi_i' phi_j',
Kp_ji = int (1-z) phi_i' phi_j', b_j = int (1-z) phi_j, c_j = int phi_j, all in closed form. The
nonlinear S is, for 'paper', -(3 EA / 2 l^4) int Y_z^2 W_zz phi_j with Y_z = W_z - e (it holds the
e- and e^2-terms of Eq. 20), evaluated exactly on a midpoint grid of 2n + 1 points; for
'kirchhoff' (EA / 2 l^4) (int Y_z^2 dz) (j pi)^2 q_j; for 'none' zero.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoist_rig_sim.errors import ModelDivergenceError, ParameterError
from hoist_rig_sim.model import _compiled
from hoist_rig_sim.model.checks import require_positive, require_real
from hoist_rig_sim.model.excitation import ExcitationSample
from hoist_rig_sim.model.modal_integrals import modal_integrals
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import MotionSample
from hoist_rig_sim.model.schemes import SCHEMES, CompiledConstants, Integrator

__all__ = [
    'RopeInputs',
    'RopeModel',
    'RopeState',
]

FloatArray = NDArray[np.float64]

_INPUT_FIELDS = (
    'length',
    'speed',
    'acceleration',
    'jerk',
    'excitation',
    'excitation_velocity',
    'excitation_acceleration',
)


@dataclass(frozen=True, kw_only=True)
class RopeInputs:
    """Prescribed inputs of the rope at one instant, SI.

    Attributes:
        length: rope length l (m), > 0.
        speed: v = dl/dt (m/s), positive lowering.
        acceleration: a = dv/dt (m/s^2).
        jerk: da/dt (m/s^3); carried for completeness, the model does not use it.
        excitation: top displacement e (m).
        excitation_velocity: de/dt (m/s).
        excitation_acceleration: d^2e/dt^2 (m/s^2).
    """

    length: float
    speed: float = 0.0
    acceleration: float = 0.0
    jerk: float = 0.0
    excitation: float = 0.0
    excitation_velocity: float = 0.0
    excitation_acceleration: float = 0.0

    def __post_init__(self) -> None:
        for name in _INPUT_FIELDS:
            object.__setattr__(self, name, require_real(f'inputs.{name}', getattr(self, name)))
        require_positive('inputs.length', self.length)

    @classmethod
    def from_samples(cls, motion: MotionSample, exc: ExcitationSample) -> RopeInputs:
        """Combine a motion sample and an excitation sample of the same instant."""
        return cls(
            length=motion.length,
            speed=motion.speed,
            acceleration=motion.acceleration,
            jerk=motion.jerk,
            excitation=exc.displacement,
            excitation_velocity=exc.velocity,
            excitation_acceleration=exc.acceleration,
        )

    def as_row(self) -> FloatArray:
        """Return [l, v, a, e, e', e''] as the kernels take it."""
        return np.array(
            [
                self.length,
                self.speed,
                self.acceleration,
                self.excitation,
                self.excitation_velocity,
                self.excitation_acceleration,
            ]
        )


@dataclass(frozen=True)
class RopeState:
    """Generalised coordinates of Eq. 26 and their rates.

    Attributes:
        q: amplitudes q_i of phi_i = sqrt(2) sin(i pi x / l) (m), read-only.
        q_dot: dq_i/dt (m/s), read-only.
    """

    q: FloatArray
    q_dot: FloatArray

    def __post_init__(self) -> None:
        for name in ('q', 'q_dot'):
            array = np.array(getattr(self, name), dtype=float)
            if array.ndim != 1 or array.size < 1:
                raise ParameterError(f'state.{name}', f'state.{name} must be a non-empty vector')
            if not np.all(np.isfinite(array)):
                raise ParameterError(f'state.{name}', f'state.{name} must be finite')
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if self.q.shape != self.q_dot.shape:
            raise ParameterError(
                'state.q_dot',
                f'state.q_dot has shape {self.q_dot.shape}, state.q has {self.q.shape}',
            )

    @classmethod
    def _adopt(cls, q: FloatArray, q_dot: FloatArray) -> RopeState:
        """Wrap fresh, finite arrays of the stepper without copying or checking them again."""
        state = object.__new__(cls)
        for name, array in (('q', q), ('q_dot', q_dot)):
            array.setflags(write=False)
            object.__setattr__(state, name, array)
        return state


class RopeModel:
    """The Galerkin rope model: accelerations, a real-time stepper and outputs of a state.

    The stepper is an explicit Runge-Kutta scheme (default: the 12-stage, eighth-order DOP853
    tableau at fixed steps; or the classical RK4) with sub-steps chosen per step from the fastest
    wave: the highest mode has omega_n ~ n pi (c + |v|) / l, where c^2 = T / rho includes the
    dynamic tension of the nonlinearity. A sub-step h satisfies omega_n h <= stability_factor
    (below the scheme's limit on the imaginary axis: 5.96 for DOP853, 2.83 for RK4),
    omega_n h <= high_mode_accuracy_factor (phase accuracy of the highest mode, which every jump
    of a(t) excites) and omega_1 h <= accuracy_factor (the fundamental, which carries the energy).
    """

    def __init__(
        self,
        params: RigParameters,
        *,
        integrator: Integrator = 'dop853',
        stability_factor: float | None = None,
        accuracy_factor: float | None = None,
        high_mode_accuracy_factor: float | None = None,
        max_substep: float | None = None,
    ) -> None:
        """Precompute every modal integral.

        Args:
            params: rig parameters (model.modes and model.nonlinearity select the model).
            integrator: 'dop853' or 'rk4'.
            stability_factor: bound on omega_n h, below the scheme's stability limit
                (default 4.0 for DOP853, 2.0 for RK4).
            accuracy_factor: bound on omega_1 h (default 1.0 for DOP853, 0.08 for RK4).
            high_mode_accuracy_factor: bound on omega_n h for the phase accuracy of the highest
                mode (default 2.0 for DOP853, 0.25 for RK4).
            max_substep: optional upper bound on the sub-step (s).
        """
        if not isinstance(params, RigParameters):
            raise ParameterError('params', f'params must be RigParameters, got {type(params)}')
        if integrator not in SCHEMES:
            raise ParameterError(
                'integrator', f"integrator must be 'dop853' or 'rk4', got {integrator!r}"
            )
        scheme = SCHEMES[integrator]
        self.integrator = integrator
        self._tableau = np.ascontiguousarray(scheme.tableau)
        stability = require_positive(
            'stability_factor', scheme.stability if stability_factor is None else stability_factor
        )
        if stability >= scheme.stability_limit:
            raise ParameterError(
                'stability_factor',
                f'stability_factor must be < {scheme.stability_limit:.3g} for {integrator}, '
                f'got {stability!r}',
            )
        self._stability = stability
        self._accuracy = require_positive(
            'accuracy_factor', scheme.accuracy if accuracy_factor is None else accuracy_factor
        )
        self._accuracy_high = require_positive(
            'high_mode_accuracy_factor',
            scheme.accuracy_high
            if high_mode_accuracy_factor is None
            else high_mode_accuracy_factor,
        )
        self._max_substep = (
            None if max_substep is None else require_positive('max_substep', max_substep)
        )
        self.params = params
        self.modes = params.model.modes
        self.nonlinearity = params.model.nonlinearity
        n = self.modes
        integrals = modal_integrals(n)
        self._integrals = integrals
        self._ipi = np.pi * np.arange(1, n + 1, dtype=float)
        # transposed: the kernels add them column by column (see _kernels)
        self._mats = np.ascontiguousarray(
            np.stack([integrals['A'].T, integrals['Bq'].T, integrals['Kp'].T])
        )
        self._vecs = np.ascontiguousarray(np.stack([self._ipi, integrals['b'], integrals['c']]))
        # midpoint rule: exact for cos(k pi z), 0 < k < 2 Nq; cubic and quartic terms have k <= 4n
        self.quadrature_points = 2 * n + 1
        zeta = (np.arange(self.quadrature_points) + 0.5) / self.quadrature_points
        self._zeta = zeta
        self._phi = np.ascontiguousarray(math.sqrt(2.0) * np.sin(np.outer(zeta, self._ipi)))
        self._dphi = np.ascontiguousarray(
            math.sqrt(2.0) * self._ipi * np.cos(np.outer(zeta, self._ipi))
        )
        rope = params.rope
        self._rho = rope.linear_density
        self._mass = params.car.mass
        self._g = params.gravity
        self._ea = rope.axial_stiffness
        self._consts = np.array(
            [
                self._rho,
                self._mass,
                self._g,
                self._ea,
                float(_compiled.NONLINEARITY_CODES[self.nonlinearity]),
            ]
        )
        self._grid = np.empty(self.quadrature_points + n)
        self._work = np.empty((2 * self._tableau.shape[1] + 2, n))

    # ------------------------------------------------------------------ states and stepping
    def initial_state(self, *, length: float, amplitude: float = 0.0) -> RopeState:
        """The rope at rest in its first mode shape y(x, 0) = amplitude sin(pi x / length).

        Args:
            length: rope length (m), within the travel limits.
            amplitude: A0 (m).
        """
        self.params.travel.check_length(length, name='length')
        q = np.zeros(self.modes)
        q[0] = require_real('amplitude', amplitude) / math.sqrt(2.0)
        return RopeState(q, np.zeros(self.modes))

    def substeps(self, state: RopeState, dt: float, start: RopeInputs, end: RopeInputs) -> int:
        """Number of Runge-Kutta sub-steps `step` uses for this step."""
        dt = self._check_step_arguments(state, dt, start, end)
        return self._count(state.q, state.q_dot, dt, start.as_row(), end.as_row())

    def step(self, state: RopeState, dt: float, start: RopeInputs, end: RopeInputs) -> RopeState:
        """Advance the state over one step of the real-time stepper.

        Args:
            state: state at the start of the step.
            dt: step (s), > 0.
            start: inputs at the start of the step.
            end: inputs at the end of the step; inside the step l(t) and e(t) follow quintic
                Hermite interpolants of the values and two derivatives at both ends. Any positive
                length is accepted: keeping the car within its travel is the drive's business.

        Returns:
            The state at the end of the step.

        Raises:
            ParameterError: dt <= 0, non-finite dt, or a state of the wrong size.
            ModelDivergenceError: the new state is not finite or its energy ran away (mean-square
                slope above 1); the given state stays valid.
        """
        dt = self._check_step_arguments(state, dt, start, end)
        row0, row1 = start.as_row(), end.as_row()
        q = np.array(state.q)
        qd = np.array(state.q_dot)
        count = self._count(q, qd, dt, row0, row1)
        _compiled.jit().advance(
            q, qd, dt, count, row0, row1, self._mats, self._vecs, self._phi, self._dphi,
            self._consts, self._tableau, self._work, self._grid, self._work[0], False,
        )  # fmt: skip
        if _compiled.jit().diverged(q, qd, end.length, end.excitation, self._vecs):
            raise ModelDivergenceError(
                f'rope model diverged in a step of {dt} s ending at length {end.length} m '
                f'({count} sub-steps): non-finite state or runaway energy'
            )
        return RopeState._adopt(q, qd)

    def _count(
        self, q: FloatArray, qd: FloatArray, dt: float, row0: FloatArray, row1: FloatArray
    ) -> int:
        count = _compiled.jit().substeps(
            q, qd, row0, row1, dt, self._vecs, self._dphi, self._consts, *self._factors
        )
        return max(int(count), self._min_count(dt))

    @property
    def _factors(self) -> tuple[float, float, float]:
        return self._stability, self._accuracy, self._accuracy_high

    def _min_count(self, dt: float) -> int:
        return self.compiled_constants.min_substeps(dt)

    @property
    def compiled_constants(self) -> CompiledConstants:
        """The arrays and bounds the compiled kernels take (see CompiledConstants)."""
        return CompiledConstants(
            self._tableau, self._mats, self._vecs, self._phi, self._dphi, self._consts,
            np.ascontiguousarray(self._integrals['d']), *self._factors, self._max_substep,
        )  # fmt: skip

    def run_rows(
        self, q0: FloatArray, qd0: FloatArray, dt: float, rows: FloatArray
    ) -> tuple[int, FloatArray, FloatArray, FloatArray]:
        """Run the stepper over the input rows spaced dt (s) in one compiled loop.

        Returns (status, q, q', q'') with status -1, or the index of the first diverged row.
        """
        count, n = rows.shape[0], self.modes
        q_out = np.empty((count, n))
        qd_out = np.empty((count, n))
        qdd_out = np.empty((count, n))
        status = _compiled.run(
            np.array(q0, dtype=float), np.array(qd0, dtype=float), dt,
            np.ascontiguousarray(rows, dtype=float), self._mats, self._vecs, self._phi,
            self._dphi, self._consts, *self._factors, self._min_count(dt), self._tableau, q_out,
            qd_out, qdd_out,
        )  # fmt: skip
        return int(status), q_out, qd_out, qdd_out

    def _check_step_arguments(
        self, state: RopeState, dt: float, start: RopeInputs, end: RopeInputs
    ) -> float:
        value = require_positive('dt', dt)
        self._check_state(state)
        for name, inputs in (('start', start), ('end', end)):
            if not isinstance(inputs, RopeInputs):
                raise ParameterError(name, f'{name} must be RopeInputs, got {type(inputs)}')
        return value

    def _check_state(self, state: RopeState) -> None:
        if not isinstance(state, RopeState):
            raise ParameterError('state', f'state must be RopeState, got {type(state)}')
        if state.q.shape != (self.modes,):
            raise ParameterError(
                'state.q',
                f'state.q must have {self.modes} entries (model.modes), got {state.q.size}',
            )

    # ------------------------------------------------------------------ dynamics and outputs
    def accelerations(self, state: RopeState, inputs: RopeInputs) -> FloatArray:
        """Generalised accelerations q'' (m/s^2) of Eq. 29 at the state and inputs."""
        self._check_state(state)
        return self.accelerations_of(state.q, state.q_dot, inputs.as_row())

    def accelerations_of(self, q: FloatArray, qd: FloatArray, row: FloatArray) -> FloatArray:
        """Q'' (m/s^2) of Eq. 29 at q, q' (n,) and one input row (RopeInputs.as_row), unchecked."""
        out = np.empty(self.modes)
        _compiled.jit().rhs(
            np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qd, dtype=float),
            row[0], row[1], row[2], row[3], row[4], row[5], self._mats, self._vecs,
            self._phi, self._dphi, self._consts, self._grid, out,
        )  # fmt: skip
        return out

    def displacement(
        self, state: RopeState, inputs: RopeInputs, x: ArrayLike
    ) -> float | FloatArray:
        """Transverse displacement y(x, t) = w + e (1 - x/l) (m) at x (m) from the top."""
        self._check_state(state)
        zeta = self._zeta_of(x, inputs.length)
        y = self.basis(zeta) @ state.q + inputs.excitation * (1.0 - zeta)
        return _scalar_or_array(y, x)

    def material_acceleration(
        self, state: RopeState, inputs: RopeInputs, x: ArrayLike
    ) -> float | FloatArray:
        """Transverse acceleration of the rope point at x (m): y_tt + 2 v y_xt + a y_x + v^2 y_xx.

        In z = x/l it reads Y_tt + 2 beta Y_zt + beta^2 Y_zz + gamma Y_z with
        beta = (v/l)(1 - z), gamma = (1 - z)(a/l - 2 v^2/l^2), from the Galerkin state
        (q, q', q'' of `accelerations`) and the h part (m/s^2).
        """
        self._check_state(state)
        row = inputs.as_row()
        qdd = self.accelerations_of(state.q, state.q_dot, row)
        if isinstance(x, float | int) and 0.0 <= x <= inputs.length:  # the per-tick fast path
            return float(
                _compiled.jit().material_acceleration(
                    state.q, state.q_dot, qdd, row, x / inputs.length
                )
            )
        zeta = np.atleast_1d(self._zeta_of(x, inputs.length))
        values = self.material_accelerations(
            state.q[np.newaxis], state.q_dot[np.newaxis], qdd[np.newaxis], row[np.newaxis], zeta
        )
        return _scalar_or_array(values.reshape(np.shape(x)), x)

    def top_tension_change(self, state: RopeState, inputs: RopeInputs) -> float:
        """Dynamic tension change at the top x = 0 (N).

        'paper': EA/2 y_x(0)^2, the local strain term of Eq. 15; 'kirchhoff': the averaged
        (EA / 2l) int_0^l y_x^2 dx; 'none': the same strain-based EA/2 y_x(0)^2 as 'paper'
        (the linear model has no tension change of its own; this reports the strain it implies).
        """
        self._check_state(state)
        return float(self.top_tensions(state.q[np.newaxis], inputs.as_row()[np.newaxis])[0])

    def energy(self, state: RopeState, inputs: RopeInputs) -> float:
        """Transverse vibration energy of Eq. 17 (J); the car term is zero on rigid rails.

        E = rho/2 int (y_t + v y_x)^2 dx + 1/2 int P y_x^2 dx + the quartic term:
        EA/8 int y_x^4 dx for 'paper', (EA / 8l) (int y_x^2 dx)^2 for 'kirchhoff', none for
        'none' (its conserved energy is the quadratic one).
        """
        self._check_state(state)
        return float(
            self.energies(
                state.q[np.newaxis], state.q_dot[np.newaxis], inputs.as_row()[np.newaxis]
            )[0]
        )

    def natural_frequencies(self, length: float) -> FloatArray:
        """Linear natural frequencies at rest at the rope length (m), ascending (Hz).

        The generalised eigenproblem K0 u = omega^2 M u of the v = 0 stiffness
        K0 = (m g / l^2) diag((i pi)^2) + (rho g / l) Kp and M = rho I.
        """
        from scipy.linalg import eigh  # here: importing scipy costs `offline` ~0.15 s

        ell = self.params.travel.check_length(length, name='length')
        stiffness = (self._mass * self._g / ell**2) * np.diag(self._ipi**2) + (
            self._rho * self._g / ell
        ) * self._integrals['Kp']
        omega_sq = eigh(stiffness, self._rho * np.eye(self.modes), eigvals_only=True)
        return np.sqrt(omega_sq) / (2.0 * np.pi)

    def sensor_position(self, length: float) -> float:
        """Position x_s = l - sensor.distance_above_car of the accelerometer (m from the top)."""
        return float(length) - self.params.sensor.distance_above_car

    # ------------------------------------------------------------------ vectorised outputs
    # Many samples at once, from arrays: q, q', q'' (N, n) and input rows (N, 6) as
    # RopeInputs.as_row lays them out; not checked (the simulation's own arrays).
    def basis(self, zeta: FloatArray) -> FloatArray:
        """The mode shapes sqrt(2) sin(i pi z) at each z = x / l: shape zeta.shape + (n,)."""
        return math.sqrt(2.0) * np.sin(np.multiply.outer(zeta, self._ipi))

    def _basis_slope(self, zeta: FloatArray) -> FloatArray:
        return math.sqrt(2.0) * self._ipi * np.cos(np.multiply.outer(zeta, self._ipi))

    @staticmethod
    def _zeta_of(x: ArrayLike, length: float) -> FloatArray:
        xs = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(xs)):
            raise ParameterError('x', 'x must be finite')
        if np.any(xs < 0.0) or np.any(xs > length):
            raise ParameterError('x', f'x must lie on the rope, within [0, {length}] m')
        return xs / length

    def material_accelerations(
        self, q: FloatArray, qd: FloatArray, qdd: FloatArray, rows: FloatArray, zeta: FloatArray
    ) -> FloatArray:
        """Material acceleration (m/s^2) per sample k at z[k] from q, q', q'' (N, n).

        Rows of q, q', q'' and inputs broadcast against z: one state may be evaluated at many z.
        """
        ell, v, a, e, ed, edd = rows.T
        phi = self.basis(zeta)
        dphi = self._basis_slope(zeta)
        one_minus = 1.0 - zeta
        beta = v / ell * one_minus
        gamma = one_minus * (a / ell - 2.0 * v**2 / ell**2)
        y_tt = np.sum(phi * qdd, axis=-1) + edd * one_minus
        y_zt = np.sum(dphi * qd, axis=-1) - ed
        y_zz = -np.sum(phi * (self._ipi**2 * q), axis=-1)
        y_z = np.sum(dphi * q, axis=-1) - e
        return y_tt + 2.0 * beta * y_zt + beta**2 * y_zz + gamma * y_z

    def top_tensions(self, q: FloatArray, rows: FloatArray) -> FloatArray:
        """Change of the top tension (N) by the vibration per sample, from q (N, n) and rows."""
        ell, e = rows[:, 0], rows[:, 3]
        if self.nonlinearity == 'kirchhoff':
            integral = (q**2) @ self._ipi**2 + e**2
            return self._ea * integral / (2.0 * ell**2)
        slope_top = (q @ (math.sqrt(2.0) * self._ipi) - e) / ell
        return 0.5 * self._ea * slope_top**2

    def energies(self, q: FloatArray, qd: FloatArray, rows: FloatArray) -> FloatArray:
        """Energy of Eq. 17 (J) per sample, from closed-form quadratic forms."""
        ell, v, _, e, ed, _ = rows.T
        ints = self._integrals
        speed_ratio = v / ell
        r = ed - speed_ratio * e  # h_t + v h_x divided by (1 - z)
        a_q = q @ ints['A'].T
        square_velocity = (
            np.einsum('ki,ki->k', qd, qd)
            + 2.0 * speed_ratio * np.einsum('ki,ki->k', qd, a_q)
            + speed_ratio**2 * np.einsum('ki,ki->k', q, q @ ints['Bq'].T)
            + 2.0 * r * (qd @ ints['b'])
            + 2.0 * r * speed_ratio * (q @ ints['d'])
            + r**2 / 3.0
        )
        kinetic = 0.5 * self._rho * ell * square_velocity
        slope_sq = (q**2) @ self._ipi**2 + e**2  # int Y_z^2 dz
        slope_sq_weighted = (
            np.einsum('ki,ki->k', q, q @ ints['Kp'].T) - 2.0 * e * (q @ ints['c']) + e**2 / 2.0
        )  # int (1 - z) Y_z^2 dz
        potential = (
            self._mass * self._g * slope_sq + self._rho * self._g * ell * slope_sq_weighted
        ) / (2.0 * ell)
        if self.nonlinearity == 'paper':
            y_z = q @ self._dphi.T - e[:, np.newaxis]
            quartic = self._ea / (8.0 * ell**3) * np.mean(y_z**4, axis=1)
        elif self.nonlinearity == 'kirchhoff':
            quartic = self._ea * slope_sq**2 / (8.0 * ell**3)
        else:
            quartic = np.zeros_like(ell)
        return kinetic + potential + quartic

    def outputs_of_rows(
        self, q: FloatArray, qd: FloatArray, qdd: FloatArray, rows: FloatArray
    ) -> dict[str, FloatArray]:
        """Sensor displacement, sensor acceleration, energy, top tension for N samples."""
        length = rows[:, 0]
        zeta = 1.0 - self.params.sensor.distance_above_car / length
        y_sensor = np.einsum('ki,ki->k', self.basis(zeta), q) + rows[:, 3] * (1.0 - zeta)
        return {
            'y_sensor': y_sensor,
            'accel_sensor': self.material_accelerations(q, qd, qdd, rows, zeta),
            'energy': self.energies(q, qd, rows),
            'tension': self.top_tensions(q, rows),
        }


def _scalar_or_array(values: FloatArray, x: ArrayLike) -> float | FloatArray:
    if np.ndim(x) == 0:
        return float(np.asarray(values).reshape(-1)[0])
    return np.asarray(values)
