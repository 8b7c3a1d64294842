"""What the benchmarks share: child processes with their CPU time, node commands, machine speed.

Benchmarks run from the checkout (`python bench/NAME.py`, this folder first on sys.path) against
the installed package; test/ros_support.py finds the installed executables.
"""

from __future__ import annotations

from collections.abc import Sequence
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from ros_support import installed_executable

CLOCK_TICKS = os.sysconf('SC_CLK_TCK')


class Process:
    """A child in its own session, ended by its pid (SIGINT, then SIGKILL)."""

    def __init__(
        self, command: Sequence[str], *, capture: bool = False, env: dict[str, str] | None = None
    ) -> None:
        self.popen = subprocess.Popen(
            list(command),
            env={**os.environ, **(env or {})},
            stdout=subprocess.PIPE if capture else subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )

    def cpu_seconds(self) -> float:
        """User + system CPU time of the process so far (s), all threads."""
        return _cpu_seconds(Path(f'/proc/{self.popen.pid}/stat'))

    def system_seconds(self) -> float:
        """System (kernel) CPU time of the process so far (s), all threads."""
        return int(_stat_fields(Path(f'/proc/{self.popen.pid}/stat'))[12]) / CLOCK_TICKS

    def thread_cpu_seconds(self) -> dict[str, float]:
        """User + system CPU time so far (s) per thread name (threads of one name summed)."""
        found: dict[str, float] = {}
        for task in Path(f'/proc/{self.popen.pid}/task').iterdir():
            try:
                name = (task / 'comm').read_text().strip()
                seconds = _cpu_seconds(task / 'stat')
            except OSError:  # the thread ended
                continue
            found[name] = found.get(name, 0.0) + seconds
        return found

    def stop(self, timeout_s: float = 30.0) -> tuple[int, str, str]:
        """SIGINT (then SIGKILL); returns the exit code and the output."""
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGINT)
        try:
            out, err = self.popen.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.popen.pid, signal.SIGKILL)
            out, err = self.popen.communicate(timeout=5.0)
        return self.popen.returncode, out or '', err or ''


def _stat_fields(stat: Path) -> list[str]:
    """The fields of a /proc stat file after the command name (utime is [11], stime [12])."""
    return stat.read_text().rsplit(')', 1)[1].split()


def _cpu_seconds(stat: Path) -> float:
    fields = _stat_fields(stat)
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def node_command(name: str, parameters: dict[str, object]) -> list[str]:
    """The installed executable `name` with `parameters` as `-p name:=value` ROS arguments."""
    command = [str(installed_executable(name)), '--ros-args']
    for key, value in parameters.items():
        command += ['-p', f'{key}:={_parameter_text(value)}']
    return command


def _parameter_text(value: object) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list | tuple):
        return '[' + ','.join(_parameter_text(v) for v in value) + ']'
    if isinstance(value, str):
        return repr(value)  # quoted: 'true' or '1' stay strings
    return str(value)


def python_loop_ns(iterations: int = 2_000_000) -> float:
    """The machine's speed: a plain Python loop `x += i * 0.5`, ns per iteration, best of 3."""
    best = float('inf')
    for _ in range(3):
        x = 0.0
        start = time.perf_counter_ns()
        for i in range(iterations):
            x += i * 0.5
        best = min(best, (time.perf_counter_ns() - start) / iterations)
    return best
