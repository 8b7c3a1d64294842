"""The `--report DIR` of `compare`: report.md and its PNG plots (matplotlib Agg, no display)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
import numpy as np
from numpy.typing import NDArray

from hoist_rig_sim.analysis.comparison import PHASES, SPECTROGRAM_SEGMENT_S, Comparison
from hoist_rig_sim.files import write_output, write_text
from hoist_rig_sim.tools._compare_run import Outcome

FloatArray = NDArray[np.float64]
WIDTH_IN = 10.0  # every figure's width (inches)
DPI = 100
# Long runs are drawn at what the figure's pixels can show: a time trace as the min and max of
# each of PLOT_COLUMNS bins (a vertical stroke per pixel column: every peak stays, 2 points per
# bin), a spectrogram as the largest power per bin of segments.
PLOT_COLUMNS = round(WIDTH_IN * DPI)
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


def decimated(
    t: FloatArray, values: FloatArray, columns: int = PLOT_COLUMNS
) -> tuple[FloatArray, FloatArray]:
    """At most 2 x columns points: the min and the max of each of `columns` bins, in time order.

    Every sample is in a bin (the last one may be shorter), so the trace keeps the signal's
    largest and smallest values and every excursion wider than a bin's share of the line.
    """
    count = len(t)
    if count <= 2 * columns:
        return t, values
    size = -(-count // columns)  # bins of `size` samples; the last one padded with its own edge
    blocks = np.pad(values, (0, columns * size - count), mode='edge').reshape(columns, size)
    offsets = np.arange(columns) * size
    low = np.minimum(blocks.argmin(axis=1) + offsets, count - 1)
    high = np.minimum(blocks.argmax(axis=1) + offsets, count - 1)
    index = np.column_stack([np.minimum(low, high), np.maximum(low, high)]).ravel()
    return t[index], values[index]


def _shade_phases(axis: Axes, comparison: Comparison) -> None:
    """One rectangle per run of a phase, full height, all in one collection (one artist)."""
    phase, t = comparison.phase, comparison.t
    if not len(phase):
        return
    edges = np.flatnonzero(np.diff(phase)) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [len(phase)]]) - 1
    left, right = t[starts], t[ends]
    corners = np.stack(
        [
            np.column_stack([left, np.zeros_like(left)]),
            np.column_stack([left, np.ones_like(left)]),
            np.column_stack([right, np.ones_like(left)]),
            np.column_stack([right, np.zeros_like(left)]),
        ],
        axis=1,
    )
    colours = [PHASE_COLOURS[PHASES[int(phase[begin])]] for begin in starts]
    shading = PolyCollection(
        list(corners), facecolors=colours, edgecolors='none', linewidths=0.0, zorder=0
    )
    shading.set_transform(axis.get_xaxis_transform())  # x in data, y over the axes' height
    axis.add_collection(shading, autolim=False)


def plot_signals(comparison: Comparison, path: Path) -> None:
    """Signals, error and envelopes against time, the motion's phases shaded."""
    from hoist_rig_sim.analysis.comparison import ENVELOPE_WINDOW_S

    figure = Figure(figsize=(WIDTH_IN, 9.0), constrained_layout=True)
    axes = figure.subplots(4, 1, sharex=True)
    t = comparison.t
    recorded, reference = comparison.labels
    for axis in axes:
        _shade_phases(axis, comparison)
        axis.grid(True, alpha=0.3)
    axes[0].plot(*decimated(t, comparison.recorded), linewidth=0.6, label=recorded)
    axes[0].plot(*decimated(t, comparison.reference), linewidth=0.6, label=reference, alpha=0.8)
    axes[0].set_ylabel('transverse accel. (m/s$^2$)')
    axes[0].legend(loc='upper right', fontsize='small')
    axes[1].plot(*decimated(t, comparison.error), linewidth=0.6, color='C3')
    axes[1].set_ylabel(f'{recorded} - {reference} (m/s$^2$)')
    for label, values in zip((recorded, reference), _envelopes(comparison), strict=True):
        axes[2].plot(*decimated(t, values), label=label)
    axes[2].set_ylabel(f'envelope, {ENVELOPE_WINDOW_S:g} s (m/s$^2$)')
    axes[2].legend(loc='upper right', fontsize='small')
    passages = [p['time_s'] for p in comparison.figures().get('resonance_passages', [])]  # type: ignore[attr-defined]
    for axis in axes[:3]:  # one collection of full-height lines per axis
        axis.vlines(
            passages, 0.0, 1.0, transform=axis.get_xaxis_transform(), colors='k',
            linestyles='--', linewidth=0.8,
        )  # fmt: skip
    axes[3].plot(*decimated(t, comparison.length), label='l (m)')
    axes[3].plot(*decimated(t, comparison.speed), label='v (m/s)')
    axes[3].plot(*decimated(t, comparison.acceleration), label='a (m/s$^2$)')
    axes[3].set_ylabel('motion')
    axes[3].legend(loc='upper right', fontsize='small')
    axes[3].set_xlabel('t (s)')
    figure.suptitle('shaded: accelerating (green), decelerating (red), at rest (grey)')
    figure.savefig(path, format='png', dpi=DPI)


