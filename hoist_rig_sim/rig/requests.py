"""Requests to the stepping thread (no ROS): queued by any thread, run between two samples.

Services and parameter changes must not touch the rig while it steps: they are queued here as
actions, the stepping thread runs them at its next sample boundary (`serve`), and the caller
waits for the (success, message) they return.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
import threading

from hoist_rig_sim.errors import HoistRigSimError

__all__ = ['REQUEST_TIMEOUT_S', 'Action', 'RequestQueue']

REQUEST_TIMEOUT_S = 5.0
Action = Callable[[], tuple[bool, str]]


class RequestQueue:
    """Actions for the stepping thread, and the event that wakes it for one."""

    def __init__(self, wake: threading.Event) -> None:
        """Queue; `wake` is set whenever an action is queued (it ends the thread's sleep)."""
        self._queue: deque[tuple[Action, Future]] = deque()
        self._wake = wake

    def __bool__(self) -> bool:
        """True while an action waits."""
        return bool(self._queue)

    def submit(self, action: Action) -> Future:
        """Queue `action`; its (success, message) comes in the future."""
        future: Future = Future()
        self._queue.append((action, future))
        self._wake.set()
        return future

    @staticmethod
    def wait(future: Future, timeout_s: float = REQUEST_TIMEOUT_S) -> tuple[bool, str]:
        """The action's answer, or (False, why) when the stepping thread did not answer."""
        try:
            return future.result(timeout=timeout_s)
        except FutureTimeout:
            return False, f'the stepping thread did not answer within {timeout_s} s'

    def serve(self) -> None:
        """Stepping thread: run every queued action; a refusal (HoistRigSimError) is an answer."""
        while self._queue:
            action, future = self._queue.popleft()
            try:
                future.set_result(action())
            except HoistRigSimError as error:
                future.set_result((False, str(error)))

    def fail(self, reason: str) -> None:
        """Answer every queued action with (False, reason): the stepping thread has stopped."""
        while self._queue:
            _, future = self._queue.popleft()
            future.set_result((False, reason))
