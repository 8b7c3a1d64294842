"""Throughput and CPU of mcap_recorder, measured side by side in one run.

Run from a sourced checkout (the installed executables are used, as `ros2 run` finds them),
alone on the machine's real-time lock:

    . ./env.sh && flock /tmp/hoist_rt.lock python bench/bench_recorder.py [--rate 20000]
        [--duration 30] [--rig-duration 30]

1. A plain Python loop `x += i * 0.5`: ns per iteration (how fast this machine is).
2. Flood: a publisher process sends sensor_msgs/Imu (serialised, reliable) at --rate for
   --duration s, stamped exactly 1/rate apart, into `mcap_recorder` (topics:=[imu]). The
   messages are counted from the bag afterwards, and the stamps checked for gaps; the
   recorder's CPU (all threads, /proc/<pid>/stat) over the flood. The same flood into a bare
   rclpy subscriber that takes raw messages in a loop (the floor of what rclpy costs), and into
   an rclpy executor callback subscriber (what the recorder avoids).
3. The rig at its own rates: rig_simulator in real time, signal_generator and vfd_controller,
   with mcap_recorder recording every rig topic for --rig-duration s: its CPU and the loss it
   wrote into the bag; beside it a bare raw-take subscriber to the same topics.

Every process started here runs in its own session and is ended by its pid. The ROS domain is
locked like the test suite's, so the bench never shares a domain with a test.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from _support import Process, node_command, python_loop_ns
from ros_support import acquire_domain

TOPIC = '/hoist/sensor/imu'  # the recorder checks this topic's stamp spacing
START_NS = 1_700_000_000_000_000_000
# The flood's writer sends from Fast DDS's own thread: a synchronous publish from Python costs
# 50-100 us here (the shared-memory delivery in the caller), too slow for 20 000/s.
PUBLISHER_ENV = {'RMW_FASTRTPS_PUBLICATION_MODE': 'ASYNCHRONOUS'}
RECEIVERS = (  # key, receiver, take thread priority, row name
    ('recorder', 'recorder', 0, 'mcap_recorder (counted from the bag)'),
    ('recorder-fifo', 'recorder', 50, 'mcap_recorder thread_priority:=50'),
    ('raw', 'raw', 0, 'bare rclpy raw-take loop'),
    ('callbacks', 'callbacks', 0, 'bare rclpy executor callback per message'),
)
RIG_TOPICS = [
    '/hoist/motor/speed_command',
    '/hoist/exciter/command',
    '/hoist/sensor/imu',
    '/hoist/drive/joint_states',
    '/hoist/rope/state',
]


# -- the roles run in their own processes ----------------------------------------------------


def role_publisher(rate: float, duration: float, subscribers: int) -> None:
    """Publish rate x duration serialised Imu messages stamped exactly 1/rate apart."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.qos import QoSProfile
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import Imu

    store = get_typestore(Stores.ROS2_JAZZY)
    template = store.types['sensor_msgs/msg/Imu']
    header = store.types['std_msgs/msg/Header']
    stamp_type = store.types['builtin_interfaces/msg/Time']
    vector = store.types['geometry_msgs/msg/Vector3']
    quaternion = store.types['geometry_msgs/msg/Quaternion']
    import numpy as np

    message = template(
        header(stamp_type(0, 0), 'sensor'),
        quaternion(0.0, 0.0, 0.0, 1.0),
        np.array([-1.0] + [0.0] * 8),
        vector(0.0, 0.0, 0.0),
        np.array([-1.0] + [0.0] * 8),
        vector(9.81, 0.01, 0.0),
        np.zeros(9),
    )
    data = bytearray(store.serialize_cdr(message, 'sensor_msgs/msg/Imu'))
    rclpy.init()
    node = rclpy.create_node('bench_flood')
    publisher = node.create_publisher(Imu, TOPIC, QoSProfile(depth=int(rate)))
    while publisher.get_subscription_count() < subscribers:
        time.sleep(0.05)
    time.sleep(1.0)  # discovery settles on both sides
    print(json.dumps({'event': 'start'}), flush=True)
    count = round(rate * duration)
    period_ns = round(1e9 / rate)
    batch = max(1, round(rate / 1000))  # one batch per ms
    start = time.monotonic_ns()
    sent = failed = 0
    slowest_ns = 0
    first_error = ''
    for k in range(count):
        stamp = START_NS + k * period_ns
        data[4:12] = (stamp // 1_000_000_000).to_bytes(4, 'little', signed=True) + (
            stamp % 1_000_000_000
        ).to_bytes(4, 'little')
        before = time.monotonic_ns()
        try:
            publisher.publish(bytes(data))
            sent += 1
        except RCLError as error:  # the writer could not store or send the sample
            failed += 1
            first_error = first_error or str(error).splitlines()[0]
            if failed > 50:
                break
        slowest_ns = max(slowest_ns, time.monotonic_ns() - before)
        if k % batch == batch - 1:
            due = start + (k + 1) * period_ns
            delay = due - time.monotonic_ns()
            if delay > 0:
                time.sleep(delay / 1e9)
    elapsed = (time.monotonic_ns() - start) / 1e9
    print(
        json.dumps(
            {
                'sent': sent,
                'failed': failed,
                'error': first_error,
                'publish_s': elapsed,
                'slowest_s': slowest_ns / 1e9,
            }
        ),
        flush=True,
    )
    time.sleep(3.0)  # reliable delivery of the tail
    node.destroy_node()
    rclpy.try_shutdown()


