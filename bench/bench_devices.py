"""Speed of the rig's devices (vfd_controller, signal_generator), measured side by side.

Run from a sourced checkout (the installed executables are used, as `ros2 run` finds them):

    . ./env.sh && python bench/bench_devices.py [--duration 20]

1. ROS-free cost of one controller update (`VfdCore.update`) and of one generator output
   (`GeneratorCore.output`) per waveform, in this process.
2. Lockstep: rig_simulator (lockstep.period 0.01 s, n = 4) with vfd_controller and
   signal_generator as lockstep participants, each its own process, for --duration wall
   seconds: simulated seconds per wall second, periods per second, and each process's CPU use.
   The same with vfd_controller only (lockstep.topics = the speed command).
3. Real time: signal_generator alone at publish_rate 1000 Hz (wall clock) for --duration s, idle
   and beside one busy core (`python3 -c 'while True: pass'`): its CPU use (/proc utime + stime)
   and the intervals between its outputs, from each message's source timestamp (the publisher's
   time of publishing, so this process's own delays do not count): mean, standard deviation,
   99th percentile, longest, and the number over 2 periods.

Every process started here runs in its own session and is ended by its pid. The ROS domain is
locked like the test suite's (test/conftest.py).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from _support import Process, node_command, python_loop_ns
from ros_support import acquire_domain

from hoist_rig_sim import topics


def per_call_us(function: object, calls: int) -> float:
    start = time.perf_counter()
    for k in range(calls):
        function(k)  # type: ignore[operator]
    return (time.perf_counter() - start) / calls * 1e6


def core_costs() -> list[tuple[str, str]]:
    from hoist_rig_sim.control import SpeedCommander, VfdCore, cycle_spec
    from hoist_rig_sim.control.generator import GateSettings, GeneratorCore
    from hoist_rig_sim.control.waveforms import WaveformSettings, make_waveform
    from hoist_rig_sim.model.parameters import TravelParameters

    rows = []
    core = VfdCore(SpeedCommander(0.05, 10.0, 0.02), TravelParameters())
    core.load(cycle_spec())
    core.request_start()
    cost = per_call_us(lambda k: core.update(k * 0.01, 0.8 + k * 1e-4, 0.1), 20000)
    rows.append(('VfdCore.update (paper cycle), no ROS', f'{cost:.1f} us per call'))
    for waveform in ('sine', 'square', 'chirp_log', 'burst', 'noise'):
        settings = WaveformSettings(waveform=waveform, frequency=5.0, amplitude=1e-3)
        generator = GeneratorCore(
            make_waveform(settings, stroke_limit=5e-3, output_rate=1000.0),
            GateSettings(mode='moving'),
        )
        cost = per_call_us(lambda k, g=generator: g.output(k * 0.001, 0.3), 5000)
        note = ' (20 Hz band, 100 s period: 2000 lines)' if waveform == 'noise' else ''
        rows.append((f'GeneratorCore.output, {waveform}{note}, no ROS', f'{cost:.1f} us per call'))
    return rows


class StampListener:
    """Counts the joint-state stamps the simulator publishes (reliable, keep last 100)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import JointState

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_devices', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latest_s = 0.0
        self.node.create_subscription(
            JointState, topics.JOINT_STATES, self._on_joint, QoSProfile(depth=100)
        )

    def _on_joint(self, message: object) -> None:
        stamp = message.header.stamp  # type: ignore[attr-defined]
        self.latest_s = stamp.sec + stamp.nanosec * 1e-9

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def lockstep_run(duration: float, *, generator: bool) -> list[tuple[str, str]]:
    lockstep_topics = [topics.SPEED_COMMAND] + ([topics.EXCITER_COMMAND] if generator else [])
    simulator = {
        'lockstep.enabled': True,
        'lockstep.period': 0.01,
        'lockstep.topics': lockstep_topics,
        'lockstep.timeout': 30.0,
    }
    controller = {'lockstep.enabled': True, 'cycles': 1000, 'pause': 0.5}
    processes = {'vfd_controller': Process(node_command('vfd_controller', controller))}
    if generator:
        settings = {'lockstep.enabled': True, 'publish_rate': 100.0, 'frequency': 8.0}
        processes['signal_generator'] = Process(node_command('signal_generator', settings))
    processes['rig_simulator'] = Process(node_command('rig_simulator', simulator))
    listener = StampListener()
    who = 'controller + generator' if generator else 'controller only'
    try:
        deadline = time.monotonic() + 60.0
        while listener.latest_s < 1.0 and time.monotonic() < deadline:
            listener.spin(0.1)
        if listener.latest_s < 1.0:
            return [(f'lockstep, {who}', 'did not start within 60 s')]
        cpu0 = {name: p.cpu_seconds() for name, p in processes.items()}
        sim0, wall0 = listener.latest_s, time.monotonic()
        listener.spin(duration)
        sim1, wall1 = listener.latest_s, time.monotonic()
        cpu = {
            name: (p.cpu_seconds() - cpu0[name]) / (wall1 - wall0) for name, p in processes.items()
        }
    finally:
        listener.close()
        for process in processes.values():
            process.stop()
    factor = (sim1 - sim0) / (wall1 - wall0)
    usage = ', '.join(f'{name} {100 * share:.0f} %' for name, share in cpu.items())
    return [
        (
            f'lockstep P = 0.01 s, {who}',
            f'{factor:.2f}x real time ({factor * 100:.0f} periods/s); CPU {usage}',
        )
    ]


