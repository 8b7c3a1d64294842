"""`rig_simulator`: the emulated hoisting rig: in real time, on its own time, or in lockstep.

It subscribes to the motor speed setpoint and the exciter command, advances
`hoist_rig_sim.rig.RigSimulation` one accelerometer sample at a time, and publishes the IMU
sample, the sheave joint, the rope's state, /diagnostics and, away from real time, /clock.
msg_docs/rig_simulator.md lists every topic, service and parameter.

This module is the wiring: parameters, publishers, subscriptions, services, diagnostics. The
stepping itself (command gate, requests, pause/step/reset, pacing, lockstep, faults) is
`hoist_rig_sim.rig.engine.RigEngine`, which runs on a thread of its own. Its command takes are
raw takes from subscriptions in a callback group that no executor runs (a command costs no
executor cycle), and its outputs are serialized templates published as bytes; the same bytes go
into the simulator's own bag with `record.bag_path`. The executor serves only the services, the
parameter services and the 1 Hz diagnostics timer; services and parameter changes reach the
stepping thread as requests, which it runs between two samples while the caller waits.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack
import sys
import threading
import time
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from hoist_rig_sim import node_parameters, topics
from hoist_rig_sim.errors import HoistRigSimError
from hoist_rig_sim.files import check_output_folder
from hoist_rig_sim.node_parameters import rig_simulator as rig_simulator_table
from hoist_rig_sim.nodes import _diagnostics as diag
from hoist_rig_sim.nodes._cli import parse_node_arguments, spin_node
from hoist_rig_sim.nodes._graph import rig_guard
from hoist_rig_sim.nodes._params import SchemaCheckedNode, parameters_help, specs_of
from hoist_rig_sim.nodes._polled import PolledCallbackGroup
from hoist_rig_sim.nodes._rig_outputs import (
    RosOutputs,
    full_topic_name,
    published_qos,
    raw_take,
)
from hoist_rig_sim.nodes._rope_markers import RopeMarkers
from hoist_rig_sim.rclpy_internals import RCLError, new_wait_set
from hoist_rig_sim.rig import RigConfig, RigSimulation
from hoist_rig_sim.rig.bag_sink import BagSink
from hoist_rig_sim.rig.engine import (
    CommandGate,
    EngineSettings,
    RigEngine,
    SystemClock,
    thread_priorities,
)
from hoist_rig_sim.rig.pacing import NS_PER_S

NODE_NAME = 'rig_simulator'
SPEED_COMMAND_TOPIC = topics.SPEED_COMMAND
EXCITER_COMMAND_TOPIC = topics.EXCITER_COMMAND
IMU_TOPIC = topics.IMU
JOINT_STATES_TOPIC = topics.JOINT_STATES
ROPE_STATE_TOPIC = topics.ROPE_STATE
CLOCK_TOPIC = topics.CLOCK
APPLIED_INPUTS_TOPIC = topics.APPLIED_INPUTS

LOCKSTEP_DEPTH = 100  # reliable, keep last 100 on the command topics in lockstep

# The table (node_parameters.rig_simulator) is the core's schemas: the ROS-free rig, its
# EngineSettings and its RigConfig refuse a value with the same line.
PARAMETERS = specs_of(node_parameters.table(NODE_NAME))
SPECS = {spec.name: spec for spec in PARAMETERS}
# Changing any of these rebuilds the rig in its initial state: accepted only while paused.
REBUILD_NAMES = rig_simulator_table.REBUILD_NAMES

DESCRIPTION = (
    'The emulated hoisting rig: rope model + drive + exciter + accelerometer.\n'
    f'Subscribes {SPEED_COMMAND_TOPIC} (rad/s) and {EXCITER_COMMAND_TOPIC} (m), both\n'
    f'std_msgs/Float64; publishes {IMU_TOPIC} (sensor_msgs/Imu) at accelerometer.rate,\n'
    f'{JOINT_STATES_TOPIC}, {ROPE_STATE_TOPIC} (std_msgs/Float64MultiArray), /diagnostics,\n'
    'and /clock when real_time_factor != 1 or in lockstep. Services (std_srvs/Trigger):\n'
    '~/reset, ~/pause, ~/resume, ~/step (one sample, while paused). The topics are the\n'
    'names at the root: --ros-args -r __ns:=/lab1 moves them to /lab1/hoist/... (one rig per\n'
    'namespace). See msg_docs/rig_simulator.md.'
)


def rig_config(values: Mapping[str, object]) -> RigConfig:
    """The rig's configuration from the node's parameter values (ParameterError if invalid)."""
    return RigConfig.from_flat({name: values[name] for name in REBUILD_NAMES})


def engine_settings(
    values: Mapping[str, Any], sample_rate: float, resolve: Callable[[str], str]
) -> EngineSettings:
    """The engine's live settings from parameter values (ParameterError if invalid).

    Topics are full names: `resolve` (the node's `resolve_topic_name`) places the command
    topics and the relative names of `lockstep.topics` in the node's namespace.
    """
    commands = (SPEED_COMMAND_TOPIC, EXCITER_COMMAND_TOPIC)
    known = tuple(resolve(topics.relative(topic)) for topic in commands)
    resolved = {**values, 'lockstep.topics': _resolved(values['lockstep.topics'], resolve)}
    return EngineSettings.from_values(resolved, sample_rate, known_topics=known)


def _resolved(names: object, resolve: Callable[[str], str]) -> object:
    """Each topic name of a list resolved (a value that is no list is left to its schema)."""
    if not isinstance(names, list | tuple) or not all(isinstance(n, str) for n in names):
        return names
    return [_resolved_name(name, resolve) for name in names]


def _resolved_name(name: str, resolve: Callable[[str], str]) -> str:
    try:
        return resolve(name)
    except RCLError:  # not a valid topic name: refused as no command topic of the rig
        return name


class RigSimulator(SchemaCheckedNode):
    """The simulator node: parameters, interfaces and diagnostics around a RigEngine."""

    def __init__(self, **node_options: object) -> None:
        """Declare the parameters, build the rig, create the interfaces, start stepping.

        Raises:
            ParameterError: the start-up parameters do not make a valid rig.
            PathError, RecordingError: record.bag_path names a bag that exists or cannot be
                created.
        """
        # Before Node.__init__: rclpy destroys a node whose construction failed, at shutdown.
        self._thread: threading.Thread | None = None
        self._bag: BagSink | None = None
        self.engine: RigEngine | None = None
        super().__init__(NODE_NAME, **node_options)  # type: ignore[arg-type]
        self.declare_checked(PARAMETERS)
        values = self._values()
        if values['record.bag_path']:  # one line before any work (PathError)
            check_output_folder(values['record.bag_path'], option='record.bag_path', new=True)
        self._graph = rig_guard(self)  # one rig per namespace, right types on the commands
        rig = RigSimulation(rig_config(values))
        _warm_up(rig.config)
        if not values['allow_multiple_rigs']:
            self._graph.refuse_rivals()  # discovery ran during the warm-up
            self._graph.watch_start()
        settings = engine_settings(values, rig.config.accelerometer.rate, self.resolve_topic_name)
        thread_priorities(values['thread_priority'], values['other_threads_priority'])
        self._refused_parameters = 0
        self._diagnostics_mark = (time.monotonic_ns(), 0, 0)
        self._bag = self._open_bag(
            str(values['record.bag_path']), settings, rig.config.accelerometer.rate
        )
        self._outputs = RosOutputs(
            self,
            rig,
            frame_id=str(values['frame_id']),
            joint_name=str(values['joint_name']),
            sim_time=settings.sim_time,
            lockstep=settings.lockstep is not None,
            bag=self._bag,
        )
        self._markers = self._create_markers(values, lockstep=settings.lockstep is not None)
        self._subscriptions_by_topic: dict[str, Subscription] = {}
        speed = self._command_gate(SPEED_COMMAND_TOPIC, settings)
        exciter = self._command_gate(EXCITER_COMMAND_TOPIC, settings)
        self.engine = RigEngine(
            rig,
            settings,
            clock=SystemClock(),
            outputs=self._outputs,
            speed=speed,
            exciter=exciter,
            logger=self.get_logger(),
            paused=bool(values['start_paused']),
            thread_priority=int(values['thread_priority']),
            other_threads_priority=int(values['other_threads_priority']),
            lockstep_ready=self._lockstep_matched,
            wait_for_answers=self._wait_set_for(settings),
            on_stop=self._stop_node,
            on_finish=self._finish_recording,
        )
        self._stopped_guard = self.create_guard_condition(self._on_engine_stopped)
        self._create_services()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._thread = threading.Thread(target=self.engine.run, name='rig_stepping', daemon=True)
        self._thread.start()

    # -- set-up ------------------------------------------------------------------------------

    def _values(self) -> dict[str, Any]:
        return {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS}

    def _open_bag(self, path: str, settings: EngineSettings, imu_rate: float) -> BagSink | None:
        if not path:
            return None
        recorded = [IMU_TOPIC, JOINT_STATES_TOPIC, ROPE_STATE_TOPIC, APPLIED_INPUTS_TOPIC]
        if settings.sim_time:
            recorded.append(CLOCK_TOPIC)
        names = {topic: full_topic_name(self, topic) for topic in recorded}
        deadlines = settings.lockstep is None and settings.real_time_factor > 0.0
        bag = BagSink(
            path,
            {names[topic]: topics.MESSAGE_TYPES[topic] for topic in recorded},
            wait_when_full=not deadlines,  # no deadline to keep: wait for the writer, lose none
            # as mcap_recorder stores each node's (msg_docs/mcap_recorder.md): compare reads them
            custom_data={
                f'parameters.{self.get_fully_qualified_name()}': self._values(),
                'recording.clock': 'simulated' if settings.sim_time else 'wall',
            },
            offered_qos={names[t]: q for t, q in published_qos(imu_rate).items() if t in names},
        )
        self.get_logger().info(f'recording its own run into {bag.path}')
        return bag

    def _create_markers(self, values: Mapping[str, Any], *, lockstep: bool) -> RopeMarkers | None:
        """hoist/rope/markers at markers.rate (0: off; in lockstep only if markers.in_lockstep)."""
        rate = float(values['markers.rate'])
        if rate <= 0.0 or (lockstep and not values['markers.in_lockstep']):
            return None
        outputs = self._outputs
        markers = RopeMarkers(self, lambda: outputs.rope_view, rate_hz=rate)
        outputs.rope_view_wanted = markers.wanted
        return markers

    def _command_gate(self, root_name: str, settings: EngineSettings) -> CommandGate:
        topic = full_topic_name(self, root_name)  # the engine knows each topic by its full name
        if settings.lockstep is not None and topic in settings.lockstep.topics:
            qos = QoSProfile(depth=LOCKSTEP_DEPTH)  # reliable: no answer is ever dropped
        else:  # best effort matches reliable and best-effort publishers
            qos = QoSProfile(
                depth=10,
                reliability=ReliabilityPolicy.BEST_EFFORT,
                history=HistoryPolicy.KEEP_LAST,
            )
        subscription = self.create_subscription(
            Float64,
            topics.relative(root_name),
            _taken_by_the_stepping_thread,
            qos,
            callback_group=PolledCallbackGroup(),
        )
        self._subscriptions_by_topic[topic] = subscription
        return CommandGate(topic, settings.max_command_rate, raw_take(subscription))

    def _create_services(self) -> None:
        engine = self._engine()
        for name, action in (
            ('reset', engine.actions.reset),
            ('pause', engine.actions.pause),
            ('resume', engine.actions.resume),
            ('step', engine.actions.step),
        ):
            self.create_service(Trigger, f'~/{name}', _trigger_callback(engine, action))
        self._diagnostics = diag.create_diagnostics_publisher(self)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(diag.DIAGNOSTICS_PERIOD_S, self._on_diagnostics, clock=steady)

    def _engine(self) -> RigEngine:
        assert self.engine is not None
        return self.engine

    def _lockstep_matched(self) -> bool:
        """Lockstep start handshake: every participant matched, both ways, as far as seen here.

        Each lockstep topic has a publisher and every reliable publisher of it in the graph is
        matched, and every volatile reader of the joint states in the graph is matched (with two
        participants, not just the first to appear). Endpoints whose QoS cannot match are not
        waited for.
        """
        lockstep = self._engine().settings.lockstep
        if lockstep is None:
            return True
        for topic in lockstep.topics:
            matched = self._subscriptions_by_topic[topic].get_publisher_count()
            reliable = [
                info
                for info in self.get_publishers_info_by_topic(topic)
                if info.qos_profile.reliability == ReliabilityPolicy.RELIABLE
            ]
            if matched == 0 or matched < len(reliable):
                return False
        readers = [
            info
            for info in self.get_subscriptions_info_by_topic(
                full_topic_name(self, JOINT_STATES_TOPIC)
            )
            if info.qos_profile.durability == DurabilityPolicy.VOLATILE
        ]
        matched = self._outputs.joint_publisher.get_subscription_count()
        return matched > 0 and matched >= len(readers)

    def _finish_recording(self) -> None:
        """Stepping thread, lockstep.duration reached: complete the bag and say what it holds."""
        if self._bag is None:
            return
        self._bag.close()
        text = f'recording finished: {self._bag.written} messages in {self._bag.path}'
        if self._bag.lost:
            self.get_logger().error(f'{text}; {self._bag.lost} message(s) lost')
        else:
            self.get_logger().info(text)

    def _wait_set_for(self, settings: EngineSettings) -> Callable[[int], None] | None:
        """Lockstep: a wait on the lockstep subscriptions, so an answer wakes the engine."""
        if settings.lockstep is None:
            return None
        subscriptions = [self._subscriptions_by_topic[topic] for topic in settings.lockstep.topics]
        context = self.context

        def wait(timeout_ns: int) -> None:
            with ExitStack() as stack:
                handles = [subscription.handle for subscription in subscriptions]
                for handle in handles:
                    stack.enter_context(handle)
                if context.handle is None:
                    return
                stack.enter_context(context.handle)
                wait_set = new_wait_set(len(handles), 0, context.handle)
                wait_set.clear_entities()
                for handle in handles:
                    wait_set.add_subscription(handle)
                wait_set.wait(timeout_ns)

        return wait

    def _stop_node(self) -> None:
        """Stepping thread: the engine stopped by itself (lockstep timeout, stop).

        The executor is woken through a guard condition and ends the spin (exit code 1).
        """
        self._stopped_guard.trigger()

    def _on_engine_stopped(self) -> None:
        """Executor: shut the context down, so that the spin returns and the process ends."""
        self.context.try_shutdown()

    def destroy_node(self) -> None:
        """Stop the stepping thread at a sample boundary, close the bag, destroy the node."""
        if self.engine is not None:
            self.engine.stop()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=2.0)
        if self._bag is not None:
            self._bag.close()
            if self._bag.error is not None:
                self.get_logger().error(
                    f'record.bag_path: the bag is incomplete ({self._bag.written} messages '
                    f'handed to the writer, {self._bag.lost} lost): {self._bag.error}'
                )
            elif self._bag.lost:
                self.get_logger().error(
                    f'record.bag_path: {self._bag.lost} message(s) lost (the writer could not '
                    f'keep up): {self._bag.path} is incomplete'
                )
        super().destroy_node()

    @property
    def exit_code(self) -> int:
        """1 when stepping stopped on an error or the bag lost messages, else 0."""
        engine_code = self.engine.exit_code if self.engine is not None else 0
        bag = self._bag
        return 1 if engine_code or (bag is not None and (bag.lost or bag.error)) else 0

    # -- parameters --------------------------------------------------------------------------

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        changes: dict[str, object] = {}
        for parameter in parameters:
            spec = SPECS.get(parameter.name)
            if spec is None:
                continue  # rclpy's own (use_sim_time ...)
            changes[parameter.name] = parameter.value  # it passed its schema (SchemaCheckedNode)
        if not changes:
            return SetParametersResult(successful=True)
        engine = self._engine()
        values = self._values() | changes
        rebuild = sorted(name for name in changes if name in REBUILD_NAMES)
        try:
            new_rig = RigSimulation(rig_config(values)) if rebuild else None
            rig = new_rig or engine.rig
            settings = engine_settings(
                values, rig.config.accelerometer.rate, self.resolve_topic_name
            )
        except HoistRigSimError as error:
            return self.refuse_parameters(str(error))
        if settings.sim_time != engine.settings.sim_time:
            return self.refuse_parameters(
                'real_time_factor cannot switch between 1 (wall-clock stamps) and other values '
                '(simulated time and /clock) while running: restart the node with the new value'
            )

        def apply() -> tuple[bool, str]:
            successful, reason = engine.actions.apply(settings, new_rig, rebuild)
            if successful and self._bag is not None:
                self._bag.wait_when_full = settings.real_time_factor == 0.0 or bool(
                    settings.lockstep
                )
            if successful:
                self._outputs.configure(
                    engine.rig,
                    frame_id=str(values['frame_id']),
                    joint_name=str(values['joint_name']),
                )
            return successful, reason

        successful, reason = engine.request(apply)
        if not successful:
            return self.refuse_parameters(reason)
        return SetParametersResult(successful=True)

    def refuse_parameters(self, reason: str) -> SetParametersResult:
        """Count and log a refused change (diagnostics: refused_parameter_changes)."""
        self._refused_parameters += 1
        self.get_logger().warning(f'parameter change refused: {reason}')
        return SetParametersResult(successful=False, reason=reason)

    # -- diagnostics -------------------------------------------------------------------------

    def _on_diagnostics(self) -> None:
        engine = self._engine()
        now_ns = time.monotonic_ns()
        rig = engine.rig
        sample = rig.last_sample
        speed, exciter = engine.gates
        with engine.stats_lock:
            lag = engine.lag
            late, lag_max_ns, lag_mean_ns = lag.late, lag.max_ns, lag.mean_ns
            late_total, lag_max_total_ns = lag.total_late, lag.total_max_ns
            lag.reset_window()
        mark_ns, mark_index, mark_refused = self._diagnostics_mark
        refused = {
            f'refused_{name}_{reason}': count
            for name, gate in (('speed', speed), ('exciter', exciter))
            for reason, count in gate.refused.items()
        }
        lost = {'lost_speed_commands': speed.lost, 'lost_exciter_commands': exciter.lost}
        failures = self._outputs.publish_failures
        refused_total = sum(refused.values()) + sum(lost.values()) + failures
        index = engine.stamp_index
        self._diagnostics_mark = (now_ns, index, refused_total)
        simulated_s = (index - mark_index) / engine.pacer.rate
        achieved = simulated_s / max((now_ns - mark_ns) / NS_PER_S, 1e-9)
        health, message = engine.health()
        level = {'ok': diag.OK, 'warn': diag.WARN, 'error': diag.ERROR}[health]
        bag_lost = self._bag.lost if self._bag is not None else 0
        if level == diag.OK and (late or refused_total > mark_refused):
            level = diag.WARN
            message += ': late samples caught up' if late else ': commands refused or lost'
        if bag_lost and level != diag.ERROR:
            level, message = diag.ERROR, f'{message}; record.bag_path lost {bag_lost} messages'
        graph = self._graph.problems(rivals=not self.get_parameter('allow_multiple_rigs').value)
        if graph:
            level, message = diag.ERROR, f'{message}; {"; ".join(graph)}'
        values: dict[str, object] = {
            'drive_state': rig.drive_state.value,
            'fault': engine.fault or 'none',
            'sim_time_s': rig.time,
            'samples_since_start': index,
            'real_time_factor': engine.settings.real_time_factor,
            'achieved_real_time_factor': achieved,
            'length_m': sample.length if sample else rig.config.start_length,
            'speed_m_s': sample.speed if sample else 0.0,
            'speed_command_age_s': _age(speed.received_ns, now_ns),
            'exciter_command_age_s': _age(exciter.received_ns, now_ns),
            'speed_commands_accepted': speed.accepted,
            'exciter_commands_accepted': exciter.accepted,
            **refused,
            **lost,
            'late_samples_last_period': late,
            'late_samples_total': late_total,
            'lag_max_ms_last_period': lag_max_ns / 1e6,
            'lag_mean_ms_last_period': lag_mean_ns / 1e6,
            'lag_max_ms_total': lag_max_total_ns / 1e6,
            'exciter_stroke_limit_hits': rig.exciter_stroke_limit_hits,
            'refused_parameter_changes': self._refused_parameters,
            'publish_failures': failures,
            'stepping_thread_scheduling': engine.scheduling,
            'graph_problems': '; '.join(graph) or 'none',
        }
        if engine.settings.lockstep is not None:
            values |= {
                'lockstep_periods': engine.lockstep.periods,
                'lockstep_waiting_for': ','.join(engine.lockstep.stalled) or 'none',
                'lockstep_timeouts': engine.lockstep.timeouts,
                'lockstep_extra_messages': engine.lockstep.extra_messages,
                'lockstep_start_joint_states': engine.lockstep.probes,
                'lockstep_finished': engine.finished,
            }
        if self._bag is not None:
            values |= {
                'record_written': self._bag.written,
                'record_queued': self._bag.queued,
                'record_lost': bag_lost,
            }
        status = diag.diagnostic_status(self, level, message, values)
        diag.publish_status(self, self._diagnostics, status)


def _trigger_callback(engine: RigEngine, action: Any) -> Any:
    """A Trigger service callback that runs `action` on the stepping thread."""

    def callback(_request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = engine.request(action)
        return response

    return callback


def _taken_by_the_stepping_thread(message: Float64) -> None:
    """The callback of the polled command subscriptions, which no executor calls."""
    raise RuntimeError('command subscriptions are polled by the stepping thread')


def _warm_up(config: RigConfig) -> None:
    """Load the compiled kernels (numba's cache) before the first deadline, on a spare rig."""
    rig = RigSimulation(config)
    rig.step_sample(motor_setpoint=0.0, exciter_command=0.0, command_age=0.0)
    rig.step_block(2, motor_setpoint=0.0, exciter_command=0.0, command_age=0.0)
    rig.rope_snapshot()


def _age(received_ns: int | None, now_ns: int) -> object:
    return 'never' if received_ns is None else (now_ns - received_ns) / NS_PER_S


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim rig_simulator`."""
    _, ros_args = parse_node_arguments(
        argv, description=DESCRIPTION, epilog=parameters_help(PARAMETERS)
    )
    nodes: list[RigSimulator] = []

    def create() -> RigSimulator:
        node = RigSimulator()
        nodes.append(node)
        return node

    code = spin_node(create, ros_args)
    return code or (nodes[0].exit_code if nodes else 0)


if __name__ == '__main__':
    sys.exit(main())
