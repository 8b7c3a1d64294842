"""How the simulator's stepping thread is scheduled (no ROS): SCHED_FIFO while paced.

Never as fast as possible or in lockstep: a real-time thread that never sleeps would starve its
core. While paced, the GIL's switch interval is shortened too (hoist_rig_sim.realtime), with or
without SCHED_FIFO; while the stepping thread runs SCHED_FIFO, the process's other threads may
run SCHED_FIFO other_threads_priority.
"""

from __future__ import annotations

import os

from hoist_rig_sim.realtime import (
    other_threads_scheduled,
    schedule_calling_thread,
    share_gil_promptly,
)
from hoist_rig_sim.rig.interfaces import Logger
from hoist_rig_sim.rig.settings import thread_priorities

__all__ = ['SteppingScheduling']


class SteppingScheduling:
    """The stepping thread's scheduling and the other threads', with a text for diagnostics."""

    def __init__(self, thread_priority: int, other_threads_priority: int, logger: Logger) -> None:
        """Priorities checked by `thread_priorities` (ParameterError, one line)."""
        self._priority, self._other_priority = thread_priorities(
            thread_priority, other_threads_priority
        )
        self._logger = logger
        self._others_raised = False
        self.description = 'normal'  # what applies now, as the diagnostics show it

    def apply(self, *, paced: bool) -> str:
        """Called on the stepping thread: SCHED_FIFO if paced and asked for, else normal.

        Returns the description of what applies now (also in `description`).
        """
        priority = self._priority
        wanted = priority if priority > 0 and paced else 0
        if paced:
            share_gil_promptly()
        refused = schedule_calling_thread(wanted)
        if refused:
            self.description = f'normal (SCHED_FIFO {wanted} refused: {refused})'
            self._logger.warning(f'thread_priority {wanted}: {refused}; running normal')
            self._schedule_other_threads(False)
            return self.description
        text = f'SCHED_FIFO {wanted}' if wanted else 'normal'
        if priority and not wanted:
            text += ' (thread_priority applies only while paced)'
        others = self._schedule_other_threads(bool(wanted))
        self.description = f'{text}; {others}' if others else text
        return self.description

    def _schedule_other_threads(self, raise_them: bool) -> str:
        """The process's other threads at SCHED_FIFO other_threads_priority, or back to normal.

        Why: the stepping thread waits for locks that normal threads hold, the GIL (the
        executor's thread) and the middleware's reader and writer mutexes (its receive
        threads, which handle every message of a command flood). A normal holder is preempted
        by other processes' threads and the real-time thread waited for it (5-20 ms, measured
        with perf sched under a 20 kHz flood). Only threads raised here are put back.
        Returns what was done, for the diagnostics ('' when nothing).
        """
        priority = self._other_priority
        if not priority or raise_them == self._others_raised:
            return f'other threads SCHED_FIFO {priority}' if self._others_raised else ''
        policy = os.SCHED_FIFO if raise_them else os.SCHED_OTHER
        failed = other_threads_scheduled(policy, priority if raise_them else 0)
        if failed:
            self._logger.warning(f'other_threads_priority {priority}: {failed}; left normal')
            return f'other threads normal ({failed})'
        self._others_raised = raise_them
        return f'other threads SCHED_FIFO {priority}' if raise_them else ''
