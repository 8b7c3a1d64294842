"""A command line's ROS part, read as rcl reads it, with one-line errors (nodes and `demo`).

`own_arguments` gives a program's own options to argparse and leaves `--ros-args ...` to rclpy;
malformed ROS arguments and arguments that are not UTF-8 end the process with one line, exit 2.
`rcl_message` is an rcl error's text without rcl's source locations.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import re

from rclpy.utilities import remove_ros_args

from hoist_rig_sim.files import shown
from hoist_rig_sim.rclpy_internals import ROS_ARGUMENT_ERRORS, RCLError
from hoist_rig_sim.usage import EXIT_USAGE

__all__ = ['RCL_ERRORS', 'ROS_ARGUMENT_ERRORS', 'is_utf8', 'own_arguments', 'rcl_message']

# rcl's errors end in ', at /path/file.c:123' (once per layer): not for the user.
_RCL_LOCATION = re.compile(r',? at [^,]*?:\d+')
RCL_ERRORS: tuple[type[BaseException], ...] = (RCLError,)


def rcl_message(error: BaseException) -> str:
    """The text of an rcl error on one line, without rcl's source locations."""
    text = ' '.join(_RCL_LOCATION.sub('', str(error)).split())
    text = text.removeprefix('Failed to parse ROS arguments: ')
    if type(error).__name__ == 'UnknownROSArgsError':
        text = f'unknown ROS arguments {text}'
    return text


def own_arguments(parser: argparse.ArgumentParser, args: Sequence[str]) -> list[str]:
    """The arguments after the program name that are not ROS arguments, for `parser`.

    Malformed ROS arguments (a params file that is missing or not valid YAML, a bad remap
    rule, ...) end the process here with one line `ERROR: invalid ROS arguments: ...`, exit 2;
    so does an argument that is not UTF-8 (a path of other bytes), which rcl cannot take.
    """
    for argument in args:
        if not is_utf8(argument):  # rcl takes UTF-8 only: a path of other bytes cannot pass
            parser.exit(
                EXIT_USAGE,
                f'ERROR: {shown(argument)}: not UTF-8 text (ROS takes UTF-8 arguments only)\n',
            )
    try:
        return remove_ros_args(list(args))[1:]
    except ROS_ARGUMENT_ERRORS as error:
        parser.exit(EXIT_USAGE, f'ERROR: invalid ROS arguments: {rcl_message(error)}\n')


def is_utf8(text: str) -> bool:
    """True when `text` can be encoded as UTF-8 (rcl takes nothing else)."""
    try:
        text.encode('utf-8')
    except UnicodeEncodeError:  # bytes that are not UTF-8, decoded by Python as surrogates
        return False
    return True
