"""Many offline runs of the rope model at once: the study engine's way into the model.

`simulate_batch` runs each case as `simulate(..., method='fixed')` would and returns, case by
case, either its `SimulationResult` or the error that ended it (a faulted case is an outcome, not
a failure of the batch).

The cases are checked one by one exactly as `simulate` checks them (`simulate.prepare_run`);
those it accepts are grouped by mode count and nonlinearity and stepped together, up to
`BATCH_WIDTH` at a time, by the batched kernel (`batched.run_batch`: the cases are the SIMD
lanes of one compiled loop, each with its own sub-step counts), and their outputs computed in one
compiled loop too (`batched.outputs_batch`). A group of a single case goes the same way: a
case's bits then depend on the case alone, never on how many cases share its batch, so that a
study's table is the same whatever its batch size (test_studies_dask). The single-case path is
the reference: each batched case equals the case run alone to rounding (test_model_batch; the
outputs differ in the last bits, numpy's sums against the compiled loop's). Cases that share a
motion profile (the same object) share its samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.model.batched import outputs_batch, run_batch
from hoist_rig_sim.model.excitation import Excitation
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import MotionProfile, MotionSample
from hoist_rig_sim.model.simulate import PreparedRun, SimulationResult, prepare_run

__all__ = ['BATCH_WIDTH', 'BatchCase', 'CaseOutcome', 'simulate_batch']

# Cases stepped together: enough SIMD lanes (AVX2: 4 doubles) several times over, while the
# work space of a DOP853 step (2 x 12 stages x n x width) stays in the L1/L2 cache.
BATCH_WIDTH = 32
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BatchCase:
    """One offline run: the rig, its motion, its excitation and its initial amplitude (m)."""

    params: RigParameters
    profile: MotionProfile
    excitation: Excitation
    initial_amplitude: float = 0.0


CaseOutcome = SimulationResult | HoistRigSimError


def simulate_batch(
    cases: Sequence[BatchCase], *, duration: float, rate: float
) -> list[CaseOutcome]:
    """Run every case from t = 0 to `duration` (s), sampled at `rate` (Hz), fixed stepper.

    Returns:
        One outcome per case, in order: the run, or the `HoistRigSimError` (a parameter the
        model refuses, a divergence) that ended it.
    """
    outcomes: list[CaseOutcome | None] = [None] * len(cases)
    groups: dict[tuple[int, str], list[tuple[int, PreparedRun]]] = {}
    profiles: dict[int, _SampledOnce] = {}
    for index, case in enumerate(cases):
        profile = profiles.setdefault(id(case.profile), _SampledOnce(case.profile))
        try:
            run = prepare_run(
                case.params, profile, case.excitation, duration=duration, rate=rate,
                initial_amplitude=case.initial_amplitude,
            )  # fmt: skip
        except HoistRigSimError as error:
            outcomes[index] = error
            continue
        groups.setdefault((run.model.modes, run.model.nonlinearity), []).append((index, run))
    for members in groups.values():
        for start in range(0, len(members), BATCH_WIDTH):
            chunk = members[start : start + BATCH_WIDTH]
            results = _run_chunk([run for _, run in chunk])
            for (index, _), outcome in zip(chunk, results, strict=True):
                outcomes[index] = outcome
    return [outcome for outcome in outcomes if outcome is not None]


class _SampledOnce:
    """A case's motion profile, sampled once per grid of times for all the cases sharing it."""

    def __init__(self, profile: MotionProfile) -> None:
        self.profile = profile
        self.samples: dict[bytes, tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = {}

    @property
    def duration(self) -> float:
        return self.profile.duration

    def sample(self, t: float) -> MotionSample:
        return self.profile.sample(t)

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        times = np.ascontiguousarray(t, dtype=float)
        key = times.tobytes()
        if key not in self.samples:
            self.samples[key] = self.profile.sample_many(times)
        return self.samples[key]


def _run_chunk(runs: list[PreparedRun]) -> list[CaseOutcome]:
    """Step prepared runs of one mode count and nonlinearity (same times) together."""
    models = [run.model for run in runs]
    status, q, qd, qdd = run_batch(
        models,
        np.stack([run.q0 for run in runs]),
        np.stack([run.qd0 for run in runs]),
        runs[0].step,
        np.stack([run.step_rows for run in runs]),
    )
    split = runs[0].split  # the outputs are at the samples, every split-th step
    sampled = [
        np.ascontiguousarray(part[:, ::split]) if split > 1 else part for part in (q, qd, qdd)
    ]
    rows = np.stack([run.rows for run in runs])
    ends = np.where(status < 0, rows.shape[1], 0)
    outputs = outputs_batch(models, sampled[0], sampled[1], sampled[2], rows, ends)
    outcomes: list[CaseOutcome] = []
    for c, run in enumerate(runs):
        sampled_outputs = {name: values[c] for name, values in outputs.items()}
        try:
            outcomes.append(run.result(int(status[c]), q[c], qd[c], qdd[c], sampled_outputs))
        except HoistRigSimError as error:
            outcomes.append(error)
    return outcomes