def _wait_for_publishers(node: object, topics: list[str]) -> dict[str, list[str]]:
    """Topic -> types once every topic has a publisher (its type and reliability are known)."""
    while True:
        known = dict(node.get_topic_names_and_types())  # type: ignore[attr-defined]
        if all(t in known for t in topics):
            return known
        time.sleep(0.1)


def role_subscriber(topics: list[str], callbacks: bool) -> None:
    """Count messages until SIGINT: raw takes in a loop, or one executor callback each."""
    import importlib

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from hoist_rig_sim.nodes._polled import PolledCallbackGroup

    rclpy.init()
    node = rclpy.create_node('bench_subscriber')
    counts = dict.fromkeys(topics, 0)
    subscriptions = []
    try:
        known = _wait_for_publishers(node, topics)
    except KeyboardInterrupt:
        print(json.dumps(counts), flush=True)
        raise SystemExit(1) from None
    for topic in topics:
        package, _, name = known[topic][0].split('/')
        cls = getattr(importlib.import_module(f'{package}.msg'), name)
        offers = node.get_publishers_info_by_topic(topic)
        reliable = all(o.qos_profile.reliability == ReliabilityPolicy.RELIABLE for o in offers)
        qos = QoSProfile(
            depth=10000,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        )

        def counted(_: object, t: str = topic) -> None:
            counts[t] += 1

        if callbacks:
            node.create_subscription(cls, topic, counted, qos, raw=True)
        else:
            subscription = node.create_subscription(
                cls, topic, counted, qos, callback_group=PolledCallbackGroup()
            )
            subscriptions.append((topic, cls, subscription.handle))
    try:
        if callbacks:
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            executor.spin()
        while True:
            for topic, cls, handle in subscriptions:
                while True:
                    with handle:
                        message = handle.take_message(cls, True)
                    if message is None:
                        break
                    counts[topic] += 1
            time.sleep(0.005)  # the recorder's TAKE_PERIOD_S: one pass every 5 ms
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        print(json.dumps(counts), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()


# -- the measurements ----------------------------------------------------------------------


def bag_figures(bag: Path, topic: str) -> dict[str, object]:
    """Messages of `topic` counted in the bag, the stamp gaps, and the recorder's custom_data."""
    from mcap.reader import make_reader
    import yaml

    from hoist_rig_sim.recording.loss import StampGaps, cdr_header_stamp_ns

    stamps = []
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as stream:
            for _, _, message in make_reader(stream).iter_messages(topics=[topic]):
                stamp = cdr_header_stamp_ns(message.data)
                if stamp is not None:
                    stamps.append(stamp)
    count = len(stamps)
    gaps = StampGaps()  # in stamp order: a retransmitted sample is logged when it arrived
    for stamp in sorted(stamps):
        gaps.observe(stamp)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {
        'count': count,
        'stamp_lost': gaps.lost,
        'repeated': gaps.out_of_order,
        'custom': info.get('custom_data') or {},
    }


def flood(
    rate: float, duration: float, receiver: str, folder: Path, priority: int = 0
) -> dict[str, object]:
    """One flood of rate x duration Imu messages into the recorder or a bare subscriber."""
    bag = folder / f'flood_{receiver}_{priority}'
    if receiver == 'recorder':
        parameters = {'bag_path': str(bag), 'topics': [TOPIC], 'imu.rate': rate}
        parameters['thread_priority'] = priority
        command = node_command('mcap_recorder', parameters)
    else:
        command = [sys.executable, __file__, '--role', 'subscriber', '--topics', TOPIC]
        if receiver == 'callbacks':
            command.append('--callbacks')
    listener = Process(command, capture=True)
    publisher = Process(
        [
            *(sys.executable, __file__, '--role', 'publisher', '--rate', str(rate)),
            *('--duration', str(duration), '--subscribers', '1'),
        ],
        capture=True,
        env=PUBLISHER_ENV,
    )
    assert publisher.popen.stdout is not None
    started = publisher.popen.stdout.readline()  # after discovery: the receiver has started
    if not started:
        raise RuntimeError(f'the publisher failed: {publisher.stop()[2]}')
    cpu_start, wall_start = listener.cpu_seconds(), time.monotonic()
    line = publisher.popen.stdout.readline()
    if not line:
        raise RuntimeError(f'the publisher failed: {publisher.stop()[2][-3000:]}')
    sent = json.loads(line)
    cpu = listener.cpu_seconds() - cpu_start
    wall = time.monotonic() - wall_start
    publisher.popen.wait(timeout=60.0)
    code, listener_out, _ = listener.stop()
    figures: dict[str, object] = {
        'sent': sent['sent'],
        'failed': sent['failed'],
        'slowest_s': sent['slowest_s'],
        'error': sent['error'],
        'publish_rate': sent['sent'] / sent['publish_s'],
        'cpu_percent': 100.0 * cpu / wall,
        'exit_code': code,
    }
    if receiver == 'recorder':
        figures.update(bag_figures(bag, TOPIC))
    else:
        figures['count'] = json.loads(listener_out.strip().splitlines()[-1])[TOPIC]
    return figures


def rig(duration: float, folder: Path) -> dict[str, object]:
    """The rig in real time with the recorder and a bare raw-take subscriber beside it."""
    bag = folder / 'rig'
    nodes = [
        Process(node_command('rig_simulator', {})),
        Process(node_command('signal_generator', {})),
        Process(node_command('vfd_controller', {'cycles': 100000})),
    ]
    recorder = Process(node_command('mcap_recorder', {'bag_path': str(bag)}), capture=True)
    bare = Process(
        [sys.executable, __file__, '--role', 'subscriber', '--topics', *RIG_TOPICS], capture=True
    )
    try:
        time.sleep(10.0)  # start-up and discovery
        recorder_cpu, bare_cpu = recorder.cpu_seconds(), bare.cpu_seconds()
        threads = recorder.thread_cpu_seconds()
        start = time.monotonic()
        time.sleep(duration)
        wall = time.monotonic() - start
        recorder_cpu = (recorder.cpu_seconds() - recorder_cpu) / wall
        bare_cpu = (bare.cpu_seconds() - bare_cpu) / wall
        threads = {
            name: (seconds - threads.get(name, 0.0)) / wall
            for name, seconds in recorder.thread_cpu_seconds().items()
        }
    finally:
        code, _, recorder_err = recorder.stop()
        _, bare_out, bare_err = bare.stop()
        for node in nodes:
            node.stop()
    figures = bag_figures(bag, '/hoist/sensor/imu')
    custom = figures['custom']
    assert isinstance(custom, dict)
    if not bare_out.strip():
        raise RuntimeError(f'the bare subscriber printed nothing: {bare_err[-2000:]}')
    received = json.loads(bare_out.strip().splitlines()[-1])
    return {
        'recorder_cpu_percent': 100.0 * recorder_cpu,
        'recorder_threads': ', '.join(
            f'{name} {100.0 * share:.1f}'
            for name, share in sorted(threads.items(), key=lambda item: -item[1])
            if share >= 0.001
        ),
        'bare_cpu_percent': 100.0 * bare_cpu,
        'imu_recorded': figures['count'],
        'imu_stamp_lost': figures['stamp_lost'],
        'loss_total': custom.get('loss.total', '?'),
        'recorded_rate': sum(int(v) for k, v in custom.items() if k.startswith('recorded.'))
        / max(1e-9, float(duration) + 10.0),
        'bare_received': sum(received.values()),
        'exit_code': code,
        'recorder_log_tail': recorder_err.strip().splitlines()[-3:],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rate', type=float, default=20000.0, help='flood rate (msg/s)')
    parser.add_argument('--duration', type=float, default=30.0, help='flood length (s)')
    parser.add_argument('--rig-duration', type=float, default=30.0, help='rig run (s)')
    parser.add_argument('--parts', nargs='+', choices=('flood', 'rig'), default=['flood', 'rig'])
    parser.add_argument(
        '--receivers',
        nargs='+',
        choices=[name for name, _, _, _ in RECEIVERS],
        default=[name for name, _, _, _ in RECEIVERS],
        help='what the flood goes into (default: all)',
    )
    parser.add_argument(
        '--busy',
        type=int,
        default=0,
        help='processes `while True: pass` running through the whole bench (a busy core each)',
    )
    parser.add_argument('--role', choices=('publisher', 'subscriber'), help=argparse.SUPPRESS)
    parser.add_argument('--subscribers', type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument('--topics', nargs='+', default=[TOPIC], help=argparse.SUPPRESS)
    parser.add_argument('--callbacks', action='store_true', help=argparse.SUPPRESS)
    options = parser.parse_args()
    if options.role == 'publisher':
        role_publisher(options.rate, options.duration, options.subscribers)
        return
    if options.role == 'subscriber':
        role_subscriber(options.topics, options.callbacks)
        return
    os.environ['ROS_DOMAIN_ID'] = str(acquire_domain()[0])  # held until the bench exits
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

    busy = [Process([sys.executable, '-c', 'while True: pass']) for _ in range(options.busy)]
    try:
        rows = measure(options)
    finally:
        for loop in busy:
            loop.stop()
    width = max(len(name) for name, _ in rows)
    print(f'| {"measurement":{width}} | value |')
    print(f'| {"-" * width} | ----- |')
    for name, value in rows:
        print(f'| {name:{width}} | {value} |')


def flood_text(receiver: str, f: dict[str, object]) -> str:
    """One flood's figures, from both ends: what the publisher saw and what arrived."""
    text = (
        f'{f["count"]} of {f["sent"]} ({f["publish_rate"]:.0f} msg/s sent), '
        f'CPU {f["cpu_percent"]:.0f} % of a core'
    )
    if receiver.startswith('recorder'):
        custom = f['custom']
        assert isinstance(custom, dict)
        text += (
            f'; bag: missing from the stamps {f["stamp_lost"]}, repeated {f["repeated"]}; '
            f'recorder: loss.total {custom.get("loss.total", "?")}, '
            f'imu samples_lost {custom.get("loss.imu.samples_lost", "?")}, '
            f'largest gap {float(custom.get("loss.imu.largest_gap_s", "nan")) * 1e3:.1f} ms, '
            f'exit {f["exit_code"]}'
        )
    text += f'; publisher: slowest publish {float(f["slowest_s"]) * 1e3:.1f} ms'  # type: ignore[arg-type]
    if f['failed']:
        text += f', {f["failed"]} publishes failed ({f["error"]})'
    return text


def measure(options: argparse.Namespace) -> list[tuple[str, str]]:
    """Every part asked for; one row per figure."""
    rows: list[tuple[str, str]] = [
        ('Python loop `x += i * 0.5`', f'{python_loop_ns():.0f} ns per iteration'),
    ]
    if options.busy:
        rows.append(('busy loops beside the bench', f'{options.busy} (`while True: pass`)'))
    with tempfile.TemporaryDirectory(prefix='bench_recorder_') as folder:
        if 'flood' in options.parts:
            rate, duration = options.rate, options.duration
            for key, receiver, priority, name in RECEIVERS:
                if key not in options.receivers:
                    continue
                print(f'flood into {name} ...', file=sys.stderr, flush=True)
                f = flood(rate, duration, receiver, Path(folder), priority)
                rows.append(
                    (f'flood {rate:.0f} Imu/s x {duration:.0f} s -> {name}', flood_text(key, f))
                )
        if 'rig' in options.parts:
            print('the rig with the recorder ...', file=sys.stderr, flush=True)
            r = rig(options.rig_duration, Path(folder))
            rows.append(
                (
                    f'rig at its own rates ({options.rig_duration:.0f} s): mcap_recorder',
                    f'CPU {r["recorder_cpu_percent"]:.1f} % of a core (target <= 20 %), '
                    f'~{r["recorded_rate"]:.0f} msg/s, loss.total {r["loss_total"]}, '
                    f'IMU {r["imu_recorded"]} recorded, stamp gaps {r["imu_stamp_lost"]}',
                )
            )
            rows.append(
                ('rig at its own rates: mcap_recorder per thread (%)', r['recorder_threads'])
            )
            rows.append(
                (
                    'rig at its own rates: bare rclpy raw-take subscriber, same topics',
                    f'CPU {r["bare_cpu_percent"]:.1f} % of a core, {r["bare_received"]} messages',
                )
            )
    return rows


if __name__ == '__main__':
    main()
