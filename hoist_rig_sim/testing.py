"""Test kit: a pytest plugin that puts the emulated rig under your controller's tests.

Installed as the `pytest11` entry point `hoist_rig_sim`, so any pytest run in an environment
with this package (after `source install/setup.bash`) has the fixture `rig`::

    import pytest

    @pytest.mark.rig(lockstep=False, parameters={'travel.max_length': 1.8})
    def test_my_controller_reaches_the_bottom(rig):
        rig.run_node('vfd_controller')                         # an installed executable
        rig.run(['python3', 'my_controller.py'], name='mine')  # or any command, in rig.env
        rig.wait_until(lambda state: state.length > 1.79, timeout_s=30.0)
        data = rig.stop()                                       # numpy arrays of the run
        assert data.joint_position.max() > 19.0

`rig` starts `rig_simulator` in its own process on a ROS_DOMAIN_ID of its own (held by a lock
file for the whole test, shared with every other user of `acquire_domain`), with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set, recording its own run
(`record.bag_path`: every IMU sample, joint state, rope state and applied input, lossless).
Processes started through it are always stopped (SIGINT, then SIGKILL) when the test ends.
Options come from the marker `@pytest.mark.rig(...)` (the arguments of `Rig`); the fixture
`rig_factory` starts further rigs, e.g. two lockstep runs to compare. With `namespace='/lab1'`
the simulator and every node started by `run_node` run under /lab1 (topics /lab1/hoist/...,
services /lab1/rig_simulator/...): give your own commands `rig.ros_args` to follow.

What a controller must do to drive the rig: msg_docs/controller_guide.md.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
import contextlib
from dataclasses import dataclass, field
import fcntl
import os
from pathlib import Path
import random
import tempfile
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
import pytest

from hoist_rig_sim import topics
from hoist_rig_sim.tools._processes import (
    DISCOVERY_RANGE,
    LOCALHOST,
    NodeProcess,
    StopResult,
    installed_executable,
    parameter_arguments,
    ros_environment,
)

if TYPE_CHECKING:
    from hoist_rig_sim.analysis import Recording

DOMAIN_IDS = range(1, 101)  # the range ROS 2 recommends on Linux
LOCK_DIR = Path(tempfile.gettempdir()) / 'hoist_rig_sim_ros_domains'
SIMULATOR = 'rig_simulator'
NS_PER_S = 1_000_000_000
START_TIMEOUT_S = 120.0  # a first start compiles the numba kernels into their cache
SPIN_PERIOD_S = 0.02
FAULT_PREFIX = 'FAULT: '  # the simulator's diagnostics message while a fault is latched
FloatArray = NDArray[np.float64]

__all__ = [
    'DOMAIN_IDS',
    'LOCK_DIR',
    'Rig',
    'RigData',
    'RigError',
    'RigState',
    'acquire_domain',
    'private_domain',
]


# -- ROS domains held by lock files ------------------------------------------------------------


def acquire_domain() -> tuple[int, int]:
    """Lock a free ROS_DOMAIN_ID; returns it with the open lock file descriptor.

    The lock (flock on LOCK_DIR/<id>.lock) holds until the descriptor is closed or the process
    ends, so concurrent test runs, rigs and benchmarks never share a domain.

    Raises:
        RuntimeError: every id of DOMAIN_IDS is held.
    """
    LOCK_DIR.mkdir(exist_ok=True)
    with contextlib.suppress(OSError):
        LOCK_DIR.chmod(0o1777)  # shared by every user of the machine, like /tmp
    ids = list(DOMAIN_IDS)
    random.shuffle(ids)
    for domain_id in ids:
        fd = os.open(LOCK_DIR / f'{domain_id}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return domain_id, fd
    raise RuntimeError(f'every ROS_DOMAIN_ID in {DOMAIN_IDS} is taken by another test run')


@contextlib.contextmanager
def private_domain() -> Iterator[int]:
    """A ROS_DOMAIN_ID held for the block."""
    domain_id, fd = acquire_domain()
    try:
        yield domain_id
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


# -- what the rig reports ----------------------------------------------------------------------


class RigError(Exception):
    """The rig or a process of the test did not do what was asked; the message says what."""


@dataclass(frozen=True)
class RigState:
    """The rig as last reported (rope state, 50 Hz of rig time, and diagnostics, 1 Hz).

    Attributes:
        time: rig time since the simulator started (s); resets do not restart it.
        length: rope length (m).
        speed: rope speed (m/s), + lowering.
        fault: the latched fault ('lower limit switch', ...) or None.
        values: every entry of the rope state by label (msg_docs/rig_simulator.md).
    """

    time: float
    length: float
    speed: float
    fault: str | None
    values: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class RigData:
    """The recorded run as numpy arrays; times in s of rig time since the simulator started.

    Attributes:
        imu_time: IMU sample times (s), exactly 1 / accelerometer.rate apart.
        imu: linear acceleration (N x 3) (m/s^2): x down the rope, y transverse, z.
        joint_time: joint-state times (s).
        joint_position: sheave angle (rad), 0 at the top, + paying out.
        joint_velocity: sheave speed (rad/s).
        joint_effort: sheave torque (N m).
        rope: rope-state entry label -> values, e.g. 'l' (m), 'energy' (J).
        applied: per sample, the inputs the simulator applied: 'stamp' (s), 'motor_setpoint'
            (rad/s), 'exciter_command' (m), 'command_age' (s).
        recording: everything read from the bag (`hoist_rig_sim.analysis.Recording`).
    """

    imu_time: FloatArray
    imu: FloatArray
    joint_time: FloatArray
    joint_position: FloatArray
    joint_velocity: FloatArray
    joint_effort: FloatArray
    rope: dict[str, FloatArray]
    applied: dict[str, FloatArray]
    recording: Recording


# -- the rig -------------------------------------------------------------------------------------


class Rig:
    """`rig_simulator` in its own process on a private domain, recording its run.

    Args:
        directory: where the bag (`bag/`) and the processes' logs (`logs/`) go.
        lockstep: run in lockstep (the simulator waits for its participants every period).
        lockstep_topics: the topics it waits for (default: the speed command).
        parameters: further parameters of the simulator, e.g. {'model.modes': 8}.
        params_file: a parameter file for the simulator (and for nodes started with
            `run_node(..., params_file=True)`).
        start_paused: start paused (call `resume()`).
        namespace: the rig's ROS namespace ('/' or e.g. '/lab1'), passed to the simulator and
            to every `run_node` as `--ros-args -r __ns:=NAMESPACE`.
    """

    def __init__(
        self,
        directory: Path,
        *,
        lockstep: bool = False,
        lockstep_topics: Sequence[str] | None = None,
        parameters: Mapping[str, object] | None = None,
        params_file: str | Path | None = None,
        start_paused: bool = False,
        namespace: str = '/',
    ) -> None:
        self.directory = Path(directory)
        self.namespace = namespace
        #: The ROS arguments that put a node into the rig's namespace (empty at the root).
        self.ros_args = [] if namespace == '/' else ['--ros-args', '-r', f'__ns:={namespace}']
        self.bag = self.directory / 'bag'
        self.lockstep = lockstep
        self.params_file = Path(params_file) if params_file is not None else None
        self.processes: list[NodeProcess] = []
        self.exit_codes: dict[str, StopResult] = {}
        self._data: RigData | None = None
        self._domain = private_domain()
        self.domain_id = self._domain.__enter__()
        self.env = ros_environment(domain_id=self.domain_id)
        os.environ.setdefault(DISCOVERY_RANGE, LOCALHOST)  # this process's own observer too
        try:
            self._observer = _Observer(self.domain_id, namespace)
            values: dict[str, object] = {'record.bag_path': str(self.bag)}
            if lockstep:
                values['lockstep.enabled'] = True
                if lockstep_topics is not None:
                    values['lockstep.topics'] = list(lockstep_topics)
            if start_paused:
                values['start_paused'] = True
            values.update(parameters or {})
            self.simulator = self._start(
                SIMULATOR,
                [installed_executable(SIMULATOR), *self._ros_args(values, True), *self.ros_args],
            )
            self._wait_for_node(SIMULATOR)
        except BaseException:
            self.close()
            raise

    # -- processes ---------------------------------------------------------------------------

    def _ros_args(self, values: Mapping[str, object], params_file: bool) -> list[str]:
        args = parameter_arguments(values)
        if params_file and self.params_file is not None:
            args[1:1] = ['--params-file', str(self.params_file)]
        return args

    def _start(self, name: str, command: Sequence[object]) -> NodeProcess:
        taken = {process.name for process in self.processes}
        unique, k = name, 1
        while unique in taken:
            k += 1
            unique = f'{name}_{k}'
        process = NodeProcess(
            unique,
            [str(part) for part in command],
            env=self.env,
            log_path=self.directory / 'logs' / f'{unique}.log',
        )
        self.processes.append(process)
        return process

    def run_node(
        self,
        executable: str,
        *,
        package: str = 'hoist_rig_sim',
        parameters: Mapping[str, object] | None = None,
        ros_args: Sequence[str] = (),
        params_file: bool = False,
        node_name: str | None = None,
        wait: bool = True,
    ) -> NodeProcess:
        """Start an installed executable as `ros2 run <package> <executable>` would.

        Args:
            executable: its name under lib/<package>/.
            package: the package it belongs to (yours, or this one).
            parameters: ROS parameters for it (`-p NAME:=VALUE`).
            ros_args: further ROS arguments (e.g. ['-r', 'from:=to']); the rig's namespace is
                passed already.
            params_file: pass the rig's parameter file to it too.
            node_name: the name of its node (default: the executable's name).
            wait: return once that node has joined the graph.
        """
        args = self._ros_args(parameters or {}, params_file) + self.ros_args + list(ros_args)
        process = self._start(executable, [installed_executable(executable, package), *args])
        if wait:
            self._wait_for_node(node_name or executable, process)
        return process

    def run(self, command: Sequence[str | Path], *, name: str | None = None) -> NodeProcess:
        """Start any command (your node, a script) in `env`; it is stopped at the end."""
        return self._start(name or Path(str(command[0])).name, command)

    def _wait_for_node(self, node: str, process: NodeProcess | None = None) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        while (node, self._observer.namespace) not in self._observer.node_names():
            self.check_processes()
            if time.monotonic() > deadline:
                raise RigError(f'{node} did not join the graph within {START_TIMEOUT_S:g} s')
            self._observer.spin_once(SPIN_PERIOD_S)

    def check_processes(self) -> None:
        """Raise RigError if a process has failed (ended with a code other than 0) on its own.

        A process that ends with 0 on its own (a script that has done its job) is no error.
        """
        for process in self.processes:
            code = process.poll()
            if code is None or process.stopped:
                continue
            self.exit_codes[process.name] = process.stop()
            if code != 0:
                raise RigError(
                    f'{process.name} exited with code {code}; its log ({process.log_path}) '
                    f'ends:\n{process.log_tail()}'
                )

    # -- state and waiting -------------------------------------------------------------------

    @property
    def state(self) -> RigState | None:
        """The latest report (after spinning briefly), or None before the first."""
        self._observer.spin_once(0.0)
        return self._observer.state()

    @property
    def time(self) -> float:
        """Rig time since the simulator started (s); -1 before the first report."""
        state = self.state
        return state.time if state is not None else -1.0

    @property
    def fault(self) -> str | None:
        """The rig's latched fault as its diagnostics last reported it (1 Hz), or None."""
        return self._observer.fault

    def wait_until(
        self, condition: Callable[[RigState], Any], *, timeout_s: float = 60.0
    ) -> RigState:
        """Wait until `condition(state)` is true for a new report; returns that state.

        Raises:
            RigError: `timeout_s` of wall time passed (the message gives the last state), or a
                process ended on its own.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            self.check_processes()
            state = self._observer.state()
            if state is not None and condition(state):
                return state
            if time.monotonic() > deadline:
                raise RigError(f'condition not met within {timeout_s:g} s; last state: {state}')
            self._observer.spin_once(SPIN_PERIOD_S)

    def wait_until_time(self, t_s: float, *, timeout_s: float | None = None) -> RigState:
        """Wait until the rig's time has reached `t_s` (s); default timeout 60 s + 3 t_s."""
        limit = timeout_s if timeout_s is not None else 60.0 + 3.0 * t_s
        return self.wait_until(lambda state: state.time >= t_s, timeout_s=limit)

    def wait_for_fault(self, *, timeout_s: float = 30.0) -> str:
        """Wait until the diagnostics report a latched fault; returns it."""
        deadline = time.monotonic() + timeout_s
        while self._observer.fault is None:
            self.check_processes()
            if time.monotonic() > deadline:
                raise RigError(f'no fault reported within {timeout_s:g} s')
            self._observer.spin_once(SPIN_PERIOD_S)
        return self._observer.fault

    # -- services ----------------------------------------------------------------------------

    def reset(self) -> str:
        """`~/reset`: drive at rest at the start, faults cleared; a new command must follow."""
        message = self._observer.trigger(f'{SIMULATOR}/reset')
        self._observer.fault = None
        return message

    def pause(self) -> str:
        """`~/pause`."""
        return self._observer.trigger(f'{SIMULATOR}/pause')

    def resume(self) -> str:
        """`~/resume`."""
        return self._observer.trigger(f'{SIMULATOR}/resume')

    # -- the end -----------------------------------------------------------------------------

    def stop(self) -> RigData:
        """Stop every process (yours first, the simulator last) and read the recorded run.

        Raises:
            RigError: a process did not stop cleanly (exit code other than 0), e.g. the
                simulator lost recorded messages; the message says which.
        """
        if self._data is not None:
            return self._data
        failures = []
        for process in [p for p in reversed(self.processes) if p is not self.simulator] + [
            self.simulator
        ]:
            result = process.stop()  # the result it had, if stopped already
            self.exit_codes[process.name] = result
            if result.code != 0:
                failures.append(f'{process.name} exited with code {result.code}')
        self._observer.close()
        if failures:
            raise RigError('; '.join(failures) + f' (logs in {self.directory / "logs"})')
        self._data = read_rig_data(self.bag, namespace=self.namespace)
        return self._data

    def close(self) -> None:
        """Stop everything and release the domain, whatever state it is in; idempotent."""
        for process in reversed(self.processes):
            self.exit_codes[process.name] = process.stop()
        if hasattr(self, '_observer'):
            self._observer.close()
        self._domain.__exit__(None, None, None)

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_rig_data(bag: Path, *, namespace: str = '/') -> RigData:
    """The rig's recorded run (its own bag, the rig in `namespace`) as RigData."""
    from hoist_rig_sim.analysis import read_recording

    recording = read_recording(bag, namespace=namespace)
    rope = recording.rope
    origin_ns = 0  # the stamp of rig time 0: the first rope state's stamp minus its time
    if len(rope.get('stamp', ())):
        origin_ns = round((rope['stamp'][0] - rope['t'][0]) * NS_PER_S)

    def seconds(stamps_ns: NDArray[np.int64]) -> FloatArray:
        return (stamps_ns - origin_ns) / NS_PER_S

    return RigData(
        imu_time=seconds(recording.imu_stamp_ns),
        imu=recording.imu,
        joint_time=seconds(recording.joint_stamp_ns),
        joint_position=recording.sheave_angle,
        joint_velocity=recording.sheave_speed,
        joint_effort=recording.sheave_torque,
        rope=rope,
        applied=recording.applied,
        recording=recording,
    )


class _Observer:
    """The test's own view of the rig: rope state and diagnostics, services; spun on demand."""

    def __init__(self, domain_id: int, namespace: str = '/') -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        rclpy.init(
            context=self.context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        # In the rig's namespace: relative topic and service names are the rig's.
        self.node = rclpy.create_node('rig_test_kit', context=self.context, namespace=namespace)
        self.namespace = self.node.get_namespace()
        self._simulator = f'{self.namespace.rstrip("/")}/{SIMULATOR}'  # its diagnostics name
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.fault: str | None = None
        self._rope: dict[str, float] | None = None
        self._origin: float | None = None
        self._closed = False
        # Best effort: the kit never holds a reliable writer back (nor a lockstep period).
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64MultiArray

        rope_state = topics.relative(topics.ROPE_STATE)
        self.node.create_subscription(Float64MultiArray, rope_state, self._on_rope, qos)
        self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, 10
        )

    def _on_rope(self, message: Any) -> None:
        labels = message.layout.dim[0].label.split(',')
        values = dict(zip(labels, message.data, strict=False))
        if self._origin is None:
            self._origin = values['stamp'] - values['t']
        self._rope = values

    def _on_diagnostics(self, message: Any) -> None:
        for status in message.status:
            if status.name.split(':')[0].strip() != self._simulator:
                continue
            # 'FAULT: lower limit switch, call ~/reset' (latched limit switch or divergence).
            text = str(status.message)
            if text.startswith(FAULT_PREFIX):
                self.fault = text[len(FAULT_PREFIX) :].split(', call ')[0]
            else:
                self.fault = None

    def state(self) -> RigState | None:
        if self._rope is None or self._origin is None:
            return None
        rope = self._rope
        return RigState(
            time=rope['stamp'] - self._origin,
            length=rope['l'],
            speed=rope['v'],
            fault=self.fault,
            values=dict(rope),
        )

    def spin_once(self, timeout_s: float) -> None:
        if not self._closed:
            self.executor.spin_once(timeout_sec=timeout_s)

    def node_names(self) -> list[tuple[str, str]]:
        return list(self.node.get_node_names_and_namespaces())

    def trigger(self, service: str, timeout_s: float = 10.0) -> str:
        from std_srvs.srv import Trigger

        client: Any = self.node.create_client(Trigger, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise RigError(f'service {service} is not available')
            future = client.call_async(Trigger.Request())
            self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
            response = future.result()
            if response is None:
                raise RigError(f'{service} did not answer within {timeout_s:g} s')
            if not response.success:
                raise RigError(f'{service} refused: {response.message}')
            return str(response.message)
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


# -- the pytest plugin ---------------------------------------------------------------------------


def pytest_configure(config: pytest.Config) -> None:
    """Register the `rig` marker."""
    config.addinivalue_line(
        'markers',
        'rig(**options): options of the `rig` fixture (hoist_rig_sim.testing.Rig arguments: '
        'lockstep, lockstep_topics, parameters, params_file, start_paused, namespace)',
    )


@pytest.fixture
def rig_factory(tmp_path: Path) -> Iterator[Callable[..., Rig]]:
    """Start rigs with `rig_factory(**options)` (the arguments of `Rig`); all closed at the end."""
    rigs: list[Rig] = []

    def start(**options: Any) -> Rig:
        rig = Rig(tmp_path / f'rig{len(rigs) + 1}', **options)
        rigs.append(rig)
        return rig

    yield start
    for rig in rigs:
        rig.close()


@pytest.fixture
def rig(request: pytest.FixtureRequest, rig_factory: Callable[..., Rig]) -> Rig:
    """The rig simulator for this test: options from `@pytest.mark.rig(...)`."""
    marker = request.node.get_closest_marker('rig')
    options = dict(marker.kwargs) if marker is not None else {}
    return rig_factory(**options)
