"""Parameter identification: the rig parameters that make the model match a recorded bag.

The model is replayed on the bag's own inputs exactly as `compare --against-model` replays it
(`analysis.replay.replay`, `sample_index`: the simulator's applied inputs, else the drive
feedback; the accelerometer model noise-free), and the error is compare's: the recorded
transverse acceleration minus the model's, at every IMU sample on the model's grid. A bounded
least-squares fit (scipy.optimize.least_squares, trust-region reflective) minimises its sum of
squares over the named parameters. Every model run is a Dask task (`studies.cluster`): the
recording goes to each worker once, the Jacobian's forward-difference columns run in parallel.

The fit works in scaled variables u = value / scale (scale: the start value, or the bounds'
width where the start is 0), so that a mass in kg and a modulus in Pa weigh alike. Standard
errors and correlations come from the Jacobian at the solution, J^T J scaled by the residual
variance: the residuals are the sensor noise and what the model cannot reproduce, not
independent samples, so these are the usual, optimistic, least-squares figures.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.analysis.recording import Recording
from hoist_rig_sim.analysis.replay import replay, sample_index
from hoist_rig_sim.errors import HoistRigSimError, ParameterError
from hoist_rig_sim.rig.simulation import RigConfig

__all__ = [
    'DEFAULT_BOUND_FACTOR',
    'Fit',
    'FitError',
    'FitProblem',
    'Stage',
    'compared',
    'default_values',
    'envelope',
    'fit',
    'parse_bounds',
]

FloatArray = NDArray[np.float64]
DEFAULT_BOUND_FACTOR = 4.0  # a positive start s without --bounds: s / 4 .. 4 s
# The stages of a fit (see `fit`): the objective, its forward-difference step in u (relative to
# the scale; the envelope's wider step steps over the ripple left of the phase) and the share of
# the run it compares.
STAGES = (
    ('envelope', 1e-2, 1.0),
    ('signal', 1e-3, 0.125),
    ('signal', 1e-3, 0.25),
    ('signal', 1e-3, 0.5),
    ('signal', 1e-3, 1.0),
)
MAX_EVALUATIONS = 60  # residual evaluations of the optimiser (each Jacobian adds one per name)
X_TOLERANCE = 1e-6  # relative change of u that ends the fit
F_TOLERANCE = 1e-8  # relative change of the sum of squares that ends it
ENVELOPE_WINDOW_S = 1.0  # s, the moving RMS of the first stage: a few beats of a passage


def default_values(config: RigConfig) -> dict[str, object]:
    """Every rig parameter name of `config` with its value (the simulator's flat names)."""
    return {
        **config.rig.to_flat(),
        **config.drive.to_flat(),
        **config.exciter.to_flat(),
        **config.accelerometer.to_flat(),
        'initial_amplitude': config.initial_amplitude,
        'ideal_exciter.derivative_cutoff': config.derivative_cutoff,
    }


@dataclass(frozen=True)
class FitProblem:
    """What to fit: the names, where they start, their bounds, and the rest of the rig.

    Attributes:
        names: the fitted parameters (flat rig names).
        start: their start values.
        lower, upper: their bounds (both accepted by the parameter schema).
        base: every other rig value the model runs with (the bag's, then the user's).
    """

    names: tuple[str, ...]
    start: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    base: Mapping[str, object]

    @classmethod
    def build(
        cls,
        names: Sequence[str],
        bounds: Mapping[str, tuple[float, float]],
        from_bag: Mapping[str, object],
        values: Mapping[str, object],
    ) -> FitProblem:
        """Check the names and bounds against the parameter schema, before any model run.

        The fitted parameters start from the user's values (--params-file, -p) where given,
        else the package's defaults, never from the bag's: a simulator's bag records the
        very values a fit is asked to find. Their bounds are --bounds, else start / 4 .. 4
        start (positive starts only).

        Raises:
            ParameterError: an empty or repeated name, a name that is not a real-valued rig
                parameter, bounds of a name not fitted, bounds the schema refuses, or a name
                without bounds whose start is not positive.
        """
        if not names:
            raise ParameterError('--fit', '--fit names no parameter')
        if len(set(names)) != len(names):
            raise ParameterError('--fit', f'--fit names a parameter twice: {",".join(names)}')
        stray = sorted(set(bounds) - set(names))
        if stray:
            raise ParameterError('--bounds', f'--bounds for {stray[0]}, which --fit does not name')
        defaults = default_values(RigConfig.from_flat(dict(values)))
        base = dict(from_bag) | dict(values)
        start, lower, upper = [], [], []
        for name in names:
            value = defaults.get(name)
            if isinstance(value, bool) or not isinstance(value, float):
                raise ParameterError(
                    '--fit', f'--fit {name}: not a real-valued rig parameter (see msg_docs)'
                )
            low, high = bounds.get(name, _default_bounds(name, value))
            for end in (low, high):  # the schema's ranges: a bound the model would refuse
                RigConfig.from_flat(base | {name: end})
            start.append(min(max(value, low), high))
            lower.append(low)
            upper.append(high)
        fitted = set(names)
        return cls(
            names=tuple(names),
            start=tuple(start),
            lower=tuple(lower),
            upper=tuple(upper),
            base={k: v for k, v in base.items() if k not in fitted},
        )

    @property
    def scale(self) -> FloatArray:
        """The unit of u per name: |start|, or the bounds' width where the start is 0."""
        start = np.array(self.start)
        width = np.array(self.upper) - np.array(self.lower)
        return np.where(start != 0.0, np.abs(start), width)

    def values(self, u: FloatArray) -> dict[str, float]:
        """The parameter values of the scaled variables u."""
        return {name: float(x) for name, x in zip(self.names, u * self.scale, strict=True)}


def _default_bounds(name: str, start: float) -> tuple[float, float]:
    if not start > 0.0:
        raise ParameterError(
            '--bounds', f'--bounds {name}=LO:HI is needed: its start {start!r} is not positive'
        )
    return start / DEFAULT_BOUND_FACTOR, start * DEFAULT_BOUND_FACTOR


def parse_bounds(texts: Sequence[str]) -> dict[str, tuple[float, float]]:
    """NAME=LO:HI, each once, LO < HI finite.

    Raises:
        ParameterError: named '--bounds', one line saying what is wrong.
    """
    bounds: dict[str, tuple[float, float]] = {}
    for text in texts:
        name, equals, span = text.partition('=')
        low_text, colon, high_text = span.partition(':')
        if not (equals and colon and name):
            raise ParameterError('--bounds', f'--bounds expects NAME=LO:HI, got {text!r}')
        try:
            low, high = float(low_text), float(high_text)
        except ValueError:
            raise ParameterError(
                '--bounds', f'--bounds {name}: LO and HI must be numbers, got {span!r}'
            ) from None
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise ParameterError(
                '--bounds', f'--bounds {name}: needs finite LO < HI, got {low!r}:{high!r}'
            )
        if name in bounds:
            raise ParameterError('--bounds', f'--bounds {name} given twice')
        bounds[name] = (low, high)
    return bounds


def compared(recording: Recording, values: Mapping[str, object]) -> FloatArray:
    """Compare's samples, (3, N): times (s from the rig's start), recorded and model values.

    The model with the rig `values` replayed on the recording's inputs, noise-free sensor; the
    IMU samples off the model's grid are left out, as compare leaves them out. The error
    compare reports is row 1 minus row 2 (m/s^2).

    Raises:
        HoistRigSimError: the model refused the values or diverged (its message).
    """
    config = RigConfig.from_flat(dict(values))
    model = replay(recording, config, sensor_noise=False)
    index = sample_index(model, recording.imu_stamp_ns)
    matched = index >= 1
    return np.vstack(
        [
            model.result.t[index[matched]],
            recording.transverse_acceleration[matched],
            model.sensor[index[matched], 1],
        ]
    )


def _evaluate(recording: Recording, values: Mapping[str, object]) -> FloatArray | str:
    """`compared`, or the model's message if it failed (a Dask task: errors travel as text)."""
    try:
        return compared(recording, values)
    except HoistRigSimError as error:
        return str(error)


def envelope(values: FloatArray, window: int) -> FloatArray:
    """Moving RMS over `window` samples (centred): the signal's amplitude, not its phase."""
    kernel = np.full(window, 1.0 / window)
    return np.sqrt(np.convolve(values**2, kernel, mode='same'))


@dataclass
class Fit:
    """A fit's outcome.

    Attributes:
        converged: the optimiser met a tolerance (else `reason` says why not).
        reason: the optimiser's message, or why the fit stopped.
        fitted, start, standard_error: per name (SI units of the parameter).
        correlation: per name, per name.
        normalised_rms_error: {'before', 'after'}: RMS error / RMS recorded (compare's figure).
        evaluations: model runs made; history: (values, normalised RMS error) per evaluation.
        stages: the envelope fit and the signal fit (see `fit`).
        t, recorded, model_before, model_after: the compared samples (s, m/s^2) for plots.
        at_bound: names whose fitted value lies on a bound.
    """

    converged: bool
    reason: str
    names: tuple[str, ...]
    start: dict[str, float]
    fitted: dict[str, float]
    standard_error: dict[str, float]
    correlation: dict[str, dict[str, float]]
    normalised_rms_error: dict[str, float]
    evaluations: int
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)
    stages: list[Stage] = field(default_factory=list)
    t: FloatArray = field(default_factory=lambda: np.zeros(0))
    recorded: FloatArray = field(default_factory=lambda: np.zeros(0))
    model_before: FloatArray = field(default_factory=lambda: np.zeros(0))
    model_after: FloatArray = field(default_factory=lambda: np.zeros(0))
    at_bound: list[str] = field(default_factory=list)

    def figures(self) -> dict[str, object]:
        """CONTRACT.md's JSON (`fitted`, `standard_error`, `normalised_rms_error`) and more."""
        return {
            'converged': self.converged,
            'reason': self.reason,
            'fitted': self.fitted,
            'standard_error': self.standard_error,
            'correlation': self.correlation,
            'normalised_rms_error': self.normalised_rms_error,
            'start': self.start,
            'at_bound': self.at_bound,
            'evaluations': self.evaluations,
            'stages': [vars(stage) for stage in self.stages],
            'samples': len(self.t),
        }


