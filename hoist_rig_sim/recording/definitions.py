"""Message definitions and RIHS01 type hashes of ROS 2 message types, read from the installation.

rosbag2 stores each topic's schema as the full text of its `.msg` file followed by the texts of
every type it depends on, each after a delimiter line (rosbag2_cpp
`src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp`, `get_full_text`), and
each channel's `topic_type_hash` as the publisher's RIHS01 hash. Both come from the share
directories of the installed message packages (`share/<pkg>/msg/<Type>.msg` and the type
description `<Type>.json` that rosidl generates beside it), found on AMENT_PREFIX_PATH and in the
Python prefix (where the ROS 2 wheels install them). No ROS import: a bag can be written, and
tested, without a ROS graph. rosbags' type store is the fallback for a type that is not installed.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
import json
import os
from pathlib import Path
import re
import sys

from rosbags.typesys import Stores, get_typestore

from hoist_rig_sim.errors import HoistRigSimError

__all__ = ['DefinitionError', 'MessageDefinition', 'message_definition', 'type_hash']

SCHEMA_ENCODING = 'ros2msg'
DELIMITER = '=' * 80 + '\n'
# The regular expressions of rosbag2's local_message_definition_source.cpp, verbatim.
PACKAGE_TYPENAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$')
MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
PRIMITIVE_TYPES = frozenset(
    ['bool', 'byte', 'char', 'float32', 'float64', 'string']
    + [f'{kind}{bits}' for kind in ('int', 'uint') for bits in (8, 16, 32, 64)]
)
MAX_DEPTH = 50  # ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH


class DefinitionError(HoistRigSimError, LookupError):
    """A message type is neither installed nor known to rosbags; the message names it."""


@dataclass(frozen=True)
class MessageDefinition:
    """The schema rosbag2 writes for one message type.

    Attributes:
        msgtype: 'pkg/msg/Type'.
        encoding: MCAP schema encoding, 'ros2msg'.
        text: the full text: the type's .msg file, then each dependency after a delimiter.
        type_hash: RIHS01 hash of the type ('RIHS01_<64 hex digits>').
    """

    msgtype: str
    encoding: str
    text: str
    type_hash: str


def _prefixes() -> list[Path]:
    """Install prefixes to search: AMENT_PREFIX_PATH, then the Python prefixes (venv wheels)."""
    found = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in (sys.prefix, sys.base_prefix):
        if Path(prefix) not in found:
            found.append(Path(prefix))
    return found


def _interface_file(package: str, name: str, suffix: str) -> Path | None:
    for prefix in _prefixes():
        candidate = prefix / 'share' / package / 'msg' / f'{name}{suffix}'
        if candidate.is_file():
            return candidate
    return None


def _split(msgtype: str) -> tuple[str, str]:
    match = PACKAGE_TYPENAME.match(msgtype)
    if match is None:
        raise DefinitionError(f'message type {msgtype!r} is not of the form pkg/msg/Type')
    return match.group(1), match.group(2)


def _dependencies(text: str, package: str) -> list[str]:
    """Field types of a .msg text that are messages, as rosbag2 finds them (sorted, unique)."""
    found = set()
    for match in MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVE_TYPES:
            continue
        found.add(name if '/' in name else f'{package}/{name}')
    return sorted(found)


def _installed_full_text(msgtype: str) -> str | None:
    """rosbag2's `get_full_text` for a .msg type, or None where a file is missing."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str | None:
        if depth <= 0:
            raise DefinitionError(f'definition of {msgtype} nests deeper than {MAX_DEPTH}')
        package, base = _split(name)
        path = _interface_file(package, base, '.msg')
        if path is None:
            return None
        text = path.read_text(encoding='utf-8')
        result = text
        for dependency in _dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                nested = append(dependency, depth - 1)
                if nested is None:
                    return None
                result += '\n' + DELIMITER + f'MSG: {dependency}\n' + nested
        return result

    return append(msgtype, MAX_DEPTH)


def _installed_type_hash(msgtype: str) -> str | None:
    package, base = _split(msgtype)
    path = _interface_file(package, base, '.json')
    if path is None:
        return None
    description = json.loads(path.read_text(encoding='utf-8'))
    canonical = f'{package}/msg/{base}'
    for entry in description.get('type_hashes', []):
        if entry.get('type_name') == canonical:
            return str(entry['hash_string'])
    return None


def _typestore_type(msgtype: str) -> str:
    package, base = _split(msgtype)
    return f'{package}/msg/{base}'


@cache
def message_definition(msgtype: str) -> MessageDefinition:
    """The schema and type hash of `msgtype` ('sensor_msgs/msg/Imu').

    Raises:
        DefinitionError: the type is not installed and not a standard type known to rosbags.
    """
    text = _installed_full_text(msgtype)
    hash_string = _installed_type_hash(msgtype)
    if text is None or hash_string is None:
        store = get_typestore(Stores.ROS2_JAZZY)
        name = _typestore_type(msgtype)
        if name not in store.types:
            raise DefinitionError(
                f'message type {msgtype} is not installed (no share/<pkg>/msg/<Type>.msg on '
                'AMENT_PREFIX_PATH) and not a standard ROS 2 type'
            )
        if text is None:
            text, _ = store.generate_msgdef(name, ros_version=2)
        if hash_string is None:
            hash_string = store.hash_rihs01(name)
    return MessageDefinition(msgtype, SCHEMA_ENCODING, text, hash_string)


def type_hash(msgtype: str) -> str:
    """RIHS01 hash of `msgtype` as the installed type description gives it."""
    return message_definition(msgtype).type_hash
