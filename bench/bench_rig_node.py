"""Speed and timing of the rig_simulator node, measured side by side in one run.

Run from a sourced checkout (the installed executables are used, as `ros2 run` finds them):

    . ./env.sh && python bench/bench_rig_node.py [--duration 600] [--afap-duration 10]

1. ROS-free cost of `RigSimulation.step_sample` in this process (n = 4 and n = 16).
2. As fast as possible (real_time_factor 0), n = 4 and n = 16: the node's own measure of
   simulated seconds per wall second (diagnostics `achieved_real_time_factor`, everything
   published), without a subscriber and with an IMU subscriber in another process.
3. Real time (real_time_factor 1, n = 4) for --duration seconds with signal_generator and
   vfd_controller driving it: the lag from each IMU sample's stamp to its arrival in this
   process (p50, p99, max), the drift of the stamps against the wall clock, the node's CPU use
   (/proc/<pid>/stat), its late (caught-up) samples; and, for reference, the same lag for a
   bare rclpy publisher on a 1 ms timer that stamps with now() (--reference-duration s), and
   its CPU; and how far the system clock was stepped meanwhile (NTP or a VM's host sync: every
   lag above is measured against it, stamps follow the monotonic clock). With --recorder,
   mcap_recorder records every rig topic in its own process beside the rig: the lag from each
   IMU stamp to its receive time in the recorder's bag, the samples kept.

4. Floods (--parts flood): the same real-time rig while another process floods the speed command
   topic at --flood-rate msg/s (default 20 000): IMU lag p99, samples lost, node CPU, and the
   node's refusal counts (flood limit) and DDS losses.
5. References measured in the same run: a plain Python loop's ns per iteration, and a bare
   rclpy publisher publishing serialized Imu as fast as it can to the same kind of subscriber
   (messages per second received) beside the rig's IMU messages per second as fast as possible;
   and, per real-time run, the floor of any Python rig: a bare paced thread that only takes the
   rig's commands and publishes its messages (no model), with the recorder as its reader.

Every process started here runs in its own session and is ended by its pid. The ROS domain is
locked like the test suite's (test/conftest.py), so a bench never shares a domain with a test.
"""

from __future__ import annotations

import argparse
from array import array
import math
import os
from pathlib import Path
import shutil
import struct
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from _support import Process, node_command, python_loop_ns
from ros_support import acquire_domain

from hoist_rig_sim.nodes._polled import PolledCallbackGroup

_STAMP = struct.Struct('<iI')


# -- the measuring participant -------------------------------------------------------------


