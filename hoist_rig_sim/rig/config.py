"""The rig's configuration (no ROS): every parameter and start option, checked together.

The model's, drive's, exciter's and sensor's parameters and the rig's start options (initial
length and amplitude, seed, the ideal exciter's derivative cutoff) are checked before any rig is
built, so that a refused value never costs a running rig.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import cast

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.limits import INITIAL_AMPLITUDE, check_initial_amplitude
from hoist_rig_sim.model.parameters import PARAMETER_NAMES, RigParameters, TravelParameters
from hoist_rig_sim.model.resolution import check_modes_resolved
from hoist_rig_sim.model.schema import ParameterSchema, field_schemas
from hoist_rig_sim.plant import AccelerometerParameters, DriveParameters, ExciterParameters
from hoist_rig_sim.rig.estimator import DERIVATIVE_CUTOFF

__all__ = [
    'DEFAULT_DERIVATIVE_CUTOFF',
    'INITIAL_LENGTH',
    'RIG_OPTION_SCHEMAS',
    'SEED',
    'RigConfig',
]

_PLANT_GROUPS = ('drive', 'exciter', 'accelerometer')
_OPTION_NAMES = ('initial_length', 'initial_amplitude', 'seed', 'ideal_exciter.derivative_cutoff')
_TRAVEL = {schema.name: schema for schema in field_schemas(TravelParameters, 'travel')}

#: The rig's start options (the simulator's ROS names; initial_amplitude is the model's
#: INITIAL_AMPLITUDE, derivative_cutoff the estimator's DERIVATIVE_CUTOFF). A start length must
#: lie within the travel limits in use, which `RigConfig` checks beyond the schema.
INITIAL_LENGTH = ParameterSchema(
    'initial_length',
    0.0,
    'rope length at rest at the start and after ~/reset; 0 = travel.min_length',
    0.0,
    _TRAVEL['travel.max_length'].maximum,
    unit='m',
    limit_note='the longest travel.max_length',
)
#: numpy's PCG64 takes any seed >= 0; -1 stands for fresh entropy (None in RigConfig).
SEED = ParameterSchema(
    'seed',
    0,
    'accelerometer noise seed; -1 = fresh entropy at start and reset',
    -1,
    2**31 - 1,
)
DEFAULT_DERIVATIVE_CUTOFF = cast(float, DERIVATIVE_CUTOFF.default)
RIG_OPTION_SCHEMAS = (INITIAL_LENGTH, INITIAL_AMPLITUDE, SEED, DERIVATIVE_CUTOFF)


@dataclass(frozen=True, kw_only=True)
class RigConfig:
    """Everything that defines the emulated rig.

    Attributes:
        rig: rope, car, gravity, model options, sensor placement, travel limits.
        drive: frequency converter, motor and sheave.
        exciter: the shaker at the rope's top.
        accelerometer: the sensor; its rate is the rig's sample rate.
        initial_length: rope length at rest at the start and after reset (m); None (or 0) for
            travel.min_length (the car at the top, where the paper's runs start).
        initial_amplitude: A0 (m) of the initial rope shape y(x, 0) = A0 sin(pi x / l), at rest;
            |A0| <= 0.1 l / pi at the start length (`model.limits.check_initial_amplitude`).
        seed: seed of the accelerometer's noise (same seed, same stream); None (or -1) for
            fresh entropy.
        derivative_cutoff: f_c (Hz) of the ideal exciter's derivative estimator.

    The options are checked by their schemas (RIG_OPTION_SCHEMAS), so a value is refused with
    the simulator's line.
    """

    rig: RigParameters = field(default_factory=RigParameters)
    drive: DriveParameters = field(default_factory=DriveParameters)
    exciter: ExciterParameters = field(default_factory=ExciterParameters)
    accelerometer: AccelerometerParameters = field(default_factory=AccelerometerParameters)
    initial_length: float | None = None
    initial_amplitude: float = 0.0
    seed: int | None = 0
    derivative_cutoff: float = DEFAULT_DERIVATIVE_CUTOFF

    def __post_init__(self) -> None:
        self._check_options()
        if self.initial_length is not None:
            self.rig.travel.check_length(self.initial_length, name='initial_length')
        # within the small-slope limit at the start length (model.limits): the rig would
        # otherwise start, and reset to, a rope outside its model
        amplitude = check_initial_amplitude(self.initial_amplitude, self.start_length)
        object.__setattr__(self, 'initial_amplitude', amplitude)
        check_modes_resolved(self.rig, self.accelerometer.rate, rate_name='accelerometer.rate')

    def _check_options(self) -> None:
        """initial_length, seed and derivative_cutoff by their schemas; 0 and -1 as None."""
        if self.initial_length is not None:
            length = INITIAL_LENGTH.check(self.initial_length)
            object.__setattr__(self, 'initial_length', length or None)
        if self.seed is not None:
            seed = SEED.check(self.seed)
            object.__setattr__(self, 'seed', None if seed == -1 else seed)
        object.__setattr__(
            self, 'derivative_cutoff', DERIVATIVE_CUTOFF.check(self.derivative_cutoff)
        )

    @classmethod
    def from_flat(cls, mapping: Mapping[str, object]) -> RigConfig:
        """Build the configuration from the rig_simulator's dotted ROS 2 parameter names.

        Args:
            mapping: any of the shared rig names (``rope.linear_density`` ...), ``drive.*``,
                ``exciter.*``, ``accelerometer.*`` and the options ``initial_length``
                (0 = travel.min_length), ``initial_amplitude``, ``seed`` (-1 = fresh entropy)
                and ``ideal_exciter.derivative_cutoff``; missing names keep their defaults.

        Raises:
            ParameterError: an unknown name or an invalid value, naming it.
        """
        groups: dict[str, dict[str, object]] = {name: {} for name in _PLANT_GROUPS}
        rig: dict[str, object] = {}
        options: dict[str, object] = {}
        for name, value in mapping.items():
            group = name.split('.', 1)[0]
            if group in _PLANT_GROUPS:
                groups[group][name] = value
            elif name in PARAMETER_NAMES:
                rig[name] = value
            elif name in _OPTION_NAMES:
                options[name] = value
            else:
                raise ParameterError(name, f'unknown rig_simulator parameter {name!r}')
        # The values are checked by RigConfig.__post_init__ (ParameterError).
        return cls(
            rig=RigParameters.from_flat(rig),
            drive=DriveParameters().with_overrides(groups['drive']),
            exciter=ExciterParameters().with_overrides(groups['exciter']),
            accelerometer=AccelerometerParameters().with_overrides(groups['accelerometer']),
            initial_length=cast(float, options.get('initial_length', INITIAL_LENGTH.default)),
            initial_amplitude=cast(float, options.get('initial_amplitude', 0.0)),
            seed=cast(int, options.get('seed', SEED.default)),
            derivative_cutoff=cast(
                float, options.get('ideal_exciter.derivative_cutoff', DEFAULT_DERIVATIVE_CUTOFF)
            ),
        )

    @property
    def start_length(self) -> float:
        """The rope length at rest at the start (m)."""
        if self.initial_length is None:
            return self.rig.travel.min_length
        return self.initial_length
