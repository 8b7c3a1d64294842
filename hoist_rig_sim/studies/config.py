"""A study's YAML: base parameters, scenario, axes and metrics, read and checked before any run.

```yaml
name: resonance_map                  # optional, for titles
seed: 2015                           # the study seed: sampled axes and every case's seed
base:
  params_file: ../paper_rig.yaml     # optional; relative to this YAML; a list is merged in order
  parameters: {model.modes: 4}       # optional; dotted or nested names, the schema of `offline`
scenario:                            # offline's options, by the same schemas
  profile: down                      # down | up | constant
  excitation: {amplitude: 5.0e-4, frequency: 10.0}
axes:
  travel.max_speed: {linspace: [0.1, 0.55, 40]}
  excitation.frequency: {linspace: [5.0, 25.0, 25]}
```

An axis is a rig parameter (`car.mass`, `travel.max_speed`, ...) or a scenario option that can
vary per case (`SCENARIO_AXES`). A grid study gives each axis `values`, `linspace` or `logspace`
and runs every combination; a sampled study has a `sampling` block (`random`,
`latin_hypercube` or `sobol`, via SALib) and gives each axis a `range`. msg_docs/study.md is
the full reference.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import hashlib
import importlib
import json
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np

from hoist_rig_sim.errors import HoistRigSimError, ParameterError
from hoist_rig_sim.model.parameters import PARAMETER_SCHEMAS, load_parameter_file
from hoist_rig_sim.model.schema import ParameterSchema, format_number

__all__ = [
    'SAMPLING_METHODS',
    'SCENARIO_AXES',
    'Axis',
    'Sampling',
    'Scenario',
    'StudyConfig',
    'StudyConfigError',
    'StudyFileError',
    'UserMetric',
    'load_study',
]

SamplingMethod = Literal['random', 'latin_hypercube', 'sobol']
SAMPLING_METHODS: tuple[str, ...] = ('random', 'latin_hypercube', 'sobol')
PROFILES = ('down', 'up', 'constant')
SPEED_PROFILES = ('trapezoidal', 's_curve')
#: Scenario options that may be an axis, and the YAML key of each in `scenario:`.
SCENARIO_AXES: dict[str, tuple[str, ...]] = {
    'excitation.amplitude': ('excitation', 'amplitude'),
    'excitation.frequency': ('excitation', 'frequency'),
    'initial_amplitude': ('initial_amplitude',),
    'length': ('length',),
    'profile': ('profile',),
    'speed_profile': ('speed_profile',),
}
_NUMERIC_SCENARIO_AXES = (
    'excitation.amplitude',
    'excitation.frequency',
    'initial_amplitude',
    'length',
)
_TOP_KEYS = ('name', 'seed', 'base', 'scenario', 'axes', 'sampling', 'metrics', 'batch_size')
_SCENARIO_KEYS = (
    'profile', 'length', 'speed_profile', 'excitation', 'initial_amplitude', 'duration', 'rate',
)  # fmt: skip
_GRID_KINDS = ('values', 'linspace', 'logspace')
MAX_BATCH_SIZE = 10_000


class StudyConfigError(ParameterError):
    """A value of the study's YAML is refused (exit 1); `name` is what is wrong (an axis...)."""


class StudyFileError(HoistRigSimError):
    """The study's YAML cannot be read or is not YAML at all (a usage error, exit 2)."""


@dataclass(frozen=True)
class Scenario:
    """The offline scenario of every case, as `offline`'s options (SI units).

    Attributes:
        profile: 'down' (travel.min_length -> max_length), 'up' or 'constant'.
        length: the rope length of 'constant' (m); None: travel.min_length.
        speed_profile: 'trapezoidal' (the paper) or 's_curve'.
        excitation_amplitude: A of e(t) = A sin(2 pi F t) (m); 0: no excitation.
        excitation_frequency: F (Hz).
        initial_amplitude: A0 of y(x, 0) = A0 sin(pi x / l(0)) (m).
        duration: end time (s); None: each case's motion plus 1 s.
        rate: sample rate (Hz).
    """

    profile: str = 'down'
    length: float | None = None
    speed_profile: str = 'trapezoidal'
    excitation_amplitude: float = 0.0
    excitation_frequency: float = 0.5
    initial_amplitude: float = 0.0
    duration: float | None = None
    rate: float = 1000.0


