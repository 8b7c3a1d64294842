"""rosbag2's metadata.yaml and its serialised QoS profiles, written as rosbag2 writes them.

Sources followed (github.com/ros2/rosbag2, branches jazzy and humble):
- `rosbag2_storage/include/rosbag2_storage/yaml.hpp` (jazzy): the BagMetadata, TopicMetadata,
  FileInformation encoders; version 9 writes `offered_qos_profiles` as a YAML sequence, versions
  below 9 as one YAML *string* holding that sequence; `custom_data` is a map of strings
  (`~` when empty); `ros_distro` from the environment's ROS_DISTRO (sequential_writer.cpp).
- `rosbag2_storage/src/rosbag2_storage/qos.cpp` (jazzy): a QoS profile is history, depth,
  reliability, durability, deadline, lifespan, liveliness, liveliness_lease_duration,
  avoid_ros_namespace_conventions; policies are names for version 9 (rmw's
  `rmw_qos_*_policy_to_str`, 'unknown' for UNKNOWN) and the rmw enum integers below 9;
  durations are {sec, nsec}.
- `rosbag2_storage/src/rosbag2_storage/metadata_io.cpp` (humble): Humble reads
  `offered_qos_profiles` with `as<std::string>()` for version >= 4 and ignores the keys it does
  not know, so a version 8 file is read by Humble and by Jazzy/Kilted alike; a version 9 file
  (a sequence there) fails in Humble with `bad conversion`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
import json
import re
from typing import Any, Literal

import yaml

__all__ = [
    'METADATA_VERSIONS',
    'FileEntry',
    'OfferedQos',
    'TopicEntry',
    'bag_metadata',
    'dump_metadata',
    'offered_qos_list',
    'parse_qos_profiles',
    'qos_profiles_node',
    'serialize_qos_profiles',
]

METADATA_VERSIONS = (8, 9)  # 9: Jazzy and Kilted (the default); 8: read by Humble too
STORAGE_IDENTIFIER = 'mcap'
SERIALIZATION_FORMAT = 'cdr'
INFINITE_NS = 9_223_372_036_854_775_807  # RMW_DURATION_INFINITE as rclpy reports it
NOT_SET = 2**63 - 1  # std::chrono::nanoseconds::max(): rosbag2's start time before any message

# rmw's enums (rmw/types.h): integer values (versions < 9) and names (version 9,
# rmw/qos_string_conversions.c).
HISTORY = {'system_default': 0, 'keep_last': 1, 'keep_all': 2, 'unknown': 3}
RELIABILITY = {
    'system_default': 0,
    'reliable': 1,
    'best_effort': 2,
    'unknown': 3,
    'best_available': 4,
}
DURABILITY = {
    'system_default': 0,
    'transient_local': 1,
    'volatile': 2,
    'unknown': 3,
    'best_available': 4,
}
LIVELINESS = {
    'system_default': 0,
    'automatic': 1,
    'manual_by_node': 2,
    'manual_by_topic': 3,
    'unknown': 4,
    'best_available': 5,
}


@dataclass(frozen=True)
class OfferedQos:
    """A publisher's offered QoS profile (ROS-free), in rmw's terms.

    Durations are in ns; INFINITE_NS (the default) is rmw's 'infinite' (= unspecified for an
    offer). Publishers seen through the graph report history 'unknown' and depth 0, as in
    rosbag2's own bags.
    """

    history: str = 'unknown'
    depth: int = 0
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = 'automatic'
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, table in (
            ('history', HISTORY),
            ('reliability', RELIABILITY),
            ('durability', DURABILITY),
            ('liveliness', LIVELINESS),
        ):
            if getattr(self, name) not in table:
                raise ValueError(f'QoS {name} {getattr(self, name)!r} is none of {list(table)}')

    @classmethod
    def from_profile(cls, profile: Any) -> OfferedQos:
        """Convert an rclpy QoSProfile (or anything with its attributes), duck-typed.

        Policies are read by their enum names (HistoryPolicy.KEEP_LAST -> 'keep_last'),
        durations by `.nanoseconds`.
        """
        if isinstance(profile, OfferedQos):
            return profile

        def policy(value: Any) -> str:
            return str(getattr(value, 'name', value)).lower()

        def duration(value: Any) -> int:
            return int(getattr(value, 'nanoseconds', value))

        return cls(
            history=policy(profile.history),
            depth=int(profile.depth),
            reliability=policy(profile.reliability),
            durability=policy(profile.durability),
            deadline_ns=duration(profile.deadline),
            lifespan_ns=duration(profile.lifespan),
            liveliness=policy(profile.liveliness),
            liveliness_lease_duration_ns=duration(profile.liveliness_lease_duration),
            avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
        )

    @classmethod
    def from_node(cls, node: Mapping[str, Any]) -> OfferedQos:
        """Read one profile as either metadata format writes it (names, or v8 integers).

        Raises:
            ValueError: a policy or duration is missing or not one rmw knows.
        """

        def policy(name: str, table: Mapping[str, int]) -> str:
            value = node[name]
            if isinstance(value, int) and not isinstance(value, bool):
                for text, number in table.items():
                    if number == value:
                        return text
                raise ValueError(f'QoS {name} {value} is none of {list(table.values())}')
            return str(value).lower()

        def duration(name: str) -> int:
            return int(node[name]['sec']) * 1_000_000_000 + int(node[name]['nsec'])

        try:
            return cls(
                history=policy('history', HISTORY),
                depth=int(node['depth']),
                reliability=policy('reliability', RELIABILITY),
                durability=policy('durability', DURABILITY),
                deadline_ns=duration('deadline'),
                lifespan_ns=duration('lifespan'),
                liveliness=policy('liveliness', LIVELINESS),
                liveliness_lease_duration_ns=duration('liveliness_lease_duration'),
                avoid_ros_namespace_conventions=bool(node['avoid_ros_namespace_conventions']),
            )
        except (KeyError, TypeError) as err:
            raise ValueError(f'QoS profile {dict(node)!r} lacks {err}') from err

    def node(self, version: int) -> dict[str, Any]:
        """The YAML mapping of qos.cpp's `convert<rclcpp::QoS>::encode` for `version`."""

        def policy(name: str, table: Mapping[str, int]) -> str | int:
            return name if version >= 9 else table[name]

        def duration(ns: int) -> dict[str, int]:
            return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}

        return {
            'history': policy(self.history, HISTORY),
            'depth': self.depth,
            'reliability': policy(self.reliability, RELIABILITY),
            'durability': policy(self.durability, DURABILITY),
            'deadline': duration(self.deadline_ns),
            'lifespan': duration(self.lifespan_ns),
            'liveliness': policy(self.liveliness, LIVELINESS),
            'liveliness_lease_duration': duration(self.liveliness_lease_duration_ns),
            'avoid_ros_namespace_conventions': self.avoid_ros_namespace_conventions,
        }


