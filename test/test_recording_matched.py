"""Without publisher ids (Jazzy), a topic's publishers are told apart by the matched count."""

from __future__ import annotations

from recording_support import PERIOD_NS, START_NS

from hoist_rig_sim.recording.loss import TopicLedger
from hoist_rig_sim.recording.matched import FOLLOW_PERIOD_NS, MatchedPublishers

NAMES = {b'rig-1': '/rig_simulator', b'rig-2': '/rig_simulator', b'probe': '/intruder'}


class Graph:
    """What the reader has matched, and what the graph shows, as a test sets them."""

    def __init__(self) -> None:
        self.ids: list[bytes] = []

    def count(self) -> int:
        return len(self.ids)


def setup() -> tuple[Graph, TopicLedger, MatchedPublishers]:
    graph = Graph()
    ledger = TopicLedger(1000.0, name_of=lambda key: NAMES.get(key, 'unknown'))
    return graph, ledger, MatchedPublishers(graph.count, ledger, lambda: list(graph.ids))


def take(ledger: TopicLedger, matched: MatchedPublishers, numbers: range, first: int) -> None:
    """Messages numbered `numbers`, sample index from `first`, each keyed when taken."""
    for offset, sequence in enumerate(numbers):
        stamp = START_NS + (first + offset) * PERIOD_NS
        ledger.observe(matched.key(), sequence, stamp, stamp)


def test_a_restarted_rig_whose_first_samples_never_reached_the_reader_lost_nothing() -> None:
    graph, ledger, matched = setup()
    graph.ids = [b'rig-1']
    take(ledger, matched, range(1, 301), 0)
    graph.ids = []  # the rig stops; 2 s later its successor numbers from 1 again ...
    matched.follow(FOLLOW_PERIOD_NS)
    graph.ids = [b'rig-2']
    take(ledger, matched, range(803, 1300), 2800)  # ... its first 802 sent before the match
    assert ledger.lost == 0
    assert ledger.gaps == {'restarted': 1}
    assert ledger.publishers() == {'/rig_simulator': 300 + 497}


def test_the_samples_still_queued_when_the_only_publisher_leaves_are_its_own() -> None:
    graph, ledger, matched = setup()
    graph.ids = [b'rig-1']
    take(ledger, matched, range(1, 101), 0)
    graph.ids = []
    take(ledger, matched, range(101, 104), 100)
    assert ledger.publishers() == {'/rig_simulator': 103} and ledger.lost == 0


def test_an_intruder_makes_every_sample_unattributed_and_its_stamp_an_outlier() -> None:
    graph, ledger, matched = setup()
    graph.ids = [b'rig-1']
    take(ledger, matched, range(1, 5001), 0)
    graph.ids = [b'rig-1', b'probe']  # matched before it publishes its one sample, 2 s ahead
    take(ledger, matched, range(5001, 5101), 5000)
    ledger.observe(matched.key(), 1, START_NS, START_NS + 7100 * PERIOD_NS)
    take(ledger, matched, range(5101, 8000), 5100)
    assert ledger.lost == 0
    assert ledger.gaps == {'another publisher': 1}
    assert ledger.publishers() == {'/rig_simulator': 5000, 'unknown': 3000}


def test_after_several_publishers_one_left_is_still_not_told_apart_until_none_is_left() -> None:
    graph, _, matched = setup()
    graph.ids = [b'rig-1', b'probe']
    assert matched.key() is None
    graph.ids = [b'rig-1']  # the probe's last samples may still be queued
    assert matched.key() is None
    graph.ids = []
    matched.follow(FOLLOW_PERIOD_NS)
    graph.ids = [b'rig-2']
    assert matched.key() == b'rig-2'


def test_skipped_numbers_of_the_single_publisher_are_lost() -> None:
    graph, ledger, matched = setup()
    graph.ids = [b'rig-1']
    take(ledger, matched, range(1, 101), 0)
    take(ledger, matched, range(111, 201), 110)
    assert ledger.lost == 10


def test_the_count_is_read_between_takes_no_more_often_than_its_period() -> None:
    reads: list[int] = []
    ledger = TopicLedger(None)
    matched = MatchedPublishers(lambda: reads.append(1) or 1, ledger)
    matched.follow(FOLLOW_PERIOD_NS)
    assert not reads  # nothing without an id was taken yet (Kilted: never)
    matched.key()
    matched.follow(2 * FOLLOW_PERIOD_NS)
    matched.follow(2 * FOLLOW_PERIOD_NS + 1)
    assert len(reads) == 2


def test_an_intruder_sampled_first_after_it_matched_is_still_an_outlier() -> None:
    graph, ledger, matched = setup()
    graph.ids = [b'rig-1']
    take(ledger, matched, range(1, 5001), 0)
    graph.ids = [b'rig-1', b'probe']  # its one sample, 2 s ahead, taken before the rig's next
    ledger.observe(matched.key(), 1, START_NS, START_NS + 7000 * PERIOD_NS)
    take(ledger, matched, range(5001, 8000), 5000)
    assert ledger.lost == 0
    assert ledger.gaps == {'another publisher': 1}


def test_when_one_of_several_leaves_the_stamps_go_on_from_the_last_one() -> None:
    graph, ledger, matched = setup()
    graph.ids = [b'rig-1']
    take(ledger, matched, range(1, 1001), 0)
    graph.ids = [b'rig-1', b'probe']
    take(ledger, matched, range(1001, 4001), 1000)
    graph.ids = [b'rig-1']  # the probe leaves; the rig's samples go on, still unattributed
    take(ledger, matched, range(4001, 4101), 4000)
    assert ledger.lost == 0 and not ledger.gaps
