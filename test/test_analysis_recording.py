"""analysis.read_recording: every kind of bag the rig's users have, read into the same arrays."""

from __future__ import annotations

from pathlib import Path
import shutil

from compare_support import copy_as_recorded, cut, mcap_file, short_bag
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from hoist_rig_sim import topics
from hoist_rig_sim.analysis import read_recording
from hoist_rig_sim.analysis.bag_reader import RawTopic, TruncatedBagError
from hoist_rig_sim.analysis.messages import decode_imu, decode_joint_states, decode_multiarray
from hoist_rig_sim.recording import RecordingError

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='module')
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A forced run on the short travel, as the simulator's own bag (applied inputs too)."""
    return short_bag(tmp_path_factory.mktemp('bags') / 'forced_down')


def rosbags_imu(path: Path) -> tuple[np.ndarray, np.ndarray]:
    stamps, values = [], []
    with Reader(path) as reader:
        for connection, _, data in reader.messages():
            if connection.topic == topics.IMU:
                imu = TYPESTORE.deserialize_cdr(data, connection.msgtype)
                stamps.append(imu.header.stamp.sec * 1_000_000_000 + imu.header.stamp.nanosec)
                a = imu.linear_acceleration
                values.append((a.x, a.y, a.z))
    return np.array(stamps, dtype=np.int64), np.array(values)


def test_imu_samples_are_those_rosbags_reads_with_exact_integer_stamps(bag: Path) -> None:
    recording = read_recording(bag)
    stamps, values = rosbags_imu(bag)
    assert recording.imu_stamp_ns.dtype == np.int64
    np.testing.assert_array_equal(recording.imu_stamp_ns, stamps)
    np.testing.assert_array_equal(recording.imu, values)
    assert set(np.diff(recording.imu_stamp_ns)) == {1_000_000}  # 1 kHz, not a float's 999999


def test_every_rig_topic_is_read_with_its_count(bag: Path) -> None:
    recording = read_recording(bag)
    count = len(recording.imu_stamp_ns)
    assert recording.counts[topics.IMU] == count
    assert len(recording.applied['stamp']) == count
    assert list(recording.applied) == list(topics.APPLIED_INPUTS_LAYOUT)
    np.testing.assert_allclose(recording.applied['stamp'], recording.imu_stamp_ns * 1e-9)
    assert len(recording.exciter_command) == count
    assert len(recording.speed_command) == recording.counts[topics.SPEED_COMMAND] > 0
    assert len(recording.joint_stamp_ns) == recording.counts[topics.JOINT_STATES] > 0
    assert len(recording.rope['energy']) == recording.counts[topics.ROPE_STATE] > 0
    assert recording.sheave_angle[0] == 0.0  # the car starts at the top
    assert recording.sheave_angle[-1] > 0.0  # and pays rope out
    assert recording.truncated == []


def test_a_bag_as_ros2_bag_record_writes_it_reads_the_same(bag: Path, tmp_path: Path) -> None:
    recorded = copy_as_recorded(bag, tmp_path / 'recorded', drop=())
    assert (recorded / 'recorded_0.mcap').is_file()
    mine, theirs = read_recording(bag), read_recording(recorded)
    np.testing.assert_array_equal(theirs.imu_stamp_ns, mine.imu_stamp_ns)
    np.testing.assert_array_equal(theirs.imu, mine.imu)
    np.testing.assert_array_equal(theirs.sheave_speed, mine.sheave_speed)
    np.testing.assert_array_equal(theirs.exciter_command.values, mine.exciter_command.values)
    np.testing.assert_array_equal(theirs.applied['motor_setpoint'], mine.applied['motor_setpoint'])
    assert theirs.rope.keys() == mine.rope.keys()


def test_without_metadata_yaml_and_as_a_plain_mcap_file_the_arrays_are_the_same(
    bag: Path, tmp_path: Path
) -> None:
    bare = copy_as_recorded(bag, tmp_path / 'bare', metadata=False)
    assert not (bare / 'metadata.yaml').exists()
    expected = read_recording(bag)
    for path in (bare, mcap_file(bare)):
        recording = read_recording(path)
        np.testing.assert_array_equal(recording.imu, expected.imu)
        np.testing.assert_array_equal(recording.joint_stamp_ns, expected.joint_stamp_ns)
        assert recording.applied == {}  # dropped, as a recorder of the graph has none


def test_the_recorded_copy_is_what_mcap_ros2_decodes(bag: Path, tmp_path: Path) -> None:
    recorded = copy_as_recorded(bag, tmp_path / 'recorded', metadata=False)
    with mcap_file(recorded).open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        y = [
            message.linear_acceleration.y
            for _, _, _, message in reader.iter_decoded_messages(topics=[topics.IMU])
        ]
    np.testing.assert_array_equal(read_recording(recorded).imu[:, 1], y)


def test_metadata_file_names_are_followed_and_a_missing_one_is_looked_for(
    bag: Path, tmp_path: Path
) -> None:
    moved = tmp_path / 'moved'
    shutil.copytree(bag, moved)
    mcap_file(moved).rename(moved / 'moved_0.mcap')  # metadata.yaml still names the old file
    np.testing.assert_array_equal(read_recording(moved).imu, read_recording(bag).imu)


