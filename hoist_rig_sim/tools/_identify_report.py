"""The `--report DIR` of `identify`: report.md and its PNG plots (matplotlib Agg, no display)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
import numpy as np

from hoist_rig_sim.files import write_output, write_text
from hoist_rig_sim.studies.identification import Fit
from hoist_rig_sim.tools._compare_report import DPI, WIDTH_IN, decimated

PLOTS = {
    'fit.png': 'recorded signal and the model before and after the fit, and their errors',
    'progress.png': "compare's normalised RMS error of every model run of the fit",
}


def plot_fit(outcome: Fit, path: Path) -> None:
    """Recorded vs model (start values, fitted values) and the two errors over time."""
    figure = Figure(figsize=(WIDTH_IN, 7.0), dpi=DPI)
    top, bottom = figure.subplots(2, 1, sharex=True)
    t = outcome.t
    for values, label, width in (
        (outcome.recorded, 'recorded', 1.2),
        (outcome.model_before, 'model, start values', 0.8),
        (outcome.model_after, 'model, fitted values', 0.8),
    ):
        top.plot(*decimated(t, values), linewidth=width, label=label)
    top.set_ylabel('transverse acceleration (m/s$^2$)')
    top.legend(loc='upper left')
    for values, label in (
        (outcome.recorded - outcome.model_before, 'error, start values'),
        (outcome.recorded - outcome.model_after, 'error, fitted values'),
    ):
        bottom.plot(*decimated(t, values), linewidth=0.8, label=label)
    bottom.set_xlabel('time from the rig start (s)')
    bottom.set_ylabel('recorded - model (m/s$^2$)')
    bottom.legend(loc='upper left')
    figure.tight_layout()
    figure.savefig(path, format='png')


def plot_progress(outcome: Fit, path: Path) -> None:
    """The normalised RMS error of each model run, in the order they ran (log scale)."""
    figure = Figure(figsize=(WIDTH_IN, 4.0), dpi=DPI)
    axis = figure.subplots()
    errors = np.array([error for _, error in outcome.history])
    axis.semilogy(np.arange(1, len(errors) + 1), errors, marker='.', linewidth=0.8)
    axis.set_xlabel('model run')
    axis.set_ylabel('normalised RMS error')
    figure.tight_layout()
    figure.savefig(path, format='png')


def markdown(outcome: Fit, figures: dict[str, object]) -> str:
    """The report: fitted values with standard errors, correlations, errors, stages, plots."""
    lines = [
        '# identify',
        '',
        f'Bag: `{figures.get("bag", "")}`; {len(outcome.t)} IMU samples compared; '
        f'{outcome.evaluations} model runs.',
        '',
        f'Converged: **{"yes" if outcome.converged else "no"}** ({outcome.reason}).',
        '',
        '| parameter | start | fitted | standard error |',
        '| --- | --- | --- | --- |',
    ]
    for name in outcome.names:
        lines.append(
            f'| `{name}` | {outcome.start[name]:.6g} | {outcome.fitted[name]:.6g} | '
            f'{outcome.standard_error[name]:.3g} |'
        )
    lines += ['', 'Correlations:', '', '| | ' + ' | '.join(f'`{n}`' for n in outcome.names) + ' |']
    lines.append('| --- |' + ' --- |' * len(outcome.names))
    for a in outcome.names:
        row = ' | '.join(f'{outcome.correlation[a][b]:.3f}' for b in outcome.names)
        lines.append(f'| `{a}` | {row} |')
    rms = outcome.normalised_rms_error
    lines += [
        '',
        f"compare's normalised RMS error: {rms['before']:.4g} at the start values, "
        f'{rms["after"]:.4g} fitted.',
        '',
        '| stage | objective | compared until (s) | model runs | result |',
        '| --- | --- | --- | --- | --- |',
    ]
    for k, stage in enumerate(outcome.stages, 1):
        shown = ', '.join(f'{name} = {value:.6g}' for name, value in stage.fitted.items())
        lines.append(
            f'| {k} | {stage.objective} | {stage.until:.3f} | {stage.evaluations} | {shown} |'
        )
    if outcome.at_bound:
        lines += ['', f'On a bound: {", ".join(outcome.at_bound)} (widen --bounds).']
    lines.append('')
    for name, caption in PLOTS.items():
        lines += [f'![{caption}]({name})', '', f'*{caption}*', '']
    return '\n'.join(lines)


def write_report(folder: Path, outcome: Fit, figures: dict[str, object]) -> None:
    """report.md and the PNGs of PLOTS into `folder` (created), each written atomically."""
    folder.mkdir(parents=True, exist_ok=True)
    write_output(folder / 'fit.png', lambda path: plot_fit(outcome, path), option='--report')
    write_output(
        folder / 'progress.png', lambda path: plot_progress(outcome, path), option='--report'
    )
    write_text(folder / 'report.md', markdown(outcome, figures), option='--report')
