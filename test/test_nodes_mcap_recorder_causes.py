"""`mcap_recorder` tells a loss from a gap: a paused, a restarted or an intruded rig loses nothing.

Loss is what a publisher sent and the bag does not have (its sequence numbers); a gap in the
IMU's stamps is reported with its cause (msg_docs/mcap_recorder.md, custom_data `gaps.<topic>`).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
import time
from typing import Any

from ros_support import GraphProbe, NodeProcess
from rosbags.rosbag2 import Reader
import yaml

IMU_TOPIC = '/hoist/sensor/imu'
RIG = 'rig_simulator'


def custom_data(bag: Path) -> dict[str, Any]:
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())
    return dict(info['rosbag2_bagfile_information']['custom_data'])


def recorded_imu(probe: GraphProbe) -> int:
    """IMU messages the recorder says it has, from its diagnostics (0 before the first)."""
    values = getattr(probe, 'recorder_values', {})
    return int(values.get(f'messages {IMU_TOPIC}', 0))


def follow_recorder(probe: GraphProbe) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    def on_status(array: Any) -> None:
        for status in array.status:
            if status.name.endswith('mcap_recorder'):
                probe.recorder_values = {v.key: v.value for v in status.values}  # type: ignore[attr-defined]

    probe.node.create_subscription(DiagnosticArray, '/diagnostics', on_status, 10)


def grows_by(probe: GraphProbe, samples: int, timeout_s: float = 30.0) -> None:
    start = recorded_imu(probe)
    grew = probe.spin_until(lambda: recorded_imu(probe) >= start + samples, timeout_s)
    assert grew, f'the recorder did not record {samples} more IMU samples (had {start})'


def trigger(probe: GraphProbe, service: str) -> str:
    from std_srvs.srv import Trigger

    client = probe.node.create_client(Trigger, f'/{RIG}/{service}')
    assert probe.spin_until(client.service_is_ready, 20.0), f'no service {service}'
    future = client.call_async(Trigger.Request())
    assert probe.spin_until(future.done, 10.0), f'{service} did not answer'
    probe.node.destroy_client(client)
    assert future.result().success, future.result().message
    return str(future.result().message)


@contextmanager
def recording(bag: Path, env: dict[str, str]) -> Iterator[tuple[GraphProbe, NodeProcess]]:
    """The recorder on the IMU and /diagnostics (the rig's own state), and a probe."""
    arguments = ['--ros-args', '-p', f'bag_path:={bag}', '-p', 'fail_on_loss:=true']
    arguments += ['-p', f'topics:=[{IMU_TOPIC}, /diagnostics]', '-p', 'imu.rate:=1000.0']
    with GraphProbe() as probe, NodeProcess('mcap_recorder', arguments, env) as recorder:
        follow_recorder(probe)
        yield probe, recorder
        code, _ = recorder.interrupt(timeout_s=20.0)
        assert code == 0, recorder.output()  # fail_on_loss:=true: nothing lost


def rig(env: dict[str, str]) -> NodeProcess:
    return NodeProcess(RIG, ['--ros-args', '-p', 'thread_priority:=0'], env)


def test_a_paused_and_resumed_rig_is_a_gap_caused_by_the_pause(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    bag = tmp_path / 'paused'
    with recording(bag, ros_env) as (probe, _), rig(ros_env):
        grows_by(probe, 500)
        assert trigger(probe, 'pause').startswith('paused')
        probe.spin_until(lambda: False, 2.5)  # the rig's diagnostics say `paused` meanwhile
        trigger(probe, 'resume')
        grows_by(probe, 500)
    custom = custom_data(bag)
    assert custom['loss.total'] == '0'
    assert yaml.safe_load(custom[f'gaps.{IMU_TOPIC}']) == {'paused': 1}
    assert int(custom['gaps.imu.samples_not_sent']) >= 2000  # the 2.5 s pause at 1 kHz
    assert yaml.safe_load(custom[f'publishers.{IMU_TOPIC}']).keys() == {f'/{RIG}'}


def test_a_restarted_rig_is_a_new_publisher_of_the_same_node(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    bag = tmp_path / 'restarted'
    with recording(bag, ros_env) as (probe, _):
        with rig(ros_env) as first:
            grows_by(probe, 500)
            code, _ = first.interrupt(timeout_s=20.0)
            assert code == 0, first.output()
        probe.spin_until(lambda: False, 1.0)
        with rig(ros_env):
            grows_by(probe, 500)
    custom = custom_data(bag)
    assert custom['loss.total'] == '0'
    assert yaml.safe_load(custom[f'gaps.{IMU_TOPIC}']) == {'restarted': 1}
    publishers = yaml.safe_load(custom[f'publishers.{IMU_TOPIC}'])
    assert list(publishers) == [f'/{RIG}']
    assert publishers[f'/{RIG}'] == int(custom[f'recorded.{IMU_TOPIC}'])


def test_a_foreign_imu_stamped_ahead_is_another_publisher_and_no_loss(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import Imu

    bag = tmp_path / 'intruded'
    with recording(bag, ros_env) as (probe, _), rig(ros_env):
        grows_by(probe, 5500)  # past the rig's first 5 s, in which an intruder would stop it
        intruder = probe.node.create_publisher(Imu, IMU_TOPIC, QoSProfile(depth=10))
        assert probe.spin_until(lambda: intruder.get_subscription_count() > 0, 20.0)
        message = Imu()
        ahead_ns = (time.time_ns() // 1_000_000 + 2000) * 1_000_000  # 2 s ahead, on the grid
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(ahead_ns, 1_000_000_000)
        intruder.publish(message)
        grows_by(probe, 2500)  # past the intruder's stamp
    custom = custom_data(bag)
    assert custom['loss.total'] == '0'
    assert yaml.safe_load(custom[f'gaps.{IMU_TOPIC}']) == {'another publisher': 1}
    publishers = yaml.safe_load(custom[f'publishers.{IMU_TOPIC}'])
    if 'unknown' not in publishers:  # Jazzy: no publisher GID in the message info
        assert publishers['/graph_probe'] == 1
    with Reader(bag) as reader:
        imu = sum(1 for c, _, _ in reader.messages() if c.topic == IMU_TOPIC)
    assert imu == int(custom[f'recorded.{IMU_TOPIC}'])
