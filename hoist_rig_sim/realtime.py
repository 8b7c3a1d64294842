"""What a process with a real-time Python thread changes about itself (no ROS).

A SCHED_FIFO thread gets a CPU at once, but it still needs the GIL. CPython lets a waiting thread
ask the holder to drop the GIL only after the switch interval, 5 ms by default: the rclpy
executor thread, building a wait set in Python every spin, then keeps the stepping or take thread
waiting for up to 5 ms, long past a 1 ms sample. Measured on the rig simulator beside a load
average of 3-4 on 2 cores: 30 s at real time gave 216-261 samples more than 1 ms late with the
default, 27-91 with 0.5 ms.
"""

from __future__ import annotations

import ctypes
import sys

__all__ = ['REAL_TIME_SWITCH_INTERVAL_S', 'name_os_thread', 'share_gil_promptly']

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
