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


def find_runs(
    speed: FloatArray,
    *,
    threshold: float = 0.02,
    length: FloatArray | None = None,
    min_distance: float = 0.0,
) -> list[Run]:
    """Split a speed record (m/s) into runs where |v| > threshold (m/s).

    With `length` (m, same samples), runs covering less than `min_distance` (m) are left out:
    the small moves of a controller settling on its end length are no runs.
    """
    moving = np.abs(speed) > threshold
    edges = np.flatnonzero(np.diff(moving.astype(np.int8)))
    bounds = [0, *(edges + 1), len(speed)]
    runs = []
    for begin, end in itertools.pairwise(bounds):
        stop = int(min(end, len(speed) - 1))
        if end <= begin or not moving[begin]:
            continue
        if length is not None and abs(length[stop] - length[begin]) < min_distance:
            continue
        direction: Literal['down', 'up'] = 'down' if speed[begin] > 0 else 'up'
        runs.append(Run(direction, int(begin), stop))
    return runs


def envelope(t: FloatArray, signal: FloatArray, window: float) -> FloatArray:
    """Running maximum of |signal| over centred windows of `window` seconds."""
    if len(t) < 2:
        return np.abs(signal)
    half = max(1, round(0.5 * window / float(np.median(np.diff(t)))))
    padded = np.pad(np.abs(signal), half, mode='edge')
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    return windows.max(axis=1)
