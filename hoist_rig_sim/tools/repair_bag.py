"""`repair_bag`: recover a bag cut off by a crash (SIGKILL, power loss, a full disk).

    ros2 run hoist_rig_sim repair_bag BAG [--out DIR]

Scans the bag's MCAP files in order, keeps every complete chunk (and the whole messages at the
start of the chunk the cut went through), writes the index, summary and footer, rewrites
metadata.yaml (the old one kept as metadata.yaml.orig), and prints the messages recovered per
topic. Named one .mcap file, it repairs the whole bag folder that file is of. Exit 0: a
readable bag was recovered; 1: nothing could be recovered; 2: usage errors.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import sys

from hoist_rig_sim.files import PathError, check_input, check_output_folder, shown
from hoist_rig_sim.recording import RecordingError
from hoist_rig_sim.recording.repair import RepairReport, RepairUsageError, repair_bag
from hoist_rig_sim.usage import OneLineParser

EXIT_RECOVERED = 0
EXIT_NOTHING = 1
EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    """The command line of CONTRACT.md."""
    parser = OneLineParser(
        prog='repair_bag',
        description='Recover a rosbag2 bag (MCAP storage) cut off by a crash: rebuild the MCAP '
        'index and summary and metadata.yaml from every complete chunk, and print the messages '
        'recovered per topic. Exit 0 recovered, 1 nothing recoverable, 2 usage errors.',
        epilog='Example: repair_bag bags/rig_20260101-120000 --out bags/rig_repaired',
    )
    parser.add_argument(
        'bag',
        metavar='BAG',
        help='the bag folder, or one .mcap file of it (every file of its folder is repaired)',
    )
    parser.add_argument(
        '--out',
        metavar='DIR',
        help='write the repaired bag into this new folder; default: repair in place, keeping '
        'each cut file beside the repaired one as <name>.cut and metadata.yaml as '
        'metadata.yaml.orig',
    )
    return parser


def summary_lines(report: RepairReport) -> list[str]:
    """What was recovered, per file and per topic."""
    lines = []
    for entry in report.files:
        if entry.complete:
            lines.append(f'{entry.name}: complete, kept as it is ({entry.chunks} chunks)')
            continue
        lost = entry.size - entry.recovered_bytes
        text = (
            f'{entry.name}: cut off: {entry.chunks} complete chunks '
            f'({entry.recovered_bytes} of {entry.size} bytes)'
        )
        if entry.salvaged:
            text += f', {entry.salvaged} messages from the start of the cut chunk'
        if lost:
            text += f'; the last {lost} bytes held no complete chunk'
        if entry.bad_chunks:
            text += f'; {entry.bad_chunks} damaged chunks skipped'
        lines.append(text)
    counts = report.counts
    width = max((len(topic) for topic in counts), default=5)
    lines.append(f'recovered {report.message_count} messages into {shown(report.output)}:')
    lines.extend(f'  {topic:<{width}}  {counts[topic]}' for topic in sorted(counts))
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim repair_bag`."""
    parser = build_parser()
    try:
        arguments = parser.parse_args(argv)
    except SystemExit as stop:
        return EXIT_RECOVERED if stop.code == 0 else EXIT_USAGE
    try:
        check_input(arguments.bag, option='BAG')
        if arguments.out is not None:
            check_output_folder(arguments.out, option='--out', new=True)
    except PathError as error:
        print(f'repair_bag: {error}', file=sys.stderr)
        return EXIT_USAGE
    if Path(arguments.bag).is_file():
        print(f'repair_bag: {shown(arguments.bag)} is one file of a bag: repairing every file of '
              f'its folder {shown(Path(arguments.bag).parent)}')  # fmt: skip
    try:
        report = repair_bag(arguments.bag, arguments.out)
    except RecordingError as error:
        print(f'repair_bag: {error}', file=sys.stderr)
        return EXIT_USAGE if isinstance(error, RepairUsageError) else EXIT_NOTHING
    for line in summary_lines(report):
        print(line)
    if report.message_count == 0:
        print(f'repair_bag: {shown(arguments.bag)}: no complete message found', file=sys.stderr)
        return EXIT_NOTHING
    return EXIT_RECOVERED


if __name__ == '__main__':
    sys.exit(main())
