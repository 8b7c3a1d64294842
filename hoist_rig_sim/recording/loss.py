"""Counting what a recording lost, from what it received (no ROS import).

Two independent witnesses:
- Stamps: a sampled stream (the rig's IMU) is stamped at exactly 1/rate; a spacing of k periods
  means k - 1 samples never arrived. The rate comes from a parameter or, when none is given,
  from the stamps themselves (the median spacing of the first samples).
- Sequence numbers: DDS numbers each publisher's samples 1, 2, 3, ...; a jump from n to n + k
  means k - 1 samples were lost between the publisher and the recorder (reader queue overflow,
  a best-effort drop). A number that goes back is a restarted publisher, not a loss.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
import statistics
import struct

__all__ = ['SequenceGaps', 'StampGaps', 'TopicLedger', 'cdr_header_stamp_ns']

RATE_SAMPLES = 64  # spacings looked at to find the rate when no rate is given
_STAMP = {0: struct.Struct('>iI'), 1: struct.Struct('<iI')}  # big / little endian CDR


def cdr_header_stamp_ns(data: bytes) -> int | None:
    """header.stamp (ns) of a CDR message that starts with std_msgs/Header, e.g. sensor_msgs/Imu.

    The stamp (int32 sec, uint32 nanosec) follows the 4-byte encapsulation header, whose second
    byte is 1 for little-endian CDR. None when the data is too short.
    """
    if len(data) < 12:
        return None
    layout = _STAMP.get(data[1] & 1)
    if layout is None:
        return None
    sec, nanosec = layout.unpack_from(data, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


@dataclass
class StampGaps:
    """Samples missing from a stream stamped at exactly 1/rate.

    Attributes:
        rate_hz: the sample rate (Hz); 0 until it is known (given, or found from the stamps).
        received: samples seen.
        lost: samples missing between the ones seen.
        gaps: places where samples were missing.
        largest_gap_ns: the longest spacing seen between consecutive stamps (ns).
        out_of_order: samples whose stamp is not after the previous one (repeats, reordering).
        irregular: spacings that are no whole number of periods (a clock or stamp fault).
        outliers: with `outliers_possible`, stamps far ahead of the stream that the next
            stamp returns from (another publisher's sample in a stream that cannot tell them
            apart): not counted as a gap.
    """

    rate_hz: float = 0.0
    received: int = 0
    lost: int = 0
    gaps: int = 0
    largest_gap_ns: int = 0
    out_of_order: int = 0
    irregular: int = 0
    outliers: int = 0
    outliers_possible: bool = False
    _last_ns: int | None = None
    _pending: list[int] = field(default_factory=list)
    _jump: tuple[int, int, int] | None = None  # the last gap: (stamp before, missing, largest)

    @property
    def period_ns(self) -> float:
        """1/rate (ns), or 0 while the rate is unknown."""
        return 1e9 / self.rate_hz if self.rate_hz > 0 else 0.0

    def observe(self, stamp_ns: int) -> int:
        """Take one stamp (ns); returns the samples found missing just before it."""
        self.received += 1
        if self.rate_hz <= 0:
            self._pending.append(stamp_ns)
            if len(self._pending) <= RATE_SAMPLES:
                return 0
            spacings = [b - a for a, b in zip(self._pending, self._pending[1:], strict=False)]
            positive = [s for s in spacings if s > 0]
            if not positive:
                return 0
            self.rate_hz = 1e9 / statistics.median(positive)
            pending, self._pending = self._pending, []
            self.received -= len(pending)
            return sum(self.observe(stamp) for stamp in pending)
        last, self._last_ns = self._last_ns, stamp_ns
        if last is None:
            return 0
        spacing = stamp_ns - last
        if spacing <= 0:
            jump, self._jump = self._jump, None
            if jump is not None and self.outliers_possible and stamp_ns > jump[0]:
                return self._undo_outlier(jump, stamp_ns)
            self.out_of_order += 1
            self._last_ns = last
            return 0
        self._jump = None
        largest = self.largest_gap_ns
        self.largest_gap_ns = max(self.largest_gap_ns, spacing)
        periods = spacing / self.period_ns
        whole = round(periods)
        # stamps are whole ns: a period of 1e9/3000 ns rounds by up to 1 ns per sample
        if whole < 1 or abs(spacing - whole * self.period_ns) > 1.0 + 1e-6 * spacing:
            self.irregular += 1
            whole = max(1, int(periods))
        if whole > 1:
            self.gaps += 1
            self.lost += whole - 1
            self._jump = (last, whole - 1, largest)
            return whole - 1
        return 0

    def _undo_outlier(self, jump: tuple[int, int, int], stamp_ns: int) -> int:
        """The stamp before this one jumped ahead and this one resumes the stream: an outlier."""
        before, missing, largest = jump
        self.outliers += 1
        self.gaps -= 1
        self.lost -= missing
        self.largest_gap_ns = largest
        self.received -= 1  # observed again below
        self._last_ns = before
        return self.observe(stamp_ns) - missing

    def restart(self) -> None:
        """The next stamp starts the stream anew (no spacing to the previous one)."""
        self._last_ns = None
        self._jump = None

    def resume_after(self, stamp_ns: int) -> None:
        """The next stamp follows `stamp_ns`, a sample of the same stream counted elsewhere."""
        self._last_ns = stamp_ns
        self._jump = None


@dataclass
class SequenceGaps:
    """Samples a publisher numbered but the recorder never received.

    Attributes:
        lost: numbers skipped, over every publisher.
        restarts: times a publisher's numbering went back (a new publisher under the same key).
    """

    lost: int = 0
    restarts: int = 0
    _last: dict[bytes, int] = field(default_factory=dict)

    def observe(self, publisher: bytes, sequence: int) -> int:
        """Take one sample's publisher key and sequence number; returns the numbers skipped."""
        last = self._last.get(publisher)
        self._last[publisher] = sequence
        if last is None:
            return 0
        if sequence <= last:
            self.restarts += 1
            return 0
        skipped = sequence - last - 1
        self.lost += skipped
        return skipped

    def forget(self) -> None:
        """Start afresh (the publishers changed and can no longer be told apart)."""
        self._last.clear()