class SourceStampListener:
    """Source timestamps (ns) of every exciter command, by raw takes polled every 5 ms."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.qos import QoSProfile
        from std_msgs.msg import Float64

        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from hoist_rig_sim.nodes._polled import PolledCallbackGroup

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_devices_listener', context=self.context)
        self._type = Float64
        self.subscription = self.node.create_subscription(
            Float64,
            topics.EXCITER_COMMAND,
            lambda _m: None,
            QoSProfile(depth=1000),
            callback_group=PolledCallbackGroup(),
        )
        self.stamps_ns: list[int] = []

    def poll(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        handle = self.subscription.handle
        while time.monotonic() < end:
            with handle:
                while (taken := handle.take_message(self._type, True)) is not None:
                    self.stamps_ns.append(int(taken[1]['source_timestamp']))
            time.sleep(0.005)

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()


def realtime_run(duration: float, *, busy: bool) -> list[tuple[str, str]]:
    import numpy as np

    rate = 1000.0
    load = Process([sys.executable, '-c', 'while True: pass']) if busy else None
    generator = Process(node_command('signal_generator', {'publish_rate': rate}))
    listener = SourceStampListener()
    who = 'beside one busy core' if busy else 'idle machine'
    try:
        started = time.monotonic()
        while not listener.stamps_ns and time.monotonic() - started < 30.0:
            listener.poll(0.1)  # start-up and discovery
        if not listener.stamps_ns:
            return [(f'real time 1 kHz, {who}', 'no output within 30 s')]
        listener.poll(1.0)
        listener.stamps_ns.clear()
        cpu0, wall0 = generator.cpu_seconds(), time.monotonic()
        threads0 = generator.thread_cpu_seconds().get('output_thread', 0.0)
        listener.poll(duration)
        wall = time.monotonic() - wall0
        cpu = (generator.cpu_seconds() - cpu0) / wall
        output_thread = generator.thread_cpu_seconds().get('output_thread', 0.0)
        output_thread = (output_thread - threads0) / wall
    finally:
        code, _, err = generator.stop()
        listener.close()
        if load is not None:
            load.stop()
    intervals = np.diff(np.array(listener.stamps_ns, dtype=np.int64)) / 1e6  # ms
    if intervals.size < 2:
        return [(f'real time 1 kHz, {who}', 'fewer than 3 outputs received')]
    period_ms = 1e3 / rate
    errors = [line for line in err.splitlines() if 'ERROR' in line or 'Traceback' in line]
    return [
        (
            f'real time 1 kHz, {who}',
            f'CPU signal_generator {100 * cpu:.0f} % (output thread '
            f'{100 * output_thread:.0f} %); {intervals.size + 1} outputs in '
            f'{duration:g} s; interval mean {intervals.mean():.3f} ms, sd '
            f'{intervals.std():.3f} ms, p99 {np.percentile(intervals, 99):.3f} ms, max '
            f'{intervals.max():.2f} ms, {int((intervals > 2 * period_ms).sum())} over 2 periods;'
            f' exit {code}{", errors: " + errors[0] if errors else ""}',
        )
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=20.0, help='each run (s)')
    parser.add_argument(
        '--only-realtime', action='store_true', help='only part 3 (the real-time generator)'
    )
    options = parser.parse_args()
    os.environ['ROS_DOMAIN_ID'] = str(acquire_domain()[0])  # held until the bench exits
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rows = [('Python loop x += i * 0.5', f'{python_loop_ns():.0f} ns per iteration')]
    if not options.only_realtime:
        rows += core_costs()
        rows += lockstep_run(options.duration, generator=False)
        rows += lockstep_run(options.duration, generator=True)
    rows += realtime_run(options.duration, busy=False)
    rows += realtime_run(options.duration, busy=True)
    width = max(len(name) for name, _ in rows)
    for name, figure in rows:
        print(f'{name:<{width}}  {figure}')


if __name__ == '__main__':
    main()
