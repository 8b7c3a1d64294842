"""Plots of offline runs (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

# Figure without pyplot draws with the Agg canvas: no display, no global state.
from matplotlib.figure import Figure

from hoist_rig_sim.model.simulate import SimulationResult


def plot_run(result: SimulationResult, path: Path, *, title: str = '') -> None:
    """Five stacked panels against time: motion, excitation, sensor y, sensor acceleration, energy.

    The PNG is written to `path` whatever its suffix.
    """
    figure = Figure(figsize=(9.0, 11.0), constrained_layout=True)
    axes = figure.subplots(5, 1, sharex=True)
    motion = axes[0]
    motion.plot(result.t, result.l, label='l (m)')
    motion.plot(result.t, result.v, label='v (m/s)')
    motion.plot(result.t, result.a, label='a (m/s$^2$)')
    motion.legend(loc='upper right', fontsize='small')
    motion.set_ylabel('motion')
    panels = (
        (axes[1], result.e * 1e3, 'e (mm)'),
        (axes[2], result.y_sensor * 1e3, 'y at sensor (mm)'),
        (axes[3], result.accel_sensor, 'accel. at sensor (m/s$^2$)'),
        (axes[4], result.energy * 1e3, 'energy Eq. 17 (mJ)'),
    )
    for axis, values, label in panels:
        axis.plot(result.t, values, linewidth=0.8)
        axis.set_ylabel(label)
    for axis in axes:
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel('t (s)')
    if title:
        figure.suptitle(title)
    figure.savefig(path, format='png', dpi=110)