@dataclass(frozen=True)
class Stage:
    """One least-squares fit of a fit's two (see `fit`).

    Attributes:
        objective: 'envelope' or 'signal'.
        until: the last time compared (s from the rig's start).
        start, fitted: parameter values.
        evaluations: model runs; message: the optimiser's.
        converged: a tolerance was met.
    """

    objective: str
    until: float
    start: dict[str, float]
    fitted: dict[str, float]
    evaluations: int
    converged: bool
    message: str


class _Evaluator:
    """Model runs on the Dask client: many points at once, each one's samples kept."""

    def __init__(self, client: Any, recording: Recording, problem: FitProblem) -> None:
        self.client = client
        self.problem = problem
        self.recording = client.scatter(recording, broadcast=True, hash=False)
        self.count = 0
        self.history: list[tuple[dict[str, float], float]] = []
        self.known: dict[bytes, FloatArray] = {}

    def samples(self, points: Sequence[FloatArray]) -> list[FloatArray]:
        """Compared's (3, N) rows at each u, the new ones as parallel tasks.

        Raises:
            FitError: a model run failed (its message, with the values).
        """
        new = [u for u in points if u.tobytes() not in self.known]
        futures = [
            self.client.submit(
                _evaluate,
                self.recording,
                dict(self.problem.base) | self.problem.values(u),
                pure=False,
            )
            for u in new
        ]
        for u, outcome in zip(new, self.client.gather(futures), strict=True):
            values = self.problem.values(u)
            if isinstance(outcome, str):
                shown = ', '.join(f'{k}={v:.6g}' for k, v in values.items())
                raise FitError(f'the model failed at {shown}: {outcome}')
            self.count += 1
            self.history.append((values, _rms(outcome[1] - outcome[2]) / _rms(outcome[1])))
            self.known[u.tobytes()] = outcome
        return [self.known[u.tobytes()] for u in points]


