"""`mcap_recorder` writes a rosbag2 bag with MCAP storage that independent readers decode."""

from __future__ import annotations

from collections.abc import Callable
import os
from pathlib import Path
import re
import signal
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from ros_support import GraphProbe, NodeProcess, run_installed
from rosbags.rosbag2 import Reader, ReaderError
import yaml

AMPLITUDE = 2e-4  # m
FREQUENCY = 5.0  # Hz


def record(bag: Path, env: dict[str, str], seconds: float) -> str:
    generator_args = [
        '--ros-args',
        '-p',
        f'amplitude:={AMPLITUDE}',
        '-p',
        f'frequency:={FREQUENCY}',
    ]
    recorder_args = ['--ros-args', '-p', f'bag_path:={bag}']
    with (
        NodeProcess('signal_generator', generator_args, env),
        GraphProbe() as probe,
        NodeProcess('mcap_recorder', recorder_args, env) as recorder,
    ):
        subscribed = probe.spin_until(
            lambda: probe.node.count_subscribers('/hoist/exciter/command') > 0, 20.0
        )
        assert subscribed, 'the recorder never subscribed to the exciter command'
        time.sleep(seconds)
        code, _ = recorder.interrupt(timeout_s=10.0)
        output = recorder.output()
        assert code == 0, output
        return output


