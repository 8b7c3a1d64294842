"""The suite's clean-up of Fast DDS's shared-memory files takes only what no process uses."""

from __future__ import annotations

from collections.abc import Iterator
import fcntl
import mmap
import os
from pathlib import Path

import pytest
from ros_support import SHM_DIR, stale_fast_dds_files

DOMAIN = 231  # outside the suite's domains: no test's files are looked at
PORT = 7400 + 250 * DOMAIN + 11


@pytest.fixture
def files() -> Iterator[list[Path]]:
    made: list[Path] = []
    yield made
    for path in made:
        path.unlink(missing_ok=True)


def make(files: list[Path], name: str) -> Path:
    path = SHM_DIR / name
    path.write_bytes(b'\0' * 4096)
    files.append(path)
    return path


@pytest.mark.skipif(not SHM_DIR.is_dir(), reason='no /dev/shm')
def test_a_port_nobody_maps_or_locks_is_stale_and_one_in_use_is_not(files: list[Path]) -> None:
    stale = make(files, f'fastdds_port{PORT}')
    stale_lock = make(files, f'fastdds_port{PORT}_el')
    used = make(files, f'fastdds_port{PORT + 2}')
    used_lock = make(files, f'fastdds_port{PORT + 2}_el')
    locked = make(files, f'fastrtps_port{PORT + 4}')
    locked_lock = make(files, f'fastrtps_port{PORT + 4}_el')
    other_domain = make(files, f'fastdds_port{PORT + 250}')
    with used.open('r+b') as segment, locked_lock.open('r+b') as lock:
        mapping = mmap.mmap(segment.fileno(), 4096)  # as a live participant maps its port
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX)  # as it holds the lock of its _el file
        try:
            found = set(stale_fast_dds_files(DOMAIN))
        finally:
            mapping.close()
            fcntl.flock(lock.fileno(), fcntl.LOCK_UN)
    assert {stale, stale_lock} <= found
    assert not {used, used_lock, locked, locked_lock, other_domain} & found
    assert other_domain in stale_fast_dds_files(DOMAIN + 1)
    assert os.path.exists(stale), 'finding is not removing'
