"""Speed of `compare --against-model` on a 10-minute bag, whole process, measured side by side.

The bag: a forced down run (the reference-bag generator, full travel, seed 0, excitation at
f_1 of mid-travel, EXCITATION_M), then free up and down runs, strung together to 10 minutes,
every stamp and log time shifted on: about 600 000 IMU samples, as many exciter commands and
applied inputs, 60 000 joint states and speed commands, 30 000 rope states, written with mcap's
writer (zstd chunks) the way the simulator's own bag holds them, with the first run's
parameters in the file's context record (where compare reads them in a plain MCAP file); a
second copy without the applied inputs is what `ros2 bag record` gives. The bags are built once
into --work-dir and reused.

Timed (wall clock, whole process as `ros2 run` starts it, best of --repeat):
- `compare BAG --against-model --json F` on the simulator's bag (applied inputs replayed);
- the same on the recorded copy (drive feedback);
- the first again with `--report DIR` (plots of 600 000 samples);
and, beside them, a plain Python loop iteration (`x += i * 0.5`) in ns, to scale the figures to
another machine (this one: ~90 ns; the slow target machine: 200-250 ns).

Target: at most 60 s on the slow machine, i.e. about 60 s x (ns here / 225 ns) here.

Run from the repository root after `make build`: python bench/bench_compare.py [--repeat N]
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path
import struct
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _support import python_loop_ns

from hoist_rig_sim import topics
from hoist_rig_sim.analysis.bag_reader import CONTEXT_RECORD, RawBag, read_raw
from hoist_rig_sim.tools.reference_bags import Scenario, write_scenario

MINUTES = 10.0
# m: a fifth of the reference bags' 5e-4 m, in the first run only. The model has no damping:
# a forced run after a forced run adds energy each time, and the model diverges at the top.
EXCITATION_M = 1e-4
SLOW_LOOP_NS = 225.0  # the slow machine's plain loop iteration
TARGET_SLOW_S = 60.0
HEADER_TOPICS = (topics.IMU, topics.JOINT_STATES)
STAMPED_ARRAYS = {topics.ROPE_STATE: None, topics.APPLIED_INPUTS: None}  # data[0] = stamp (s)


def _shift(topic: str, data: bytes, shift_ns: int, widths: dict[str, int]) -> bytes:
    if topic in HEADER_TOPICS:
        sec, nanosec = struct.unpack_from('<iI', data, 4)
        sec, nanosec = divmod(sec * 1_000_000_000 + nanosec + shift_ns, 1_000_000_000)
        return data[:4] + struct.pack('<iI', sec, nanosec) + data[12:]
    if topic in STAMPED_ARRAYS:
        at = len(data) - 8 * widths[topic]  # the data sequence ends the message
        (stamp,) = struct.unpack_from('<d', data, at)
        return data[:at] + struct.pack('<d', stamp + shift_ns * 1e-9) + data[at + 8 :]
    return data


def build_bags(folder: Path) -> tuple[Path, Path]:
    """The 10-minute bags (with and without applied inputs) in `folder`, built once."""
    # v2: with the run's parameters (the first bags had none)
    own, recorded = folder / 'ten_minutes_own_v2.mcap', folder / 'ten_minutes_recorded_v2.mcap'
    if own.exists() and recorded.exists():
        return own, recorded
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore

    from hoist_rig_sim.analysis.messages import decode_multiarray

    store = get_typestore(Stores.ROS2_JAZZY)
    started = time.perf_counter()
    runs: list[RawBag] = []
    with tempfile.TemporaryDirectory() as temporary:
        for name, direction, amplitude in (
            ('forced_down', 'down', EXCITATION_M),
            ('free_up', 'up', 0.0),
            ('free_down', 'down', 0.0),
        ):
            path = Path(temporary) / name
            write_scenario(Scenario(name, direction, 0.0, amplitude), path)
            runs.append(read_raw(path))
    widths = {
        topic: decode_multiarray(runs[0].topics[topic])[1].shape[1] for topic in STAMPED_ARRAYS
    }
    spans = [max(raw.log_time_ns[-1] for raw in run.topics.values()) for run in runs]
    origin = min(raw.log_time_ns[0] for raw in runs[0].topics.values())
    for path, drop in ((own, ()), (recorded, (topics.APPLIED_INPUTS,))):
        with path.open('wb') as stream:
            writer = Writer(stream, compression=CompressionType.ZSTD)
            writer.start(profile='ros2', library='bench_compare')
            # the run's parameters, where compare finds them in a plain MCAP file: without
            # them it compared against a model of the default rig, not the one recorded
            custom = runs[0].metadata.get('custom_data', {})
            writer.add_metadata(CONTEXT_RECORD, {str(k): str(v) for k, v in custom.items()})
            channels = {}
            for topic, raw in runs[0].topics.items():
                if topic in drop:
                    continue
                text, _ = store.generate_msgdef(raw.msgtype, ros_version=2)
                schema = writer.register_schema(raw.msgtype, 'ros2msg', text.encode())
                channels[topic] = writer.register_channel(topic, 'cdr', schema)
            events = [
                sorted(
                    (time_ns, topic, data)
                    for topic, raw in run.topics.items()
                    if topic in channels
                    for time_ns, data in zip(raw.log_time_ns, raw.data, strict=True)
                )
                for run in runs
            ]
            shift, index = 0, 0
            order = [0, *itertools.islice(itertools.cycle((1, 2)), 1000)]
            while shift < MINUTES * 60e9:
                run = order[index]
                begin = events[run][0][0]
                offset = origin + shift - begin
                for time_ns, topic, data in events[run]:
                    writer.add_message(
                        channels[topic],
                        time_ns + offset,
                        _shift(topic, data, offset, widths),
                        time_ns + offset,
                    )
                shift += spans[run] - begin  # the next run starts one sample on
                index += 1
            writer.finish()
    print(f'built the 10-minute bags in {time.perf_counter() - started:.1f} s: {own}, {recorded}')
    return own, recorded


def timed(command: list[str], repeat: int) -> float:
    """Best wall time (s) of the whole process."""
    best = float('inf')
    for _ in range(repeat):
        start = time.perf_counter()
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        elapsed = time.perf_counter() - start
        if result.returncode != 0:
            raise SystemExit(f'{" ".join(command)} failed:\n{result.stderr}')
        best = min(best, elapsed)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=2, help='runs per figure (best is shown)')
    parser.add_argument(
        '--work-dir', type=Path, default=Path(tempfile.gettempdir()) / 'hoist_bench_compare'
    )
    options = parser.parse_args()
    options.work_dir.mkdir(parents=True, exist_ok=True)
    own, recorded = build_bags(options.work_dir)
    from ament_index_python.packages import get_package_prefix

    executable = str(
        Path(get_package_prefix('hoist_rig_sim')) / 'lib' / 'hoist_rig_sim' / 'compare'
    )
    out = ['--json', str(options.work_dir / 'figures.json')]
    report = ['--report', str(options.work_dir / 'report')]
    rows = [
        ('applied inputs (simulator bag)', [executable, str(own), '--against-model', *out]),
        ('drive feedback (recorded bag)', [executable, str(recorded), '--against-model', *out]),
        ('applied inputs + --report', [executable, str(own), '--against-model', *out, *report]),
    ]
    loop = python_loop_ns()
    budget = TARGET_SLOW_S * loop / SLOW_LOOP_NS
    print(f'Python loop iteration here: {loop:.0f} ns (slow machine {SLOW_LOOP_NS:.0f} ns)')
    print(f'target: <= {TARGET_SLOW_S:.0f} s there, i.e. <= {budget:.1f} s here\n')
    print(
        f'| {MINUTES:.0f}-minute bag, compare --against-model '
        '| wall s here | est. slow machine s | loop ns |'
    )
    print('| --- | ---: | ---: | ---: |')
    for label, command in rows:
        seconds = timed(command, options.repeat)
        print(f'| {label} | {seconds:.1f} | {seconds * SLOW_LOOP_NS / loop:.1f} | {loop:.0f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