def test_recorded_bag_is_read_back_by_mcap_and_rosbags(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    bag = tmp_path / 'run'
    record(bag, ros_env, seconds=1.5)
    assert (bag / 'metadata.yaml').is_file()
    mcap_files = list(bag.glob('*.mcap'))
    assert len(mcap_files) == 1

    values, stamps = [], []
    with mcap_files[0].open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic == '/hoist/exciter/command':
                values.append(decoded.data)
                stamps.append(message.log_time)
    assert len(values) > 500, 'a 1 kHz command over ~1.5 s'
    assert max(abs(v) for v in values) <= AMPLITUDE
    assert max(abs(v) for v in values) > 0.95 * AMPLITUDE
    assert stamps == sorted(stamps)

    with Reader(bag) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        count = sum(1 for c, _, _ in reader.messages() if c.topic == '/hoist/exciter/command')
    assert topics['/hoist/exciter/command'] == 'std_msgs/msg/Float64'
    assert count == len(values)

    custom = recorded_custom_data(bag)
    generator = yaml.safe_load(custom['parameters./signal_generator'])
    assert generator['amplitude'] == AMPLITUDE and generator['frequency'] == FREQUENCY
    assert yaml.safe_load(custom['parameters./mcap_recorder'])['bag_path'] == str(bag)


def test_an_existing_bag_is_refused_and_left_untouched(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    bag = tmp_path / 'kept'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('previous recording\n')
    with NodeProcess('mcap_recorder', ['--ros-args', '-p', f'bag_path:={bag}'], ros_env) as rec:
        code = rec.process.wait(timeout=30.0)
        output = rec.output()
    assert code == 1
    assert str(bag) in output and 'exists' in output
    assert (bag / 'metadata.yaml').read_text() == 'previous recording\n'


IMU_TOPIC = '/hoist/sensor/imu'


def publish_imu(probe: GraphProbe, indices: list[int]) -> None:
    """Publish sensor_msgs/Imu stamped START + k ms for k in indices, reliable, as the rig does."""
    from rclpy.qos import QoSProfile
    from recording_support import imu_bytes
    from sensor_msgs.msg import Imu

    publisher = probe.node.create_publisher(Imu, IMU_TOPIC, QoSProfile(depth=len(indices)))
    matched = probe.spin_until(lambda: publisher.get_subscription_count() > 0, 20.0)
    assert matched, 'the recorder never subscribed to the IMU'
    for k in indices:
        publisher.publish(imu_bytes(k))  # serialised, as the simulator publishes


def diagnostic_values(probe: GraphProbe) -> Callable[[], dict[str, str]]:
    """The latest /diagnostics values of the recorder, as they arrive."""
    from diagnostic_msgs.msg import DiagnosticArray

    latest: dict[str, str] = {}

    def on_status(array: DiagnosticArray) -> None:
        for status in array.status:
            if status.name == '/mcap_recorder':
                latest.clear()
                latest.update({v.key: v.value for v in status.values})
                latest['level'] = str(status.level[0] if status.level else 0)
                latest['message'] = status.message

    probe.node.create_subscription(DiagnosticArray, '/diagnostics', on_status, 10)
    return lambda: latest


def recorded_custom_data(bag: Path) -> dict[str, str]:
    with Reader(bag) as reader:
        custom = reader.custom_data if hasattr(reader, 'custom_data') else None
    if custom is None:
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())
        custom = info['rosbag2_bagfile_information']['custom_data']
    return dict(custom)


@pytest.mark.parametrize('gap', [False, True], ids=['gapless', 'ten_not_sent'])
def test_stamps_that_skip_with_the_numbering_running_on_are_a_gap_not_a_loss(
    tmp_path: Path, ros_env: dict[str, str], gap: bool
) -> None:
    """Ten IMU stamps the publisher never sent: its sequence numbers run on, nothing is lost."""
    indices = [k for k in range(3000) if not (gap and 1500 <= k < 1510)]
    bag = tmp_path / 'imu'
    arguments = ['--ros-args', '-p', f'bag_path:={bag}', '-p', f'topics:=[{IMU_TOPIC}]']
    arguments += ['-p', 'imu.rate:=1000.0', '-p', 'fail_on_loss:=true']
    with GraphProbe() as probe, NodeProcess('mcap_recorder', arguments, ros_env) as recorder:
        values = diagnostic_values(probe)
        publish_imu(probe, indices)
        arrived = probe.spin_until(
            lambda: values().get(f'messages {IMU_TOPIC}') == str(len(indices)), 30.0
        )
        assert arrived, f'the recorder did not report every message: {values()}'
        assert values()['imu samples lost'] == '0'
        assert values()['message'] == 'recording'
        code, _ = recorder.interrupt(timeout_s=20.0)
        output = recorder.output()
    assert code == 0, output  # fail_on_loss:=true, and nothing was lost
    custom = recorded_custom_data(bag)
    assert custom['recorded./hoist/sensor/imu'] == str(len(indices))
    assert custom['loss.imu.samples_lost'] == '0'
    assert custom['loss.total'] == '0'
    assert custom['loss.topic./hoist/sensor/imu'] == '0'
    assert custom['gaps./hoist/sensor/imu'] == ('{not sent: 1}' if gap else '{}')
    assert custom['gaps.imu.samples_not_sent'] == ('10' if gap else '0')
    assert custom['publishers./hoist/sensor/imu'] == f'{{/graph_probe: {len(indices)}}}'
    assert custom['recording.complete'] == 'true'
    assert 'ros_distro' not in custom, "metadata.yaml's own ros_distro is not repeated"
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())
    assert metadata['rosbag2_bagfile_information']['ros_distro'] == os.environ['ROS_DISTRO']
    if os.environ['ROS_DISTRO'] != 'jazzy':
        assert custom['loss.sequence_numbers'] == 'per publisher (publisher_gid)'
    assert 'LOST' not in output
    if gap:
        assert 'gaps, not losses (not sent 1); 10 sample periods with nothing sent' in output
    with Reader(bag) as reader:
        log_times = [t for _, t, _ in reader.messages()]
    assert len(log_times) == len(indices)
    now_ns = time.time_ns()
    assert all(now_ns - 600e9 < t <= now_ns for t in log_times), 'log time = reception time'


STALL_MESSAGES = 8000  # more than Fast DDS keeps by default: 5000 per reader, 512 in a port queue
AFTER_STALL = 10
SENT = 1 + STALL_MESSAGES + AFTER_STALL  # a first sample shows that the recorder has matched


