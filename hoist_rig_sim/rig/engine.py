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

from collections.abc import Callable
from concurrent.futures import Future
import math
import threading

from hoist_rig_sim.realtime import (
    name_os_thread,
    other_threads_scheduled,
)
from hoist_rig_sim.rig.command_gate import WARNING_INTERVAL_NS, CommandGate
from hoist_rig_sim.rig.engine_requests import EngineRequests, EngineState, pacing_factor
from hoist_rig_sim.rig.health import (
    BehindDetector,
    EngineCondition,
    Progress,
    fault_text,
    judge_health,
)
from hoist_rig_sim.rig.interfaces import (
    EngineClock,
    Health,
    Logger,
    Outputs,
    SystemClock,
    Take,
)
from hoist_rig_sim.rig.lockstep import LockstepRun
from hoist_rig_sim.rig.pacing import NS_PER_S, LagStatistics, SampleClock
from hoist_rig_sim.rig.publishing import SamplePublisher
from hoist_rig_sim.rig.requests import REQUEST_TIMEOUT_S, Action, RequestQueue
from hoist_rig_sim.rig.samples import SamplesDone
from hoist_rig_sim.rig.scheduling import SteppingScheduling
from hoist_rig_sim.rig.settings import (
    ENGINE_SCHEMAS,
    FAULT_CODES,
    LOCKSTEP_SCHEMAS,
    MAX_BLOCK,
    EngineSettings,
    LockstepSettings,
    thread_priorities,
)
from hoist_rig_sim.rig.simulation import RigSimulation

# The engine's neighbours are named here too: the node builds an engine from these.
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

