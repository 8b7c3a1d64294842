"""Natural frequencies that a run is planned around (no ROS)."""

from __future__ import annotations

from hoist_rig_sim.model.galerkin import RopeModel
from hoist_rig_sim.model.parameters import RigParameters

__all__ = ['crossing_frequency']


def crossing_frequency(params: RigParameters) -> float:
    """First natural frequency (Hz) at mid-travel: a down run and an up run both cross it.

    The paper's forced runs (and the demonstration's) are excited there, so that the passage
    through resonance falls half-way through the travel.
    """
    travel = params.travel
    middle = 0.5 * (travel.min_length + travel.max_length)
    return float(RopeModel(params).natural_frequencies(middle)[0])
