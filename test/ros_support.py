"""Helpers for tests that run the installed executables in a real ROS graph."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
import fcntl
import os
from pathlib import Path
import re
import signal
import subprocess
import time
from typing import Any

# One lock scheme for the suite, the benchmarks and users' rigs (the test kit's `rig` fixture).
from hoist_rig_sim.testing import DOMAIN_IDS, LOCK_DIR, acquire_domain  # noqa: F401

PACKAGE = 'hoist_rig_sim'


def installed_executable(name: str) -> Path:
    """Path of `name` exactly as `ros2 run hoist_rig_sim <name>` resolves it (ament index)."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE / name


def run_installed(
    name: str, *args: str, env: dict[str, str] | None = None, timeout: float = 60.0
) -> subprocess.CompletedProcess[str]:
    """Run the installed executable `name` with `args` to its end, its output kept as text."""
    return subprocess.run(
        [str(installed_executable(name)), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        check=False,
    )


SHM_DIR = Path('/dev/shm')
# Fast DDS 3.x (fastdds_) and 2.x (fastrtps_): a participant's segment <prefix><id>, a port
# <prefix>port<N>, each with its lock file (_el) and named mutex (sem.<...>_mutex).
FAST_DDS_FILE = re.compile(r'(?:sem\.)?(?P<base>(?:fastdds|fastrtps)_[0-9a-z]+?)(?:_el|_mutex)?')
FAST_DDS_PORT = re.compile(r'(?:fastdds|fastrtps)_port(\d+)')
SHM_MAPPED = re.compile(r'/dev/shm/(\S+)')
LOCKED_INODE = re.compile(r' [0-9a-f]{2}:[0-9a-f]{2}:(\d+) ')


def fast_dds_files_in_use() -> tuple[set[str], set[int]]:
    """The /dev/shm names some live process maps, and the inodes some process holds a lock on."""
    mapped: set[str] = set()
    for maps in Path('/proc').glob('[0-9]*/maps'):
        try:
            mapped.update(SHM_MAPPED.findall(maps.read_text()))
        except OSError:  # the process ended, or is not ours to read
            continue
    locks = Path('/proc/locks').read_text() if Path('/proc/locks').exists() else ''
    return mapped, {int(inode) for inode in LOCKED_INODE.findall(locks)}


def stale_fast_dds_files(domain_id: int | None = None) -> list[Path]:
    """Fast DDS's shared-memory files that no live process uses (what `fastdds shm clean` takes).

    A process that is killed leaves its segment, its ports and their lock files in /dev/shm.
    Fast DDS reuses a port it finds healthy with the settings it was made with (queue size,
    health-check timeout), not with those of the profile in force; and with some 140 stale
    files a lockstep start waited seconds for discovery (half the runs of a test failed, none
    once they were gone). A file is in use while a process maps it or holds the lock of its
    `_el` file. `domain_id`: only the ports of that domain.
    """
    mapped, locked = fast_dds_files_in_use()
    first = None if domain_id is None else 7400 + 250 * domain_id  # RTPS ports of the domain
    stale = []
    for path in sorted(SHM_DIR.glob('*fast*')):
        match = FAST_DDS_FILE.fullmatch(path.name)
        if match is None:
            continue
        base = match['base']
        if first is not None:
            port = FAST_DDS_PORT.fullmatch(base)
            if port is None or not first <= int(port[1]) < first + 250:
                continue
        lock = SHM_DIR / f'{base}_el'
        try:
            if base in mapped or (lock.exists() and lock.stat().st_ino in locked):
                continue
        except FileNotFoundError:  # its owner removed it meanwhile
            continue
        stale.append(path)
    return stale


def remove_stale_fast_dds_files(domain_id: int | None = None) -> list[str]:
    """Remove `stale_fast_dds_files(domain_id)`; the names removed.

    Called once before a run's first test, and for a test's own domain (which it holds alone)
    before the test.
    """
    removed = []
    for path in stale_fast_dds_files(domain_id):
        try:
            path.unlink()
        except FileNotFoundError:
            continue
        removed.append(path.name)
    return removed


@contextmanager
def acquire_domain_env() -> Iterator[dict[str, str]]:
    """A full environment with a ROS_DOMAIN_ID of its own, held until the block ends.

    Shared-memory ports left on the domain by killed processes are removed first
    (`remove_stale_fast_dds_files`).
    """
    domain_id, fd = acquire_domain()
    remove_stale_fast_dds_files(domain_id)
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        yield env
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


@dataclass(frozen=True)
class Command:
    """An installed executable with its arguments; `ros`: on a ROS_DOMAIN_ID of its own."""

    name: str
    args: tuple[str, ...]
    ros: bool = False
    timeout: float = 60.0

    def run(self) -> subprocess.CompletedProcess[str]:
        """Run it to its end (see `run_installed`)."""
        if not self.ros:
            return run_installed(self.name, *self.args, timeout=self.timeout)
        with acquire_domain_env() as env:
            env['PYTHONUNBUFFERED'] = '1'  # as the `ros_env` fixture has it
            return run_installed(self.name, *self.args, env=env, timeout=self.timeout)


def run_in_parallel(
    commands: Iterable[Command],
) -> dict[Command, subprocess.CompletedProcess[str]]:
    """Run independent commands, as many at once as this process may use cores; by command.

    For tests whose subject is a process's start-up (a refusal, a usage error): each one is a
    process of its own as before, only not one after the other.
    """
    unique = list(dict.fromkeys(commands))
    workers = max(1, len(os.sched_getaffinity(0)))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return dict(zip(unique, pool.map(Command.run, unique), strict=True))


class Runs:
    """Processes of a module's tests, run up front with `run`; each case has a folder of its own.

    A test takes its results by command: `runs[command]`.
    """

    def __init__(self, root: Path) -> None:
        self.root = root
        self.results: dict[Command, subprocess.CompletedProcess[str]] = {}

    def folder(self, *case: object) -> Path:
        """The folder of one test case, named after it (made on first use)."""
        name = re.sub(r'[^A-Za-z0-9.=+-]+', '_', '-'.join(str(part) for part in case))
        path = self.root / name
        path.mkdir(exist_ok=True)
        return path

    def run(self, commands: Iterable[Command]) -> None:
        """Run `commands` in parallel (`run_in_parallel`), keeping their results."""
        self.results.update(run_in_parallel(commands))

    def run_selected(self, request: Any, commands: dict[str, list[Command]]) -> None:
        """Run the commands of the module's test functions (by name) that this session runs."""
        unknown = set(commands) - {
            name for name in dir(request.module) if name.startswith('test_')
        }
        assert not unknown, f'no such test in {request.module.__name__}: {sorted(unknown)}'
        wanted = selected_tests(request)
        self.run(command for name in wanted & set(commands) for command in commands[name])

    def __getitem__(self, command: Command) -> subprocess.CompletedProcess[str]:
        """The result of `command`, run now if it was not run up front."""
        if command not in self.results:
            self.results[command] = command.run()
        return self.results[command]


def selected_tests(request: Any) -> set[str]:
    """Names of the test functions of the requesting module that this session runs.

    (`-k` or `file::test` select fewer: a module fixture then starts only their processes.)
    """
    return {
        getattr(item, 'originalname', item.name)
        for item in request.session.items
        if getattr(item, 'module', None) is request.module
    }


def output_lines(result: subprocess.CompletedProcess[str]) -> list[str]:
    """The lines a finished run printed that are not blank, stdout's then stderr's."""
    return [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]


def ros_args(**parameters: object) -> list[str]:
    """`--ros-args -p NAME:=VALUE ...` of keyword arguments, `__` in a name spelled `.`."""
    args = ['--ros-args']
    for name, value in parameters.items():
        args += ['-p', f'{name.replace("__", ".")}:={value}']
    return args


class NodeProcess:
    """An installed executable run as its own process group, always ended at exit."""

    def __init__(self, name: str, args: Sequence[str], env: dict[str, str]) -> None:
        self.name = name
        self.process = subprocess.Popen(
            [str(installed_executable(name)), *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.kill()

    def interrupt(self, timeout_s: float) -> tuple[int, float]:
        """Send SIGINT like Ctrl-C; return the exit code and the seconds it took to stop."""
        start = time.monotonic()
        self.process.send_signal(signal.SIGINT)
        code = self.process.wait(timeout=timeout_s)
        return code, time.monotonic() - start

    def kill(self) -> None:
        """End the whole process group, whatever state it is in."""
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGINT)
                self.process.wait(timeout=3.0)
            except (subprocess.TimeoutExpired, ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(timeout=3.0)
        for stream in (self.process.stdout, self.process.stderr):
            if stream is not None:
                stream.close()

    def output(self) -> str:
        """Everything the process printed, once it has ended."""
        out, err = self.process.communicate(timeout=5.0)
        return (out or '') + (err or '')


class GraphProbe:
    """A second process's view of the graph: its own rclpy context, node and executor."""

    def __init__(self, node_name: str = 'graph_probe', domain_id: int | None = None) -> None:
        """A probe on `domain_id`, by default this process's ROS_DOMAIN_ID."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(node_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> GraphProbe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def spin_until(self, condition: Callable[[], Any], timeout_s: float) -> Any:
        """Spin until `condition()` is truthy or the timeout passes; return its last value."""
        deadline = time.monotonic() + timeout_s
        result = condition()
        while not result and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            result = condition()
        return result

    def node_names(self) -> list[str]:
        """Names of the nodes this probe currently sees."""
        return self.node.get_node_names()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
