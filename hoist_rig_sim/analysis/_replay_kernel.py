"""Compiled loops of the replay: the plant's own kernels stepped over a recording's inputs.

`Drive.step` and `Exciter.step` validate their arguments and call `plant._kernels` once per
sample (about 10 us of Python each); a 10-minute recording has 600 000 samples. These loops call
the same kernels on the same parameter and state vectors (those of a `Drive`, an `Exciter` and
the ideal exciter's `CommandDerivativeEstimator`), so the floats are those of stepping the
objects sample by sample, as `RigSimulation` does.
"""

from __future__ import annotations

from numba import njit
import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim import kernel_cache  # noqa: F401 (before the decorators: keys the cache)
from hoist_rig_sim.plant import _kernels as plant

Array = NDArray[np.float64]


@njit(cache=True)
def drive_run(
    p: Array, s: Array, dt: float, setpoints: Array, ages: Array, out: Array
) -> None:  # pragma: no cover (compiled)
    """Step the drive once per setpoint; out[k] = (l m, v m/s, a m/s^2) after step k."""
    for k in range(setpoints.shape[0]):
        plant.drive_step(p, s, dt, setpoints[k], ages[k])
        out[k, 0] = s[plant.DS_LENGTH]
        out[k, 1] = s[plant.DS_SPEED]
        out[k, 2] = s[plant.DS_ACCELERATION]


@njit(cache=True)
def exciter_run(
    p: Array,
    c: Array,
    s: Array,
    filter_p: Array,
    filter_c: Array,
    filter_s: Array,
    ideal: bool,
    commands: Array,
    out: Array,
) -> None:  # pragma: no cover (compiled)
    """Step the exciter once per command; out[k] = (e m, e' m/s, e'' m/s^2) after step k.

    In ideal mode the estimator's filter (filter_*) is stepped first and gives e', e''.
    """
    for k in range(commands.shape[0]):
        command = commands[k]
        if ideal:
            plant.exciter_step(filter_p, filter_c, filter_s, command, 0.0, 0.0)
            velocity = filter_s[plant.ES_VELOCITY]
            acceleration = filter_s[plant.ES_ACCELERATION]
            plant.exciter_step(p, c, s, command, velocity, acceleration)
        else:
            plant.exciter_step(p, c, s, command, 0.0, 0.0)
        out[k, 0] = s[plant.ES_POSITION]
        out[k, 1] = s[plant.ES_VELOCITY]
        out[k, 2] = s[plant.ES_ACCELERATION]
