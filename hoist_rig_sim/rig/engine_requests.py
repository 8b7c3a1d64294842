"""What the simulator's services and parameter changes do, run between two samples (no ROS).

`RigEngine.request` queues an action (rig/requests.py); the stepping thread runs it at its next
sample boundary. The actions here (reset, pause, resume, step, apply) change what the stepping
thread owns, `EngineState`, and use the engine only through `RequestHost`, its public stepping
operations. Each returns (success, message), the answer of the service or parameter change; a
refused request leaves the state as it was.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from hoist_rig_sim.rig.command_gate import CommandGate
from hoist_rig_sim.rig.pacing import NS_PER_S, RateLimiter, SampleClock
from hoist_rig_sim.rig.settings import EngineSettings, LockstepSettings
from hoist_rig_sim.rig.simulation import RigSimulation

__all__ = ['EngineRequests', 'EngineState', 'RequestHost', 'pacing_factor']


@dataclass(slots=True)
class EngineState:
    """What the stepping thread owns; only it, and the requests it runs, change it.

    Attributes:
        rig: the rig being stepped.
        settings: the live settings.
        pacer: deadlines and stamps of the samples.
        paused: True while paused (~/pause).
        stamp_index: samples since the start, across resets: the count the stamps follow.
    """

    rig: RigSimulation
    settings: EngineSettings
    pacer: SampleClock
    paused: bool
    stamp_index: int = 0


def pacing_factor(settings: EngineSettings) -> float:
    """The pacer's real-time factor: 0 (not paced) in lockstep, else real_time_factor."""
    return 0.0 if settings.lockstep is not None else settings.real_time_factor


class RequestHost(Protocol):
    """What the requests use of the engine (all on the stepping thread)."""

    @property
    def state(self) -> EngineState:
        """The stepping thread's state."""
        ...

    @property
    def gates(self) -> tuple[CommandGate, CommandGate]:
        """The speed and exciter gates."""
        ...

    @property
    def finished(self) -> bool:
        """Lockstep: lockstep.duration reached."""
        ...

    def poll_commands(self) -> None:
        """Take every queued command."""
        ...

    def anchor(self) -> None:
        """The current sample is now: the next deadlines follow from here."""
        ...

    def advance(self, count: int, *, paced: bool) -> int:
        """Advance up to `count` samples; the number done."""
        ...

    def publish_clock(self, stamp_ns: int) -> None:
        """/clock at `stamp_ns`, on simulated time."""
        ...

    def clear_fault(self) -> None:
        """Forget the latched fault of the published rope state."""
        ...

    def apply_scheduling(self) -> None:
        """The stepping thread's OS scheduling for the pacing now in force."""
        ...


