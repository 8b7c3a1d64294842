"""Lockstep (no ROS): the start handshake, the periods and their answers, the timeout, the end.

The simulator in lockstep advances one period, publishes its outputs with the joint state last
and waits until every topic of lockstep.topics has answered that joint state
(msg_docs/rig_simulator.md, Lockstep). `LockstepRun` keeps that state machine; it drives the
engine (`LockstepHost`, which `RigEngine` is) on the engine's stepping thread, one call of
`run_once` per pass of the engine's loop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal, Protocol

from hoist_rig_sim.rig.command_gate import CommandGate
from hoist_rig_sim.rig.interfaces import Logger
from hoist_rig_sim.rig.pacing import NS_PER_S, SampleClock
from hoist_rig_sim.rig.settings import EngineSettings, LockstepSettings

__all__ = ['LockstepHost', 'LockstepRun']

IDLE_POLL_NS = 10_000_000  # before the participants have matched: looked for this often
LOCKSTEP_POLL_NS = 50_000  # the answers are looked for this often ...
LOCKSTEP_FAST_WAIT_NS = 5_000_000  # ... during the first 5 ms of a wait, then
LOCKSTEP_SLOW_POLL_NS = 500_000  # this often
LOCKSTEP_WAIT_NS = 2_000_000  # with a wait set: longest wait before requests are served
# The start: the t = 0 joint state is re-sent this often until every lockstep topic has answered
# it (an answer published before its publisher matched the simulator's reader is lost), ...
LOCKSTEP_PROBE_NS = 100_000_000
# ... then period 0 starts once no answer has come for this long: the answers to the t = 0
# joint states still under way are taken, so none is taken for an answer to a later period.
LOCKSTEP_SETTLE_NS = 500_000_000

StartPhase = Literal['matching', 'probing', 'settling', 'running']


class LockstepHost(Protocol):
    """What lockstep needs of the engine that steps the rig (all on the stepping thread)."""

    stamp_index: int

    @property
    def settings(self) -> EngineSettings:
        """The live settings."""
        ...

    @property
    def pacer(self) -> SampleClock:
        """Stamps of the samples."""
        ...

    @property
    def gates(self) -> tuple[CommandGate, CommandGate]:
        """The command topics' gates (their `answers` counts)."""
        ...

    def monotonic_ns(self) -> int:
        """Steady time (ns)."""
        ...

    def idle(self, duration_ns: int) -> None:
        """Sleep up to duration_ns; a request or stop ends it early."""
        ...

    def poll_commands(self, *, lockstep_answers: bool = True) -> None:
        """Take every queued command; lockstep topics not taken when lockstep_answers is False."""
        ...

    def advance(self, count: int, *, paced: bool) -> int:
        """Advance and publish up to count samples; the number done (fewer: a fault)."""
        ...

    def publish_joint_now(self) -> None:
        """The joint state (and /clock) of the current sample; a repeat is not recorded."""
        ...

    def publish_rope_state(self) -> None:
        """The rope state of the current sample."""
        ...

    def stop_on_error(self, text: str) -> None:
        """Stop stepping for good with `text` as the error (exit code 1)."""
        ...


