"""What the simulator engine is given (no ROS): clocks, a logger, outputs, command takes.

The engine reads and writes the world only through these, so that every rule of it is testable
with a fake clock and no graph; the ROS node passes rclpy's logger, raw takes from its
subscriptions and publishers of serialized templates.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import threading
import time
from typing import Any, Literal, Protocol

from hoist_rig_sim.rig.pacing import NS_PER_S
from hoist_rig_sim.rig.samples import RigSample, RopeSnapshot

__all__ = ['EngineClock', 'Health', 'Logger', 'Outputs', 'SystemClock', 'Take']

SHORT_SLEEP_NS = 2_000_000  # below this a sleep is a plain sleep; above, a request wakes it

Take = Callable[[], 'tuple[float, Mapping[str, Any]] | None']
Health = Literal['ok', 'warn', 'error']


class EngineClock(Protocol):
    """The clocks the engine reads, and its sleep."""

    def monotonic_ns(self) -> int:
        """Steady time (ns): deadlines, watchdog ages, timeouts."""
        ...

    def system_ns(self) -> int:
        """System (wall) time (ns): the stamps in real time."""
        ...

    def process_time_ns(self) -> int:
        """CPU time the process has used (ns): tells a stopped process from a slow model."""
        ...

    def sleep(self, duration_ns: int, wake: threading.Event) -> None:
        """Sleep for duration_ns, or less when `wake` is set (a request arrived)."""
        ...


class SystemClock:
    """The real clocks (monotonic, wall, the process's CPU time) and a sleep a request can end."""

    def monotonic_ns(self) -> int:
        """time.monotonic_ns()."""
        return time.monotonic_ns()

    def system_ns(self) -> int:
        """time.time_ns()."""
        return time.time_ns()

    def process_time_ns(self) -> int:
        """time.process_time_ns()."""
        return time.process_time_ns()

    def sleep(self, duration_ns: int, wake: threading.Event) -> None:
        """Short waits sleep through (precise); long ones wait on `wake`, ending early."""
        if duration_ns > SHORT_SLEEP_NS:
            wake.wait((duration_ns - SHORT_SLEEP_NS // 2) / NS_PER_S)
        elif duration_ns > 0:
            time.sleep(duration_ns / NS_PER_S)


class Logger(Protocol):
    """Where the engine's messages go (an rclpy logger fits)."""

    def info(self, message: str) -> Any:
        """Log an information."""
        ...

    def warning(self, message: str) -> Any:
        """Log a warning."""
        ...

    def error(self, message: str) -> Any:
        """Log an error."""
        ...


class Outputs(Protocol):
    """What the engine publishes, each with its stamp (ns, simulated or system time)."""

    def imu(self, stamp_ns: int, measured: Sequence[float]) -> None:
        """One accelerometer sample (a_x, a_y, a_z) (m/s^2)."""
        ...

    def joint_state(
        self, stamp_ns: int, position: float, velocity: float, effort: float, *, record: bool
    ) -> None:
        """The sheave: angle (rad), angular velocity (rad/s), torque (N m).

        `record` False: a repeat of a stamp already published (lockstep), not recorded again.
        """
        ...

    def rope_state(
        self, stamp_ns: int, sample: RigSample, rope: RopeSnapshot, fault: tuple[int, float]
    ) -> None:
        """The rope's state after `sample`, with the fault (code, stamp (s) it latched at).

        The code is FAULT_CODES' (0 = none); the stamp is 0 while there is none (a sample's
        stamp is never 0: the first is 1 / rate).
        """
        ...

    def rope_state_wanted(self) -> bool:
        """True when a rope state would reach anyone (a subscriber, a bag).

        The rope snapshot (energy, tension, modal state) is computed only then: a message no
        one receives is not worth its arithmetic.
        """
        ...

    def clock(self, stamp_ns: int, *, record: bool) -> None:
        """Simulated time (only when the engine runs on simulated time); `record` as above."""
        ...

    def applied_inputs(
        self, stamp_ns: int, motor_setpoint: float, exciter_command: float, command_age: float
    ) -> None:
        """The inputs the sample ending at stamp_ns was advanced with (rad/s, m, s)."""
        ...