class EngineRequests:
    """The actions of ~/reset, ~/pause, ~/resume, ~/step and of parameter changes."""

    def __init__(self, host: RequestHost) -> None:
        """Actions on `host`'s state; run them on its stepping thread only."""
        self._host = host

    def reset(self) -> tuple[bool, str]:
        """The rig back to its initial state, faults cleared, commands forgotten.

        Restart interlock: the drive moves only on a speed command accepted after the reset.
        """
        host, state = self._host, self._host.state
        faulted = state.rig.fault is not None
        host.poll_commands()  # commands sent before the reset are taken now, then forgotten
        state.rig.reset()  # the deadlines and stamps go on: the clock does not restart
        host.gates[0].forget()
        host.clear_fault()
        if faulted and not state.paused and state.settings.lockstep is None:
            host.anchor()  # the time in FAULT is not caught up, as after a pause
        length = state.rig.config.start_length
        stamp_s = state.pacer.stamp_ns(state.stamp_index) / NS_PER_S
        return True, (
            f'reset: drive at rest at l = {length:g} m, faults cleared; the drive waits for a '
            f'new speed command (reset at stamp {stamp_s:.9f} s)'
        )

    def pause(self) -> tuple[bool, str]:
        """Stop stepping."""
        state = self._host.state
        if state.paused:
            return True, 'already paused'
        state.paused = True
        if state.settings.lockstep is None:
            self._host.publish_clock(state.pacer.stamp_ns(state.stamp_index))
        return True, f'paused at t = {state.rig.time:.6f} s'

    def resume(self) -> tuple[bool, str]:
        """Go on (refused in FAULT)."""
        state = self._host.state
        if state.rig.fault is not None:
            return False, f'the rig is in FAULT ({state.rig.fault}): call ~/reset first'
        if not state.paused:
            return True, 'already running'
        state.paused = False
        self._host.anchor()
        return True, f'running from t = {state.rig.time:.6f} s'

    def step(self) -> tuple[bool, str]:
        """One sample while paused (refused in lockstep)."""
        host, state = self._host, self._host.state
        if state.settings.lockstep is not None:
            return False, 'lockstep: the participants drive the steps; ~/step is not used'
        if not state.paused:
            return False, 'a single step needs the simulator paused: call ~/pause first'
        if state.rig.fault is not None:
            return False, f'the rig is in FAULT ({state.rig.fault}): call ~/reset first'
        host.anchor()
        host.poll_commands()
        if not host.advance(1, paced=False):
            return False, f'the rig faulted: {state.rig.fault}'
        host.publish_clock(state.pacer.stamp_ns(state.stamp_index))
        return True, f'stepped to t = {state.rig.time:.6f} s'

    def apply(
        self, settings: EngineSettings, new_rig: RigSimulation | None, rebuild: Sequence[str]
    ) -> tuple[bool, str]:
        """Install new settings and, while paused, a rebuilt rig (`rebuild` names why)."""
        state = self._host.state
        old = state.settings
        if settings.sim_time != old.sim_time or (settings.lockstep is None) != (
            old.lockstep is None
        ):
            return False, 'the time base (real time, simulated time, lockstep) is fixed at start'
        refused = self._refused_end(settings.lockstep)
        if refused:
            return False, refused
        if new_rig is not None:
            if not state.paused:
                return False, (
                    f'{", ".join(rebuild)}: changes the plant, accepted only while paused '
                    '(call ~/pause); the rig then restarts from its initial state'
                )
            state.rig = new_rig
            self._host.gates[0].forget()
        state.settings = settings
        if settings.max_command_rate != old.max_command_rate:
            for gate in self._host.gates:
                gate.limiter = RateLimiter(settings.max_command_rate)
        self._repace(settings)
        return True, ''

    def _repace(self, settings: EngineSettings) -> None:
        """A new pacer when the sample rate or the real-time factor changed; stamps go on."""
        host, state = self._host, self._host.state
        rate = state.rig.config.accelerometer.rate
        factor = pacing_factor(settings)
        if rate == state.pacer.rate and factor == state.pacer.real_time_factor:
            return
        stamp = state.pacer.stamp_ns(state.stamp_index)
        state.pacer = SampleClock(rate=rate, real_time_factor=factor)
        state.pacer.anchor(index=state.stamp_index, monotonic_ns=0, stamp_ns=stamp)
        if not state.paused:
            host.anchor()
        host.apply_scheduling()

    def _refused_end(self, lockstep: LockstepSettings | None) -> str:
        """Why a new lockstep.duration cannot apply ('' when it can): the run has passed it."""
        state = self._host.state
        old = state.settings.lockstep
        if lockstep is None or old is None or lockstep.end_samples == old.end_samples:
            return ''
        now_s = state.stamp_index / state.pacer.rate
        if self._host.finished:
            return f'lockstep.duration: the run has ended (at t = {now_s:.6f} s)'
        if lockstep.end_samples and lockstep.end_samples < state.stamp_index:
            end_s = lockstep.end_samples / state.pacer.rate
            return f'lockstep.duration ({end_s:g} s) is before the rig time t = {now_s:.6f} s'
        return ''
