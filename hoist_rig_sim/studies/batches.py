"""Batches of cases: how a study's cases are grouped into Dask tasks, and what a task does.

A batch (one Dask task) holds consecutive cases of one mode count, as many as make about
`TARGET_BATCH_SAMPLES` samples of n = 4 (a second or two of one core), so that Dask's overhead
per task (milliseconds) stays small beside it; a small study is cut finer, into at least
MIN_AUTO_BATCHES batches, so that it still has more batches than workers. Inside a batch, the
cases of one duration and rate go to `simulate_batch` together (the batched kernel steps them
side by side). The layout depends on the cases alone, never on the number of workers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import time
from typing import Any

from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.model.batch import CaseOutcome, simulate_batch
from hoist_rig_sim.studies.cases import StudyCase
from hoist_rig_sim.studies.config import UserMetric
from hoist_rig_sim.studies.metrics import case_metrics, user_metrics

__all__ = ['Batch', 'BatchOutput', 'plan_batches', 'run_batch']

TARGET_BATCH_SAMPLES = 400_000  # samples of n = 4 per batch; n modes cost ~ (n / 4)^2 more
MAX_AUTO_BATCH = 256
MIN_AUTO_BATCHES = 16  # a small study still spreads over up to 16 workers
START_TOPIC_PREFIX = 'hoist-study-start-'  # Dask event topic: one event per batch start


@dataclass(frozen=True)
class Batch:
    """One Dask task: cases of one mode count, duration and rate.

    Attributes:
        number: the batch's number in the study's layout (its part file's name).
        cases: its cases, in case order.
        metrics: the user's metrics.
        topic: the Dask event topic that records each start of a batch (retries).
    """

    number: int
    cases: tuple[StudyCase, ...]
    metrics: tuple[UserMetric, ...] = ()
    topic: str = ''


@dataclass(frozen=True)
class BatchOutput:
    """A finished batch: one row per case (column -> value) and its compute time (s)."""

    number: int
    rows: list[dict[str, Any]]
    compute_seconds: float


def case_cost(case: StudyCase) -> float:
    """A case's cost in samples of an n = 4 run: samples x (n / 4)^2, at least the samples."""
    samples = case.duration * case.rate + 1.0
    return samples * max(1.0, (case.modes / 4.0) ** 2)


def plan_batches(cases: Sequence[StudyCase], batch_size: int | None = None) -> list[list[int]]:
    """The study's batches as lists of case indices, each of one mode count.

    Cases of a mode count keep their order and are cut into consecutive batches of
    `batch_size` cases, or (None) of about TARGET_BATCH_SAMPLES of cost each (`case_cost`, at
    most MAX_AUTO_BATCH cases), less in a small study so that it has MIN_AUTO_BATCHES
    batches; the groups keep the order of their first case.
    """
    groups: dict[int, list[StudyCase]] = {}
    for case in cases:
        groups.setdefault(case.modes, []).append(case)
    target = min(TARGET_BATCH_SAMPLES, sum(map(case_cost, cases)) / MIN_AUTO_BATCHES)
    layout: list[list[int]] = []
    for members in groups.values():
        batch: list[int] = []
        cost = 0.0
        for case in members:
            batch.append(case.index)
            cost += case_cost(case)
            full = (
                len(batch) == batch_size
                if batch_size
                else (cost >= target or len(batch) == MAX_AUTO_BATCH)
            )
            if full:
                layout.append(batch)
                batch, cost = [], 0.0
        if batch:
            layout.append(batch)
    return layout


def run_batch(batch: Batch) -> BatchOutput:
    """Run a batch's cases and measure each (on a Dask worker, or here).

    Raises nothing for a case: a case the model refuses or that diverges is a row with its
    fault; so is a user metric that fails.
    """
    _record_start(batch)
    began = time.perf_counter()
    outcomes = _simulate(batch.cases)
    functions = [(metric.name, metric.load()) for metric in batch.metrics]
    rows = []
    for case, outcome in zip(batch.cases, outcomes, strict=True):
        values, status = case_metrics(outcome, case.run.params, case.excitation_frequency)
        extra: dict[str, float] = {name: float('nan') for name, _ in functions}
        if not isinstance(outcome, HoistRigSimError) and functions:
            extra, metric_status = user_metrics(functions, outcome, case)
            status = metric_status if status == 'ok' else status
        rows.append(
            {
                'case': case.index,
                **case.values,
                **values,
                **extra,
                'seed': case.seed,
                'status': status,
            }
        )
    return BatchOutput(batch.number, rows, time.perf_counter() - began)


def _simulate(cases: Sequence[StudyCase]) -> list[CaseOutcome]:
    """Every case's outcome, in order: one `simulate_batch` call per duration and rate."""
    runs: dict[tuple[float, float], list[int]] = {}
    for position, case in enumerate(cases):
        runs.setdefault((case.duration, case.rate), []).append(position)
    outcomes: list[CaseOutcome | None] = [None] * len(cases)
    for (duration, rate), positions in runs.items():
        results = simulate_batch([cases[p].run for p in positions], duration=duration, rate=rate)
        for position, result in zip(positions, results, strict=True):
            outcomes[position] = result
    return [outcome for outcome in outcomes if outcome is not None]


def _record_start(batch: Batch) -> None:
    """Tell the scheduler that this batch starts (a second start is a retry)."""
    if not batch.topic:
        return
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not on a Dask worker
        return
    worker.log_event(batch.topic, {'batch': batch.number})
