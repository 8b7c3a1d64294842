"""The `--report DIR` of `compare`: report.md and its PNG plots (matplotlib Agg, no display)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from matplotlib.figure import Figure
import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.analysis.comparison import PHASES, Comparison
from hoist_rig_sim.tools._compare_run import Outcome
from hoist_rig_sim.tools._files import write_atomically

FloatArray = NDArray[np.float64]
PLOT_POINTS = 20_000  # per curve: min/max decimation keeps the peaks of a long run visible
PHASE_COLOURS = {
    'accelerating': '#d6ecd2',
    'cruising': '#ffffff',
    'decelerating': '#f6d5d5',
    'at_rest': '#e6e6e6',
}
PLOTS = {
    'signals.png': 'recorded and reference signal, their error and envelopes, phases shaded',
    'spectrogram.png': 'spectrograms with the first natural frequencies f_i(l(t))',
    'energy.png': 'vibration energy (Eq. 17)',
}


def _decimated(t: FloatArray, values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """At most PLOT_POINTS points: the min and max of each bin, in time order."""
    if len(t) <= PLOT_POINTS:
        return t, values
    bins = PLOT_POINTS // 2
    size = len(t) // bins
    cut = bins * size
    blocks = values[:cut].reshape(bins, size)
    low, high = blocks.argmin(axis=1), blocks.argmax(axis=1)
    first = np.minimum(low, high) + np.arange(bins) * size
    second = np.maximum(low, high) + np.arange(bins) * size
    index = np.column_stack([first, second]).ravel()
    return t[index], values[index]


def _shade_phases(axis: object, comparison: Comparison) -> None:
    phase, t = comparison.phase, comparison.t
    edges = np.flatnonzero(np.diff(phase)) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [len(phase)]])
    for begin, end in zip(starts, ends, strict=True):
        name = PHASES[int(phase[begin])]
        axis.axvspan(t[begin], t[end - 1], color=PHASE_COLOURS[name], zorder=0, linewidth=0)  # type: ignore[attr-defined]


def plot_signals(comparison: Comparison, path: Path) -> None:
    """Signals, error and envelopes against time, the motion's phases shaded."""
    from hoist_rig_sim.analysis.comparison import ENVELOPE_WINDOW_S
    from hoist_rig_sim.analysis.runs import envelope

    figure = Figure(figsize=(10.0, 9.0), constrained_layout=True)
    axes = figure.subplots(4, 1, sharex=True)
    t = comparison.t
    recorded, reference = comparison.labels
    for axis in axes:
        _shade_phases(axis, comparison)
        axis.grid(True, alpha=0.3)
    axes[0].plot(*_decimated(t, comparison.recorded), linewidth=0.6, label=recorded)
    axes[0].plot(*_decimated(t, comparison.reference), linewidth=0.6, label=reference, alpha=0.8)
    axes[0].set_ylabel('transverse accel. (m/s$^2$)')
    axes[0].legend(loc='upper right', fontsize='small')
    axes[1].plot(*_decimated(t, comparison.error), linewidth=0.6, color='C3')
    axes[1].set_ylabel(f'{recorded} - {reference} (m/s$^2$)')
    for label, values in ((recorded, comparison.recorded), (reference, comparison.reference)):
        axes[2].plot(*_decimated(t, envelope(t, values, ENVELOPE_WINDOW_S)), label=label)
    axes[2].set_ylabel(f'envelope, {ENVELOPE_WINDOW_S:g} s (m/s$^2$)')
    axes[2].legend(loc='upper right', fontsize='small')
    for passage in comparison.figures().get('resonance_passages', []):  # type: ignore[attr-defined]
        for axis in axes[:3]:
            axis.axvline(passage['time_s'], color='k', linestyle='--', linewidth=0.8)
    axes[3].plot(*_decimated(t, comparison.length), label='l (m)')
    axes[3].plot(*_decimated(t, comparison.speed), label='v (m/s)')
    axes[3].plot(*_decimated(t, comparison.acceleration), label='a (m/s$^2$)')
    axes[3].set_ylabel('motion')
    axes[3].legend(loc='upper right', fontsize='small')
    axes[3].set_xlabel('t (s)')
    figure.suptitle('shaded: accelerating (green), decelerating (red), at rest (grey)')
    figure.savefig(path, format='png', dpi=100)


