"""Test kit: a pytest plugin that puts the emulated rig under your controller's tests.

Installed as the `pytest11` entry point `hoist_rig_sim`, so any pytest run in an environment
with this package (after `source install/setup.bash`) has the fixture `rig`::

    import pytest

    @pytest.mark.rig(lockstep=False, parameters={'travel.max_length': 1.8})
    def test_my_controller_reaches_the_bottom(rig):
        rig.run_node('vfd_controller')                         # an installed executable
        rig.run(['python3', 'my_controller.py'], node_name='mine')  # any command, in rig.env
        rig.wait_until(lambda state: state.length > 1.79, timeout_s=30.0)
        data = rig.stop()                                       # numpy arrays of the run
        assert data.joint_position.max() > 19.0

`rig` starts `rig_simulator` in its own process on a ROS_DOMAIN_ID of its own (held by a lock
file for the whole test, shared with every other user of `acquire_domain`), with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set, recording its own run
(`record.bag_path`: every IMU sample, joint state, rope state and applied input, lossless).
The domain is a free one of the `--rig-domain-ids` option (pytest command line or ini
`rig_domain_ids`, e.g. `30-39`) when given, else the one `ROS_DOMAIN_ID` names when it is set,
else a free one of DOMAIN_IDS.
Processes started through it are always stopped (SIGINT, then SIGKILL) when the test ends.
Options come from the marker `@pytest.mark.rig(...)` (the arguments of `Rig`); the fixture
`rig_factory` starts further rigs, e.g. two lockstep runs to compare. With `namespace='/lab1'`
the simulator and every node started by `run_node` run under /lab1 (topics /lab1/hoist/...,
services /lab1/rig_simulator/...): give your own commands `rig.ros_args` to follow. In
lockstep, `rig.run_until(t)` (or the option `duration`) ends the run at rig time t exactly, so
two runs give the same bag message for message. A failing test's report carries, for each rig,
the bag's path, the end of each process's log and a small plot of the run.

What a controller must do to drive the rig: msg_docs/controller_guide.md.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
import contextlib
from dataclasses import dataclass, field
import fcntl
import math
import os
from pathlib import Path
import random
import re
import tempfile
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
import pytest

from hoist_rig_sim import topics
from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.processes import (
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
# The rope state's `fault` entry (msg_docs/rig_simulator.md) by code.
FAULT_NAMES = {1: 'upper limit switch', 2: 'lower limit switch', 3: 'rope model diverged'}
DURATION = 'lockstep.duration'  # the simulator's parameter that ends a lockstep run (s)
DOMAIN_VARIABLE = 'ROS_DOMAIN_ID'
LOG_TAIL_LINES = 15  # of each process's log, in an error and in a failing test's report
HISTORY = 100_000  # rope states the kit keeps for a failing test's plot (33 min at 50 Hz)
FloatArray = NDArray[np.float64]

__all__ = [
    'DOMAIN_IDS',
    'LOCK_DIR',
    'Rig',
    'RigData',
    'RigError',
    'RigState',
    'acquire_domain',
    'domain_ids',
    'private_domain',
]


# -- ROS domains held by lock files ------------------------------------------------------------


def acquire_domain(candidates: Iterable[int] | None = None) -> tuple[int, int]:
    """Lock a free ROS_DOMAIN_ID; returns it with the open lock file descriptor.

    The lock (flock on LOCK_DIR/<id>.lock) holds until the descriptor is closed or the process
    ends, so concurrent test runs, rigs and benchmarks never share a domain.

    Args:
        candidates: the ids to choose from (default DOMAIN_IDS), in random order.

    Raises:
        RuntimeError: every candidate is held.
    """
    LOCK_DIR.mkdir(exist_ok=True)
    with contextlib.suppress(OSError):
        LOCK_DIR.chmod(0o1777)  # shared by every user of the machine, like /tmp
    ids = list(DOMAIN_IDS if candidates is None else candidates)
    random.shuffle(ids)
    for domain_id in ids:
        fd = os.open(LOCK_DIR / f'{domain_id}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return domain_id, fd
    shown = ids[0] if len(ids) == 1 else (DOMAIN_IDS if candidates is None else sorted(ids))
    raise RuntimeError(f'every ROS_DOMAIN_ID in {shown} is taken by another test run or rig')


@contextlib.contextmanager
def private_domain(candidates: Iterable[int] | None = None) -> Iterator[int]:
    """A ROS_DOMAIN_ID (one of `candidates`, default DOMAIN_IDS) held for the block."""
    domain_id, fd = acquire_domain(candidates)
    try:
        yield domain_id
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def domain_ids(option: str | None = None) -> list[int]:
    """The ids a rig may take: `option` when given, else ROS_DOMAIN_ID when set, else DOMAIN_IDS.

    Args:
        option: `--rig-domain-ids` / ini `rig_domain_ids`: `A-B` (inclusive) or `a,b,c`.

    Raises:
        RigError: the option or ROS_DOMAIN_ID is not a domain id (0-232) or a range of them.
    """
    if option:
        return _parse_ids(option, 'rig_domain_ids')
    variable = os.environ.get(DOMAIN_VARIABLE, '').strip()
    if variable:
        return _parse_ids(variable, DOMAIN_VARIABLE)
    return list(DOMAIN_IDS)


_ids_default = domain_ids  # Rig's argument of the same name hides the function


def _parse_ids(text: str, name: str) -> list[int]:
    try:
        if re.fullmatch(r'\s*\d+\s*-\s*\d+\s*', text):
            low, high = (int(part) for part in text.split('-'))
            ids = list(range(low, high + 1))
        else:
            ids = [int(part) for part in text.split(',')]
    except ValueError:
        ids = []
    if not ids or any(not 0 <= domain_id <= 232 for domain_id in ids):
        raise RigError(f'{name} {text!r}: not a ROS domain id (0-232), a range A-B or a list a,b')
    return ids


# -- what the rig reports ----------------------------------------------------------------------


class RigError(HoistRigSimError):
    """The rig or a process of the test did not do what was asked; the message says what."""


@dataclass(frozen=True)
class RigState:
    """The rig as its last rope state reported it (50 Hz of rig time, and at once on a fault).

    Attributes:
        time: rig time since the simulator started (s); resets do not restart it.
        length: rope length (m).
        speed: rope speed (m/s), + lowering.
        fault: the latched fault ('upper limit switch', 'lower limit switch', 'rope model
            diverged') or None.
        fault_time: rig time (s) of the sample at which that fault latched, or None.
        values: every entry of the rope state by label (msg_docs/rig_simulator.md).
    """

    time: float
    length: float
    speed: float
    fault: str | None
    values: Mapping[str, float] = field(default_factory=dict)
    fault_time: float | None = None


@dataclass(frozen=True)
class RigData:
    """The recorded run as numpy arrays; every `*_time` and 'time' in s of rig time.

    One time base: rig time since the simulator started (resets do not restart it), as
    `RigState.time`. The stamps as published stay beside it ('stamp': wall-clock epoch seconds
    in real time, rig time in lockstep or on simulated time); `origin` is the stamp of rig time 0.

    Attributes:
        imu_time: IMU sample times (s), exactly 1 / accelerometer.rate apart.
        imu: linear acceleration (N x 3) (m/s^2): x down the rope, y transverse, z.
        joint_time: joint-state times (s).
        joint_position: sheave angle (rad), 0 at the top, + paying out.
        joint_velocity: sheave speed (rad/s).
        joint_effort: sheave torque (N m).
        rope: rope-state entry label -> values, e.g. 'l' (m), 'energy' (J), 'fault' (code), and
            'time' (s, rig time; the entry 't' restarts at each reset).
        applied: per sample, the inputs the simulator applied: 'time' (s, rig time), 'stamp'
            (s, as published), 'motor_setpoint' (rad/s), 'exciter_command' (m), 'command_age'
            (s).
        recording: everything read from the bag (`hoist_rig_sim.analysis.Recording`).
        origin: the stamp (s) of rig time 0.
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
    origin: float = 0.0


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
        duration: lockstep: the run ends at this rig time (s; `lockstep.duration`): the rig
            stops stepping and completes its bag, whenever `stop()` comes.
        domain_ids: the ROS_DOMAIN_IDs to choose from (default: `domain_ids()`).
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
        duration: float | None = None,
        domain_ids: Sequence[int] | None = None,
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
        self._paused = start_paused
        if duration is not None and not lockstep:
            raise RigError('duration ends a lockstep run: give lockstep=True too')
        self._domain = private_domain(domain_ids if domain_ids is not None else _ids_default())
        self._domain_held = False
        self.domain_id = self._domain.__enter__()
        self._domain_held = True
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
            if duration is not None:
                values[DURATION] = float(duration)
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

    def run(
        self,
        command: Sequence[str | Path],
        *,
        name: str | None = None,
        node_name: str | None = None,
    ) -> NodeProcess:
        """Start any command (your node, a script) in `env`; it is stopped at the end.

        Args:
            command: the program and its arguments.
            name: the process's name in logs and errors (default: the program's file name).
            node_name: return once a node of this name has joined the graph (default: at once).
        """
        process = self._start(name or Path(str(command[0])).name, command)
        if node_name is not None:
            self.wait_for_node(node_name)
        return process

    def wait_for_node(self, node: str, *, timeout_s: float = START_TIMEOUT_S) -> None:
        """Wait until a node named `node` is in the graph (RigError after `timeout_s`)."""
        self._wait_for_node(node, timeout_s=timeout_s)

    def _wait_for_node(
        self, node: str, process: NodeProcess | None = None, timeout_s: float = START_TIMEOUT_S
    ) -> None:
        deadline = time.monotonic() + timeout_s
        while (node, self._observer.namespace) not in self._observer.node_names():
            self.check_processes()
            if time.monotonic() > deadline:
                raise RigError(f'{node} did not join the graph within {timeout_s:g} s')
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
        """The rig's latched fault, or None: from its rope state, which carries it at once.

        Before the first rope state, and for a stepping thread that stopped on an error, the
        1 Hz diagnostics say it.
        """
        self._observer.spin_once(0.0)
        return self._observer.current_fault()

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

    def run_until(self, t_s: float, *, timeout_s: float | None = None) -> RigState:
        """Run to rig time `t_s` (s) and end the run there; returns the last state.

        In lockstep the simulator's `lockstep.duration` is set to `t_s` (refused when the rig
        has passed it: start the rig with `duration=` then): it stops stepping at the first
        sample at or after `t_s` and completes its bag, so two runs give the same recording
        message for message. In real time the rig is paused once its time has reached `t_s`:
        the recording ends where the pause lands, a little later.
        Default timeout 60 s + 3 t_s.

        Raises:
            RigError: refused, the timeout passed, or a process ended on its own.
        """
        limit = timeout_s if timeout_s is not None else 60.0 + 3.0 * t_s
        if not self.lockstep:
            state = self.wait_until_time(t_s, timeout_s=limit)
            self.pause()
            return self.wait_until(lambda latest: latest.time >= state.time, timeout_s=1.0)
        self._observer.set_parameter(f'/{SIMULATOR}', DURATION, float(t_s))
        end = t_s - 1e-9  # the run ends at the first sample at or after t_s
        return self.wait_until(lambda state: state.time >= end, timeout_s=limit)

    def wait_for_fault(self, *, timeout_s: float = 30.0) -> str:
        """Wait until the rig reports a latched fault (its rope state, at once); returns it."""
        deadline = time.monotonic() + timeout_s
        while (fault := self._observer.current_fault()) is None:
            self.check_processes()
            if time.monotonic() > deadline:
                raise RigError(f'no fault reported within {timeout_s:g} s')
            self._observer.spin_once(SPIN_PERIOD_S)
        return fault

    # -- services ----------------------------------------------------------------------------

    def reset(self, *, timeout_s: float = 30.0) -> RigState | None:
        """`~/reset`: drive at rest at the start, faults cleared; a new command must follow.

        Returns the first state the rig reports after the reset (so never the one before it),
        or None while paused (nothing is reported until `resume()`).
        """
        message = self._observer.trigger(f'{SIMULATOR}/reset')
        self._observer.diagnostics_fault = None
        if self._paused:
            return None
        found = re.search(r'reset at stamp (\S+) s', message)
        reset_stamp = float(found[1]) if found else math.inf
        return self.wait_until(
            lambda state: state.values['stamp'] > reset_stamp, timeout_s=timeout_s
        )

    def pause(self) -> str:
        """`~/pause`."""
        message = self._observer.trigger(f'{SIMULATOR}/pause')
        self._paused = True
        return message

    def resume(self) -> str:
        """`~/resume`."""
        message = self._observer.trigger(f'{SIMULATOR}/resume')
        self._paused = False
        return message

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
                how = 'did not stop on SIGINT and was killed' if result.killed else 'exited'
                failures.append(
                    f'{process.name} {how} with code {result.code}; its log '
                    f'({process.log_path}) ends:\n{process.log_tail(LOG_TAIL_LINES)}'
                )
        self._observer.close()
        self._release_domain()
        if failures:
            raise RigError('\n'.join(failures) + f'\n(logs in {self.directory / "logs"})')
        self._data = read_rig_data(self.bag, namespace=self.namespace)
        return self._data

    def close(self) -> None:
        """Stop everything and release the domain, whatever state it is in; idempotent."""
        for process in reversed(self.processes):
            self.exit_codes[process.name] = process.stop()
        if hasattr(self, '_observer'):
            self._observer.close()
        self._release_domain()

    def _release_domain(self) -> None:
        """Once every process has stopped: the domain is free for the next rig."""
        if self._domain_held:
            self._domain_held = False
            self._domain.__exit__(None, None, None)

    # -- a failing test's report -------------------------------------------------------------

    def report_sections(self) -> list[tuple[str, str]]:
        """What a failing test's report shows of this rig: bag, log tails, a plot's path."""
        where = 'complete' if self._data is not None else 'complete once the rig is stopped'
        sections = [(f'rig {self.directory.name}: bag', f'{self.bag} ({where})')]
        for process in self.processes:
            tail = process.log_tail(LOG_TAIL_LINES) or '(empty)'
            sections.append((f'rig {self.directory.name}: {process.name} log', tail))
        plot = self.directory / 'failure.png'
        try:
            self.plot(plot)
            sections.append((f'rig {self.directory.name}: plot', str(plot)))
        except Exception as error:  # a report must come whatever the plot does
            sections.append((f'rig {self.directory.name}: plot', f'not drawn: {error!r}'))
        return sections

    def plot(self, path: Path) -> Path:
        """A small plot of the run so far: sensor acceleration, length, commands (PNG)."""
        return _plot_run(self._run_series(), path)

    def _run_series(self) -> dict[str, FloatArray]:
        """Times (s of rig time) and values to plot: the recording once stopped, else live."""
        data = self._data
        if data is not None and len(data.imu_time):
            return {
                'imu_time': data.imu_time,
                'accel': data.imu[:, 1],
                'rope_time': data.rope.get('time', np.empty(0)),
                'length': data.rope.get('l', np.empty(0)),
                'command_time': data.applied.get('time', np.empty(0)),
                'motor_setpoint': data.applied.get('motor_setpoint', np.empty(0)),
                'exciter_command': data.applied.get('exciter_command', np.empty(0)),
            }
        history = self._observer.history()
        return {
            'imu_time': history['time'],
            'accel': history['accel_sensor'],
            'rope_time': history['time'],
            'length': history['l'],
            'command_time': history['time'],
            'motor_setpoint': history['motor_setpoint'],
            'exciter_command': history['exciter_command'],
        }

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_rig_data(bag: Path, *, namespace: str = '/') -> RigData:
    """The rig's recorded run (its own bag, the rig in `namespace`) as RigData."""
    from hoist_rig_sim.analysis import read_recording

    recording = read_recording(bag, namespace=namespace)
    rope = dict(recording.rope)
    applied = dict(recording.applied)
    origin_ns = 0  # the stamp of rig time 0: the first rope state's stamp minus its time
    if len(rope.get('stamp', ())):
        origin_ns = round((rope['stamp'][0] - rope['t'][0]) * NS_PER_S)
    origin_s = origin_ns / NS_PER_S
    for entries in (rope, applied):
        if 'stamp' in entries:
            entries['time'] = _rig_time(entries['stamp'], origin_ns)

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
        applied=applied,
        recording=recording,
        origin=origin_s,
    )


