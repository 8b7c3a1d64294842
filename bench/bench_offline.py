"""Speed of `offline` as a whole process: 60 s of the rig at 1 kHz to CSV, wall time.

Timed side by side (best of --repeat, each a fresh process started as `ros2 run` starts it):
- `offline --profile constant --length 2 --duration 60 --excitation-amplitude 1e-4
  --excitation-frequency 3 --csv F` (60 001 rows), and the same for the paper's down run;
- the same constant run with numba's JIT kernels (HOIST_RIG_SIM_NO_AOT=1: what `offline` costs
  where `make build` could not build the ahead-of-time module, hoist_rig_sim/model/_compiled.py);
- what any such process costs before it computes: the interpreter alone, importing numpy,
  importing numba, numba's floor (import + first call of a trivial kernel from its cache), and
  the interpreter importing `offline` (numpy, the model);
- in one process: the first call of the kernels (the prebuilt module, or numba's cache), the
  60 s run, and writing its CSV;
and a plain Python loop iteration (`x += i * 0.5`) in ns beside them (this machine ~90 ns, the
slow target 200-250 ns), the load average, and what `python -X importtime offline ...` shows of
numba, scipy and llvmlite (nothing: with the prebuilt kernels the path imports none of them).
Target: 60 s simulated in at most 0.6 s (100x real time).

Run from the repository root after `make build`: python bench/bench_offline.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _support import python_loop_ns

SIMULATED_S = 60.0
NUMBA_FLOOR = """
from numba import njit


@njit(cache=True)
def one_more(x):
    return x + 1.0


one_more(1.0)
"""
PHASES = """
import time
start = time.perf_counter()
from hoist_rig_sim.model.excitation import SineExcitation
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.model.profiles import ConstantLength
from hoist_rig_sim.model.simulate import simulate
imported = time.perf_counter()
args = (RigParameters(), ConstantLength(2.0), SineExcitation(amplitude=1e-4, frequency=3.0))
simulate(*args, duration=0.002, rate=1000.0)
loaded = time.perf_counter()
result = simulate(*args, duration=60.0, rate=1000.0)
ran = time.perf_counter()
result.to_csv({csv!r})
written = time.perf_counter()
print(imported - start, loaded - imported, ran - loaded, written - ran)
"""


def best(command: list[str], repeat: int, env: dict[str, str] | None = None) -> float:
    """Best wall time (s) of a fresh process."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        # from elsewhere than the checkout: `python -c` would import its source tree first
        subprocess.run(
            command, check=True, capture_output=True, env=env, cwd=tempfile.gettempdir()
        )
        times.append(time.perf_counter() - start)
    return min(times)


def imported_heavy_modules(command: list[str]) -> list[str]:
    """The numba, scipy and llvmlite modules a process imports (`python -X importtime`)."""
    result = subprocess.run(
        command, check=True, capture_output=True, text=True, cwd=tempfile.gettempdir()
    )
    names = [line.rsplit('|', 1)[-1].strip() for line in result.stderr.splitlines()]
    return [name for name in names if name.split('.')[0] in ('numba', 'scipy', 'llvmlite')]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=5, help='runs per figure (best is shown)')
    options = parser.parse_args()
    from ament_index_python.packages import get_package_prefix

    offline = str(Path(get_package_prefix('hoist_rig_sim')) / 'lib' / 'hoist_rig_sim' / 'offline')
    with tempfile.TemporaryDirectory() as folder:
        csv = str(Path(folder) / 'run.csv')
        constant = [
            offline,
            '--profile',
            'constant',
            '--length',
            '2',
            '--duration',
            '60',
            '--excitation-amplitude',
            '1e-4',
            '--excitation-frequency',
            '3',
            '--csv',
            csv,
        ]
        down = [offline, '--profile', 'down', '--duration', '60', '--initial-amplitude', '1e-3',
                '--csv', csv]  # fmt: skip
        jit_env = {**os.environ, 'HOIST_RIG_SIM_NO_AOT': '1'}
        one_blas_thread = {'OPENBLAS_NUM_THREADS': '1', **os.environ}  # as `offline` runs
        best([*constant], 1, env=jit_env)  # numba's cache is filled (a no-op when it already is)
        floor_script = Path(folder) / 'numba_floor.py'
        floor_script.write_text(NUMBA_FLOOR)
        best([sys.executable, str(floor_script)], 1)  # its cache too
        whole = best(constant, options.repeat)
        whole_down = best(down, options.repeat)
        whole_jit = best(constant, options.repeat, env=jit_env)
        bare = best([sys.executable, '-c', 'pass'], options.repeat)
        numpy_only = best([sys.executable, '-c', 'import numpy'], options.repeat)
        numba_only = best([sys.executable, '-c', 'import numba'], options.repeat)
        numba_floor = best([sys.executable, str(floor_script)], options.repeat)
        imports = best(
            [sys.executable, '-c', 'import hoist_rig_sim.tools.offline'], options.repeat
        )
        heavy = imported_heavy_modules([sys.executable, '-X', 'importtime', *constant])
        phases = min(
            (
                [float(x) for x in subprocess.run(
                    [sys.executable, '-c', PHASES.format(csv=csv)],
                    check=True, capture_output=True, text=True, env=one_blas_thread, cwd=folder,
                ).stdout.split()]
                for _ in range(options.repeat)
            ),
            key=sum,
        )  # fmt: skip
    loop = python_loop_ns()
    load = ' '.join(Path('/proc/loadavg').read_text().split()[:3])
    rows = [
        ('whole process, constant 2 m, forced', whole, SIMULATED_S / whole),
        ('whole process, down run + rest, free', whole_down, SIMULATED_S / whole_down),
        ('whole process, constant 2 m, numba JIT kernels', whole_jit, SIMULATED_S / whole_jit),
        ('interpreter alone (`python -c pass`)', bare, None),
        ('`python -c "import numpy"`', numpy_only, None),
        ('`python -c "import numba"`', numba_only, None),
        ('numba floor: import + a trivial kernel from its cache', numba_floor, None),
        ('interpreter + import offline (numpy, model)', imports, None),
        ('in one process: imports', phases[0], None),
        ('in one process: first call of the kernels', phases[1], None),
        ('in one process: the 60 s run', phases[2], SIMULATED_S / phases[2]),
        ('in one process: CSV of 60 001 rows', phases[3], None),
    ]
    print(f'load average {load}; offline imported {len(heavy)} modules of numba, scipy, '
          f'llvmlite{": " + ", ".join(heavy[:5]) if heavy else ""}')  # fmt: skip
    print(f'| offline, {SIMULATED_S:.0f} s at 1 kHz (loop {loop:.0f} ns) | wall s | x real time |')
    print('| --- | ---: | ---: |')
    for label, seconds, factor in rows:
        print(f'| {label} | {seconds:.3f} | {"" if factor is None else f"{factor:.0f}"} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
