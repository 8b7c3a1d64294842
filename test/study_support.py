"""Helpers of the study tests: a LocalCluster of their own, the installed `study`, user metrics.

The cluster runs in a helper process of the installed package (not this source tree), every
port on loopback, and is always stopped: closing its stdin closes the cluster, and its
process group is killed if it does not end in time.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager, suppress
import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time
from typing import Any

from ros_support import installed_executable

TEST_DIR = Path(__file__).resolve().parent
METRIC_PAUSE_S = 0.3  # slow_duration's pause: a batch lasts long enough to be killed under
HEAVY_MASS_KG = 22.0  # heavier cars fail `refuses_heavy_cars`

_CLUSTER_SCRIPT = textwrap.dedent(
    """
    import sys
    from distributed import LocalCluster
    cluster = LocalCluster(n_workers=int(sys.argv[1]), threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address=None)
    print(cluster.scheduler_address, flush=True)
    sys.stdin.read()  # until the test closes it
    cluster.close(timeout=20)
    """
)


def slow_duration(run: Any, case: Any) -> float:
    """A user metric: the run's last time (s), after a pause that keeps its batch busy."""
    time.sleep(METRIC_PAUSE_S)
    return float(run.t[-1])


def refuses_heavy_cars(run: Any, case: Any) -> float:
    """A user metric that fails for cars above HEAVY_MASS_KG (their rows are faults)."""
    mass = case.run.params.car.mass
    if mass > HEAVY_MASS_KG:
        raise ValueError(f'no metric for {mass} kg')
    return mass


def study_env() -> dict[str, str]:
    """This environment with the test folder importable (the user metrics above)."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(TEST_DIR), env.get('PYTHONPATH', '')])
    env['PYTHONUNBUFFERED'] = '1'
    return env


def study_command(*args: str) -> list[str]:
    """The installed `study` with `args`."""
    return [str(installed_executable('study')), *args]


def run_study(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    """Run the installed `study` to its end, outside the source tree."""
    return subprocess.run(
        study_command(*args),
        capture_output=True,
        text=True,
        timeout=timeout,
        env=study_env(),
        cwd='/',
        check=False,
    )


def start_study(*args: str) -> subprocess.Popen[str]:
    """Start the installed `study` in a process group of its own (its LocalCluster too)."""
    return subprocess.Popen(
        study_command(*args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=study_env(),
        cwd='/',
        start_new_session=True,
    )


def kill_group(process: subprocess.Popen[str]) -> None:
    """SIGKILL the process group `process` leads (it was started in a session of its own)."""
    with suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    process.communicate(timeout=30)


def wait_for_parts(folder: Path, *, at_least: int, process: Any, timeout: float = 120) -> int:
    """Wait until `folder`/parts holds `at_least` parts; their count."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        count = len(list((folder / 'parts').glob('batch-*.parquet')))
        if count >= at_least:
            return count
        if process.poll() is not None:
            raise AssertionError(f'the study ended (exit {process.returncode}) before the kill')
        time.sleep(0.02)
    raise AssertionError(f'no {at_least} parts in {folder} after {timeout} s')


@contextmanager
def local_cluster(workers: int) -> Iterator[str]:
    """A LocalCluster of `workers` processes on loopback; yields the scheduler's address."""
    helper = subprocess.Popen(
        [sys.executable, '-c', _CLUSTER_SCRIPT, str(workers)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=study_env(),
        cwd='/',
        start_new_session=True,
    )
    try:
        assert helper.stdout is not None
        address = helper.stdout.readline().strip()
        assert address.startswith('tcp://127.0.0.1:'), f'no scheduler address: {address!r}'
        yield address
    finally:
        try:
            assert helper.stdin is not None
            helper.stdin.close()
            helper.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass
        finally:
            with suppress(ProcessLookupError):
                os.killpg(helper.pid, signal.SIGKILL)  # whatever of the group is left
            helper.wait(timeout=30)


def worker_pids(address: str, *, count: int, timeout: float = 60.0) -> list[int]:
    """The process ids of the cluster's workers, once `count` of them are up."""
    from distributed import Client

    with Client(address, timeout=timeout) as client:
        client.wait_for_workers(count, timeout=timeout)
        return sorted(client.run(os.getpid).values())


def read_table(folder: Path) -> Any:
    """DIR/results.parquet as a pandas DataFrame."""
    import pandas as pd

    return pd.read_parquet(folder / 'results.parquet')
