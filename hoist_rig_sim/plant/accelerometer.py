"""The micro-accelerometer on the rope: true specific force in, noisy MEMS samples out.

Frame (CONTRACT.md): x down along the rope, y transverse in the excitation plane, z completes
the right-handed frame. An accelerometer measures the specific force f = a - g_vec, where a is
the acceleration of the sensor and g_vec the gravity vector. With x pointing down, g_vec =
(+g, 0, 0), so

    f_x = a_x - g,   f_y = a_y,   f_z = 0,

with a_x = dv/dt the axial acceleration of the rope (positive when speeding up downwards) and
a_y the transverse material acceleration of the rope at the sensor. At rest f_x = -g: the
sensor feels the support pushing it up, which is -9.81 m/s^2 along a down-pointing x.
:func:`specific_force` builds this vector, optionally rotated by the rope's slope at the
sensor (the sensor's axes follow the rope's tangent).

Each output sample goes through, in order:

1. anti-alias low-pass: a 2nd-order Butterworth at ``anti_alias_cutoff``, a digital biquad on
   the sample stream (bilinear transform prewarped at the cutoff, as the digital filters of
   MEMS parts with an ODR-linked bandwidth), started at the steady state of the first sample;
2. Gazebo's GaussianNoiseModel (gz-sensors), per axis, with its semantics and names: white
   noise N(mean, stddev) per sample; a turn-on bias drawn N(bias_mean, bias_stddev) and negated
   with probability 1/2; when dynamic_bias_stddev and dynamic_bias_correlation_time are both
   > 0, that same bias evolves as a first-order Gauss-Markov process,
   b <- exp(-dt/tau) b + N(0, sigma_b sqrt(tau/2 (1 - exp(-2 dt/tau)))), dt = time since the
   previous sample (0 for the first); its stationary variance is sigma_b^2 tau / 2;
3. saturation at +/- measurement_range;
4. quantisation: rounding to a multiple of ``precision`` (gz's ``precision``), halves away
   from zero.

The white noise is specified by its density n (m/s^2/sqrt(Hz)), with stddev = n sqrt(rate),
the convention of Kalibr and of gz-sensors' own IMU tests; the two-sided PSD of the samples is
then n^2. A datasheet density (one-sided) would give stddev = n sqrt(rate / 2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.schema import check_fields
from hoist_rig_sim.model.schema import schema_metadata as _meta
from hoist_rig_sim.plant import _checks, _kernels
from hoist_rig_sim.plant.compiled_form import CompiledForm

__all__ = [
    'STANDARD_GRAVITY',
    'Accelerometer',
    'AccelerometerParameters',
    'specific_force',
]

STANDARD_GRAVITY = 9.80665
"""g0 (m/s^2), the unit 'g' of datasheets; the rig's own gravity is RigParameters.gravity."""