class _Objective:
    """The residual vector of one stage and its forward-difference Jacobian (columns parallel)."""

    def __init__(
        self, evaluator: _Evaluator, kind: str, step: float, until: float, upper: FloatArray
    ) -> None:
        self.evaluator = evaluator
        self.kind = kind
        self.step = step
        self.until = until  # s: the samples compared
        self.upper = upper

    def residual_of(self, rows: FloatArray) -> FloatArray:
        error: FloatArray
        rows = rows[:, rows[0] <= self.until]
        if self.kind == 'signal':
            error = rows[1] - rows[2]
        else:
            window = max(1, round(ENVELOPE_WINDOW_S / float(np.median(np.diff(rows[0])))))
            error = envelope(rows[1], window) - envelope(rows[2], window)
        return error

    def residual(self, u: FloatArray) -> FloatArray:
        (rows,) = self.evaluator.samples([u])
        return self.residual_of(rows)

    def jacobian(self, u: FloatArray) -> FloatArray:
        points, steps = [u], []
        for j in range(len(u)):
            h = self.step * max(1.0, abs(float(u[j])))
            if u[j] + h > self.upper[j]:
                h = -h  # at the upper bound: backwards
            shifted = u.copy()
            shifted[j] += h
            points.append(shifted)
            steps.append(h)
        at_u, *others = (self.residual_of(rows) for rows in self.evaluator.samples(points))
        return np.column_stack(
            [(other - at_u) / h for other, h in zip(others, steps, strict=True)]
        )


