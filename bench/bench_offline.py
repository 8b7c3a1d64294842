"""Speed of `offline` as a whole process: 60 s of the rig at 1 kHz to CSV, wall time.

Timed side by side (best of --repeat, each a fresh process started as `ros2 run` starts it):
- `offline --profile constant --length 2 --duration 60 --excitation-amplitude 1e-4
  --excitation-frequency 3 --csv F` (60 001 rows), and the same for the paper's down run;
- what any such process costs before it computes: the interpreter alone, and the interpreter
  importing `offline` (numpy, numba, the model);
- in one process: loading the compiled kernels from numba's cache (first call), the 60 s run,
  and writing its CSV;
and a plain Python loop iteration (`x += i * 0.5`) in ns beside them (this machine ~90 ns, the
slow target 200-250 ns). Target: 60 s simulated in at most 0.6 s (100x real time).

Run from the repository root after `make build`: python bench/bench_offline.py [--repeat N]
"""

from __future__ import annotations

import argparse
from pathlib import Path
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_compare import loop_ns

SIMULATED_S = 60.0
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


def best(command: list[str], repeat: int) -> float:
    """Best wall time (s) of a fresh process."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return min(times)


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
        best([*constant], 1)  # numba's cache is filled (a no-op when it already is)
        whole = best(constant, options.repeat)
        whole_down = best(down, options.repeat)
        bare = best([sys.executable, '-c', 'pass'], options.repeat)
        imports = best(
            [sys.executable, '-c', 'import hoist_rig_sim.tools.offline'], options.repeat
        )
        phases = min(
            (
                [float(x) for x in subprocess.run(
                    [sys.executable, '-c', PHASES.format(csv=csv)],
                    check=True, capture_output=True, text=True,
                ).stdout.split()]
                for _ in range(options.repeat)
            ),
            key=sum,
        )  # fmt: skip
    loop = loop_ns()
    rows = [
        ('whole process, constant 2 m, forced', whole, SIMULATED_S / whole),
        ('whole process, down run + rest, free', whole_down, SIMULATED_S / whole_down),
        ('interpreter alone', bare, None),
        ('interpreter + import offline (numpy, numba, model)', imports, None),
        ('in one process: imports', phases[0], None),
        ('in one process: kernels loaded from the cache', phases[1], None),
        ('in one process: the 60 s run', phases[2], SIMULATED_S / phases[2]),
        ('in one process: CSV of 60 001 rows', phases[3], None),
    ]
    print(f'| offline, {SIMULATED_S:.0f} s at 1 kHz (loop {loop:.0f} ns) | wall s | x real time |')
    print('| --- | ---: | ---: |')
    for label, seconds, factor in rows:
        print(f'| {label} | {seconds:.3f} | {"" if factor is None else f"{factor:.0f}"} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
