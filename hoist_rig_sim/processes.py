"""Nodes as processes: installed executables started as `ros2 run` would, always stopped.

Used by `demo` and by the test kit (`hoist_rig_sim.testing`). Each process runs in a session
of its own (so a Ctrl-C in the terminal reaches only its parent, which stops it in order) and
writes its stdout and stderr into one log file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import contextlib
from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import time

PACKAGE = 'hoist_rig_sim'
DISCOVERY_RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
LOCALHOST = 'LOCALHOST'
STOP_TIMEOUT_S = 10.0
KILL_TIMEOUT_S = 3.0


def installed_executable(name: str, package: str = PACKAGE) -> Path:
    """Path of `name` exactly as `ros2 run <package> <name>` resolves it (ament index).

    Raises:
        FileNotFoundError: the package is not in the ament index or has no such executable.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError as error:
        raise FileNotFoundError(f'package {package!r} is not installed: {error}') from error
    path = Path(prefix) / 'lib' / package / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'no executable {name!r} in {path.parent}')
    return path


def ros_environment(
    base: Mapping[str, str] | None = None, *, domain_id: int | None = None
) -> dict[str, str]:
    """A copy of `base` (default: this process's) for nodes: DDS on this host, output unbuffered.

    ROS_AUTOMATIC_DISCOVERY_RANGE is LOCALHOST unless `base` sets it; `domain_id`, when given,
    becomes ROS_DOMAIN_ID.
    """
    env = dict(os.environ if base is None else base)
    env.setdefault(DISCOVERY_RANGE, LOCALHOST)
    env['PYTHONUNBUFFERED'] = '1'
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    return env


def yaml_value(value: object) -> str:
    """`value` as the YAML text `-p NAME:=TEXT` needs: strings quoted ('1e5' stays a string)."""
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, list | tuple):
        return '[' + ', '.join(yaml_value(item) for item in value) + ']'
    return repr(value)


def parameter_arguments(values: Mapping[str, object]) -> list[str]:
    """`--ros-args -p NAME:=VALUE ...` for `values` (bool, int, float, str or lists of them)."""
    args = ['--ros-args']
    for name, value in values.items():
        args += ['-p', f'{name}:={yaml_value(value)}']
    return args


@dataclass(frozen=True)
class StopResult:
    """How a process ended.

    Attributes:
        code: its exit code (negative: killed by that signal).
        seconds: from the stop request to its end (s).
        killed: it did not stop on SIGINT within the timeout and was killed.
    """

    code: int
    seconds: float
    killed: bool


class NodeProcess:
    """One executable as its own process group, logging to `log_path`; always ended by stop().

    Args:
        name: what reports call it (e.g. the node's name).
        command: the executable and its arguments.
        env: its environment.
        log_path: file for its stdout and stderr (created, parent folders too).
    """

    def __init__(
        self, name: str, command: Sequence[str], *, env: Mapping[str, str], log_path: Path
    ) -> None:
        self.name = name
        self.log_path = log_path
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, 'wb') as log:
            self.process = subprocess.Popen(
                [str(part) for part in command],
                env=dict(env),
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        self._result: StopResult | None = None

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def pid(self) -> int:
        """The process id (also its process group id)."""
        return self.process.pid

    @property
    def stopped(self) -> bool:
        """stop() has been called (and has returned)."""
        return self._result is not None

    def poll(self) -> int | None:
        """The exit code if it has ended, else None."""
        return self.process.poll()

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> StopResult:
        """SIGINT (Ctrl-C) to its process group, then SIGKILL after `timeout_s`; idempotent."""
        if self._result is not None:
            return self._result
        start = time.monotonic()
        killed = False
        if self.process.poll() is None:
            self._signal(signal.SIGINT)
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                killed = True
                self._signal(signal.SIGKILL)
                self.process.wait(timeout=KILL_TIMEOUT_S)
        code = self.process.returncode
        self._result = StopResult(code=code, seconds=time.monotonic() - start, killed=killed)
        return self._result

    def _signal(self, number: int) -> None:
        with contextlib.suppress(ProcessLookupError):  # it ended in between
            os.killpg(self.process.pid, number)

    def log_tail(self, lines: int = 15) -> str:
        """The last `lines` lines it printed."""
        try:
            text = self.log_path.read_text(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.rstrip('\n').splitlines()[-lines:])