class FitError(HoistRigSimError, RuntimeError):
    """A fit could not go on (a model run failed); the message says where and why."""


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def _least_squares(
    objective: _Objective, u0: FloatArray, lower: FloatArray, max_evaluations: int
) -> Any:
    from scipy.optimize import least_squares

    return least_squares(
        objective.residual,
        u0,
        jac=objective.jacobian,
        bounds=(lower, objective.upper),
        method='trf',
        x_scale=1.0,
        xtol=X_TOLERANCE,
        ftol=F_TOLERANCE,
        gtol=1e-10,
        max_nfev=max_evaluations,
    )


def fit(
    recording: Recording,
    problem: FitProblem,
    client: Any,
    *,
    max_evaluations: int = MAX_EVALUATIONS,
    progress: Callable[[str], None] | None = None,
) -> Fit:
    """Fit the problem's parameters to the recording, every model run a task on `client`.

    In stages (STAGES), each from where the last ended: compare's error of a lightly damped
    rope is a needle (a 2 % error of the car mass shifts the phase of a resonance passage of a
    few seconds by a cycle: the error is as large as the signal). So a first fit matches the
    signal's envelope (moving RMS over ENVELOPE_WINDOW_S, blind to the phase, nearly smooth in
    the parameters), then compare's error itself over the first 1/8 of the run, where the
    phase has had little time to drift, 1/4, 1/2 and the whole run.

    Raises:
        FitError: the model failed for some trial values (divergence, a refused value).
    """
    evaluator = _Evaluator(client, recording, problem)
    scale = problem.scale
    u0 = np.array(problem.start) / scale
    lower = np.array(problem.lower) / scale
    upper = np.array(problem.upper) / scale
    (first,) = evaluator.samples([u0])
    stages = []
    u = u0
    for kind, step, share in STAGES:
        until = float(first[0, 0] + share * (first[0, -1] - first[0, 0]))
        objective = _Objective(evaluator, kind, step, until, upper)
        used = evaluator.count
        solution = _least_squares(objective, u, lower, max_evaluations)
        converged = bool(solution.success and solution.status > 0)
        message = str(solution.message)
        if not converged and solution.status == 0:
            message = f'no tolerance met within {max_evaluations} evaluations'
        stages.append(
            Stage(kind, until, problem.values(u), problem.values(solution.x),
                  evaluator.count - used, converged, message)
        )  # fmt: skip
        if progress is not None:
            progress(f'{kind} fit: {problem.values(solution.x)}, {message}')
        u = solution.x
    (last,) = evaluator.samples([u])
    before, after = first[1] - first[2], last[1] - last[2]
    standard_error, correlation = _uncertainty(solution.jac / scale, after, problem.names)
    at_bound = [
        name
        for name, x, low, high in zip(problem.names, u, lower, upper, strict=True)
        if math.isclose(x, low, rel_tol=1e-9) or math.isclose(x, high, rel_tol=1e-9)
    ]
    signal_rms = _rms(first[1])
    return Fit(
        converged=stages[-1].converged,
        reason=stages[-1].message,
        names=problem.names,
        start=problem.values(u0),
        fitted=problem.values(u),
        standard_error=standard_error,
        correlation=correlation,
        normalised_rms_error={
            'before': _rms(before) / signal_rms,
            'after': _rms(after) / signal_rms,
        },
        evaluations=evaluator.count,
        history=evaluator.history,
        stages=stages,
        t=first[0],
        recorded=first[1],
        model_before=first[2],
        model_after=last[2],
        at_bound=at_bound,
    )


def _uncertainty(
    jacobian: FloatArray, residual: FloatArray, names: tuple[str, ...]
) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
    """Standard errors and correlations from J (per unit of each parameter) at the solution."""
    samples, count = jacobian.shape
    variance = float(residual @ residual) / max(1, samples - count)
    try:
        covariance = variance * np.linalg.inv(jacobian.T @ jacobian)
    except np.linalg.LinAlgError:
        covariance = np.full((count, count), np.nan)
    error = np.sqrt(np.abs(np.diag(covariance)))
    with np.errstate(invalid='ignore', divide='ignore'):
        correlation = covariance / np.outer(error, error)
    return (
        {name: float(error[i]) for i, name in enumerate(names)},
        {
            a: {b: float(correlation[i, j]) for j, b in enumerate(names)}
            for i, a in enumerate(names)
        },
    )
