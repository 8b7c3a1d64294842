"""One command topic of the simulator (no ROS): flood limit, validation counts, lost commands."""

from __future__ import annotations

from collections.abc import Callable, Mapping
import math
from typing import Any

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.rig.interfaces import Take
from hoist_rig_sim.rig.pacing import NS_PER_S, RateLimiter

__all__ = ['WARNING_INTERVAL_NS', 'CommandGate']

WARNING_INTERVAL_NS = 2 * NS_PER_S  # a topic's refusals are warned about at most this often


class CommandGate:
    """One command topic: flood limit, validation, counts, rate-limited warnings."""

    REASONS = ('non_finite', 'out_of_range', 'flood')

    def __init__(self, topic: str, max_rate: float, take: Take) -> None:
        """Gate the commands `take` returns, at most `max_rate` per second."""
        self.topic = topic
        self.take = take
        self.limiter = RateLimiter(max_rate)
        self.accepted = 0
        self.refused = dict.fromkeys(self.REASONS, 0)
        self.lost = 0  # gaps in the publishers' sequence numbers: reader queue overflow
        self.value = 0.0
        self.received_ns: int | None = None  # monotonic time of the last accepted command
        self.received_index: int | None = None  # sample count at which it was taken
        self.answers = 0  # lockstep: messages taken since the last joint state
        self._sequences: dict[bytes, int] = {}
        self._unreported = 0
        self._last_warning_ns: int | None = None

    def forget(self) -> None:
        """Drop the held command (restart interlock): 0 until a new one is accepted."""
        self.value = 0.0
        self.received_ns = None
        self.received_index = None

    def count_lost(self, info: Mapping[str, Any]) -> None:
        """Count the commands a publisher sent that never reached this reader."""
        sequence = info.get('publication_sequence_number') or 0
        gid = info.get('publisher_gid')  # Kilted's rclpy has it, Jazzy's does not
        if sequence <= 0 or gid is None:  # unnumbered samples, or publishers not told apart
            return
        publisher = bytes(gid['data'])
        last = self._sequences.get(publisher)
        if last is not None and sequence > last + 1:
            self.lost += sequence - last - 1
        self._sequences[publisher] = sequence

    def admit(
        self,
        taken: tuple[float, Mapping[str, Any]],
        validate: Callable[[object], float],
        *,
        now_ns: int,
        sim_s: float,
        index: int,
    ) -> str | None:
        """Pass one taken command (value, message info) through the gate; a warning or None.

        Its losses are counted; then it is refused if the topic floods (more than the limiter's
        rate, judged on both steady time `now_ns` and rig time `sim_s`) or `validate` refuses it,
        else held as the gate's value, received at `now_ns` and sample count `index`.
        """
        data, info = taken
        self.count_lost(info)
        if not self.limiter.admit(now_ns / NS_PER_S, sim_s):
            return self.refuse('flood', f'more than {self.limiter.rate:g} commands/s', now_ns)
        try:
            self.value = validate(data)
        except ParameterError as error:
            reason = 'out_of_range' if math.isfinite(data) else 'non_finite'
            return self.refuse(reason, str(error), now_ns)
        self.received_ns = now_ns
        self.received_index = index
        self.accepted += 1
        return None

    def take_queued(
        self,
        validate: Callable[[object], float],
        monotonic_ns: Callable[[], int],
        *,
        sim_s: float,
        index: int,
        answering: bool,
    ) -> list[str]:
        """Take and `admit` every queued command, at rig time `sim_s`, sample count `index`.

        Each is admitted at the steady time it is taken (`monotonic_ns`); `answering` (a
        lockstep topic) counts it in `answers`. The warnings the gate gives, in order.
        """
        warnings = []
        taken = self.take()
        while taken is not None:
            if answering:
                self.answers += 1
            warning = self.admit(taken, validate, now_ns=monotonic_ns(), sim_s=sim_s, index=index)
            if warning is not None:
                warnings.append(warning)
            taken = self.take()
        return warnings

    def refuse(self, reason: str, detail: str, now_ns: int) -> str | None:
        """Count a refusal; return a warning text at most every WARNING_INTERVAL_NS."""
        self.refused[reason] += 1
        self._unreported += 1
        last = self._last_warning_ns
        if last is not None and now_ns - last < WARNING_INTERVAL_NS:
            return None
        count, self._unreported, self._last_warning_ns = self._unreported, 0, now_ns
        return f'refused {count} command(s) on {self.topic} (latest: {reason}: {detail})'
