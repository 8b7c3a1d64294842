"""Command line and lifecycle shared by every node executable.

The shutdown idiom (try spin / except KeyboardInterrupt, ExternalShutdownException / finally
destroy and try_shutdown) works the same on Jazzy and Kilted.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from hoist_rig_sim.model.errors import HoistRigSimError


def parse_node_arguments(
    argv: Sequence[str] | None, *, description: str, epilog: str
) -> tuple[argparse.Namespace, list[str]]:
    """Parse the node's own options; ROS arguments after `--ros-args` are left to rclpy.

    Returns:
        The parsed options and the full argument list for `rclpy.init`.
    """
    args = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog=args[0].rsplit('/', 1)[-1] if args else None,
        description=description,
        epilog=epilog + '\n\nROS arguments: --ros-args [-p NAME:=VALUE] [--params-file FILE] '
        '[-r FROM:=TO] ...',
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    options = parser.parse_args(remove_ros_args(args)[1:])
    return options, args


def spin_node(node_factory: Callable[[], Node], ros_args: list[str]) -> int:
    """Initialise rclpy, spin the node until SIGINT or shutdown, tear down cleanly.

    Returns:
        The process exit code: 0 on a clean stop, 1 when the node refused its parameters.
    """
    rclpy.init(args=ros_args)
    node = None
    executor = SingleThreadedExecutor()
    code = 0
    try:
        node = node_factory()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (HoistRigSimError, ParameterException) as error:  # bad parameters at start-up
        print(f'ERROR: {error}', file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return code
