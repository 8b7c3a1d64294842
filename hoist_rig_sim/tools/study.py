"""`study`: run a parameter study (grid or sampled) of the offline model on Dask.

    study CONFIG.yaml --out DIR [--workers N | --scheduler ADDRESS] [--resume]

Everything that can refuse the study (the YAML, every case's values, --out) is checked before
any case runs. Exit 0 when every case ran (a faulted case is a row), 1 when a value is refused
or the study could not complete (then what finished is written and the resume command
printed), 2 for usage errors and a CONFIG that is not readable YAML. msg_docs/study.md is the
reference.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from contextlib import ExitStack
import os
import shlex
import signal
import sys
from typing import Any

from hoist_rig_sim.usage import EXIT_FAILED, EXIT_OK, EXIT_USAGE, OneLineParser

__all__ = ['build_parser', 'main']

WORKER_WAIT_S = 60.0  # for a scheduler (--scheduler) that has no worker yet


def build_parser() -> argparse.ArgumentParser:
    """The command line of CONTRACT.md."""
    parser = OneLineParser(
        prog='study',
        description='Run a parameter study of the offline rope model (grid or sampled axes) '
        'on Dask: a LocalCluster on this machine (one worker per core) or any running '
        'scheduler. Writes DIR/results.parquet, results.csv, summary.json and plots.',
        epilog='Example: study config/studies/resonance_map.yaml --out map/ --workers 2. '
        'Exit 0: every case ran; 1: a refused value or an incomplete study; 2: usage.',
    )
    parser.add_argument('config', metavar='CONFIG.yaml', help='the study (msg_docs/study.md)')
    parser.add_argument('--out', required=True, metavar='DIR', help='output folder (new)')
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        '--workers',
        type=_positive_integer,
        metavar='N',
        help='LocalCluster worker processes, one thread each (default: one per core)',
    )
    where.add_argument(
        '--scheduler',
        metavar='ADDRESS',
        help='a running Dask scheduler, e.g. tcp://127.0.0.1:8786 (dask scheduler / worker)',
    )
    parser.add_argument(
        '--resume',
        action='store_true',
        help='continue the study in DIR: run only the cases not written yet',
    )
    return parser


def _positive_integer(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer >= 1, got {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'expected an integer >= 1, got {value}')
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim study`."""
    # One BLAS thread per process (the LocalCluster's workers inherit it): a worker is a core.
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    options = build_parser().parse_args(argv)
    from hoist_rig_sim.errors import HoistRigSimError
    from hoist_rig_sim.studies.config import StudyFileError

    try:
        return _run(options)
    except StudyFileError as error:
        print(f'ERROR: {error}', file=sys.stderr)
        return EXIT_USAGE
    except (HoistRigSimError, OSError) as error:
        print(f'ERROR: {error}', file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print('ERROR: interrupted before any case ran: nothing written', file=sys.stderr)
        return EXIT_FAILED


def _run(options: argparse.Namespace) -> int:
    from hoist_rig_sim.studies.cluster import open_client
    from hoist_rig_sim.studies.engine import prepare_study
    from hoist_rig_sim.tools._arguments import check_writable

    check_writable(options.out, option='--out', folder=True)
    study = prepare_study(options.config, options.out, resume=options.resume)
    try:
        with ExitStack() as stack:
            client = _start_client(stack, open_client, options)
            summary = _execute(study, client)
    except KeyboardInterrupt:  # outside the batches' loop (which stops cleanly by itself)
        print(
            f'ERROR: interrupted: the finished batches are in {options.out}/parts; resume '
            f'with: {shlex.join(_resume_command(options))}',
            file=sys.stderr,
        )
        return EXIT_FAILED
    return _report(options, summary)


def _execute(study: Any, client: Any) -> dict[str, Any]:
    from hoist_rig_sim.studies.cluster import ClusterError, describe
    from hoist_rig_sim.studies.engine import execute_study
    from hoist_rig_sim.studies.progress import Progress

    cluster = describe(client)
    if cluster.workers == 0:
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            raise ClusterError(
                f'the Dask scheduler at {cluster.scheduler} has no workers '
                f'(waited {WORKER_WAIT_S:g} s): start some with dask worker {cluster.scheduler}'
            ) from None
        cluster = describe(client)
    dashboard = f', dashboard {cluster.dashboard}' if cluster.dashboard else ''
    print(
        f'study: {len(study.cases)} cases in {len(study.layout)} batches '
        f'({study.pending_cases} to run) on {cluster.kind} with {cluster.workers} '
        f'workers, scheduler {cluster.scheduler}{dashboard}',
        flush=True,
    )
    return execute_study(study, client, Progress())


def _start_client(stack: ExitStack, open_client: Any, options: argparse.Namespace) -> Any:
    """The client of `options`' cluster, entered into `stack`.

    Ctrl-C is ignored while the LocalCluster's workers start, so that they inherit it ignored
    and only this process handles it (and stops them).
    """
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return stack.enter_context(
            open_client(workers=options.workers, scheduler=options.scheduler)
        )
    finally:
        signal.signal(signal.SIGINT, previous)


def _resume_command(options: argparse.Namespace) -> list[str]:
    command = ['study', options.config, '--out', options.out, '--resume']
    if options.workers:
        command += ['--workers', str(options.workers)]
    if options.scheduler:
        command += ['--scheduler', options.scheduler]
    return command


def _report(options: argparse.Namespace, summary: dict[str, Any]) -> int:
    cases, completed = summary['cases'], summary['completed']
    retried = summary['retried_batches']
    retried_text = f', {retried} batches retried after a lost worker' if retried else ''
    if completed == cases and not summary['failed_batches']:
        print(
            f'study: {completed}/{cases} cases ({summary["faulted"]} faulted) in '
            f'{summary["wall_seconds"]:.3g} s{retried_text} -> {options.out} '
            f'({", ".join(summary["outputs"])})'
        )
        return EXIT_OK
    why = (
        'interrupted'
        if summary['interrupted']
        else 'batches failed: '
        + '; '.join(
            f'batch {number}: {reason}' for number, reason in summary['failed_batches'].items()
        )
    )
    command = _resume_command(options)
    print(
        f'ERROR: study incomplete ({why}): {completed} of {cases} cases written in '
        f'{options.out}{retried_text}; resume with: {shlex.join(command)}',
        file=sys.stderr,
    )
    return EXIT_FAILED


if __name__ == '__main__':
    sys.exit(main())
