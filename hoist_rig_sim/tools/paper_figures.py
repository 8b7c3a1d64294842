"""`paper_figures`: reproduce the paper's Figs. 5-10 with the offline model, as PNG files.

Fig. 5 motion curves of the down - pause - up cycle; Figs. 6, 7 free responses 0.5 m above the car
going down and up; Fig. 8 the transverse vibration energy of Eq. 17 for both; Figs. 9, 10 forced
responses with passage through resonance. The paper's excitation, 5e-4 sin(pi t) m (0.5 Hz), lies
far below the rope's first natural frequency (about 6 to 37 Hz over 4.8 .. 0.8 m with Table 1), so
it is never crossed; the forced runs use the paper's amplitude at the first natural frequency of
the mid-travel length instead, which the slowly varying first frequency crosses half-way.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
import sys

from matplotlib.figure import Figure
import numpy as np

from hoist_rig_sim.control.motion_plan import build_cycle_plan
from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.files import shown, write_output
from hoist_rig_sim.model.excitation import NoExcitation, SineExcitation
from hoist_rig_sim.model.frequencies import crossing_frequency
from hoist_rig_sim.model.galerkin import RopeModel
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import paper_down, paper_up
from hoist_rig_sim.model.simulate import SimulationResult, simulate
from hoist_rig_sim.tools._arguments import (
    add_parameter_arguments,
    check_writable,
    parameters_from_arguments,
)
from hoist_rig_sim.usage import OneLineParser

PAPER_EXCITATION_AMPLITUDE = 5e-4  # m, Table 1


@dataclass(frozen=True)
class PaperRuns:
    """The offline runs behind the figures."""

    free_down: SimulationResult
    free_up: SimulationResult
    forced_down: SimulationResult
    forced_up: SimulationResult
    excitation_frequency: float  # Hz


def run_all(
    params: RigParameters, *, initial_amplitude: float, rest: float, rate: float
) -> PaperRuns:
    """The four runs: free (initial first-mode shape) and forced (from rest), down and up."""
    frequency = crossing_frequency(params)
    forcing = SineExcitation(amplitude=PAPER_EXCITATION_AMPLITUDE, frequency=frequency)
    runs = {}
    for name, profile in (('down', paper_down(params)), ('up', paper_up(params))):
        duration = profile.duration + rest
        runs[f'free_{name}'] = simulate(
            params, profile, NoExcitation(), duration=duration, rate=rate,
            initial_amplitude=initial_amplitude,
        )  # fmt: skip
        runs[f'forced_{name}'] = simulate(params, profile, forcing, duration=duration, rate=rate)
    return PaperRuns(excitation_frequency=frequency, **runs)


def figure_motion(params: RigParameters) -> Figure:
    """Fig. 5: displacement, velocity and acceleration of the down - pause - up cycle."""
    plan = build_cycle_plan(params.travel, initial_wait=0.5, pause=2.0)
    t = np.linspace(0.0, plan.duration + 0.5, 4000)
    samples = [plan.sample(float(time)) for time in t]
    figure = Figure(figsize=(8.0, 7.0), constrained_layout=True)
    axes = figure.subplots(3, 1, sharex=True)
    for axis, values, label in (
        (axes[0], [s.length for s in samples], 'rope length l (m)'),
        (axes[1], [s.speed for s in samples], 'speed v (m/s)'),
        (axes[2], [s.acceleration for s in samples], 'acceleration a (m/s$^2$)'),
    ):
        axis.plot(t, values)
        axis.set_ylabel(label)
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel('t (s)')
    figure.suptitle('Fig. 5: prescribed motion, down - pause - up (trapezoidal speed)')
    return figure


def figure_response(
    result: SimulationResult, params: RigParameters, title: str, frequency: float | None
) -> Figure:
    """Figs. 6, 7, 9, 10: displacement and acceleration 0.5 m above the car."""
    figure = Figure(figsize=(9.0, 7.5), constrained_layout=True)
    axes = figure.subplots(3, 1, sharex=True)
    axes[0].plot(result.t, result.y_sensor * 1e3, linewidth=0.7)
    axes[0].set_ylabel('y at sensor (mm)')
    axes[1].plot(result.t, result.accel_sensor, linewidth=0.7)
    axes[1].set_ylabel('accel. at sensor (m/s$^2$)')
    axes[2].plot(result.t, result.l, label='rope length l (m)')
    if frequency is not None:
        twin = axes[2].twinx()
        twin.plot(result.t, first_frequencies(result, params), color='tab:red')
        twin.axhline(frequency, color='tab:red', linestyle='--', linewidth=0.8)
        twin.set_ylabel('$f_1$ (Hz), dashed: excitation', color='tab:red')
    axes[2].set_ylabel('l (m)')
    for axis in axes:
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel('t (s)')
    figure.suptitle(title)
    return figure


def first_frequencies(
    result: SimulationResult, params: RigParameters, points: int = 200
) -> np.ndarray:
    """First natural frequency along the run (Hz), tabulated on `points` lengths."""
    model = RopeModel(params)
    lengths = np.linspace(result.l.min(), result.l.max(), points)
    table = np.array([model.natural_frequencies(float(length))[0] for length in lengths])
    return np.interp(result.l, lengths, table)


def figure_energy(runs: PaperRuns) -> Figure:
    """Fig. 8: transverse vibration energy (Eq. 17), (a) going down, (b) going up."""
    figure = Figure(figsize=(9.0, 6.0), constrained_layout=True)
    axes = figure.subplots(2, 1)
    for axis, result, label in (
        (axes[0], runs.free_down, '(a) downward: energy flows to the axial motion'),
        (axes[1], runs.free_up, '(b) upward: energy flows into the vibration'),
    ):
        axis.plot(result.t, result.energy * 1e3)
        axis.set_ylabel('energy (mJ)')
        axis.set_title(label, fontsize='medium')
        axis.grid(True, alpha=0.3)
        axis.set_xlabel('t (s)')
    figure.suptitle('Fig. 8: transverse vibration energy of Eq. (17)')
    return figure


def write_figures(
    params: RigParameters, out_dir: Path, *, initial_amplitude: float, rest: float, rate: float
) -> list[Path]:
    """Run the scenarios and write fig5 .. fig10 PNGs into out_dir; return their paths."""
    runs = run_all(params, initial_amplitude=initial_amplitude, rest=rest, rate=rate)
    f_exc = runs.excitation_frequency
    forced = f'e(t) = {PAPER_EXCITATION_AMPLITUDE:g} sin(2 pi {f_exc:.2f} t) m'
    figures = {
        'fig5_motion.png': figure_motion(params),
        'fig6_free_down.png': figure_response(
            runs.free_down, params, 'Fig. 6: free response 0.5 m above the car, downward', None
        ),
        'fig7_free_up.png': figure_response(
            runs.free_up, params, 'Fig. 7: free response 0.5 m above the car, upward', None
        ),
        'fig8_energy.png': figure_energy(runs),
        'fig9_forced_down.png': figure_response(
            runs.forced_down, params, f'Fig. 9: forced response, downward, {forced}', f_exc
        ),
        'fig10_forced_up.png': figure_response(
            runs.forced_up, params, f'Fig. 10: forced response, upward, {forced}', f_exc
        ),
    }
    paths = []
    for name, figure in figures.items():
        path = out_dir / name
        write_output(path, partial(figure.savefig, format='png', dpi=100), option='--out-dir')
        paths.append(path)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim paper_figures`."""
    parser = OneLineParser(
        prog='paper_figures',
        description=__doc__.split('\n\n')[0] if __doc__ else None,
        epilog="Runs on the paper's Table 1 (the defaults) unless told otherwise.",
    )
    add_parameter_arguments(parser)
    parser.add_argument('--out-dir', default='docs/figures', help='folder for the PNG files')
    parser.add_argument(
        '--initial-amplitude',
        type=float,
        default=1e-3,
        help='A0 of the free runs, y(x, 0) = A0 sin(pi x / l(0)) (m)',
    )
    parser.add_argument('--rest', type=float, default=1.0, help='time at rest after each run (s)')
    parser.add_argument('--rate', type=float, default=1000.0, help='sample rate (Hz)')
    options = parser.parse_args(argv)
    try:
        check_writable(options.out_dir, option='--out-dir', folder=True)
        params = parameters_from_arguments(options.params_file, options.param)
        paths = write_figures(
            params, Path(options.out_dir), initial_amplitude=options.initial_amplitude,
            rest=options.rest, rate=options.rate,
        )  # fmt: skip
    except (HoistRigSimError, OSError) as error:
        print(f'ERROR: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('ERROR: interrupted', file=sys.stderr)
        return 130
    for path in paths:
        print(shown(path))
    return 0


if __name__ == '__main__':
    sys.exit(main())
