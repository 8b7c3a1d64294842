"""Compiled kernels of many rope-model runs stepped together (numba, cached on disk).

Private: `batched.run_batch` and `batched.outputs_batch` validate and call these. The cases of
a batch share the mode count and the nonlinearity (so ``mats``, ``vecs``, ``phi``, ``dphi`` and
the tableau, as in `_kernels`), the sample spacing and the number of samples; each has its own
``consts`` row (rho, car mass, g, EA, nonlinearity code), inputs and initial state.

Inside the stepper the state is stored mode by mode with the case last, (n, B): every loop over
the cases is innermost and contiguous, so LLVM computes several cases per SIMD instruction. Each
case does what `_kernels.run` does for it alone, operation for operation: its own sub-step count
per sample (`_kernels.substeps`), the same stages, the same divergence check. A step with more
sub-steps for some cases than for others runs the extra sub-steps for all, with a zero step (and
inputs clamped inside the step) for the cases already done, which leaves them unchanged. A case
that diverges is frozen at rest, its status is the row of the divergence.
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit
import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim import kernel_cache  # noqa: F401 (before the decorators: keys the cache)
from hoist_rig_sim.model._compiled import NONLINEARITY_CODES
from hoist_rig_sim.model._kernels import (
    _eval5,
    _hermite5,
    diverged,
    material_acceleration,
    substeps,
)

Array = NDArray[np.float64]

_PAPER = NONLINEARITY_CODES['paper']
_KIRCHHOFF = NONLINEARITY_CODES['kirchhoff']
_SQRT2 = math.sqrt(2.0)
_ORDERED: set[str] = set()  # the sums in the order written, as in _kernels.rhs
_FAST = {'reassoc', 'contract'}  # the outputs: not fed back
_BORROWING: dict[str, Any] = {'_nrt': False}  # see _kernels: these allocate nothing

# rows of the per-case scalar work space of `rhs_batch`
_INV_L, _GYRO, _ACC, _CONV, _GRAV, _CAR, _BRACKET, _COEF, _Y_Z, _W_ZZ = range(10)
_GYRO_ACC, _CONV_Q, _GRAV_Q = range(10, 13)
SCALAR_ROWS = 13


@njit(cache=True, fastmath=_ORDERED, error_model='numpy', **_BORROWING)
def rhs_batch(
    q: Array,
    qd: Array,
    inputs: Array,
    mats: Array,
    vecs: Array,
    phi: Array,
    dphi: Array,
    consts: Array,
    code: int,
    scalars: Array,
    curvature: Array,
    out: Array,
) -> None:
    """`_kernels.rhs` for B cases: q, qd, out (n, B); inputs (6, B) rows l, v, a, e, e', e''.

    consts is (B, 5); scalars (SCALAR_ROWS, B) and curvature (n, B) are work space.
    """
    n, cases = q.shape
    a_t = mats[0]
    b_t = mats[1]
    k_t = mats[2]
    ipi = vecs[0]
    b_vec = vecs[1]
    c_vec = vecs[2]
    inv_l = scalars[_INV_L]
    c_gyro = scalars[_GYRO]
    c_acc = scalars[_ACC]
    c_conv = scalars[_CONV]
    c_grav = scalars[_GRAV]
    c_car = scalars[_CAR]
    bracket = scalars[_BRACKET]
    coef = scalars[_COEF]
    for c in range(cases):
        length = inputs[0, c]
        speed = inputs[1, c]
        rho = consts[c, 0]
        g = consts[c, 2]
        inv = 1.0 / length
        inv_l[c] = inv
        c_gyro[c] = 2.0 * speed * inv
        c_acc[c] = inputs[2, c] * inv
        c_conv[c] = -speed * speed * inv * inv
        c_grav[c] = g * inv
        c_car[c] = consts[c, 1] * g * inv * inv / rho
        e = inputs[3, c]
        bracket[c] = inputs[5, c] - c_gyro[c] * inputs[4, c] - c_acc[c] * e - 2.0 * c_conv[c] * e
    for j in range(n):
        for c in range(cases):
            out[j, c] = (
                -bracket[c] * b_vec[j]
                + c_grav[c] * inputs[3, c] * c_vec[j]
                - c_car[c] * ipi[j] * ipi[j] * q[j, c]
            )
    gyro_acc = scalars[_GYRO_ACC]
    conv = scalars[_CONV_Q]
    grav = scalars[_GRAV_Q]
    for i in range(n):
        for c in range(cases):
            gyro_acc[c] = c_gyro[c] * qd[i, c] + c_acc[c] * q[i, c]
            conv[c] = c_conv[c] * q[i, c]
            grav[c] = c_grav[c] * q[i, c]
        for j in range(n):
            a_ij = a_t[i, j]
            b_ij = b_t[i, j]
            k_ij = k_t[i, j]
            for c in range(cases):
                out[j, c] -= a_ij * gyro_acc[c] + b_ij * conv[c] + k_ij * grav[c]
    if code == _PAPER:
        _add_local_cubic_batch(q, inputs, consts, ipi, phi, dphi, scalars, curvature, out)
    elif code == _KIRCHHOFF:
        for c in range(cases):
            e = inputs[3, c]
            coef[c] = e * e
        for i in range(n):
            for c in range(cases):
                coef[c] += ipi[i] * ipi[i] * q[i, c] * q[i, c]
        for c in range(cases):
            coef[c] = 0.5 * consts[c, 3] * inv_l[c] ** 4 * coef[c] / consts[c, 0]
        for j in range(n):
            for c in range(cases):
                out[j, c] -= coef[c] * ipi[j] * ipi[j] * q[j, c]


@njit(cache=True, fastmath=_ORDERED, error_model='numpy', **_BORROWING)
def _add_local_cubic_batch(
    q: Array,
    inputs: Array,
    consts: Array,
    ipi: Array,
    phi: Array,
    dphi: Array,
    scalars: Array,
    curvature: Array,
    out: Array,
) -> None:
    """`_kernels._add_local_cubic` for B cases (the 'paper' term on the midpoint grid)."""
    n, cases = q.shape
    nq = phi.shape[0]
    inv_l = scalars[_INV_L]
    coef = scalars[_COEF]
    y_z = scalars[_Y_Z]
    w_zz = scalars[_W_ZZ]
    for c in range(cases):
        coef[c] = 1.5 * consts[c, 3] * inv_l[c] ** 4 / (consts[c, 0] * nq)
    for i in range(n):
        for c in range(cases):
            curvature[i, c] = -ipi[i] * ipi[i] * q[i, c]
    for m in range(nq):
        for c in range(cases):
            y_z[c] = -inputs[3, c]
            w_zz[c] = 0.0
        for i in range(n):
            dphi_mi = dphi[m, i]
            phi_mi = phi[m, i]
            for c in range(cases):
                y_z[c] += dphi_mi * q[i, c]
                w_zz[c] += phi_mi * curvature[i, c]
        for c in range(cases):
            y_z[c] = coef[c] * y_z[c] * y_z[c] * w_zz[c]  # now the grid point's force f
        for j in range(n):
            phi_mj = phi[m, j]
            for c in range(cases):
                out[j, c] += y_z[c] * phi_mj


@njit(cache=True, **_BORROWING)
def _hermite_batch(start: Array, end: Array, dt: float, offset: int, coefs: Array) -> None:
    """`_kernels._hermite5` of the inputs start[offset..offset+2] -> end, per case: coefs (6, B).

    start and end are (B, 6) rows (one case's row each).
    """
    for c in range(coefs.shape[1]):
        values = _hermite5(
            start[c, offset], start[c, offset + 1], start[c, offset + 2], end[c, offset],
            end[c, offset + 1], end[c, offset + 2], dt,
        )  # fmt: skip
        for j in range(6):
            coefs[j, c] = values[j]


@njit(cache=True, **_BORROWING)
def _eval_batch(coefs: Array, tau: Array, dt: float, offset: int, inputs: Array) -> None:
    """`_kernels._eval5` per case into inputs[offset..offset+2] (value, d/dt, d2/dt2)."""
    for c in range(coefs.shape[1]):
        value, slope, curve = _eval5(
            (coefs[0, c], coefs[1, c], coefs[2, c], coefs[3, c], coefs[4, c], coefs[5, c]),
            tau[c],
            dt,
        )
        inputs[offset, c] = value
        inputs[offset + 1, c] = slope
        inputs[offset + 2, c] = curve


@njit(cache=True, fastmath=_ORDERED, error_model='numpy', **_BORROWING)
def advance_batch(
    q: Array,
    qd: Array,
    dt: float,
    counts: Array,
    start: Array,
    end: Array,
    mats: Array,
    vecs: Array,
    phi: Array,
    dphi: Array,
    consts: Array,
    code: int,
    tableau: Array,
    first: Array,
    stage_v: Array,
    stage_a: Array,
    work: Array,
    scalars: Array,
    curvature: Array,
    steps: Array,
) -> None:
    """`_kernels.advance` (first_known) for B cases, each with its own sub-step count.

    q, qd, first (n, B); counts (B,) int64 (0: a frozen case, left as it is); start and end
    (B, 6); stage_v, stage_a (s, n, B) for the s stages; work (2 n + 19, B) and steps (4, B)
    (the sub-step, its index, the count, tau per case) are work space.
    """
    n, cases = q.shape
    stages = tableau.shape[1]
    q_stage = work[0:n]
    v_stage = work[n : 2 * n]
    inputs = work[2 * n : 2 * n + 6]
    cl = work[2 * n + 6 : 2 * n + 12]
    ce = work[2 * n + 12 : 2 * n + 18]
    weight = work[2 * n + 18]
    h = steps[0]
    index = steps[1]
    count = steps[2]
    tau = steps[3]
    _hermite_batch(start, end, dt, 0, cl)
    _hermite_batch(start, end, dt, 3, ce)
    most = 0
    for c in range(cases):
        most = max(most, counts[c])
    for k in range(most):
        for c in range(cases):
            if k < counts[c]:
                count[c] = counts[c]
                h[c] = dt / counts[c]
                index[c] = k
            else:  # done (or frozen): a zero step at inputs inside its step
                count[c] = max(counts[c], 1)
                h[c] = 0.0
                index[c] = count[c] - 1
        for i in range(stages):
            if i == 0 and k == 0:
                for m in range(n):
                    for c in range(cases):
                        stage_v[0, m, c] = qd[m, c]
                        stage_a[0, m, c] = first[m, c]
                continue
            for m in range(n):
                for c in range(cases):
                    q_stage[m, c] = q[m, c]
                    v_stage[m, c] = qd[m, c]
            for j in range(i):
                entry = tableau[i, j]
                if entry != 0.0:
                    for c in range(cases):
                        weight[c] = h[c] * entry
                    for m in range(n):
                        for c in range(cases):
                            q_stage[m, c] += weight[c] * stage_v[j, m, c]
                            v_stage[m, c] += weight[c] * stage_a[j, m, c]
            for m in range(n):
                for c in range(cases):
                    stage_v[i, m, c] = v_stage[m, c]
            node = tableau[stages + 1, i]
            for c in range(cases):
                tau[c] = (index[c] + node) / count[c]
            _eval_batch(cl, tau, dt, 0, inputs)
            _eval_batch(ce, tau, dt, 3, inputs)
            rhs_batch(
                q_stage, v_stage, inputs, mats, vecs, phi, dphi, consts, code, scalars,
                curvature, stage_a[i],
            )  # fmt: skip
        for i in range(stages):
            entry = tableau[stages, i]
            if entry != 0.0:
                for c in range(cases):
                    weight[c] = h[c] * entry
                for m in range(n):
                    for c in range(cases):
                        q[m, c] += weight[c] * stage_v[i, m, c]
                        qd[m, c] += weight[c] * stage_a[i, m, c]


@njit(cache=True)
def run_batch(
    q0: Array,
    qd0: Array,
    dt: float,
    rows: Array,
    mats: Array,
    vecs: Array,
    phi: Array,
    dphi: Array,
    consts: Array,
    stability: float,
    accuracy: float,
    accuracy_high: float,
    tableau: Array,
    q_out: Array,
    qd_out: Array,
    qdd_out: Array,
    status: Array,
) -> None:
    """`_kernels.run` (min_count 1) for B cases of one mode count and nonlinearity.

    q0, qd0 (B, n): initial states; rows (B, N, 6): each case's inputs, spaced dt (s); consts
    (B, 5); q_out, qd_out, qdd_out (B, N, n) are filled like `run`'s; status (B,) int64 gets -1
    or the first diverged row of each case (its rows from there on are left unwritten).
    """
    cases, n = q0.shape
    stages = tableau.shape[1]
    _run_batch_loop(
        q0, qd0, dt, rows, mats, vecs, phi, dphi, consts, stability, accuracy, accuracy_high,
        tableau, q_out, qd_out, qdd_out, status, np.empty((3, n, cases)), np.empty((6, cases)),
        np.empty((2, stages, n, cases)), np.empty((2 * n + 19, cases)),
        np.empty((SCALAR_ROWS, cases)), np.empty((n, cases)), np.empty((4, cases)),
        np.zeros(cases, dtype=np.int64), np.empty((2, n)), np.empty((2, cases, 6)),
    )  # fmt: skip


@njit(cache=True, **_BORROWING)
def _run_batch_loop(
    q0: Array,
    qd0: Array,
    dt: float,
    rows: Array,
    mats: Array,
    vecs: Array,
    phi: Array,
    dphi: Array,
    consts: Array,
    stability: float,
    accuracy: float,
    accuracy_high: float,
    tableau: Array,
    q_out: Array,
    qd_out: Array,
    qdd_out: Array,
    status: Array,
    state: Array,
    inputs: Array,
    stage: Array,
    work: Array,
    scalars: Array,
    curvature: Array,
    steps: Array,
    counts: Array,
    one_case: Array,
    bounds: Array,
) -> None:
    """The loop of `run_batch`, in the work space it allocated.

    Without reference counting here, the per-case calls (`substeps`, `diverged`) and views cost
    nothing beyond their arithmetic.
    """
    cases, n = q0.shape
    samples = rows.shape[1]
    code = int(consts[0, 4])
    q = state[0]
    qd = state[1]
    qdd = state[2]
    stage_v = stage[0]
    stage_a = stage[1]
    q_case = one_case[0]
    qd_case = one_case[1]
    start = bounds[0]
    end = bounds[1]
    for c in range(cases):
        status[c] = -1
        for i in range(n):
            q[i, c] = q0[c, i]
            qd[i, c] = qd0[c, i]
    for k in range(samples):
        for c in range(cases):
            for j in range(6):
                inputs[j, c] = rows[c, k, j]
                start[c, j] = rows[c, k, j]
            if status[c] >= 0:
                continue
            for i in range(n):
                q_case[i] = q[i, c]
                qd_case[i] = qd[i, c]
            if diverged(q_case, qd_case, rows[c, k, 0], rows[c, k, 3], vecs):
                status[c] = k
                for i in range(n):  # frozen at rest: no inf or NaN in the work of the others
                    q[i, c] = 0.0
                    qd[i, c] = 0.0
        rhs_batch(q, qd, inputs, mats, vecs, phi, dphi, consts, code, scalars, curvature, qdd)
        for c in range(cases):
            if status[c] < 0:
                for i in range(n):
                    q_out[c, k, i] = q[i, c]
                    qd_out[c, k, i] = qd[i, c]
                    qdd_out[c, k, i] = qdd[i, c]
        if k + 1 == samples:
            break
        for c in range(cases):
            for j in range(6):
                end[c, j] = rows[c, k + 1, j]
            if status[c] >= 0:
                counts[c] = 0
                continue
            for i in range(n):
                q_case[i] = q[i, c]
                qd_case[i] = qd[i, c]
            counts[c] = substeps(
                q_case, qd_case, rows[c, k], rows[c, k + 1], dt, vecs, dphi, consts[c],
                stability, accuracy, accuracy_high,
            )  # fmt: skip
        advance_batch(
            q, qd, dt, counts, start, end, mats, vecs, phi, dphi, consts, code, tableau, qdd,
            stage_v, stage_a, work, scalars, curvature, steps,
        )  # fmt: skip


@njit(cache=True, fastmath=_FAST, error_model='numpy', **_BORROWING)
def outputs_batch(
    q_out: Array,
    qd_out: Array,
    qdd_out: Array,
    rows: Array,
    consts: Array,
    sensor_distance: Array,
    ends: Array,
    mats: Array,
    vecs: Array,
    d_vec: Array,
    dphi: Array,
    y_sensor: Array,
    accel_sensor: Array,
    energy: Array,
    tension: Array,
) -> None:
    """`RopeModel.outputs_of_rows` for B cases, rows 0 .. ends[c] - 1 of case c.

    Fills (B, N) sensor displacement (m), acceleration (m/s^2), energy of Eq. 17 (J) and top
    tension change (N). sensor_distance (B,): the sensor's distance above the car (m); d_vec
    the integrals d_i = int (1-z)^2 phi_i'.
    """
    cases, _, n = q_out.shape
    nq = dphi.shape[0]
    a_t = mats[0]
    b_t = mats[1]
    k_t = mats[2]
    ipi = vecs[0]
    b_vec = vecs[1]
    c_vec = vecs[2]
    for c in range(cases):
        rho, mass, g, ea = consts[c, 0], consts[c, 1], consts[c, 2], consts[c, 3]
        code = int(consts[c, 4])
        for k in range(ends[c]):
            q = q_out[c, k]
            qd = qd_out[c, k]
            row = rows[c, k]
            ell, v, e, ed = row[0], row[1], row[3], row[4]
            zeta = 1.0 - sensor_distance[c] / ell
            y = e * (1.0 - zeta)
            # sin(i pi zeta) by rotation, as `material_acceleration` does
            step_cos = math.cos(math.pi * zeta)
            step_sin = math.sin(math.pi * zeta)
            cos_k = 1.0
            sin_k = 0.0
            for i in range(n):
                cos_k, sin_k = (
                    cos_k * step_cos - sin_k * step_sin,
                    sin_k * step_cos + cos_k * step_sin,
                )
                y += _SQRT2 * sin_k * q[i]
            y_sensor[c, k] = y
            accel_sensor[c, k] = material_acceleration(q, qd, qdd_out[c, k], row, zeta)
            speed_ratio = v / ell
            r = ed - speed_ratio * e
            qd_qd = 0.0
            qd_aq = 0.0
            q_bq = 0.0
            q_kq = 0.0
            qd_b = 0.0
            q_d = 0.0
            q_c = 0.0
            slope_sq = e * e
            slope_top = -e
            for j in range(n):
                aq = 0.0
                bq = 0.0
                kq = 0.0
                for i in range(n):
                    aq += a_t[i, j] * q[i]
                    bq += b_t[i, j] * q[i]
                    kq += k_t[i, j] * q[i]
                qd_qd += qd[j] * qd[j]
                qd_aq += qd[j] * aq
                q_bq += q[j] * bq
                q_kq += q[j] * kq
                qd_b += qd[j] * b_vec[j]
                q_d += q[j] * d_vec[j]
                q_c += q[j] * c_vec[j]
                slope_sq += ipi[j] * ipi[j] * q[j] * q[j]
                slope_top += _SQRT2 * ipi[j] * q[j]
            square_velocity = (
                qd_qd
                + 2.0 * speed_ratio * qd_aq
                + speed_ratio * speed_ratio * q_bq
                + 2.0 * r * qd_b
                + 2.0 * r * speed_ratio * q_d
                + r * r / 3.0
            )
            kinetic = 0.5 * rho * ell * square_velocity
            weighted = q_kq - 2.0 * e * q_c + e * e / 2.0
            potential = (mass * g * slope_sq + rho * g * ell * weighted) / (2.0 * ell)
            quartic = 0.0
            if code == _PAPER:
                total = 0.0
                for m in range(nq):
                    y_z = -e
                    for i in range(n):
                        y_z += dphi[m, i] * q[i]
                    total += y_z**4
                quartic = ea / (8.0 * ell**3) * (total / nq)
            elif code == _KIRCHHOFF:
                quartic = ea * slope_sq * slope_sq / (8.0 * ell**3)
            energy[c, k] = kinetic + potential + quartic
            if code == _KIRCHHOFF:
                tension[c, k] = ea * slope_sq / (2.0 * ell * ell)
            else:
                slope = slope_top / ell
                tension[c, k] = 0.5 * ea * slope * slope
