"""Fixtures shared by the whole suite.

Every test that starts ROS nodes takes `ros_env`: DDS stays on this host
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless the user set it) and the test gets a
ROS_DOMAIN_ID of its own, held by a lock file so concurrent test runs never share one.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import fcntl
import os
from pathlib import Path
import random
import tempfile

import pytest

DOMAIN_IDS = range(1, 101)  # the range ROS 2 recommends on Linux
LOCK_DIR = Path(tempfile.gettempdir()) / 'hoist_rig_sim_ros_domains'

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def _acquire_domain() -> tuple[int, int]:
    """Lock a free domain id; returns it with the open lock file descriptor."""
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


@contextmanager
def acquire_domain_env() -> Iterator[dict[str, str]]:
    """A full environment with a ROS_DOMAIN_ID of its own, held until the block ends."""
    domain_id, fd = _acquire_domain()
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        yield env
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, str]]:
    """Environment of a test that starts nodes: its own domain, DDS on this host.

    The variables are set in this process (for in-process rclpy contexts) and returned as a
    full environment for subprocesses.
    """
    with acquire_domain_env() as env:
        for name in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE'):
            monkeypatch.setenv(name, env[name])
        monkeypatch.setenv('PYTHONUNBUFFERED', '1')
        yield dict(os.environ)
