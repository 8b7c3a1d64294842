"""rosbag2's rules for a bag's storage files, as BagWriter follows them (no I/O, no threads).

File names and when to split (rosbag2_cpp `sequential_writer.cpp`), each channel's metadata and
the metadata records of a file (rosbag2_storage_mcap `mcap_storage.cpp`), the options a bag
accepts, and what a write failure is called.
"""

from __future__ import annotations

import errno
from pathlib import Path
from typing import Any

from hoist_rig_sim.recording.mcap_file import COMPRESSIONS, McapFileWriter
from hoist_rig_sim.recording.metadata import (
    METADATA_VERSIONS,
    TopicEntry,
    serialize_qos_profiles,
    serialized_metadata,
)

__all__ = [
    'CONTEXT_RECORD',
    'ROSBAG2_RECORD',
    'channel_metadata',
    'failure_text',
    'option_error',
    'split_due',
    'storage_file_name',
    'write_file_records',
]

CONTEXT_RECORD = 'hoist_rig_sim'  # name of the MCAP metadata record holding custom_data
ROSBAG2_RECORD = 'rosbag2'  # mcap_storage.cpp update_metadata: {'serialized_metadata': yaml}


def storage_file_name(bag: Path, number: int) -> str:
    """File `number` of the bag folder `bag`: <folder name>_<n>.mcap.

    sequential_writer.cpp format_storage_uri, plus the storage plugin's '.mcap'.
    """
    return f'{bag.name}_{number}.mcap'


def split_due(
    *,
    file_start_ns: int | None,
    timestamp_ns: int,
    file_bytes: int,
    split_size: int,
    split_duration_ns: int,
) -> bool:
    """True when a message at `timestamp_ns` (ns) starts the next file.

    sequential_writer.cpp should_split_bagfile: the file (`file_bytes` so far, its first
    message at `file_start_ns`, None while empty) reached `split_size` bytes or spans more than
    `split_duration_ns`; 0 = no such limit. A file holds at least one message.
    """
    if file_start_ns is None:
        return False
    if split_size and file_bytes >= split_size:
        return True
    return bool(split_duration_ns and timestamp_ns - file_start_ns > split_duration_ns)


def channel_metadata(entry: TopicEntry, metadata_version: int) -> dict[str, str]:
    """A channel's MCAP metadata: the publishers' offered QoS (YAML) and the type hash.

    mcap_storage.cpp create_topic: serialize_rclcpp_qos_vector(offered_qos_profiles) with the
    library's version (9 on Jazzy and Kilted); Humble's plugin stores its own (v8) text.
    """
    version = 9 if metadata_version >= 9 else metadata_version
    return {
        'offered_qos_profiles': serialize_qos_profiles(entry.offered_qos, version),
        'topic_type_hash': entry.type_hash,
    }


def write_file_records(file: McapFileWriter, metadata: dict[str, Any]) -> None:
    """The 'rosbag2' metadata record (as update_metadata) and the run's context record."""
    file.add_metadata(ROSBAG2_RECORD, {'serialized_metadata': serialized_metadata(metadata)})
    file.add_metadata(CONTEXT_RECORD, dict(metadata['custom_data'] or {}))


def option_error(
    *,
    metadata_version: int,
    compression: str,
    chunk_size: int,
    flush_interval_s: float,
    split_size: int,
    split_duration_s: float,
) -> str | None:
    """What is wrong with a bag's options (one option named), or None."""
    if metadata_version not in METADATA_VERSIONS:
        return f'metadata_version {metadata_version} is not one of {METADATA_VERSIONS}'
    if compression not in COMPRESSIONS:
        return f'compression {compression!r} is not one of {COMPRESSIONS}'
    for name, value in (('chunk_size', chunk_size), ('flush_interval_s', flush_interval_s)):
        if not value > 0:
            return f'{name} must be positive, not {value}'
    for name, value in (('split_size', split_size), ('split_duration_s', split_duration_s)):
        if not value >= 0:
            return f'{name} must be 0 (no split) or positive, not {value}'
    return None


def failure_text(bag: Path, error: BaseException | None, written_bytes: int) -> str:
    """What a write failure of the bag's I/O did, and how to recover what was written."""
    cause = (
        'the disk is full'
        if isinstance(error, OSError) and error.errno in (errno.ENOSPC, errno.EDQUOT)
        else f'write failed: {error}'
    )
    return (
        f'bag {bag}: {cause} after {written_bytes} bytes; the messages written '
        f'so far are recoverable: repair_bag {bag} --out DIR'
    )
