"""Speed of `demo --lockstep`: the demonstration's scenario in lockstep, as fast as possible.

Run from a sourced checkout (the installed `demo` is used, as `ros2 run` finds it):

    . ./env.sh && python bench/bench_demo.py [--runs 3] [--busy]

Each run is a whole `demo --lockstep` (simulator, controller and generator as their own
processes, the simulator recording its own run, the bag read back and checked). Printed side by
side: the rig time of the run (the plan + 1 s at rest) against the wall time it took (from the
first joint state to the plan's end, as the demo measures it, and the whole command including
start-up and the checks), the real-time factor, the target (the plan in at most a third of its
duration), and a plain Python loop's ns per iteration measured in the same run. `--busy` keeps
one core busy with a process of this bench for the whole measurement (ended by its pid).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))

from _support import python_loop_ns
from ros_support import installed_executable

from hoist_rig_sim.processes import ros_environment
from hoist_rig_sim.testing import private_domain

TARGET_FRACTION = 1.0 / 3.0  # the plan in at most a third of its duration
WALL_LINE = re.compile(r'^([\d.]+) s of rig time in ([\d.]+) s of wall time', re.MULTILINE)
PLAN_LINE = re.compile(r'of the ([\d.]+) s plan recorded', re.MULTILINE)


def one_run(directory: Path) -> tuple[float, float, float, float, int]:
    """(plan s, rig s, wall s of the run, wall s of the command, exit code) of one demo."""
    with private_domain() as domain_id:
        start = time.monotonic()
        result = subprocess.run(
            [str(installed_executable('demo')), '--lockstep', '--bag', str(directory / 'bag')],
            env=ros_environment(domain_id=domain_id),
            capture_output=True,
            text=True,
            timeout=600,
            check=False,
        )
        command_s = time.monotonic() - start
    wall = WALL_LINE.search(result.stdout)
    plan = PLAN_LINE.search(result.stdout)
    if result.returncode != 0 or not wall or not plan:
        print(result.stdout + result.stderr, file=sys.stderr)
        return math.nan, math.nan, math.nan, command_s, result.returncode
    return float(plan[1]), float(wall[1]), float(wall[2]), command_s, result.returncode


def main() -> int:
    """Measure and print."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=1, help='demos in a row (default 1)')
    parser.add_argument('--busy', action='store_true', help='keep one core busy meanwhile')
    options = parser.parse_args()
    busy = None
    if options.busy:
        busy = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
    try:
        loop_ns = python_loop_ns()
        rows = []
        with tempfile.TemporaryDirectory(prefix='bench_demo_') as tmp:
            for k in range(options.runs):
                rows.append(one_run(Path(tmp) / f'run{k}'))
        loop_after_ns = python_loop_ns()
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
    load = 'one core kept busy' if options.busy else 'no load added by the bench'
    print(f'demo --lockstep, {options.runs} run(s), {load}')
    print(f'plain Python loop `x += i * 0.5`: {loop_ns:.0f} ns per iteration before, '
          f'{loop_after_ns:.0f} after')  # fmt: skip
    print(f'{"run":>3}  {"plan s":>7}  {"rig s":>6}  {"wall s":>6}  {"x real time":>11}  '
          f'{"plan in wall s":>14}  {"target":>6}  {"command s":>9}  exit')  # fmt: skip
    failed = 0
    for k, (plan_s, rig_s, wall_s, command_s, code) in enumerate(rows):
        target = plan_s * TARGET_FRACTION
        factor = rig_s / wall_s if wall_s else math.nan
        print(f'{k + 1:>3}  {plan_s:7.2f}  {rig_s:6.2f}  {wall_s:6.2f}  {factor:11.2f}  '
              f'{plan_s / factor:14.2f}  {target:6.2f}  {command_s:9.1f}  {code}')  # fmt: skip
        failed += code != 0
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
