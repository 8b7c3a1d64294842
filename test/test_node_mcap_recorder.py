"""`mcap_recorder` writes a rosbag2 bag with MCAP storage that independent readers decode."""

from __future__ import annotations

from pathlib import Path
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_support import GraphProbe, NodeProcess
from rosbags.rosbag2 import Reader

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
