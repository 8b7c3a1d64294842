"""Runs of the car in a recording, and the envelope of an oscillating signal."""

from __future__ import annotations

from dataclasses import dataclass
import itertools
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Run:
    """One motion of the car: from rest to rest, in one direction.

    Attributes:
        direction: 'down' (rope pays out, v > 0) or 'up'.
        start: index of the first sample of the motion.
        stop: index of the first sample at rest after it.
    """

    direction: Literal['down', 'up']
    start: int
    stop: int


def find_runs(speed: FloatArray, *, threshold: float = 0.02) -> list[Run]:
    """Split a speed record (m/s) into runs where |v| > threshold (m/s)."""
    moving = np.abs(speed) > threshold
    edges = np.flatnonzero(np.diff(moving.astype(np.int8)))
    bounds = [0, *(edges + 1), len(speed)]
    runs = []
    for begin, end in itertools.pairwise(bounds):
        if end > begin and moving[begin]:
            direction: Literal['down', 'up'] = 'down' if speed[begin] > 0 else 'up'
            runs.append(Run(direction, int(begin), int(min(end, len(speed) - 1))))
    return runs


def envelope(t: FloatArray, signal: FloatArray, window: float) -> FloatArray:
    """Running maximum of |signal| over centred windows of `window` seconds."""
    if len(t) < 2:
        return np.abs(signal)
    half = max(1, round(0.5 * window / float(np.median(np.diff(t)))))
    padded = np.pad(np.abs(signal), half, mode='edge')
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    return windows.max(axis=1)
