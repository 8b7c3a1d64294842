"""Running a study on a Dask cluster: batches submitted, parts written as they finish.

The client here submits every batch that has no part yet, writes each part as its batch
finishes (in whatever order), and counts the batches that started more than once (a worker
died under them: Dask ran them again elsewhere). A batch whose result was lost with its worker
before it was fetched is waited for again (Dask recomputes it); only a batch Dask gives up on
(an error, or `allowed-failures` workers killed under it) is a failure. Ctrl-C
(KeyboardInterrupt) cancels what is left; what finished is already written, and the study can
be resumed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import time
from typing import Any
import uuid

from hoist_rig_sim.studies.batches import START_TOPIC_PREFIX, Batch, BatchOutput, run_batch
from hoist_rig_sim.studies.cases import StudyCase
from hoist_rig_sim.studies.config import StudyConfig
from hoist_rig_sim.studies.progress import Progress
from hoist_rig_sim.studies.store import StudyFolder

__all__ = ['RunOutcome', 'run_batches']


@dataclass
class RunOutcome:
    """What one run of the study did.

    Attributes:
        completed_cases: cases with a row (this run and earlier ones).
        ran_batches: batches this run computed.
        retried_batches: batches that started more than once (a worker died under them).
        failed: batch number -> why Dask gave up on it.
        interrupted: stopped by Ctrl-C.
        wall_seconds: from the first submission to the last part written (s).
        compute_seconds: the sum of the batches' compute time on their workers (s).
    """

    completed_cases: int = 0
    ran_batches: int = 0
    retried_batches: int = 0
    failed: dict[int, str] = field(default_factory=dict)
    interrupted: bool = False
    wall_seconds: float = 0.0
    compute_seconds: float = 0.0


def run_batches(
    client: Any,
    config: StudyConfig,
    cases: Sequence[StudyCase],
    layout: Sequence[Sequence[int]],
    folder: StudyFolder,
    progress: Progress,
) -> RunOutcome:
    """Run every batch of `layout` that has no part in `folder`, on `client`'s cluster."""
    from distributed import as_completed

    done = folder.finished()
    outcome = RunOutcome(completed_cases=sum(len(layout[n]) for n in done))
    progress.start(total=len(cases), done=outcome.completed_cases)
    topic = START_TOPIC_PREFIX + uuid.uuid4().hex
    batches = [
        Batch(number, tuple(cases[i] for i in indices), config.metrics, topic)
        for number, indices in enumerate(layout)
        if number not in done
    ]
    began = time.perf_counter()
    futures = [
        client.submit(run_batch, batch, key=f'{topic}-{batch.number}', pure=False)
        for batch in batches
    ]
    sizes = {batch.number: len(batch.cases) for batch in batches}
    finished = as_completed(futures)
    try:
        for future in finished:
            number = int(future.key.rsplit('-', 1)[1])
            if future.status in ('error', 'cancelled'):
                outcome.failed[number] = _reason(future)
                continue
            if future.status != 'finished':  # its result was lost with a worker: computed anew
                finished.add(future)
                continue
            result: BatchOutput = future.result()
            folder.write_part(number, result.rows)
            future.release()
            outcome.ran_batches += 1
            outcome.completed_cases += sizes[number]
            outcome.compute_seconds += result.compute_seconds
            progress.advance(sizes[number])
    except KeyboardInterrupt:
        outcome.interrupted = True
        client.cancel(futures)
    finally:
        progress.close()
    # What is on disk is what completed: Ctrl-C can land between a part's write and its count
    # (a part on disk that the summary did not count, seen in CI).
    outcome.completed_cases = sum(len(layout[n]) for n in folder.finished())
    outcome.wall_seconds = time.perf_counter() - began
    outcome.retried_batches = _retried(client, topic)
    return outcome


def _reason(future: Any) -> str:
    try:
        error = future.exception(timeout=5)
    except Exception as problem:
        error = problem
    return f'{type(error).__name__}: ' + ' '.join(str(error).split())


def _retried(client: Any, topic: str) -> int:
    """Batches whose start the scheduler saw more than once."""
    try:
        events = client.get_events(topic)
    except (OSError, TimeoutError):
        return 0
    starts: dict[int, int] = {}
    for _, message in events:
        starts[message['batch']] = starts.get(message['batch'], 0) + 1
    return sum(1 for count in starts.values() if count > 1)
