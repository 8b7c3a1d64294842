"""Helpers for tests that run the installed executables in a real ROS graph."""

from __future__ import annotations

from collections.abc import Callable, Sequence
import fcntl
import os
from pathlib import Path
import random
import signal
import subprocess
import tempfile
import time
from typing import Any

PACKAGE = 'hoist_rig_sim'
DOMAIN_IDS = range(1, 101)  # the range ROS 2 recommends on Linux
LOCK_DIR = Path(tempfile.gettempdir()) / 'hoist_rig_sim_ros_domains'


def acquire_domain() -> tuple[int, int]:
    """Lock a free ROS_DOMAIN_ID; returns it with the open lock file descriptor.

    The lock (flock on a file per id) holds until the descriptor is closed or the process ends,
    so concurrent test runs and benchmarks never share a domain.
    """
    LOCK_DIR.mkdir(exist_ok=True)
    ids = list(DOMAIN_IDS)
    random.shuffle(ids)
    for domain_id in ids:
        fd = os.open(LOCK_DIR / f'{domain_id}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return domain_id, fd
    raise RuntimeError(f'every ROS_DOMAIN_ID in {DOMAIN_IDS} is taken by another test run')


def installed_executable(name: str) -> Path:
    """Path of `name` exactly as `ros2 run hoist_rig_sim <name>` resolves it (ament index)."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE / name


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

    def __init__(self, node_name: str = 'graph_probe') -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context)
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