_ADXL355_RANGE = 8.192 * STANDARD_GRAVITY  # +/- 8 g range of the ADXL355
_ADXL355_BITS = 20
_CHUNK = 4096  # rows of normal variates drawn at once: 3 white + 3 bias-drive per row

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class AccelerometerParameters(_checks.FlatParameters):
    """The accelerometer (ROS names ``accelerometer.<field>``).

    The defaults are ADXL355-class figures (low-noise 3-axis MEMS, +/- 8 g range with 20-bit
    output, 25 ug/sqrt(Hz), digital low-pass at ODR/4) at 1 kHz: the order of magnitude of a
    datasheet, not a calibration. Bias and its drift are off by default (the sensor is zeroed
    at rest before a run); set them from the part's Allan deviation.

    Attributes:
        rate: output sample rate (Hz).
        anti_alias_cutoff: -3 dB frequency of the low-pass (Hz), < rate / 2; 0 disables it.
        noise_density: white noise density n (m/s^2/sqrt(Hz)), stddev = n sqrt(rate).
        noise_mean: gz ``mean``: mean of the white noise (m/s^2).
        bias_mean: gz ``bias_mean``: mean of the turn-on bias (m/s^2), sign randomised.
        bias_stddev: gz ``bias_stddev``: spread of the turn-on bias (m/s^2).
        dynamic_bias_stddev: gz ``dynamic_bias_stddev`` sigma_b (m/s^2/sqrt(s)): drives the
            Gauss-Markov bias, stationary stddev sigma_b sqrt(tau / 2).
        dynamic_bias_correlation_time: gz ``dynamic_bias_correlation_time`` tau (s).
        measurement_range: full scale, saturation at +/- this (m/s^2).
        precision: gz ``precision``: quantisation step, one LSB (m/s^2); 0 disables it.
    """

    PREFIX: ClassVar[str] = 'accelerometer'

    rate: float = field(default=1000.0, metadata=_meta('Hz', 'output sample rate', 1.0, 1e5))
    anti_alias_cutoff: float = field(
        default=250.0, metadata=_meta('Hz', 'anti-alias low-pass cutoff, 0 disables', 0.0, 5e4)
    )
    noise_density: float = field(
        default=25e-6 * STANDARD_GRAVITY,
        metadata=_meta(
            'm/s^2/sqrt(Hz)', 'white noise density, stddev = density sqrt(rate)', 0.0, 10.0
        ),
    )
    noise_mean: float = field(
        default=0.0, metadata=_meta('m/s^2', 'gz mean of the noise', -1e3, 1e3)
    )
    bias_mean: float = field(default=0.0, metadata=_meta('m/s^2', 'gz bias_mean', -1e3, 1e3))
    bias_stddev: float = field(default=0.0, metadata=_meta('m/s^2', 'gz bias_stddev', 0.0, 1e3))
    dynamic_bias_stddev: float = field(
        default=0.0, metadata=_meta('m/s^2/sqrt(s)', 'gz dynamic_bias_stddev', 0.0, 1e3)
    )
    dynamic_bias_correlation_time: float = field(
        default=0.0, metadata=_meta('s', 'gz dynamic_bias_correlation_time', 0.0, 1e6)
    )
    measurement_range: float = field(
        default=_ADXL355_RANGE, metadata=_meta('m/s^2', 'full scale, saturation at +/-', 1e-3, 1e5)
    )
    precision: float = field(
        default=2.0 * _ADXL355_RANGE / 2**_ADXL355_BITS,
        metadata=_meta('m/s^2', 'quantisation step (LSB), 0 disables', 0.0, 1e3),
    )

    def __post_init__(self) -> None:
        check_fields(self, 'accelerometer')  # ranges of the schema, shared with the nodes
        _checks.set_field(self, 'rate', _checks.positive('accelerometer.rate', self.rate))
        for name in (
            'anti_alias_cutoff',
            'noise_density',
            'bias_stddev',
            'dynamic_bias_stddev',
            'dynamic_bias_correlation_time',
            'precision',
        ):
            value = _checks.non_negative(f'accelerometer.{name}', getattr(self, name))
            _checks.set_field(self, name, value)
        for name in ('noise_mean', 'bias_mean'):
            value = _checks.real(f'accelerometer.{name}', getattr(self, name))
            _checks.set_field(self, name, value)
        value = _checks.positive('accelerometer.measurement_range', self.measurement_range)
        _checks.set_field(self, 'measurement_range', value)
        if self.anti_alias_cutoff >= self.rate / 2.0:
            raise ParameterError(
                'accelerometer.anti_alias_cutoff',
                f'accelerometer.anti_alias_cutoff must be < rate / 2 ({self.rate / 2.0!r} Hz), '
                f'got {self.anti_alias_cutoff!r}',
            )
        if self.precision >= self.measurement_range:
            raise ParameterError(
                'accelerometer.precision',
                'accelerometer.precision must be < measurement_range '
                f'({self.measurement_range!r} m/s^2), got {self.precision!r}',
            )

    @property
    def stddev(self) -> float:
        """Gazebo's ``stddev``: white noise per sample, noise_density sqrt(rate) (m/s^2)."""
        return self.noise_density * math.sqrt(self.rate)

    @property
    def dynamic_bias_enabled(self) -> bool:
        """True when the Gauss-Markov drift runs (both its parameters > 0, as in gz)."""
        return self.dynamic_bias_stddev > 0.0 and self.dynamic_bias_correlation_time > 0.0

    @property
    def dynamic_bias_variance(self) -> float:
        """Stationary variance sigma_b^2 tau / 2 of the drifting bias ((m/s^2)^2)."""
        if not self.dynamic_bias_enabled:
            return 0.0
        return self.dynamic_bias_stddev**2 * self.dynamic_bias_correlation_time / 2.0

    @property
    def measurement_variance(self) -> float:
        """Per-sample error variance: white noise plus quantisation, stddev^2 + LSB^2 / 12.

        The bias is a slowly varying offset, not sample-to-sample noise, and is not included.
        """
        return self.stddev**2 + self.precision**2 / 12.0

    @classmethod
    def from_gazebo(
        cls,
        *,
        rate: float,
        mean: float = 0.0,
        stddev: float = 0.0,
        bias_mean: float = 0.0,
        bias_stddev: float = 0.0,
        dynamic_bias_stddev: float = 0.0,
        dynamic_bias_correlation_time: float = 0.0,
        precision: float = 0.0,
        **others: float,
    ) -> AccelerometerParameters:
        """Build parameters from the values of a gz-sensors ``<noise>`` element.

        Gazebo has no anti-alias filter: it is off here unless ``anti_alias_cutoff`` is given.
        Saturation and the range stay those of AccelerometerParameters unless given.

        Args:
            rate: the sensor's update rate (Hz), which fixes noise_density = stddev / sqrt(rate).
            mean: gz mean (m/s^2).
            stddev: gz stddev (m/s^2).
            bias_mean: gz bias_mean (m/s^2).
            bias_stddev: gz bias_stddev (m/s^2).
            dynamic_bias_stddev: gz dynamic_bias_stddev.
            dynamic_bias_correlation_time: gz dynamic_bias_correlation_time (s).
            precision: gz precision (m/s^2).
            others: any other field of AccelerometerParameters.
        """
        rate = _checks.positive('accelerometer.rate', rate)
        stddev = _checks.non_negative('accelerometer.stddev', stddev)
        others.setdefault('anti_alias_cutoff', 0.0)
        return cls(
            rate=rate,
            noise_density=stddev / math.sqrt(rate),
            noise_mean=mean,
            bias_mean=bias_mean,
            bias_stddev=bias_stddev,
            dynamic_bias_stddev=dynamic_bias_stddev,
            dynamic_bias_correlation_time=dynamic_bias_correlation_time,
            precision=precision,
            **others,
        )


