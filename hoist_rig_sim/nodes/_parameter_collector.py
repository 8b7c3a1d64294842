"""Every node's parameters, asked once (ROS): what a recording keeps of the run's set-up."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

__all__ = ['ParameterCollector']


class ParameterCollector:
    """Asks each node of the run for its parameters (list, then get), without blocking.

    The values go into the bag's custom_data as `parameters.<node>` (a YAML mapping). A request
    that got no answer within RETRY_PERIODS discovery periods is asked again: a service's first
    answer can be lost while the server has not yet matched the client's reply reader.
    """

    ATTEMPTS = 50  # discovery periods to keep asking a node (10 s)
    RETRY_PERIODS = 5  # discovery periods to wait for an answer before asking again (1 s)

    def __init__(self, node: Node, store: Callable[[str, dict[str, object]], None]) -> None:
        self._node = node
        self._store = store
        self._clients: dict[str, AsyncParameterClient] = {}
        self._attempts: dict[str, int] = {}
        self._waiting: dict[str, int] = {}  # node -> discovery periods since it was asked
        self._done: set[str] = set()

    def visit(self, name: str) -> None:
        """Ask `name` (fully qualified) for its parameters when its services are ready."""
        if name in self._done or self._attempts.get(name, 0) >= self.ATTEMPTS:
            return
        self._attempts[name] = self._attempts.get(name, 0) + 1
        waited = self._waiting.get(name)
        if waited is not None and waited < self.RETRY_PERIODS:
            self._waiting[name] = waited + 1
            return
        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = AsyncParameterClient(self._node, name)
        if not client.services_are_ready():
            return
        self._waiting[name] = 0
        client.list_parameters(callback=lambda future: self._on_list(name, client, future))

    def _on_list(self, name: str, client: AsyncParameterClient, future: Any) -> None:
        result = future.result()
        if result is None or name in self._done:
            return
        names = sorted(result.result.names)
        client.get_parameters(names, callback=lambda f: self._on_get(name, names, f))

    def _on_get(self, name: str, names: list[str], future: Any) -> None:
        result = future.result()
        if result is None or name in self._done:
            return
        self._done.add(name)
        self._waiting.pop(name, None)
        values = [parameter_value_to_python(value) for value in result.values]
        self._store(name, dict(zip(names, values, strict=False)))