def plot_spectrogram(comparison: Comparison, path: Path) -> None:
    """Both spectrograms (dB), f_1 .. f_m of the length and the excitation frequency over them."""
    figure = Figure(figsize=(10.0, 7.5), constrained_layout=True)
    axes = figure.subplots(2, 1, sharex=True, sharey=True)
    if comparison.spectrogram is None:
        figure.suptitle('too few samples for a spectrogram')
        figure.savefig(path, format='png', dpi=100)
        return
    f, times, *powers = comparison.spectrogram
    t0 = comparison.t[0]
    top = min(float(f[-1]), 1.5 * float(comparison.natural_frequencies.max()))
    shown = f <= top
    floor = max(float(max(power[shown].max() for power in powers)) * 1e-9, 1e-300)
    for axis, label, power in zip(axes, comparison.labels, powers, strict=True):
        image = axis.pcolormesh(
            times + t0,
            f[shown],
            10.0 * np.log10(np.maximum(power[shown], floor)),
            shading='auto',
            cmap='viridis',
        )
        figure.colorbar(image, ax=axis, label='dB (m$^2$ s$^{-4}$ / Hz)')
        stride = max(1, len(comparison.t) // 2000)  # f_i(l(t)) is smooth: 2000 points do
        for i in range(comparison.natural_frequencies.shape[1]):
            axis.plot(
                comparison.t[::stride],
                comparison.natural_frequencies[::stride, i],
                color='w',
                linewidth=0.9,
                linestyle='-' if i == 0 else ':',
            )
        if comparison.excitation_frequency is not None:
            axis.axhline(comparison.excitation_frequency, color='r', linestyle='--', linewidth=0.9)
        axis.set_ylabel(f'{label}: f (Hz)')
        axis.set_ylim(0.0, top)
    axes[-1].set_xlabel('t (s)')
    figure.suptitle('white: f_1 (solid), f_2, f_3 (dotted) of l(t); red: excitation frequency')
    figure.savefig(path, format='png', dpi=100)


def plot_energy(comparison: Comparison, path: Path) -> None:
    """The energy curves of both signals' runs."""
    figure = Figure(figsize=(10.0, 4.0), constrained_layout=True)
    axis = figure.subplots()
    for curve in comparison.energy:
        axis.plot(*_decimated(curve.t, curve.energy * 1e3), label=curve.label)
    if not comparison.energy:
        axis.text(0.5, 0.5, 'no energy recorded', ha='center', transform=axis.transAxes)
    axis.set_xlabel('t (s)')
    axis.set_ylabel('vibration energy Eq. 17 (mJ)')
    axis.grid(True, alpha=0.3)
    axis.legend(loc='upper left', fontsize='small')
    figure.savefig(path, format='png', dpi=100)


def _number(value: object) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def markdown(outcome: Outcome) -> str:
    """report.md: inputs, the headline figures, tables per phase and per passage, the plots."""
    figures = outcome.figures
    recorded, reference = outcome.comparison.labels
    lines = [
        f'# compare: {figures["bag"]} against {figures["reference"]}',
        '',
        '| | |',
        '| --- | --- |',
    ]
    for key in (
        'mode', 'model_inputs', 'sensor_noise', 'samples', 'duration_s', 'rms_error',
        'normalised_rms_error', 'signal_rms', 'reference_rms', 'max_abs_error', 'tolerance',
        'within_tolerance', 'excitation_frequency_hz',
    ):  # fmt: skip
        if key in figures:
            lines.append(f'| {key} | {_number(figures[key])} |')
    if 'alignment' in figures:
        for key, value in figures['alignment'].items():  # type: ignore[attr-defined]
            lines.append(f'| alignment.{key} | {_number(value)} |')
    lines += ['', 'rms_error in m/s^2; normalised_rms_error = rms_error / RMS of the recorded '
              'signal (BAG).', '']  # fmt: skip
    for note in [*figures.get('truncated', []), *figures.get('notes', [])]:  # type: ignore[misc]
        lines.append(f'- {note}')
    lines += ['', '## Per phase of the motion', '']
    header = [
        'phase', 'duration_s', 'rms_error', 'normalised_rms_error', f'peak_{recorded}',
        f'peak_{reference}', 'peak_difference', 'envelope_difference_max',
        'envelope_difference_mean',
    ]  # fmt: skip
    lines += ['| ' + ' | '.join(header) + ' |', '|' + ' --- |' * len(header)]
    for name, row in figures['phases'].items():  # type: ignore[attr-defined]
        lines.append(
            f'| {name} | ' + ' | '.join(_number(row.get(key, '-')) for key in header[1:]) + ' |'
        )
    lines += ['', '## Resonance passages (f_1 of l(t) crosses the excitation frequency)', '']
    passages = figures['resonance_passages']
    if passages:
        keys = list(passages[0])  # type: ignore[index]
        lines += ['| ' + ' | '.join(keys) + ' |', '|' + ' --- |' * len(keys)]
        for passage in passages:  # type: ignore[attr-defined]
            lines.append('| ' + ' | '.join(_number(passage[key]) for key in keys) + ' |')
    else:
        lines.append('none (no excitation, or f_1 never reaches its frequency)')
    lines += ['', '## Energy (J)', '']
    for label, values in figures['energy'].items():  # type: ignore[attr-defined]
        if isinstance(values, dict):
            text = ', '.join(f'{key} {_number(value)}' for key, value in values.items())
            lines.append(f'- {label}: {text}')
        else:
            lines.append(f'- {label}: {_number(values)}')
    lines += ['', '## Spectrogram', '']
    for key, value in figures['spectrogram'].items():  # type: ignore[attr-defined]
        lines.append(f'- {key}: {_number(value)}')
    lines.append('')
    for name, caption in PLOTS.items():
        lines += [f'![{caption}]({name})', '']
    return '\n'.join(lines)


def write_report(folder: Path, outcome: Outcome) -> None:
    """report.md and the PNGs of PLOTS into `folder` (created), each written atomically."""
    folder.mkdir(parents=True, exist_ok=True)
    comparison = outcome.comparison
    plotters: dict[str, Callable[[Comparison, Path], None]] = {
        'signals.png': plot_signals,
        'spectrogram.png': plot_spectrogram,
        'energy.png': plot_energy,
    }
    for name, plot in plotters.items():
        write_atomically(folder / name, lambda path, plot=plot: plot(comparison, path))  # type: ignore[misc]
    text = markdown(outcome)
    write_atomically(folder / 'report.md', lambda path: path.write_text(text, encoding='utf-8'))