def offered_qos_list(offered: object) -> list[OfferedQos]:
    """None, one profile or a sequence of profiles (OfferedQos or rclpy QoSProfile) as a list."""
    if offered is None:
        return []
    if isinstance(offered, OfferedQos) or hasattr(offered, 'reliability'):
        return [OfferedQos.from_profile(offered)]
    if isinstance(offered, Iterable) and not isinstance(offered, (str, bytes)):
        return [OfferedQos.from_profile(item) for item in offered]
    raise TypeError(f'offered QoS {offered!r} is no QoS profile nor a sequence of them')


def parse_qos_profiles(text: str) -> list[OfferedQos]:
    """The profiles of an `offered_qos_profiles` YAML text (channel metadata, v8 metadata).

    Raises:
        ValueError: the text is no YAML sequence of QoS profiles.
    """
    loaded = yaml.safe_load(text) if text.strip() else []
    if not isinstance(loaded, list):
        raise ValueError(f'offered_qos_profiles is no sequence: {text[:80]!r}')
    return [OfferedQos.from_node(item) for item in loaded]


def qos_profiles_node(profiles: Sequence[OfferedQos], version: int) -> list[dict[str, Any]]:
    """The sequence of QoS mappings (yaml.hpp, version 9 metadata.yaml)."""
    return [profile.node(version) for profile in profiles]


def serialize_qos_profiles(profiles: Sequence[OfferedQos], version: int) -> str:
    """`serialize_rclcpp_qos_vector`: the YAML text of the profiles (channel metadata, v8 yaml).

    yaml-cpp's `YAML::Dump` of an empty sequence is '[]'; of profiles, a block sequence.
    """
    if not profiles:
        return '[]'
    return _dump(qos_profiles_node(profiles, version)).rstrip('\n')


