"""Plots of a finished study (matplotlib, Agg), written beside its table.

- `resonance_map.png` (a grid with two numeric axes or more): heatmaps of peak_accel and
  peak_displacement over the first two numeric axes (the largest value over any other axis),
  with the f_1 = F crossing drawn over them: the contours f_1(start length) = F and
  f_1(end length) = F; between them the run's f_1 passes through the excitation frequency F.
- `lines.png` (a grid with one numeric axis): the peaks and RMS values along it.
- `scatter.png` (sampled studies): peak_accel against each axis.
- `sobol.png` (Sobol studies): first-order and total indices per axis.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any
import warnings

import numpy as np

from hoist_rig_sim.studies.config import Axis, StudyConfig

__all__ = ['plot_study']

DPI = 110


def plot_study(
    config: StudyConfig, frame: Any, folder: Path, *, sobol: dict[str, Any] | None = None
) -> list[Path]:
    """Write the study's plots into `folder`; the paths written."""
    import matplotlib

    matplotlib.use('Agg')
    written = []
    numeric = [axis for axis in config.axes if _is_numeric(axis)]
    if config.is_grid and len(numeric) >= 2:
        written.append(_resonance_map(config, frame, numeric[0], numeric[1], folder))
    elif config.is_grid and len(numeric) == 1:
        written.append(_lines(config, frame, numeric[0], folder))
    if not config.is_grid:
        written.append(_scatter(config, frame, folder))
    if sobol is not None:
        written.append(_sobol(config, sobol, folder))
    return written


def _is_numeric(axis: Axis) -> bool:
    values = axis.values
    numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    return not values or (len(values) > 1 and numbers)


def _label(name: str) -> str:
    from hoist_rig_sim.model.parameters import PARAMETER_SCHEMAS

    units = {'excitation.frequency': 'Hz', 'excitation.amplitude': 'm',
             'initial_amplitude': 'm', 'length': 'm'}  # fmt: skip
    schema = PARAMETER_SCHEMAS.get(name)
    unit = schema.unit if schema is not None else units.get(name, '')
    return f'{name} ({unit})' if unit and unit != '1' else name


def _on_grid(config: StudyConfig, frame: Any, name: str, x: Axis, y: Axis) -> np.ndarray:
    """`name` over (y, x): the largest value over every other axis (NaN where none)."""
    shape = [len(axis.values) for axis in config.axes]
    values = frame[name].to_numpy(dtype=float).reshape(shape)
    order = [axis.name for axis in config.axes]
    kept = (order.index(y.name), order.index(x.name))
    others = tuple(k for k in range(len(shape)) if k not in kept)
    moved = np.moveaxis(values, kept, (0, 1))
    if others:
        flat = moved.reshape(moved.shape[0], moved.shape[1], -1)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RuntimeWarning)  # a cell of faults only stays NaN
            return np.nanmax(flat, axis=2)
    return moved


def _resonance_map(config: StudyConfig, frame: Any, x: Axis, y: Axis, folder: Path) -> Path:
    from matplotlib.colors import LogNorm
    import matplotlib.pyplot as plt

    xs, ys = np.asarray(x.values, dtype=float), np.asarray(y.values, dtype=float)
    if 'excitation.frequency' in (x.name, y.name):
        frequency = np.broadcast_to(
            xs[np.newaxis, :] if x.name == 'excitation.frequency' else ys[:, np.newaxis],
            (ys.size, xs.size),
        )
    else:
        frequency = np.full((ys.size, xs.size), config.scenario.excitation_frequency)
    figure, panels = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True)
    for panel, name, unit in zip(
        panels, ('peak_accel', 'peak_displacement'), ('m/s^2', 'm'), strict=True
    ):
        values = _on_grid(config, frame, name, x, y)
        positive = values[np.isfinite(values) & (values > 0)]
        norm = LogNorm(positive.min(), positive.max()) if positive.size > 1 else None
        mesh = panel.pcolormesh(xs, ys, values, shading='nearest', norm=norm, cmap='viridis')
        figure.colorbar(mesh, ax=panel, label=f'{name} ({unit})')
        for edge, style in (('f1_start', '-'), ('f1_end', '--')):
            detuning = _on_grid(config, frame, edge, x, y) - frequency
            if np.nanmin(detuning) < 0.0 < np.nanmax(detuning):
                panel.contour(xs, ys, detuning, levels=[0.0], colors='white',
                              linestyles=style, linewidths=1.2)  # fmt: skip
        panel.set_xlabel(_label(x.name))
        panel.set_ylabel(_label(y.name))
        panel.set_title(f'{name}; white: f_1 = F at start (-) / end (--)', fontsize=9)
    figure.suptitle(f'{config.name}: resonance map')
    return _save(figure, folder / 'resonance_map.png')


