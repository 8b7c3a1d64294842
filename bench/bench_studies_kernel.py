"""The study engine's model runs: batched kernel vs one case at a time, and `identify`.

- Cases per second on one core (BLAS and numba threads pinned to 1) of the default scenario:
  the paper's down run 0.8 -> 4.8 m plus 1 s at rest, 'paper' nonlinearity, 1 kHz output, an
  initial first-mode amplitude of 1 mm and a sine excitation of 0.1 mm whose frequency differs
  from case to case (5 .. 25 Hz), for n = 4 and n = 16: `simulate` called case after case (the
  single-case kernel, what a study did before) against `model.batch.simulate_batch` on the same
  cases (the batched kernel). Both include everything a case costs (inputs, model set-up,
  outputs). Best of --repeat, wall time; the CPU time of the process beside it.
- `identify` of a bag of the simulator run with car.mass:=12 (short travel 0.8 -> 1.6 m, forced
  run, default sensor noise) from the default 15 kg, `--workers 2`, as a whole process: wall
  time and the car mass error.

Run from the repository root after `make build`:
python bench/bench_studies_kernel.py [--repeat N] [--cases N] [--skip-identify]
"""

from __future__ import annotations

import os

for _variable in (
    'OMP_NUM_THREADS',
    'OPENBLAS_NUM_THREADS',
    'MKL_NUM_THREADS',
    'NUMBA_NUM_THREADS',
):
    os.environ.setdefault(_variable, '1')

import argparse  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _support import installed_executable, python_loop_ns  # noqa: E402

from hoist_rig_sim.model import RigParameters, SineExcitation, paper_down, simulate  # noqa: E402
from hoist_rig_sim.model.batch import BatchCase, simulate_batch  # noqa: E402
from hoist_rig_sim.rig.simulation import RigConfig  # noqa: E402
from hoist_rig_sim.tools.reference_bags import scenario, write_scenario  # noqa: E402

RATE = 1000.0  # Hz
REST = 1.0  # s after the run
TARGET = 3.0  # batched / one at a time, n = 4 (issue 15)
IDENTIFY_TARGET_S = 60.0
RECORDED_MASS = 12.0


def load() -> str:
    return ' '.join(Path('/proc/loadavg').read_text().split()[:3])


def cases_of(modes: int, count: int) -> tuple[list[BatchCase], float]:
    params = RigParameters.from_flat({'model.modes': modes, 'model.nonlinearity': 'paper'})
    down = paper_down(params)
    cases = [
        BatchCase(params, down, SineExcitation(amplitude=1e-4, frequency=f), 1e-3)
        for f in np.linspace(5.0, 25.0, count)
    ]
    return cases, down.duration + REST


def timed(function, repeat: int) -> tuple[float, float]:
    """Best wall time and the CPU time of that run (s)."""
    best = (float('inf'), float('inf'))
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        function()
        best = min(best, (time.perf_counter() - wall, time.process_time() - cpu))
    return best


def one_at_a_time(cases: list[BatchCase], duration: float) -> None:
    for case in cases:
        simulate(
            case.params, case.profile, case.excitation, duration=duration, rate=RATE,
            initial_amplitude=case.initial_amplitude,
        )  # fmt: skip


def kernel_rows(count: int, repeat: int) -> list[str]:
    rows = []
    for modes in (4, 16):
        cases, duration = cases_of(modes, count)
        simulate_batch(cases[:2], duration=0.01, rate=RATE)  # kernels loaded
        one_at_a_time(cases[:1], 0.01)
        single = timed(lambda: one_at_a_time(cases, duration), repeat)  # noqa: B023
        batched = timed(lambda: simulate_batch(cases, duration=duration, rate=RATE), repeat)  # noqa: B023
        ratio = single[0] / batched[0]
        target = f' (target >= {TARGET:g})' if modes == 4 else ''
        rows.append(
            f'| n = {modes}, {count} cases of {duration:.3f} s | {count / single[0]:.1f} '
            f'({count / single[1]:.1f}) | {count / batched[0]:.1f} ({count / batched[1]:.1f}) | '
            f'{ratio:.2f}{target} | {load()} |'
        )
    return rows


def identify_row(folder: Path) -> str:
    rig = RigParameters.from_flat({'travel.max_length': 1.6, 'car.mass': RECORDED_MASS})
    bag = folder / 'mass_12'
    write_scenario(scenario('forced_down'), bag, config=RigConfig(rig=rig))
    out = folder / 'fit.json'
    command = [str(installed_executable('identify')), str(bag), '--fit', 'car.mass', '--workers',
               '2', '--json', str(out)]  # fmt: skip
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        return f'| identify failed (exit {result.returncode}): {result.stderr.strip()} | | |'
    figures = json.loads(out.read_text())
    mass = figures['fitted']['car.mass']
    error = abs(mass - RECORDED_MASS) / RECORDED_MASS
    return (
        f'| identify car.mass, 2 workers, whole process | {wall:.1f} s (target < '
        f'{IDENTIFY_TARGET_S:g}) | {mass:.5f} kg, error {error:.2e} (target 2e-2), '
        f'{figures["evaluations"]} model runs | {load()} |'
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=3, help='runs per figure (best is shown)')
    parser.add_argument('--cases', type=int, default=64, help='cases per figure')
    parser.add_argument('--skip-identify', action='store_true', help='only the kernels')
    options = parser.parse_args()
    loop = python_loop_ns()
    print(f'Python loop {loop:.0f} ns per iteration; load average {load()}')
    print()
    print('| one core, cases/s (CPU-time rate) | one at a time | batched | ratio | load |')
    print('| --- | ---: | ---: | ---: | --- |')
    for row in kernel_rows(options.cases, options.repeat):
        print(row)
    if not options.skip_identify:
        with tempfile.TemporaryDirectory() as folder:
            print()
            print('| identify | wall | result | load |')
            print('| --- | ---: | --- | --- |')
            print(identify_row(Path(folder)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
