"""repair_bag recovers bags cut off by a crash into bags that indexed readers open."""

from __future__ import annotations

import io
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time

from mcap.reader import make_reader
import pytest
from recording_support import (
    PERIOD_NS,
    START_NS,
    STORE,
    FullDisk,
    imu_bytes,
    scanned_messages,
    write_run,
)
from rosbags.rosbag2 import Reader, ReaderError
import yaml

from hoist_rig_sim import topics
from hoist_rig_sim.recording import BagWriter, RecordingError
from hoist_rig_sim.tools import repair_bag

SAMPLES = 20_000  # 20 s of a 1 kHz IMU, with a 100 Hz command beside it


def printed_counts(text: str) -> dict[str, int]:
    """The per-topic lines `  /topic  N` that repair_bag prints."""
    return {m[1]: int(m[2]) for m in re.finditer(r'^  (/\S+)\s+(\d+)$', text, re.MULTILINE)}


def crashed_copy(tmp_path: Path) -> Path:
    """The bag as a crash leaves it: metadata.yaml of the open, an MCAP file with no summary."""
    bag = write_run(tmp_path / 'run', SAMPLES, custom_data={'seed': 5}, chunk_size=64 * 1024)
    bag.flush()
    crashed = tmp_path / 'crashed'
    shutil.copytree(tmp_path / 'run', crashed)
    bag.close()
    (crashed / 'run_0.mcap').rename(crashed / 'crashed_0.mcap')
    text = (crashed / 'metadata.yaml').read_text().replace('run_0.mcap', 'crashed_0.mcap')
    (crashed / 'metadata.yaml').write_text(text)
    return crashed


def cut(bag: Path, fraction: float) -> None:
    (mcap,) = bag.glob('*.mcap')
    os.truncate(mcap, int(mcap.stat().st_size * fraction))


def read_back(bag: Path) -> tuple[dict[str, int], list[int]]:
    """Counts per topic and IMU log times by rosbags; mcap's indexed reader agrees."""
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        times = [t for c, t, _ in reader.messages() if c.topic == topics.IMU]
    indexed: dict[str, int] = {}
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as stream:
            mcap = make_reader(stream)
            summary = mcap.get_summary()
            assert summary is not None and summary.chunk_indexes, f'{path} has no index'
            for _, channel, _ in mcap.iter_messages():
                indexed[channel.topic] = indexed.get(channel.topic, 0) + 1
    assert indexed == {topic: n for topic, n in counts.items() if n}
    return counts, times


