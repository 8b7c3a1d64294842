"""`compare`: a recorded run against the offline model, or against another run; report + plots.

    compare BAG (--against-model | --against BAG2) [--params-file FILE] [-p NAME:=VALUE ...]
        [--report DIR] [--json FILE] [--tolerance X] [--allow-truncated] [--sensor-noise]

The compared signal is the transverse accelerometer signal, linear_acceleration.y of
/hoist/sensor/imu. `--against-model` re-runs the model on the bag's own inputs
(`analysis.replay`: the simulator's applied inputs, else the drive feedback and the exciter
command) and passes its specific force through the accelerometer model, noise-free unless
`--sensor-noise`; `--against BAG2` aligns BAG2 in time to BAG by the start of the motion (the
first time the sheave's rope speed exceeds 0.01 m/s) and compares sample for sample.
Figures: `analysis.comparison`. Exit 0 within --tolerance (or without one), 1 when
normalised_rms_error > X, 2 for usage errors and unreadable input (one line naming it).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import json
import math
from pathlib import Path
import sys
import time

from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.usage import OneLineParser

EXIT_WITHIN, EXIT_OUTSIDE, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    """The command line of CONTRACT.md, plus --sensor-noise."""
    parser = OneLineParser(
        prog='compare',
        description='Compare the transverse accelerometer signal of a recorded run with the '
        'offline model re-run on its inputs (--against-model) or with a second run aligned by '
        'the start of the motion (--against BAG2). Exit 0 within --tolerance, 1 outside, 2 for '
        'usage errors and unreadable input.',
        epilog='Example: compare bags/forced_down --against-model -p initial_amplitude:=0.0 '
        '--report out/forced_down --json out/forced_down.json --tolerance 0.05',
    )
    parser.add_argument('bag', type=Path, metavar='BAG', help='bag folder or MCAP file')
    against = parser.add_mutually_exclusive_group(required=True)
    against.add_argument(
        '--against-model', action='store_true', help='compare with the model on the inputs of BAG'
    )
    against.add_argument('--against', type=Path, metavar='BAG2', help='compare with another run')
    parser.add_argument(
        '--params-file',
        metavar='FILE',
        action='append',
        default=[],
        help='ROS 2 parameter YAML with rig parameters (shared names, drive.*, exciter.*, '
        'accelerometer.*, initial_length, initial_amplitude, seed), repeatable; names of '
        'other node parameters in it are ignored',
    )
    parser.add_argument(
        '-p',
        '--param',
        metavar='NAME:=VALUE',
        action='append',
        default=[],
        help='one rig parameter, e.g. -p initial_amplitude:=0.002 (repeatable)',
    )
    parser.add_argument('--report', type=Path, metavar='DIR', help='write report.md + PNG plots')
    parser.add_argument(
        '--json',
        type=Path,
        metavar='FILE',
        help='write the figures as JSON (- for standard output)',
    )
    parser.add_argument(
        '--tolerance',
        type=float,
        metavar='X',
        help='exit 1 when normalised_rms_error exceeds X (>= 0)',
    )
    parser.add_argument(
        '--allow-truncated',
        action='store_true',
        help='compare the readable part (complete chunks) of a cut bag instead of refusing it',
    )
    parser.add_argument(
        '--sensor-noise',
        action='store_true',
        help="give the model's accelerometer the noise of accelerometer seed `seed`: replays "
        "a simulator run's own noise sample for sample",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim compare`."""
    parser = build_parser()
    options = parser.parse_args(argv)
    if options.tolerance is not None and not (
        math.isfinite(options.tolerance) and options.tolerance >= 0.0
    ):
        parser.error(f'--tolerance must be a finite number >= 0, got {options.tolerance!r}')
    try:
        from hoist_rig_sim.files import check_input, check_output_file, check_output_folder

        check_input(options.bag, option='BAG')
        if options.against is not None:
            check_input(options.against, option='--against')
        if options.report is not None:
            check_output_folder(options.report, option='--report')
        json_file = None
        if options.json is not None:
            json_file = check_output_file(options.json, option='--json')
        from hoist_rig_sim.tools._arguments import rig_values

        values = rig_values(options.params_file, options.param)
        started = time.perf_counter()
        from hoist_rig_sim.tools import _compare_run

        outcome = _compare_run.run(options, values)
    except HoistRigSimError as error:
        print(f'compare: ERROR: {error}', file=sys.stderr)
        return EXIT_USAGE
    figures = outcome.figures
    figures['tolerance'] = options.tolerance
    within = options.tolerance is None or figures['normalised_rms_error'] <= options.tolerance
    figures['within_tolerance'] = within
    figures['run_time_s'] = time.perf_counter() - started
    try:
        from hoist_rig_sim.files import write_text

        if json_file is not None:
            write_text(json_file, json.dumps(figures, indent=2, allow_nan=True) + '\n')
        if options.report is not None:
            from hoist_rig_sim.tools._compare_report import write_report

            write_report(options.report, outcome)
    except (OSError, HoistRigSimError) as error:
        print(f'compare: ERROR: cannot write the output: {error}', file=sys.stderr)
        return EXIT_USAGE
    verdict = (
        ''
        if options.tolerance is None
        else f' ({"within" if within else "OUTSIDE"} tolerance {options.tolerance:g})'
    )
    to_stdout = json_file is not None and str(json_file.path) == '-'
    console = sys.stderr if to_stdout else sys.stdout  # keep a JSON stream clean
    print(
        f'compare: {figures["samples"]} samples, {figures["duration_s"]:.3f} s: rms_error '
        f'{figures["rms_error"]:.6g} m/s^2, normalised_rms_error '
        f'{figures["normalised_rms_error"]:.6g}{verdict}',
        file=console,
    )
    for note in outcome.notes:  # the console says what the JSON's notes say (left-out data)
        print(f'compare: note: {note}', file=console)
    return EXIT_WITHIN if within else EXIT_OUTSIDE


if __name__ == '__main__':
    sys.exit(main())
