"""The parameters of `mcap_recorder`: what it records, how, and into which bag."""

from __future__ import annotations

from hoist_rig_sim import topics
from hoist_rig_sim.model.schema import ParameterSchema

__all__ = ['QUEUE_DEPTH', 'RIG_TOPICS', 'TABLE']

# Relative names: the rig's topics in the recorder's namespace (`-r __ns:=/lab1`), and the global
# /diagnostics and /clock.
RIG_TOPICS = [topics.relative(topic) for topic in topics.RIG_TOPICS]
# Keep-last depth of each reader: 1.5 s of a 20 kHz stream (30 s of the 1 kHz IMU) between two
# takes. Fast DDS caps a reader's history at its resource limit max_samples (5000 by default,
# 100000 in config/dds_local_only.xml, the profile env.sh selects).
QUEUE_DEPTH = 30000

TABLE: tuple[ParameterSchema, ...] = (
    ParameterSchema(
        'bag_path',
        '',
        'folder of the new bag; empty = bags/rig_YYYYmmdd-HHMMSS under the working directory',
        read_only=True,
    ),
    ParameterSchema(
        'topics',
        RIG_TOPICS,
        "topics to record (string array); relative names are in the recorder's namespace",
        read_only=True,
    ),
    ParameterSchema(
        'metadata_version',
        9,
        'rosbag2 metadata version: 9 (Jazzy, Kilted) or 8 (read by Humble too)',
        minimum=8,
        maximum=9,
        read_only=True,
    ),
    ParameterSchema(
        'compression',
        'zstd',
        'MCAP chunk compression',
        choices=('zstd', 'lz4', 'none'),
        read_only=True,
    ),
    ParameterSchema(
        'split.max_size',
        0,
        'start the next storage file at this size [bytes]; 0 = never',
        minimum=0,
        maximum=2**62,
        read_only=True,
    ),
    ParameterSchema(
        'split.max_duration',
        0.0,
        'start the next storage file when one spans this long [s]; 0 = never',
        minimum=0.0,
        maximum=1e9,
        read_only=True,
    ),
    ParameterSchema(
        'imu.rate',
        0.0,
        'IMU sample rate whose stamp spacing (exactly 1/rate) is checked [Hz]; 0 = from the '
        'stamps',
        minimum=0.0,
        maximum=1e6,
        read_only=True,
    ),
    ParameterSchema(
        'queue_depth',
        QUEUE_DEPTH,
        'keep-last depth of each subscription: the messages a topic may queue while the take '
        'loop is held up; Fast DDS holds at most its max_samples (5000 by default, 100000 '
        'with the package profile) [messages]',
        minimum=100,
        maximum=10_000_000,
        read_only=True,
    ),
    ParameterSchema(
        'thread_priority',
        0,
        'SCHED_FIFO priority of the take thread (1-99), so that busy neighbours cannot hold it '
        'up; 0 = normal scheduling; refused rights fall back to normal with a warning',
        minimum=0,
        maximum=99,
        read_only=True,
    ),
    ParameterSchema(
        'fail_on_loss',
        False,
        'exit with code 1 when any message was lost (the bag is written either way)',
        read_only=True,
    ),
    ParameterSchema(
        'scenario',
        '',
        "what the run is, stored in the bag's custom_data as `scenario`",
        read_only=True,
    ),
)
