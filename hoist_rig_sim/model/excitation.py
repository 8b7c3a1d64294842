"""Transverse excitation e(t) imposed at the rope's top, y(0, t) = e(t) (Eq. 18).

The paper's Table 1 prints e(t) = 5x10^4 sin(pi t) m; the exponent lost its minus sign in the
OCR: the excitation is 5e-4 sin(pi t) m, i.e. amplitude 0.5 mm at 0.5 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.model.checks import require_real

__all__ = ['Excitation', 'ExcitationSample', 'NoExcitation', 'SineExcitation']

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ExcitationSample:
    """The imposed top displacement and its time derivatives at one instant.

    Attributes:
        displacement: e (m).
        velocity: de/dt (m/s).
        acceleration: d^2e/dt^2 (m/s^2).
    """

    displacement: float
    velocity: float
    acceleration: float


class Excitation(Protocol):
    """A prescribed top displacement e(t)."""

    def sample(self, t: float) -> ExcitationSample:
        """Return e and its derivatives at time t (s)."""
        ...

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Vectorised sample: arrays (e, e', e'') at the times t (s)."""
        ...


def _finite_times(t: ArrayLike) -> FloatArray:
    times = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(times)):
        raise ParameterError('t', 'sample times must be finite')
    return times


@dataclass(frozen=True, kw_only=True)
class SineExcitation:
    """e(t) = amplitude sin(2 pi frequency t).

    Attributes:
        amplitude: A (m); the paper's 5e-4 m by default.
        frequency: f (Hz); the paper's 0.5 Hz (sin(pi t)) by default.
    """

    amplitude: float = 5.0e-4
    frequency: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, 'amplitude', require_real('excitation.amplitude', self.amplitude))
        frequency = require_real('excitation.frequency', self.frequency)
        if frequency < 0.0:
            raise ParameterError(
                'excitation.frequency', f'excitation.frequency must be >= 0, got {frequency!r}'
            )
        object.__setattr__(self, 'frequency', frequency)

    def sample(self, t: float) -> ExcitationSample:
        """Return e and its derivatives at time t (s)."""
        omega = 2.0 * math.pi * self.frequency
        phase = omega * require_real('t', t)
        return ExcitationSample(
            self.amplitude * math.sin(phase),
            self.amplitude * omega * math.cos(phase),
            -self.amplitude * omega**2 * math.sin(phase),
        )

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Vectorised sample: arrays (e, e', e'') at the times t (s)."""
        omega = 2.0 * math.pi * self.frequency
        phase = omega * _finite_times(t)
        sine = np.sin(phase)
        return (
            self.amplitude * sine,
            self.amplitude * omega * np.cos(phase),
            -self.amplitude * omega**2 * sine,
        )


@dataclass(frozen=True)
class NoExcitation:
    """e(t) = 0: the top of the rope is fixed."""

    def sample(self, t: float) -> ExcitationSample:
        """Zero displacement, velocity and acceleration at time t (s)."""
        require_real('t', t)
        return ExcitationSample(0.0, 0.0, 0.0)

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Vectorised sample: three zero arrays shaped like t."""
        times = _finite_times(t)
        return np.zeros(times.shape), np.zeros(times.shape), np.zeros(times.shape)
