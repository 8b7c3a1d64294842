"""BagWriter writes bags as rosbag2's MCAP storage plugin does; independent readers read them."""

from __future__ import annotations

from collections.abc import Iterator
import io
import json
import os
from pathlib import Path
import sys
import time
from typing import Any

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from recording_support import (
    PERIOD_NS,
    START_NS,
    STORE,
    FullDisk,
    imu_bytes,
    scanned_messages,
    write_run,
)
from rosbags.rosbag2 import Reader
import yaml

from hoist_rig_sim import topics
from hoist_rig_sim.recording import BagWriter, RecordingError


def installed_type_hash(msgtype: str) -> str:
    """The hash in the wheels' own type description (share/<pkg>/msg/<Type>.json)."""
    package, _, name = msgtype.split('/')
    for prefix in [*os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep), sys.prefix]:
        path = Path(prefix, 'share', package, 'msg', f'{name}.json')
        if path.is_file():
            description = json.loads(path.read_text())
            (entry,) = [e for e in description['type_hashes'] if e['type_name'] == msgtype]
            return str(entry['hash_string'])
    raise AssertionError(f'{msgtype} has no installed type description')


def mcap_messages(path: Path) -> Iterator[tuple[str, int, Any]]:
    with path.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            yield channel.topic, message.log_time, decoded


def test_a_finished_bag_is_read_by_rosbags_and_by_mcap_with_ros2_decoders(
    tmp_path: Path,
) -> None:
    bag_path = tmp_path / 'run'
    with write_run(bag_path, 2000, custom_data={'seed': 7, 'scenario': 'forced down'}):
        pass
    assert sorted(p.name for p in bag_path.iterdir()) == ['metadata.yaml', 'run_0.mcap']

    with Reader(bag_path) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        ys = [
            STORE.deserialize_cdr(raw, c.msgtype).linear_acceleration.y
            for c, _, raw in reader.messages()
            if c.topic == topics.IMU
        ]
    assert counts == {topics.IMU: 2000, topics.EXCITER_COMMAND: 200}
    assert ys == [pytest.approx(0.001 * k) for k in range(2000)]

    decoded = list(mcap_messages(bag_path / 'run_0.mcap'))
    imu_times = [t for topic, t, _ in decoded if topic == topics.IMU]
    assert imu_times == [START_NS + k * PERIOD_NS for k in range(2000)]
    commands = [m.data for topic, _, m in decoded if topic == topics.EXCITER_COMMAND]
    assert commands == [pytest.approx(k * 1e-6) for k in range(0, 2000, 10)]


