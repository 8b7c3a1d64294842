"""`identify`: the rig parameters that make the model match a recorded bag, fitted on Dask.

    identify BAG --fit NAME[,NAME...] [--bounds NAME=LO:HI ...] [--params-file FILE]
        [-p NAME:=VALUE ...] [--workers N | --scheduler ADDRESS] [--report DIR] [--json FILE]

The model is replayed on the bag's inputs as `compare --against-model` replays it, and compare's
error of the transverse acceleration is minimised over the named parameters by bounded least
squares (`studies.identification`: the fit and its stages). The rig is the bag's (its
rig_simulator parameters, where recorded) with --params-file and -p over it; the fitted
parameters start from --params-file / -p or the package's defaults, never from the bag. Every
model run is a task on a Dask LocalCluster of --workers processes (default: one per core) or on
the running scheduler at --scheduler. Exit 0 when the fit converged, 1 when it did not (saying
why), 2 for usage errors, unreadable input and a cluster that cannot be started or reached, all
before any model run (one line naming it).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from contextlib import ExitStack
import json
from pathlib import Path
import sys
import time
from typing import TYPE_CHECKING

from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.usage import OneLineParser

if TYPE_CHECKING:
    from hoist_rig_sim.analysis.recording import Recording
    from hoist_rig_sim.studies.identification import Fit, FitProblem

EXIT_CONVERGED, EXIT_NOT_CONVERGED, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    """The command line of CONTRACT.md."""
    parser = OneLineParser(
        prog='identify',
        description='Fit rig parameters so that the model, replayed on the inputs of a recorded '
        'bag as compare --against-model replays it, matches its transverse accelerometer '
        'signal (bounded least squares, model runs on Dask). Exit 0 when the fit converged, 1 '
        'when it did not, 2 for usage errors and unreadable input.',
        epilog='Example: identify bags/forced_down --fit car.mass,rope.youngs_modulus '
        '--bounds car.mass=5:30 --workers 2 --report out/fit --json out/fit.json',
    )
    parser.add_argument('bag', type=Path, metavar='BAG', help='bag folder or MCAP file')
    parser.add_argument(
        '--fit',
        required=True,
        metavar='NAME[,NAME...]',
        help='the real-valued rig parameters to fit, comma-separated (e.g. car.mass)',
    )
    parser.add_argument(
        '--bounds',
        metavar='NAME=LO:HI',
        action='append',
        default=[],
        help='bounds of a fitted parameter (repeatable); default start/4 .. 4 start',
    )
    parser.add_argument(
        '--params-file',
        metavar='FILE',
        action='append',
        default=[],
        help='ROS 2 parameter YAML with rig parameters, repeatable (as for compare)',
    )
    parser.add_argument(
        '-p',
        '--param',
        metavar='NAME:=VALUE',
        action='append',
        default=[],
        help='one rig parameter, e.g. -p initial_amplitude:=0.0 (repeatable)',
    )
    cluster = parser.add_mutually_exclusive_group()
    cluster.add_argument(
        '--workers', type=int, metavar='N', help='LocalCluster worker processes (default: cores)'
    )
    cluster.add_argument(
        '--scheduler', metavar='ADDRESS', help='a running Dask scheduler, e.g. tcp://host:8786'
    )
    parser.add_argument('--report', type=Path, metavar='DIR', help='write report.md + PNG plots')
    parser.add_argument('--json', type=Path, metavar='FILE', help='write the fit as JSON')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim identify`."""
    parser = build_parser()
    options = parser.parse_args(argv)
    if options.workers is not None and options.workers < 1:
        parser.error(f'--workers must be at least 1, got {options.workers}')
    started = time.perf_counter()
    with ExitStack() as stack:
        try:
            recording, problem = _problem(options)
            from hoist_rig_sim.studies.cluster import open_client

            client = stack.enter_context(
                open_client(workers=options.workers, scheduler=options.scheduler)
            )
        except HoistRigSimError as error:
            print(f'identify: ERROR: {error}', file=sys.stderr)
            return EXIT_USAGE
        try:
            from hoist_rig_sim.studies.identification import fit

            outcome = fit(recording, problem, client)
        except HoistRigSimError as error:
            print(f'identify: the fit stopped: {error}', file=sys.stderr)
            return EXIT_NOT_CONVERGED
    figures = outcome.figures()
    figures['bag'] = str(options.bag)
    figures['run_time_s'] = time.perf_counter() - started
    try:
        _write(options, outcome, figures)
    except OSError as error:
        print(f'identify: ERROR: cannot write the output: {error}', file=sys.stderr)
        return EXIT_USAGE
    _print_summary(figures)
    if outcome.at_bound:
        print(f'identify: on a bound: {", ".join(outcome.at_bound)} (widen --bounds)')
    if not outcome.converged:
        print(f'identify: the fit did not converge: {outcome.reason}', file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_CONVERGED


def _problem(options: argparse.Namespace) -> tuple[Recording, FitProblem]:
    """Everything checked before a model runs: outputs, names, bounds, values, the bag."""
    from hoist_rig_sim.analysis.recording import read_recording
    from hoist_rig_sim.studies.identification import FitProblem, parse_bounds
    from hoist_rig_sim.tools._arguments import check_writable, rig_values
    from hoist_rig_sim.tools._compare_run import bag_parameters

    if options.report is not None:
        check_writable(options.report, option='--report', folder=True)
    if options.json is not None:
        check_writable(options.json, option='--json')
    names = [name.strip() for name in options.fit.split(',')]
    bounds = parse_bounds(options.bounds)
    values = rig_values(options.params_file, options.param)
    recording = read_recording(options.bag)
    problem = FitProblem.build(names, bounds, bag_parameters(recording), values)
    return recording, problem


def _write(options: argparse.Namespace, outcome: Fit, figures: dict[str, object]) -> None:
    from hoist_rig_sim.files import write_text

    if options.json is not None:
        text = json.dumps(figures, indent=2, allow_nan=True) + '\n'
        write_text(options.json, text, option='--json')
    if options.report is not None:
        from hoist_rig_sim.tools._identify_report import write_report

        write_report(options.report, outcome, figures)


def _print_summary(figures: dict[str, object]) -> None:
    fitted = figures['fitted']
    errors = figures['standard_error']
    rms = figures['normalised_rms_error']
    assert isinstance(fitted, dict) and isinstance(errors, dict) and isinstance(rms, dict)
    shown = ', '.join(
        f'{name} = {value:.6g} +- {errors[name]:.2g}' for name, value in fitted.items()
    )
    print(
        f'identify: {shown}; normalised_rms_error {rms["before"]:.4g} -> {rms["after"]:.4g} '
        f'({figures["evaluations"]} model runs, {figures["run_time_s"]:.1f} s)'
    )


if __name__ == '__main__':
    sys.exit(main())