# Causes of a gap in a topic's stamps or publishers that is not a loss (msg_docs/mcap_recorder.md)
PAUSED = 'paused'  # the publisher's node reported itself paused during the gap
NOT_SENT = 'not sent'  # the sequence numbers run on: the publisher sent nothing in between
UNATTRIBUTED = 'unknown'  # the publisher of messages that cannot be told apart
RESTARTED = 'restarted'  # a new publisher of the same node took over (or its numbering restarted)
ANOTHER_PUBLISHER = 'another publisher'  # a publisher of another node sent on the topic


def _never_paused(publisher: str, since_ns: int, until_ns: int) -> bool:
    return False


def _unnamed(key: bytes) -> str:
    return 'unknown'


@dataclass
class _Stream:
    """One publisher's messages on a topic: its numbering and, for a sampled topic, its stamps."""

    key: bytes
    stamps: StampGaps | None
    messages: int = 0
    sequence: int = 0
    received_ns: int = 0


class TopicLedger:
    """What one topic's publishers sent, what arrived, what was lost, and why stamps jumped.

    Loss is what a publisher sent and the bag does not have: the numbers it skipped in its own
    publication sequence, per publisher (key = the publisher's GID, or b'' on a topic with a
    single publisher when the middleware gives no GID). A gap in one publisher's stamps whose
    numbers run on is a gap, not a loss: counted by cause (`paused` when the publisher's node
    reported itself paused meanwhile, else `not sent`). A new publisher on the topic is
    `restarted` (the same node again) or `another publisher`. Where no publisher can be told
    apart (key None: several publishers, no GID) or the middleware does not number samples, the
    stamps are the only witness of a sampled topic: missing samples count as lost unless the
    publisher was paused, and a single stamp far ahead of the stream it interrupts (another
    publisher's) is an outlier, not a gap.

    Args:
        rate_hz: the sample rate of a stamped topic (0 = from the stamps), None = not stamped.
        name_of: the node (full name) of a publisher key.
        paused_between: whether that node reported itself paused between two receive times.
    """

    def __init__(
        self,
        rate_hz: float | None = None,
        *,
        name_of: Callable[[bytes], str] = _unnamed,
        paused_between: Callable[[str, int, int], bool] = _never_paused,
    ) -> None:
        self._rate_hz = rate_hz
        self._name_of = name_of
        self._paused_between = paused_between
        self._streams: dict[bytes, _Stream] = {}
        # the witness when publishers cannot be told apart
        self._merged = StampGaps(rate_hz=rate_hz or 0.0, outliers_possible=True)
        self._merged_received_ns = 0
        self._excused = 0  # merged-stamp samples missing while the publisher was paused
        self._order: list[bytes] = []  # publisher keys as they first sent
        self._new_publisher = False  # the next keyed message opens a stream (forget_publishers)
        self._unattributed = 0  # messages of no known publisher (several, no ids)
        self._last_stamp: int | None = None  # the topic's last stamp, whoever sent it
        self.received = 0
        self.sequence_lost = 0
        self.stamp_gaps: Counter[str] = Counter()  # gaps in stamps or numbering, by cause
        self.samples_not_sent = 0  # sample periods with no sample in gaps that are no loss

    @property
    def stamped(self) -> bool:
        """Whether the stamps are checked (a sampled topic such as the IMU)."""
        return self._rate_hz is not None

    @property
    def lost(self) -> int:
        """Messages sent and not received: numbers skipped, plus unexcused missing stamps."""
        return self.sequence_lost + max(0, self._merged.lost - self._excused)

    def observe(
        self, key: bytes | None, sequence: int, received_ns: int, stamp: int | None
    ) -> None:
        """Take one message: its publisher key, sequence number (0 = none), reception, stamp."""
        self.received += 1
        if key is None or not sequence:
            self._observe_unkeyed(received_ns, stamp)
            return
        stream = self._streams.get(key)
        if stream is None or self._new_publisher:
            self._new_publisher = False
            self._order.append(key)
            messages = 0 if stream is None else stream.messages
            stream = self._streams[key] = self._stream(key)
            stream.messages = messages
        elif sequence <= stream.sequence:  # numbering restarted: a new publisher, same key
            self.stamp_gaps[RESTARTED] += 1
            messages = stream.messages
            stream = self._streams[key] = self._stream(key)
            stream.messages = messages
        skipped = sequence - stream.sequence - 1 if stream.sequence else 0
        self.sequence_lost += skipped
        if stream.stamps is not None and stamp is not None:
            self._last_stamp = stamp
            missing = stream.stamps.observe(stamp)
            not_sent = missing - skipped
            if not_sent > 0:
                paused = self._paused_between(self._name_of(key), stream.received_ns, received_ns)
                self.stamp_gaps[PAUSED if paused else NOT_SENT] += 1
                self.samples_not_sent += not_sent
        stream.sequence = sequence
        stream.received_ns = received_ns
        stream.messages += 1

    def _stream(self, key: bytes) -> _Stream:
        rate = self._rate_hz
        if rate is not None:
            known = [s.stamps.rate_hz for s in self._streams.values() if s.stamps is not None]
            rate = rate or max(known, default=0.0)
        return _Stream(key, None if rate is None else StampGaps(rate_hz=rate))

    @property
    def gaps(self) -> Counter[str]:
        """Gaps that are no loss, by cause; each publisher after the first is one too.

        A later publisher of a node that published before is `restarted`, else `another
        publisher` (names are looked up now: a node's name may be discovered after its data).
        """
        gaps = Counter(self.stamp_gaps)
        seen: set[str] = set()
        for index, key in enumerate(self._order):
            name = self._name_of(key)
            if index:
                gaps[RESTARTED if name in seen else ANOTHER_PUBLISHER] += 1
            seen.add(name)
        return gaps

    def _observe_unkeyed(self, received_ns: int, stamp: int | None) -> None:
        self._unattributed += 1
        since, self._merged_received_ns = self._merged_received_ns, received_ns
        if self._rate_hz is None or stamp is None:
            return
        self._last_stamp = stamp
        outliers = self._merged.outliers
        missing = self._merged.observe(stamp)
        if self._merged.outliers > outliers:
            self.stamp_gaps[ANOTHER_PUBLISHER] += 1
        if missing > 0 and self._paused_between(self._name_of(b''), since, received_ns):
            self._excused += missing
            self.stamp_gaps[PAUSED] += 1
            self.samples_not_sent += missing

    def forget_publishers(self, *, new_publisher: bool = False) -> None:
        """The publishers changed and their messages can no longer be told apart: start anew.

        `new_publisher`: a publisher appeared where none was, so the next keyed message opens a
        new stream (a gap `restarted` or `another publisher`), even under a key seen before.
        """
        self._new_publisher = self._new_publisher or new_publisher
        for stream in self._streams.values():
            stream.sequence = 0
            if stream.stamps is not None:
                stream.stamps.restart()
        self._merged.restart()
        if self._last_stamp is not None:  # the stamps go on from the topic's last one
            self._merged.resume_after(self._last_stamp)

    def publishers(self) -> dict[str, int]:
        """Messages per publishing node (several publishers of one node added up).

        Messages whose publisher could not be told (several publishers, no ids) are `unknown`.
        """
        counts: Counter[str] = Counter()
        for key, stream in self._streams.items():
            counts[self._name_of(key)] += stream.messages
        if self._unattributed:
            counts[UNATTRIBUTED] += self._unattributed
        return dict(counts)

    def stamp_figures(self) -> StampGaps:
        """The stamp statistics over every publisher's stream (for the IMU's loss.imu.*)."""
        streams = [s.stamps for s in self._streams.values() if s.stamps is not None]
        total = StampGaps(rate_hz=max((s.rate_hz for s in streams), default=self._merged.rate_hz))
        for part in [*streams, self._merged]:
            total.received += part.received
            total.largest_gap_ns = max(total.largest_gap_ns, part.largest_gap_ns)
            total.out_of_order += part.out_of_order
            total.irregular += part.irregular
            total.outliers += part.outliers
        total.lost = self.lost
        total.gaps = self._merged.gaps
        return total
