"""Command line and lifecycle shared by every node executable.

Written once here so that every node behaves alike:

- A user's error never shows a traceback: bad options, bad ROS arguments (`--params-file` of a
  missing file or of invalid YAML, `-r badremap`, unknown `--ros-args` flags) and refused
  parameters print one line `ERROR: ...` and exit 2 (usage) or 1 (the node refused to start).
- SIGINT and SIGTERM stop the node cleanly with exit 0. rclpy's own handlers would shut the
  context down inside the signal handler, while threads still publish ("publisher's context is
  invalid", "Failed to publish log message to rosout"); here the handler only asks the spin loop
  to end, and the node is stopped (its `stop()` hook, then `destroy_node`) while the context is
  still valid; only then is rclpy shut down.

The shutdown idiom (spin / except KeyboardInterrupt, ExternalShutdownException / finally destroy
and try_shutdown) works the same on Jazzy and Kilted.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import os
import signal
import sys
from types import FrameType

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.ros_arguments import (
    RCL_ERRORS,
    ROS_ARGUMENT_ERRORS,
    own_arguments,
    rcl_message,
)
from hoist_rig_sim.usage import EXIT_FAILED, EXIT_OK, EXIT_USAGE, OneLineParser

SPIN_PERIOD_S = 0.1  # the spin loop looks at the stop request at least this often
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def parse_node_arguments(
    argv: Sequence[str] | None, *, description: str, epilog: str
) -> tuple[argparse.Namespace, list[str]]:
    """Parse the node's own options; ROS arguments after `--ros-args` are left to rclpy.

    Malformed ROS arguments (a params file that is missing or not valid YAML, a bad remap
    rule, ...) end the process here with one line and exit 2.

    Returns:
        The parsed options and the full argument list for `rclpy.init`.
    """
    args = list(sys.argv if argv is None else argv)
    parser = OneLineParser(
        prog=args[0].rsplit('/', 1)[-1] if args else None,
        description=description,
        epilog=epilog + '\n\nROS arguments: --ros-args [-p NAME:=VALUE] [--params-file FILE] '
        '[-r FROM:=TO] ...',
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    options = parser.parse_args(own_arguments(parser, args))
    return options, args


class _StopRequest:
    """SIGINT / SIGTERM while spinning: ask the spin loop to end (a second one exits at once)."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self._wake: Callable[[], None] | None = None
        self._previous = {number: signal.getsignal(number) for number in STOP_SIGNALS}
        for number in STOP_SIGNALS:
            signal.signal(number, self._handle)

    def wake_with(self, wake: Callable[[], None]) -> None:
        self._wake = wake

    def _handle(self, number: int, _frame: FrameType | None) -> None:
        if self.signal is not None:  # asked twice: the clean stop hangs, leave now
            os.write(2, b'ERROR: stopped again while stopping: exiting at once\n')
            os._exit(128 + number)
        self.signal = number
        if self._wake is not None:
            self._wake()

    def restore(self) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)


def spin_node(node_factory: Callable[[], Node], ros_args: list[str]) -> int:
    """Initialise rclpy, spin the node until SIGINT, SIGTERM or shutdown, tear down cleanly.

    A node may define `stop()`: it is called first at the end (the context still valid), to
    stop the threads that publish; then the node is destroyed and rclpy shut down.

    Returns:
        The process exit code: 0 on a clean stop (also on SIGINT and SIGTERM), 1 when the node
        refused its parameters or could not be created, 2 for unknown ROS arguments.
    """
    stop = _StopRequest()
    try:
        rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    except ROS_ARGUMENT_ERRORS + RCL_ERRORS as error:
        stop.restore()
        print(f'ERROR: invalid ROS arguments: {rcl_message(error)}', file=sys.stderr)
        return EXIT_USAGE
    node: Node | None = None
    executor = SingleThreadedExecutor()
    code = EXIT_OK
    try:
        if stop.signal is None:
            node = node_factory()
            executor.add_node(node)
            wake = node.create_guard_condition(lambda: None)
            stop.wake_with(wake.trigger)
            while stop.signal is None and rclpy.ok():
                executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (HoistRigSimError, ParameterException) as error:  # refused at start-up
        print(f'ERROR: {error}', file=sys.stderr)
        code = EXIT_FAILED
    except RCL_ERRORS as error:  # e.g. a remapped node name that rcl refuses
        print(f'ERROR: {rcl_message(error)}', file=sys.stderr)
        code = EXIT_FAILED
    finally:
        if node is not None:
            _stop_and_destroy(node, executor)
        executor.shutdown()
        rclpy.try_shutdown()
        stop.restore()
    return code


def _stop_and_destroy(node: Node, executor: SingleThreadedExecutor) -> None:
    """The node's `stop()` hook, then destroy it: publishing ends before the context does."""
    stop_hook = getattr(node, 'stop', None)
    if callable(stop_hook):
        stop_hook()
    executor.remove_node(node)
    node.destroy_node()
