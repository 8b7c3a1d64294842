"""SerializedTemplate writes the changing fields into a message serialized once."""

from __future__ import annotations

from hoist_rig_sim.nodes._serialized import SerializedTemplate, zero_padding


def test_rendered_bytes_deserialize_to_the_message_built_field_by_field() -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu

    template = Imu()
    template.header.frame_id = 'rope_sensor'
    template.orientation_covariance[0] = -1.0
    template.linear_acceleration_covariance[0] = 6.0e-5
    fields = (
        ('header.stamp.sec', 'i'),
        ('header.stamp.nanosec', 'I'),
        ('linear_acceleration.x', 'd'),
        ('linear_acceleration.y', 'd'),
        ('linear_acceleration.z', 'd'),
    )
    serialized = SerializedTemplate(template, fields)
    for values in ((1_700_000_000, 999_999_999, -9.81, 0.25, -1e-300), (0, 0, 0.0, 0.0, 0.0)):
        expected = Imu()
        expected.header.frame_id = 'rope_sensor'
        expected.orientation_covariance[0] = -1.0
        expected.linear_acceleration_covariance[0] = 6.0e-5
        expected.header.stamp.sec, expected.header.stamp.nanosec = values[:2]
        acceleration = expected.linear_acceleration
        acceleration.x, acceleration.y, acceleration.z = values[2:]
        rendered = serialized.render(values)
        assert rendered == serialize_message(expected)
        assert deserialize_message(rendered, Imu) == expected
    assert template.header.stamp.sec == 0  # the caller's message is left alone


def test_the_alignment_padding_is_zero_so_two_runs_record_the_same_bytes() -> None:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    joint = JointState(name=['sheave_joint'], position=[0.0], velocity=[0.0], effort=[0.0])
    fields = (('header.stamp.sec', 'i'), ('position[0]', 'd'))
    data = SerializedTemplate(joint, fields).render((5, 1.5))
    # CDR: header (stamp 8, frame_id '' 4 + 1, pad 3), names (count 4, 'sheave_joint\0' 4 + 13,
    # pad 3), positions (count 4, pad 4 to the double's 8) ...: every pad byte is zero
    name_end = data.index(b'sheave_joint\x00') + 13
    assert data[name_end : name_end + 3] == b'\x00\x00\x00'
    assert data[4 + 13 : 4 + 16] == b'\x00\x00\x00'
    assert deserialize_message(data, JointState).position[0] == 1.5
    assert zero_padding(data, deserialize_message(data, JointState)) == data
