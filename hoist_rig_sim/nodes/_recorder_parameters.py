"""The recorder's parameters and its reader QoS (ROS): what the mcap_recorder node declares."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hoist_rig_sim.node_parameters import mcap_recorder as table
from hoist_rig_sim.nodes._params import ParameterSpec, specs_of

__all__ = ['DESCRIPTION', 'PARAMETERS', 'QUEUE_DEPTH', 'RIG_TOPICS', 'requested_qos']

RIG_TOPICS = table.RIG_TOPICS
QUEUE_DEPTH = table.QUEUE_DEPTH
PARAMETERS: tuple[ParameterSpec, ...] = specs_of(table.TABLE)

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
