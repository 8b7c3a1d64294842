"""`demo`: the whole rig, each node its own process, one run, recorded, checked and summarised.

`rig_simulator`, `vfd_controller` (two down - pause - up cycles), `signal_generator` and
`mcap_recorder` run as their own processes from the installed executables, as `ros2 run`
starts them. Cycle 1 is forced: the rope starts at rest and the exciter runs at the first
natural frequency of the mid-travel length, to show the passage through resonance on the way
down and up (the amplitude grows fastest where the slowly varying first frequency crosses the
excitation frequency). The exciter stops at the top between the cycles; cycle 2 is free, with
the vibration left by cycle 1, to show the energy lost going down and gained going up. When
the plan is over, the nodes are stopped with SIGINT, and the bag is read back, checked (every
IMU sample, the end lengths of the plan) and summarised.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Collection, Mapping, Sequence
from datetime import datetime
import functools
from pathlib import Path
import sys
import time
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from hoist_rig_sim import node_parameters, topics
from hoist_rig_sim.analysis import read_recording
from hoist_rig_sim.analysis.plan_check import summarise, verify
from hoist_rig_sim.errors import DemoError, HoistRigSimError
from hoist_rig_sim.files import check_output_folder, shown
from hoist_rig_sim.model.schema import Value
from hoist_rig_sim.processes import (
    NodeProcess,
    StopResult,
    installed_executable,
    parameter_arguments,
    ros_environment,
)
from hoist_rig_sim.recording import RecordingError
from hoist_rig_sim.ros_arguments import own_arguments
from hoist_rig_sim.tools._demo_scenario import (
    AMPLITUDE,
    CYCLES,
    END_MARGIN_S,
    Scenario,
    node_arguments,
    resolve_scenario,
)
from hoist_rig_sim.usage import OneLineParser

START_TIMEOUT_S = 120.0  # the first start compiles the numba kernels into their cache
MATCH_SETTLE_S = 0.5  # after the recorder's subscriptions appear, for the simulator to match
STALL_TIMEOUT_S = 10.0  # wall time without a joint state once running
SPIN_PERIOD_S = 0.05
# Started in this order, stopped in STOP_ORDER: the recorder last, so it has everything.
START_ORDER = ('mcap_recorder', 'rig_simulator', 'vfd_controller', 'signal_generator')
STOP_ORDER = ('vfd_controller', 'signal_generator', 'rig_simulator', 'mcap_recorder')
# In lockstep the simulator records its own run (record.bag_path: lossless, and nothing paced
# by DDS beside the participants), so there is no recorder.
LOCKSTEP_NODES = ('rig_simulator', 'vfd_controller', 'signal_generator')
# Recorded topics that must have the recorder's subscription before the simulator runs.
RECORDED_BEFORE_START = tuple(
    topics.relative(topic)
    for topic in (
        topics.SPEED_COMMAND,
        topics.EXCITER_COMMAND,
        topics.IMU,
        topics.JOINT_STATES,
        topics.ROPE_STATE,
    )
)
NS_PER_S = 1_000_000_000
FloatArray = NDArray[np.float64]


def build_parser() -> argparse.ArgumentParser:
    """Options of the demonstration; ROS arguments after --ros-args go to every node."""
    parser = OneLineParser(
        prog='demo',
        description=__doc__.split('\n\n')[0] if __doc__ else None,
        epilog='ROS arguments after --ros-args (e.g. --params-file config/steel_rope.yaml) '
        'are passed on to every node; -r __ns:=/lab1 runs the whole rig in /lab1 (topics '
        '/lab1/hoist/..., services /lab1/rig_simulator/...). Exit 0: every node started and '
        'stopped cleanly, every IMU sample of the plan recorded, the end lengths within 5 mm '
        'of the plan; 1: the run failed (the message says what); 2: usage error.',
    )
    parser.add_argument(
        '--bag', type=Path, help='bag folder to write (new); default bags/demo_YYYYmmdd-HHMMSS'
    )
    parser.add_argument(
        '--lockstep',
        action='store_true',
        help='run in lockstep, as fast as the machine allows: the simulator waits for the '
        'controller and the generator every 10 ms of rig time, and records its own run; two '
        'runs give bit-identical data',
    )
    parser.add_argument(
        '--excitation-amplitude',
        default=3e-5,
        help="exciter amplitude of cycle 1 (m), the signal generator's amplitude: "
        f'{AMPLITUDE.range_text()} {AMPLITUDE.unit}, and with |offset| within '
        'exciter.stroke_limit (checked as the generator checks it); 0 = no excitation; '
        'the paper: 5e-4, which makes the undamped rope leave the accelerometer range after '
        'resonance',
    )
    return parser


def ros_arguments(args: Sequence[str]) -> list[str]:
    """The ROS part of a command line: every `--ros-args ...` section up to its `--`."""
    ros: list[str] = []
    inside = False
    for arg in args:
        if arg == '--ros-args':
            inside = True
            ros.append(arg)
        elif inside and arg == '--':
            inside = False
        elif inside:
            ros.append(arg)
    return ros


def logs_folder(bag: Path) -> Path:
    """The folder of the nodes' logs beside the bag: `<bag>_logs`."""
    return bag.with_name(bag.name + '_logs')