@dataclass(frozen=True)
class Axis:
    """One swept name and its values (grid) or its range (sampled).

    Attributes:
        name: a rig parameter or a `SCENARIO_AXES` name, the results' column.
        values: the grid's values, in order (empty for a sampled axis).
        low: lower bound of a sampled axis.
        high: upper bound of a sampled axis.
        log: a sampled axis is uniform in log(value).
    """

    name: str
    values: tuple[Any, ...] = ()
    low: float = math.nan
    high: float = math.nan
    log: bool = False


@dataclass(frozen=True)
class Sampling:
    """How a sampled study draws its cases: `method`, `samples` (Sobol: base samples N)."""

    method: SamplingMethod
    samples: int


@dataclass(frozen=True)
class UserMetric:
    """A metric of the user's, `module:function`; its column is the function's name."""

    target: str

    @property
    def name(self) -> str:
        """The results' column of the metric."""
        return self.target.rsplit(':', 1)[1].rsplit('.', 1)[-1]

    def load(self) -> Any:
        """The function `f(run, case) -> float` (raises StudyConfigError if not importable)."""
        module_name, _, attribute = self.target.partition(':')
        try:
            target: Any = importlib.import_module(module_name)
            for part in attribute.split('.'):
                target = getattr(target, part)
        except (ImportError, AttributeError) as error:
            raise StudyConfigError(
                'metrics', f'metrics: cannot load {self.target}: {error}'
            ) from None
        if not callable(target):
            raise StudyConfigError('metrics', f'metrics: {self.target} is not callable')
        return target


@dataclass(frozen=True)
class StudyConfig:
    """A study, read and checked (`load_study`); the cases are made by `studies.cases`.

    Attributes:
        path: the YAML file.
        name: the study's name.
        seed: the study seed (sampled axes; case seeds).
        base: the base rig parameters, dotted names (files then inline values).
        scenario: the scenario of every case before the axes apply.
        axes: the swept names, in the YAML's order.
        sampling: the sampling of a sampled study; None for a grid.
        metrics: the user's metrics.
        batch_size: cases per Dask task; None: chosen from the cases' cost.
        digest: SHA-256 of what defines the cases (a resumed study must match it).
    """

    path: Path
    name: str
    seed: int
    base: dict[str, object]
    scenario: Scenario
    axes: tuple[Axis, ...]
    sampling: Sampling | None = None
    metrics: tuple[UserMetric, ...] = ()
    batch_size: int | None = None
    digest: str = field(default='', compare=False)

    @property
    def is_grid(self) -> bool:
        """True for a full-factorial grid (no sampling block)."""
        return self.sampling is None


def load_study(path: str | Path) -> StudyConfig:
    """Read and check a study's YAML (no case runs).

    Raises:
        StudyFileError: the file cannot be read or is not YAML (exit 2).
        StudyConfigError, ParameterError: a refused value, named in one line (exit 1).
    """
    path = Path(path)
    document = _read_yaml(path)
    if not isinstance(document, dict):
        raise StudyConfigError('study', f'{path}: expected a mapping with `axes`, got text')
    _refuse_unknown(document, _TOP_KEYS, where='study')
    seed = _integer(document.get('seed', 0), 'seed', minimum=0)
    base = _base_parameters(document.get('base') or {}, path.parent)
    scenario = _scenario(document.get('scenario') or {})
    sampling = _sampling(document.get('sampling'))
    axes = _axes(document.get('axes'), sampled=sampling is not None)
    metrics = _metrics(document.get('metrics') or [])
    batch_size = document.get('batch_size')
    if batch_size is not None:
        batch_size = _integer(batch_size, 'batch_size', minimum=1, maximum=MAX_BATCH_SIZE)
    config = StudyConfig(
        path=path,
        name=str(document.get('name') or path.stem),
        seed=seed,
        base=base,
        scenario=scenario,
        axes=axes,
        sampling=sampling,
        metrics=metrics,
        batch_size=batch_size,
    )
    return _with_digest(config)


def _read_yaml(path: Path) -> object:
    import yaml

    try:
        text = path.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, 'strerror', None) or str(error)
        raise StudyFileError(f'{path}: cannot read: {reason}') from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(error, 'problem', None) or ' '.join(str(error).split())
        raise StudyFileError(f'{path}: not valid YAML{where}: {problem}') from None


def _refuse_unknown(mapping: Mapping[str, object], known: Sequence[str], *, where: str) -> None:
    for key in mapping:
        if key not in known:
            raise StudyConfigError(
                str(key), f'{where}: unknown key {key!r}; known: {", ".join(known)}'
            )