@pytest.mark.parametrize('fraction', [0.5, 0.9])
def test_a_bag_cut_off_is_recovered_up_to_its_last_complete_chunk(
    tmp_path: Path, fraction: float, capsys: pytest.CaptureFixture[str]
) -> None:
    crashed = crashed_copy(tmp_path)
    cut(crashed, fraction)
    with pytest.raises(ReaderError):
        Reader(crashed).open()  # what a user meets before the repair

    assert repair_bag.main([str(crashed), '--out', str(tmp_path / 'repaired')]) == 0
    printed = printed_counts(capsys.readouterr().out)
    counts, times = read_back(tmp_path / 'repaired')
    assert counts == printed
    recovered = printed[topics.IMU]
    assert times == [START_NS + k * PERIOD_NS for k in range(recovered)]  # a gapless prefix
    assert SAMPLES * fraction * 0.8 < recovered < SAMPLES * fraction
    assert printed[topics.EXCITER_COMMAND] == pytest.approx(recovered / 10, abs=2)
    info = yaml.safe_load((tmp_path / 'repaired' / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert info['message_count'] == sum(printed.values())
    assert info['custom_data']['seed'] == '5'  # the recording's context survives
    by_topic = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    (qos,) = by_topic[topics.EXCITER_COMMAND]['topic_metadata']['offered_qos_profiles']
    assert qos['reliability'] == 'best_effort'


def test_a_repair_in_place_keeps_the_cut_file(tmp_path: Path) -> None:
    crashed = crashed_copy(tmp_path)
    cut(crashed, 0.7)
    size = (crashed / 'crashed_0.mcap').stat().st_size
    assert repair_bag.main([str(crashed)]) == 0
    assert (crashed / 'crashed_0.mcap.cut').stat().st_size == size
    counts, _ = read_back(crashed)
    assert 0 < counts[topics.IMU] < SAMPLES


def test_a_split_bag_keeps_its_complete_files_and_repairs_the_cut_one(tmp_path: Path) -> None:
    bag = write_run(tmp_path / 'split', SAMPLES, split_duration_s=5.0)
    bag.flush()
    shutil.copytree(tmp_path / 'split', tmp_path / 'copy')
    bag.close()
    copy = tmp_path / 'copy'
    files = sorted(copy.glob('*.mcap'))
    last = max(files, key=lambda p: int(p.stem.split('_')[-1]))
    complete = [p for p in files if p != last]
    os.truncate(last, last.stat().st_size // 2)
    before = {p.name: p.read_bytes() for p in complete}
    report = repair_bag.repair_bag(copy, tmp_path / 'out')
    assert [f.complete for f in report.files] == [True] * len(complete) + [False]
    assert {p.name: (tmp_path / 'out' / p.name).read_bytes() for p in complete} == before
    _, times = read_back(tmp_path / 'out')
    assert times == [START_NS + k * PERIOD_NS for k in range(len(times))]
    assert 15_000 < len(times) < SAMPLES


WRITER = textwrap.dedent(
    """
    import sys
    from recording_support import START_NS, PERIOD_NS, imu_bytes
    from hoist_rig_sim import topics
    from hoist_rig_sim.recording import BagWriter

    bag = BagWriter(sys.argv[1], flush_interval_s=0.2)
    bag.add_topic(topics.IMU, 'sensor_msgs/msg/Imu')
    data = imu_bytes(0)
    k = 0
    while True:
        bag.write(topics.IMU, START_NS + k * PERIOD_NS, data)
        k += 1
    """
)


def test_a_writer_killed_with_sigkill_leaves_a_recoverable_bag(tmp_path: Path) -> None:
    bag = tmp_path / 'killed'
    here = Path(__file__).parent
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(here.parent), str(here)]))
    writer = subprocess.Popen([sys.executable, '-c', WRITER, str(bag)], env=env)
    try:
        deadline = time.monotonic() + 60.0
        while (
            not (bag / 'killed_0.mcap').exists() or scanned_messages(bag / 'killed_0.mcap') < 5000
        ):
            assert writer.poll() is None, 'the writer died'
            assert time.monotonic() < deadline, 'the writer never wrote 5000 messages'
            time.sleep(0.05)
        on_disk = scanned_messages(bag / 'killed_0.mcap')
    finally:
        writer.send_signal(signal.SIGKILL)
        writer.wait()
    report = repair_bag.repair_bag(bag, tmp_path / 'out')
    assert report.counts[topics.IMU] >= on_disk
    counts, times = read_back(tmp_path / 'out')
    assert counts[topics.IMU] == report.counts[topics.IMU]
    assert times == [START_NS + k * PERIOD_NS for k in range(len(times))]


def test_what_was_written_before_the_disk_filled_up_is_recovered(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = BagWriter(
        tmp_path / 'full',
        chunk_size=8 * 1024,
        opener=lambda path: io.BufferedWriter(FullDisk(path, 60_000), buffer_size=1024),
    )
    bag.add_topic(topics.IMU, 'sensor_msgs/msg/Imu')
    with pytest.raises(RecordingError, match='disk is full'):
        for k in range(20_000):
            bag.write(topics.IMU, START_NS + k * PERIOD_NS, imu_bytes(k))
        bag.close()
    on_disk = scanned_messages(tmp_path / 'full' / 'full_0.mcap')
    assert repair_bag.main([str(tmp_path / 'full'), '--out', str(tmp_path / 'out')]) == 0
    printed = printed_counts(capsys.readouterr().out)
    assert printed[topics.IMU] >= on_disk > 0
    counts, _ = read_back(tmp_path / 'out')
    assert counts == printed
    ys = []
    with Reader(tmp_path / 'out') as reader:
        for connection, _, raw in reader.messages():
            ys.append(STORE.deserialize_cdr(raw, connection.msgtype).linear_acceleration.y)
    assert ys == [pytest.approx(0.001 * k) for k in range(len(ys))]


def test_nothing_recoverable_exits_1_and_usage_errors_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / 'empty'
    with BagWriter(empty, fsync=False) as bag:
        bag.add_topic(topics.IMU, 'sensor_msgs/msg/Imu')
    assert repair_bag.main([str(empty), '--out', str(tmp_path / 'e')]) == 1
    assert 'no complete message' in capsys.readouterr().err

    garbage = tmp_path / 'garbage'
    garbage.mkdir()
    (garbage / 'garbage_0.mcap').write_bytes(b'\0' * 4096)
    assert repair_bag.main([str(garbage), '--out', str(tmp_path / 'g')]) == 1
    assert 'not an MCAP file' in capsys.readouterr().err

    assert repair_bag.main([str(tmp_path / 'missing')]) == 2
    assert 'does not exist' in capsys.readouterr().err
    assert repair_bag.main([str(empty), '--out', str(garbage)]) == 2
    assert 'exists already' in capsys.readouterr().err
    assert repair_bag.main([]) == 2