def _lines(config: StudyConfig, frame: Any, axis: Axis, folder: Path) -> Path:
    import matplotlib.pyplot as plt

    shape = [len(a.values) for a in config.axes]
    position = [a.name for a in config.axes].index(axis.name)
    xs = np.asarray(axis.values, dtype=float)
    figure, panels = plt.subplots(3, 1, figsize=(8, 8), sharex=True, constrained_layout=True)
    for panel, (peak, rms, unit) in zip(
        panels,
        (('peak_accel', 'rms_accel', 'm/s^2'),
         ('peak_displacement', 'rms_displacement', 'm'),
         ('energy_end', 'energy_start', 'J')),
        strict=True,
    ):  # fmt: skip
        for name, style in ((peak, '-o'), (rms, '--.')):
            values = np.moveaxis(frame[name].to_numpy(dtype=float).reshape(shape), position, 0)
            lines = values.reshape(values.shape[0], -1)
            panel.plot(xs, lines, style, markersize=3, label=name)
        panel.set_ylabel(unit)
        handles, labels = panel.get_legend_handles_labels()
        unique = dict(zip(labels, handles, strict=True))
        panel.legend(unique.values(), unique.keys(), fontsize=8)
        panel.grid(True, alpha=0.3)
    panels[-1].set_xlabel(_label(axis.name))
    figure.suptitle(config.name)
    return _save(figure, folder / 'lines.png')


def _scatter(config: StudyConfig, frame: Any, folder: Path) -> Path:
    import matplotlib.pyplot as plt

    count = len(config.axes)
    figure, panels = plt.subplots(
        1, count, figsize=(4 * count, 3.6), squeeze=False, constrained_layout=True
    )
    peak = frame['peak_accel'].to_numpy(dtype=float)
    for panel, axis in zip(panels[0], config.axes, strict=True):
        panel.scatter(frame[axis.name].to_numpy(dtype=float), peak, s=8)
        panel.set_xlabel(_label(axis.name))
        panel.set_ylabel('peak_accel (m/s^2)')
        if axis.log:
            panel.set_xscale('log')
        panel.grid(True, alpha=0.3)
    figure.suptitle(config.name)
    return _save(figure, folder / 'scatter.png')


def _sobol(config: StudyConfig, sobol: dict[str, Any], folder: Path) -> Path:
    import matplotlib.pyplot as plt

    names = [axis.name for axis in config.axes]
    figure, panels = plt.subplots(
        1, len(sobol), figsize=(5 * len(sobol), 3.8), squeeze=False, constrained_layout=True
    )
    positions = np.arange(len(names))
    for panel, (metric, indices) in zip(panels[0], sobol.items(), strict=True):
        panel.set_title(f'Sobol indices of {metric}', fontsize=10)
        if 'error' in indices:
            panel.text(0.5, 0.5, indices['error'], ha='center', transform=panel.transAxes)
            continue
        for offset, key in ((-0.2, 'S1'), (0.2, 'ST')):
            values = [indices[name][key] or 0.0 for name in names]
            errors = [indices[name][f'{key}_conf'] or 0.0 for name in names]
            panel.bar(positions + offset, values, 0.4, yerr=errors, label=key, capsize=3)
        panel.set_xticks(positions, names, rotation=20, fontsize=8)
        panel.legend()
        panel.grid(True, axis='y', alpha=0.3)
    return _save(figure, folder / 'sobol.png')


def _save(figure: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    temporary = path.with_name(f'.{path.stem}.tmp{path.suffix}')
    figure.savefig(temporary, dpi=DPI)
    plt.close(figure)
    temporary.replace(path)
    return path