def _integer(value: object, name: str, *, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise StudyConfigError(name, f'{name} must be an integer, got {value!r}')
    if value < minimum or (maximum is not None and value > maximum):
        bounds = f'>= {minimum}' if maximum is None else f'within [{minimum}, {maximum}]'
        raise StudyConfigError(name, f'{name} must be {bounds}, got {value}')
    return value


def _base_parameters(base: object, folder: Path) -> dict[str, object]:
    if not isinstance(base, dict):
        raise StudyConfigError('base', 'base: expected a mapping (params_file, parameters)')
    _refuse_unknown(base, ('params_file', 'parameters'), where='base')
    files = base.get('params_file') or []
    values: dict[str, object] = {}
    for name in [files] if isinstance(files, str) else list(files):
        file_path = Path(str(name))
        values.update(load_parameter_file(file_path if file_path.is_absolute() else folder / name))
    inline = base.get('parameters') or {}
    if not isinstance(inline, dict):
        raise StudyConfigError('base.parameters', 'base.parameters: expected a mapping')
    values.update(_flatten(inline))
    from hoist_rig_sim.model.parameters import RigParameters

    RigParameters.from_flat(values)  # every name and value by the schema of `offline`
    return values


def _flatten(nested: Mapping[Any, Any], prefix: str = '') -> dict[str, object]:
    flat: dict[str, object] = {}
    for key, value in nested.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def _scenario(raw: object) -> Scenario:
    if not isinstance(raw, dict):
        raise StudyConfigError('scenario', 'scenario: expected a mapping')
    _refuse_unknown(raw, _SCENARIO_KEYS, where='scenario')
    excitation = raw.get('excitation') or {}
    if not isinstance(excitation, dict):
        raise StudyConfigError('scenario.excitation', 'scenario.excitation: expected a mapping')
    _refuse_unknown(excitation, ('amplitude', 'frequency'), where='scenario.excitation')
    values = {key: raw[key] for key in _SCENARIO_KEYS if key in raw and key != 'excitation'}
    values.update({f'excitation_{key}': value for key, value in excitation.items()})
    scenario = Scenario(**values)
    from hoist_rig_sim.studies.scenario import check_scenario

    check_scenario(scenario)
    return scenario


def _sampling(raw: object) -> Sampling | None:
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise StudyConfigError('sampling', 'sampling: expected a mapping (method, samples)')
    _refuse_unknown(raw, ('method', 'samples'), where='sampling')
    method = raw.get('method')
    if method not in SAMPLING_METHODS:
        raise StudyConfigError(
            'sampling.method',
            f'sampling.method must be one of {", ".join(SAMPLING_METHODS)}, got {method!r}',
        )
    samples = _integer(raw.get('samples'), 'sampling.samples', minimum=1)
    if method == 'sobol' and samples & (samples - 1):
        raise StudyConfigError(
            'sampling.samples', f'sampling.samples of sobol must be a power of 2, got {samples}'
        )
    return Sampling(method=method, samples=samples)


def axis_schema(name: str) -> ParameterSchema | None:
    """The rig parameter's schema of an axis, None for a scenario axis (raises if neither)."""
    if name in PARAMETER_SCHEMAS:
        return PARAMETER_SCHEMAS[name]
    if name in SCENARIO_AXES:
        return None
    known = ', '.join([*PARAMETER_SCHEMAS, *SCENARIO_AXES])
    raise StudyConfigError(name, f'axis {name!r}: unknown parameter; known: {known}')


def _axes(raw: object, *, sampled: bool) -> tuple[Axis, ...]:
    if not isinstance(raw, dict) or not raw:
        raise StudyConfigError('axes', 'axes: expected a mapping of at least one name to values')
    axes = []
    for name, spec in raw.items():
        name = str(name)
        schema = axis_schema(name)
        if not isinstance(spec, dict) or len(spec) != 1:
            kinds = 'range' if sampled else ' | '.join(_GRID_KINDS)
            raise StudyConfigError(name, f'axis {name}: expected one of {{{kinds}: ...}}')
        ((kind, argument),) = spec.items()
        if sampled:
            axes.append(_sampled_axis(name, kind, argument, schema))
        else:
            axes.append(_grid_axis(name, kind, argument, schema))
    return tuple(axes)


def _grid_axis(name: str, kind: str, argument: object, schema: ParameterSchema | None) -> Axis:
    if kind not in _GRID_KINDS:
        raise StudyConfigError(
            name,
            f'axis {name}: {kind!r} needs a sampling block; a grid axis has '
            f'{", ".join(_GRID_KINDS)}',
        )
    if kind == 'values':
        if not isinstance(argument, list) or not argument:
            raise StudyConfigError(name, f'axis {name}: values must be a non-empty list')
        values = tuple(argument)
    else:
        values = _spaced(name, kind, argument)
        if schema is not None and schema.kind is int:
            raise StudyConfigError(name, f'axis {name}: an integer parameter takes values')
    if schema is None and name in _NUMERIC_SCENARIO_AXES:  # offline's options are reals
        values = tuple(_real(value) for value in values)
    if len(set(map(repr, values))) != len(values):
        raise StudyConfigError(name, f'axis {name}: repeated values')
    return Axis(name=name, values=tuple(_checked(name, value, schema) for value in values))


def _real(value: object) -> object:
    """An integer as a float (a YAML `10`); other values as they are, for the case's check."""
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _spaced(name: str, kind: str, argument: object) -> tuple[float, ...]:
    if (
        not isinstance(argument, list)
        or len(argument) != 3
        or not all(isinstance(item, int | float) for item in argument)
        or isinstance(argument[2], bool)
        or not isinstance(argument[2], int)
        or argument[2] < 1
    ):
        raise StudyConfigError(name, f'axis {name}: {kind} expects [start, stop, count >= 1]')
    start, stop, count = float(argument[0]), float(argument[1]), int(argument[2])
    if kind == 'logspace':
        if start <= 0.0 or stop <= 0.0:
            raise StudyConfigError(name, f'axis {name}: logspace needs start and stop > 0')
        return tuple(np.geomspace(start, stop, count).tolist())
    return tuple(np.linspace(start, stop, count).tolist())


def _sampled_axis(name: str, kind: str, argument: object, schema: ParameterSchema | None) -> Axis:
    if kind not in ('range', 'log_range'):
        raise StudyConfigError(
            name,
            f'axis {name}: a sampled study gives each axis range: [low, high] or '
            f'log_range: [low, high], got {kind!r}',
        )
    if schema is None and name not in _NUMERIC_SCENARIO_AXES:
        raise StudyConfigError(name, f'axis {name}: not a number; sample it as a grid axis')
    if schema is not None and schema.kind is not float:
        raise StudyConfigError(name, f'axis {name}: only real parameters can be sampled')
    if (
        not isinstance(argument, list)
        or len(argument) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in argument)
        or not argument[0] < argument[1]
    ):
        raise StudyConfigError(name, f'axis {name}: {kind} expects [low, high] with low < high')
    low, high = (float(_checked(name, value, schema)) for value in argument)
    if kind == 'log_range' and low <= 0.0:
        raise StudyConfigError(name, f'axis {name}: log_range needs low > 0')
    return Axis(name=name, low=low, high=high, log=kind == 'log_range')