class LockstepRun:
    """Lockstep's state on the stepping thread; see the module docstring."""

    def __init__(
        self,
        host: LockstepHost,
        logger: Logger,
        *,
        ready: Callable[[], bool] = lambda: True,
        wait_for_answers: Callable[[int], None] | None = None,
        on_finish: Callable[[], None] = lambda: None,
    ) -> None:
        """Lockstep of `host`'s rig.

        Args:
            host: the engine.
            logger: warnings and errors.
            ready: True once every participant is matched (start handshake).
            wait_for_answers: block until a message is queued on a lockstep topic or the
                timeout (ns) passes (a middleware wait set); None: poll with short sleeps.
            on_finish: called once the run reached lockstep.duration and stepping stopped,
                after its last outputs.
        """
        self._host = host
        self._logger = logger
        self._ready = ready
        self._wait_hook = wait_for_answers
        self.on_finish = on_finish
        self.periods = 0
        self.extra_messages = 0
        self.timeouts = 0
        self.probes = 0  # t = 0 joint states published before period 0
        self.finished = False  # lockstep.duration reached: stepping has stopped for good
        self.stalled: tuple[str, ...] = ()  # the topics whose answer is overdue
        self.waiting_since_ns = 0
        self._phase: StartPhase = 'matching'
        self._probe_ns = 0
        self._last_answer_ns = 0
        self._period_end: int | None = None  # the end index of a period whose answers are in

    def run_once(self, lockstep: LockstepSettings) -> None:
        """One pass: the start handshake, or wait for the answers, or advance a period."""
        if self._phase != 'running':
            self._start(lockstep)
            return
        host = self._host
        if self._period_end is None:
            host.poll_commands()
            gates = self._gates(lockstep)
            missing = tuple(gate.topic for gate in gates if gate.answers == 0)
            if missing:
                self._wait(lockstep, missing)
                return
            self.stalled = ()
            self._count_extra(gates)
            self._period_end = host.stamp_index + lockstep.period_samples
            if lockstep.end_samples:  # the last period ends at lockstep.duration
                self._period_end = min(self._period_end, max(lockstep.end_samples, 1))
        remaining = self._period_end - host.stamp_index
        if remaining > 0 and host.advance(remaining, paced=False) < remaining:
            return  # FAULT: the period is finished after ~/reset
        self._period_end = None
        self.periods += 1
        host.publish_joint_now()  # last: the participants answer it
        self.waiting_since_ns = host.monotonic_ns()
        if lockstep.end_samples and host.stamp_index >= lockstep.end_samples:
            self._finish()

    def _gates(self, lockstep: LockstepSettings) -> list[CommandGate]:
        return [gate for gate in self._host.gates if gate.topic in lockstep.topics]

    def _count_extra(self, gates: Sequence[CommandGate]) -> None:
        for gate in gates:
            if gate.answers > 1:
                extra = gate.answers - 1
                self.extra_messages += extra
                self._logger.warning(
                    f'lockstep: {extra} message(s) more than one answer on {gate.topic} '
                    'in one period: the latest is applied (a participant publishes one '
                    'message per joint state)'
                )
            gate.answers = 0

    def _start(self, lockstep: LockstepSettings) -> None:
        """Before period 0: match, then the t = 0 joint state until each topic has answered.

        A participant that answers the joint state at once may publish before its publisher
        has matched the simulator's reader, and that answer is lost: so the t = 0 joint state
        is re-sent (published, never recorded twice) every LOCKSTEP_PROBE_NS until every
        lockstep topic has answered one taken after the first was sent. Then the answers to
        the copies still under way are taken until none has come for LOCKSTEP_SETTLE_NS, and
        period 0 starts with the latest answer of each topic (a participant answers the same
        joint state with the same value). No sample is advanced before.
        """
        host = self._host
        now_ns = host.monotonic_ns()
        gates = self._gates(lockstep)
        if self._phase == 'matching':
            self._match(gates, now_ns)
            return
        host.poll_commands()
        if any(gate.answers for gate in gates) and self._phase == 'settling':
            self._last_answer_ns = now_ns
        if self._phase == 'probing':
            missing = tuple(gate.topic for gate in gates if gate.answers == 0)
            if missing:
                if now_ns - self._probe_ns >= LOCKSTEP_PROBE_NS:
                    self._send_probe(now_ns)
                self._wait(lockstep, missing, republish=False)
                return
            self.stalled = ()
            self._phase = 'settling'
            self._last_answer_ns = now_ns
        for gate in gates:
            gate.answers = 0
        if now_ns - max(self._last_answer_ns, self._probe_ns) < LOCKSTEP_SETTLE_NS:
            if self._wait_hook is not None:
                self._wait_hook(LOCKSTEP_WAIT_NS)  # wakes on an answer
            else:
                host.idle(LOCKSTEP_SLOW_POLL_NS)
            return
        for gate in gates:
            gate.answers = 1  # the answer to t = 0: period 0 starts at the next pass
        self._phase = 'running'
        self._logger.info(
            f'lockstep: every participant answered t = 0 ({self.probes} t = 0 joint '
            'state(s) published); running'
        )

    def _match(self, gates: Sequence[CommandGate], now_ns: int) -> None:
        """Wait until every participant has matched; then the first t = 0 joint state."""
        host = self._host
        if not self._ready():
            host.poll_commands(lockstep_answers=False)
            host.idle(IDLE_POLL_NS)
            return
        host.poll_commands()  # what came before the t = 0 joint state answers nothing
        for gate in gates:
            if gate.answers:
                self._logger.warning(
                    f'lockstep: {gate.answers} message(s) on {gate.topic} before the t = 0 '
                    'joint state: not answers (a participant answers joint states only)'
                )
                gate.answers = 0
        self._phase = 'probing'
        self._send_probe(now_ns)
        self.waiting_since_ns = now_ns

    def _send_probe(self, now_ns: int) -> None:
        self.probes += 1
        self._probe_ns = now_ns
        self._host.publish_joint_now()

    def _finish(self) -> None:
        """lockstep.duration reached: the last rope state, then stepping stops for good."""
        host = self._host
        rope_every = host.settings.rope_state_every
        if host.stamp_index % rope_every:  # the end is not on the rope state's own grid
            host.publish_rope_state()
        self.finished = True
        stamp_s = host.pacer.stamp_ns(host.stamp_index) / NS_PER_S
        self._logger.info(
            f'lockstep.duration reached: stopped stepping at t = {stamp_s:.6f} s '
            f'({self.periods} periods)'
        )
        self.on_finish()

    def _wait(
        self, lockstep: LockstepSettings, missing: tuple[str, ...], *, republish: bool = True
    ) -> None:
        host = self._host
        now_ns = host.monotonic_ns()
        waited_s = (now_ns - self.waiting_since_ns) / NS_PER_S
        if waited_s < lockstep.timeout_s:
            # short polls while an answer is due soon, then longer ones (a spare core for the
            # participants on a small machine)
            if self._wait_hook is not None:
                self._wait_hook(LOCKSTEP_WAIT_NS)  # wakes on the answer
                return
            fast = now_ns - self.waiting_since_ns < LOCKSTEP_FAST_WAIT_NS
            host.idle(LOCKSTEP_POLL_NS if fast else LOCKSTEP_SLOW_POLL_NS)
            return
        self.stalled = missing
        self.timeouts += 1
        stamp_s = host.pacer.stamp_ns(host.stamp_index) / NS_PER_S
        text = (
            f'lockstep: no answer on {", ".join(missing)} to the joint state of t = {stamp_s:.6f} '
            f's for {waited_s:.3g} s (lockstep.timeout {lockstep.timeout_s:g} s)'
        )
        if lockstep.on_timeout == 'stop':
            host.stop_on_error(f'{text}; stopped (lockstep.on_timeout stop)')
            return
        self._logger.error(f'{text}; republishing it and waiting (lockstep.on_timeout wait)')
        if republish:
            host.publish_joint_now()
        self.waiting_since_ns = now_ns
