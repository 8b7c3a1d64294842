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

from collections.abc import Callable, Iterator, Mapping, Sequence
import math
import os
from pathlib import Path
import re
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
import pytest

from hoist_rig_sim.domains import (
    DOMAIN_IDS,
    LOCK_DIR,
    acquire_domain,
    domain_ids,
    private_domain,
)
from hoist_rig_sim.domains import domain_ids as default_domain_ids
from hoist_rig_sim.errors import RigError
from hoist_rig_sim.processes import (
    DISCOVERY_RANGE,
    LOCALHOST,
    NodeProcess,
    StopResult,
    installed_executable,
    parameter_arguments,
    ros_environment,
)
from hoist_rig_sim.rig_data import RigData, plot_run, read_rig_data
from hoist_rig_sim.rig_view import RigObserver, RigState

if TYPE_CHECKING:
    pass

SIMULATOR = 'rig_simulator'
NS_PER_S = 1_000_000_000
START_TIMEOUT_S = 120.0  # a first start compiles the numba kernels into their cache
SPIN_PERIOD_S = 0.02
DURATION = 'lockstep.duration'  # the simulator's parameter that ends a lockstep run (s)
LOG_TAIL_LINES = 15  # of each process's log, in an error and in a failing test's report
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
        self._domain = private_domain(
            domain_ids if domain_ids is not None else default_domain_ids()
        )
        self._domain_held = False
        self.domain_id = self._domain.__enter__()
        self._domain_held = True
        self.env = ros_environment(domain_id=self.domain_id)
        os.environ.setdefault(DISCOVERY_RANGE, LOCALHOST)  # this process's own observer too
        try:
            self._observer = RigObserver(self.domain_id, namespace)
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
        return plot_run(self._run_series(), path)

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
