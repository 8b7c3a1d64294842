"""Telling a topic's publishers apart without their ids (Jazzy), from the matched count (no ROS).

Kilted's rclpy gives each message its publisher's GID, and the ledger follows each publisher's
own numbering. Jazzy's gives none: a sequence number can then be judged only on a topic with one
publisher, and only against that same publisher's previous number. A publisher matches the
reader before any of its samples can arrive, so the reader's matched-publisher count, read after
a message is taken, says how many publishers it can be from:

- one: its id as the graph gives it (read once per change of the count), so that a restarted
  rig is a new publisher of the same node and messages are named by their node; b'' when the
  graph does not show exactly one publisher yet;
- none: the messages still queued are the last single publisher's (it has just left);
- several: no key (the stamps are the only witness, `TopicLedger`), and so on until none is
  left: when one of several leaves, the messages still queued may be its own, and none of them
  can be told from the remaining publisher's;
- a change of the count: numbering is never judged across it (`TopicLedger.forget_publishers`),
  and a publisher that appears where none was is a new one (a restarted rig).

Between messages the count is also read every FOLLOW_PERIOD_NS, so that a publisher that leaves
and another that comes (a rig restarted) are seen as two even with no message in between. All of
this starts with the first message without an id: with ids (Kilted) each publisher is a stream of
its own and nothing here is needed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from hoist_rig_sim.recording.loss import TopicLedger

__all__ = ['FOLLOW_PERIOD_NS', 'MatchedPublishers']

FOLLOW_PERIOD_NS = 10_000_000  # a restart takes far longer than this


class MatchedPublishers:
    """The ledger key of a topic's messages when the middleware gives no publisher id."""

    def __init__(
        self,
        count: Callable[[], int],
        ledger: TopicLedger,
        ids: Callable[[], Sequence[bytes]] = tuple,
    ) -> None:
        """Follow the publishers `count` (the reader's matched count) says, for `ledger`.

        `ids`: the ids of the topic's publishers in the graph (asked once per change).
        """
        self._count = count
        self._ledger = ledger
        self._ids = ids
        self._key = b''  # the single publisher's
        self._matched = -1  # not read yet
        self._shared = False  # several publishers at once since the count was last 0
        self._read_ns = 0
        self._active = False  # a message without a publisher id was taken

    def follow(self, now_ns: int) -> None:
        """Between takes: read the count if FOLLOW_PERIOD_NS (steady time, ns) has passed."""
        if self._active and now_ns - self._read_ns >= FOLLOW_PERIOD_NS:
            self._read_ns = now_ns
            self._read()

    def key(self) -> bytes | None:
        """The key of a message just taken without a publisher id: b'' (one publisher) or None."""
        self._active = True
        return self._key if self._read() <= 1 and not self._shared else None

    def _read(self) -> int:
        count = self._count()
        if count != self._matched:
            new = self._matched == 0 and count == 1
            if self._matched >= 0:
                self._ledger.forget_publishers(new_publisher=new)
            self._matched = count
            self._shared = count > 1 or (self._shared and count > 0)
            if count == 1 and not self._shared:
                ids = self._ids()
                self._key = ids[0] if len(ids) == 1 else b''
        return count
