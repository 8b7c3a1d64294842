"""Numerical core of hoist_rig_sim: the Galerkin model of the hoisting rope (no ROS)."""

from hoist_rig_sim.errors import (
    HoistRigSimError,
    ModelDivergenceError,
    ParameterError,
    ParameterFileError,
)
from hoist_rig_sim.model.excitation import (
    Excitation,
    ExcitationSample,
    NoExcitation,
    SineExcitation,
)
from hoist_rig_sim.model.galerkin import RopeInputs, RopeModel, RopeState
from hoist_rig_sim.model.parameters import (
    PARAMETER_NAMES,
    CarParameters,
    ModelOptions,
    Nonlinearity,
    RigParameters,
    RopeParameters,
    SensorPlacement,
    TravelParameters,
    load_parameter_file,
)
from hoist_rig_sim.model.profiles import (
    ConstantLength,
    MotionProfile,
    MotionSample,
    SCurveProfile,
    TrapezoidalProfile,
    paper_down,
    paper_up,
)
from hoist_rig_sim.model.schemes import Integrator
from hoist_rig_sim.model.simulate import CSV_COLUMNS, SimulationResult, simulate

__all__ = [
    'CSV_COLUMNS',
    'PARAMETER_NAMES',
    'CarParameters',
    'ConstantLength',
    'Excitation',
    'ExcitationSample',
    'HoistRigSimError',
    'Integrator',
    'ModelDivergenceError',
    'ModelOptions',
    'MotionProfile',
    'MotionSample',
    'NoExcitation',
    'Nonlinearity',
    'ParameterError',
    'ParameterFileError',
    'RigParameters',
    'RopeInputs',
    'RopeModel',
    'RopeParameters',
    'RopeState',
    'SCurveProfile',
    'SensorPlacement',
    'SimulationResult',
    'SineExcitation',
    'TrapezoidalProfile',
    'TravelParameters',
    'load_parameter_file',
    'paper_down',
    'paper_up',
    'simulate',
]
