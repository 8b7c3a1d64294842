"""Plant models of the emulated rig (no ROS): drive, exciter and accelerometer."""

from hoist_rig_sim.plant.accelerometer import (
    STANDARD_GRAVITY,
    Accelerometer,
    AccelerometerParameters,
    specific_force,
)
from hoist_rig_sim.plant.drive import (
    DRIVE_STATES,
    Drive,
    DriveOutput,
    DriveParameters,
    DriveState,
)
from hoist_rig_sim.plant.exciter import (
    ExcitationState,
    Exciter,
    ExciterParameters,
    InputHold,
)

__all__ = [
    'DRIVE_STATES',
    'STANDARD_GRAVITY',
    'Accelerometer',
    'AccelerometerParameters',
    'Drive',
    'DriveOutput',
    'DriveParameters',
    'DriveState',
    'ExcitationState',
    'Exciter',
    'ExciterParameters',
    'InputHold',
    'specific_force',
]