class Listener:
    """A second process's subscriber: IMU arrival lags, stamps, and the simulator's diagnostics.

    With raw (the default) the IMU subscription is read as a recorder reads it: raw takes in a
    loop every 0.2 ms, no executor callback per message (arrival = the take, up to 0.2 ms after
    the middleware had it); without, one executor callback per message (what a plain rclpy
    node pays: on a loaded 2-core machine it falls behind a 1 kHz stream).
    """

    POLL_S = 0.0002
    SPIN_S = 0.05

    def __init__(
        self, *, imu: bool, imu_topic: str = '/hoist/sensor/imu', raw: bool = True
    ) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_listener', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.recording = False
        self._next_spin_s = 0.0
        self.stamps = array('q')
        self.arrivals = array('q')
        self.count = 0
        self.max_stamp_ns = 0
        self.diagnostics: list[dict[str, str]] = []
        from diagnostic_msgs.msg import DiagnosticArray

        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self._raw = None
        if imu:
            from sensor_msgs.msg import Imu

            group = PolledCallbackGroup() if raw else None
            subscription = self.node.create_subscription(
                Imu, imu_topic, self._on_imu, 1000 if raw else 100, callback_group=group
            )
            if raw:
                self._raw = subscription
                self._imu_type = Imu

    def _take_raw(self) -> None:
        """Take every queued IMU message as bytes; the stamp is at bytes 4..12 (CDR LE)."""
        subscription = self._raw
        assert subscription is not None
        handle = subscription.handle
        unpack = _STAMP.unpack_from
        while True:
            with handle:
                taken = handle.take_message(self._imu_type, True)
            if taken is None:
                return
            arrival = time.time_ns()
            sec, nanosec = unpack(taken[0], 4)
            stamp_ns = sec * 1_000_000_000 + nanosec
            self.count += 1
            self.max_stamp_ns = max(self.max_stamp_ns, stamp_ns)
            if self.recording:
                self.stamps.append(stamp_ns)
                self.arrivals.append(arrival)

    def _on_imu(self, message: object) -> None:
        arrival = time.time_ns()
        stamp = message.header.stamp  # type: ignore[attr-defined]
        stamp_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        self.count += 1
        self.max_stamp_ns = max(self.max_stamp_ns, stamp_ns)
        if self.recording:
            self.stamps.append(stamp_ns)
            self.arrivals.append(arrival)

    def _on_diagnostics(self, message: object) -> None:
        for status in message.status:  # type: ignore[attr-defined]
            if status.name == '/rig_simulator':
                self.diagnostics.append({item.key: item.value for item in status.values})

    def _once(self) -> None:
        if self._raw is None:
            self.executor.spin_once(timeout_sec=0.05)
            return
        self._take_raw()
        now = time.monotonic()
        if now >= self._next_spin_s:  # diagnostics (1 Hz): an executor pass costs far more
            self._next_spin_s = now + self.SPIN_S  # than a take, so not on every 0.2 ms pass
            self.executor.spin_once(timeout_sec=0.0)
        time.sleep(self.POLL_S)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self._once()

    def wait_for(self, condition: object, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while not condition() and time.monotonic() < end:  # type: ignore[operator]
            self._once()
        return bool(condition())  # type: ignore[operator]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


# -- measurements --------------------------------------------------------------------------


def step_cost_us(modes: int, samples: int = 20_000) -> float:
    """ROS-free cost of one RigSimulation sample (us), best of three loops."""
    from hoist_rig_sim.rig import RigConfig, RigSimulation

    rig = RigSimulation(RigConfig.from_flat({'model.modes': modes, 'initial_length': 2.8}))
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        for k in range(samples):
            setpoint = 60.0 if (k // 2000) % 2 else -60.0
            command = 5e-4 * math.sin(math.pi * k * 1e-3)
            rig.step_sample(motor_setpoint=setpoint, exciter_command=command, command_age=0.0)
        best = min(best, (time.perf_counter() - start) / samples)
    return best * 1e6


def as_fast_as_possible(
    modes: int, seconds: float, *, subscriber: bool
) -> tuple[float, float, float]:
    """Real-time factor achieved, us per sample, IMU msg/s received (0 without a subscriber).

    The factor is the node's own diagnostics figure, the mean over the window.
    """
    parameters = {'real_time_factor': 0.0, 'model.modes': modes, 'initial_length': 2.8}
    node = Process(node_command('rig_simulator', parameters))
    listener = Listener(imu=subscriber)
    try:
        if not listener.wait_for(lambda: len(listener.diagnostics) >= 2, 60.0):
            raise RuntimeError('rig_simulator did not report')
        first = len(listener.diagnostics)
        received = received_rate(listener, seconds)
        window = listener.diagnostics[first:]
        factors = [float(values['achieved_real_time_factor']) for values in window]
    finally:
        listener.close()
        node.stop()
    factor = float(np.mean(factors))
    return factor, 1e3 / factor, received  # 1 ms of simulated time per sample at 1 kHz


BARE_AFAP_PUBLISHER = """
import sys, time
import rclpy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu
rclpy.init()
node = rclpy.create_node('bare_afap_publisher')
publisher = node.create_publisher(Imu, '/bench/bare_imu', 100)
data = serialize_message(Imu())
try:
    while True:
        for _ in range(100):
            publisher.publish(data)
        time.sleep(0)
except KeyboardInterrupt:
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


def received_rate(listener: Listener, seconds: float) -> float:
    """Messages per second the listener's IMU subscription received over `seconds`."""
    start_count, start = listener.count, time.monotonic()
    listener.spin(seconds)
    return (listener.count - start_count) / (time.monotonic() - start)


def bare_afap(seconds: float) -> float:
    """The reference: a bare rclpy publisher of serialized Imu in a loop; received msg/s."""
    publisher = Process([sys.executable, '-c', BARE_AFAP_PUBLISHER])
    listener = Listener(imu=True, imu_topic='/bench/bare_imu')
    try:
        if not listener.wait_for(lambda: listener.count > 100, 60.0):
            raise RuntimeError('no samples from the bare publisher')
        return received_rate(listener, seconds)
    finally:
        listener.close()
        publisher.stop()


FLOODER = """
import sys, time
import rclpy
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64
rate, out = float(sys.argv[1]), sys.argv[2]
rclpy.init()
node = rclpy.create_node('bench_flooder')
publisher = node.create_publisher(Float64, '/hoist/motor/speed_command', 10)
data = serialize_message(Float64(data=10.0))
sent, start = 0, time.monotonic()
try:
    while True:
        due = int((time.monotonic() - start) * rate)
        while sent < due:
            publisher.publish(data)
            sent += 1
        time.sleep(0.0005)
except KeyboardInterrupt:
    pass
finally:
    with open(out, 'w') as file:
        file.write(f'{sent} {time.monotonic() - start}')
    node.destroy_node()
    rclpy.try_shutdown()
"""


def lag_figures(stamps: array, arrivals: array) -> dict[str, float]:
    """Lag percentiles (ms), drift (ppm and ms over the run), losses."""
    stamp = np.frombuffer(stamps, dtype=np.int64)
    arrival = np.frombuffer(arrivals, dtype=np.int64)
    lag_ms = (arrival - stamp) / 1e6
    elapsed_s = (arrival - arrival[0]) / 1e9
    # Drift: the fastest arrival of each second follows the stamps' clock; fit it over the run.
    seconds = elapsed_s.astype(int)
    floor = np.full(seconds[-1] + 1, np.inf)
    np.minimum.at(floor, seconds, lag_ms)
    seen = np.isfinite(floor)
    slope = np.polyfit(np.flatnonzero(seen), floor[seen], 1)[0] if seen.sum() > 1 else 0.0
    tenth = max(1, len(lag_ms) // 10)
    expected = (stamp.max() - stamp.min()) // 1_000_000 + 1
    return {
        'p50': float(np.percentile(lag_ms, 50)),
        'p99': float(np.percentile(lag_ms, 99)),
        'max': float(lag_ms.max()),
        'drift_ppm': float(slope * 1e3),  # ms per s -> 1e-3 -> ppm
        'median_first_tenth': float(np.median(lag_ms[:tenth])),
        'median_last_tenth': float(np.median(lag_ms[-tenth:])),
        'received': float(len(lag_ms)),
        'expected': float(expected),
        'span_s': float(elapsed_s[-1]),
    }


def recorder_lags(bag: Path) -> dict[str, float]:
    """Lag (ms) from each IMU stamp to its receive time in mcap_recorder's bag; samples kept."""
    from hoist_rig_sim.analysis.bag_reader import read_raw

    raw = read_raw(bag, topics={'/hoist/sensor/imu'}, allow_truncated=True).topics
    imu = raw.get('/hoist/sensor/imu')
    if imu is None or not imu.data:
        return {}
    stamps = np.array([_stamp_ns(data) for data in imu.data], dtype=np.int64)
    lag_ms = (np.array(imu.log_time_ns, dtype=np.int64) - stamps) / 1e6
    unique = np.unique(stamps)
    gaps = np.flatnonzero(np.diff(unique) > 1_500_000)
    first_gap_s = (unique[gaps[0]] - unique[0]) / 1e9 if len(gaps) else -1.0
    return {
        'first_gap_s': float(first_gap_s),
        'p50': float(np.percentile(lag_ms, 50)),
        'p99': float(np.percentile(lag_ms, 99)),
        'max': float(lag_ms.max()),
        'max_at_s': float((stamps[np.argmax(lag_ms)] - unique[0]) / 1e9),
        'kept': float(len(unique)),
        'expected': float((unique[-1] - unique[0]) // 1_000_000 + 1),
    }


def system_minus_monotonic_ns() -> int:
    """CLOCK_REALTIME - CLOCK_MONOTONIC (ns): it changes only when the system clock is stepped."""
    return time.time_ns() - time.monotonic_ns()


def _stamp_ns(data: bytes) -> int:
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def real_time(
    seconds: float,
    thread_priority: int,
    *,
    flood_rate: float = 0.0,
    samples_per_wakeup: int = 1,
    recorder: bool = False,
    subscriber: bool = True,
    other_threads_priority: int = 0,
) -> dict[str, float]:
    """The rig in real time, driven by signal_generator and vfd_controller (or a flood).

    With `recorder`, mcap_recorder records every rig topic in its own process beside it; without
    `subscriber`, this process takes no IMU messages (the recorder is the rig's only reader).
    """
    parameters = {
        'thread_priority': thread_priority,
        'samples_per_wakeup': samples_per_wakeup,
        'other_threads_priority': other_threads_priority,
    }
    node = Process(node_command('rig_simulator', parameters))
    bag = Path(f'/tmp/bench_rig_node_{os.getpid()}_bag')
    recording = (
        Process(node_command('mcap_recorder', {'bag_path': str(bag)})) if recorder else None
    )
    signal_generator = Process(node_command('signal_generator', {}))
    flood_out = Path(f'/tmp/bench_flood_{os.getpid()}.txt')
    if flood_rate:
        controller = Process([sys.executable, '-c', FLOODER, str(flood_rate), str(flood_out)])
    else:
        controller = Process(node_command('vfd_controller', {'cycles': 100000}))
    listener = Listener(imu=subscriber)
    try:
        started = (lambda: listener.count > 1000) if subscriber else (lambda: listener.diagnostics)
        if not listener.wait_for(started, 60.0):
            raise RuntimeError('no IMU samples from rig_simulator')
        listener.spin(2.0)  # the controller starts, discovery settles
        cpu_start, wall_start = node.cpu_seconds(), time.monotonic()
        system_start = node.system_seconds()
        threads_start = node.thread_cpu_seconds()
        clock_offset_ns = system_minus_monotonic_ns()
        listener.recording = True
        listener.spin(seconds)
        listener.recording = False
        clock_step_ns = system_minus_monotonic_ns() - clock_offset_ns
        wall = time.monotonic() - wall_start
        cpu = (node.cpu_seconds() - cpu_start) / wall
        system = (node.system_seconds() - system_start) / wall
        threads = {
            name: (seconds_now - threads_start.get(name, 0.0)) / wall
            for name, seconds_now in node.thread_cpu_seconds().items()
        }
        last = listener.diagnostics[-1]
    finally:
        listener.close()
        for process in (controller, signal_generator, node):
            process.stop()
        if recording is not None:
            recording.stop()
    figures = lag_figures(listener.stamps, listener.arrivals) if subscriber else {'span_s': wall}
    if recording is not None:
        figures |= {f'recorder_{key}': value for key, value in recorder_lags(bag).items()}
        shutil.rmtree(bag, ignore_errors=True)
    figures['cpu_percent'] = 100.0 * cpu
    figures['system_percent'] = 100.0 * system
    figures['clock_step_ms'] = clock_step_ns / 1e6
    figures['late_samples'] = float(last['late_samples_total'])
    figures['node_lag_max_ms'] = float(last['lag_max_ms_total'])
    figures['drive_moving'] = float(last['drive_state'] == 'running')
    figures['scheduling'] = last['stepping_thread_scheduling']  # type: ignore[assignment]
    busiest = sorted(threads.items(), key=lambda item: -item[1])[:4]
    figures['threads'] = ', '.join(  # type: ignore[assignment]
        f'{name} {100 * share:.1f} %' for name, share in busiest
    )
    figures['refused_flood'] = float(last['refused_speed_flood'])
    figures['accepted'] = float(last['speed_commands_accepted'])
    figures['lost_commands'] = float(last['lost_speed_commands'])
    if flood_rate and flood_out.exists():
        sent, span = flood_out.read_text().split()
        figures['flood_sent_rate'] = int(sent) / float(span)
        flood_out.unlink()
    return figures


BARE_PUBLISHER = """
import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import Imu
rclpy.init()
node = rclpy.create_node('bare_publisher')
publisher = node.create_publisher(Imu, '/bench/bare_imu', 10)
message = Imu()
def tick():
    message.header.stamp = node.get_clock().now().to_msg()
    publisher.publish(message)
node.create_timer(0.001, tick)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


FLOOR_PUBLISHER = """
import os, struct, sys, threading, time
import rclpy
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray
batch = int(sys.argv[1])
rclpy.init()
node = rclpy.create_node('floor_publisher')
imu = node.create_publisher(Imu, '/hoist/sensor/imu', QoSProfile(depth=5000)).handle
joint = node.create_publisher(JointState, '/hoist/joint_states', QoSProfile(depth=500)).handle
rope = node.create_publisher(Float64MultiArray, '/hoist/rope/state', QoSProfile(depth=500)).handle
takes = [
    node.create_subscription(Float64, topic, lambda message: None, QoSProfile(depth=10)).handle
    for topic in ('/hoist/exciter/command', '/hoist/motor/speed_command')
]
imu_message = Imu()
imu_message.header.frame_id = 'rope_sensor'
imu_bytes = bytearray(serialize_message(imu_message))
joint_bytes = serialize_message(
    JointState(name=['sheave'], position=[0.0], velocity=[0.0], effort=[0.0])
)
rope_bytes = serialize_message(Float64MultiArray(data=[0.0] * 16))
stamp = struct.Struct('<iI')
def paced():
    sys.setswitchinterval(0.0005)
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    start_ns, base_ns, index = time.monotonic_ns(), time.time_ns(), 0
    while True:
        wait_ns = start_ns + (index + batch) * 1_000_000 - time.monotonic_ns()
        if wait_ns > 0:
            time.sleep(wait_ns / 1e9)
        for handle in takes:
            while True:
                with handle:
                    if handle.take_message(Float64, True) is None:
                        break
        for _ in range(batch):
            index += 1
            stamp.pack_into(imu_bytes, 4, *divmod(base_ns + index * 1_000_000, 1_000_000_000))
            with imu:
                imu.publish_raw(bytes(imu_bytes))
            if index % 10 == 0:
                with joint:
                    joint.publish_raw(joint_bytes)
            if index % 20 == 0:
                with rope:
                    rope.publish_raw(rope_bytes)
threading.Thread(target=paced, daemon=True).start()
try:
    while True:
        time.sleep(1.0)
except KeyboardInterrupt:
    os._exit(0)
"""


def floor_publisher(seconds: float, samples_per_wakeup: int) -> dict[str, float]:
    """The floor of a Python rig: a bare paced thread with the rig's inputs and outputs.

    It does what rig_simulator's stepping thread must do and nothing else (no model): SCHED_FIFO
    50, wakes every `samples_per_wakeup` ms, takes every command of signal_generator (1 kHz) and
    vfd_controller raw, publishes the rig's messages as serialized bytes of their sizes (IMU
    1 kHz, joint state 100 Hz, rope state 50 Hz), mcap_recorder the only reader. Its CPU.
    """
    bag = Path(f'/tmp/bench_floor_{os.getpid()}_bag')
    recording = Process(node_command('mcap_recorder', {'bag_path': str(bag)}))
    publisher = Process([sys.executable, '-c', FLOOR_PUBLISHER, str(samples_per_wakeup)])
    drivers = [
        Process(node_command('signal_generator', {})),
        Process(node_command('vfd_controller', {'cycles': 100000})),
    ]
    try:
        time.sleep(5.0)  # discovery settles, the recorder subscribes
        cpu_start, wall_start = publisher.cpu_seconds(), time.monotonic()
        system_start = publisher.system_seconds()
        time.sleep(seconds)
        wall = time.monotonic() - wall_start
        cpu = (publisher.cpu_seconds() - cpu_start) / wall
        system = (publisher.system_seconds() - system_start) / wall
    finally:
        for process in (*drivers, publisher, recording):
            process.stop()
    figures = {f'recorder_{key}': value for key, value in recorder_lags(bag).items()}
    shutil.rmtree(bag, ignore_errors=True)
    return figures | {'cpu_percent': 100.0 * cpu, 'system_percent': 100.0 * system}


def bare_publisher(seconds: float) -> dict[str, float]:
    """The reference: a bare rclpy publisher on a 1 ms timer, stamped with now()."""
    publisher = Process([sys.executable, '-c', BARE_PUBLISHER])
    listener = Listener(imu=True, imu_topic='/bench/bare_imu')
    try:
        if not listener.wait_for(lambda: listener.count > 100, 60.0):
            raise RuntimeError('no samples from the bare publisher')
        cpu_start, wall_start = publisher.cpu_seconds(), time.monotonic()
        listener.recording = True
        listener.spin(seconds)
        cpu = (publisher.cpu_seconds() - cpu_start) / (time.monotonic() - wall_start)
    finally:
        listener.close()
        publisher.stop()
    return lag_figures(listener.stamps, listener.arrivals) | {'cpu_percent': 100.0 * cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=600.0, help='real-time run (s)')
    parser.add_argument('--afap-duration', type=float, default=10.0, help='each AFAP run (s)')
    parser.add_argument('--reference-duration', type=float, default=60.0, help='bare publisher')
    parser.add_argument(
        '--parts',
        nargs='+',
        choices=('afap', 'realtime', 'flood'),
        default=['afap', 'realtime', 'flood'],
    )
    parser.add_argument('--flood-duration', type=float, default=30.0, help='flood run (s)')
    parser.add_argument(
        '--samples-per-wakeup',
        type=int,
        nargs='+',
        default=[1, 2],
        help='rig_simulator samples_per_wakeup of the real-time runs (one run each)',
    )
    parser.add_argument(
        '--recorder',
        action='store_true',
        help='real time: mcap_recorder records every rig topic in its own process beside it',
    )
    parser.add_argument(
        '--recorder-only',
        action='store_true',
        help='real time with the recorder as the only IMU reader (implies --recorder)',
    )
    parser.add_argument('--flood-rate', type=float, default=20_000.0, help='commands/s')
    parser.add_argument(
        '--thread-priority', type=int, default=50, help='rig_simulator thread_priority (real time)'
    )
    parser.add_argument(
        '--other-threads-priority',
        type=int,
        default=0,
        help='rig_simulator other_threads_priority (real time; 0 = its other threads normal)',
    )
    options = parser.parse_args()
    os.environ['ROS_DOMAIN_ID'] = str(acquire_domain()[0])  # held until the bench exits
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

    rows: list[tuple[str, str]] = []
    parts = options.parts
    rows.append(('plain Python loop `x += i * 0.5`', f'{python_loop_ns():.0f} ns per iteration'))
    for modes in (4, 16) if 'afap' in parts else ():
        cost = f'{step_cost_us(modes):.1f} us per sample'
        rows.append((f'RigSimulation.step_sample, n = {modes}, no ROS', cost))
    for modes in (4, 16) if 'afap' in parts else ():
        for subscriber in (False, True):
            factor, per_sample, received = as_fast_as_possible(
                modes, options.afap_duration, subscriber=subscriber
            )
            who = 'IMU subscriber in another process' if subscriber else 'no subscriber'
            got = f', subscriber received {received:.0f} msg/s' if subscriber else ''
            rows.append(
                (
                    f'as fast as possible, n = {modes}, {who}',
                    f'{factor:.1f}x real time ({per_sample:.0f} us per 1 kHz sample){got}',
                )
            )
    if 'afap' in parts:
        rate = bare_afap(options.afap_duration)
        rows.append(
            (
                'bare rclpy publisher of serialized Imu in a loop, same subscriber',
                f'received {rate:.0f} msg/s',
            )
        )
    if 'realtime' in parts:
        rows += real_time_rows(options)
    if 'flood' in parts:
        rows += flood_rows(options)
    width = max(len(name) for name, _ in rows)
    print(f'| {"measurement":{width}} | value |')
    print(f'| {"-" * width} | ----- |')
    for name, value in rows:
        print(f'| {name:{width}} | {value} |')


def real_time_rows(options: argparse.Namespace) -> list[tuple[str, str]]:
    reference = bare_publisher(options.reference_duration)
    rows = []
    for batch in options.samples_per_wakeup:
        figures = real_time(
            options.duration,
            options.thread_priority,
            samples_per_wakeup=batch,
            recorder=options.recorder or options.recorder_only,
            subscriber=not options.recorder_only,
            other_threads_priority=options.other_threads_priority,
        )
        floor = floor_publisher(options.reference_duration, batch)
        rows += [(f'-- real time, samples_per_wakeup {batch}', '')]
        rows += real_time_figures(figures, reference)
        rows += floor_rows(floor, batch, options.reference_duration)
    return rows


def real_time_figures(
    figures: dict[str, float], reference: dict[str, float]
) -> list[tuple[str, str]]:
    span = f'{figures["span_s"]:.0f} s'
    subscribed = 'p50' in figures  # else the recorder was the only reader (--recorder-only)
    reader = 'subscriber' if subscribed else 'mcap_recorder only'
    rows = (
        [
            (
                f'real time n = 4 ({figures["scheduling"]}), lag stamp -> subscriber, '
                f'p50 / p99 / max ({span})',
                f'{figures["p50"]:.2f} / {figures["p99"]:.2f} / {figures["max"]:.1f} ms',
            )
        ]
        if subscribed
        else []
    )
    rows.append(
        (
            f'bare rclpy 1 ms publisher, same lag ({reference["span_s"]:.0f} s)',
            f'{reference["p50"]:.2f} / {reference["p99"]:.2f} / {reference["max"]:.1f} ms; '
            f'its CPU {reference["cpu_percent"]:.1f} % of one core',
        )
    )
    if subscribed:
        rows.append(
            (
                'drift of stamps vs wall clock (fit of lag over the run)',
                f'{figures["drift_ppm"]:+.2f} ppm; median lag first / last tenth '
                f'{figures["median_first_tenth"]:.2f} / {figures["median_last_tenth"]:.2f} ms',
            )
        )
    rows += [
        (
            'system clock stepped during the run (realtime - monotonic)',
            f'{figures["clock_step_ms"]:+.1f} ms'
            + (' (lags above are off by up to that)' if abs(figures['clock_step_ms']) > 1 else ''),
        ),
        (
            f'node CPU at real time (all threads; IMU read by {reader}, {span})',
            f'{figures["cpu_percent"]:.1f} % of one core, of which system '
            f'{figures["system_percent"]:.1f} %',
        ),
        *recorder_rows(figures),
        ('node CPU by thread name (busiest)', str(figures['threads'])),
        (
            'late samples caught up (node) / its max lateness',
            f'{figures["late_samples"]:.0f} / {figures["node_lag_max_ms"]:.1f} ms',
        ),
    ]
    if subscribed:
        rows.append(
            (
                'IMU samples received / stamped in the window',
                f'{figures["received"]:.0f} / {figures["expected"]:.0f}',
            )
        )
    return rows


def floor_rows(floor: dict[str, float], batch: int, seconds: float) -> list[tuple[str, str]]:
    kept = floor.get('recorder_kept', 0.0)
    return [
        (
            f'floor: bare paced Python thread, takes and messages as the rig, {batch} per wake-up',
            f'its CPU {floor["cpu_percent"]:.1f} % of one core, of which system '
            f'{floor["system_percent"]:.1f} % ({seconds:.0f} s); IMU in the '
            f'bag of the recorder {kept:.0f} of {floor.get("recorder_expected", 0.0):.0f}',
        )
    ]


def recorder_rows(figures: dict[str, float]) -> list[tuple[str, str]]:
    if 'recorder_p50' not in figures:
        return []
    return [
        (
            'lag stamp -> mcap_recorder (its receive time in the bag), p50 / p99 / max',
            f'{figures["recorder_p50"]:.2f} / {figures["recorder_p99"]:.2f} / '
            f'{figures["recorder_max"]:.1f} ms (max {figures["recorder_max_at_s"]:.1f} s after '
            'the first sample); IMU samples in the bag '
            f'{figures["recorder_kept"]:.0f} of {figures["recorder_expected"]:.0f} stamped'
            + (
                f' (first gap {figures["recorder_first_gap_s"]:.1f} s after the first sample)'
                if figures['recorder_first_gap_s'] >= 0
                else ''
            ),
        )
    ]


def flood_rows(options: argparse.Namespace) -> list[tuple[str, str]]:
    figures = real_time(
        options.flood_duration,
        options.thread_priority,
        flood_rate=options.flood_rate,
        other_threads_priority=options.other_threads_priority,
    )
    span = f'{figures["span_s"]:.0f} s'
    sent = figures.get('flood_sent_rate', 0.0)
    return [
        (
            f'real time n = 4 ({figures["scheduling"]}) under a {sent:.0f} msg/s speed-command '
            'flood, lag p50 / p99 / max '
            f'({span})',
            f'{figures["p50"]:.2f} / {figures["p99"]:.2f} / {figures["max"]:.1f} ms',
        ),
        (
            'flood: IMU samples received / stamped in the window',
            f'{figures["received"]:.0f} / {figures["expected"]:.0f}',
        ),
        ('flood: node CPU (all threads)', f'{figures["cpu_percent"]:.1f} % of one core'),
        ('flood: node CPU by thread name (busiest)', str(figures['threads'])),
        (
            'flood: commands accepted / refused (flood limit) / lost in DDS (node totals)',
            f'{figures["accepted"]:.0f} / {figures["refused_flood"]:.0f} / '
            f'{figures["lost_commands"]:.0f}',
        ),
        (
            'flood: late samples caught up (node) / its max lateness',
            f'{figures["late_samples"]:.0f} / {figures["node_lag_max_ms"]:.1f} ms',
        ),
    ]


if __name__ == '__main__':
    main()