def _checked(name: str, value: object, schema: ParameterSchema | None) -> Any:
    """The value by the parameter's schema (scenario axes: checked with the whole case)."""
    if schema is None:
        return value
    try:
        return schema.check(value)
    except ParameterError as error:
        raise StudyConfigError(name, f'axis {name}: {error}') from None


def _metrics(raw: object) -> tuple[UserMetric, ...]:
    if not isinstance(raw, list) or not all(isinstance(item, str) for item in raw):
        raise StudyConfigError('metrics', "metrics: expected a list of 'module:function'")
    metrics = []
    for target in raw:
        if ':' not in target or not all(target.partition(':')[::2]):
            raise StudyConfigError('metrics', f"metrics: {target!r} is not 'module:function'")
        metric = UserMetric(target)
        metric.load()
        metrics.append(metric)
    return tuple(metrics)


def _with_digest(config: StudyConfig) -> StudyConfig:
    described = {
        'seed': config.seed,
        'base': {name: repr(value) for name, value in sorted(config.base.items())},
        'scenario': repr(config.scenario),
        'axes': [repr(axis) for axis in config.axes],
        'sampling': repr(config.sampling),
        'metrics': [metric.target for metric in config.metrics],
        'batch_size': config.batch_size,
    }
    text = json.dumps(described, sort_keys=True)
    digest = hashlib.sha256(text.encode()).hexdigest()
    return StudyConfig(**{**config.__dict__, 'digest': digest})


def describe_value(value: object) -> str:
    """A value as the refusals print it."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return format_number(value)
    return repr(value)
