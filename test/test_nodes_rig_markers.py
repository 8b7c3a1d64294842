"""rig_simulator draws the rope on /hoist/rope/markers: through the displacement it reports."""

from __future__ import annotations

from typing import Any

import pytest
from ros_support import GraphProbe, NodeProcess

from hoist_rig_sim import topics
from hoist_rig_sim.model import RigParameters

EXAGGERATION = 50.0
MARKERS = '/' + topics.ROPE_MARKERS.lstrip('/')  # at the root namespace


def stamp_s(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_the_line_strip_passes_through_the_sensor_displacement_times_the_exaggeration(
    ros_env: dict[str, str],
) -> None:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray
    from visualization_msgs.msg import Marker, MarkerArray

    arguments = ['--ros-args', '-p', 'initial_amplitude:=0.005', '-p', 'thread_priority:=0']
    arguments += ['-p', f'markers.exaggeration:={EXAGGERATION}']
    states: list[Any] = []
    arrays: list[Any] = []
    with NodeProcess('rig_simulator', arguments, ros_env), GraphProbe() as probe:
        probe.node.create_subscription(Float64MultiArray, topics.ROPE_STATE, states.append, 500)
        probe.node.create_subscription(MarkerArray, MARKERS, arrays.append, 100)
        assert probe.spin_until(lambda: len(arrays) >= 20, 30.0), 'no rope markers'
        [offer] = probe.node.get_publishers_info_by_topic(MARKERS)
        probe.spin_until(lambda: False, 0.2)
    assert offer.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert offer.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    labels = states[0].layout.dim[0].label.split(',')
    by_stamp = {round(s.data[labels.index('stamp')], 6): s.data for s in states}
    sensor_distance = RigParameters().sensor.distance_above_car
    checked = 0
    for array in arrays:
        rope, car, sensor, exciter = array.markers
        assert [m.type for m in array.markers] == [
            Marker.LINE_STRIP,
            Marker.CUBE,
            Marker.SPHERE,
            Marker.CUBE,
        ]
        assert {m.header.frame_id for m in array.markers} == {'hoist_rig'}
        state = by_stamp.get(round(stamp_s(rope.header.stamp), 6))
        if state is None:
            continue
        length, y_sensor = state[labels.index('l')], state[labels.index('y_sensor')]
        assert abs(y_sensor) > 1e-5, 'the rope vibrates'
        at_sensor = [p for p in rope.points if p.z == pytest.approx(-(length - sensor_distance))]
        assert len(at_sensor) == 1, 'a vertex of the strip lies at the sensor'
        assert at_sensor[0].y == pytest.approx(EXAGGERATION * y_sensor, rel=1e-9, abs=1e-12)
        assert sensor.pose.position.y == pytest.approx(EXAGGERATION * y_sensor, rel=1e-12)
        assert rope.points[0].z == 0.0 and rope.points[-1].z == pytest.approx(-length)
        assert rope.points[-1].y == pytest.approx(0.0, abs=1e-9), 'fixed at the car'
        assert car.pose.position.z < -length
        assert exciter.pose.position.y == pytest.approx(
            EXAGGERATION * state[labels.index('e')], abs=1e-12
        )
        checked += 1
    assert checked >= 5, f'only {checked} of {len(arrays)} marker arrays matched a rope state'


def test_the_serialized_template_renders_what_build_markers_builds() -> None:
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray

    from hoist_rig_sim.nodes._rope_markers import MarkersTemplate, build_markers
    from hoist_rig_sim.rig.rope_view import RopeView

    template = MarkersTemplate('lab_frame')
    for stamp_ns, exaggeration, q in [
        (1_700_000_000_123_456_789, 77.0, (1e-3, 2e-4, -1e-5, 1e-6)),
        (42_000_000, 1.0, (-3e-3, 0.0, 5e-4, 0.0)),
    ]:
        view = RopeView(stamp_ns, 2.3, 1e-4, q, 0.5, 1.234e-3)
        data = template.render(view, exaggeration=exaggeration)
        rendered = deserialize_message(data, MarkerArray)
        built = build_markers(view, exaggeration=exaggeration, frame_id='lab_frame')
        for got, want in zip(rendered.markers, built.markers, strict=True):
            assert got.header == want.header and got.pose == want.pose
            assert got.points == want.points and got.scale == want.scale
            assert (got.type, got.id, got.ns) == (want.type, want.id, want.ns)


def test_markers_are_drawn_for_each_viewer_that_comes_also_after_one_left(
    ros_env: dict[str, str],
) -> None:
    """The markers' timer runs only while a viewer is matched, and starts again for a new one."""
    from visualization_msgs.msg import MarkerArray

    arguments = ['--ros-args', '-p', 'thread_priority:=0', '-p', 'markers.rate:=20.0']
    with NodeProcess('rig_simulator', arguments, ros_env), GraphProbe() as probe:
        for viewer in ('first', 'second'):
            arrays: list[Any] = []
            subscription = probe.node.create_subscription(MarkerArray, MARKERS, arrays.append, 10)
            drawn = probe.spin_until(lambda arrays=arrays: len(arrays) >= 10, 30.0)
            assert drawn, f'{viewer} viewer: {len(arrays)} marker arrays'
            stamps = [stamp_s(array.markers[0].header.stamp) for array in arrays]
            assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps), 'new ones each'
            probe.node.destroy_subscription(subscription)
            publisher_side = probe.node.get_subscriptions_info_by_topic(MARKERS)
            assert not [s for s in publisher_side if s.node_name == probe.node.get_name()]
            probe.spin_until(lambda: False, 1.0)  # the rig sees the viewer go
