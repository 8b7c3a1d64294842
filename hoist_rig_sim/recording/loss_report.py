"""What a recording says of its losses and gaps: the bag's loss.* entries and the log texts.

ROS-free: `mcap_recorder` keeps one `TopicLedger` per recorded topic (recording/loss.py) and
writes `loss_report` into the bag's custom_data at the end (msg_docs/mcap_recorder.md, Loss);
`loss_text` and `gap_text` are its warnings while recording and its summary at the exit.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from hoist_rig_sim.recording.loss import StampGaps, TopicLedger

__all__ = ['RecordedFigures', 'gap_text', 'loss_report', 'loss_text', 'stamp_figures']


class RecordedFigures(Protocol):
    """One recorded topic as the report reads it."""

    @property
    def name(self) -> str:
        """The topic."""
        ...

    @property
    def received(self) -> int:
        """Messages recorded."""
        ...

    @property
    def ledger(self) -> TopicLedger:
        """What was sent, received, lost and why."""
        ...


def stamp_figures(ledger: TopicLedger) -> StampGaps | None:
    """The stamp figures of a stamped topic (the IMU), else None."""
    return ledger.stamp_figures() if ledger.stamped else None


def loss_report(recorded: Sequence[RecordedFigures], sequence_kind: str) -> dict[str, object]:
    """The loss figures as the bag's custom_data holds them (`sequence_kind`: how counted)."""
    report: dict[str, object] = {
        'loss.total': sum(topic.ledger.lost for topic in recorded),
        'loss.sequence_numbers': sequence_kind,
    }
    for topic in recorded:
        ledger = topic.ledger
        report[f'loss.topic.{topic.name}'] = ledger.lost
        report[f'recorded.{topic.name}'] = topic.received
        report[f'gaps.{topic.name}'] = dict(ledger.gaps)
        report[f'publishers.{topic.name}'] = ledger.publishers()
        stamps = stamp_figures(ledger)
        if stamps is not None:
            report.update(
                {
                    'loss.imu.samples_lost': ledger.lost,
                    'loss.imu.largest_gap_s': stamps.largest_gap_ns / 1e9,
                    'loss.imu.out_of_order': stamps.out_of_order,
                    'loss.imu.irregular': stamps.irregular,
                    'loss.imu.outliers': stamps.outliers,
                    'loss.imu.rate_hz': stamps.rate_hz,
                    'gaps.imu.samples_not_sent': ledger.samples_not_sent,
                }
            )
    return report


def loss_text(topic: RecordedFigures, new: int) -> str:
    """`new` messages of `topic` lost, with the totals and how they were found."""
    ledger = topic.ledger
    text = f'{topic.name}: {new} messages lost (total {ledger.lost} of {topic.received})'
    if ledger.sequence_lost:
        text += f'; sequence numbers: {ledger.sequence_lost} skipped'
    stamps = stamp_figures(ledger)
    if stamps is not None and ledger.lost > ledger.sequence_lost:
        text += (
            f'; IMU stamps: {ledger.lost - ledger.sequence_lost} samples missing, the '
            f'longest spacing {stamps.largest_gap_ns / 1e9:.4f} s'
        )
    return text


def gap_text(topic: RecordedFigures) -> str:
    """Gaps that are no loss, by cause (paused, not sent, restarted, another publisher)."""
    ledger = topic.ledger
    causes = ', '.join(f'{cause} {n}' for cause, n in sorted(ledger.gaps.items()))
    text = f'{topic.name}: gaps, not losses ({causes})'
    if ledger.samples_not_sent:
        text += f'; {ledger.samples_not_sent} sample periods with nothing sent'
    publishers = ledger.publishers()
    if len(publishers) > 1:
        text += f'; publishers {publishers}'
    return text
