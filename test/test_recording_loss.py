"""What a recording lost is counted from the stamps and sequence numbers it received."""

from __future__ import annotations

import pytest
from recording_support import PERIOD_NS, START_NS, imu_bytes

from hoist_rig_sim.recording.loss import SequenceGaps, StampGaps, TopicLedger, cdr_header_stamp_ns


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


def feed(
    ledger: TopicLedger,
    messages: list[tuple[bytes | None, int, int]],
    period_ns: int = PERIOD_NS,
) -> None:
    """(publisher key, sequence number, sample index) per message, received as stamped."""
    for key, sequence, k in messages:
        stamp = START_NS + k * period_ns
        ledger.observe(key, sequence, stamp, stamp)


def test_a_pause_with_the_numbering_running_on_is_a_gap_not_a_loss() -> None:
    paused_at: list[tuple[str, int, int]] = []

    def paused(name: str, since: int, until: int) -> bool:
        paused_at.append((name, since, until))
        return True

    ledger = TopicLedger(1000.0, name_of=lambda key: '/rig_simulator', paused_between=paused)
    feed(ledger, [(b'rig', k + 1, k) for k in range(100)])
    feed(ledger, [(b'rig', k + 101, k + 18_000) for k in range(100)])  # 17.9 s later
    assert ledger.lost == 0 and ledger.received == 200
    assert ledger.gaps == {'paused': 1} and ledger.samples_not_sent == 17_900
    assert paused_at == [('/rig_simulator', START_NS + 99 * PERIOD_NS, START_NS + 18_000_000_000)]


def test_a_silence_nobody_explains_is_a_gap_that_was_not_sent() -> None:
    ledger = TopicLedger(1000.0)
    feed(ledger, [(b'rig', k + 1, k if k < 50 else k + 10) for k in range(100)])
    assert ledger.lost == 0 and ledger.gaps == {'not sent': 1} and ledger.samples_not_sent == 10


def test_skipped_numbers_are_lost_even_where_the_stamps_jump_too() -> None:
    kept = [k for k in range(100) if not 40 <= k < 45]
    ledger = TopicLedger(1000.0)
    feed(ledger, [(b'rig', k + 1, k) for k in kept])
    assert ledger.lost == 5 and not ledger.gaps
    assert ledger.stamp_figures().lost == 5


def test_a_restarted_publisher_is_a_new_stream_of_the_same_node() -> None:
    names = {b'old': '/rig_simulator', b'new': '/rig_simulator'}
    ledger = TopicLedger(1000.0, name_of=names.__getitem__)
    feed(ledger, [(b'old', k + 1, k) for k in range(5526)])
    feed(ledger, [(b'new', k + 1, k + 100) for k in range(300)])  # stamps go back
    assert ledger.lost == 0 and ledger.gaps == {'restarted': 1}
    assert ledger.publishers() == {'/rig_simulator': 5826}


def test_a_restart_under_the_same_key_shows_as_numbering_that_goes_back() -> None:
    ledger = TopicLedger(1000.0)  # no GID, one publisher: key b''
    feed(ledger, [(b'', k + 1, k) for k in range(100)] + [(b'', k + 1, k + 500) for k in range(9)])
    assert ledger.lost == 0 and ledger.gaps == {'restarted': 1}


def test_another_publisher_stamped_ahead_neither_loses_nor_gaps_the_rig() -> None:
    names = {b'rig': '/rig_simulator', b'foreign': '/intruder'}
    ledger = TopicLedger(1000.0, name_of=names.__getitem__)
    feed(ledger, [(b'rig', k + 1, k) for k in range(100)])
    feed(ledger, [(b'foreign', 1, 2100)])  # 2 s ahead
    feed(ledger, [(b'rig', k + 1, k) for k in range(100, 3000)])
    assert ledger.lost == 0 and ledger.gaps == {'another publisher': 1}
    assert ledger.publishers() == {'/rig_simulator': 3000, '/intruder': 1}


def test_without_publisher_keys_a_sample_far_ahead_is_an_outlier_and_stamps_still_count() -> None:
    ledger = TopicLedger(1000.0)
    messages: list[tuple[bytes | None, int, int]] = [(None, 0, k) for k in range(100)]
    messages += [(None, 0, 2100)] + [(None, 0, k) for k in range(100, 3000) if k != 2500]
    feed(ledger, messages)
    figures = ledger.stamp_figures()
    assert ledger.lost == 1 and figures.outliers == 1 and ledger.gaps == {'another publisher': 1}
    assert figures.largest_gap_ns == 2 * PERIOD_NS


def test_without_publisher_keys_a_reported_pause_excuses_the_missing_stamps() -> None:
    ledger = TopicLedger(1000.0, paused_between=lambda name, since, until: True)
    feed(ledger, [(None, 0, k) for k in range(100)] + [(None, 0, k + 5000) for k in range(100)])
    assert ledger.lost == 0 and ledger.gaps == {'paused': 1}


def test_an_unstamped_topic_counts_only_skipped_numbers() -> None:
    ledger = TopicLedger(None)
    for sequence in [1, 2, 3, 10, 11]:
        ledger.observe(b'generator', sequence, 0, None)
    assert ledger.lost == 6 and not ledger.gaps and not ledger.stamped
