"""Speed of `study`: Dask's scaling and overhead, and the 1 000-case resonance map as a process.

Printed side by side in one run, each with the load average (`uptime`) beside it:
- in one process, the same study (a subset of the resonance map: --speeds x --frequencies cases
  of the paper's down run, n = 4, 1 kHz) on a LocalCluster of 1 worker, then of 2: cases/s of
  each (target: 2 workers >= 1.8x of 1), and the study's wall time (first submission to last
  part written) against the sum of the batches' compute time on their workers / workers
  (target: within 1.15x, i.e. Dask's and the batching's overhead under 15 %). The workers are
  started and warmed (imports, kernels loaded) before the clock starts;
- the machine's own yardstick: the same 20 cases in one plain process, then in two processes at
  once (no Dask): how much of a second core this machine gives now;
- `study config/studies/resonance_map.yaml` (1 000 cases) as a whole process, as `ros2 run`
  starts it, with the default LocalCluster: wall time from start to exit (target: under 30 s on
  the slow machine, whose Python loop is 200-250 ns per iteration; this machine's loop time is
  printed beside it).

Run from the repository root after `make build`: python bench/bench_studies.py [--skip-map]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import textwrap
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _support import python_loop_ns
from ros_support import installed_executable

REPO = Path(__file__).resolve().parents[1]
PLAIN_CASES = """
import time
from hoist_rig_sim.model import RigParameters, SineExcitation, TrapezoidalProfile, simulate
params, profile = RigParameters(), TrapezoidalProfile(0.8, 4.8, 0.3, 0.4)
excitation = SineExcitation(amplitude=5e-4, frequency=10.0)
simulate(params, profile, excitation, duration=0.05, rate=1000.0)
start = time.perf_counter()
for _ in range(20):
    simulate(params, profile, excitation, duration=profile.duration + 1.0, rate=1000.0)
print(time.perf_counter() - start)
"""


def load() -> str:
    """The load average, as `uptime` prints it."""
    return 'load ' + ' '.join(Path('/proc/loadavg').read_text().split()[:3])


def subset_study(folder: Path, speeds: int, frequencies: int) -> Path:
    """A YAML of the resonance map's scenario on a coarser grid."""
    path = folder / 'subset.yaml'
    path.write_text(
        textwrap.dedent(
            f"""
            name: resonance_subset
            seed: 2015
            base:
              params_file: {REPO / 'config' / 'paper_rig.yaml'}
              parameters: {{model.modes: 4}}
            scenario:
              profile: down
              excitation: {{amplitude: 5.0e-4, frequency: 10.0}}
            axes:
              travel.max_speed: {{linspace: [0.1, 0.55, {speeds}]}}
              excitation.frequency: {{linspace: [5.0, 25.0, {frequencies}]}}
            """
        )
    )
    return path


def warm_up() -> None:
    """On a worker: import the engine and load the kernels (what its first batch would pay)."""
    from hoist_rig_sim.model import RigParameters, SineExcitation, TrapezoidalProfile
    from hoist_rig_sim.model.batch import BatchCase, simulate_batch
    import hoist_rig_sim.studies.batches  # noqa: F401
    from hoist_rig_sim.studies.metrics import case_metrics

    params = RigParameters()
    case = BatchCase(
        params,
        TrapezoidalProfile(0.8, 4.8, 0.55, 0.4),
        SineExcitation(amplitude=5e-4, frequency=10.0),
    )
    outcome = simulate_batch([case], duration=0.05, rate=1000.0)[0]
    case_metrics(outcome, params, 10.0)


