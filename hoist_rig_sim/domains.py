"""ROS domains held by lock files (no ROS): a private ROS_DOMAIN_ID per rig, test or benchmark.

The lock (flock on LOCK_DIR/<id>.lock) holds until its descriptor is closed or the process ends,
so concurrent test runs, rigs and benchmarks on one machine never share a domain.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
import contextlib
import fcntl
import os
from pathlib import Path
import random
import re
import tempfile

from hoist_rig_sim.errors import RigError

__all__ = [
    'DOMAIN_IDS',
    'DOMAIN_VARIABLE',
    'LOCK_DIR',
    'acquire_domain',
    'domain_ids',
    'private_domain',
]

DOMAIN_IDS = range(1, 101)  # the range ROS 2 recommends on Linux
LOCK_DIR = Path(tempfile.gettempdir()) / 'hoist_rig_sim_ros_domains'
DOMAIN_VARIABLE = 'ROS_DOMAIN_ID'


def acquire_domain(candidates: Iterable[int] | None = None) -> tuple[int, int]:
    """Lock a free ROS_DOMAIN_ID; returns it with the open lock file descriptor.

    The lock (flock on LOCK_DIR/<id>.lock) holds until the descriptor is closed or the process
    ends, so concurrent test runs, rigs and benchmarks never share a domain.

    Args:
        candidates: the ids to choose from (default DOMAIN_IDS), in random order.

    Raises:
        RuntimeError: every candidate is held.
    """
    LOCK_DIR.mkdir(exist_ok=True)
    with contextlib.suppress(OSError):
        LOCK_DIR.chmod(0o1777)  # shared by every user of the machine, like /tmp
    ids = list(DOMAIN_IDS if candidates is None else candidates)
    random.shuffle(ids)
    for domain_id in ids:
        fd = os.open(LOCK_DIR / f'{domain_id}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return domain_id, fd
    shown = ids[0] if len(ids) == 1 else (DOMAIN_IDS if candidates is None else sorted(ids))
    raise RuntimeError(f'every ROS_DOMAIN_ID in {shown} is taken by another test run or rig')


@contextlib.contextmanager
def private_domain(candidates: Iterable[int] | None = None) -> Iterator[int]:
    """A ROS_DOMAIN_ID (one of `candidates`, default DOMAIN_IDS) held for the block."""
    domain_id, fd = acquire_domain(candidates)
    try:
        yield domain_id
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def domain_ids(option: str | None = None) -> list[int]:
    """The ids a rig may take: `option` when given, else ROS_DOMAIN_ID when set, else DOMAIN_IDS.

    Args:
        option: `--rig-domain-ids` / ini `rig_domain_ids`: `A-B` (inclusive) or `a,b,c`.

    Raises:
        RigError: the option or ROS_DOMAIN_ID is not a domain id (0-232) or a range of them.
    """
    if option:
        return _parse_ids(option, 'rig_domain_ids')
    variable = os.environ.get(DOMAIN_VARIABLE, '').strip()
    if variable:
        return _parse_ids(variable, DOMAIN_VARIABLE)
    return list(DOMAIN_IDS)


def _parse_ids(text: str, name: str) -> list[int]:
    try:
        if re.fullmatch(r'\s*\d+\s*-\s*\d+\s*', text):
            low, high = (int(part) for part in text.split('-'))
            ids = list(range(low, high + 1))
        else:
            ids = [int(part) for part in text.split(',')]
    except ValueError:
        ids = []
    if not ids or any(not 0 <= domain_id <= 232 for domain_id in ids):
        raise RigError(f'{name} {text!r}: not a ROS domain id (0-232), a range A-B or a list a,b')
    return ids
