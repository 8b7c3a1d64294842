"""The emulated rig (no ROS): drive, exciter, rope model and accelerometer composed per sample."""

from hoist_rig_sim.rig.estimator import CommandDerivativeEstimator
from hoist_rig_sim.rig.simulation import (
    RigBlock,
    RigConfig,
    RigSample,
    RigSimulation,
    RopeSnapshot,
)

__all__ = [
    'CommandDerivativeEstimator',
    'RigBlock',
    'RigConfig',
    'RigSample',
    'RigSimulation',
    'RopeSnapshot',
]