@pytest.mark.parametrize('profile', ['package', 'fast_dds_defaults'])
def test_what_arrives_while_the_recorder_is_stopped_waits_in_its_dds_queues(
    tmp_path: Path, ros_env: dict[str, str], profile: str
) -> None:
    """Samples sent while the recorder process is stopped wait in its DDS queues.

    One best-effort IMU sample, recorded, then 8000 while the recorder is stopped (SIGSTOP:
    neither its take thread nor Fast DDS's receiving thread runs), then 10 once it runs again
    (so that a loss at the end of the stop shows as a gap). With the package's profile (deep
    reader history, 16384-entry shared-memory port queue, 10 s before a port whose reader does
    not read is declared dead) every one is recorded; with Fast DDS's defaults what did not fit
    is lost, and counted.
    """
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from recording_support import imu_bytes
    from sensor_msgs.msg import Imu

    env = dict(ros_env)
    if profile == 'package':
        if not os.environ.get('HOIST_DDS_PROFILE'):
            pytest.skip('env.sh selected no DDS profile (the user chose their own)')
    else:
        for name in ('FASTDDS_DEFAULT_PROFILES_FILE', 'FASTRTPS_DEFAULT_PROFILES_FILE'):
            env.pop(name, None)
    bag = tmp_path / 'stalled'
    arguments = ['--ros-args', '-p', f'bag_path:={bag}', '-p', f'topics:=[{IMU_TOPIC}]']
    arguments += ['-p', 'imu.rate:=1000.0']
    with GraphProbe() as probe, NodeProcess('mcap_recorder', arguments, env) as recorder:
        values = diagnostic_values(probe)
        qos = QoSProfile(depth=STALL_MESSAGES, reliability=ReliabilityPolicy.BEST_EFFORT)
        publisher = probe.node.create_publisher(Imu, IMU_TOPIC, qos)
        matched = probe.spin_until(lambda: publisher.get_subscription_count() > 0, 20.0)
        assert matched, 'the recorder never subscribed to the IMU'
        # Our side matching says nothing of the recorder's: until its reader has matched our
        # writer it drops what we send (seen once with a core busy). A first sample recorded
        # shows that it has.
        publisher.publish(imu_bytes(0))
        first = probe.spin_until(lambda: values().get(f'messages {IMU_TOPIC}') == '1', 20.0)
        assert first, f'the recorder did not record a first sample: {values()}'
        os.kill(recorder.process.pid, signal.SIGSTOP)
        try:
            for k in range(1, 1 + STALL_MESSAGES):
                publisher.publish(imu_bytes(k))
        finally:
            os.kill(recorder.process.pid, signal.SIGCONT)
        probe.spin_until(lambda: False, 1.0)
        for k in range(1 + STALL_MESSAGES, SENT):
            publisher.publish(imu_bytes(k))

        def accounted_for() -> bool:  # every sample sent is recorded or counted as lost
            shown = values()
            recorded = int(shown.get(f'messages {IMU_TOPIC}', 0))
            return recorded + int(shown.get('imu samples lost', 0)) == SENT

        probe.spin_until(accounted_for, 20.0)
        code, _ = recorder.interrupt(timeout_s=20.0)
        output = recorder.output()
    assert code == 0, output
    custom = recorded_custom_data(bag)
    recorded = int(custom['recorded./hoist/sensor/imu'])
    if profile == 'package':
        assert recorded == SENT, output
        assert custom['loss.total'] == '0'
    else:
        # Usually the port queue (512) or the reader's cap (5000) kept the first ones and the
        # rest were lost; once in the suite all of them got through, and with a core busy none
        # (the stop outlasted the 1 s after which Fast DDS's watchdog empties a port whose reader
        # does not read). Fast DDS's defaults, not this package, decide; either way every sample
        # is recorded or counted as lost.
        assert 1 + AFTER_STALL <= recorded <= SENT, output
        lost = int(custom['loss.total'])
        assert lost == SENT - recorded, custom
        assert custom['loss.imu.samples_lost'] == str(lost)


