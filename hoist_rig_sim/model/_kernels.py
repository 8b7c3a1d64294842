"""Compiled kernels of the Galerkin rope model (numba, cached on disk).

Private: `galerkin.RopeModel` validates its arguments and calls these. Every array is float64
and C-contiguous; the model's constants travel in a few packed arrays:

- ``mats`` (3, n, n): the transposes of A[j, i] = int (1-z) phi_i' phi_j,
  Bq[j, i] = int (1-z)^2 phi_i' phi_j' and Kp[j, i] = int (1-z) phi_i' phi_j' over z in [0, 1]
  (row i of each is column i: `rhs` adds q_i times it to the whole vector, no dot products);
- ``vecs`` (2, n): i pi, b_j = int (1-z) phi_j; c_j = int phi_j is ``vecs[2]`` (3, n);
- ``phi``, ``dphi`` (Nq, n): phi_i and phi_i' on the midpoint grid z_m = (m + 1/2) / Nq,
  Nq = 2n + 1; ``grid`` is work space of Nq + n entries;
- ``consts`` (5,): rho (kg/m), car mass (kg), g (m/s^2), EA (N), nonlinearity code.

Inputs of a step are rows [l, v, a, e, e', e''] (m, m/s, m/s^2, m, m/s, m/s^2).
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit
import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim import kernel_cache  # noqa: F401 (before the decorators: keys the cache)
from hoist_rig_sim.model._compiled import NONLINEARITY_CODES

Array = NDArray[np.float64]

_PAPER = NONLINEARITY_CODES['paper']
_KIRCHHOFF = NONLINEARITY_CODES['kirchhoff']

_SQRT2 = math.sqrt(2.0)

# Let LLVM reorder the sums of the dot products (SIMD); no assumptions about NaN or inf, so the
# divergence checks stay valid. The stepper's kernels divide as numpy does (no ZeroDivisionError
# branch: a zero length gives inf, which the divergence check catches).
_FAST = {'reassoc', 'contract'}
# The right-hand side keeps its sums in the order written (fused multiply-adds only): the
# batched kernel (_batch_kernels) does every case's arithmetic in that same order with the
# cases as SIMD lanes, and so gives the bits of this single-case path.
_ORDERED: set[str] = set()

# No reference counting (numba's NRT) in kernels that allocate nothing: they only borrow their
# arguments and make views of them, and with NRT every view and every array argument costs an
# atomic increment and decrement (a call each), some 60-80 ns per `rhs` call against 40 ns of
# arithmetic at n = 4. Such a kernel must never return an array to a caller with NRT (it would
# be released early); `run`, which allocates its work space, keeps NRT.
_BORROWING: dict[str, Any] = {'_nrt': False}


@njit(cache=True, fastmath=_ORDERED, error_model='numpy', **_BORROWING)
def rhs(
    q: Array,
    qd: Array,
    length: float,
    speed: float,
    accel: float,
    e: float,
    e_dot: float,
    e_ddot: float,
    mats: Array,
    vecs: Array,
    phi: Array,
    dphi: Array,
    consts: Array,
    grid: Array,
    out: Array,
) -> None:
    """Generalised accelerations q'' (m/s^2) of Eq. 29 with the derived M, C, K, S, F.

    rho q'' = F - C q' - K q - S(q): everything below is divided by rho.
    """
    n = q.shape[0]
    rho = consts[0]
    mass = consts[1]
    g = consts[2]
    ea = consts[3]
    code = int(consts[4])
    inv_l = 1.0 / length
    c_gyro = 2.0 * speed * inv_l  # C = 2 rho (v/l) A
    c_acc = accel * inv_l  # rho (a/l) A
    c_conv = -speed * speed * inv_l * inv_l  # -rho (v/l)^2 Bq
    c_grav = g * inv_l  # rho (g/l) Kp
    c_car = mass * g * inv_l * inv_l / rho  # (m g / l^2) diag (i pi)^2
    bracket = e_ddot - c_gyro * e_dot - c_acc * e - 2.0 * c_conv * e  # D^2 h / (1 - z)
    a_t = mats[0]
    b_t = mats[1]
    k_t = mats[2]
    ipi = vecs[0]
    b_vec = vecs[1]
    c_vec = vecs[2]
    for j in range(n):
        out[j] = -bracket * b_vec[j] + c_grav * e * c_vec[j] - c_car * ipi[j] * ipi[j] * q[j]
    # minus the stiffness column by column: A (c_gyro q' + c_acc q) + c_conv Bq q + c_grav Kp q
    for i in range(n):
        gyro_acc = c_gyro * qd[i] + c_acc * q[i]
        conv = c_conv * q[i]
        grav = c_grav * q[i]
        for j in range(n):
            out[j] -= a_t[i, j] * gyro_acc + b_t[i, j] * conv + k_t[i, j] * grav
    if code == _PAPER:
        coef = 1.5 * ea * inv_l**4 / (rho * phi.shape[0])
        _add_local_cubic(q, e, coef, ipi, phi, dphi, grid, out)
    elif code == _KIRCHHOFF:
        # S_j = (EA / 2 l^4) (int Y_z^2 dz) (j pi)^2 q_j
        integral = e * e
        for i in range(n):
            integral += ipi[i] * ipi[i] * q[i] * q[i]
        coef = 0.5 * ea * inv_l**4 * integral / rho
        for j in range(n):
            out[j] -= coef * ipi[j] * ipi[j] * q[j]


@njit(cache=True, fastmath=_ORDERED, error_model='numpy', **_BORROWING)
def _add_local_cubic(
    q: Array, e: float, coef: float, ipi: Array, phi: Array, dphi: Array, grid: Array, out: Array
) -> None:
    """out_j += coef sum_m Y_z(z_m)^2 W_zz(z_m) phi_j(z_m), Y_z = W_z - e on the midpoint grid.

    With coef = 3 EA / (2 rho l^4 Nq) this is -S_j / rho of the 'paper' term; the midpoint rule
    integrates cos(k pi z) exactly for 0 < k < 2 Nq, and the integrand has k <= 4n < 2 Nq.
    """
    n = q.shape[0]
    nq = phi.shape[0]
    curvature = grid[nq:]  # -(i pi)^2 q_i: W_zz = sum_i phi_i curvature_i
    for i in range(n):
        curvature[i] = -ipi[i] * ipi[i] * q[i]
    for m in range(nq):
        y_z = -e
        w_zz = 0.0
        for i in range(n):
            y_z += dphi[m, i] * q[i]
            w_zz += phi[m, i] * curvature[i]
        f = coef * y_z * y_z * w_zz
        for j in range(n):
            out[j] += f * phi[m, j]


@njit(cache=True)
def _hermite5(
    p0: float, d0: float, s0: float, p1: float, d1: float, s1: float, dt: float
) -> tuple[float, float, float, float, float, float]:
    """Coefficients of the quintic in tau = t/dt matching value, d/dt, d2/dt2 at both ends.

    A tuple, not an array: no allocation per step.
    """
    c0 = p0
    c1 = dt * d0
    c2 = 0.5 * dt * dt * s0
    big_p = p1 - c0 - c1 - c2
    big_d = dt * d1 - c1 - 2.0 * c2
    big_s = dt * dt * s1 - 2.0 * c2
    return (
        c0,
        c1,
        c2,
        10.0 * big_p - 4.0 * big_d + 0.5 * big_s,
        -15.0 * big_p + 7.0 * big_d - big_s,
        6.0 * big_p - 3.0 * big_d + 0.5 * big_s,
    )


@njit(cache=True)
def _eval5(
    c: tuple[float, float, float, float, float, float], tau: float, dt: float
) -> tuple[float, float, float]:
    """Value, d/dt and d2/dt2 of the quintic at tau."""
    value = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
    slope = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
    curve = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
    return value, slope / dt, curve / (dt * dt)


@njit(cache=True, **_BORROWING)
def substeps(
    q: Array,
    qd: Array,
    start: Array,
    end: Array,
    dt: float,
    vecs: Array,
    dphi: Array,
    consts: Array,
    stability: float,
    accuracy: float,
    accuracy_high: float,
) -> int:
    """Number of Runge-Kutta sub-steps for a step of dt (s) from the fastest wave speed.

    The highest Galerkin mode has omega_n ~ n pi (c + |v|) / l with c^2 = T / rho, T the top
    tension plus the dynamic tension of the nonlinearity at the slopes the rope reaches in this
    step ('paper': 3/2 EA y_x^2 at the largest slope on the quadrature grid; 'kirchhoff': EA/2
    times the mean-square slope). The slopes come from (q, q'), not q alone: a rope swinging
    through its rest shape has no slope but all of its energy in q', and takes it back to slope
    within a fraction of a period (`reached_slope`). The sub-step h keeps
    omega_n h <= min(stability, accuracy_high) and omega_1 h <= accuracy.
    """
    n = q.shape[0]
    rho = consts[0]
    ea = consts[3]
    code = int(consts[4])
    length = min(start[0], end[0])
    speed = max(abs(start[1]), abs(end[1]))
    e_abs = max(abs(start[3]), abs(end[3]))
    e_dot_abs = max(abs(start[4]), abs(end[4]))
    tension = (consts[1] + rho * max(start[0], end[0])) * consts[2]
    wavenumber = math.pi / length
    if code == _PAPER:
        largest, largest_rate = _largest_slopes(q, qd, dphi, e_abs, e_dot_abs)
        squared = reached_slope(
            (largest / length) ** 2,
            (largest_rate / length) ** 2,
            wavenumber**2 * tension / rho,
            wavenumber**2 * 0.375 * ea / rho,
        )
        tension += 1.5 * ea * squared
    elif code == _KIRCHHOFF:
        integral = e_abs * e_abs
        integral_rate = e_dot_abs * e_dot_abs
        for i in range(n):
            integral += vecs[0, i] * vecs[0, i] * q[i] * q[i]
            integral_rate += vecs[0, i] * vecs[0, i] * qd[i] * qd[i]
        squared = reached_slope(
            integral / (length * length),
            integral_rate / (length * length),
            wavenumber**2 * tension / rho,
            wavenumber**2 * 0.5 * ea / rho,
        )
        tension += 0.5 * ea * squared
    wave_speed = math.sqrt(tension / rho)
    omega_1 = math.pi * (wave_speed + speed) / length
    h = min(min(stability, accuracy_high) / (n * omega_1), accuracy / omega_1)
    count: int = math.ceil(dt / h - 1e-9)
    return max(count, 1)


@njit(cache=True, fastmath=_FAST, **_BORROWING)
def _largest_slopes(
    q: Array, qd: Array, dphi: Array, e_abs: float, e_dot_abs: float
) -> tuple[float, float]:
    """The largest |W_z| + |e| and |W_zt| + |e'| on the quadrature grid (m, m/s).

    The sums are reassociated (SIMD): they differ from sequential ones in the last bits, far
    below what could move the sub-step count.
    """
    n = q.shape[0]
    largest = 0.0
    largest_rate = 0.0
    for m in range(dphi.shape[0]):
        y_z = 0.0
        y_zt = 0.0
        for i in range(n):
            y_z += dphi[m, i] * q[i]
            y_zt += dphi[m, i] * qd[i]
        largest = max(largest, abs(y_z) + e_abs)
        largest_rate = max(largest_rate, abs(y_zt) + e_dot_abs)
    return largest, largest_rate


@njit(cache=True)
def reached_slope(slope_sq: float, rate_sq: float, linear: float, cubic: float) -> float:
    """The squared slope X (1) a rope reaches from slope^2 and its rate^2 (1/s^2) now.

    The fundamental mode, in its slope s, is the hardening oscillator
    s'' + linear s + cubic s^3 = 0 (linear = (pi/l)^2 T / rho, cubic from the nonlinearity:
    (pi/l)^2 3/8 EA / rho for 'paper' with s the largest slope, (pi/l)^2 EA / (2 rho) for
    'kirchhoff' with s^2 the mean-square slope). Its energy
    s'^2 + linear s^2 + cubic s^4 / 2 is conserved, so the slope swings up to X with
    linear X + cubic X^2 / 2 = rate^2 + linear slope^2 + cubic slope^4 / 2. Higher modes move
    faster for the same slope: taking their rates as the fundamental's overestimates X, which
    only adds sub-steps. X >= slope^2: the estimate never falls below the slope seen now.
    """
    energy = rate_sq + linear * slope_sq + 0.5 * cubic * slope_sq * slope_sq
    if cubic <= 0.0:
        return slope_sq + rate_sq / linear
    # the positive root of cubic/2 X^2 + linear X - energy = 0, without cancellation
    return 2.0 * energy / (linear + math.sqrt(linear * linear + 2.0 * cubic * energy))


@njit(cache=True, fastmath=_ORDERED, error_model='numpy', **_BORROWING)
def advance(
    q: Array,
    qd: Array,
    dt: float,
    count: int,
    start: Array,
    end: Array,
    mats: Array,
    vecs: Array,
    phi: Array,
    dphi: Array,
    consts: Array,
    tableau: Array,
    work: Array,
    grid: Array,
    first: Array,
    first_known: bool,
) -> None:
    """Advance (q, q') in place over dt (s) with `count` sub-steps of an explicit RK scheme.

    ``tableau`` (s + 2, s) holds the Butcher matrix A in its first s rows, then the weights b and
    the nodes c; ``work`` is (2 s + 2, n). The first-order form (q, q')' = (q', q'') needs no stage
    slopes of q: they are the stage velocities. The inputs inside the step follow quintic Hermite
    interpolants of l(t) and e(t) through (value, first, second derivative) at both ends, so v and
    a stay consistent with l; the first stage takes the start row itself (c_1 = 0).

    If first_known, ``first`` (n,) holds q'' at the start, `rhs` of (q, q') and the start row (as
    the caller computed it for its output): the first stage reuses it, bit for bit the same.
    """
    n = q.shape[0]
    stages = tableau.shape[1]
    cl = _hermite5(start[0], start[1], start[2], end[0], end[1], end[2], dt)
    ce = _hermite5(start[3], start[4], start[5], end[3], end[4], end[5], dt)
    stage_v = work[:stages]
    stage_a = work[stages : 2 * stages]
    q_stage = work[2 * stages]
    v_stage = work[2 * stages + 1]
    h = dt / count
    for k in range(count):
        for i in range(stages):
            if i == 0:
                # c_1 = 0: the stage is the sub-step's start state
                for m in range(n):
                    stage_v[0, m] = qd[m]
                if k == 0:
                    if first_known:
                        for m in range(n):
                            stage_a[0, m] = first[m]
                    else:
                        rhs(
                            q, qd, start[0], start[1], start[2], start[3], start[4], start[5],
                            mats, vecs, phi, dphi, consts, grid, stage_a[0],
                        )  # fmt: skip
                    continue
            for m in range(n):
                q_stage[m] = q[m]
                v_stage[m] = qd[m]
            for j in range(i):
                weight = h * tableau[i, j]
                if weight != 0.0:
                    for m in range(n):
                        q_stage[m] += weight * stage_v[j, m]
                        v_stage[m] += weight * stage_a[j, m]
            for m in range(n):
                stage_v[i, m] = v_stage[m]
            tau = (k + tableau[stages + 1, i]) / count
            length, speed, accel = _eval5(cl, tau, dt)
            e, e_dot, e_ddot = _eval5(ce, tau, dt)
            rhs(
                q_stage, v_stage, length, speed, accel, e, e_dot, e_ddot, mats, vecs, phi, dphi,
                consts, grid, stage_a[i],
            )  # fmt: skip
        for i in range(stages):
            weight = h * tableau[stages, i]
            if weight != 0.0:
                for m in range(n):
                    q[m] += weight * stage_v[i, m]
                    qd[m] += weight * stage_a[i, m]


@njit(cache=True, **_BORROWING)
def material_acceleration(q: Array, qd: Array, qdd: Array, row: Array, zeta: float) -> float:
    """D^2 y (m/s^2) at one z from q, q', q'' and the inputs row (see galerkin for the formula)."""
    length, speed, accel, e, e_dot, e_ddot = row[0], row[1], row[2], row[3], row[4], row[5]
    one_minus = 1.0 - zeta
    beta = speed / length * one_minus
    gamma = one_minus * (accel / length - 2.0 * speed * speed / (length * length))
    y_tt = e_ddot * one_minus
    y_zt = -e_dot
    y_zz = 0.0
    y_z = -e
    # sin and cos of k zeta, k = i pi, by rotation: two calls of sin/cos instead of 2 n
    step_cos = math.cos(math.pi * zeta)
    step_sin = math.sin(math.pi * zeta)
    cos_k = 1.0
    sin_k = 0.0
    for i in range(q.shape[0]):
        k = (i + 1) * math.pi
        cos_k, sin_k = cos_k * step_cos - sin_k * step_sin, sin_k * step_cos + cos_k * step_sin
        phi = _SQRT2 * sin_k
        dphi = _SQRT2 * k * cos_k
        y_tt += phi * qdd[i]
        y_zt += dphi * qd[i]
        y_zz -= k * k * phi * q[i]
        y_z += dphi * q[i]
    return y_tt + 2.0 * beta * y_zt + beta * beta * y_zz + gamma * y_z


@njit(cache=True, **_BORROWING)
def diverged(q: Array, qd: Array, length: float, e: float, vecs: Array) -> bool:
    """True if the state is not finite or its mean-square slope exceeds 1 (runaway energy).

    (1/l) int_0^l y_x^2 dx = (sum (i pi q_i)^2 + e^2) / l^2; a mean-square slope of 1 is far
    outside the small-slope string of Eq. 9-10, and a numerical blow-up passes it in a few steps.
    """
    total = e * e
    for i in range(q.shape[0]):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            return True
        total += vecs[0, i] * vecs[0, i] * q[i] * q[i]
    return not total / (length * length) < 1.0


@njit(cache=True)
def run(
    q: Array,
    qd: Array,
    dt: float,
    inputs: Array,
    mats: Array,
    vecs: Array,
    phi: Array,
    dphi: Array,
    consts: Array,
    stability: float,
    accuracy: float,
    accuracy_high: float,
    min_count: int,
    tableau: Array,
    q_out: Array,
    qd_out: Array,
    qdd_out: Array,
) -> int:
    """Fixed-step run over the rows of inputs, spaced dt (s); fills q, q', q'' at every row.

    Each step takes max(substeps(...), min_count) sub-steps of the tableau's scheme. Returns -1
    on success, or the index of the first row whose state diverged (rows before it are valid).
    q and qd are the initial state and are overwritten.
    """
    n = q.shape[0]
    work = np.empty((2 * tableau.shape[1] + 2, n))
    grid = np.empty(phi.shape[0] + n)
    rows = inputs.shape[0]
    for k in range(rows):
        row = inputs[k]
        if diverged(q, qd, row[0], row[3], vecs):
            return k
        for i in range(n):
            q_out[k, i] = q[i]
            qd_out[k, i] = qd[i]
        rhs(
            q,
            qd,
            row[0],
            row[1],
            row[2],
            row[3],
            row[4],
            row[5],
            mats,
            vecs,
            phi,
            dphi,
            consts,
            grid,
            qdd_out[k],
        )
        if k + 1 < rows:
            nxt = inputs[k + 1]
            count = substeps(
                q, qd, row, nxt, dt, vecs, dphi, consts, stability, accuracy, accuracy_high
            )
            count = max(count, min_count)
            advance(
                q, qd, dt, count, row, nxt, mats, vecs, phi, dphi, consts, tableau, work, grid,
                qdd_out[k], True,
            )  # fmt: skip
    return -1
