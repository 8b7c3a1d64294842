"""Subscriptions that a thread of the node takes itself, with no executor callback per message."""

from __future__ import annotations

from rclpy.callback_groups import CallbackGroup


class PolledCallbackGroup(CallbackGroup):
    """A callback group that no executor runs: the node's own thread takes its messages.

    rclpy's executors put an entity in their wait set only if its group `can_execute` it, so
    these subscriptions cost the executor nothing and never compete with services and timers
    (an executor callback costs about 0.5 ms per message on a slow machine; a raw take far less).
    """

    def can_execute(self, entity: object) -> bool:
        """Never: an executor does not wait on these entities."""
        return False

    def beginning_execution(self, entity: object) -> bool:
        """Never starts an execution."""
        return False

    def ending_execution(self, entity: object) -> None:
        """Nothing to end."""
        return None
