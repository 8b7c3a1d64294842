"""`offline`: run one scenario of the rope model with no ROS graph and write it as CSV.

Prescribed motion (the paper's down or up run, or a fixed length) and an ideal exciter
e(t) = A sin(2 pi F t), exactly as CONTRACT.md specifies; see `--help` and msg_docs/offline.md.
Its numeric options are checked by the core's schemas (`OPTION_SCHEMAS`): the excitation's by
the signal generator's `amplitude` and `frequency`, --initial-amplitude by the simulator's
`initial_amplitude`, so that each refuses a value with the same line.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import os
import sys

from hoist_rig_sim.control.waveforms import WAVEFORM_SCHEMAS, check_below_nyquist
from hoist_rig_sim.errors import HoistRigSimError, ParameterError
from hoist_rig_sim.files import STDOUT, check_output_file, shown, write_output
from hoist_rig_sim.model.excitation import Excitation, NoExcitation, SineExcitation
from hoist_rig_sim.model.limits import RUN_DURATION, SAMPLE_RATE
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import (
    ConstantLength,
    MotionProfile,
    SCurveProfile,
    TrapezoidalProfile,
)
from hoist_rig_sim.model.resolution import check_modes_resolved, fixed_step_rate
from hoist_rig_sim.model.schema import ParameterSchema
from hoist_rig_sim.model.simulate import CSV_COLUMNS, INITIAL_AMPLITUDE, SimulationResult, simulate
from hoist_rig_sim.tools._arguments import (
    OneLineParser,
    add_parameter_arguments,
    parameters_from_arguments,
)

REST_AFTER_MOTION_S = 1.0
_GENERATOR = {schema.name: schema for schema in WAVEFORM_SCHEMAS}
#: The numeric options and the core schema that checks each (its name is in the refusal).
OPTION_SCHEMAS: dict[str, ParameterSchema] = {
    '--excitation-amplitude': _GENERATOR['amplitude'],
    '--excitation-frequency': _GENERATOR['frequency'],
    '--initial-amplitude': INITIAL_AMPLITUDE,
    '--duration': RUN_DURATION,
    '--rate': SAMPLE_RATE,
}


def _range(option: str) -> str:
    schema = OPTION_SCHEMAS[option]
    return f'{schema.range_text()} {schema.unit}'.rstrip()


def build_parser() -> argparse.ArgumentParser:
    """The command line of CONTRACT.md, plus --method, --speed-profile and --plot."""
    parser = OneLineParser(
        prog='offline',
        description='Run the hoisting-rope model with no ROS graph (prescribed motion, ideal '
        'exciter) and write the samples as CSV with the columns ' + ','.join(CSV_COLUMNS) + '.',
        epilog='Example: offline --params-file config/paper_rig.yaml --profile down '
        '--initial-amplitude 1e-3 --csv down.csv --plot down.png',
    )
    add_parameter_arguments(parser)
    parser.add_argument(
        '--profile',
        required=True,
        choices=('down', 'up', 'constant'),
        help='down: travel.min_length -> max_length; up: the reverse; '
        'constant: fixed length --length',
    )
    parser.add_argument(
        '--length',
        type=float,
        metavar='L',
        help='rope length of --profile constant (m); default travel.min_length',
    )
    parser.add_argument(
        '--speed-profile',
        choices=('trapezoidal', 's_curve'),
        default='trapezoidal',
        help='trapezoidal (the paper) or jerk-limited by travel.max_jerk',
    )
    parser.add_argument(
        '--excitation-amplitude',
        default=0.0,
        metavar='A',
        help="A of e(t) = A sin(2 pi F t) at the rope top (m), the signal generator's "
        f'amplitude: {_range("--excitation-amplitude")}; default 0',
    )
    parser.add_argument(
        '--excitation-frequency',
        default=0.5,
        metavar='F',
        help="F of e(t) (Hz), the signal generator's frequency: "
        f'{_range("--excitation-frequency")} and at most --rate / 2 (with an amplitude); '
        'default 0.5 (the paper: sin(pi t))',
    )
    parser.add_argument(
        '--initial-amplitude',
        default=0.0,
        metavar='A0',
        help="y(x, 0) = A0 sin(pi x / l(0)) at rest (m), the simulator's initial_amplitude: "
        '|A0| <= 0.1 l(0) / pi (largest initial slope 0.1: the small-slope model); default 0',
    )
    parser.add_argument(
        '--duration',
        metavar='T',
        help=f'end time (s): {_range("--duration")}; default: the motion plus '
        f'{REST_AFTER_MOTION_S:g} s',
    )
    parser.add_argument(
        '--rate',
        default=1000.0,
        metavar='R',
        help=f'sample rate of the CSV (Hz): {_range("--rate")}; default 1000',
    )
    parser.add_argument(
        '--method',
        choices=('fixed', 'reference'),
        default='fixed',
        help='fixed: the real-time stepper; reference: DOP853 at rtol 1e-10',
    )
    parser.add_argument(
        '--csv',
        required=True,
        metavar='OUT.csv',
        help='CSV file to write (replaced whole; a FIFO, a device or - for standard output is '
        'written into)',
    )
    parser.add_argument('--plot', metavar='OUT.png', help='also plot the run as a PNG (as --csv)')
    return parser


def build_excitation(options: argparse.Namespace) -> Excitation:
    """The excitation of --excitation-amplitude and --excitation-frequency (0 m: none)."""
    if options.excitation_amplitude == 0.0:
        return NoExcitation()
    return SineExcitation(
        amplitude=options.excitation_amplitude, frequency=options.excitation_frequency
    )


def run_duration(options: argparse.Namespace, profile: MotionProfile) -> float:
    """--duration (s), or the profile's and REST_AFTER_MOTION_S of rest after it."""
    if options.duration is None:
        return float(profile.duration + REST_AFTER_MOTION_S)
    return float(options.duration)


