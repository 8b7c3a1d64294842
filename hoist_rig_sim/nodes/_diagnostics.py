"""diagnostic_msgs helpers: every node reports its health on /diagnostics at 1 Hz."""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.publisher import Publisher

from hoist_rig_sim import topics

DIAGNOSTICS_TOPIC = topics.DIAGNOSTICS
DIAGNOSTICS_PERIOD_S = 1.0
HARDWARE_ID = 'hoist_rig'
OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def create_diagnostics_publisher(node: Node) -> Publisher:
    """The /diagnostics publisher, with the default reliable QoS of diagnostic_updater."""
    return node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)


def diagnostic_status(
    node: Node, level: bytes, message: str, values: Mapping[str, object]
) -> DiagnosticStatus:
    """One status named by the node's full name ('/lab1/rig_simulator'), `values` as strings."""
    return DiagnosticStatus(
        level=level,
        name=node.get_fully_qualified_name(),
        message=message,
        hardware_id=HARDWARE_ID,
        values=[KeyValue(key=key, value=_format(value)) for key, value in values.items()],
    )


def publish_status(node: Node, publisher: Publisher, status: DiagnosticStatus) -> None:
    """Publish one status stamped with the node's clock."""
    array = DiagnosticArray(status=[status])
    array.header.stamp = node.get_clock().now().to_msg()
    publisher.publish(array)


def _format(value: object) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)