def specific_force(
    *,
    axial_acceleration: float,
    transverse_acceleration: float,
    gravity: float,
    slope: float = 0.0,
) -> tuple[float, float, float]:
    """True specific force on the sensor axes (x down the rope, y transverse).

    Args:
        axial_acceleration: a = dv/dt of the rope (m/s^2), positive speeding up downwards.
        transverse_acceleration: transverse material acceleration of the rope (m/s^2).
        gravity: g (m/s^2).
        slope: rope slope y_x at the sensor (1); the sensor's x axis follows the rope's
            tangent, turned by atan(slope) from the vertical. 0 keeps the axes vertical.

    Returns:
        (f_x, f_y, f_z) (m/s^2); at rest (0 slope) (-g, 0, 0).
    """
    f_x = axial_acceleration - gravity
    f_y = transverse_acceleration
    if slope == 0.0:
        return f_x, f_y, 0.0
    norm = math.hypot(1.0, slope)
    cos, sin = 1.0 / norm, slope / norm
    return cos * f_x + sin * f_y, cos * f_y - sin * f_x, 0.0


class Accelerometer(CompiledForm):
    """The accelerometer, one call per output sample, repeatable from its seed.

    A validated view of the compiled sensor (`hoist_rig_sim.plant._kernels`): its state lives
    in a float64 vector that the rig's compiled sample advances too. The normal variates come
    from numpy's PCG64 generator, drawn in blocks of 4096 rows (3 white + 3 bias-drive normals
    per sample) into a buffer that the compiled code reads one row per sample.
    """

    def __init__(self, params: AccelerometerParameters, *, seed: int | None = None) -> None:
        """Set up the sensor.

        Args:
            params: accelerometer parameters.
            seed: seed of the PCG64 generator; the same seed gives the same noise stream.
                None draws fresh entropy (not repeatable).
        """
        self._params = params
        constants = np.zeros(_kernels.ACCELEROMETER_PARAMETERS)
        constants[_kernels.AP_STDDEV] = params.stddev
        constants[_kernels.AP_MEAN] = params.noise_mean
        constants[_kernels.AP_RANGE] = params.measurement_range
        constants[_kernels.AP_PRECISION] = params.precision
        constants[_kernels.AP_DYNAMIC] = 1.0 if params.dynamic_bias_enabled else 0.0
        constants[_kernels.AP_TAU] = params.dynamic_bias_correlation_time
        constants[_kernels.AP_SIGMA_B] = params.dynamic_bias_stddev
        biquad = _butterworth(params.anti_alias_cutoff, params.rate)
        if biquad is not None:
            constants[_kernels.AP_FILTER] = 1.0
            constants[_kernels.AP_B0 : _kernels.AP_A2 + 1] = biquad
        self._constants = constants
        self._state = np.zeros(_kernels.ACCELEROMETER_STATE)
        self._normals = np.empty((_CHUNK, _kernels.NORMALS_PER_ROW))
        self._forces = np.empty(3)  # work space of measure()
        self._out = np.empty(3)
        self._seed = seed
        self.reset()

    @property
    def params(self) -> AccelerometerParameters:
        """Accelerometer parameters."""
        return self._params

    @property
    def sample_period(self) -> float:
        """1 / rate (s)."""
        return 1.0 / self._params.rate

    @property
    def bias(self) -> tuple[float, float, float]:
        """Current bias of each axis (m/s^2): turn-on bias, drifting if enabled."""
        x, y, z = self._state[_kernels.AS_BIAS : _kernels.AS_BIAS + 3].tolist()
        return x, y, z

    @property
    def linear_acceleration_covariance(self) -> tuple[float, ...]:
        """Row-major 3x3 covariance for sensor_msgs/Imu ((m/s^2)^2).

        Diagonal, AccelerometerParameters.measurement_variance on each axis.
        """
        v = self._params.measurement_variance
        return (v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v)

    def reset(self, *, seed: int | None = None) -> None:
        """Back to the state after construction: the stream restarts from the seed.

        Args:
            seed: a new seed; None keeps the constructor's (a None seed draws new entropy).
        """
        if seed is not None:
            self._seed = seed
        self._rng = np.random.Generator(np.random.PCG64(self._seed))
        state = self._state
        state[:] = 0.0
        state[_kernels.AS_BIAS : _kernels.AS_BIAS + 3] = [self._turn_on_bias() for _ in range(3)]
        state[_kernels.AS_NEXT_ROW] = _CHUNK  # the first sample draws the first block
        state[_kernels.AS_LAST_DT] = -1.0
        state[_kernels.AS_PHI] = 1.0

    def measure(
        self, t: float, true_specific_force: Sequence[float]
    ) -> tuple[float, float, float]:
        """One output sample.

        Args:
            t: sample time (s), not earlier than the previous sample's; the bias drift
                advances by the time since the previous sample (0 for the first).
            true_specific_force: (f_x, f_y, f_z) on the sensor axes (m/s^2).

        Returns:
            The measured (a_x, a_y, a_z) (m/s^2): filtered, noisy, saturated, quantised.

        Raises:
            ParameterError: named 't' or 'true_specific_force' for a bad input.
        """
        t = self._check_time(t)
        f_x, f_y, f_z = _check_force(true_specific_force)
        out = self._out
        while _kernels.accelerometer_measure(
            self._constants, self._state, self._normals, t, f_x, f_y, f_z, out
        ):
            self.refill_normals()
        x, y, z = out.tolist()
        return x, y, z

    def measure_block(self, t: ArrayLike, true_specific_force: ArrayLike) -> FloatArray:
        """Many output samples at once; the same stream as calling measure() for each.

        Args:
            t: sample times (s), shape (N,), non-decreasing and not before the last sample.
            true_specific_force: shape (N, 3) (m/s^2).

        Returns:
            Measured accelerations, shape (N, 3) (m/s^2).
        """
        times = np.ascontiguousarray(t, dtype=float)
        forces = np.ascontiguousarray(true_specific_force, dtype=float)
        count = times.shape[0] if times.ndim == 1 else -1
        if forces.shape != (count, 3):
            raise ParameterError(
                'true_specific_force',
                f'true_specific_force must have shape (N, 3) for N = len(t), got {forces.shape}',
            )
        out = np.empty((count, 3))
        if count == 0:
            return out
        if not np.all(np.isfinite(forces)):
            raise ParameterError('true_specific_force', 'true_specific_force must be finite')
        if not np.all(np.isfinite(times)):
            raise ParameterError('t', 't must be finite')
        if np.any(np.diff(times) < 0.0) or self._is_before_last(float(times[0])):
            raise ParameterError('t', 't must not go backwards')
        done = 0
        while True:
            done = _kernels.accelerometer_block(
                self._constants, self._state, self._normals, times, forces, out, done
            )
            if done == count:
                return out
            self.refill_normals()

    @property
    def kernel_normals(self) -> FloatArray:
        """The buffer of standard normal draws the compiled measurement takes, row by row."""
        return self._normals

    # -- internals ---------------------------------------------------------------------------

    def _turn_on_bias(self) -> float:
        """As gz GaussianNoiseModel::Load: N(bias_mean, bias_stddev), negated with p = 1/2."""
        bias = float(self._rng.normal(self._params.bias_mean, self._params.bias_stddev))
        if self._rng.uniform() < 0.5:
            bias = -bias
        return bias

    def _is_before_last(self, t: float) -> bool:
        state = self._state
        return bool(state[_kernels.AS_HAS_TIME]) and t < float(state[_kernels.AS_LAST_TIME])

    def _check_time(self, t: float) -> float:
        if not math.isfinite(t):
            raise ParameterError('t', f't must be finite, got {t!r}')
        if self._is_before_last(t):
            last = float(self._state[_kernels.AS_LAST_TIME])
            raise ParameterError('t', f't must not go backwards: {t!r} < {last!r}')
        return float(t)

    def refill_normals(self) -> None:
        """The next block of kernel_normals, continuing the generator's stream (when used up)."""
        self._rng.standard_normal(out=self._normals)
        self._state[_kernels.AS_NEXT_ROW] = 0.0


def _check_force(value: Sequence[float]) -> tuple[float, float, float]:
    try:
        f_x, f_y, f_z = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterError(
            'true_specific_force', f'true_specific_force must be 3 numbers, got {value!r}'
        ) from None
    if not (math.isfinite(f_x) and math.isfinite(f_y) and math.isfinite(f_z)):
        raise ParameterError(
            'true_specific_force', f'true_specific_force must be finite, got {value!r}'
        )
    return f_x, f_y, f_z


def _butterworth(cutoff: float, rate: float) -> tuple[float, float, float, float, float] | None:
    """2nd-order Butterworth biquad (b0, b1, b2, a1, a2), bilinear prewarped; None if off."""
    if cutoff == 0.0:
        return None
    k = math.tan(math.pi * cutoff / rate)
    norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    b0 = k * k * norm
    return b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) * norm, (1.0 - math.sqrt(2.0) * k + k * k) * norm