def _envelopes(comparison: Comparison) -> tuple[FloatArray, FloatArray]:
    """The comparison's envelopes (computed once, by compare_signals)."""
    if comparison.envelopes is not None:
        return comparison.envelopes
    from hoist_rig_sim.analysis.comparison import ENVELOPE_WINDOW_S
    from hoist_rig_sim.analysis.runs import envelope

    t = comparison.t
    return (
        envelope(t, comparison.recorded, ENVELOPE_WINDOW_S),
        envelope(t, comparison.reference, ENVELOPE_WINDOW_S),
    )


def pooled_columns(power: FloatArray, columns: int = PLOT_COLUMNS) -> tuple[FloatArray, int]:
    """Power (frequencies x segments) in at most `columns` columns, and the segments per column.

    Each column is the largest power of its `size` segments, so a line that shows in one segment
    stays; the last column is padded with its own last segment.
    """
    segments = power.shape[1]
    size = max(1, -(-segments // columns))
    if size == 1:
        return power, 1
    bins = -(-segments // size)
    padded = np.pad(power, ((0, 0), (0, bins * size - segments)), mode='edge')
    return padded.reshape(power.shape[0], bins, size).max(axis=2), size


def plot_spectrogram(comparison: Comparison, path: Path) -> None:
    """Both spectrograms (dB), f_1 .. f_m of the length and the excitation frequency over them."""
    figure = Figure(figsize=(WIDTH_IN, 7.5), constrained_layout=True)
    axes = figure.subplots(2, 1, sharex=True, sharey=True)
    if comparison.spectrogram is None:
        figure.suptitle('too few samples for a spectrogram')
        figure.savefig(path, format='png', dpi=DPI)
        return
    f, times, *powers = comparison.spectrogram
    t0 = comparison.t[0]
    top = min(float(f[-1]), 1.5 * float(comparison.natural_frequencies.max()))
    shown = f <= top
    floor = max(float(max(power[shown].max() for power in powers)) * 1e-9, 1e-300)
    step_f = float(f[1] - f[0]) if len(f) > 1 else 1.0
    step_t = float(times[1] - times[0]) if len(times) > 1 else SPECTROGRAM_SEGMENT_S
    left, right = t0 + float(times[0]) - 0.5 * step_t, t0 + float(times[-1]) + 0.5 * step_t
    for axis, label, power in zip(axes, comparison.labels, powers, strict=True):
        pooled, size = pooled_columns(power[shown])
        image = axis.imshow(
            10.0 * np.log10(np.maximum(pooled, floor)),
            origin='lower',
            aspect='auto',
            interpolation='nearest',
            cmap='viridis',
            # a pooled column spans `size` segments; the last one's padding is cut off below
            extent=(
                left,
                left + step_t * size * pooled.shape[1],
                float(f[0]) - 0.5 * step_f,
                float(f[shown][-1]) + 0.5 * step_f,
            ),
        )
        axis.set_xlim(left, right)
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
    figure.savefig(path, format='png', dpi=DPI)


def plot_energy(comparison: Comparison, path: Path) -> None:
    """The energy curves of both signals' runs."""
    figure = Figure(figsize=(WIDTH_IN, 4.0), constrained_layout=True)
    axis = figure.subplots()
    for curve in comparison.energy:
        axis.plot(*decimated(curve.t, curve.energy * 1e3), label=curve.label)
    if not comparison.energy:
        axis.text(0.5, 0.5, 'no energy recorded', ha='center', transform=axis.transAxes)
    axis.set_xlabel('t (s)')
    axis.set_ylabel('vibration energy Eq. 17 (mJ)')
    axis.grid(True, alpha=0.3)
    axis.legend(loc='upper left', fontsize='small')
    figure.savefig(path, format='png', dpi=DPI)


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
    """report.md and the PNGs of PLOTS into `folder` (created), each by the output rule."""
    folder.mkdir(parents=True, exist_ok=True)
    comparison = outcome.comparison
    plotters: dict[str, Callable[[Comparison, Path], None]] = {
        'signals.png': plot_signals,
        'spectrogram.png': plot_spectrogram,
        'energy.png': plot_energy,
    }
    for name, plot in plotters.items():
        write_output(
            folder / name,
            lambda path, plot=plot: plot(comparison, path),  # type: ignore[misc]
            option='--report',
        )
    text = markdown(outcome)
    write_text(folder / 'report.md', text, option='--report')
