"""What the package uses of rclpy's implementation module, named in this one place.

rclpy has no public wait set and no public name for rcl's exceptions; its own helpers
(`rclpy.wait_for_message`, the executors) reach both through
`rclpy.impl.implementation_singleton`. The rig's stepping thread and the lockstep participants
wait on a few subscriptions without an executor, and the nodes tell rcl's errors from others,
so they need the same. No other module of the package imports rclpy's implementation
(test/test_house_rooms.py): a change of rclpy's internals is met here, and the suite runs this
on Jazzy and Kilted.
"""

from __future__ import annotations

from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _implementation

__all__ = ['ROS_ARGUMENT_ERRORS', 'RCLError', 'new_wait_set']

RCLError: type[Exception] = _implementation.RCLError
# The errors of malformed ROS arguments: Jazzy and Kilted have both names (older ones fewer).
ROS_ARGUMENT_ERRORS: tuple[type[BaseException], ...] = tuple(
    error
    for error in (
        getattr(_implementation, 'RCLInvalidROSArgsError', None),
        getattr(_implementation, 'UnknownROSArgsError', None),
    )
    if isinstance(error, type)
)


def new_wait_set(subscriptions: int, guard_conditions: int, context_handle: Any) -> Any:
    """An rcl wait set for that many subscriptions and guard conditions (no other entities).

    Use it with the context's and the entities' handles entered (`with handle:`), as rclpy's
    executors do: clear_entities(), add_subscription(handle), add_guard_condition(handle),
    wait(timeout_ns).
    """
    return _implementation.WaitSet(subscriptions, guard_conditions, 0, 0, 0, 0, context_handle)
