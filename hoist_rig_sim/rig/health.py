"""The simulator's health (no ROS): faults, a stalled lockstep, falling behind real time.

What the simulator's diagnostics say, as a level and a message, from the engine's condition.
"""

from __future__ import annotations

from dataclasses import dataclass

from hoist_rig_sim.plant import DriveState
from hoist_rig_sim.rig.interfaces import Health
from hoist_rig_sim.rig.pacing import NS_PER_S, SampleClock

__all__ = [
    'BEHIND_LAG_NS',
    'STARVED_CPU_SHARE',
    'BehindDetector',
    'EngineCondition',
    'Progress',
    'fault_text',
    'judge_health',
    'limit_switch',
]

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


def limit_switch(state: DriveState) -> str | None:
    """'upper limit switch' or 'lower limit switch' while one is latched, else None."""
    if not state.is_fault:
        return None
    return f'{"upper" if state is DriveState.FAULT_LIMIT_UPPER else "lower"} limit switch'


def fault_text(rope_fault: str | None, error: str | None, state: DriveState) -> str | None:
    """What holds the rig in FAULT, or None.

    The rope's divergence, an error that stopped the stepping, or a latched limit switch
    (the drive's fault: `RigSimulation.fault` is the rope model's only).
    """
    if rope_fault is not None:
        return rope_fault
    if error is not None:
        return error
    switch = limit_switch(state)
    return None if switch is None else f'{switch}: drive stopped until ~/reset'


@dataclass(frozen=True)
class EngineCondition:
    """What the simulator's health is judged from.

    Attributes:
        error: why stepping stopped, or None.
        rope_fault: the rope model's divergence, or None.
        drive_state: the drive's state (a latched limit switch is a fault).
        stalled: lockstep topics whose answer is overdue.
        stalled_for_s: how long the current lockstep wait has lasted (s).
        behind: a text when falling behind real time, else None.
        finished_at_s: the rig time (s) lockstep.duration stopped the run at, or None.
        paused: paused by ~/pause.
    """

    error: str | None
    rope_fault: str | None
    drive_state: DriveState
    stalled: tuple[str, ...]
    stalled_for_s: float
    behind: str | None
    finished_at_s: float | None
    paused: bool


def judge_health(condition: EngineCondition) -> tuple[Health, str]:
    """Level and message: the worst that holds, faults first."""
    if condition.error is not None:
        return 'error', f'stepping stopped: {condition.error}'
    if condition.rope_fault is not None:
        return 'error', 'FAULT: rope model diverged, call ~/reset'
    switch = limit_switch(condition.drive_state)
    if switch is not None:
        return 'error', f'FAULT: {switch}, call ~/reset'
    if condition.stalled:
        return 'error', (
            f'lockstep: waiting for {", ".join(condition.stalled)} (no answer for '
            f'{condition.stalled_for_s:.3g} s)'
        )
    if condition.behind is not None:
        return 'error', condition.behind
    if condition.finished_at_s is not None:
        return 'ok', f'finished: lockstep.duration reached at t = {condition.finished_at_s:.6f} s'
    running = 'paused' if condition.paused else 'running'
    if condition.drive_state is DriveState.STOPPING_NO_REFERENCE:
        return 'warn', f'{running}: no speed command, drive stopping'
    return 'ok', running
