"""What a process with a real-time Python thread changes about itself (no ROS).

A SCHED_FIFO thread gets a CPU at once, but it still needs the GIL. CPython lets a waiting thread
ask the holder to drop the GIL only after the switch interval, 5 ms by default: the rclpy
executor thread, building a wait set in Python every spin, then keeps the stepping or take thread
waiting for up to 5 ms, long past a 1 ms sample. Measured on the rig simulator beside a load
average of 3-4 on 2 cores: 30 s at real time gave 216-261 samples more than 1 ms late with the
default, 27-91 with 0.5 ms.

The scheduling of threads (SCHED_FIFO, Linux) is set here too, for every node that paces a
thread of its own: the simulator's stepping thread and the recorder's take thread.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading

__all__ = [
    'REAL_TIME_SWITCH_INTERVAL_S',
    'name_os_thread',
    'other_threads_scheduled',
    'schedule_calling_thread',
    'share_gil_promptly',
]

REAL_TIME_SWITCH_INTERVAL_S = 0.0005  # s: half of the rig's 1 ms sample


def share_gil_promptly(interval_s: float = REAL_TIME_SWITCH_INTERVAL_S) -> float:
    """Shorten the process's GIL switch interval to at most interval_s (s); the interval now.

    Never lengthens it: a shorter interval set by the user (sys.setswitchinterval) stays.
    """
    if sys.getswitchinterval() > interval_s:
        sys.setswitchinterval(interval_s)
    return sys.getswitchinterval()


def name_os_thread(name: str) -> None:
    """Name the calling thread for the OS (top -H, /proc/<pid>/task/*/comm); Linux only."""
    try:
        libc = ctypes.CDLL(None)
        libc.prctl(15, name.encode()[:15], 0, 0, 0)  # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def schedule_calling_thread(priority: int) -> str:
    """The calling thread at SCHED_FIFO `priority` (1-99), or normal (SCHED_OTHER) for 0.

    Returns '' on success, else why not (the OS's words: no CAP_SYS_NICE, no rtprio limit, or
    no SCHED_FIFO on this platform); the thread's scheduling is then unchanged.
    """
    try:
        policy = os.SCHED_FIFO if priority > 0 else os.SCHED_OTHER
        os.sched_setscheduler(0, policy, os.sched_param(max(priority, 0)))  # 0: this thread
    except AttributeError:
        return 'no SCHED_FIFO on this platform'
    except OSError as error:
        return error.strerror or str(error)
    return ''


def other_threads_scheduled(policy: int, priority: int) -> str:
    """Set every thread of this process but the calling one to `policy` at `priority` (Linux).

    Returns '' on success, else why not (the first refusal). Threads created later inherit
    their creator's scheduling (pthread's default), so the middleware's later threads follow.
    """
    own = threading.get_native_id()
    try:
        threads = [int(name) for name in os.listdir('/proc/self/task')]
    except OSError as error:
        return f'threads not listed: {error.strerror}'
    for thread in threads:
        if thread == own:
            continue
        try:
            os.sched_setscheduler(thread, policy, os.sched_param(priority))
        except ProcessLookupError:
            continue  # the thread ended meanwhile
        except OSError as error:
            return f'refused: {error.strerror}'
    return ''
