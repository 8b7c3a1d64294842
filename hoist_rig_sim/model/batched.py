"""Many rope models stepped together (no ROS): the calls of the batched compiled kernel.

`run_batch` and `outputs_batch` check that a batch's models step alike and call
`model._batch_kernels` with their compiled constants (`RopeModel.compiled_constants`);
`hoist_rig_sim.model.batch` builds the cases and calls these.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.galerkin import RopeModel

__all__ = ['outputs_batch', 'run_batch']

FloatArray = NDArray[np.float64]


def _factors(model: RopeModel) -> tuple[float, float, float]:
    rope = model.compiled_constants
    return rope.stability, rope.accuracy, rope.accuracy_high


def _batch_kernels() -> ModuleType:
    from hoist_rig_sim.model import _batch_kernels  # numba: only where batches are run

    return _batch_kernels


def _check_batch(models: Sequence[RopeModel]) -> RopeModel:
    """The first model; every model must step as it does (modes, nonlinearity, scheme)."""
    if not models:
        raise ParameterError('models', 'a batch needs at least one model')
    first = models[0]
    key = (first.modes, first.nonlinearity, first.integrator, _factors(first))
    for model in models:
        if (model.modes, model.nonlinearity, model.integrator, _factors(model)) != key:
            raise ParameterError(
                'models', 'the models of a batch must share modes, nonlinearity and stepper'
            )
        if model.compiled_constants.max_substep is not None:
            raise ParameterError('models', 'a batch runs without max_substep')
    return first


def run_batch(
    models: Sequence[RopeModel], q0: FloatArray, qd0: FloatArray, dt: float, rows: FloatArray
) -> tuple[NDArray[np.int64], FloatArray, FloatArray, FloatArray]:
    """Run B models' fixed-step runs together in one compiled loop (the cases as SIMD lanes).

    Each case is stepped as `RopeModel.run_rows` steps it alone (same sub-step counts, stages and
    divergence check; the sums may be ordered differently in the last bits).

    Args:
        models: B models of the same modes, nonlinearity and stepper (their rigs may differ).
        q0, qd0: (B, n) initial states.
        dt: the spacing of the rows (s).
        rows: (B, N, 6) inputs [l, v, a, e, e', e''] of each case.

    Returns:
        (status, q, q', q''): status (B,) is -1 or the first diverged row of the case (its rows
        from there on are not written); q, q', q'' are (B, N, n).
    """
    first = _check_batch(models)
    rope = first.compiled_constants
    cases, samples = rows.shape[0], rows.shape[1]
    shape = (cases, samples, first.modes)
    q_out, qd_out, qdd_out = np.empty(shape), np.empty(shape), np.empty(shape)
    status = np.empty(cases, dtype=np.int64)
    _batch_kernels().run_batch(
        np.ascontiguousarray(q0, dtype=float), np.ascontiguousarray(qd0, dtype=float),
        float(dt), np.ascontiguousarray(rows, dtype=float), rope.mats, rope.vecs,
        rope.phi, rope.dphi, np.stack([model.compiled_constants.consts for model in models]),
        *_factors(first), rope.tableau, q_out, qd_out, qdd_out, status,
    )  # fmt: skip
    return status, q_out, qd_out, qdd_out


def outputs_batch(
    models: Sequence[RopeModel],
    q: FloatArray,
    qd: FloatArray,
    qdd: FloatArray,
    rows: FloatArray,
    ends: NDArray[np.int64],
) -> dict[str, FloatArray]:
    """`RopeModel.outputs_of_rows` of B cases in one compiled loop: (B, N) arrays.

    q, qd, qdd are (B, N, n), rows (B, N, 6); only the rows before ends[c] of case c are
    computed (the others are left undefined).
    """
    rope = _check_batch(models).compiled_constants
    shape = rows.shape[:2]
    outputs = {name: np.empty(shape) for name in ('y_sensor', 'accel_sensor', 'energy', 'tension')}
    _batch_kernels().outputs_batch(
        q, qd, qdd, np.ascontiguousarray(rows, dtype=float),
        np.stack([model.compiled_constants.consts for model in models]),
        np.array([model.params.sensor.distance_above_car for model in models]),
        np.ascontiguousarray(ends, dtype=np.int64), rope.mats, rope.vecs, rope.d, rope.dphi,
        outputs['y_sensor'],
        outputs['accel_sensor'], outputs['energy'], outputs['tension'],
    )  # fmt: skip
    return outputs