def test_a_cut_bag_says_what_is_readable_and_allow_truncated_reads_that(
    bag: Path, tmp_path: Path
) -> None:
    recorded = copy_as_recorded(bag, tmp_path / 'recorded', metadata=False)
    cut(mcap_file(recorded), 0.5, tmp_path / 'cut' / 'cut_0.mcap')
    with pytest.raises(TruncatedBagError) as caught:
        read_recording(tmp_path / 'cut')
    message = str(caught.value)
    partial = read_recording(tmp_path / 'cut', allow_truncated=True)
    count = len(partial.imu_stamp_ns)
    seconds = (partial.imu_stamp_ns[-1] - partial.imu_stamp_ns[0]) * 1e-9
    assert 'cut_0.mcap is cut off' in message
    assert f'{topics.IMU}: {count} messages ({seconds:.3f} s)' in message
    assert '--allow-truncated' in message
    full = read_recording(bag)
    assert 0 < count < len(full.imu_stamp_ns)
    np.testing.assert_array_equal(partial.imu, full.imu[:count])  # a prefix, in order
    assert partial.truncated


def test_unreadable_inputs_are_refused_naming_them(tmp_path: Path) -> None:
    (tmp_path / 'empty').mkdir()
    (tmp_path / 'text.mcap').write_text('not a bag')
    for path, words in (
        (tmp_path / 'nothing', 'no such file'),
        (tmp_path / 'empty', 'no .mcap'),
        (tmp_path / 'text.mcap', 'not an MCAP file'),
    ):
        with pytest.raises(RecordingError, match=words):
            read_recording(path)


def imu_message(frame_id: str, stamp_ns: int, y: float) -> bytes:
    types = TYPESTORE.types
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    vector = types['geometry_msgs/msg/Vector3']
    message = types['sensor_msgs/msg/Imu'](
        header=types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
            frame_id=frame_id,
        ),
        orientation=types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.zeros(9),
        angular_velocity=vector(x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=vector(x=-9.81, y=y, z=0.5),
        linear_acceleration_covariance=np.zeros(9),
    )
    return bytes(TYPESTORE.serialize_cdr(message, 'sensor_msgs/msg/Imu'))


def test_imu_fields_are_found_whatever_the_frame_id_length() -> None:
    frames = ['', 'a', 'abc', 'abcd', 'rope_sensor', 'a_much_longer_frame_name']
    raw = RawTopic(topics.IMU, 'sensor_msgs/msg/Imu')
    for k, frame in enumerate(frames * 3):
        raw.data.append(imu_message(frame, 1_765_800_000_123_456_789 + k, 0.25 * k))
    stamps, accel = decode_imu(raw)
    np.testing.assert_array_equal(stamps, 1_765_800_000_123_456_789 + np.arange(18))
    np.testing.assert_array_equal(accel[:, 1], 0.25 * np.arange(18))
    np.testing.assert_array_equal(accel[:, 0], -9.81)


def test_multiarray_rows_follow_their_layout_labels() -> None:
    types = TYPESTORE.types
    raw = RawTopic(topics.APPLIED_INPUTS, 'std_msgs/msg/Float64MultiArray')
    for k, label in enumerate(('stamp,u', 'stamp_s,motor', 's,u')):
        dimension = types['std_msgs/msg/MultiArrayDimension'](label=label, size=2, stride=2)
        message = types['std_msgs/msg/Float64MultiArray'](
            layout=types['std_msgs/msg/MultiArrayLayout'](dim=[dimension], data_offset=0),
            data=np.array([k + 0.5, -k * 1e-3]),
        )
        raw.data.append(bytes(TYPESTORE.serialize_cdr(message, 'std_msgs/msg/Float64MultiArray')))
    labels, rows = decode_multiarray(raw)
    assert labels == ['stamp', 'u']
    np.testing.assert_array_equal(rows, [[0.5, 0.0], [1.5, -1e-3], [2.5, -2e-3]])


def joint_message(frame_id: str, names: list[str], stamp_ns: int, values: list[float]) -> bytes:
    types = TYPESTORE.types
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    message = types['sensor_msgs/msg/JointState'](
        header=types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
            frame_id=frame_id,
        ),
        name=names,
        position=np.array(values[:1]),
        velocity=np.array(values[1:2]),
        effort=np.array(values[2:3]),
    )
    return bytes(TYPESTORE.serialize_cdr(message, 'sensor_msgs/msg/JointState'))


def test_joint_states_are_read_whatever_their_names_and_arrays() -> None:
    cases = [
        ('', ['sheave_joint'], [1.5, -0.25, 3.0]),
        ('base', ['a'], [2.5, 0.5, -1.0]),
        ('', ['sheave_joint', 'second'], [0.125, 0.0, 7.0]),
        ('frame', ['sheave_joint'], [4.0]),  # no velocity or effort: NaN
        ('', ['sheave_joint'], [1.5, -0.25, 3.0]),
    ]
    raw = RawTopic(topics.JOINT_STATES, 'sensor_msgs/msg/JointState')
    for k, (frame, names, values) in enumerate(cases):
        raw.data.append(joint_message(frame, names, 1_765_800_000_000_000_000 + k, values))
    stamps, position, velocity, effort = decode_joint_states(raw)
    np.testing.assert_array_equal(stamps, 1_765_800_000_000_000_000 + np.arange(len(cases)))
    expected = np.array([(values + [np.nan] * 3)[:3] for _, _, values in cases])
    np.testing.assert_array_equal(np.column_stack([position, velocity, effort]), expected)