IDLE_POLL_NS = 10_000_000  # paused or in FAULT: commands are still taken this often
AFAP_BLOCK = 8  # as fast as possible: samples advanced between two command polls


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
        rate = rig.config.accelerometer.rate
        pacer = SampleClock(rate=rate, real_time_factor=pacing_factor(settings))
        self._state = EngineState(rig, settings, pacer, paused)
        self.actions = EngineRequests(self)  # ~/reset, ~/pause, ...: run them by `request`
        self._clock = clock
        self._publisher = SamplePublisher(outputs)
        self.speed = speed
        self.exciter = exciter
        self._logger = logger
        self._scheduling = SteppingScheduling(thread_priority, other_threads_priority, logger)
        self._on_stop = on_stop
        self._wake = threading.Event()
        self._requests = RequestQueue(self._wake)
        self._stopping = threading.Event()
        self._running = False
        self.stats_lock = threading.Lock()
        self.lag = LagStatistics()
        self.error: str | None = None  # why stepping stopped, if it did
        self.exit_code = 0
        self._behind = BehindDetector()
        self._behind_warning_ns = -WARNING_INTERVAL_NS
        self.lockstep = LockstepRun(
            self,
            logger,
            ready=lockstep_ready,
            wait_for_answers=wait_for_answers,
            on_finish=on_finish,
        )

    # -- state (read by the node's diagnostics; plain reads of values the thread replaces) ----

    @property
    def state(self) -> EngineState:
        """What the stepping thread owns (rig, settings, pacer, paused, stamp_index)."""
        return self._state

    @property
    def rig(self) -> RigSimulation:
        """The rig (owned by the stepping thread)."""
        return self._state.rig

    @property
    def settings(self) -> EngineSettings:
        """The live settings."""
        return self._state.settings

    @property
    def pacer(self) -> SampleClock:
        """Deadlines and stamps of the samples."""
        return self._state.pacer

    @property
    def paused(self) -> bool:
        """True while paused."""
        return self._state.paused

    @property
    def stamp_index(self) -> int:
        """Samples since the start, across resets: the count the stamps follow."""
        return self._state.stamp_index

    @stamp_index.setter
    def stamp_index(self, index: int) -> None:
        self._state.stamp_index = index

    @property
    def gates(self) -> tuple[CommandGate, CommandGate]:
        """The speed and exciter gates."""
        return self.speed, self.exciter

    @property
    def finished(self) -> bool:
        """Lockstep: lockstep.duration reached, stepping has stopped for good."""
        return self.lockstep.finished

    # -- the stepping thread ------------------------------------------------------------------

    def run(self) -> None:
        """The stepping thread's body: until `stop`, or an error (re-raised after logging)."""
        self._running = True
        name_os_thread('rig_stepping')
        try:
            self.apply_scheduling()
            self.anchor()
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
            self._requests.fail('the simulator is shutting down')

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
        self._requests.serve()
        if self._stopping.is_set():
            return
        state = self._state  # read once a pass: this runs at every wake-up
        if state.paused or state.rig.fault is not None or self.finished:
            self.poll_commands()  # still counted and held while idle
            self._clock.sleep(IDLE_POLL_NS, self._wake)
            return
        lockstep = state.settings.lockstep
        if lockstep is not None:
            self.lockstep.run_once(lockstep)
            return
        if not state.pacer.paced:
            self.poll_commands()
            self.advance(AFAP_BLOCK, paced=False)
            return
        batch = self._batch()
        now_ns = self._clock.monotonic_ns()
        due = self._due(now_ns, batch)
        if not due:
            wakeup_ns = state.pacer.deadline_ns(state.stamp_index + batch)
            self._clock.sleep(wakeup_ns - now_ns, self._wake)
            if self._requests or self._stopping.is_set():
                return  # a request woke it: served first, at the next pass
            due = self._due(self._clock.monotonic_ns(), batch)
            if not due:
                return
        self.poll_commands()  # the inputs of these samples
        self.advance(due, paced=True)

    def _batch(self) -> int:
        return max(1, min(self._state.settings.samples_per_wakeup, MAX_BLOCK))

    def _due(self, now_ns: int, batch: int) -> int:
        """Samples to compute now: 0 until `batch` are due, then all due ones (to MAX_BLOCK)."""
        pacer, index = self._state.pacer, self._state.stamp_index
        count = batch
        if pacer.deadline_ns(index + count) > now_ns:
            return 0
        while count < MAX_BLOCK and pacer.deadline_ns(index + count + 1) <= now_ns:
            count += 1
        return count

    def apply_scheduling(self) -> None:
        """Stepping thread: SCHED_FIFO while paced if thread_priority asks for it, else normal.

        See hoist_rig_sim.rig.scheduling; `scheduling` tells what applies.
        """
        self._scheduling.apply(paced=self.pacer.paced)

    @property
    def scheduling(self) -> str:
        """The stepping thread's scheduling now, as the diagnostics show it."""
        return self._scheduling.description

    def anchor(self) -> None:
        """Sample `stamp_index` is now: the next ones follow from here (start, resume, reset)."""
        index = self.stamp_index
        stamp = self.pacer.stamp_ns(index) if self.settings.sim_time else self._clock.system_ns()
        self.pacer.anchor(index=index, monotonic_ns=self._clock.monotonic_ns(), stamp_ns=stamp)

    # -- advancing and publishing ------------------------------------------------------------

    def _command_age(self, now_ns: int) -> float:
        """Age (s) of the held speed command: steady clock, or simulated time in lockstep."""
        speed = self.speed
        if self.settings.lockstep is not None:
            taken = speed.received_index
            if taken is None:
                return math.inf
            return (self.stamp_index - taken) / self.pacer.rate
        received = speed.received_ns
        # max(): a command may arrive between reading the clock and reading received_ns.
        return math.inf if received is None else max(0, now_ns - received) / NS_PER_S

    def advance(self, count: int, *, paced: bool) -> int:
        """Advance up to `count` samples with the held commands; the number done.

        Several samples are computed in blocks (`RigSimulation.step_block`, one compiled call
        each) that end at every rope-state sample, so that its rope snapshot is that sample's;
        a single sample (paced) by `step_sample`, which costs less than a block of one. Fewer
        than `count` only when the rig faulted (logged; nothing more is published).
        """
        settings, rig, pacer = self.settings, self.rig, self.pacer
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
            block = SamplesDone.step(rig, size, motor_setpoint, exciter_command, age)
            self._publisher.samples(
                block,
                first,
                pacer,
                (motor_setpoint, exciter_command, age),
                clock_every=clock_every,
                joint_every=joint_every,
            )
            self.stamp_index += block.done
            done += block.done
            faulted = self._publisher.note_fault(rig, block, first, self.stamp_index, pacer)
            if faulted or (block.done and self.stamp_index % rope_every == 0):
                self.publish_rope_state()  # a fault at once (again at a stamp, if none done)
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

    def publish_rope_state(self) -> None:
        """The rope state of the current sample, if anyone receives it."""
        self._publisher.rope_state(self.rig, self.pacer.stamp_ns(self.stamp_index))

    def publish_clock(self, stamp_ns: int) -> None:
        """/clock at `stamp_ns` (recorded), on simulated time only."""
        if self.settings.sim_time:
            self._publisher.clock(stamp_ns)

    def clear_fault(self) -> None:
        """Forget the fault latched in the published rope state (a reset)."""
        self._publisher.clear_fault()

    def publish_joint_now(self) -> None:
        """The sheave as it is now, stamped with the current sample count (lockstep).

        A stamp published before is published again but not recorded again.
        """
        self._publisher.joint_now(self.rig, self.pacer.stamp_ns(self.stamp_index))

    # -- what lockstep uses (LockstepHost) --------------------------------------------------

    def monotonic_ns(self) -> int:
        """Steady time (ns) of the engine's clock."""
        return self._clock.monotonic_ns()

    def idle(self, duration_ns: int) -> None:
        """Sleep up to duration_ns; a request or stop ends it early."""
        self._clock.sleep(duration_ns, self._wake)

    def stop_on_error(self, text: str) -> None:
        """Stop stepping for good with `text` as the error (exit code 1, on_stop called)."""
        self.error = text
        self.exit_code = 1
        self._logger.error(text)
        self._stopping.set()
        self._on_stop()

    # -- commands -----------------------------------------------------------------------------

    def poll_commands(self, *, lockstep_answers: bool = True) -> None:
        """Take every queued command of both topics (stepping thread, at a sample boundary).

        Before the lockstep start handshake, lockstep topics are not taken (lockstep_answers
        False): participants answer only the t = 0 joint state.
        """
        lockstep, rig, index = self.settings.lockstep, self.rig, self.stamp_index
        sim_s = index * self.pacer.period_ns / NS_PER_S
        for gate, validate in (
            (self.speed, rig.validate_motor_setpoint),
            (self.exciter, rig.validate_exciter_command),
        ):
            answering = lockstep is not None and gate.topic in lockstep.topics
            if answering and not lockstep_answers:
                continue
            clock = self._clock.monotonic_ns
            for warning in gate.take_queued(
                validate, clock, sim_s=sim_s, index=index, answering=answering
            ):
                self._logger.warning(warning)

    # -- requests: run by the stepping thread between two samples -----------------------------

    def submit(self, action: Action) -> Future:
        """Queue `action` for the stepping thread; its (success, message) comes in the future."""
        return self._requests.submit(action)

    def request(self, action: Action, timeout_s: float = REQUEST_TIMEOUT_S) -> tuple[bool, str]:
        """Run `action` on the stepping thread at the next sample boundary; wait for it."""
        if not self._running:
            return False, f'the stepping thread is not running ({self.error})'
        return self._requests.wait(self._requests.submit(action), timeout_s)

    # -- health -------------------------------------------------------------------------------

    @property
    def fault(self) -> str | None:
        """What holds the rig in FAULT, or None (see health.fault_text)."""
        return fault_text(self.rig.fault, self.error, self.rig.drive_state)

    def health(self) -> tuple[Health, str]:
        """Level and message of the simulator's state (faults, lockstep stall, falling behind).

        Falling behind real time is judged here too: call it once per diagnostics period.
        """
        lockstep = self.lockstep
        waited_ns = self._clock.monotonic_ns() - lockstep.waiting_since_ns
        return judge_health(
            EngineCondition(
                error=self.error,
                rope_fault=self.rig.fault,
                drive_state=self.rig.drive_state,
                stalled=lockstep.stalled,
                stalled_for_s=waited_ns / NS_PER_S,
                behind=self._falling_behind(),
                finished_at_s=self.stamp_index / self.pacer.rate if self.finished else None,
                paused=self.paused,
            )
        )

    def _falling_behind(self) -> str | None:
        """A text when paced samples leave later and later than their deadlines, else None."""
        if not self.pacer.paced or self.paused or self.rig.fault is not None:
            self._behind.forget()
            return None
        now = Progress(
            monotonic_ns=self._clock.monotonic_ns(),
            index=self.stamp_index,
            cpu_ns=self._clock.process_time_ns(),
            modes=self.rig.config.rig.model.modes,
        )
        text = self._behind.check(self.pacer, now)
        if text is not None and now.monotonic_ns - self._behind_warning_ns >= WARNING_INTERVAL_NS:
            self._behind_warning_ns = now.monotonic_ns
            self._logger.error(text)
        return text