def _rig_time(stamps_s: FloatArray, origin_ns: int) -> FloatArray:
    """Stamps (s, float64) as rig time (s): to the ns, then from the origin (no 0.2 us loss)."""
    return (np.round(stamps_s * NS_PER_S).astype(np.int64) - origin_ns) / NS_PER_S


def _plot_run(series: Mapping[str, FloatArray], path: Path) -> Path:
    """Three small panels over rig time: transverse acceleration, length, both commands."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    figure, (accel, length, commands) = plt.subplots(3, 1, figsize=(6.4, 5.6), sharex=True)
    try:
        accel.plot(series['imu_time'], series['accel'], linewidth=0.5)
        accel.set_ylabel('a_y (m/s^2)')
        length.plot(series['rope_time'], series['length'])
        length.set_ylabel('l (m)')
        commands.plot(series['command_time'], series['motor_setpoint'], label='motor (rad/s)')
        commands.set_ylabel('motor (rad/s)')
        exciter = commands.twinx()
        exciter.plot(
            series['command_time'], 1e3 * series['exciter_command'], color='C1', linewidth=0.5
        )
        exciter.set_ylabel('exciter (mm)')
        commands.set_xlabel('rig time (s)')
        figure.tight_layout()
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=72)
    finally:
        plt.close(figure)
    return path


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
        self.diagnostics_fault: str | None = None
        self._rope: dict[str, float] | None = None
        self._origin: float | None = None
        self._history: deque[tuple[float, float, float, float, float]] = deque(maxlen=HISTORY)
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
        self._history.append(
            (
                values['stamp'] - self._origin,
                values['accel_sensor'],
                values['l'],
                values['motor_setpoint'],
                values['exciter_command'],
            )
        )

    def _on_diagnostics(self, message: Any) -> None:
        for status in message.status:
            if status.name.split(':')[0].strip() != self._simulator:
                continue
            # 'FAULT: lower limit switch, call ~/reset' (latched limit switch or divergence).
            text = str(status.message)
            if text.startswith(FAULT_PREFIX):
                self.diagnostics_fault = text[len(FAULT_PREFIX) :].split(', call ')[0]
            elif text.startswith('stepping stopped'):
                self.diagnostics_fault = text
            else:
                self.diagnostics_fault = None

    def current_fault(self) -> str | None:
        """The rope state's fault; the diagnostics' before the first one or if stepping died."""
        state = self.state()
        if state is None or 'fault' not in state.values:
            return self.diagnostics_fault
        if state.fault is not None:
            return state.fault
        # a divergence in the first sample of a block, or a stepping thread that died, has no
        # rope state of its own; a limit switch always has one (so no stale one after a reset)
        diagnosed = self.diagnostics_fault
        return None if diagnosed is None or 'limit switch' in diagnosed else diagnosed

    def state(self) -> RigState | None:
        if self._rope is None or self._origin is None:
            return None
        rope = self._rope
        code = int(rope.get('fault', 0.0))
        fault = FAULT_NAMES.get(code, f'fault code {code}') if code else None
        return RigState(
            time=rope['stamp'] - self._origin,
            length=rope['l'],
            speed=rope['v'],
            fault=fault if 'fault' in rope else self.diagnostics_fault,
            values=dict(rope),
            fault_time=rope['fault_stamp'] - self._origin if fault else None,
        )

    def history(self) -> dict[str, FloatArray]:
        """The rope states received: 'time' (s of rig time) and four entries, as arrays."""
        columns = np.array(self._history, dtype=np.float64).reshape(-1, 5).T
        names = ('time', 'accel_sensor', 'l', 'motor_setpoint', 'exciter_command')
        return dict(zip(names, columns, strict=True))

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

    def set_parameter(self, node: str, name: str, value: object, timeout_s: float = 10.0) -> None:
        """Set one parameter of another node (RigError with its reason when refused)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client: Any = self.node.create_client(SetParameters, f'{node}/set_parameters')
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise RigError(f'{node} offers no set_parameters service')
            request = SetParameters.Request()
            request.parameters = [Parameter(name, value=value).to_parameter_msg()]  # type: ignore[call-overload]
            future = client.call_async(request)
            self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
            response = future.result()
            if response is None:
                raise RigError(f'{node} did not answer within {timeout_s:g} s')
            refused = [result.reason for result in response.results if not result.successful]
            if refused:
                raise RigError(f'{node} refused {name} = {value!r}: {refused[0]}')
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


