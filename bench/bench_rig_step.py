"""Per-sample cost of the rig's compiled sample, beside the Python path it replaced.

Run: python bench/bench_rig_step.py [--samples N] [--baseline REV] [--no-startup]

In one run, each figure measured in its own fresh process (so nothing is shared but the machine):

1. a bare Python loop ``x += i * 0.5`` (ns per iteration): the machine's speed, beside the
   figures (the issue's slow target machine: 200-250 ns);
2. `RigSimulation.step_sample` called from Python, n = 4 and n = 16 (us per sample);
3. `RigSimulation.step_block` per sample, blocks of 10 (a 10 ms lockstep or as-fast-as-possible
   period at 1 kHz) and 1000 samples;
4. the same `step_sample` in the code of --baseline (default: the commit before the compiled
   rig), unpacked with ``git archive`` into a temporary directory: the Python path;
5. start-up: import, building the rig and its first calls, with numba's cache warm and cold
   (an empty NUMBA_CACHE_DIR: every kernel compiled).

Scenario of bench_rig_node.py's step_sample: default parameters ('paper' nonlinearity), rope at
2.8 m, motor setpoint +/- 60 rad/s reversing every 2 s, exciter command 5e-4 sin(pi t / 1 s).
Each timing is the best of 5 loops, as wall time (perf_counter) and as the process's CPU time
(thread_time, which a busy neighbour inflates less).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parent.parent
REPEATS = 5


def best_of(function, count: int) -> tuple[float, float]:
    """(wall, CPU) seconds per call of function(k), k = 0 .. count - 1, best of REPEATS."""
    wall = cpu = math.inf
    for _ in range(REPEATS):
        start_wall, start_cpu = time.perf_counter(), time.thread_time()
        for k in range(count):
            function(k)
        wall = min(wall, (time.perf_counter() - start_wall) / count)
        cpu = min(cpu, (time.thread_time() - start_cpu) / count)
    return wall, cpu


_MODULE_LOOP = """
start_wall, start_cpu = time.perf_counter(), time.thread_time()
x = 0.0
for i in range(count):
    x += i * 0.5
