"""Whether a paced simulator keeps up with real time (no ROS), and why not when it does not."""

from __future__ import annotations

from dataclasses import dataclass

from hoist_rig_sim.rig.pacing import NS_PER_S, SampleClock

__all__ = ['BEHIND_LAG_NS', 'STARVED_CPU_SHARE', 'BehindDetector', 'Progress']

# Falling behind real time: the last sample left this long after its deadline, and later than at
# the previous health check.
BEHIND_LAG_NS = 50_000_000
# ... and when the process used less CPU time than this share of the wall time meanwhile, it was
# not running (stopped, starved): a slow model keeps the stepping thread busy all the time.
STARVED_CPU_SHARE = 0.5


@dataclass(frozen=True)
class Progress:
    """Where the stepping stands at a health check.

    Attributes:
        monotonic_ns: steady time of the check (ns).
        index: samples stamped so far.
        cpu_ns: CPU time the process has used (ns).
        modes: the rope model's mode count (named in the advice).
    """

    monotonic_ns: int
    index: int
    cpu_ns: int
    modes: int


class BehindDetector:
    """Falling behind: the next sample later than BEHIND_LAG_NS and later than at the last check.

    Tells a process that was not running (SIGSTOP, a suspended machine, starved by others: less
    CPU time than STARVED_CPU_SHARE of the wall time) from a model too slow for real time.
    """

    def __init__(self) -> None:
        """No check yet: the first one only marks where the stepping stands."""
        self._mark: tuple[int, int, int, int] | None = None  # monotonic, index, lag, CPU

    def forget(self) -> None:
        """Not paced, paused or in FAULT: the next check starts afresh."""
        self._mark = None

    def check(self, pacer: SampleClock, now: Progress) -> str | None:
        """A text when the samples leave later and later than their deadlines, else None."""
        lag_ns = now.monotonic_ns - pacer.deadline_ns(now.index + 1)  # > 0: next one overdue
        mark, self._mark = self._mark, (now.monotonic_ns, now.index, lag_ns, now.cpu_ns)
        if mark is None or lag_ns < BEHIND_LAG_NS or lag_ns <= mark[2]:
            return None
        wall_s = max((now.monotonic_ns - mark[0]) / NS_PER_S, 1e-9)
        achieved = (now.index - mark[1]) / pacer.rate / wall_s
        cpu_s = (now.cpu_ns - mark[3]) / NS_PER_S
        text = (
            f'falling behind real time: {achieved:.3g} x real time achieved of '
            f'{pacer.real_time_factor:g}, {lag_ns / NS_PER_S:.3g} s behind and growing; '
        )
        if cpu_s < STARVED_CPU_SHARE * wall_s:  # the stepping thread alone would use more
            return text + (
                f'the process used {cpu_s:.3g} s of CPU time in {wall_s:.3g} s: it was stopped '
                '(SIGSTOP, a suspended machine) or starved by other processes, not slowed by '
                'the model'
            )
        return text + f'lower model.modes (now {now.modes}) or real_time_factor'
