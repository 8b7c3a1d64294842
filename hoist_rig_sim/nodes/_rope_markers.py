"""hoist/rope/markers: the rope as visualization_msgs/MarkerArray for RViz2 and Foxglove.

Built on the executor thread by a timer at `markers.rate` from the latest rope snapshot that
the stepping thread left in `RosOutputs.rope_view` (a tuple assignment there, nothing more), so
the real-time path pays nothing for it. Published reliable and transient local, depth 1, only
when the snapshot is new: a viewer that starts later still gets the latest picture. Geometry
and frame: rig/rope_view.py.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import Point
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from hoist_rig_sim import topics
from hoist_rig_sim.rig.rope_view import RopeView, rope_points

__all__ = ['MARKERS_QOS', 'RopeMarkers']

MARKERS_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
NAMESPACE = 'hoist_rig'  # Marker.ns of every marker
ROPE, CAR, SENSOR, EXCITER = range(4)  # Marker.id
ROPE_WIDTH_M = 0.01  # drawn width of the line strip
CAR_SIZE_M = (0.3, 0.3, 0.2)
SENSOR_SIZE_M = 0.04
EXCITER_SIZE_M = (0.08, 0.08, 0.04)


def _color(r: float, g: float, b: float) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=1.0)


def _marker(kind: int, number: int, frame_id: str, stamp: Any) -> Marker:
    marker = Marker(type=kind, id=number, ns=NAMESPACE, action=Marker.ADD)
    marker.header.frame_id = frame_id
    marker.header.stamp = stamp
    marker.pose.orientation.w = 1.0
    return marker


def build_markers(view: RopeView, *, exaggeration: float, frame_id: str) -> MarkerArray:
    """The rope (line strip, y exaggerated), the car, the sensor point and the exciter."""
    sec, nanosec = divmod(view.stamp_ns, 1_000_000_000)
    stamp = Marker().header.stamp
    stamp.sec, stamp.nanosec = sec, nanosec
    x, y = rope_points(view)
    rope = _marker(Marker.LINE_STRIP, ROPE, frame_id, stamp)
    rope.scale.x = ROPE_WIDTH_M
    rope.color = _color(0.8, 0.8, 0.8)
    rope.points = [
        Point(x=0.0, y=exaggeration * yi, z=-xi)
        for xi, yi in zip(x.tolist(), y.tolist(), strict=True)
    ]
    car = _marker(Marker.CUBE, CAR, frame_id, stamp)
    car.pose.position.z = -view.length - CAR_SIZE_M[2] / 2.0
    car.scale.x, car.scale.y, car.scale.z = CAR_SIZE_M
    car.color = _color(0.2, 0.4, 0.9)
    sensor = _marker(Marker.SPHERE, SENSOR, frame_id, stamp)
    sensor.pose.position.y = exaggeration * view.sensor_displacement
    sensor.pose.position.z = -view.sensor_position
    sensor.scale.x = sensor.scale.y = sensor.scale.z = SENSOR_SIZE_M
    sensor.color = _color(0.9, 0.2, 0.2)
    exciter = _marker(Marker.CUBE, EXCITER, frame_id, stamp)
    exciter.pose.position.y = exaggeration * view.excitation
    exciter.pose.position.z = EXCITER_SIZE_M[2] / 2.0
    exciter.scale.x, exciter.scale.y, exciter.scale.z = EXCITER_SIZE_M
    exciter.color = _color(0.9, 0.7, 0.1)
    return MarkerArray(markers=[rope, car, sensor, exciter])


class RopeMarkers:
    """The markers' publisher and timer on a node (created only when they are on)."""

    def __init__(
        self, node: Node, latest: Callable[[], RopeView | None], *, rate_hz: float
    ) -> None:
        """Publish on hoist/rope/markers at `rate_hz` (steady clock) what `latest()` gives."""
        self._node = node
        self._latest = latest
        self._published_ns: int | None = None
        self.publisher = node.create_publisher(MarkerArray, topics.ROPE_MARKERS, MARKERS_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(1.0 / rate_hz, self._on_timer, clock=steady)

    def wanted(self) -> bool:
        """A viewer is matched (the stepping thread then keeps rope snapshots for it)."""
        return self.publisher.get_subscription_count() > 0

    def _on_timer(self) -> None:
        view = self._latest()
        if view is None or view.stamp_ns == self._published_ns or not self.wanted():
            return  # nothing new, or no viewer (a rope-state reader alone keeps views coming)
        self._published_ns = view.stamp_ns
        value = self._node.get_parameter
        self.publisher.publish(
            build_markers(
                view,
                exaggeration=float(value('markers.exaggeration').value),
                frame_id=str(value('markers.frame_id').value),
            )
        )