_RIGS = pytest.StashKey[list[Rig]]()
DOMAIN_OPTION_HELP = (
    'ROS_DOMAIN_IDs the rig fixtures take, A-B or a,b,c (default: ROS_DOMAIN_ID when set, '
    f'else {DOMAIN_IDS.start}-{DOMAIN_IDS.stop - 1})'
)


def pytest_addoption(parser: pytest.Parser) -> None:
    """`--rig-domain-ids` and the ini value `rig_domain_ids`."""
    parser.addoption('--rig-domain-ids', default=None, help=DOMAIN_OPTION_HELP)
    parser.addini('rig_domain_ids', DOMAIN_OPTION_HELP, default='')


def pytest_configure(config: pytest.Config) -> None:
    """Register the `rig` marker."""
    config.addinivalue_line(
        'markers',
        'rig(**options): options of the `rig` fixture (hoist_rig_sim.testing.Rig arguments: '
        'lockstep, lockstep_topics, parameters, params_file, start_paused, namespace, duration)',
    )


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    """A failing test's report: each rig's bag path, the end of each log, a plot of the run.

    As report sections (shown under the failure); with pytest-html, the plot as an image too.
    """
    outcome: Any = yield
    report = outcome.get_result()
    rigs = item.stash.get(_RIGS, [])
    if report.when != 'call' or not report.failed or not rigs:
        return
    for rig in rigs:
        for title, text in rig.report_sections():
            report.sections.append((title, text))
            if title.endswith(': plot') and text.endswith('.png'):
                _attach_image(report, text)


def _attach_image(report: pytest.TestReport, path: str) -> None:
    """The plot in pytest-html's report, when that plugin is installed."""
    try:
        import pytest_html
    except ImportError:
        return
    images = [*getattr(report, 'extras', []), pytest_html.extras.png(path)]
    setattr(report, 'extras', images)  # noqa: B010  pytest-html's attribute, not pytest's


def _configured_ids(config: pytest.Config) -> list[int]:
    option = config.getoption('--rig-domain-ids', default=None) or config.getini('rig_domain_ids')
    return domain_ids(str(option) if option else None)


@pytest.fixture
def rig_factory(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Callable[..., Rig]]:
    """Start rigs with `rig_factory(**options)` (the arguments of `Rig`); all closed at the end."""
    rigs: list[Rig] = []
    request.node.stash[_RIGS] = rigs
    ids = _configured_ids(request.config)

    def start(**options: Any) -> Rig:
        options.setdefault('domain_ids', ids)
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