def node_values(
    context: Context, name: str, overrides: Mapping[str, object], only: Collection[str] | None
) -> dict[str, Value]:
    """The checked values node `name` starts with: the user's arguments, then `overrides`.

    The user's arguments for the name are read by a short-lived node of that name. With
    `only`, just the values of those names (the node checks the others itself).

    Raises:
        ParameterError: naming the first value the node's table refuses.
    """
    node = Node(
        name,
        context=context,
        start_parameter_services=False,
        automatically_declare_parameters_from_overrides=True,
    )
    try:
        # Parameter objects by name on both releases (Jazzy's annotation says values).
        declared: Mapping[str, Any] = node.get_parameters_by_prefix('')
        given: dict[str, object] = {key: parameter.value for key, parameter in declared.items()}
    finally:
        node.destroy_node()
    given.update(overrides)
    schemas = node_parameters.table(name)
    wanted = [s for s in schemas if only is None or s.name in only]
    return node_parameters.resolve(wanted, given)


class Observer:
    """The demo's own node: watches the graph and the drive, and drives the scenario."""

    def __init__(self, context: Context) -> None:
        from sensor_msgs.msg import JointState

        self.context = context
        self.node = Node('demo', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.first_stamp_ns: int | None = None  # the rig's stamp of the plan's start
        self.last_stamp_ns: int | None = None
        self.last_arrival = time.monotonic()
        # Best effort: the demo's watching never holds a reliable writer (nor a lockstep period).
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(
            JointState, topics.relative(topics.JOINT_STATES), self._on_joint_states, qos
        )
        self.namespace = self.node.get_namespace()  # the rig's, from the user's ROS arguments

    def _on_joint_states(self, message: object) -> None:
        stamp = message.header.stamp  # type: ignore[attr-defined]
        stamp_ns = stamp.sec * NS_PER_S + stamp.nanosec
        if self.first_stamp_ns is None:
            self.first_stamp_ns = stamp_ns
        self.last_stamp_ns = stamp_ns
        self.last_arrival = time.monotonic()

    def spin_once(self) -> None:
        """Take what has arrived, waiting at most one spin period."""
        self.executor.spin_once(timeout_sec=SPIN_PERIOD_S)

    def plan_time(self) -> float | None:
        """Seconds of rig time since the first joint state (the plan's start), or None."""
        if self.first_stamp_ns is None or self.last_stamp_ns is None:
            return None
        return (self.last_stamp_ns - self.first_stamp_ns) / NS_PER_S

    def full_name(self, name: str) -> str:
        """The full name of node (or service) `name` in the rig's namespace."""
        return f'{self.namespace.rstrip("/")}/{name}'

    def missing_nodes(self, names: Sequence[str]) -> list[str]:
        """Which of `names` are not in the graph (in the rig's namespace) yet."""
        present = set(self.node.get_node_names_and_namespaces())
        return [name for name in names if (name, self.namespace) not in present]

    def unrecorded_topics(self, recorder: str, wanted: Sequence[str]) -> list[str]:
        """Which of `wanted` the recorder has no subscription on yet."""
        return [
            topic
            for topic in wanted
            if not any(
                info.node_name == recorder and info.node_namespace == self.namespace
                for info in self.node.get_subscriptions_info_by_topic(topic)
            )
        ]

    def trigger(self, service: str, timeout_s: float) -> str | None:
        """Call a std_srvs/Trigger service; None on success, else why it failed."""
        from std_srvs.srv import Trigger

        service = self.full_name(service)
        client: Any = self.node.create_client(Trigger, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                return f'service {service} is not available'
            future = client.call_async(Trigger.Request())
            self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
            response = future.result()
            if response is None:
                return f'service {service} did not answer within {timeout_s:g} s'
            return None if response.success else f'{service}: {response.message}'
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node: str, values: Mapping[str, Any], timeout_s: float) -> str | None:
        """Set parameters of another node; None on success, else why it failed."""
        from rcl_interfaces.srv import SetParameters

        node = self.full_name(node)
        client: Any = self.node.create_client(SetParameters, f'{node}/set_parameters')
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                return f'{node} offers no set_parameters service'
            request = SetParameters.Request()
            request.parameters = [
                Parameter(name, value=value).to_parameter_msg() for name, value in values.items()
            ]
            future = client.call_async(request)
            self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
            response = future.result()
            if response is None:
                return f'{node} did not answer a parameter change within {timeout_s:g} s'
            refused = [r.reason for r in response.results if not r.successful]
            return f'{node} refused {values}: {refused[0]}' if refused else None
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        """Leave the graph."""
        self.executor.shutdown()
        self.node.destroy_node()


class Demonstration:
    """The four processes and the observer, through one demonstration."""

    def __init__(
        self, scenario: Scenario, bag: Path, user_ros_args: list[str], *, lockstep: bool
    ) -> None:
        self.scenario = scenario
        self.bag = bag
        self.user_ros_args = user_ros_args
        self.lockstep = lockstep
        self.nodes = LOCKSTEP_NODES if lockstep else START_ORDER
        self.wall_time_s: float | None = None  # from the rig's start to the plan's end
        self.rig_time_s: float | None = None  # rig time over that span
        self.logs = logs_folder(bag)
        self.processes: dict[str, NodeProcess] = {}
        self.results: dict[str, StopResult] = {}

    def start(self, env: dict[str, str]) -> None:
        """Start the four nodes; raises DemoError naming one that is missing."""
        for name in self.nodes:
            values = node_arguments(name, self.scenario, self.bag, self.lockstep)
            command = [
                str(installed_executable(name)),
                *self.user_ros_args,
                *parameter_arguments(values),
            ]
            self.processes[name] = NodeProcess(
                name, command, env=env, log_path=self.logs / f'{name}.log'
            )

    def check_alive(self) -> None:
        """Raise DemoError if a node has ended on its own."""
        for name, process in self.processes.items():
            code = process.poll()
            if code is not None:
                tail = process.log_tail()
                raise DemoError(
                    f'{name} exited with code {code} before the plan ended; '
                    f'its log ({process.log_path}) ends:\n{tail}'
                )

    def wait_until(self, observer: Observer, ready: Callable[[], bool], deadline: float) -> bool:
        """Spin until `ready()` or the monotonic `deadline`, checking the nodes live."""
        while not ready():
            self.check_alive()
            if time.monotonic() > deadline:
                return False
            observer.spin_once()
        return True

    def drive(self, observer: Observer) -> None:
        """From start-up to the plan's end; raises DemoError saying what went wrong."""
        deadline = time.monotonic() + START_TIMEOUT_S
        if not self.wait_until(observer, lambda: not observer.missing_nodes(self.nodes), deadline):
            missing = observer.missing_nodes(self.nodes)
            raise DemoError(f'{", ".join(missing)} did not start within {START_TIMEOUT_S:g} s')
        if self.lockstep:  # the simulator starts once every participant is matched, at t = 0
            observer.first_stamp_ns = 0  # even if the first joint states pass it by
            self._follow_plan(observer, switches=[])
            return
        ready = self.wait_until(
            observer,
            lambda: not observer.unrecorded_topics('mcap_recorder', RECORDED_BEFORE_START),
            deadline,
        )
        if not ready:
            missing = observer.unrecorded_topics('mcap_recorder', RECORDED_BEFORE_START)
            raise DemoError(f'mcap_recorder did not subscribe to {missing}')
        settle = time.monotonic() + MATCH_SETTLE_S
        self.wait_until(observer, lambda: time.monotonic() > settle, settle + 1.0)
        error = observer.trigger('rig_simulator/resume', timeout_s=10.0)
        if error:
            raise DemoError(f'rig_simulator did not start running: {error}')
        switches = [
            (0.0, {'waveform': 'sine'}),
            (self.scenario.excitation_end, {'waveform': 'none'}),
        ]
        self._follow_plan(observer, switches)

    def _follow_plan(
        self, observer: Observer, switches: list[tuple[float, dict[str, Any]]]
    ) -> None:
        """Until the plan's end (+ margin) in rig time, switching the generator on the way."""
        # within half a sample: in lockstep the rig stops at the first sample at or after it
        end = self.scenario.duration + END_MARGIN_S - 0.5 / self.scenario.imu_rate
        started = time.monotonic()
        observer.last_arrival = time.monotonic()
        while True:
            self.check_alive()
            observer.spin_once()
            now = observer.plan_time()
            if time.monotonic() - observer.last_arrival > STALL_TIMEOUT_S:
                at = 'before the first' if now is None else f'at t = {now:.2f} s after the last'
                raise DemoError(
                    f'rig_simulator published no joint state for {STALL_TIMEOUT_S:g} s ({at} one)'
                )
            if now is None:
                continue
            while switches and now >= switches[0][0]:
                _, values = switches.pop(0)
                error = observer.set_parameters('signal_generator', values, timeout_s=5.0)
                if error:
                    raise DemoError(error)
            if now >= end:
                self.wall_time_s = time.monotonic() - started
                self.rig_time_s = now
                return

    def stop(self) -> list[str]:
        """SIGINT to each node in STOP_ORDER; returns what went wrong (empty: all clean)."""
        problems = []
        for name in STOP_ORDER:  # the participants first: the simulator waits for them
            process = self.processes.get(name)
            if process is None:
                continue
            result = process.stop()
            self.results[name] = result
            if result.killed:
                problems.append(f'{name} did not stop within 10 s of SIGINT and was killed')
            elif result.code != 0:
                problems.append(
                    f'{name} exited with code {result.code}; its log ({process.log_path}) '
                    f'ends:\n{process.log_tail()}'
                )
        return problems

    def exit_codes(self) -> str:
        """One line: each node's exit code."""
        parts = [
            f'{name} {self.results[name].code}' for name in self.nodes if name in self.results
        ]
        return 'exit codes: ' + ', '.join(parts)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim demo`."""
    args = list(sys.argv if argv is None else argv)
    parser = build_parser()
    options = parser.parse_args(own_arguments(parser, args))
    try:
        amplitude = cast(float, AMPLITUDE.check(options.excitation_amplitude))
    except HoistRigSimError as error:
        parser.error(str(error))
    bag = (options.bag or Path('bags') / datetime.now().strftime('demo_%Y%m%d-%H%M%S')).absolute()
    try:  # the bag and its node logs are new: nothing earlier is overwritten
        check_output_folder(bag, option='--bag', new=True)
        check_output_folder(logs_folder(bag), option="--bag's node logs", new=True)
    except HoistRigSimError as error:
        parser.error(str(error))
    user_ros_args = ros_arguments(args[1:])
    env = ros_environment()
    context = Context()
    try:
        rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # rclpy's parse errors have no common public base
        parser.error(f'bad ROS arguments: {error}')
    try:
        try:
            scenario = resolve_scenario(
                functools.partial(node_values, context), amplitude, lockstep=options.lockstep
            )
        except (HoistRigSimError, ParameterException) as error:
            parser.error(str(error))
        return run_demo(scenario, bag, user_ros_args, env, context, lockstep=options.lockstep)
    finally:
        context.try_shutdown()


def run_demo(
    scenario: Scenario,
    bag: Path,
    user_ros_args: list[str],
    env: dict[str, str],
    context: Context,
    *,
    lockstep: bool,
) -> int:
    """Start, drive, stop, check and summarise; the exit code."""
    mode = 'lockstep, as fast as possible' if lockstep else 'real time'
    print(f'demo: {CYCLES} cycles, {scenario.duration:.1f} s of plan in {mode}, recording into '
          f'{shown(bag)}, node logs in {shown(logs_folder(bag).name)}/', flush=True)  # fmt: skip
    run = Demonstration(scenario, bag, user_ros_args, lockstep=lockstep)
    observer = Observer(context)
    failure: str | None = None
    interrupted = False
    try:
        run.start(env)
        run.drive(observer)
    except DemoError as error:
        failure = str(error)
    except FileNotFoundError as error:
        failure = f'cannot start the nodes: {error}'
    except KeyboardInterrupt:
        interrupted = True
    finally:
        start_ns = observer.first_stamp_ns
        namespace = observer.namespace
        observer.close()
        problems = run.stop()
    print(run.exit_codes(), flush=True)
    if run.wall_time_s is not None and run.rig_time_s is not None:
        rig_time = run.rig_time_s
        print(f'{rig_time:.1f} s of rig time in {run.wall_time_s:.1f} s of wall time '
              f'({rig_time / run.wall_time_s:.2f} x real time)', flush=True)  # fmt: skip
    if interrupted:
        print('demo: interrupted', file=sys.stderr)
        return 130
    # After a failure the others were stopped early: their exit codes tell nothing more.
    failures = [failure] if failure else problems
    if not failures and start_ns is not None:
        try:
            recording = read_recording(bag, namespace=namespace)
        except RecordingError as error:
            failures.append(str(error))
        else:
            if len(recording.joint_stamp_ns):  # the plan starts on the first joint state
                start_ns = int(recording.joint_stamp_ns[0])
            planned = scenario.planned_run()
            lines, failed = verify(recording, start_ns, planned)
            if len(recording.rope.get('l', ())):
                lines += summarise(recording, planned, start_ns / NS_PER_S)
            print('\n'.join(lines), flush=True)
            failures += failed
    for message in failures:
        print(f'demo: FAILED: {message}', file=sys.stderr)
    if failures:
        return 1
    print('demo: complete: every node stopped cleanly, every IMU sample recorded, end lengths '
          'within tolerance')  # fmt: skip
    return 0


if __name__ == '__main__':
    sys.exit(main())
