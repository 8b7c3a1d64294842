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

from dataclasses import dataclass, field
import statistics
import struct

__all__ = ['SequenceGaps', 'StampGaps', 'cdr_header_stamp_ns']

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
    """

    rate_hz: float = 0.0
    received: int = 0
    lost: int = 0
    gaps: int = 0
    largest_gap_ns: int = 0
    out_of_order: int = 0
    irregular: int = 0
    _last_ns: int | None = None
    _pending: list[int] = field(default_factory=list)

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
            self.out_of_order += 1
            self._last_ns = last
            return 0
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
            return whole - 1
        return 0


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
