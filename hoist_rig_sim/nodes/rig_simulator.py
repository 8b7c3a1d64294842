"""`rig_simulator`: the emulated hoisting rig, paced to the wall clock or on its own time.

It subscribes to the motor speed setpoint and the exciter command, advances
`hoist_rig_sim.rig.RigSimulation` one accelerometer sample at a time, and publishes the IMU
sample, the sheave joint, the rope's state, /diagnostics and, away from real time, /clock.
msg_docs/rig_simulator.md lists every topic, service and parameter.

Threads. A stepping thread owns the rig. It advances it against absolute deadlines of the
monotonic clock (sleeping until each sample is due, catching up late samples at once), takes the
queued commands of both command topics before every sample (their subscriptions sit in a
callback group that no executor runs, so the inputs are read at sample boundaries and a 1 kHz
command stream costs no executor cycles), and publishes. The executor (in `spin_node`) serves
only the services, the parameter services and the 1 Hz diagnostics timer; services and
parameter changes reach the stepping thread as requests, which it runs between two samples while
the caller waits for the answer. No lock is held across a sample, so neither thread can starve
the other. This keeps the pacing free of executor overhead: an rclpy executor cycle costs about
0.2 ms of Python here (0.3 ms per received message), a sample about 0.03 ms.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
import math
import os
import sys
import threading
import time
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from hoist_rig_sim import topics
from hoist_rig_sim.model.errors import HoistRigSimError, ModelDivergenceError, ParameterError
from hoist_rig_sim.nodes import _diagnostics as diag
from hoist_rig_sim.nodes._cli import parse_node_arguments, spin_node
from hoist_rig_sim.nodes._params import (
    ParameterSpec,
    check_choice,
    declare_parameters,
    parameters_help,
)
from hoist_rig_sim.nodes._plant_parameters import all_plant_specs
from hoist_rig_sim.nodes._rig_parameters import rig_parameter_specs
from hoist_rig_sim.nodes._serialized import SerializedTemplate
from hoist_rig_sim.plant import DriveState
from hoist_rig_sim.rig import RigConfig, RigSample, RigSimulation
from hoist_rig_sim.rig.pacing import NS_PER_S, LagStatistics, RateLimiter, SampleClock

RCLError = rclpy_implementation.RCLError

NODE_NAME = 'rig_simulator'
SPEED_COMMAND_TOPIC = topics.SPEED_COMMAND
EXCITER_COMMAND_TOPIC = topics.EXCITER_COMMAND
IMU_TOPIC = topics.IMU
JOINT_STATES_TOPIC = topics.JOINT_STATES
ROPE_STATE_TOPIC = topics.ROPE_STATE
CLOCK_TOPIC = topics.CLOCK

# The rope-state array: these entries, then q_1..q_n, q_dot_1..q_dot_n, f_1..f_n.
ROPE_STATE_HEAD = (
    'stamp', 't', 'l', 'v', 'a', 'jerk', 'e', 'e_dot', 'e_ddot', 'motor_setpoint',
    'exciter_command', 'y_sensor', 'accel_sensor', 'tension_change', 'energy',
)  # fmt: skip

# A noise-free sensor has variance 0, which sensor_msgs/Imu reads as "covariance unknown":
# the published diagonal is never below this ((m/s^2)^2, a standard deviation of 1 um/s^2).
MIN_ACCELERATION_VARIANCE = 1e-12
# Published as serialized bytes with these fields written per sample (see _serialized.py).
IMU_FIELDS = (
    ('header.stamp.sec', 'i'),
    ('header.stamp.nanosec', 'I'),
    ('linear_acceleration.x', 'd'),
    ('linear_acceleration.y', 'd'),
    ('linear_acceleration.z', 'd'),
)
CLOCK_FIELDS = (('clock.sec', 'i'), ('clock.nanosec', 'I'))
REQUEST_TIMEOUT_S = 5.0
WARNING_INTERVAL_NS = 2 * NS_PER_S
SHORT_SLEEP_NS = 2_000_000  # below this the thread sleeps through; above, it waits on requests
IDLE_POLL_S = 0.01  # paused or in FAULT: commands are still taken (and counted) this often
AFAP_POLL_NS = 200_000  # as fast as possible: commands are taken every 0.2 ms of wall time

RIG_OPTION_PARAMETERS = (
    ParameterSpec(
        'initial_length',
        0.0,
        'rope length at rest at the start and after ~/reset [m]; 0 = travel.min_length',
        0.0,
        100.0,
    ),
    ParameterSpec(
        'initial_amplitude',
        0.0,
        'A0 of the initial rope shape y(x, 0) = A0 sin(pi x / l), at rest [m]',
        -0.1,
        0.1,
    ),
    ParameterSpec(
        'seed', 0, 'accelerometer noise seed; -1 = fresh entropy at start and reset', -1, 2**31 - 1
    ),
    ParameterSpec(
        'ideal_exciter.derivative_cutoff',
        20.0,
        "cutoff f_c of the estimator of e' and e'' from the command stream (exciter.ideal) [Hz]",
        0.01,
        1000.0,
    ),
)
OUTPUT_PARAMETERS = (
    ParameterSpec(
        'real_time_factor',
        1.0,
        'simulated seconds per wall second; 0 = as fast as possible; other than 1: stamps in '
        'simulated time from 0 and /clock published',
        0.0,
        1000.0,
    ),
    ParameterSpec(
        'start_paused', False, 'start paused (~/resume or ~/step to go on)', read_only=True
    ),
    ParameterSpec(
        'thread_priority',
        50,
        'SCHED_FIFO priority of the stepping thread while paced (real_time_factor > 0), as '
        "ros2_control's controller manager; without the right (CAP_SYS_NICE or an rtprio "
        'limit) it warns and runs normally; 0 = normal scheduling',
        0,
        99,
        read_only=True,
    ),
    ParameterSpec(
        'joint_states_rate', 100.0, f'{JOINT_STATES_TOPIC} rate [Hz] (simulated)', 0.1, 1e5
    ),
    ParameterSpec('rope_state_rate', 50.0, f'{ROPE_STATE_TOPIC} rate [Hz] (simulated)', 0.1, 1e5),
    ParameterSpec(
        'clock_rate', 1000.0, '/clock rate [Hz] (simulated) when real_time_factor != 1', 0.1, 1e5
    ),
    ParameterSpec(
        'max_command_rate',
        10000.0,
        'flood limit of each command topic [1/s of wall or simulated time, whichever runs faster]',
        1.0,
        1e6,
    ),
    ParameterSpec('frame_id', 'rope_sensor', 'frame_id of the IMU samples'),
    ParameterSpec('joint_name', 'sheave_joint', 'name of the sheave joint in joint_states'),
)
PLANT_PARAMETERS = rig_parameter_specs() + all_plant_specs()
PARAMETERS = PLANT_PARAMETERS + RIG_OPTION_PARAMETERS + OUTPUT_PARAMETERS
SPECS = {spec.name: spec for spec in PARAMETERS}
# Changing any of these rebuilds the rig in its initial state: accepted only while paused.
REBUILD_NAMES = frozenset(spec.name for spec in PLANT_PARAMETERS + RIG_OPTION_PARAMETERS)

DESCRIPTION = (
    'The emulated hoisting rig: rope model + drive + exciter + accelerometer.\n'
    f'Subscribes {SPEED_COMMAND_TOPIC} (rad/s) and {EXCITER_COMMAND_TOPIC} (m), both\n'
    f'std_msgs/Float64; publishes {IMU_TOPIC} (sensor_msgs/Imu) at accelerometer.rate,\n'
    f'{JOINT_STATES_TOPIC}, {ROPE_STATE_TOPIC} (std_msgs/Float64MultiArray), /diagnostics,\n'
    'and /clock when real_time_factor != 1. Services (std_srvs/Trigger): ~/reset, ~/pause,\n'
    '~/resume, ~/step (one sample, while paused). See msg_docs/rig_simulator.md.'
)


def rope_state_labels(modes: int) -> tuple[str, ...]:
    """Names of the entries of the rope-state array, in order, for n = modes."""
    index = range(1, modes + 1)
    return (
        *ROPE_STATE_HEAD,
        *(f'q_{i}' for i in index),
        *(f'q_dot_{i}' for i in index),
        *(f'f_{i}' for i in index),
    )


def rig_config(values: Mapping[str, object]) -> RigConfig:
    """The rig's configuration from the node's parameter values (ParameterError if invalid)."""
    return RigConfig.from_flat({name: values[name] for name in REBUILD_NAMES})


@dataclass(frozen=True)
class OutputSettings:
    """The parameters that apply at once at the next sample (no rebuild of the rig).

    Attributes:
        real_time_factor: simulated seconds per wall second, 0 = as fast as possible.
        joint_states_every: publish joint states every this many samples.
        rope_state_every: publish the rope state every this many samples.
        clock_every: publish /clock every this many samples (real_time_factor != 1).
        max_command_rate: flood limit per command topic (1/s).
        frame_id: IMU frame.
        joint_name: sheave joint name.
    """

    real_time_factor: float
    joint_states_every: int
    rope_state_every: int
    clock_every: int
    max_command_rate: float
    frame_id: str
    joint_name: str

    @classmethod
    def from_values(cls, values: Mapping[str, object], sample_rate: float) -> OutputSettings:
        """Settings from parameter values; rates become whole numbers of samples (>= 1)."""

        def every(name: str) -> int:
            return max(1, round(sample_rate / float(values[name])))  # type: ignore[arg-type]

        return cls(
            real_time_factor=float(values['real_time_factor']),  # type: ignore[arg-type]
            joint_states_every=every('joint_states_rate'),
            rope_state_every=every('rope_state_rate'),
            clock_every=every('clock_rate'),
            max_command_rate=float(values['max_command_rate']),  # type: ignore[arg-type]
            frame_id=str(values['frame_id']),
            joint_name=str(values['joint_name']),
        )


class PolledCallbackGroup(CallbackGroup):
    """A callback group that no executor runs: the stepping thread takes its messages itself.

    rclpy's executors put an entity in their wait set only if its group `can_execute` it, so
    the command subscriptions cost the executor nothing and never compete with the services.
    """

    def can_execute(self, entity: object) -> bool:
        """Never: an executor does not wait on these entities."""
        return False

    def beginning_execution(self, entity: object) -> bool:
        """Never starts an execution."""
        return False

    def ending_execution(self, entity: object) -> None:
        """Nothing to end."""
        return None


class CommandGate:
    """One command topic: polled subscription, flood limit, validation, counts, warnings."""

    REASONS = ('non_finite', 'out_of_range', 'flood')

    def __init__(self, topic: str, max_rate: float) -> None:
        self.topic = topic
        self.subscription: Subscription | None = None
        self.limiter = RateLimiter(max_rate)
        self.accepted = 0
        self.refused = dict.fromkeys(self.REASONS, 0)
        self.lost = 0  # gaps in the publishers' sequence numbers: reader queue overflow
        self.value = 0.0
        self.received_ns: int | None = None  # monotonic time of the last accepted command
        self._sequences: dict[bytes, int] = {}
        self._unreported = 0
        self._last_warning_ns: int | None = None

    def take(self) -> tuple[float, dict[str, Any]] | None:
        """The next queued command (value, message info), or None."""
        subscription = self.subscription
        if subscription is None:
            return None
        with subscription.handle:
            taken = subscription.handle.take_message(Float64, False)
        if taken is None:
            return None
        message, info = taken
        return message.data, dict(info)

    def count_lost(self, info: dict[str, Any]) -> None:
        """Count the commands a publisher sent that never reached this reader."""
        sequence = info.get('publication_sequence_number') or 0
        gid = info.get('publisher_gid')  # Kilted's rclpy has it, Jazzy's does not
        if sequence <= 0 or gid is None:  # unnumbered samples, or publishers not told apart
            return
        publisher = bytes(gid['data'])
        last = self._sequences.get(publisher)
        if last is not None and sequence > last + 1:
            self.lost += sequence - last - 1
        self._sequences[publisher] = sequence

    def refuse(self, reason: str, detail: str, now_ns: int) -> str | None:
        """Count a refusal; return a warning text at most every WARNING_INTERVAL_NS."""
        self.refused[reason] += 1
        self._unreported += 1
        last = self._last_warning_ns
        if last is not None and now_ns - last < WARNING_INTERVAL_NS:
            return None
        count, self._unreported, self._last_warning_ns = self._unreported, 0, now_ns
        return f'refused {count} command(s) on {self.topic} (latest: {reason}: {detail})'


class RigSimulator(Node):
    """The simulator node; see the module docstring for its threads."""

    def __init__(self, **node_options: object) -> None:
        """Declare the parameters, build the rig, create the interfaces, start stepping.

        Raises:
            ParameterError: the start-up parameters do not make a valid rig.
        """
        # Before Node.__init__: rclpy destroys a node whose construction failed, at shutdown.
        self._thread: threading.Thread | None = None
        self._wake = threading.Event()
        self._stopping = threading.Event()
        super().__init__(NODE_NAME, **node_options)  # type: ignore[arg-type]
        declare_parameters(self, PARAMETERS)
        values = self._values()
        self._rig = RigSimulation(rig_config(values))
        _warm_up(self._rig.config)
        rate = self._rig.config.accelerometer.rate
        self._settings = OutputSettings.from_values(values, rate)
        self._pacer = SampleClock(rate=rate, real_time_factor=self._settings.real_time_factor)
        self._sim_time = self._settings.real_time_factor != 1.0
        self._paused = bool(self.get_parameter('start_paused').value)
        self._stamp_index = 0  # samples since start, across resets: the stamp's count
        self._last_clock_ns = -1
        self._next_poll_ns = 0
        self._requests: deque[tuple[Callable[[], tuple[bool, str]], Future]] = deque()
        self._stats_lock = threading.Lock()
        self._lag = LagStatistics()
        self._thread_error: str | None = None
        self._publish_failures = 0
        self._publish_warning_ns = -WARNING_INTERVAL_NS
        self._scheduling = 'normal'
        self._refused_parameters = 0
        self._diagnostics_mark = (time.monotonic_ns(), 0, 0)
        self._speed = CommandGate(SPEED_COMMAND_TOPIC, self._settings.max_command_rate)
        self._excitation = CommandGate(EXCITER_COMMAND_TOPIC, self._settings.max_command_rate)
        self._create_messages()
        self._create_interfaces()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._thread = threading.Thread(target=self._run, name='rig_stepping', daemon=True)
        self._thread.start()

    # -- set-up ------------------------------------------------------------------------------

    def _values(self) -> dict[str, object]:
        return {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS}

    def _create_messages(self) -> None:
        """Messages reused for every sample (publish copies them), set up for the rig."""
        settings = self._settings
        self._imu = Imu()
        self._imu.header.frame_id = settings.frame_id
        self._imu.orientation_covariance[0] = -1.0
        self._imu.angular_velocity_covariance[0] = -1.0
        self._imu.linear_acceleration_covariance = [
            max(value, MIN_ACCELERATION_VARIANCE) if k % 4 == 0 else value
            for k, value in enumerate(self._rig.linear_acceleration_covariance)
        ]
        self._joint = JointState(name=[settings.joint_name])
        labels = rope_state_labels(self._rig.config.rig.model.modes)
        self._rope_layout = [
            MultiArrayDimension(label=','.join(labels), size=len(labels), stride=len(labels))
        ]
        self._imu_bytes = _template(self._imu, IMU_FIELDS)
        self._clock_message = ClockMessage()
        self._clock_bytes = _template(self._clock_message, CLOCK_FIELDS)

    def _create_interfaces(self) -> None:
        reliable = QoSProfile(depth=10)
        # A late sample is caught up in a burst: the history holds 0.1 s of samples for it.
        samples = QoSProfile(depth=max(10, round(self._rig.config.accelerometer.rate / 10)))
        commands = QoSProfile(
            depth=10, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST
        )
        self._imu_publisher = self.create_publisher(Imu, IMU_TOPIC, samples)
        self._joint_publisher = self.create_publisher(JointState, JOINT_STATES_TOPIC, reliable)
        self._rope_publisher = self.create_publisher(Float64MultiArray, ROPE_STATE_TOPIC, reliable)
        self._clock_publisher = None
        if self._sim_time:  # rclpy's time source subscribes to /clock best effort, depth 1
            clock_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
            self._clock_publisher = self.create_publisher(ClockMessage, CLOCK_TOPIC, clock_qos)
        self._diagnostics = diag.create_diagnostics_publisher(self)
        polled = PolledCallbackGroup()
        for gate in (self._speed, self._excitation):
            gate.subscription = self.create_subscription(
                Float64, gate.topic, _taken_by_the_stepping_thread, commands, callback_group=polled
            )
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/step', self._on_step)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(diag.DIAGNOSTICS_PERIOD_S, self._on_diagnostics, clock=steady)

    def destroy_node(self) -> None:
        """Stop the stepping thread at a sample boundary, then destroy the node."""
        self._stopping.set()
        self._wake.set()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=2.0)
        super().destroy_node()

    # -- the stepping thread -----------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._apply_scheduling()
            self._anchor()
            self._loop()
        except Exception as error:
            if self._stopping.is_set() or not self.context.ok():
                return  # the context went away under a publish during shutdown
            self._thread_error = f'{type(error).__name__}: {error}'
            self.get_logger().fatal(f'the stepping thread stopped: {self._thread_error}')
            raise
        finally:
            self._fail_requests('the simulator is shutting down')

    def _apply_scheduling(self) -> None:
        """Stepping thread: SCHED_FIFO while paced if thread_priority asks for it, else normal.

        Never as fast as possible: a real-time thread that never sleeps would starve its core.
        """
        priority = int(self.get_parameter('thread_priority').value)
        wanted = priority if priority > 0 and self._pacer.paced else 0
        policy = os.SCHED_FIFO if wanted else os.SCHED_OTHER
        try:
            os.sched_setscheduler(0, policy, os.sched_param(wanted))  # 0: the calling thread
        except OSError as error:
            self._scheduling = f'normal (SCHED_FIFO {wanted} refused: {error.strerror})'
            self.get_logger().warning(
                f'thread_priority {wanted}: {error.strerror}; running normal'
            )
            return
        self._scheduling = f'SCHED_FIFO {wanted}' if wanted else 'normal'
        if priority and not wanted:
            self._scheduling += ' (thread_priority applies only while paced)'

    def _loop(self) -> None:
        while not self._stopping.is_set():
            self._wake.clear()
            self._serve_requests()
            if self._paused or self._rig.fault is not None:
                self._poll_commands()  # still counted and held while idle
                self._wake.wait(IDLE_POLL_S)
                continue
            deadline = None
            now_ns = time.monotonic_ns()
            if self._pacer.paced:
                deadline = self._pacer.deadline_ns(self._stamp_index + 1)
                if deadline > now_ns:
                    self._sleep(deadline - now_ns)
                    continue
                self._poll_commands()  # the inputs of this sample
            elif now_ns >= self._next_poll_ns:  # as fast as possible: every AFAP_POLL_NS
                self._poll_commands()
                self._next_poll_ns = now_ns + AFAP_POLL_NS
            self._advance(deadline)

    def _sleep(self, wait_ns: int) -> None:
        if wait_ns > SHORT_SLEEP_NS:
            self._wake.wait((wait_ns - SHORT_SLEEP_NS // 2) / NS_PER_S)  # a request wakes it
        else:
            time.sleep(wait_ns / NS_PER_S)

    def _anchor(self) -> None:
        """Sample `stamp_index` is now: the next ones follow from here (start, resume, reset)."""
        index = self._stamp_index
        stamp = time.time_ns() if not self._sim_time else self._pacer.stamp_ns(index)
        self._pacer.anchor(index=index, monotonic_ns=time.monotonic_ns(), stamp_ns=stamp)

    def _advance(self, deadline_ns: int | None) -> bool:
        """Step the rig one sample and publish it; False if it faulted."""
        now_ns = time.monotonic_ns()
        speed = self._speed
        received = speed.received_ns
        # max(): a command may arrive between reading the clock and reading received_ns.
        age = math.inf if received is None else max(0, now_ns - received) / NS_PER_S
        try:
            sample = self._rig.step_sample(
                motor_setpoint=speed.value,
                exciter_command=self._excitation.value,
                command_age=age,
            )
        except ModelDivergenceError as error:
            self.get_logger().error(f'FAULT, the rig stopped: {error}; call ~/reset')
            return False
        self._stamp_index += 1
        self._publish(sample, self._pacer.stamp_ns(self._stamp_index))
        if deadline_ns is not None:
            lateness = time.monotonic_ns() - deadline_ns
            with self._stats_lock:
                self._lag.add(lateness, self._pacer.wall_period_ns)
        return True

    def _publish(self, sample: RigSample, stamp_ns: int) -> None:
        settings = self._settings
        index = self._stamp_index
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        if self._clock_publisher is not None and index % settings.clock_every == 0:
            self._publish_clock(stamp_ns)
        a_x, a_y, a_z = sample.measured
        if self._imu_bytes is not None:
            self._send(self._imu_publisher, self._imu_bytes.render((sec, nanosec, a_x, a_y, a_z)))
        else:
            imu = self._imu
            imu.header.stamp.sec, imu.header.stamp.nanosec = sec, nanosec
            acceleration = imu.linear_acceleration
            acceleration.x, acceleration.y, acceleration.z = a_x, a_y, a_z
            self._send(self._imu_publisher, imu)
        if index % settings.joint_states_every == 0:
            joint = self._joint
            joint.header.stamp.sec = sec
            joint.header.stamp.nanosec = nanosec
            joint.position = [sample.sheave_angle]
            joint.velocity = [sample.sheave_speed]
            joint.effort = [sample.sheave_torque]
            self._send(self._joint_publisher, joint)
        if index % settings.rope_state_every == 0:
            self._publish_rope_state(sample, stamp_ns)

    def _send(self, publisher: Publisher, message: object) -> None:
        """Publish; a middleware failure loses that one message and never stops the rig.

        (E.g. a reliable writer whose history is held by a stalled reader.) Failures are
        counted in diagnostics and warned about at most every WARNING_INTERVAL_NS.
        """
        try:
            publisher.publish(message)
        except RCLError as error:
            self._publish_failures += 1
            now_ns = time.monotonic_ns()
            if now_ns - self._publish_warning_ns >= WARNING_INTERVAL_NS:
                self._publish_warning_ns = now_ns
                self.get_logger().warning(
                    f'publishing on {publisher.topic_name} failed ({self._publish_failures} '
                    f'failures so far): {error}'
                )

    def _publish_clock(self, stamp_ns: int) -> None:
        if self._clock_publisher is None or stamp_ns <= self._last_clock_ns:
            return
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        if self._clock_bytes is not None:
            self._send(self._clock_publisher, self._clock_bytes.render((sec, nanosec)))
        else:
            message = self._clock_message
            message.clock.sec, message.clock.nanosec = sec, nanosec
            self._send(self._clock_publisher, message)
        self._last_clock_ns = stamp_ns

    def _publish_rope_state(self, sample: RigSample, stamp_ns: int) -> None:
        rope = self._rig.rope_snapshot()
        head = [
            stamp_ns / NS_PER_S,
            sample.time,
            sample.length,
            sample.speed,
            sample.acceleration,
            sample.jerk,
            sample.excitation,
            sample.excitation_velocity,
            sample.excitation_acceleration,
            sample.motor_setpoint,
            sample.exciter_command,
            rope.sensor_displacement,
            sample.transverse_acceleration,
            rope.top_tension_change,
            rope.energy,
        ]
        message = Float64MultiArray()
        message.layout.dim = self._rope_layout
        message.data = head + list(rope.q) + list(rope.q_dot) + list(rope.natural_frequencies)
        self._send(self._rope_publisher, message)

    # -- requests: run by the stepping thread between two samples ------------------------------

    def _request(self, action: Callable[[], tuple[bool, str]]) -> tuple[bool, str]:
        """Run `action` on the stepping thread at the next sample boundary; wait for it."""
        if self._thread is None or not self._thread.is_alive():
            return False, f'the stepping thread is not running ({self._thread_error})'
        future: Future = Future()
        self._requests.append((action, future))
        self._wake.set()
        try:
            return future.result(timeout=REQUEST_TIMEOUT_S)
        except FutureTimeout:
            return False, f'the stepping thread did not answer within {REQUEST_TIMEOUT_S} s'

    def _serve_requests(self) -> None:
        while self._requests:
            action, future = self._requests.popleft()
            try:
                future.set_result(action())
            except HoistRigSimError as error:
                future.set_result((False, str(error)))

    def _fail_requests(self, reason: str) -> None:
        while self._requests:
            _, future = self._requests.popleft()
            future.set_result((False, reason))

    def _do_reset(self) -> tuple[bool, str]:
        faulted = self._rig.fault is not None
        self._rig.reset()  # the deadlines and stamps go on: the clock does not restart
        if faulted and not self._paused:
            self._anchor()  # the time in FAULT is not caught up, as after a pause
        length = self._rig.config.start_length
        return True, f'reset: drive at rest at l = {length:g} m, faults cleared'

    def _do_pause(self) -> tuple[bool, str]:
        if self._paused:
            return True, 'already paused'
        self._paused = True
        self._publish_clock(self._pacer.stamp_ns(self._stamp_index))
        return True, f'paused at t = {self._rig.time:.6f} s'

    def _do_resume(self) -> tuple[bool, str]:
        if self._rig.fault is not None:
            return False, f'the rig is in FAULT ({self._rig.fault}): call ~/reset first'
        if not self._paused:
            return True, 'already running'
        self._paused = False
        self._anchor()
        return True, f'running from t = {self._rig.time:.6f} s'

    def _do_step(self) -> tuple[bool, str]:
        if not self._paused:
            return False, 'a single step needs the simulator paused: call ~/pause first'
        if self._rig.fault is not None:
            return False, f'the rig is in FAULT ({self._rig.fault}): call ~/reset first'
        self._anchor()
        if not self._advance(None):
            return False, f'the rig faulted: {self._rig.fault}'
        self._publish_clock(self._pacer.stamp_ns(self._stamp_index))
        return True, f'stepped to t = {self._rig.time:.6f} s'

    # -- services ----------------------------------------------------------------------------

    def _answer(self, response: Trigger.Response, result: tuple[bool, str]) -> Trigger.Response:
        response.success, response.message = result
        return response

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        return self._answer(response, self._request(self._do_reset))

    def _on_pause(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        return self._answer(response, self._request(self._do_pause))

    def _on_resume(
        self, _request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        return self._answer(response, self._request(self._do_resume))

    def _on_step(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        return self._answer(response, self._request(self._do_step))

    # -- parameters --------------------------------------------------------------------------

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        changes: dict[str, object] = {}
        for parameter in parameters:
            spec = SPECS.get(parameter.name)
            if spec is None:
                continue  # rclpy's own (use_sim_time ...)
            reason = check_choice(spec, parameter.value)
            if reason:
                return self._refuse_parameters(reason)
            changes[parameter.name] = parameter.value
        if not changes:
            return SetParametersResult(successful=True)
        values = self._values() | changes
        rebuild = sorted(name for name in changes if name in REBUILD_NAMES)
        try:
            new_rig = RigSimulation(rig_config(values)) if rebuild else None
            rate = (new_rig or self._rig).config.accelerometer.rate
            settings = OutputSettings.from_values(values, rate)
        except HoistRigSimError as error:
            return self._refuse_parameters(str(error))
        if (settings.real_time_factor != 1.0) != self._sim_time:
            return self._refuse_parameters(
                'real_time_factor cannot switch between 1 (wall-clock stamps) and other values '
                '(simulated time and /clock) while running: restart the node with the new value'
            )
        successful, reason = self._request(lambda: self._apply(settings, new_rig, rebuild))
        if not successful:
            return self._refuse_parameters(reason)
        return SetParametersResult(successful=True)

    def _refuse_parameters(self, reason: str) -> SetParametersResult:
        self._refused_parameters += 1
        self.get_logger().warning(f'parameter change refused: {reason}')
        return SetParametersResult(successful=False, reason=reason)

    def _apply(
        self, settings: OutputSettings, new_rig: RigSimulation | None, rebuild: list[str]
    ) -> tuple[bool, str]:
        """Stepping thread: install new settings and, while paused, a rebuilt rig."""
        if new_rig is not None:
            if not self._paused:
                return False, (
                    f'{", ".join(rebuild)}: changes the plant, accepted only while paused '
                    '(call ~/pause); the rig then restarts from its initial state'
                )
            self._rig = new_rig
        old = self._settings
        self._settings = settings
        if settings.max_command_rate != old.max_command_rate:
            for gate in (self._speed, self._excitation):
                gate.limiter = RateLimiter(settings.max_command_rate)
        rate = self._rig.config.accelerometer.rate
        if rate != self._pacer.rate or settings.real_time_factor != old.real_time_factor:
            stamp = self._pacer.stamp_ns(self._stamp_index)
            self._pacer = SampleClock(rate=rate, real_time_factor=settings.real_time_factor)
            self._pacer.anchor(index=self._stamp_index, monotonic_ns=0, stamp_ns=stamp)
            if not self._paused:
                self._anchor()
            self._apply_scheduling()
        self._create_messages()
        return True, ''

    # -- commands ----------------------------------------------------------------------------

    def _poll_commands(self) -> None:
        """Take every queued command (stepping thread, before each sample)."""
        for gate, validate in (
            (self._speed, self._rig.validate_motor_setpoint),
            (self._excitation, self._rig.validate_exciter_command),
        ):
            taken = gate.take()
            while taken is not None:
                self._admit(gate, taken, validate)
                taken = gate.take()

    def _admit(
        self,
        gate: CommandGate,
        taken: tuple[float, dict[str, Any]],
        validate: Callable[[object], float],
    ) -> None:
        data, info = taken
        gate.count_lost(info)
        now_ns = time.monotonic_ns()
        sim_s = self._stamp_index * self._pacer.period_ns / NS_PER_S
        warning = None
        if not gate.limiter.admit(now_ns / NS_PER_S, sim_s):
            limit = gate.limiter.rate
            warning = gate.refuse('flood', f'more than {limit:g} commands/s', now_ns)
        else:
            try:
                gate.value = validate(data)
                gate.received_ns = now_ns
                gate.accepted += 1
            except ParameterError as error:
                reason = 'out_of_range' if math.isfinite(data) else 'non_finite'
                warning = gate.refuse(reason, str(error), now_ns)
        if warning is not None:
            self.get_logger().warning(warning)

    # -- diagnostics -------------------------------------------------------------------------

    def _on_diagnostics(self) -> None:
        now_ns = time.monotonic_ns()
        rig = self._rig
        sample = rig.last_sample
        with self._stats_lock:
            lag = self._lag
            late, lag_max_ns, lag_mean_ns = lag.late, lag.max_ns, lag.mean_ns
            late_total, lag_max_total_ns = lag.total_late, lag.total_max_ns
            lag.reset_window()
        mark_ns, mark_index, mark_refused = self._diagnostics_mark
        refused = {
            f'refused_{name}_{reason}': count
            for name, gate in (('speed', self._speed), ('exciter', self._excitation))
            for reason, count in gate.refused.items()
        }
        lost = {
            'lost_speed_commands': self._speed.lost,
            'lost_exciter_commands': self._excitation.lost,
        }
        refused_total = sum(refused.values()) + sum(lost.values()) + self._publish_failures
        self._diagnostics_mark = (now_ns, self._stamp_index, refused_total)
        simulated_s = (self._stamp_index - mark_index) / self._pacer.rate
        achieved = simulated_s / max((now_ns - mark_ns) / NS_PER_S, 1e-9)
        level, message = self._health()
        if level == diag.OK and (late or refused_total > mark_refused):
            level = diag.WARN
            message += ': late samples caught up' if late else ': commands refused or lost'
        values: dict[str, object] = {
            'drive_state': rig.drive_state.value,
            'fault': rig.fault or self._thread_error or 'none',
            'sim_time_s': rig.time,
            'samples_since_start': self._stamp_index,
            'real_time_factor': self._settings.real_time_factor,
            'achieved_real_time_factor': achieved,
            'length_m': sample.length if sample else rig.config.start_length,
            'speed_m_s': sample.speed if sample else 0.0,
            'speed_command_age_s': _age(self._speed.received_ns, now_ns),
            'exciter_command_age_s': _age(self._excitation.received_ns, now_ns),
            'speed_commands_accepted': self._speed.accepted,
            'exciter_commands_accepted': self._excitation.accepted,
            **refused,
            **lost,
            'late_samples_last_period': late,
            'late_samples_total': late_total,
            'lag_max_ms_last_period': lag_max_ns / 1e6,
            'lag_mean_ms_last_period': lag_mean_ns / 1e6,
            'lag_max_ms_total': lag_max_total_ns / 1e6,
            'exciter_stroke_limit_hits': rig.exciter_stroke_limit_hits,
            'refused_parameter_changes': self._refused_parameters,
            'publish_failures': self._publish_failures,
            'stepping_thread_scheduling': self._scheduling,
        }
        status = diag.diagnostic_status(self, level, message, values)
        diag.publish_status(self, self._diagnostics, status)

    def _health(self) -> tuple[bytes, str]:
        """Level and message of the diagnostics status."""
        rig = self._rig
        if self._thread_error is not None:
            return diag.ERROR, f'stepping stopped: {self._thread_error}'
        if rig.fault is not None:
            return diag.ERROR, 'FAULT: rope model diverged, call ~/reset'
        state = rig.drive_state
        if state.is_fault:
            which = 'upper' if state is DriveState.FAULT_LIMIT_UPPER else 'lower'
            return diag.ERROR, f'FAULT: {which} limit switch, call ~/reset'
        running = 'paused' if self._paused else 'running'
        if state is DriveState.STOPPING_NO_REFERENCE:
            return diag.WARN, f'{running}: no speed command, drive stopping'
        return diag.OK, running


def _template(message: Any, fields: tuple[tuple[str, str], ...]) -> SerializedTemplate | None:
    """A serialized template of `message`, or None where the encoding is not CDR LE."""
    try:
        return SerializedTemplate(message, fields)
    except ValueError:
        return None


def _taken_by_the_stepping_thread(message: Float64) -> None:
    """The callback of the polled command subscriptions, which no executor calls."""
    raise RuntimeError('command subscriptions are polled by the stepping thread')


def _warm_up(config: RigConfig) -> None:
    """Load the compiled kernels (numba's cache) before the first deadline, on a spare rig."""
    rig = RigSimulation(config)
    rig.step_sample(motor_setpoint=0.0, exciter_command=0.0, command_age=0.0)
    rig.rope_snapshot()


def _age(received_ns: int | None, now_ns: int) -> object:
    return 'never' if received_ns is None else (now_ns - received_ns) / NS_PER_S


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim rig_simulator`."""
    _, ros_args = parse_node_arguments(
        argv, description=DESCRIPTION, epilog=parameters_help(PARAMETERS)
    )
    return spin_node(RigSimulator, ros_args)


if __name__ == '__main__':
    sys.exit(main())