@dataclass
class TopicEntry:
    """One topic of metadata.yaml (TopicInformation)."""

    name: str
    msgtype: str
    offered_qos: list[OfferedQos] = field(default_factory=list)
    type_hash: str = ''
    message_count: int = 0


@dataclass
class FileEntry:
    """One storage file of metadata.yaml (FileInformation); times in ns."""

    path: str
    starting_time_ns: int = NOT_SET
    duration_ns: int = 0
    message_count: int = 0


def bag_metadata(
    *,
    version: Literal[8, 9],
    topics: Sequence[TopicEntry],
    files: Sequence[FileEntry],
    custom_data: Mapping[str, str],
    ros_distro: str,
) -> dict[str, Any]:
    """The `BagMetadata` mapping as yaml.hpp's encoder orders it (the top key not included)."""
    if version not in METADATA_VERSIONS:
        raise ValueError(f'metadata_version {version} is not one of {METADATA_VERSIONS}')
    counted = [f for f in files if f.message_count]
    start = min((f.starting_time_ns for f in counted), default=NOT_SET)
    end = max((f.starting_time_ns + f.duration_ns for f in counted), default=start)
    message_count = sum(f.message_count for f in files)
    topic_nodes = []
    for topic in topics:
        qos: Any = (
            qos_profiles_node(topic.offered_qos, version)
            if version >= 9
            else serialize_qos_profiles(topic.offered_qos, version)
        )
        topic_nodes.append(
            {
                'topic_metadata': {
                    'name': topic.name,
                    'type': topic.msgtype,
                    'serialization_format': SERIALIZATION_FORMAT,
                    'offered_qos_profiles': qos,
                    'type_description_hash': topic.type_hash,
                },
                'message_count': topic.message_count,
            }
        )
    return {
        'version': version,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': {'nanoseconds': end - start if message_count else 0},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': message_count,
        'topics_with_message_count': topic_nodes,
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': [
            {
                'path': f.path,
                'starting_time': {'nanoseconds_since_epoch': f.starting_time_ns},
                'duration': {'nanoseconds': f.duration_ns},
                'message_count': f.message_count,
            }
            for f in files
        ],
        'custom_data': dict(custom_data) or None,
        'ros_distro': ros_distro,
    }


# A small emitter for this fixed structure, in yaml-cpp's style (block mappings, sequences
# indented under their key, '~' for null, '""' for the empty string): exact and fast (PyYAML's
# Python emitter costs ~0.1 s for a metadata.yaml of a long split recording).
_PLAIN = re.compile(r'[A-Za-z_/][A-Za-z0-9_./:-]*')
_RESERVED = frozenset(('true', 'false', 'yes', 'no', 'on', 'off', 'null', 'y', 'n'))


def _scalar(value: object) -> str:
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, dict):
        return '{}'
    if isinstance(value, list):
        return '[]'
    text = str(value)
    if _PLAIN.fullmatch(text) and text.lower() not in _RESERVED:
        return text
    return json.dumps(text)  # a JSON string is a valid YAML double-quoted scalar


def _emit(node: object, indent: int, lines: list[str]) -> None:
    pad = ' ' * indent
    if isinstance(node, dict):
        for key, value in node.items():
            if isinstance(value, (dict, list)) and value:
                lines.append(f'{pad}{_scalar(key)}:')
                _emit(value, indent + 2, lines)
            else:
                lines.append(f'{pad}{_scalar(key)}: {_scalar(value)}')
    elif isinstance(node, list):
        for item in node:
            if isinstance(item, (dict, list)) and item:
                first = len(lines)
                _emit(item, indent + 2, lines)
                lines[first] = f'{pad}- {lines[first][indent + 2 :]}'
            else:
                lines.append(f'{pad}- {_scalar(item)}')
    else:
        lines.append(pad + _scalar(node))


def _dump(node: object) -> str:
    if isinstance(node, list) and not node:
        return '[]\n'
    lines: list[str] = []
    _emit(node, 0, lines)
    return '\n'.join(lines) + '\n'


def dump_metadata(metadata: Mapping[str, Any]) -> str:
    """metadata.yaml's text: `rosbag2_bagfile_information:` and the mapping under it."""
    return _dump({'rosbag2_bagfile_information': dict(metadata)})


def serialized_metadata(metadata: Mapping[str, Any]) -> str:
    """The `serialized_metadata` of the MCAP metadata record 'rosbag2' (mcap_storage.cpp)."""
    return _dump(dict(metadata))
