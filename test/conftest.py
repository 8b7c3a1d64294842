"""Fixtures shared by the whole suite.

Every test that starts ROS nodes takes `ros_env`: DDS stays on this host
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless the user set it) and the test gets a
ROS_DOMAIN_ID of its own, held by a lock file so concurrent test runs never share one. Fast
DDS's shared-memory files that no live process uses are removed once before the first test
(ros_support.remove_stale_fast_dds_files).
"""

from __future__ import annotations

from collections.abc import Iterator
import os

import pytest
from ros_support import acquire_domain_env, remove_stale_fast_dds_files

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session: pytest.Session) -> None:
    """Once per run, before any test (and any xdist worker): Fast DDS's stale files go."""
    if not hasattr(session.config, 'workerinput'):
        remove_stale_fast_dds_files()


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
