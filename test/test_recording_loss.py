"""What a recording lost is counted from the stamps and sequence numbers it received."""

from __future__ import annotations

import pytest
from recording_support import PERIOD_NS, START_NS, imu_bytes

from hoist_rig_sim.recording.loss import SequenceGaps, StampGaps, cdr_header_stamp_ns


def stamps(indices: list[int], period_ns: int = PERIOD_NS) -> list[int]:
    return [START_NS + k * period_ns for k in indices]


def test_the_header_stamp_is_read_from_the_cdr_bytes_exactly() -> None:
    assert cdr_header_stamp_ns(imu_bytes(1234)) == START_NS + 1234 * PERIOD_NS
    assert cdr_header_stamp_ns(b'\0\1\0') is None


def test_a_gapless_stream_at_the_given_rate_lost_nothing() -> None:
    gaps = StampGaps(rate_hz=1000.0)
    assert sum(gaps.observe(s) for s in stamps(list(range(5000)))) == 0
    assert (gaps.received, gaps.lost, gaps.gaps, gaps.largest_gap_ns) == (5000, 0, 0, PERIOD_NS)


def test_missing_samples_are_counted_where_they_are_missing() -> None:
    kept = [k for k in range(3000) if not (1000 <= k < 1010 or k == 2000)]
    gaps = StampGaps(rate_hz=1000.0)
    found = [gaps.observe(s) for s in stamps(kept)]
    assert gaps.lost == 11 and gaps.gaps == 2
    assert found[kept.index(1010)] == 10 and found[kept.index(2001)] == 1
    assert gaps.largest_gap_ns == 11 * PERIOD_NS
    assert gaps.received == len(kept)


def test_the_rate_is_found_from_the_stamps_when_not_given() -> None:
    kept = [k for k in range(1000) if k not in (10, 500, 501)]  # one gap inside the first 64
    gaps = StampGaps()
    for stamp in stamps(kept, period_ns=2_000_000):
        gaps.observe(stamp)
    assert gaps.rate_hz == pytest.approx(500.0)
    assert gaps.lost == 3 and gaps.gaps == 2 and gaps.received == len(kept)


def test_a_rate_whose_period_is_no_whole_ns_is_not_mistaken_for_loss() -> None:
    rate = 3000.0  # stamps round 333 333.3 ns to whole ns
    gaps = StampGaps(rate_hz=rate)
    for k in range(9000):
        gaps.observe(START_NS + round(k * 1e9 / rate))
    assert (gaps.lost, gaps.irregular) == (0, 0)


def test_repeated_or_reordered_stamps_are_counted_apart_from_loss() -> None:
    gaps = StampGaps(rate_hz=1000.0)
    for stamp in stamps([0, 1, 2, 2, 1, 3, 4]):
        gaps.observe(stamp)
    assert (gaps.lost, gaps.out_of_order) == (0, 2)


def test_skipped_sequence_numbers_are_lost_per_publisher_and_restarts_are_not() -> None:
    sequences = SequenceGaps()
    for publisher, number in [(b'a', 1), (b'b', 1), (b'a', 2), (b'a', 5), (b'b', 2), (b'b', 9)]:
        sequences.observe(publisher, number)
    assert sequences.lost == 2 + 6
    assert sequences.observe(b'a', 1) == 0 and sequences.restarts == 1
    sequences.forget()
    assert sequences.observe(b'a', 50) == 0