wall, cpu = time.perf_counter() - start_wall, time.thread_time() - start_cpu
"""


def bare_loop(count: int) -> dict[str, float]:
    """Cost of a plain Python loop x += i * 0.5 (ns per iteration), best of REPEATS.

    Both in a function (local variables) and at module level (globals, as a script's top level
    runs it): the issue's 200-250 ns on the slow machine is a loop typed at the top level.
    """
    wall = cpu = module_wall = module_cpu = math.inf
    for _ in range(REPEATS):
        start_wall, start_cpu = time.perf_counter(), time.thread_time()
        x = 0.0
        for i in range(count):
            x += i * 0.5
        wall = min(wall, (time.perf_counter() - start_wall) / count)
        cpu = min(cpu, (time.thread_time() - start_cpu) / count)
        module: dict[str, object] = {'time': time, 'count': count}
        exec(_MODULE_LOOP, module)
        module_wall = min(module_wall, float(module['wall']) / count)  # type: ignore[arg-type]
        module_cpu = min(module_cpu, float(module['cpu']) / count)  # type: ignore[arg-type]
    return {
        'wall_ns': wall * 1e9,
        'cpu_ns': cpu * 1e9,
        'module_wall_ns': module_wall * 1e9,
        'module_cpu_ns': module_cpu * 1e9,
    }


def make_rig(modes: int):  # the baseline's RigSimulation is another class: no annotation
    from hoist_rig_sim.rig import RigConfig, RigSimulation

    return RigSimulation(RigConfig.from_flat({'model.modes': modes, 'initial_length': 2.8}))


def setpoint(k: int) -> float:
    return 60.0 if (k // 2000) % 2 else -60.0


def command(k: int) -> float:
    return 5e-4 * math.sin(math.pi * k * 1e-3)


def worker_step_sample(modes: int, samples: int) -> dict[str, float]:
    rig = make_rig(modes)
    step = rig.step_sample
    step(motor_setpoint=0.0, exciter_command=0.0, command_age=0.0)  # load the kernels

    def one(k: int) -> None:
        step(motor_setpoint=setpoint(k), exciter_command=command(k), command_age=0.0)

    def inputs_only(k: int) -> None:  # the loop and the commands, without the rig
        setpoint(k), command(k)

    wall, cpu = best_of(one, samples)
    wall_inputs, cpu_inputs = best_of(inputs_only, samples)
    return {'wall_us': (wall - wall_inputs) * 1e6, 'cpu_us': (cpu - cpu_inputs) * 1e6}


def worker_step_block(modes: int, samples: int, block: int) -> dict[str, float]:
    rig = make_rig(modes)
    rig.step_block(1, motor_setpoint=0.0, exciter_command=0.0, command_age=0.0)
    blocks = max(samples // block, 1)

    def one(k: int) -> None:
        # the commands change per block, as they would between command polls
        rig.step_block(
            block,
            motor_setpoint=setpoint(k * block),
            exciter_command=command(k * block),
            command_age=0.0,
        )

    wall, cpu = best_of(one, blocks)
    return {'wall_us': wall / block * 1e6, 'cpu_us': cpu / block * 1e6}


def worker_startup() -> dict[str, float]:
    start = time.perf_counter()
    from hoist_rig_sim.rig import RigConfig, RigSimulation

    imported = time.perf_counter()
    rig = RigSimulation(RigConfig())
    built = time.perf_counter()
    rig.step_sample(motor_setpoint=0.0, exciter_command=0.0, command_age=0.0)
    stepped = time.perf_counter()
    rig.step_block(10, motor_setpoint=0.0, exciter_command=0.0, command_age=0.0)
    blocked = time.perf_counter()
    return {
        'import_s': imported - start,
        'build_s': built - imported,
        'first_step_sample_s': stepped - built,
        'first_step_block_s': blocked - stepped,
        'total_s': blocked - start,
    }


def run_worker(
    arguments: list[str], *, path: Path, environment: dict[str, str] | None = None
) -> dict[str, float]:
    """Run this script as a worker in a fresh process with hoist_rig_sim from path."""
    env = os.environ | (environment or {})
    env['PYTHONPATH'] = os.pathsep.join([str(path), env.get('PYTHONPATH', '')])
    env['OMP_NUM_THREADS'] = env['OPENBLAS_NUM_THREADS'] = env['NUMBA_NUM_THREADS'] = '1'
    result = subprocess.run(
        [sys.executable, __file__, '--worker', *arguments],
        env=env,
        cwd=tempfile.gettempdir(),  # never the checkout's own package by accident
        capture_output=True,
        text=True,
        check=False,
    )
    if result.returncode != 0:
        raise RuntimeError(f'worker {arguments} failed:\n{result.stderr}')
    return dict(json.loads(result.stdout.splitlines()[-1]))


def default_baseline() -> str:
    """The commit before the one that added the compiled rig (rig/_kernel.py)."""
    added = subprocess.run(
        [
            'git',
            '-C',
            str(REPO),
            'log',
            '--diff-filter=A',
            '--format=%H',
            '--',
            'hoist_rig_sim/rig/_kernel.py',
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    if not added:
        raise RuntimeError('no commit adds hoist_rig_sim/rig/_kernel.py: give --baseline')
    return f'{added[-1]}^'


def unpack(revision: str, into: Path) -> str:
    """hoist_rig_sim of revision into the directory; returns its short commit id."""
    archive = subprocess.run(
        ['git', '-C', str(REPO), 'archive', revision, 'hoist_rig_sim'],
        capture_output=True,
        check=True,
    ).stdout
    subprocess.run(['tar', '-x', '-C', str(into)], input=archive, check=True)
    return subprocess.run(
        ['git', '-C', str(REPO), 'rev-parse', '--short', revision],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--samples', type=int, default=20_000, help='samples per timed loop')
    parser.add_argument('--baseline', help='revision of the Python path (default: see above)')
    parser.add_argument('--no-startup', action='store_true', help='skip the start-up figures')
    parser.add_argument('--worker', nargs='+', help=argparse.SUPPRESS)
    options = parser.parse_args()
    if options.worker:
        kind, *rest = options.worker
        if kind == 'loop':
            figures = bare_loop(int(rest[0]))
        elif kind == 'step_sample':
            figures = worker_step_sample(int(rest[0]), int(rest[1]))
        elif kind == 'step_block':
            figures = worker_step_block(int(rest[0]), int(rest[1]), int(rest[2]))
        else:
            figures = worker_startup()
        print(json.dumps(figures))
        return

    samples = options.samples
    loops = [run_worker(['loop', '2000000'], path=REPO)]
    print(f'hoist_rig_sim from {REPO}, {samples} samples per timed loop, best of {REPEATS}')
    with tempfile.TemporaryDirectory() as scratch:
        baseline = options.baseline or default_baseline()
        commit = unpack(baseline, Path(scratch))
        rows = []
        for modes in (4, 16):
            rows.append(
                (
                    modes,
                    run_worker(['step_sample', str(modes), str(samples)], path=REPO),
                    run_worker(['step_block', str(modes), str(samples), '10'], path=REPO),
                    run_worker(['step_block', str(modes), str(samples), '1000'], path=REPO),
                    run_worker(
                        ['step_sample', str(modes), str(max(samples // 4, 1000))],
                        path=Path(scratch),
                    ),
                )
            )
        loops.append(run_worker(['loop', '2000000'], path=REPO))
        print(f'\nus per sample (wall / CPU); Python path = step_sample at {commit} ({baseline})')
        print('  n   step_sample     step_block(10)  step_block(1000)  Python path     speed-up')
        for modes, single, block10, block1000, python in rows:
            cells = [
                f'{figures["wall_us"]:6.2f} / {figures["cpu_us"]:5.2f}'
                for figures in (single, block10, block1000, python)
            ]
            ratio = python['cpu_us'] / single['cpu_us']
            print(
                f'  {modes:<3d} ' + '  '.join(f'{cell:15s}' for cell in cells) + f' {ratio:5.1f}x'
            )
        print('\nbare Python loop x += i * 0.5, ns per iteration (wall / CPU), before and after:')
        for key, where in (('', 'in a function'), ('module_', 'at module level')):
            figures = [
                f'{loop[key + "wall_ns"]:.0f} / {loop[key + "cpu_ns"]:.0f}' for loop in loops
            ]
            print(f'  {where:16s} ' + ', '.join(figures))
    if options.no_startup:
        return
    print(
        '\nstart-up in a fresh process (s): import, RigSimulation(), first step_sample, first '
        'step_block, total'
    )
    warm = run_worker(['startup'], path=REPO)
    with tempfile.TemporaryDirectory() as cache:
        cold = run_worker(['startup'], path=REPO, environment={'NUMBA_CACHE_DIR': cache})
    for name, figures in (('numba cache warm', warm), ('cold (all compiled)', cold)):
        values = ', '.join(
            f'{figures[key]:.2f}'
            for key in (
                'import_s',
                'build_s',
                'first_step_sample_s',
                'first_step_block_s',
                'total_s',
            )
        )
        print(f'  {name:20s} {values}')


if __name__ == '__main__':
    main()
