"""hoist/rope/markers: the rope as visualization_msgs/MarkerArray for RViz2 and Foxglove.

Built on the executor thread by a timer at `markers.rate` from the latest rope snapshot that
the stepping thread left in `RosOutputs.rope_view` (a tuple assignment there, nothing more), so
the real-time path pays nothing for it. Published reliable and transient local, depth 1, only
when the snapshot is new and a viewer is matched: a viewer that starts later still gets the
latest picture. The array is serialized once (`MarkersTemplate`); per publish only its stamps
and coordinates are written in place (tens of microseconds instead of about 1 ms for building
and serializing 65 Points in Python). Geometry and frame: rig/rope_view.py.
"""

from __future__ import annotations

from collections.abc import Callable
import struct

from geometry_msgs.msg import Point
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, QoSPublisherMatchedInfo
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from hoist_rig_sim import topics
from hoist_rig_sim.rig.rope_view import ROPE_POINTS, RopeView, rope_points

__all__ = ['MARKERS_QOS', 'MarkersTemplate', 'RopeMarkers', 'build_markers']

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


def _marker(kind: int, number: int, frame_id: str, stamp: tuple[int, int]) -> Marker:
    marker = Marker(type=kind, id=number, ns=NAMESPACE, action=Marker.ADD)
    marker.header.frame_id = frame_id
    marker.header.stamp.sec, marker.header.stamp.nanosec = stamp
    marker.pose.orientation.w = 1.0
    return marker


def build_markers(view: RopeView, *, exaggeration: float, frame_id: str) -> MarkerArray:
    """The rope (line strip, y exaggerated), the car, the sensor point and the exciter."""
    stamp = divmod(view.stamp_ns, 1_000_000_000)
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


class MarkersTemplate:
    """`build_markers` as CDR bytes: serialized once, stamps and coordinates written in place.

    The offsets are found by serializing sentinel values (as nodes/_serialized.py does); the
    strip's points are one run of (x, y, z) doubles, as CDR lays out a sequence of Point.
    """

    _SEC, _NANOSEC = 0x5A3C_1F20, 0x25C3_E1F0  # + marker index
    _DOUBLES = ('car_z', 'sensor_y', 'sensor_z', 'exciter_y', 'first_x')

    def __init__(self, frame_id: str) -> None:
        """Lay out the array for `frame_id`; ValueError if the buffer is not as expected."""
        still = RopeView(0, 1.0, 0.0, (0.0,), 0.5, 0.0)
        message = build_markers(still, exaggeration=1.0, frame_id=frame_id)
        rope, car, sensor, exciter = message.markers
        for index, marker in enumerate(message.markers):
            marker.header.stamp.sec = self._SEC + index
            marker.header.stamp.nanosec = self._NANOSEC + index
        sentinels = {
            name: -1.234_567_890_123e-77 * (k + 1) for k, name in enumerate(self._DOUBLES)
        }
        car.pose.position.z = sentinels['car_z']
        sensor.pose.position.y = sentinels['sensor_y']
        sensor.pose.position.z = sentinels['sensor_z']
        exciter.pose.position.y = sentinels['exciter_y']
        rope.points[0].x = sentinels['first_x']
        self._buffer = bytearray(serialize_message(message))
        if bytes(self._buffer[:2]) != b'\x00\x01':
            raise ValueError(f'not little-endian CDR: {bytes(self._buffer[:4])!r}')
        self._stamps = [
            self._find(struct.pack('<iI', self._SEC + k, self._NANOSEC + k)) for k in range(4)
        ]
        self._doubles = {name: self._find(struct.pack('<d', v)) for name, v in sentinels.items()}
        self._points = len(rope.points)
        end = self._doubles['first_x'] + 24 * self._points
        if self._points != ROPE_POINTS + 1 or end > len(self._buffer):
            raise ValueError('the line strip is not where it should be')

    def _find(self, packed: bytes) -> int:
        offset = self._buffer.find(packed)
        if offset < 0 or self._buffer.find(packed, offset + 1) >= 0:
            raise ValueError('a field of the markers cannot be located uniquely')
        return offset

    def render(self, view: RopeView, *, exaggeration: float) -> bytes:
        """The serialized MarkerArray of `view` (what build_markers would serialize to)."""
        buffer = self._buffer
        stamp = divmod(view.stamp_ns, 1_000_000_000)
        for offset in self._stamps:
            struct.pack_into('<iI', buffer, offset, *stamp)
        x, y = rope_points(view)
        points = np.zeros((self._points, 3), dtype='<f8')
        points[:, 1] = exaggeration * y
        points[:, 2] = -x
        start = self._doubles['first_x']
        buffer[start : start + points.nbytes] = points.tobytes()
        at = self._doubles
        pack = struct.pack_into
        pack('<d', buffer, at['car_z'], -view.length - CAR_SIZE_M[2] / 2.0)
        pack('<d', buffer, at['sensor_y'], exaggeration * view.sensor_displacement)
        pack('<d', buffer, at['sensor_z'], -view.sensor_position)
        pack('<d', buffer, at['exciter_y'], exaggeration * view.excitation)
        return bytes(buffer)


class RopeMarkers:
    """The markers' publisher and timer on a node (created only when they are on)."""

    def __init__(
        self, node: Node, latest: Callable[[], RopeView | None], *, rate_hz: float
    ) -> None:
        """Publish on hoist/rope/markers at `rate_hz` (steady clock) what `latest()` gives."""
        self._node = node
        self._latest = latest
        self._published_ns: int | None = None
        self._template: MarkersTemplate | None = None
        self.publisher = node.create_publisher(
            MarkerArray,
            topics.relative(topics.ROPE_MARKERS),
            MARKERS_QOS,
            event_callbacks=PublisherEventCallbacks(matched=self._on_matched),
        )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # The timer runs only while a viewer is matched: each tick wakes the executor, whose
        # wait-set rebuild cost ~2 % of a core at 30 Hz with no viewer at all (bench/README.md).
        self._timer = node.create_timer(1.0 / rate_hz, self._on_timer, clock=steady)
        if not self.wanted():
            self._timer.cancel()

    def _on_matched(self, status: QoSPublisherMatchedInfo) -> None:
        """A viewer came or went: the timer runs while at least one is matched."""
        if status.current_count > 0:
            if self._timer.is_canceled():
                self._timer.reset()
        elif not self._timer.is_canceled():
            self._timer.cancel()

    def wanted(self) -> bool:
        """A viewer is matched (the stepping thread then keeps rope snapshots for it)."""
        return self.publisher.get_subscription_count() > 0

    def _on_timer(self) -> None:
        view = self._latest()
        if view is None or view.stamp_ns == self._published_ns or not self.wanted():
            return  # nothing new, or no viewer (a rope-state reader alone keeps views coming)
        self._published_ns = view.stamp_ns
        value = self._node.get_parameter
        exaggeration = float(value('markers.exaggeration').value)
        if self._template is None:
            self._template = MarkersTemplate(str(value('markers.frame_id').value))
        self.publisher.publish(self._template.render(view, exaggeration=exaggeration))
