"""The errors the numerical core raises (their home: `hoist_rig_sim.errors`)."""

from __future__ import annotations

from hoist_rig_sim.errors import (
    HoistRigSimError,
    ModelDivergenceError,
    ParameterError,
    ParameterFileError,
)

__all__ = [
    'HoistRigSimError',
    'ModelDivergenceError',
    'ParameterError',
    'ParameterFileError',
]
