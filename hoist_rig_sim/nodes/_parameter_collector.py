"""Every node's parameters, asked once (ROS): what a recording keeps of the run's set-up."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

__all__ = ['ParameterCollector']


class ParameterCollector:
    """Asks each node of the run for its parameters once (list, then get), without blocking.

    The values go into the bag's custom_data as `parameters.<node>` (a YAML mapping).
    """

    ATTEMPTS = 50  # discovery periods to wait for a node's parameter services (10 s)

    def __init__(self, node: Node, store: Callable[[str, dict[str, object]], None]) -> None:
        self._node = node
        self._store = store
        self._clients: dict[str, AsyncParameterClient] = {}
        self._attempts: dict[str, int] = {}
        self._done: set[str] = set()

    def visit(self, name: str) -> None:
        """Ask `name` (fully qualified) for its parameters when its services are ready."""
        if name in self._done or self._attempts.get(name, 0) >= self.ATTEMPTS:
            return
        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = AsyncParameterClient(self._node, name)
        self._attempts[name] = self._attempts.get(name, 0) + 1
        if not client.services_are_ready():
            return
        self._done.add(name)
        client.list_parameters(callback=lambda future: self._on_list(name, client, future))

    def _on_list(self, name: str, client: AsyncParameterClient, future: Any) -> None:
        result = future.result()
        if result is None:
            return
        names = sorted(result.result.names)
        client.get_parameters(names, callback=lambda f: self._on_get(name, names, f))

    def _on_get(self, name: str, names: list[str], future: Any) -> None:
        result = future.result()
        if result is None:
            return
        values = [parameter_value_to_python(value) for value in result.values]
        self._store(name, dict(zip(names, values, strict=False)))