def build_profile(params: RigParameters, options: argparse.Namespace) -> MotionProfile:
    """The prescribed motion of --profile, --length and --speed-profile."""
    travel = params.travel
    if options.profile == 'constant':
        length = travel.min_length if options.length is None else options.length
        return ConstantLength(travel.check_length(length, name='--length'))
    if options.length is not None:
        raise ParameterError('--length', '--length applies only to --profile constant')
    start, end = (travel.min_length, travel.max_length)
    if options.profile == 'up':
        start, end = end, start
    if options.speed_profile == 's_curve':
        return SCurveProfile(
            start, end, travel.max_speed, travel.max_acceleration, travel.max_jerk
        )
    return TrapezoidalProfile(start, end, travel.max_speed, travel.max_acceleration)


def check_options(options: argparse.Namespace) -> None:
    """Check and convert the numeric options by their schemas (OPTION_SCHEMAS), in place.

    An excitation frequency above half of --rate (the Nyquist frequency of the CSV) is refused
    as the signal generator refuses one above half its publish_rate.

    Raises:
        ParameterError: the first refused option, in its schema's words.
    """
    for option, schema in OPTION_SCHEMAS.items():
        attribute = option.removeprefix('--').replace('-', '_')
        value = getattr(options, attribute)
        if value is not None:
            setattr(options, attribute, schema.check(value))
    if options.excitation_amplitude != 0.0:  # the CSV samples e(t) at --rate
        check_below_nyquist('frequency', 'sine', options.excitation_frequency, options.rate)


def run(options: argparse.Namespace) -> SimulationResult:
    """Run the scenario described by the parsed options."""
    check_options(options)
    params = parameters_from_arguments(options.params_file, options.param)
    check_modes_resolved(params, fixed_step_rate(options.rate), rate_name='--rate')
    profile = build_profile(params, options)
    excitation = build_excitation(options)
    duration = run_duration(options, profile)
    return simulate(
        params,
        profile,
        excitation,
        duration=duration,
        rate=options.rate,
        initial_amplitude=options.initial_amplitude,
        method=options.method,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim offline`."""
    options = build_parser().parse_args(argv)
    try:
        csv = check_output_file(options.csv, option='--csv')
        plot = check_output_file(options.plot, option='--plot') if options.plot else None
        result = run(options)
        write_output(csv, result.to_csv)
        if plot is not None:
            from hoist_rig_sim.tools.plots import plot_run

            write_output(plot, lambda p: plot_run(result, p))
    except BrokenPipeError:  # `--csv - | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        print('ERROR: --csv: the reader closed the pipe before the end', file=sys.stderr)
        return 1
    except (HoistRigSimError, OSError) as error:
        print(f'ERROR: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('ERROR: interrupted: nothing written', file=sys.stderr)
        return 130
    # The summary goes to stderr when the CSV is standard output: the CSV stays clean.
    to_stdout = any(t is not None and str(t.path) == STDOUT for t in (csv, plot))
    summary = sys.stderr if to_stdout else sys.stdout
    print(
        f'offline: {len(result.t)} samples, t = 0 .. {result.t[-1]:g} s -> {shown(options.csv)}',
        file=summary,
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