def test_the_mcap_file_is_laid_out_as_rosbag2_storage_mcap_writes_it(tmp_path: Path) -> None:
    with write_run(tmp_path / 'run', 100, compression='lz4'):
        pass
    with (tmp_path / 'run' / 'run_0.mcap').open('rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        assert summary is not None
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    assert {s.name: s.encoding for s in summary.schemas.values()} == {
        'sensor_msgs/msg/Imu': 'ros2msg',
        'std_msgs/msg/Float64': 'ros2msg',
    }
    imu_schema = next(s for s in summary.schemas.values() if s.name == 'sensor_msgs/msg/Imu')
    assert b'\nMSG: std_msgs/Header\n' in imu_schema.data  # rosbag2's full text, dependencies
    channels = {c.topic: c for c in summary.channels.values()}
    assert {c.message_encoding for c in channels.values()} == {'cdr'}
    imu = channels[topics.IMU].metadata
    assert imu['topic_type_hash'] == installed_type_hash('sensor_msgs/msg/Imu')
    (offered,) = yaml.safe_load(imu['offered_qos_profiles'])
    assert offered['reliability'] == 'reliable' and offered['history'] == 'unknown'
    (offered,) = yaml.safe_load(channels[topics.EXCITER_COMMAND].metadata['offered_qos_profiles'])
    assert offered['reliability'] == 'best_effort'
    assert offered['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert {c.compression for c in summary.chunk_indexes} == {'lz4'}
    assert 'serialized_metadata' in metadata['rosbag2']
    embedded = yaml.safe_load(metadata['rosbag2']['serialized_metadata'])
    assert embedded['message_count'] == 110 and embedded['version'] == 9


def test_type_hashes_are_the_ones_the_installed_messages_declare(tmp_path: Path) -> None:
    with BagWriter(tmp_path / 'hashes') as bag:
        for topic, msgtype in topics.MESSAGE_TYPES.items():
            bag.add_topic(topic, msgtype)
    with Reader(tmp_path / 'hashes') as reader:
        digests = {c.msgtype: c.digest for c in reader.connections}
    assert digests == {t: installed_type_hash(t) for t in topics.MESSAGE_TYPES.values()}
    assert all(digest == STORE.hash_rihs01(t) for t, digest in digests.items())


def test_a_hash_given_by_the_publisher_is_kept(tmp_path: Path) -> None:
    given = 'RIHS01_' + 'ab' * 32
    with BagWriter(tmp_path / 'given') as bag:
        bag.add_topic(topics.SPEED_COMMAND, 'std_msgs/msg/Float64', type_hash=given)
    with Reader(tmp_path / 'given') as reader:
        assert [c.digest for c in reader.connections] == [given]


def test_metadata_carries_distro_context_qos_and_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv('ROS_DISTRO', 'kilted')
    parameters = {'rig_simulator': {'model.modes': 4, 'sensor.seed': 11}}
    bag = write_run(tmp_path / 'run', 50, custom_data={'parameters': parameters, 'seed': 11})
    bag.update_custom_data({'loss./hoist/sensor/imu': 0})
    bag.close()
    text = (tmp_path / 'run' / 'metadata.yaml').read_text()
    info = yaml.safe_load(text)['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['ros_distro'] == 'kilted'
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run_0.mcap']
    assert info['files'][0]['message_count'] == info['message_count'] == 55
    custom = info['custom_data']
    assert all(isinstance(v, str) for v in custom.values())
    assert yaml.safe_load(custom['parameters']) == parameters
    assert custom['seed'] == '11' and custom['loss./hoist/sensor/imu'] == '0'
    assert custom['package_version'] and custom['rmw_implementation']
    assert 'ros_distro' not in custom  # metadata.yaml's own, not repeated
    by_topic = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    (qos,) = by_topic[topics.EXCITER_COMMAND]['topic_metadata']['offered_qos_profiles']
    assert qos['reliability'] == 'best_effort'
    with (tmp_path / 'run' / 'run_0.mcap').open('rb') as stream:
        records = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    assert records['hoist_rig_sim'] == custom  # the last record holds the final context
    with Reader(tmp_path / 'run') as reader:
        assert reader.ros_distro == 'kilted'


# --- metadata.yaml as the ROS releases parse it ------------------------------------------------
# yaml-cpp's `as<T>()` fails on a node of another kind ("bad conversion"); these parsers follow
# the decoders of rosbag2_storage (yaml.hpp on jazzy, metadata_io.cpp on humble) field by field.


def _expect(value: Any, kind: type | tuple[type, ...], where: str) -> Any:
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise ValueError(f'bad conversion at {where}: {value!r}')
    return value


def _qos_v8(profile: dict[str, Any]) -> None:  # Humble's Rosbag2QoS decode: integer policies
    for key in ('history', 'reliability', 'durability', 'liveliness', 'depth'):
        _expect(profile[key], int, key)
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        _expect(profile[key]['sec'], int, key)
        _expect(profile[key]['nsec'], int, key)
    _expect(profile['avoid_ros_namespace_conventions'], bool, 'avoid_ros_namespace_conventions')


def humble_parse(text: str) -> list[list[dict[str, Any]]]:
    info = yaml.safe_load(text)['rosbag2_bagfile_information']
    version = _expect(info['version'], int, 'version')
    _expect(info['storage_identifier'], str, 'storage_identifier')
    _expect(info['duration']['nanoseconds'], int, 'duration')
    _expect(info['starting_time']['nanoseconds_since_epoch'], int, 'starting_time')
    _expect(info['message_count'], int, 'message_count')
    profiles = []
    for topic in _expect(info['topics_with_message_count'], list, 'topics'):
        meta = topic['topic_metadata']
        for key in ('name', 'type', 'serialization_format'):
            _expect(meta[key], str, key)
        if version >= 4:
            text_qos = _expect(meta['offered_qos_profiles'], str, 'offered_qos_profiles')
            parsed = yaml.safe_load(text_qos) or []
            for profile in parsed:
                _qos_v8(profile)
            profiles.append(parsed)
        _expect(topic['message_count'], int, 'message_count')
    _expect(info['relative_file_paths'], list, 'relative_file_paths')
    _expect(info['compression_format'], str, 'compression_format')
    if version >= 5:
        for entry in _expect(info['files'], list, 'files'):
            _expect(entry['path'], str, 'path')
            _expect(entry['message_count'], int, 'message_count')
    return profiles


def jazzy_parse(text: str) -> dict[str, Any]:
    info = yaml.safe_load(text)['rosbag2_bagfile_information']
    version = _expect(info['version'], int, 'version')
    for topic in info['topics_with_message_count']:
        meta = topic['topic_metadata']
        qos = meta['offered_qos_profiles']
        profiles = _expect(qos, list, 'offered_qos') if version >= 9 else yaml.safe_load(qos)
        for profile in profiles or []:
            if isinstance(profile['history'], int):  # qos.cpp auto-detects the v8 format
                _qos_v8(profile)
            else:
                for key in ('history', 'reliability', 'durability', 'liveliness'):
                    _expect(profile[key], str, key)
        if version >= 7:
            _expect(meta['type_description_hash'], str, 'type_description_hash')
    if version >= 6 and info['custom_data'] is not None:
        for key, value in info['custom_data'].items():
            _expect(key, str, 'custom_data key')
            _expect(value, str, f'custom_data {key}')
    if version >= 8:
        _expect(info['ros_distro'], str, 'ros_distro')
    return dict(info)


def test_version_9_parses_in_jazzy_and_version_8_in_humble_too(tmp_path: Path) -> None:
    with write_run(tmp_path / 'v9', 20):
        pass
    with write_run(tmp_path / 'v8', 20, metadata_version=8):
        pass
    v9 = (tmp_path / 'v9' / 'metadata.yaml').read_text()
    v8 = (tmp_path / 'v8' / 'metadata.yaml').read_text()
    assert jazzy_parse(v9)['version'] == 9
    with pytest.raises(ValueError, match='offered_qos_profiles'):
        humble_parse(v9)  # what Humble's `ros2 bag info` refuses
    assert jazzy_parse(v8)['version'] == 8
    imu_profiles, command_profiles = humble_parse(v8)
    assert [p['reliability'] for p in imu_profiles] == [1]  # RMW_QOS_POLICY_RELIABILITY_RELIABLE
    assert [p['reliability'] for p in command_profiles] == [2]  # BEST_EFFORT
    with Reader(tmp_path / 'v8') as reader:
        assert sum(1 for _ in reader.messages()) == 22


def test_rclpy_profiles_are_recorded_as_offered(tmp_path: Path) -> None:
    offered = QoSProfile(
        depth=5,
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    with BagWriter(tmp_path / 'qos') as bag:
        bag.add_topic(topics.CLOCK, 'rosgraph_msgs/msg/Clock', offered_qos=[offered, offered])
    with Reader(tmp_path / 'qos') as reader:
        (connection,) = reader.connections
    profiles = connection.ext.offered_qos_profiles  # type: ignore[union-attr]
    assert len(profiles) == 2
    assert profiles[0].reliability.name == 'BEST_EFFORT'
    assert profiles[0].durability.name == 'TRANSIENT_LOCAL'
    assert profiles[0].depth == 5 and profiles[0].history.name == 'KEEP_LAST'


def test_splitting_by_size_and_by_duration_names_files_as_rosbag2(tmp_path: Path) -> None:
    with write_run(tmp_path / 'by_size', 3000, split_size=64 * 1024, chunk_size=16 * 1024):
        pass
    with write_run(tmp_path / 'by_time', 3000, split_duration_s=1.0):
        pass
    for name, expected_files in (('by_size', None), ('by_time', 3)):
        folder = tmp_path / name
        files = sorted(folder.glob('*.mcap'), key=lambda p: int(p.stem.split('_')[-1]))
        assert [p.name for p in files] == [f'{name}_{n}.mcap' for n in range(len(files))]
        if expected_files is not None:
            assert len(files) == expected_files  # 0-1 s, 1-2 s, 2-3 s of log time
        else:
            assert len(files) > 2
        info = yaml.safe_load((folder / 'metadata.yaml').read_text())
        info = info['rosbag2_bagfile_information']
        assert info['relative_file_paths'] == [p.name for p in files]
        per_file = [sum(1 for _ in mcap_messages(p)) for p in files]  # each file stands alone
        assert per_file == [f['message_count'] for f in info['files']]
        assert sum(per_file) == 3300
        with Reader(folder) as reader:
            times = [t for c, t, _ in reader.messages() if c.topic == topics.IMU]
        assert times == [START_NS + k * PERIOD_NS for k in range(3000)]


def test_metadata_yaml_exists_from_the_open_on(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / 'open')
    try:
        info = yaml.safe_load((tmp_path / 'open' / 'metadata.yaml').read_text())
        info = info['rosbag2_bagfile_information']
        assert info['relative_file_paths'] == ['open_0.mcap'] and info['message_count'] == 0
    finally:
        bag.close()


def test_open_chunks_reach_the_disk_within_the_flush_interval(tmp_path: Path) -> None:
    bag = write_run(tmp_path / 'flushing', 500, flush_interval_s=0.05)
    try:
        deadline = time.monotonic() + 30.0  # a generous wait, not a timing assertion
        while scanned_messages(tmp_path / 'flushing' / 'flushing_0.mcap') < 550:
            assert time.monotonic() < deadline, 'the open chunk never reached the disk'
            time.sleep(0.02)
        bag.flush()
        assert scanned_messages(tmp_path / 'flushing' / 'flushing_0.mcap') == 550
    finally:
        bag.close()


def test_a_full_disk_is_reported_as_such_and_stops_the_writing(tmp_path: Path) -> None:
    capacity = 40_000
    bag = BagWriter(
        tmp_path / 'full',
        chunk_size=8 * 1024,
        opener=lambda path: io.BufferedWriter(FullDisk(path, capacity), buffer_size=1024),
    )
    bag.add_topic(topics.IMU, 'sensor_msgs/msg/Imu')
    with pytest.raises(RecordingError, match='disk is full') as caught:
        for k in range(20_000):
            bag.write(topics.IMU, START_NS + k * PERIOD_NS, imu_bytes(k))
            if k % 100 == 0:
                bag.flush()
    assert 'repair_bag' in str(caught.value)
    with pytest.raises(RecordingError, match='disk is full'):
        bag.close()
    assert (tmp_path / 'full' / 'full_0.mcap').stat().st_size == capacity
    assert scanned_messages(tmp_path / 'full' / 'full_0.mcap') > 0


def test_bad_uses_are_refused_with_the_reason(tmp_path: Path) -> None:
    (tmp_path / 'kept').mkdir()
    with pytest.raises(RecordingError, match='exists already'):
        BagWriter(tmp_path / 'kept')
    with pytest.raises(RecordingError, match='metadata_version 7'):
        BagWriter(tmp_path / 'v7', metadata_version=7)  # type: ignore[arg-type]
    assert not (tmp_path / 'v7').exists()
    with BagWriter(tmp_path / 'bad') as bag:
        with pytest.raises(RecordingError, match='no_pkg/msg/Nothing'):
            bag.add_topic('/x', 'no_pkg/msg/Nothing')
        with pytest.raises(RecordingError, match='/y was not added'):
            bag.write('/y', START_NS, b'')
    with pytest.raises(RecordingError, match='closed'):
        bag.write('/x', START_NS, b'')