def on_workers(config: Path, folder: Path, workers: int) -> dict[str, float]:
    """The study on a warmed LocalCluster of `workers`: its summary's figures."""
    from hoist_rig_sim.studies.cluster import open_client
    from hoist_rig_sim.studies.engine import execute_study, prepare_study
    from hoist_rig_sim.studies.progress import Progress

    study = prepare_study(config, folder / f'workers_{workers}')
    with open(os.devnull, 'w') as quiet, open_client(workers=workers, dashboard=False) as client:
        client.wait_for_workers(workers)
        client.run(warm_up)
        summary = execute_study(study, client, Progress(quiet, bar=False))
    return {
        'cases': summary['cases'],
        'batches': summary['batches'],
        'wall': summary['wall_seconds'],
        'compute': summary['compute_seconds'],
    }


def plain_scaling() -> None:
    """What this machine gives two processes now: the same 20 cases in one, then in two at once.

    The yardstick of the workers' scaling: on a busy machine the second core is not there for
    Dask either.
    """

    def start() -> subprocess.Popen[str]:
        return subprocess.Popen(
            [sys.executable, '-c', PLAIN_CASES], stdout=subprocess.PIPE, text=True, cwd='/'
        )

    alone = float(start().communicate()[0])
    pair = [start(), start()]
    together = [float(process.communicate()[0]) for process in pair]
    ratio = 2 * alone / max(together)
    print(
        f'machine: 20 cases in one plain process {alone:.2f} s; two at once '
        f'{together[0]:.2f} s and {together[1]:.2f} s: {ratio:.2f}x the work of one  {load()}',
        flush=True,
    )


def scaling(folder: Path, speeds: int, frequencies: int) -> None:
    config = subset_study(folder, speeds, frequencies)
    print(f'study of {speeds} x {frequencies} cases (down run, n = 4, 1 kHz), warmed workers:')
    print(f'{"workers":>8} {"batches":>8} {"wall s":>8} {"cases/s":>8} {"compute/w s":>12} '
          f'{"wall/(compute/w)":>17}  load')  # fmt: skip
    rates = {}
    for workers in (1, 2):
        figures = on_workers(config, folder, workers)
        rates[workers] = figures['cases'] / figures['wall']
        share = figures['compute'] / workers
        print(
            f'{workers:>8} {figures["batches"]:>8} {figures["wall"]:>8.2f} '
            f'{rates[workers]:>8.2f} {share:>12.2f} {figures["wall"] / share:>17.3f}  {load()}',
            flush=True,
        )
    print(f'2 workers / 1 worker: {rates[2] / rates[1]:.2f}x cases/s (target >= 1.8x)')


def resonance_map(folder: Path) -> None:
    config = REPO / 'config' / 'studies' / 'resonance_map.yaml'
    before = load()
    began = time.perf_counter()
    result = subprocess.run(
        [str(installed_executable('study')), str(config), '--out', str(folder / 'map')],
        capture_output=True,
        text=True,
        check=False,
        cwd='/',
    )
    wall = time.perf_counter() - began
    if result.returncode != 0:
        print(f'study failed (exit {result.returncode}): {result.stderr.strip()}')
        return
    print(
        f'study resonance_map.yaml (1 000 cases, default LocalCluster, whole process): '
        f'{wall:.1f} s (target < 30 s on a 200-250 ns/iteration machine); '
        f'{before} before, {load()} after'
    )
    print('  ' + result.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--speeds', type=int, default=8, help='speeds of the scaling study')
    parser.add_argument('--frequencies', type=int, default=10, help='frequencies of it')
    parser.add_argument('--skip-map', action='store_true', help='no 1 000-case map')
    options = parser.parse_args()
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    loop = python_loop_ns()
    print(f'Python loop: {loop:.0f} ns/iteration (slow machine: 200-250); {load()}; '
          f'{len(os.sched_getaffinity(0))} cores')  # fmt: skip
    with tempfile.TemporaryDirectory(prefix='bench_studies_') as temporary:
        folder = Path(temporary)
        plain_scaling()
        scaling(folder, options.speeds, options.frequencies)
        if not options.skip_map:
            resonance_map(folder)
    return 0


if __name__ == '__main__':
    sys.exit(main())