def test_a_recorder_killed_with_sigkill_leaves_a_bag_that_repair_bag_recovers(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    bag = tmp_path / 'killed'
    generator = ['--ros-args', '-p', f'amplitude:={AMPLITUDE}', '-p', f'frequency:={FREQUENCY}']
    with (
        NodeProcess('signal_generator', generator, ros_env),
        GraphProbe() as probe,
        NodeProcess('mcap_recorder', ['--ros-args', '-p', f'bag_path:={bag}'], ros_env) as rec,
    ):
        values = diagnostic_values(probe)
        recorded = probe.spin_until(
            lambda: int(values().get('messages /hoist/exciter/command', '0')) > 1500, 30.0
        )
        assert recorded, f'the recorder never recorded 1500 commands: {values()}'
        os.killpg(rec.process.pid, signal.SIGKILL)
        rec.process.wait(timeout=10.0)
    with pytest.raises(ReaderError):
        Reader(bag).open()
    result = run_installed(
        'repair_bag', str(bag), '--out', str(tmp_path / 'out'), env=ros_env, timeout=120
    )
    assert result.returncode == 0, result.stderr
    found = re.search(r'/hoist/exciter/command\s+(\d+)', result.stdout)
    assert found is not None, result.stdout
    printed = int(found[1])
    assert printed > 500
    with Reader(tmp_path / 'out') as reader:
        count = sum(1 for c, _, _ in reader.messages() if c.topic == '/hoist/exciter/command')
    assert count == printed
    with (tmp_path / 'out' / 'killed_0.mcap').open('rb') as stream:
        indexed = sum(
            1 for _ in make_reader(stream).iter_messages(topics=['/hoist/exciter/command'])
        )
    assert indexed == printed
    assert recorded_custom_data(tmp_path / 'out')['recording.complete'] == 'false'


@pytest.mark.parametrize('version', [9, 8])
def test_a_topic_whose_publisher_comes_late_is_recorded_with_the_qos_it_offers(
    tmp_path: Path, ros_env: dict[str, str], version: int
) -> None:
    """As rosbag2: subscribed when the first publisher appears (a subscriber is no offer).

    The subscription requests what the publisher offers, and the offer is written into
    metadata.yaml and the MCAP channel's metadata.
    """
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64
    import yaml

    topic = '/hoist/exciter/command'
    bag = tmp_path / 'late'
    arguments = ['--ros-args', '-p', f'bag_path:={bag}', '-p', f'topics:=[{topic}]']
    arguments += ['-p', f'metadata_version:={version}']
    with GraphProbe() as probe, NodeProcess('mcap_recorder', arguments, ros_env) as recorder:
        values = diagnostic_values(probe)
        probe.node.create_subscription(Float64, topic, lambda message: None, 10)  # as the rig
        waited = probe.spin_until(lambda: values().get('message', '').startswith('no pub'), 20.0)
        assert waited, f'the recorder never reported itself waiting: {values()}'
        assert probe.node.count_subscribers(topic) == 1, 'subscribed before any publisher'
        latched = QoSProfile(
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        publisher = probe.node.create_publisher(Float64, topic, latched)
        matched = probe.spin_until(lambda: publisher.get_subscription_count() > 1, 20.0)
        assert matched, 'the recorder never subscribed to the late publisher'

        def requested() -> list[QoSProfile]:  # DDS matches before the graph names the node
            return [
                info.qos_profile
                for info in probe.node.get_subscriptions_info_by_topic(topic)
                if info.node_name == 'mcap_recorder'
            ]

        assert probe.spin_until(lambda: bool(requested()), 20.0), 'no subscription of the recorder'
        assert [(q.reliability, q.durability) for q in requested()] == [
            (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)
        ]
        for k in range(100):
            publisher.publish(Float64(data=float(k)))
        arrived = probe.spin_until(lambda: values().get(f'messages {topic}') == '100', 20.0)
        assert arrived, values()
        code, _ = recorder.interrupt(timeout_s=20.0)
        assert code == 0, recorder.output()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    [entry] = info['topics_with_message_count']
    offered = entry['topic_metadata']['offered_qos_profiles']
    profiles = offered if version >= 9 else yaml.safe_load(offered)
    reliable, transient = ('reliable', 'transient_local') if version >= 9 else (1, 1)
    assert [(p['reliability'], p['durability']) for p in profiles] == [(reliable, transient)]
    assert entry['message_count'] == 100
    with next(bag.glob('*.mcap')).open('rb') as stream:
        [channel] = make_reader(stream).get_summary().channels.values()
    assert yaml.safe_load(channel.metadata['offered_qos_profiles']) == yaml.safe_load(
        offered if version < 9 else yaml.safe_dump(offered)
    )


def test_the_bag_holds_the_parameters_of_the_runs_nodes_not_of_a_second_recorder(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    """Every node publishes /diagnostics: a node that publishes nothing else is no part of it."""
    bag, other = tmp_path / 'first', tmp_path / 'second'
    second = ['--ros-args', '-r', '__node:=other_recorder', '-p', f'bag_path:={other}']
    second += ['-p', 'topics:=[/diagnostics]']
    with NodeProcess('mcap_recorder', second, ros_env) as other_recorder:
        record(bag, ros_env, seconds=3.0)
        other_recorder.interrupt(timeout_s=10.0)
    custom = recorded_custom_data(bag)
    assert {key for key in custom if key.startswith('parameters.')} == {
        'parameters./mcap_recorder',
        'parameters./signal_generator',
    }
