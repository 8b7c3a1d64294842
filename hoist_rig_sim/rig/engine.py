"""The simulator's stepping engine, with no ROS: gate, requests, pacing, lockstep, faults.

`RigEngine` owns a `RigSimulation` and advances it on one thread (the stepping thread). What it
needs from the outside is passed in, so that every rule here is testable with a fake clock and
no graph:

- a clock (`EngineClock`): monotonic and system time in ns, and a sleep a request can wake;
- one take callable per command topic (`Take`): the next queued command as (value, message
  info) or None; the ROS node gives raw takes from subscriptions no executor runs;
- the outputs (`Outputs`): IMU sample, joint state, rope state, /clock, applied inputs, each
  called with the exact stamp; the node renders serialized templates and publishes (and
  records) them.

The loop (`run_once`, repeated by `run`):

1. requests (services, parameter changes) queued by other threads run here, between two
   samples, while their callers wait for the answer (`request`);
2. paused or in FAULT: commands are still taken (counted, held), nothing advances;
3. paced (real_time_factor > 0): sample j is due at an absolute deadline of the monotonic clock
   (`SampleClock`); the thread sleeps until the next one, takes the commands, and advances
   every sample that is due (a late sample is caught up at once, up to MAX_BLOCK at a time);
4. as fast as possible: commands taken, then a block of AFAP_BLOCK samples;
5. lockstep: the period's answers are awaited, then the period advanced, its outputs published
   with the joint state last (msg_docs/rig_simulator.md, Lockstep).

Commands pass the gate (`CommandGate`): flood limit, validation by the rig, counts of refusals
and of commands lost in the middleware. After a reset the drive waits for a speed command
received after it (restart interlock): a held command from before is not applied again.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
import math
import os
import threading
import time
from typing import Any, Literal, Protocol

from hoist_rig_sim import topics as rig_topics
from hoist_rig_sim.model.errors import HoistRigSimError, ModelDivergenceError, ParameterError
from hoist_rig_sim.model.schema import ParameterSchema, field_schemas
from hoist_rig_sim.plant import DRIVE_STATES, AccelerometerParameters, DriveState
from hoist_rig_sim.realtime import name_os_thread, share_gil_promptly
from hoist_rig_sim.rig.pacing import NS_PER_S, LagStatistics, RateLimiter, SampleClock
from hoist_rig_sim.rig.simulation import RigBlock, RigSample, RigSimulation, RopeSnapshot

__all__ = [
    'ENGINE_SCHEMAS',
    'FAULT_CODES',
    'LOCKSTEP_SCHEMAS',
    'CommandGate',
    'EngineClock',
    'EngineSettings',
    'Health',
    'LockstepSettings',
    'Logger',
    'Outputs',
    'RigEngine',
    'SystemClock',
    'Take',
    'other_threads_scheduled',
    'thread_priorities',
]

REQUEST_TIMEOUT_S = 5.0
WARNING_INTERVAL_NS = 2 * NS_PER_S
SHORT_SLEEP_NS = 2_000_000  # below this a sleep is a plain sleep; above, a request wakes it
IDLE_POLL_NS = 10_000_000  # paused or in FAULT: commands are still taken this often
AFAP_BLOCK = 8  # as fast as possible: samples advanced between two command polls
MAX_BLOCK = 50  # paced catch-up: samples advanced before requests are served again
LOCKSTEP_POLL_NS = 50_000  # lockstep: the answers are looked for this often ...
LOCKSTEP_FAST_WAIT_NS = 5_000_000  # ... during the first 5 ms of a wait, then
LOCKSTEP_SLOW_POLL_NS = 500_000  # this often
LOCKSTEP_WAIT_NS = 2_000_000  # with a wait set: longest wait before requests are served
# The start: the t = 0 joint state is re-sent this often until every lockstep topic has answered
# it (an answer published before its publisher matched the simulator's reader is lost), ...
LOCKSTEP_PROBE_NS = 100_000_000
# ... then period 0 starts once no answer has come for this long: the answers to the t = 0
# joint states still under way are taken, so none is taken for an answer to a later period.
LOCKSTEP_SETTLE_NS = 500_000_000
# The fault codes of the rope state's `fault` entry (msg_docs/rig_simulator.md).
FAULT_CODES = {None: 0, 'upper limit switch': 1, 'lower limit switch': 2, 'diverged': 3}
_SAMPLE_RATE = next(
    schema
    for schema in field_schemas(AccelerometerParameters, 'accelerometer')
    if schema.name == 'accelerometer.rate'
)
_HIGHEST_RATE = _SAMPLE_RATE.maximum  # no output can come more often than the samples


def _output_rate(name: str, default: float, description: str) -> ParameterSchema:
    return ParameterSchema(
        name,
        default,
        f'{description} (simulated); at most one per sample',
        0.1,
        _HIGHEST_RATE,
        unit='Hz',
        limit_note='the highest accelerometer.rate',
    )


#: One schema per setting of the engine (the simulator's ROS names). Ranges from what the engine
#: does: an output at most once per sample (up to the highest accelerometer.rate), SCHED_FIFO
#: priorities 1..99 (0 = normal), at most MAX_BLOCK samples per wake-up.
ENGINE_SCHEMAS: tuple[ParameterSchema, ...] = (
    ParameterSchema(
        'real_time_factor',
        1.0,
        'simulated seconds per wall second; 0 = as fast as possible; other than 1: stamps in '
        'simulated time from 0 and /clock published',
        0.0,
        1000.0,
    ),
    ParameterSchema('start_paused', False, 'start paused (~/resume or ~/step to go on)'),
    ParameterSchema(
        'thread_priority',
        50,
        'SCHED_FIFO priority of the stepping thread while paced (real_time_factor > 0), as '
        "ros2_control's controller manager; without the right (CAP_SYS_NICE or an rtprio "
        'limit) it warns and runs normally; 0 = normal scheduling',
        0,
        99,
        limit_note='the highest SCHED_FIFO priority',
    ),
    ParameterSchema(
        'other_threads_priority',
        0,
        "SCHED_FIFO priority of the process's other threads (the executor, the middleware's "
        'receive and event threads) while the stepping thread runs SCHED_FIFO: a thread that '
        'holds the GIL or a middleware lock the stepping thread waits for is then never '
        "preempted by other processes' normal threads (a 20 kHz command flood: IMU lag p99 "
        '2-3 ms instead of 3-6); costs about 5 % of a core more at real time; below '
        'thread_priority; 0 = leave them normal',
        0,
        98,
        limit_note='below the highest thread_priority',
    ),
    ParameterSchema(
        'samples_per_wakeup',
        2,
        'paced: the stepping thread wakes when this many samples are due and computes and '
        'publishes them together; each is stamped exactly, and leaves up to '
        '(samples_per_wakeup - 1) / accelerometer.rate after its stamp; fewer wake-ups cost '
        'less CPU (2: about 30 % less than 1); 1 = every sample at its own deadline',
        1,
        MAX_BLOCK,
        limit_note='the most samples the engine advances between two request polls',
    ),
    _output_rate('joint_states_rate', 100.0, f'{rig_topics.JOINT_STATES} rate'),
    _output_rate('rope_state_rate', 50.0, f'{rig_topics.ROPE_STATE} rate'),
    _output_rate('clock_rate', 1000.0, '/clock rate when real_time_factor != 1'),
    ParameterSchema(
        'max_command_rate',
        10000.0,
        'flood limit of each command topic [1/s of wall or simulated time, whichever runs faster]',
        1.0,
        1e6,
    ),
)
#: The lockstep settings: a period is a whole number of samples, so at least one sample of the
#: highest accelerometer.rate.
LOCKSTEP_SCHEMAS: tuple[ParameterSchema, ...] = (
    ParameterSchema(
        'lockstep.enabled',
        False,
        'synchronous mode: advance lockstep.period, publish, wait for every lockstep topic to '
        'answer the joint state (msg_docs/rig_simulator.md, Lockstep)',
    ),
    ParameterSchema(
        'lockstep.period',
        0.01,
        'simulated time per lockstep period, a whole number of samples',
        1.0 / _HIGHEST_RATE,  # type: ignore[operator]
        10.0,
        unit='s',
    ),
    ParameterSchema(
        'lockstep.topics',
        [rig_topics.relative(rig_topics.SPEED_COMMAND)],
        'the command topics whose answer every lockstep period waits for; a relative name is '
        "the rig's topic in the simulator's namespace",
    ),
    ParameterSchema(
        'lockstep.timeout',
        5.0,
        'steady-clock wait for a missing lockstep answer before it is reported',
        0.01,
        3600.0,
        unit='s',
    ),
    ParameterSchema(
        'lockstep.on_timeout',
        'wait',
        'after a lockstep timeout: wait (republish the joint state, wait on) or stop (exit 1)',
        choices=('wait', 'stop'),
    ),
    ParameterSchema(
        'lockstep.duration',
        0.0,
        'simulated time at which the run ends: stepping stops at the first sample at or after '
        'it and the recording (record.bag_path) is finished; 0 = unlimited',
        0.0,
        1e6,
        unit='s',
    ),
)
_SCHEMAS = {schema.name: schema for schema in ENGINE_SCHEMAS + LOCKSTEP_SCHEMAS}


def _checked(name: str, value: object) -> Any:
    return _SCHEMAS[name].check(value)


def thread_priorities(thread_priority: object, other_threads_priority: object) -> tuple[int, int]:
    """thread_priority and other_threads_priority, checked (ParameterError, one line).

    The others must stay below the stepping thread, which has to preempt them.
    """
    stepping = _checked('thread_priority', thread_priority)
    others = _checked('other_threads_priority', other_threads_priority)
    if stepping and others >= stepping:
        raise ParameterError(
            'other_threads_priority',
            f'other_threads_priority ({others}) must be below thread_priority ({stepping}): '
            'the stepping thread has to preempt the other threads',
        )
    return stepping, others


# Falling behind real time: the last sample left this long after its deadline, and later than at
# the previous health check.
BEHIND_LAG_NS = 50_000_000
# ... and when the process used less CPU time than this share of the wall time meanwhile, it was
# not running (stopped, starved): a slow model keeps the stepping thread busy all the time.
STARVED_CPU_SHARE = 0.5

Take = Callable[[], 'tuple[float, Mapping[str, Any]] | None']
Health = Literal['ok', 'warn', 'error']


class EngineClock(Protocol):
    """The clocks the engine reads, and its sleep."""

    def monotonic_ns(self) -> int:
        """Steady time (ns): deadlines, watchdog ages, timeouts."""
        ...

    def system_ns(self) -> int:
        """System (wall) time (ns): the stamps in real time."""
        ...

    def process_time_ns(self) -> int:
        """CPU time the process has used (ns): tells a stopped process from a slow model."""
        ...

    def sleep(self, duration_ns: int, wake: threading.Event) -> None:
        """Sleep for duration_ns, or less when `wake` is set (a request arrived)."""
        ...


class SystemClock:
    """The real clocks (monotonic, wall, the process's CPU time) and a sleep a request can end."""

    def monotonic_ns(self) -> int:
        """time.monotonic_ns()."""
        return time.monotonic_ns()

    def system_ns(self) -> int:
        """time.time_ns()."""
        return time.time_ns()

    def process_time_ns(self) -> int:
        """time.process_time_ns()."""
        return time.process_time_ns()

    def sleep(self, duration_ns: int, wake: threading.Event) -> None:
        """Short waits sleep through (precise); long ones wait on `wake`, ending early."""
        if duration_ns > SHORT_SLEEP_NS:
            wake.wait((duration_ns - SHORT_SLEEP_NS // 2) / NS_PER_S)
        elif duration_ns > 0:
            time.sleep(duration_ns / NS_PER_S)


class Logger(Protocol):
    """Where the engine's messages go (an rclpy logger fits)."""

    def info(self, message: str) -> Any:
        """Log an information."""
        ...

    def warning(self, message: str) -> Any:
        """Log a warning."""
        ...

    def error(self, message: str) -> Any:
        """Log an error."""
        ...


class Outputs(Protocol):
    """What the engine publishes, each with its stamp (ns, simulated or system time)."""

    def imu(self, stamp_ns: int, measured: Sequence[float]) -> None:
        """One accelerometer sample (a_x, a_y, a_z) (m/s^2)."""
        ...

    def joint_state(
        self, stamp_ns: int, position: float, velocity: float, effort: float, *, record: bool
    ) -> None:
        """The sheave: angle (rad), angular velocity (rad/s), torque (N m).

        `record` False: a repeat of a stamp already published (lockstep), not recorded again.
        """
        ...

    def rope_state(
        self, stamp_ns: int, sample: RigSample, rope: RopeSnapshot, fault: tuple[int, float]
    ) -> None:
        """The rope's state after `sample`, with the fault (code, stamp (s) it latched at).

        The code is FAULT_CODES' (0 = none); the stamp is 0 while there is none (a sample's
        stamp is never 0: the first is 1 / rate).
        """
        ...

    def rope_state_wanted(self) -> bool:
        """True when a rope state would reach anyone (a subscriber, a bag).

        The rope snapshot (energy, tension, modal state) is computed only then: a message no
        one receives is not worth its arithmetic.
        """
        ...

    def clock(self, stamp_ns: int, *, record: bool) -> None:
        """Simulated time (only when the engine runs on simulated time); `record` as above."""
        ...

    def applied_inputs(
        self, stamp_ns: int, motor_setpoint: float, exciter_command: float, command_age: float
    ) -> None:
        """The inputs the sample ending at stamp_ns was advanced with (rad/s, m, s)."""
        ...


@dataclass(frozen=True)
class LockstepSettings:
    """Synchronous mode (msg_docs/rig_simulator.md, Lockstep).

    Attributes:
        period_samples: samples advanced per period, N = lockstep.period x rate.
        topics: the command topics whose answers every period waits for.
        timeout_s: steady-clock wait before a missing answer is reported (s).
        on_timeout: 'wait' (report, republish the joint state, wait on) or 'stop'.
        end_samples: the run ends after this many samples (lockstep.duration), 0 = never.
    """

    period_samples: int
    topics: tuple[str, ...]
    timeout_s: float
    on_timeout: Literal['wait', 'stop']
    end_samples: int = 0

    @classmethod
    def create(
        cls,
        *,
        period_s: float,
        rate: float,
        topics: Sequence[str],
        known_topics: Sequence[str],
        timeout_s: float,
        on_timeout: str,
        duration_s: float = 0.0,
    ) -> LockstepSettings:
        """Checked settings (LOCKSTEP_SCHEMAS, then a whole number of samples and topics).

        Raises:
            ParameterError: naming the parameter, in its schema's words where the schema
                refuses it.
        """
        period_s = _checked('lockstep.period', period_s)
        topics = _checked('lockstep.topics', list(topics))
        timeout_s = _checked('lockstep.timeout', timeout_s)
        on_timeout = _checked('lockstep.on_timeout', on_timeout)
        duration_s = _checked('lockstep.duration', duration_s)
        end_samples = math.ceil(duration_s * rate - 1e-9) if duration_s > 0.0 else 0
        samples = period_s * rate
        count = round(samples)
        if count < 1 or abs(samples - count) > 1e-9 * max(1.0, samples):
            raise ParameterError(
                'lockstep.period',
                f'lockstep.period ({period_s!r} s) must be a whole number (>= 1) of samples of '
                f'1 / accelerometer.rate ({1.0 / rate!r} s)',
            )
        if not topics:
            raise ParameterError('lockstep.topics', 'lockstep.topics must name a command topic')
        unknown = sorted(set(topics) - set(known_topics))
        if unknown:
            raise ParameterError(
                'lockstep.topics',
                f'lockstep.topics: {", ".join(unknown)} is not a command topic of the rig '
                f'({", ".join(known_topics)})',
            )
        return cls(
            count,
            tuple(dict.fromkeys(topics)),
            float(timeout_s),
            on_timeout,  # type: ignore[arg-type]
            max(end_samples, 0),
        )


@dataclass(frozen=True)
class EngineSettings:
    """What applies at once at the next sample (no rebuild of the rig).

    Attributes:
        real_time_factor: simulated seconds per wall second, 0 = as fast as possible (not used
            in lockstep).
        sim_time: stamps in simulated time from 0 and /clock published (real_time_factor != 1
            or lockstep); fixed for the engine's life.
        joint_states_every: publish joint states every this many samples (not in lockstep).
        rope_state_every: publish the rope state every this many samples.
        clock_every: publish /clock every this many samples (sim_time, not in lockstep).
        max_command_rate: flood limit per command topic (1/s).
        lockstep: synchronous mode, or None.
        samples_per_wakeup: paced: the thread wakes when this many samples are due and
            computes them together (fewer wake-ups, less CPU; a sample leaves up to
            (samples_per_wakeup - 1) periods after its deadline).
    """

    real_time_factor: float
    sim_time: bool
    joint_states_every: int
    rope_state_every: int
    clock_every: int
    max_command_rate: float
    lockstep: LockstepSettings | None = None
    samples_per_wakeup: int = 1

    def __post_init__(self) -> None:
        """Check the settings that are parameters by their schemas (ENGINE_SCHEMAS)."""
        for name in ('real_time_factor', 'max_command_rate', 'samples_per_wakeup'):
            object.__setattr__(self, name, _checked(name, getattr(self, name)))

    @staticmethod
    def every(sample_rate: float, rate: float, *, name: str = 'rate') -> int:
        """A topic rate (Hz) as a whole number of samples (>= 1); `name`'s schema if known."""
        if name in _SCHEMAS:
            rate = _checked(name, rate)
        return max(1, round(sample_rate / rate))

    @classmethod
    def from_values(
        cls, values: Mapping[str, Any], sample_rate: float, known_topics: Sequence[str]
    ) -> EngineSettings:
        """The settings of the simulator's parameter values (ENGINE_SCHEMAS, LOCKSTEP_SCHEMAS).

        Raises:
            ParameterError: naming the first value refused, in its schema's words.
        """
        lockstep = None
        if _checked('lockstep.enabled', values['lockstep.enabled']):
            lockstep = LockstepSettings.create(
                period_s=values['lockstep.period'],
                rate=sample_rate,
                topics=values['lockstep.topics'],
                known_topics=known_topics,
                timeout_s=values['lockstep.timeout'],
                on_timeout=values['lockstep.on_timeout'],
                duration_s=values['lockstep.duration'],
            )
        factor = _checked('real_time_factor', values['real_time_factor'])
        rates = {
            name: cls.every(sample_rate, values[name], name=name)
            for name in ('joint_states_rate', 'rope_state_rate', 'clock_rate')
        }
        return cls(
            real_time_factor=factor,
            sim_time=factor != 1.0 or lockstep is not None,
            joint_states_every=rates['joint_states_rate'],
            rope_state_every=rates['rope_state_rate'],
            clock_every=rates['clock_rate'],
            max_command_rate=values['max_command_rate'],
            lockstep=lockstep,
            samples_per_wakeup=values['samples_per_wakeup'],
        )


class CommandGate:
    """One command topic: flood limit, validation, counts, rate-limited warnings."""

    REASONS = ('non_finite', 'out_of_range', 'flood')

    def __init__(self, topic: str, max_rate: float, take: Take) -> None:
        """Gate the commands `take` returns, at most `max_rate` per second."""
        self.topic = topic
        self.take = take
        self.limiter = RateLimiter(max_rate)
        self.accepted = 0
        self.refused = dict.fromkeys(self.REASONS, 0)
        self.lost = 0  # gaps in the publishers' sequence numbers: reader queue overflow
        self.value = 0.0
        self.received_ns: int | None = None  # monotonic time of the last accepted command
        self.received_index: int | None = None  # sample count at which it was taken
        self.answers = 0  # lockstep: messages taken since the last joint state
        self._sequences: dict[bytes, int] = {}
        self._unreported = 0
        self._last_warning_ns: int | None = None

    def forget(self) -> None:
        """Drop the held command (restart interlock): 0 until a new one is accepted."""
        self.value = 0.0
        self.received_ns = None
        self.received_index = None

    def count_lost(self, info: Mapping[str, Any]) -> None:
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


class RigEngine:
    """Advances a RigSimulation on its own thread; see the module docstring."""

    def __init__(
        self,
        rig: RigSimulation,
        settings: EngineSettings,
        *,
        clock: EngineClock,
        outputs: Outputs,
        speed: CommandGate,
        exciter: CommandGate,
        logger: Logger,
        paused: bool = False,
        thread_priority: int = 0,
        other_threads_priority: int = 0,
        lockstep_ready: Callable[[], bool] = lambda: True,
        wait_for_answers: Callable[[int], None] | None = None,
        on_stop: Callable[[], None] = lambda: None,
        on_finish: Callable[[], None] = lambda: None,
    ) -> None:
        """Set up the engine; `run` (on the stepping thread) or `run_once` advances it.

        Args:
            rig: the rig, owned by the stepping thread from now on.
            settings: the live settings.
            clock: monotonic/system time and sleep.
            outputs: where samples go.
            speed: the gate of the motor speed command topic.
            exciter: the gate of the exciter command topic.
            logger: warnings and errors.
            paused: start paused.
            thread_priority: SCHED_FIFO priority of the stepping thread while paced, 0 = normal.
            other_threads_priority: SCHED_FIFO priority of every other thread of the process
                while the stepping thread runs SCHED_FIFO (below thread_priority), 0 = untouched.
            lockstep_ready: lockstep: True once every participant is matched (start handshake).
            wait_for_answers: lockstep: block until a message is queued on a lockstep topic or
                the timeout (ns) passes (a middleware wait set); None: poll with short sleeps.
            on_stop: called when the engine stops by itself (lockstep timeout with 'stop').
            on_finish: lockstep: called (stepping thread) once the run reached lockstep.duration
                and stepping stopped, after its last outputs.
        """
        self._rig = rig
        self._settings = settings
        self._clock = clock
        self._outputs = outputs
        self.speed = speed
        self.exciter = exciter
        self._logger = logger
        self._paused = paused
        self._thread_priority, self._other_priority = thread_priorities(
            thread_priority, other_threads_priority
        )
        self._others_raised = False
        self._lockstep_ready = lockstep_ready
        self._wait_for_answers_hook = wait_for_answers
        self._on_stop = on_stop
        self._on_finish = on_finish
        rate = rig.config.accelerometer.rate
        self._pacer = SampleClock(rate=rate, real_time_factor=self._pacing_factor(settings))
        self.stamp_index = 0  # samples since start, across resets: the stamp's count
        self._last_clock_ns = -1
        self._requests: deque[tuple[Callable[[], tuple[bool, str]], Future]] = deque()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._running = False
        self.stats_lock = threading.Lock()
        self.lag = LagStatistics()
        self.error: str | None = None  # why stepping stopped, if it did
        self.exit_code = 0
        self.scheduling = 'normal'
        self._health_mark: tuple[int, int, int, int] | None = None  # monotonic, index, lag, CPU
        self._behind_warning_ns = -WARNING_INTERVAL_NS
        # lockstep
        self.lockstep_periods = 0
        self.lockstep_extra_messages = 0
        self.lockstep_timeouts = 0
        self.lockstep_probes = 0  # t = 0 joint states published before period 0
        self.finished = False  # lockstep.duration reached: stepping has stopped for good
        self._start_phase: Literal['matching', 'probing', 'settling', 'running'] = 'matching'
        self._probe_ns = 0
        self._last_answer_ns = 0
        self._recorded_joint_ns = -1  # the last joint-state stamp recorded (no repeat recorded)
        self._fault_code = 0
        self._fault_stamp_s = 0.0
        self._period_end: int | None = None  # the end index of a period whose answers are in
        self._waiting_since_ns = 0
        self._stalled: tuple[str, ...] = ()

    # -- state (read by the node's diagnostics; plain reads of values the thread replaces) ----

    @property
    def rig(self) -> RigSimulation:
        """The rig (owned by the stepping thread)."""
        return self._rig

    @property
    def settings(self) -> EngineSettings:
        """The live settings."""
        return self._settings

    @property
    def pacer(self) -> SampleClock:
        """Deadlines and stamps of the samples."""
        return self._pacer

    @property
    def paused(self) -> bool:
        """True while paused."""
        return self._paused

    @property
    def gates(self) -> tuple[CommandGate, CommandGate]:
        """The speed and exciter gates."""
        return self.speed, self.exciter

    @property
    def stalled_topics(self) -> tuple[str, ...]:
        """Lockstep: the topics whose answer is overdue (past lockstep.timeout), else ()."""
        return self._stalled

    @staticmethod
    def _pacing_factor(settings: EngineSettings) -> float:
        return 0.0 if settings.lockstep is not None else settings.real_time_factor

    # -- the stepping thread ------------------------------------------------------------------

    def run(self) -> None:
        """The stepping thread's body: until `stop`, or an error (re-raised after logging)."""
        self._running = True
        name_os_thread('rig_stepping')
        try:
            self.apply_scheduling()
            self._anchor()
            while not self._stopping.is_set():
                self.run_once()
        except Exception as error:
            if self._stopping.is_set():
                return  # the outputs went away under a publish during shutdown
            self.error = f'{type(error).__name__}: {error}'
            self.exit_code = 1
            self._logger.error(f'the stepping thread stopped: {self.error}')
            raise
        finally:
            self._running = False
            self._fail_requests('the simulator is shutting down')

    def stop(self) -> None:
        """Ask the stepping thread to stop at the next sample boundary."""
        self._stopping.set()
        self._wake.set()

    @property
    def stopping(self) -> bool:
        """True once stop() was called or the engine stopped itself."""
        return self._stopping.is_set()

    def run_once(self) -> None:
        """One pass of the loop: requests, then a wait or a block of samples."""
        self._wake.clear()
        self._serve_requests()
        if self._stopping.is_set():
            return
        if self._paused or self._rig.fault is not None or self.finished:
            self._poll_commands()  # still counted and held while idle
            self._clock.sleep(IDLE_POLL_NS, self._wake)
            return
        if self._settings.lockstep is not None:
            self._lockstep_once(self._settings.lockstep)
            return
        now_ns = self._clock.monotonic_ns()
        if self._pacer.paced:
            due = self._due(now_ns)
            if not due:
                wakeup_ns = self._pacer.deadline_ns(self.stamp_index + self._batch())
                self._clock.sleep(wakeup_ns - now_ns, self._wake)
                if self._requests or self._stopping.is_set():
                    return  # a request woke it: served first, at the next pass
                due = self._due(self._clock.monotonic_ns())
                if not due:
                    return
            self._poll_commands()  # the inputs of these samples
            self._advance(due, paced=True)
        else:
            self._poll_commands()
            self._advance(AFAP_BLOCK, paced=False)

    def _batch(self) -> int:
        return max(1, min(self._settings.samples_per_wakeup, MAX_BLOCK))

    def _due(self, now_ns: int) -> int:
        """Samples to compute now: 0 until samples_per_wakeup are due, then all due ones."""
        pacer, index = self._pacer, self.stamp_index
        count = self._batch()
        if pacer.deadline_ns(index + count) > now_ns:
            return 0
        while count < MAX_BLOCK and pacer.deadline_ns(index + count + 1) <= now_ns:
            count += 1
        return count

    def apply_scheduling(self) -> None:
        """Stepping thread: SCHED_FIFO while paced if thread_priority asks for it, else normal.

        Never as fast as possible or in lockstep: a real-time thread that never sleeps would
        starve its core. While paced, the GIL's switch interval is shortened too (see
        hoist_rig_sim.realtime), with or without SCHED_FIFO. While it runs SCHED_FIFO, the
        process's other threads run SCHED_FIFO other_threads_priority (`_schedule_other_threads`).
        """
        priority = self._thread_priority
        wanted = priority if priority > 0 and self._pacer.paced else 0
        if self._pacer.paced:
            share_gil_promptly()
        policy = os.SCHED_FIFO if wanted else os.SCHED_OTHER
        try:
            os.sched_setscheduler(0, policy, os.sched_param(wanted))  # 0: the calling thread
        except OSError as error:
            self.scheduling = f'normal (SCHED_FIFO {wanted} refused: {error.strerror})'
            self._logger.warning(f'thread_priority {wanted}: {error.strerror}; running normal')
            self._schedule_other_threads(False)
            return
        self.scheduling = f'SCHED_FIFO {wanted}' if wanted else 'normal'
        if priority and not wanted:
            self.scheduling += ' (thread_priority applies only while paced)'
        others = self._schedule_other_threads(bool(wanted))
        if others:
            self.scheduling += f'; {others}'

    def _schedule_other_threads(self, raise_them: bool) -> str:
        """The process's other threads at SCHED_FIFO other_threads_priority, or back to normal.

        Why: the stepping thread waits for locks that normal threads hold, the GIL (the
        executor's thread) and the middleware's reader and writer mutexes (its receive
        threads, which handle every message of a command flood). A normal holder is preempted
        by other processes' threads and the real-time thread waited for it (5-20 ms, measured
        with perf sched under a 20 kHz flood). Only threads raised here are put back.
        Returns what was done, for the diagnostics ('' when nothing).
        """
        priority = self._other_priority
        if not priority or raise_them == self._others_raised:
            return f'other threads SCHED_FIFO {priority}' if self._others_raised else ''
        policy = os.SCHED_FIFO if raise_them else os.SCHED_OTHER
        failed = other_threads_scheduled(policy, priority if raise_them else 0)
        if failed:
            self._logger.warning(f'other_threads_priority {priority}: {failed}; left normal')
            return f'other threads normal ({failed})'
        self._others_raised = raise_them
        return f'other threads SCHED_FIFO {priority}' if raise_them else ''

    def _anchor(self) -> None:
        """Sample `stamp_index` is now: the next ones follow from here (start, resume, reset)."""
        index = self.stamp_index
        stamp = self._pacer.stamp_ns(index) if self._settings.sim_time else self._clock.system_ns()
        self._pacer.anchor(index=index, monotonic_ns=self._clock.monotonic_ns(), stamp_ns=stamp)

    # -- advancing and publishing ------------------------------------------------------------

    def _command_age(self, now_ns: int) -> float:
        """Age (s) of the held speed command: steady clock, or simulated time in lockstep."""
        speed = self.speed
        if self._settings.lockstep is not None:
            taken = speed.received_index
            if taken is None:
                return math.inf
            return (self.stamp_index - taken) / self._pacer.rate
        received = speed.received_ns
        # max(): a command may arrive between reading the clock and reading received_ns.
        return math.inf if received is None else max(0, now_ns - received) / NS_PER_S

    def _advance(self, count: int, *, paced: bool) -> int:
        """Advance up to `count` samples with the held commands; the number done.

        Several samples are computed in blocks (`RigSimulation.step_block`, one compiled call
        each) that end at every rope-state sample, so that its rope snapshot is that sample's;
        a single sample (paced) by `step_sample`, which costs less than a block of one. Fewer
        than `count` only when the rig faulted (logged; nothing more is published).
        """
        settings, rig, outputs, pacer = self._settings, self._rig, self._outputs, self._pacer
        motor_setpoint, exciter_command = self.speed.value, self.exciter.value
        age = self._command_age(self._clock.monotonic_ns())
        lockstep = settings.lockstep is not None
        clock_every = settings.clock_every if settings.sim_time and not lockstep else 0
        joint_every = 0 if lockstep else settings.joint_states_every
        rope_every = settings.rope_state_every
        done = 0
        while done < count and rig.fault is None:
            first = self.stamp_index + 1
            size = min(count - done, rope_every - (first - 1) % rope_every)
            block = _Block.step(rig, size, motor_setpoint, exciter_command, age)
            measured = block.measured
            for offset in range(block.done):
                index = first + offset
                stamp_ns = pacer.stamp_ns(index)
                if clock_every and index % clock_every == 0:
                    self._publish_clock(stamp_ns)
                outputs.imu(stamp_ns, measured[offset])
                outputs.applied_inputs(stamp_ns, motor_setpoint, exciter_command, age)
                if joint_every and index % joint_every == 0:
                    angle, speed, torque = block.joints()
                    outputs.joint_state(
                        stamp_ns, angle[offset], speed[offset], torque[offset], record=True
                    )
                self.stamp_index = index
            done += block.done
            faulted = self._note_fault(block, first)
            if faulted or (block.done and self.stamp_index % rope_every == 0):
                self._publish_rope_state()  # a fault at once (again at a stamp, if none done)
            if block.fault is not None:
                self._logger.error(f'FAULT, the rig stopped: {block.fault}; call ~/reset')
                break
            if not paced and not lockstep:
                age = self._command_age(self._clock.monotonic_ns())
        if paced and done:
            now_ns = self._clock.monotonic_ns()
            first = self.stamp_index - done + 1
            released = first + self._batch() - 1  # the samples of a wake-up leave together
            with self.stats_lock:
                for index in range(first, self.stamp_index + 1):
                    deadline_ns = pacer.deadline_ns(max(index, released))
                    self.lag.add(now_ns - deadline_ns, pacer.wall_period_ns)
        return done

    def _publish_rope_state(self) -> None:
        """The rope state of the current sample, if anyone receives it."""
        rig = self._rig
        sample = rig.last_sample
        if sample is None or not self._outputs.rope_state_wanted():
            return
        fault = (self._fault_code, self._fault_stamp_s)
        stamp_ns = self._pacer.stamp_ns(self.stamp_index)
        self._outputs.rope_state(stamp_ns, sample, rig.rope_snapshot(), fault)

    def _fault_code_now(self) -> int:
        if self._rig.fault is not None:
            return FAULT_CODES['diverged']
        return FAULT_CODES[self._limit_switch()]

    def _note_fault(self, block: _Block, first: int) -> bool:
        """True when a fault latched in `block` (samples from index `first`): its stamp noted."""
        code = self._fault_code_now()
        if code == self._fault_code:
            return False
        self._fault_code = code
        if not code:
            self._fault_stamp_s = 0.0
            return False
        if code == FAULT_CODES['diverged']:  # the samples before it are kept: the last one
            self._fault_stamp_s = self._pacer.stamp_ns(self.stamp_index) / NS_PER_S
            return True
        self._fault_stamp_s = self._pacer.stamp_ns(first + block.first_fault()) / NS_PER_S
        return True

    def _publish_clock(self, stamp_ns: int) -> None:
        if self._settings.sim_time and stamp_ns > self._last_clock_ns:
            self._outputs.clock(stamp_ns, record=True)
            self._last_clock_ns = stamp_ns

    def _publish_joint_now(self) -> None:
        """The sheave as it is now, stamped with the current sample count (lockstep).

        A stamp published before (the t = 0 joint state re-sent at the start, a republication
        after a timeout) is published again but not recorded again.
        """
        stamp_ns = self._pacer.stamp_ns(self.stamp_index)
        sample = self._rig.last_sample
        if sample is not None:
            joint = (sample.sheave_angle, sample.sheave_speed, sample.sheave_torque)
        else:  # at rest in the initial state: no sample since the start or the last reset
            joint = _joint_at_rest(self._rig)
        record = stamp_ns > self._recorded_joint_ns
        self._recorded_joint_ns = max(self._recorded_joint_ns, stamp_ns)
        self._outputs.joint_state(stamp_ns, *joint, record=record)
        self._outputs.clock(stamp_ns, record=record)
        self._last_clock_ns = max(self._last_clock_ns, stamp_ns)

    # -- lockstep -----------------------------------------------------------------------------

    def _lockstep_once(self, lockstep: LockstepSettings) -> None:
        if self._start_phase != 'running':
            self._lockstep_start(lockstep)
            return
        if self._period_end is None:
            self._poll_commands()
            gates = [gate for gate in self.gates if gate.topic in lockstep.topics]
            missing = tuple(gate.topic for gate in gates if gate.answers == 0)
            if missing:
                self._wait_for_answers(lockstep, missing)
                return
            self._stalled = ()
            for gate in gates:
                if gate.answers > 1:
                    extra = gate.answers - 1
                    self.lockstep_extra_messages += extra
                    self._logger.warning(
                        f'lockstep: {extra} message(s) more than one answer on {gate.topic} '
                        'in one period: the latest is applied (a participant publishes one '
                        'message per joint state)'
                    )
                gate.answers = 0
            self._period_end = self.stamp_index + lockstep.period_samples
            if lockstep.end_samples:  # the last period ends at lockstep.duration
                self._period_end = min(self._period_end, max(lockstep.end_samples, 1))
        remaining = self._period_end - self.stamp_index
        if remaining > 0 and self._advance(remaining, paced=False) < remaining:
            return  # FAULT: the period is finished after ~/reset
        self._period_end = None
        self.lockstep_periods += 1
        self._publish_joint_now()  # last: the participants answer it
        self._waiting_since_ns = self._clock.monotonic_ns()
        if lockstep.end_samples and self.stamp_index >= lockstep.end_samples:
            self._finish()

    def _lockstep_start(self, lockstep: LockstepSettings) -> None:
        """Before period 0: match, then the t = 0 joint state until each topic has answered.

        A participant that answers the joint state at once may publish before its publisher
        has matched the simulator's reader, and that answer is lost: so the t = 0 joint state
        is re-sent (published, never recorded twice) every LOCKSTEP_PROBE_NS until every
        lockstep topic has answered one taken after the first was sent. Then the answers to
        the copies still under way are taken until none has come for LOCKSTEP_SETTLE_NS, and
        period 0 starts with the latest answer of each topic (a participant answers the same
        joint state with the same value). No sample is advanced before.
        """
        now_ns = self._clock.monotonic_ns()
        gates = [gate for gate in self.gates if gate.topic in lockstep.topics]
        if self._start_phase == 'matching':
            if not self._lockstep_ready():
                self._poll_commands(lockstep_answers=False)
                self._clock.sleep(IDLE_POLL_NS, self._wake)
                return
            self._poll_commands()  # what came before the t = 0 joint state answers nothing
            for gate in gates:
                if gate.answers:
                    self._logger.warning(
                        f'lockstep: {gate.answers} message(s) on {gate.topic} before the t = 0 '
                        'joint state: not answers (a participant answers joint states only)'
                    )
                    gate.answers = 0
            self._start_phase = 'probing'
            self._send_probe(now_ns)
            self._waiting_since_ns = now_ns
            return
        self._poll_commands()
        if any(gate.answers for gate in gates) and self._start_phase == 'settling':
            self._last_answer_ns = now_ns
        if self._start_phase == 'probing':
            missing = tuple(gate.topic for gate in gates if gate.answers == 0)
            if missing:
                if now_ns - self._probe_ns >= LOCKSTEP_PROBE_NS:
                    self._send_probe(now_ns)
                self._wait_for_answers(lockstep, missing, republish=False)
                return
            self._stalled = ()
            self._start_phase = 'settling'
            self._last_answer_ns = now_ns
        for gate in gates:
            gate.answers = 0
        if now_ns - max(self._last_answer_ns, self._probe_ns) < LOCKSTEP_SETTLE_NS:
            if self._wait_for_answers_hook is not None:
                self._wait_for_answers_hook(LOCKSTEP_WAIT_NS)  # wakes on an answer
            else:
                self._clock.sleep(LOCKSTEP_SLOW_POLL_NS, self._wake)
            return
        for gate in gates:
            gate.answers = 1  # the answer to t = 0: period 0 starts at the next pass
        self._start_phase = 'running'
        self._logger.info(
            f'lockstep: every participant answered t = 0 ({self.lockstep_probes} t = 0 joint '
            'state(s) published); running'
        )

    def _send_probe(self, now_ns: int) -> None:
        self.lockstep_probes += 1
        self._probe_ns = now_ns
        self._publish_joint_now()

    def _finish(self) -> None:
        """lockstep.duration reached: the last rope state, then stepping stops for good."""
        rope_every = self._settings.rope_state_every
        if self.stamp_index % rope_every:  # the end is not on the rope state's own grid
            self._publish_rope_state()
        self.finished = True
        stamp_s = self._pacer.stamp_ns(self.stamp_index) / NS_PER_S
        self._logger.info(
            f'lockstep.duration reached: stopped stepping at t = {stamp_s:.6f} s '
            f'({self.lockstep_periods} periods)'
        )
        self._on_finish()

    def _wait_for_answers(
        self, lockstep: LockstepSettings, missing: tuple[str, ...], *, republish: bool = True
    ) -> None:
        now_ns = self._clock.monotonic_ns()
        waited_s = (now_ns - self._waiting_since_ns) / NS_PER_S
        if waited_s < lockstep.timeout_s:
            # short polls while an answer is due soon, then longer ones (a spare core for the
            # participants on a small machine)
            if self._wait_for_answers_hook is not None:
                self._wait_for_answers_hook(LOCKSTEP_WAIT_NS)  # wakes on the answer
                return
            fast = now_ns - self._waiting_since_ns < LOCKSTEP_FAST_WAIT_NS
            self._clock.sleep(LOCKSTEP_POLL_NS if fast else LOCKSTEP_SLOW_POLL_NS, self._wake)
            return
        self._stalled = missing
        self.lockstep_timeouts += 1
        stamp_s = self._pacer.stamp_ns(self.stamp_index) / NS_PER_S
        text = (
            f'lockstep: no answer on {", ".join(missing)} to the joint state of t = {stamp_s:.6f} '
            f's for {waited_s:.3g} s (lockstep.timeout {lockstep.timeout_s:g} s)'
        )
        if lockstep.on_timeout == 'stop':
            self.error = f'{text}; stopped (lockstep.on_timeout stop)'
            self.exit_code = 1
            self._logger.error(self.error)
            self._stopping.set()
            self._on_stop()
            return
        self._logger.error(f'{text}; republishing it and waiting (lockstep.on_timeout wait)')
        if republish:
            self._publish_joint_now()
        self._waiting_since_ns = now_ns

    # -- commands -----------------------------------------------------------------------------

    def _poll_commands(self, *, lockstep_answers: bool = True) -> None:
        """Take every queued command of both topics (stepping thread, at a sample boundary).

        Before the lockstep start handshake, lockstep topics are not taken (lockstep_answers
        False): participants answer only the t = 0 joint state.
        """
        lockstep = self._settings.lockstep
        rig = self._rig
        for gate, validate in (
            (self.speed, rig.validate_motor_setpoint),
            (self.exciter, rig.validate_exciter_command),
        ):
            answering = lockstep is not None and gate.topic in lockstep.topics
            if answering and not lockstep_answers:
                continue
            taken = gate.take()
            while taken is not None:
                if answering:
                    gate.answers += 1
                self._admit(gate, taken, validate)
                taken = gate.take()

    def _admit(
        self,
        gate: CommandGate,
        taken: tuple[float, Mapping[str, Any]],
        validate: Callable[[object], float],
    ) -> None:
        data, info = taken
        gate.count_lost(info)
        now_ns = self._clock.monotonic_ns()
        sim_s = self.stamp_index * self._pacer.period_ns / NS_PER_S
        warning = None
        if not gate.limiter.admit(now_ns / NS_PER_S, sim_s):
            limit = gate.limiter.rate
            warning = gate.refuse('flood', f'more than {limit:g} commands/s', now_ns)
        else:
            try:
                gate.value = validate(data)
                gate.received_ns = now_ns
                gate.received_index = self.stamp_index
                gate.accepted += 1
            except ParameterError as error:
                reason = 'out_of_range' if math.isfinite(data) else 'non_finite'
                warning = gate.refuse(reason, str(error), now_ns)
        if warning is not None:
            self._logger.warning(warning)

    # -- requests: run by the stepping thread between two samples -----------------------------

    def submit(self, action: Callable[[], tuple[bool, str]]) -> Future:
        """Queue `action` for the stepping thread; its (success, message) comes in the future."""
        future: Future = Future()
        self._requests.append((action, future))
        self._wake.set()
        return future

    def request(
        self, action: Callable[[], tuple[bool, str]], timeout_s: float = REQUEST_TIMEOUT_S
    ) -> tuple[bool, str]:
        """Run `action` on the stepping thread at the next sample boundary; wait for it."""
        if not self._running:
            return False, f'the stepping thread is not running ({self.error})'
        future = self.submit(action)
        try:
            return future.result(timeout=timeout_s)
        except FutureTimeout:
            return False, f'the stepping thread did not answer within {timeout_s} s'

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

    def reset(self) -> tuple[bool, str]:
        """Request: the rig back to its initial state, faults cleared, commands forgotten.

        Restart interlock: the drive moves only on a speed command accepted after the reset.
        """
        faulted = self._rig.fault is not None
        self._poll_commands()  # commands sent before the reset are taken now, then forgotten
        self._rig.reset()  # the deadlines and stamps go on: the clock does not restart
        self.speed.forget()
        self._fault_code, self._fault_stamp_s = 0, 0.0
        if faulted and not self._paused and self._settings.lockstep is None:
            self._anchor()  # the time in FAULT is not caught up, as after a pause
        length = self._rig.config.start_length
        stamp_s = self._pacer.stamp_ns(self.stamp_index) / NS_PER_S
        return True, (
            f'reset: drive at rest at l = {length:g} m, faults cleared; the drive waits for a '
            f'new speed command (reset at stamp {stamp_s:.9f} s)'
        )

    def pause(self) -> tuple[bool, str]:
        """Request: stop stepping."""
        if self._paused:
            return True, 'already paused'
        self._paused = True
        if self._settings.lockstep is None:
            self._publish_clock(self._pacer.stamp_ns(self.stamp_index))
        return True, f'paused at t = {self._rig.time:.6f} s'

    def resume(self) -> tuple[bool, str]:
        """Request: go on (refused in FAULT)."""
        if self._rig.fault is not None:
            return False, f'the rig is in FAULT ({self._rig.fault}): call ~/reset first'
        if not self._paused:
            return True, 'already running'
        self._paused = False
        self._anchor()
        return True, f'running from t = {self._rig.time:.6f} s'

    def step(self) -> tuple[bool, str]:
        """Request: one sample while paused (refused in lockstep)."""
        if self._settings.lockstep is not None:
            return False, 'lockstep: the participants drive the steps; ~/step is not used'
        if not self._paused:
            return False, 'a single step needs the simulator paused: call ~/pause first'
        if self._rig.fault is not None:
            return False, f'the rig is in FAULT ({self._rig.fault}): call ~/reset first'
        self._anchor()
        self._poll_commands()
        if not self._advance(1, paced=False):
            return False, f'the rig faulted: {self._rig.fault}'
        self._publish_clock(self._pacer.stamp_ns(self.stamp_index))
        return True, f'stepped to t = {self._rig.time:.6f} s'

    def apply(
        self, settings: EngineSettings, new_rig: RigSimulation | None, rebuild: Sequence[str]
    ) -> tuple[bool, str]:
        """Request: install new settings and, while paused, a rebuilt rig."""
        if settings.sim_time != self._settings.sim_time or (settings.lockstep is None) != (
            self._settings.lockstep is None
        ):
            return False, 'the time base (real time, simulated time, lockstep) is fixed at start'
        refused = self._refused_end(settings.lockstep)
        if refused:
            return False, refused
        if new_rig is not None:
            if not self._paused:
                return False, (
                    f'{", ".join(rebuild)}: changes the plant, accepted only while paused '
                    '(call ~/pause); the rig then restarts from its initial state'
                )
            self._rig = new_rig
            self.speed.forget()
        old = self._settings
        self._settings = settings
        if settings.max_command_rate != old.max_command_rate:
            for gate in self.gates:
                gate.limiter = RateLimiter(settings.max_command_rate)
        rate = self._rig.config.accelerometer.rate
        factor = self._pacing_factor(settings)
        if rate != self._pacer.rate or factor != self._pacer.real_time_factor:
            stamp = self._pacer.stamp_ns(self.stamp_index)
            self._pacer = SampleClock(rate=rate, real_time_factor=factor)
            self._pacer.anchor(index=self.stamp_index, monotonic_ns=0, stamp_ns=stamp)
            if not self._paused:
                self._anchor()
            self.apply_scheduling()
        return True, ''

    def _refused_end(self, lockstep: LockstepSettings | None) -> str:
        """Why a new lockstep.duration cannot apply ('' when it can): the run has passed it."""
        old = self._settings.lockstep
        if lockstep is None or old is None or lockstep.end_samples == old.end_samples:
            return ''
        now_s = self.stamp_index / self._pacer.rate
        if self.finished:
            return f'lockstep.duration: the run has ended (at t = {now_s:.6f} s)'
        if lockstep.end_samples and lockstep.end_samples < self.stamp_index:
            end_s = lockstep.end_samples / self._pacer.rate
            return f'lockstep.duration ({end_s:g} s) is before the rig time t = {now_s:.6f} s'
        return ''

    # -- health -------------------------------------------------------------------------------

    @property
    def fault(self) -> str | None:
        """What holds the rig in FAULT, or None.

        The rope's divergence, an error that stopped the stepping, or a latched limit switch
        (the drive's fault: `RigSimulation.fault` is the rope model's only).
        """
        if self._rig.fault is not None:
            return self._rig.fault
        if self.error is not None:
            return self.error
        switch = self._limit_switch()
        return None if switch is None else f'{switch}: drive stopped until ~/reset'

    def _limit_switch(self) -> str | None:
        """'upper limit switch' or 'lower limit switch' while one is latched, else None."""
        state = self._rig.drive_state
        if not state.is_fault:
            return None
        return f'{"upper" if state is DriveState.FAULT_LIMIT_UPPER else "lower"} limit switch'

    def health(self) -> tuple[Health, str]:
        """Level and message of the simulator's state (faults, lockstep stall, falling behind).

        Falling behind real time is judged here too: call it once per diagnostics period.
        """
        rig = self._rig
        behind = self._falling_behind()
        if self.error is not None:
            return 'error', f'stepping stopped: {self.error}'
        if rig.fault is not None:
            return 'error', 'FAULT: rope model diverged, call ~/reset'
        state = rig.drive_state
        switch = self._limit_switch()
        if switch is not None:
            return 'error', f'FAULT: {switch}, call ~/reset'
        if self._stalled:
            waited_s = (self._clock.monotonic_ns() - self._waiting_since_ns) / NS_PER_S
            return 'error', (
                f'lockstep: waiting for {", ".join(self._stalled)} (no answer for '
                f'{waited_s:.3g} s)'
            )
        if behind is not None:
            return 'error', behind
        if self.finished:
            end_s = self.stamp_index / self._pacer.rate
            return 'ok', f'finished: lockstep.duration reached at t = {end_s:.6f} s'
        running = 'paused' if self._paused else 'running'
        if state is DriveState.STOPPING_NO_REFERENCE:
            return 'warn', f'{running}: no speed command, drive stopping'
        return 'ok', running

    def _falling_behind(self) -> str | None:
        """A text when paced samples leave later and later than their deadlines, else None."""
        pacer = self._pacer
        now_ns = self._clock.monotonic_ns()
        index = self.stamp_index
        if not pacer.paced or self._paused or self._rig.fault is not None:
            self._health_mark = None
            return None
        lag_ns = now_ns - pacer.deadline_ns(index + 1)  # > 0: the next sample is overdue
        cpu_ns = self._clock.process_time_ns()
        mark, self._health_mark = self._health_mark, (now_ns, index, lag_ns, cpu_ns)
        if mark is None or lag_ns < BEHIND_LAG_NS or lag_ns <= mark[2]:
            return None
        wall_s = max((now_ns - mark[0]) / NS_PER_S, 1e-9)
        achieved = (index - mark[1]) / pacer.rate / wall_s
        cpu_s = (cpu_ns - mark[3]) / NS_PER_S
        text = (
            f'falling behind real time: {achieved:.3g} x real time achieved of '
            f'{pacer.real_time_factor:g}, {lag_ns / NS_PER_S:.3g} s behind and growing; '
        )
        if cpu_s < STARVED_CPU_SHARE * wall_s:  # the stepping thread alone would use more
            text += (
                f'the process used {cpu_s:.3g} s of CPU time in {wall_s:.3g} s: it was stopped '
                '(SIGSTOP, a suspended machine) or starved by other processes, not slowed by '
                'the model'
            )
        else:
            text += (
                f'lower model.modes (now {self._rig.config.rig.model.modes}) or real_time_factor'
            )
        if now_ns - self._behind_warning_ns >= WARNING_INTERVAL_NS:
            self._behind_warning_ns = now_ns
            self._logger.error(text)
        return text


class _Block:
    """Samples just advanced, as _advance reads them: a step_block, or one step_sample."""

    __slots__ = ('_block', '_joints', '_sample', 'done', 'fault', 'measured')

    def __init__(
        self,
        block: RigBlock | None,
        sample: RigSample | None,
        fault: str | None,
    ) -> None:
        self._block, self._sample, self.fault = block, sample, fault
        self._joints: tuple[list[float], list[float], list[float]] | None = None
        self.measured: list[Sequence[float]]
        if block is not None:
            self.done = block.done
            self.measured = block.measured.tolist()
        else:
            self.done = 0 if sample is None else 1
            self.measured = [] if sample is None else [sample.measured]

    @classmethod
    def step(
        cls, rig: RigSimulation, size: int, setpoint: float, command: float, age: float
    ) -> _Block:
        """Advance `size` samples (>= 1) of `rig` with the commands held."""
        if size > 1:
            block = rig.step_block(
                size, motor_setpoint=setpoint, exciter_command=command, command_age=age
            )
            return cls(block, None, block.fault)
        try:
            sample = rig.step_sample(
                motor_setpoint=setpoint, exciter_command=command, command_age=age
            )
        except ModelDivergenceError as error:
            return cls(None, None, str(error))
        return cls(None, sample, None)

    def first_fault(self) -> int:
        """The offset of the first sample with a latched limit switch (0 if none is)."""
        if self._block is not None:
            for offset, code in enumerate(self._block.drive_state.tolist()):
                if DRIVE_STATES[code].is_fault:
                    return offset
        return 0

    def joints(self) -> tuple[list[float], list[float], list[float]]:
        """Sheave angles (rad), speeds (rad/s), torques (N m) of the samples."""
        if self._joints is None:
            block, sample = self._block, self._sample
            if block is not None:
                self._joints = (
                    block.sheave_angle.tolist(),
                    block.sheave_speed.tolist(),
                    block.sheave_torque.tolist(),
                )
            elif sample is not None:
                self._joints = [sample.sheave_angle], [sample.sheave_speed], [sample.sheave_torque]
            else:
                self._joints = [], [], []
        return self._joints


def other_threads_scheduled(policy: int, priority: int) -> str:
    """Set every thread of this process but the calling one to `policy` at `priority` (Linux).

    Returns '' on success, else why not (the first refusal). Threads created later inherit
    their creator's scheduling (pthread's default), so the middleware's later threads follow.
    """
    own = threading.get_native_id()
    try:
        threads = [int(name) for name in os.listdir('/proc/self/task')]
    except OSError as error:
        return f'threads not listed: {error.strerror}'
    for thread in threads:
        if thread == own:
            continue
        try:
            os.sched_setscheduler(thread, policy, os.sched_param(priority))
        except ProcessLookupError:
            continue  # the thread ended meanwhile
        except OSError as error:
            return f'refused: {error.strerror}'
    return ''


def _joint_at_rest(rig: RigSimulation) -> tuple[float, float, float]:
    """Sheave angle, speed and torque with the car at rest at the initial length."""
    config = rig.config
    params = config.rig
    length = config.start_length
    radius = config.drive.sheave_radius
    angle = (length - params.travel.min_length) / radius
    torque = (params.car.mass + params.rope.linear_density * length) * params.gravity * radius
    return angle, 0.0, torque
