"""Many offline runs of the rope model at once: the study engine's way into the model.

`simulate_batch` runs each case as `simulate(..., method='fixed')` would and returns, case by
case, either its `SimulationResult` or the error that ended it (a faulted case is an outcome, not
a failure of the batch). This version steps the cases one after the other with the single-case
kernel; it is the reference a batched kernel is checked against.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from hoist_rig_sim.model.errors import HoistRigSimError
from hoist_rig_sim.model.excitation import Excitation
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import MotionProfile
from hoist_rig_sim.model.simulate import SimulationResult, simulate

__all__ = ['BatchCase', 'CaseOutcome', 'simulate_batch']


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
    outcomes: list[CaseOutcome] = []
    for case in cases:
        try:
            outcomes.append(
                simulate(
                    case.params,
                    case.profile,
                    case.excitation,
                    duration=duration,
                    rate=rate,
                    initial_amplitude=case.initial_amplitude,
                )
            )
        except HoistRigSimError as error:
            outcomes.append(error)
    return outcomes
