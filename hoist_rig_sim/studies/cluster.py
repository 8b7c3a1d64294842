"""The Dask cluster a study or a fit runs on: a LocalCluster by default, any scheduler by address.

Dask is the distributed engine (no pool of our own): `open_client()` starts a
`distributed.LocalCluster` on this machine (one process per worker, one thread each, every port
on loopback) or connects to a running scheduler (`dask scheduler` + `dask worker`,
dask-jobqueue, dask-kubernetes) by its address, and always closes what it started.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
import os

from hoist_rig_sim.errors import HoistRigSimError

__all__ = ['ClusterError', 'ClusterInfo', 'default_workers', 'describe', 'open_client']

CONNECT_TIMEOUT = 10.0  # s, to reach a scheduler given by address
LOOPBACK = '127.0.0.1'


class ClusterError(HoistRigSimError, RuntimeError):
    """No Dask cluster could be started or reached; the message says which and why."""


@dataclass(frozen=True)
class ClusterInfo:
    """What a study reports about the cluster it ran on.

    Attributes:
        scheduler: the scheduler's address (tcp://HOST:PORT).
        kind: 'LocalCluster' (started here) or 'external' (given by --scheduler).
        workers: the number of workers when the run began.
        dashboard: the dashboard's address, '' when there is none.
    """

    scheduler: str
    kind: str
    workers: int
    dashboard: str


def default_workers() -> int:
    """One worker per core this process may run on (os.sched_getaffinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def open_client(
    *, workers: int | None = None, scheduler: str | None = None, dashboard: bool = True
) -> Iterator[object]:
    """Yield a `distributed.Client` on a new LocalCluster, or on the scheduler at `scheduler`.

    Args:
        workers: LocalCluster worker processes (one thread each); default `default_workers()`.
            Not allowed together with `scheduler`.
        scheduler: address of a running scheduler (e.g. 'tcp://10.0.0.5:8786'); its workers
            are used as they are.
        dashboard: start the LocalCluster's dashboard on a free loopback port.

    Raises:
        ClusterError: both arguments given, a worker count below 1, or the cluster could not be
            started or reached (the address and the reason in one line).
    """
    if workers is not None and scheduler is not None:
        raise ClusterError('give either a worker count or a scheduler address, not both')
    if workers is not None and workers < 1:
        raise ClusterError(f'the worker count must be at least 1, got {workers}')
    # distributed is imported here: the rest of the package (and `offline`) starts without it.
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as error:
            message = f'cannot reach the Dask scheduler at {scheduler}: {error}'
            raise ClusterError(message) from None
        try:
            yield client
        finally:
            client.close()
        return
    try:
        cluster = LocalCluster(
            n_workers=workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            host=LOOPBACK,
            # the scheduler's HTTP server (health, metrics) runs even without the dashboard:
            # on a free loopback port, never a fixed one another cluster may hold
            dashboard_address=f'{LOOPBACK}:0',
            scheduler_kwargs={'dashboard': dashboard},
        )
    except (OSError, TimeoutError, RuntimeError) as error:
        raise ClusterError(f'cannot start a Dask LocalCluster: {error}') from None
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def describe(client: object) -> ClusterInfo:
    """The scheduler address, kind, worker count and dashboard of `client`'s cluster."""
    from distributed import Client

    assert isinstance(client, Client)
    info = client.scheduler_info()
    started_here = client.cluster is not None
    return ClusterInfo(
        scheduler=str(client.scheduler.address),
        kind='LocalCluster' if started_here else 'external',
        workers=len(info.get('workers', {})),
        dashboard=str(client.dashboard_link or '') if started_here else '',
    )
