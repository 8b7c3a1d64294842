"""The recorder's parameters and its reader QoS (ROS): what the mcap_recorder node declares."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hoist_rig_sim import topics
from hoist_rig_sim.nodes._params import ParameterSpec

__all__ = ['DESCRIPTION', 'PARAMETERS', 'QUEUE_DEPTH', 'RIG_TOPICS', 'requested_qos']

# Relative names: the rig's topics in the recorder's namespace (`-r __ns:=/lab1`), and the global
# /diagnostics and /clock.
RIG_TOPICS = [topics.relative(topic) for topic in topics.RIG_TOPICS]
# Keep-last depth of each reader: 1.5 s of a 20 kHz stream (30 s of the 1 kHz IMU) between two
# takes. Fast DDS caps a reader's history at its resource limit max_samples (5000 by default,
# 100000 in config/dds_local_only.xml, the profile env.sh selects).
QUEUE_DEPTH = 30000

PARAMETERS = (
    ParameterSpec(
        'bag_path',
        '',
        'folder of the new bag; empty = bags/rig_YYYYmmdd-HHMMSS under the working directory',
        read_only=True,
    ),
    ParameterSpec(
        'topics',
        RIG_TOPICS,
        "topics to record (string array); relative names are in the recorder's namespace",
        read_only=True,
    ),
    ParameterSpec(
        'metadata_version',
        9,
        'rosbag2 metadata version: 9 (Jazzy, Kilted) or 8 (read by Humble too)',
        minimum=8,
        maximum=9,
        read_only=True,
    ),
    ParameterSpec(
        'compression',
        'zstd',
        'MCAP chunk compression',
        choices=('zstd', 'lz4', 'none'),
        read_only=True,
    ),
    ParameterSpec(
        'split.max_size',
        0,
        'start the next storage file at this size [bytes]; 0 = never',
        minimum=0,
        maximum=2**62,
        read_only=True,
    ),
    ParameterSpec(
        'split.max_duration',
        0.0,
        'start the next storage file when one spans this long [s]; 0 = never',
        minimum=0.0,
        maximum=1e9,
        read_only=True,
    ),
    ParameterSpec(
        'imu.rate',
        0.0,
        'IMU sample rate whose stamp spacing (exactly 1/rate) is checked [Hz]; 0 = from the '
        'stamps',
        minimum=0.0,
        maximum=1e6,
        read_only=True,
    ),
    ParameterSpec(
        'queue_depth',
        QUEUE_DEPTH,
        'keep-last depth of each subscription: the messages a topic may queue while the take '
        'loop is held up; Fast DDS holds at most its max_samples (5000 by default, 100000 '
        'with the package profile) [messages]',
        minimum=100,
        maximum=10_000_000,
        read_only=True,
    ),
    ParameterSpec(
        'thread_priority',
        0,
        'SCHED_FIFO priority of the take thread (1-99), so that busy neighbours cannot hold it '
        'up; 0 = normal scheduling; refused rights fall back to normal with a warning',
        minimum=0,
        maximum=99,
        read_only=True,
    ),
    ParameterSpec(
        'fail_on_loss',
        False,
        'exit with code 1 when any message was lost (the bag is written either way)',
        read_only=True,
    ),
    ParameterSpec(
        'scenario',
        '',
        "what the run is, stored in the bag's custom_data as `scenario`",
        read_only=True,
    ),
)
DESCRIPTION = (
    'Records the rig topics into a new rosbag2 bag with MCAP storage; stop it with Ctrl-C\n'
    '(SIGINT) to finish the bag. It refuses to overwrite an existing bag. Lost messages are\n'
    'counted per topic, reported and summarised; a bag cut off by a crash is recovered with\n'
    'repair_bag.'
)


def requested_qos(publishers: Sequence[Any], depth: int = QUEUE_DEPTH) -> QoSProfile:
    """What rosbag2 requests (qos.cpp `adapt_request_to_offers`), with a deep reader queue.

    Reliable only when every publisher offers reliable, transient local only when every one
    does; keep last `depth`.
    """
    offers = [info.qos_profile for info in publishers]
    reliable = bool(offers) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    transient = bool(offers) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )
