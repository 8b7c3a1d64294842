"""The loss entries of a bag and the recorder's texts say what the ledgers counted."""

from __future__ import annotations

from dataclasses import dataclass

from recording_support import PERIOD_NS, START_NS

from hoist_rig_sim.recording.loss import TopicLedger
from hoist_rig_sim.recording.loss_report import gap_text, loss_report, loss_text

IMU = '/hoist/sensor/imu'
COMMAND = '/hoist/motor/speed_command'
PUBLISHER = b'p' * 16


@dataclass
class Recorded:
    name: str
    ledger: TopicLedger
    received: int = 0


def imu_with_a_hole(kept: list[int]) -> Recorded:
    ledger = TopicLedger(rate_hz=1000.0)
    for k in kept:  # numbered 1, 2, ...: the publisher sent them all, the hole is lost
        ledger.observe(PUBLISHER, k + 1, START_NS + k * PERIOD_NS, START_NS + k * PERIOD_NS)
    return Recorded(IMU, ledger, received=len(kept))


def test_the_report_counts_each_topics_loss_and_the_imus_stamp_figures() -> None:
    imu = imu_with_a_hole([k for k in range(100) if not 40 <= k < 45])
    command = Recorded(COMMAND, TopicLedger(), received=0)
    report = loss_report([imu, command], 'per publisher (publisher_gid)')
    assert report['loss.total'] == 5
    assert report[f'loss.topic.{IMU}'] == 5 and report[f'loss.topic.{COMMAND}'] == 0
    assert report[f'recorded.{IMU}'] == 95
    assert report['loss.imu.samples_lost'] == 5
    assert report['loss.imu.largest_gap_s'] == 6 * PERIOD_NS / 1e9
    assert report['loss.imu.rate_hz'] == 1000.0
    assert report['loss.sequence_numbers'] == 'per publisher (publisher_gid)'
    assert 'loss.imu.samples_lost' in report and f'gaps.{COMMAND}' in report


def test_a_topic_with_no_stamps_has_no_imu_entries() -> None:
    report = loss_report([Recorded(COMMAND, TopicLedger())], 'none')
    assert not [key for key in report if key.startswith('loss.imu.')]
    assert report['loss.total'] == 0


def test_the_loss_text_names_the_new_loss_the_total_and_the_witness() -> None:
    imu = imu_with_a_hole([k for k in range(100) if not 40 <= k < 45])
    text = loss_text(imu, 2)
    assert text.startswith(f'{IMU}: 2 messages lost (total 5 of 95)')
    assert 'sequence numbers: 5 skipped' in text


def test_the_gap_text_names_each_cause_and_the_periods_not_sent() -> None:
    ledger = TopicLedger(rate_hz=1000.0)
    for sequence, k in enumerate([0, 1, 2, 10, 11], start=1):  # numbers run on: not sent
        ledger.observe(PUBLISHER, sequence, START_NS + k * PERIOD_NS, START_NS + k * PERIOD_NS)
    text = gap_text(Recorded(IMU, ledger, received=5))
    assert text == f'{IMU}: gaps, not losses (not sent 1); 7 sample periods with nothing sent'
    assert ledger.lost == 0
