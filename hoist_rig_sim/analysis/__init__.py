"""Analysis of recorded rig runs (no ROS import): reading bags, runs, energy, resonance."""

from hoist_rig_sim.analysis.bag_reader import TruncatedBagError
from hoist_rig_sim.analysis.recording import Recording, Series, read_recording
from hoist_rig_sim.analysis.runs import Run, envelope, find_runs

__all__ = [
    'Recording',
    'Run',
    'Series',
    'TruncatedBagError',
    'envelope',
    'find_runs',
    'read_recording',
]
