"""The simulator's stepping engine without a ROS graph: a fake clock, fake takes and outputs.

Pacing, catch-up, the command gate, requests, faults, the restart interlock, falling behind
real time and lockstep, each checked against the rule it implements.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping
import math
import sys
import threading
from typing import Any

import pytest

from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.plant import DriveState
from hoist_rig_sim.realtime import REAL_TIME_SWITCH_INTERVAL_S
from hoist_rig_sim.rig import RigConfig, RigSample, RigSimulation, RopeSnapshot
from hoist_rig_sim.rig.engine import (
    AFAP_BLOCK,
    FAULT_CODES,
    CommandGate,
    EngineSettings,
    LockstepSettings,
    RigEngine,
)
from hoist_rig_sim.rig.pacing import NS_PER_S

SPEED, EXCITER = '/speed', '/exciter'
PERIOD_NS = 1_000_000  # 1 kHz
EPOCH_NS = 1_700_000_000 * NS_PER_S
QUIET = {'accelerometer.noise_density': 0.0, 'accelerometer.precision': 0.0}


class FakeClock:
    """Monotonic time that moves only when the engine sleeps or a test advances it."""

    def __init__(self) -> None:
        self.now_ns = 0
        self.stopped_ns = 0  # wall time that went by with the process stopped (no CPU time)
        self.sleeps: list[int] = []

    def monotonic_ns(self) -> int:
        return self.now_ns

    def system_ns(self) -> int:
        return EPOCH_NS + self.now_ns

    def process_time_ns(self) -> int:  # busy all the time, unless a test stops the process
        return self.now_ns - self.stopped_ns

    def sleep(self, duration_ns: int, wake: threading.Event) -> None:
        self.sleeps.append(duration_ns)
        self.now_ns += max(duration_ns, 0)


class Recorder:
    """Outputs that keep everything, in order: (kind, stamp_ns, values)."""

    def __init__(self, clock: FakeClock, cost_ns: int = 0) -> None:
        self.events: list[tuple[str, int, tuple[float, ...]]] = []
        self._clock = clock
        self._cost_ns = cost_ns  # wall time each IMU sample takes (a slow machine)
        self.rope_wanted = True  # a rope-state subscriber or a bag
        self.unrecorded: list[tuple[str, int]] = []  # published, not recorded: repeated stamps
        self.recorded_joints: list[tuple[str, int]] = []

    def imu(self, stamp_ns: int, measured: tuple[float, float, float]) -> None:
        self._clock.now_ns += self._cost_ns
        self.events.append(('imu', stamp_ns, measured))

    def joint_state(
        self,
        stamp_ns: int,
        position: float,
        velocity: float,
        effort: float,
        *,
        record: bool = True,
    ) -> None:
        self.events.append(('joint', stamp_ns, (position, velocity, effort)))
        (self.recorded_joints if record else self.unrecorded).append(('joint', stamp_ns))

    def rope_state(
        self, stamp_ns: int, sample: RigSample, rope: RopeSnapshot, fault: tuple[int, float]
    ) -> None:
        self.events.append(('rope', stamp_ns, (sample.length, rope.energy, *rope.q, *fault)))

    def rope_state_wanted(self) -> bool:
        return self.rope_wanted

    def clock(self, stamp_ns: int, *, record: bool = True) -> None:
        self.events.append(('clock', stamp_ns, ()))
        if not record:
            self.unrecorded.append(('clock', stamp_ns))

    def applied_inputs(
        self, stamp_ns: int, motor_setpoint: float, exciter_command: float, command_age: float
    ) -> None:
        self.events.append(('applied', stamp_ns, (motor_setpoint, exciter_command, command_age)))

    def of(self, kind: str) -> list[tuple[int, tuple[float, ...]]]:
        return [(stamp, values) for k, stamp, values in self.events if k == kind]


class Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, message: str) -> None:
        self.lines.append(('info', message))

    def warning(self, message: str) -> None:
        self.lines.append(('warning', message))

    def error(self, message: str) -> None:
        self.lines.append(('error', message))


class Queue:
    """A command topic's reader queue: what the take callable returns, in order."""

    def __init__(self) -> None:
        self.items: deque[float] = deque()
        self.takes = 0

    def take(self) -> tuple[float, Mapping[str, Any]] | None:
        self.takes += 1
        return (self.items.popleft(), {}) if self.items else None


def settings(real_time_factor: float = 1.0, **overrides: Any) -> EngineSettings:
    values: dict[str, Any] = {
        'real_time_factor': real_time_factor,
        'sim_time': real_time_factor != 1.0,
        'joint_states_every': 10,
        'rope_state_every': 20,
        'clock_every': 1,
        'max_command_rate': 10_000.0,
    }
    values.update(overrides)
    return EngineSettings(**values)


class Bench:
    """An engine with its fakes."""

    def __init__(
        self,
        engine_settings: EngineSettings,
        flat: Mapping[str, object] | None = None,
        *,
        paused: bool = False,
        cost_ns: int = 0,
        ready: Callable[[], bool] = lambda: True,
    ) -> None:
        self.clock = FakeClock()
        self.outputs = Recorder(self.clock, cost_ns)
        self.logger = Logger()
        self.speed, self.exciter = Queue(), Queue()
        self.stopped = 0
        self.rig = RigSimulation(RigConfig.from_flat(dict(flat or QUIET)))
        self.engine = RigEngine(
            self.rig,
            engine_settings,
            clock=self.clock,
            outputs=self.outputs,
            speed=CommandGate(SPEED, engine_settings.max_command_rate, self.speed.take),
            exciter=CommandGate(EXCITER, engine_settings.max_command_rate, self.exciter.take),
            logger=self.logger,
            paused=paused,
            lockstep_ready=ready,
            on_stop=self._on_stop,
        )
        self.engine.anchor()  # what run() does first on the stepping thread

    def _on_stop(self) -> None:
        self.stopped += 1

    def run_until(self, condition: Callable[[], bool], limit: int = 100_000) -> None:
        for _ in range(limit):
            if condition():
                return
            self.engine.run_once()
        raise AssertionError('the condition never came')

    def call(self, action: Callable[[], tuple[bool, str]]) -> tuple[bool, str]:
        future = self.engine.submit(action)
        self.engine.run_once()
        return future.result(timeout=0)

    def imu_stamps(self) -> list[int]:
        return [stamp for stamp, _ in self.outputs.of('imu')]


# -- pacing -------------------------------------------------------------------------------------


def test_real_time_samples_leave_at_their_absolute_deadlines_stamped_exactly_one_period() -> None:
    bench = Bench(settings())
    bench.run_until(lambda: bench.engine.stamp_index == 200)
    stamps = bench.imu_stamps()
    assert stamps == [EPOCH_NS + k * PERIOD_NS for k in range(1, 201)]
    # the thread slept until each deadline: sample k left at monotonic k ms, never early
    assert bench.clock.now_ns == 200 * PERIOD_NS
    assert bench.engine.lag.total_late == 0 and bench.engine.lag.total_max_ns == 0
    # joint states every 10th sample, rope state every 20th, no /clock in real time
    assert [s for s, _ in bench.outputs.of('joint')] == stamps[9::10]
    assert [s for s, _ in bench.outputs.of('rope')] == stamps[19::20]
    assert not bench.outputs.of('clock')


def test_with_two_samples_per_wakeup_the_thread_wakes_every_other_deadline() -> None:
    bench = Bench(settings(samples_per_wakeup=2))
    bench.run_until(lambda: bench.engine.stamp_index == 100)
    assert bench.imu_stamps() == [EPOCH_NS + k * PERIOD_NS for k in range(1, 101)]
    assert len(bench.clock.sleeps) == 50  # one wake-up per two samples
    assert bench.clock.now_ns == 100 * PERIOD_NS  # at the deadline of the pair's second sample
    assert bench.engine.lag.total_late == 0  # a pair that leaves on time is not late


def test_a_late_thread_catches_up_every_due_sample_at_once_and_counts_them_late() -> None:
    bench = Bench(settings())
    bench.run_until(lambda: bench.engine.stamp_index == 10)
    bench.clock.now_ns += 30 * PERIOD_NS + 400_000  # the thread was held off for 30.4 ms
    bench.engine.run_once()
    assert bench.engine.stamp_index == 40  # samples 11..40 were due: all computed now
    assert bench.imu_stamps() == [EPOCH_NS + k * PERIOD_NS for k in range(1, 41)]
    assert bench.engine.lag.total_late == 29  # more than a period late: 11..39
    bench.run_until(lambda: bench.engine.stamp_index == 50)
    assert bench.clock.now_ns == 50 * PERIOD_NS  # deadlines are absolute: back on time


def test_simulated_time_with_a_factor_paces_wall_time_and_publishes_clock_first() -> None:
    bench = Bench(settings(real_time_factor=2.0))
    bench.run_until(lambda: bench.engine.stamp_index == 100)
    assert bench.imu_stamps() == [k * PERIOD_NS for k in range(1, 101)]
    assert bench.clock.now_ns == 50 * PERIOD_NS  # twice as fast as the wall clock
    kinds = [kind for kind, _, _ in bench.outputs.events]
    assert kinds[:3] == ['clock', 'imu', 'applied']
    assert [s for s, _ in bench.outputs.of('clock')] == bench.imu_stamps()


@pytest.mark.parametrize('real_time_factor', [1.0, 0.0])
def test_a_paced_engine_lets_its_thread_have_the_gil_within_half_a_sample(
    real_time_factor: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sys, 'getswitchinterval', lambda: 0.005)  # CPython's default
    chosen: list[float] = []
    monkeypatch.setattr(sys, 'setswitchinterval', chosen.append)
    bench = Bench(settings(real_time_factor))
    bench.engine.apply_scheduling()
    # paced: 0.5 ms, not the 5 ms an executor thread could keep it waiting; AFAP: left alone
    assert chosen == ([REAL_TIME_SWITCH_INTERVAL_S] if real_time_factor else [])
    assert REAL_TIME_SWITCH_INTERVAL_S <= 0.5 * PERIOD_NS / 1e9
    assert bench.engine.scheduling == 'normal'


def test_as_fast_as_possible_advances_blocks_between_command_polls() -> None:
    bench = Bench(settings(real_time_factor=0.0))
    for _ in range(5):
        bench.engine.run_once()
    assert bench.engine.stamp_index == 5 * AFAP_BLOCK
    assert bench.speed.takes == 5 and bench.exciter.takes == 5  # one empty take per block
    assert bench.clock.sleeps == []


def test_a_rope_state_no_one_receives_is_not_computed_and_the_rest_is_the_same() -> None:
    wanted, unwanted = Bench(settings(real_time_factor=0.0)), Bench(settings(real_time_factor=0.0))
    unwanted.outputs.rope_wanted = False
    snapshots = 0
    snapshot = unwanted.rig.rope_snapshot

    def counted() -> RopeSnapshot:
        nonlocal snapshots
        snapshots += 1
        return snapshot()

    unwanted.rig.rope_snapshot = counted  # type: ignore[method-assign]
    for _ in range(10):
        wanted.engine.run_once()
        unwanted.engine.run_once()
    assert len(wanted.outputs.of('rope')) == 10 * AFAP_BLOCK // 20 > 0
    assert unwanted.outputs.of('rope') == [] and snapshots == 0
    others = [event for event in wanted.outputs.events if event[0] != 'rope']
    assert unwanted.outputs.events == others  # the samples do not depend on it


# -- the command gate ---------------------------------------------------------------------------


def test_bad_commands_are_refused_counted_and_the_last_good_one_stays_held() -> None:
    bench = Bench(settings(real_time_factor=0.0))
    bench.speed.items.extend([40.0, math.nan, math.inf, 1e6, -math.inf])
    bench.exciter.items.extend([1e-4, math.nan, 1.0])
    bench.engine.run_once()
    speed, exciter = bench.engine.gates
    assert speed.accepted == 1 and exciter.accepted == 1
    assert speed.refused == {'non_finite': 3, 'out_of_range': 1, 'flood': 0}
    assert exciter.refused == {'non_finite': 1, 'out_of_range': 1, 'flood': 0}
    applied = bench.outputs.of('applied')
    assert len(applied) == AFAP_BLOCK and all(v[:2] == (40.0, 1e-4) for _, v in applied)
    warnings = [text for level, text in bench.logger.lines if level == 'warning']
    assert len(warnings) == 2  # one per topic: at most one warning per 2 s
    assert 'refused 1 command(s) on /speed' in warnings[0]


def test_a_flood_beyond_max_command_rate_is_refused_and_counted() -> None:
    bench = Bench(settings(real_time_factor=0.0, max_command_rate=200.0))
    bench.exciter.items.extend([1e-4] * 100)  # 100 commands in one instant
    bench.engine.run_once()
    exciter = bench.engine.exciter
    assert exciter.accepted == 10  # the bucket: 5 % of a second at 200/s
    assert exciter.refused['flood'] == 90


def test_commands_lost_in_the_middleware_are_counted_from_sequence_numbers() -> None:
    gate = CommandGate(SPEED, 100.0, lambda: None)
    gid = {'data': b'\x01' * 16}
    for sequence in (1, 2, 5, 6, 10):
        gate.count_lost({'publication_sequence_number': sequence, 'publisher_gid': gid})
    assert gate.lost == 5
    gate.count_lost({'publication_sequence_number': 20})  # Jazzy: no gid, not counted
    assert gate.lost == 5


# -- requests, faults and the restart interlock -------------------------------------------------


def test_pause_step_resume_run_between_samples_and_answer() -> None:
    bench = Bench(settings(real_time_factor=0.0), paused=True)
    for _ in range(3):
        bench.engine.run_once()
    assert bench.engine.stamp_index == 0  # paused: nothing advances
    bench.speed.items.append(20.0)
    assert bench.call(bench.engine.actions.step) == (True, 'stepped to t = 0.001000 s')
    assert bench.outputs.of('applied')[0][1][0] == 20.0  # the step took the queued command
    assert bench.outputs.of('clock')[-1][0] == PERIOD_NS
    assert bench.call(bench.engine.actions.resume) == (True, 'running from t = 0.001000 s')
    assert bench.engine.stamp_index == 1 + AFAP_BLOCK  # the request ran, then a block
    success, message = bench.call(bench.engine.actions.step)
    assert not success and 'paused' in message
    assert bench.call(bench.engine.actions.pause)[0]
    index = bench.engine.stamp_index
    bench.engine.run_once()
    assert bench.engine.stamp_index == index
    assert bench.call(bench.engine.actions.pause) == (True, 'already paused')


def test_a_request_without_a_running_thread_is_refused_with_the_reason() -> None:
    bench = Bench(settings())
    success, message = bench.engine.request(bench.engine.actions.pause)
    assert not success and 'not running' in message


def test_after_a_limit_switch_fault_and_reset_a_held_command_does_not_move_the_car() -> None:
    """Issue 10: the held +100 rad/s from before the reset drove the car 0.14 m further."""
    flat = {**QUIET, 'initial_length': 0.82}
    bench = Bench(settings(real_time_factor=0.0), flat)
    bench.speed.items.append(-100.0)  # up, into the upper limit switch
    bench.run_until(lambda: bench.rig.drive_state is DriveState.FAULT_LIMIT_UPPER)
    assert bench.engine.health()[0] == 'error'
    bench.speed.items.append(100.0)  # received before the reset, and held
    success, message = bench.call(bench.engine.actions.reset)
    assert success and 'new speed command' in message
    start = bench.rig.config.start_length
    for _ in range(100):  # 800 samples = 0.8 s with no new command
        bench.engine.run_once()
    sample = bench.rig.last_sample
    assert sample is not None and sample.length == pytest.approx(start, abs=1e-12)
    assert all(values[0] == 0.0 for _, values in bench.outputs.of('applied')[-800:])
    bench.speed.items.append(100.0)  # a new command after the reset: the drive follows it
    for _ in range(50):
        bench.engine.run_once()
    sample = bench.rig.last_sample
    assert sample is not None and sample.length > start + 0.01


def test_a_limit_switch_fault_is_named_as_the_fault_until_reset() -> None:
    """Diagnostics read `fault` from here: it said 'none' while the message said FAULT."""
    bench = Bench(settings(real_time_factor=0.0), {**QUIET, 'initial_length': 0.82})
    assert bench.engine.fault is None
    bench.speed.items.append(-100.0)  # up, into the upper limit switch
    bench.run_until(lambda: bench.rig.drive_state is DriveState.FAULT_LIMIT_UPPER)
    assert bench.rig.fault is None  # the rope model did not diverge: the drive's fault
    fault = bench.engine.fault
    assert fault is not None and 'upper limit switch' in fault
    assert 'upper limit switch' in bench.engine.health()[1]
    assert bench.call(bench.engine.actions.reset)[0]
    assert bench.engine.fault is None


def test_a_divergence_stops_publishing_until_reset_and_the_fault_time_is_not_caught_up() -> None:
    flat = {**QUIET, 'exciter.ideal': True, 'exciter.stroke_limit': 1.0}
    bench = Bench(settings(), flat)
    bench.speed.items.append(0.0)
    bench.exciter.items.append(0.95)  # larger than the rope is long: the model diverges
    bench.run_until(lambda: bench.rig.fault is not None, limit=10_000)
    level, message = bench.engine.health()
    assert level == 'error' and 'diverged' in message
    published = len(bench.outputs.events)
    for _ in range(100):  # 1 s in FAULT (the idle poll sleeps 10 ms)
        bench.engine.run_once()
    assert len(bench.outputs.events) == published
    assert all(math.isfinite(v) for _, values in bench.outputs.of('imu') for v in values)
    assert not bench.call(bench.engine.actions.resume)[0]
    bench.exciter.items.append(0.0)
    before = bench.engine.stamp_index
    assert bench.call(bench.engine.actions.reset)[0]  # served, then the first sample of the pass
    for _ in range(10):
        bench.engine.run_once()
    # re-anchored: one sample per pass (per period), no burst for the second in FAULT
    assert bench.engine.stamp_index - before == 11


def test_falling_behind_real_time_is_an_error_of_its_own_naming_model_modes() -> None:
    bench = Bench(settings(), cost_ns=3 * PERIOD_NS)  # each sample takes 3 periods of wall time
    bench.speed.items.append(0.0)
    assert bench.engine.health()[0] == 'ok'
    for _ in range(3):
        bench.clock.now_ns += NS_PER_S  # a diagnostics period goes by
        for _ in range(20):
            bench.engine.run_once()
        level, message = bench.engine.health()
    assert level == 'error'
    assert 'falling behind real time' in message and 'model.modes' in message
    assert any('model.modes' in text for kind, text in bench.logger.lines if kind == 'error')


def test_a_stopped_process_is_told_apart_from_a_slow_model() -> None:
    bench = Bench(settings())
    bench.speed.items.append(0.0)
    for _ in range(20):
        bench.engine.run_once()
    assert bench.engine.health()[0] == 'ok'
    bench.clock.now_ns += 2 * NS_PER_S  # SIGSTOP: the wall clock goes on, no CPU time is used
    bench.clock.stopped_ns += 2 * NS_PER_S
    level, message = bench.engine.health()  # at SIGCONT, before the stepping thread catches up
    assert level == 'error' and 'falling behind real time' in message
    assert 'it was stopped' in message and 'model.modes' not in message


# -- lockstep -----------------------------------------------------------------------------------


class Participant:
    """A participant of the protocol: one answer per new joint-state stamp, nothing else."""

    def __init__(self, bench: Bench, queue: Queue, law: Callable[[int, float], float]) -> None:
        self.bench, self.queue, self.law = bench, queue, law
        self.answered = -1
        self.silent_after: int | None = None

    def __call__(self) -> None:
        joints = self.bench.outputs.of('joint')
        for stamp, (position, _, _) in joints:
            if stamp <= self.answered:
                continue  # a repeat (after a timeout): ignored
            if self.silent_after is not None and stamp > self.silent_after:
                return
            self.answered = stamp
            self.queue.items.append(self.law(stamp, position))


def lockstep_bench(**lockstep: Any) -> Bench:
    values: dict[str, Any] = {
        'period_s': 0.01,
        'rate': 1000.0,
        'topics': [SPEED, EXCITER],
        'known_topics': [SPEED, EXCITER],
        'timeout_s': 0.5,
        'on_timeout': 'wait',
    }
    values.update(lockstep)
    step = settings(
        real_time_factor=1.0, sim_time=True, lockstep=LockstepSettings.create(**values)
    )
    flat = {'seed': 7, 'initial_length': 1.0}  # noise on, seeded
    return Bench(step, flat)


def run_lockstep(periods: int, jitter: Callable[[int], int]) -> Bench:
    bench = lockstep_bench()
    speed = Participant(bench, bench.speed, lambda t, p: 60.0 * math.sin(t * 1e-9))
    exciter = Participant(bench, bench.exciter, lambda t, p: 1e-3 * math.sin(70.0 * t * 1e-9))
    turn = 0
    while bench.engine.lockstep.periods < periods:
        turn += 1
        bench.engine.run_once()
        bench.clock.now_ns += jitter(turn)  # the machine's timing: must not matter
        if turn % 3:  # answers arrive late and in varying order
            speed()
        if turn % 2:
            exciter()
    return bench


def test_lockstep_runs_are_bit_identical_whatever_the_timing() -> None:
    first = run_lockstep(40, lambda turn: 0)
    second = run_lockstep(40, lambda turn: (turn * 7919) % 3_000_000)
    for kind in ('imu', 'joint', 'rope', 'applied'):
        assert first.outputs.of(kind) == second.outputs.of(kind), kind
    imu = first.imu_stamps()
    assert imu == [k * PERIOD_NS for k in range(1, 401)]
    assert first.engine.lockstep.extra_messages == 0


def test_lockstep_publishes_the_period_then_the_joint_state_last_then_clock() -> None:
    bench = run_lockstep(3, lambda turn: 0)
    events = [(kind, stamp) for kind, stamp, _ in bench.outputs.events]
    assert events[:2] == [('joint', 0), ('clock', 0)]  # the start handshake: t = 0
    period = events[2 : 2 + 10 * 2 + 2]
    assert [k for k, _ in period if k == 'imu'] == ['imu'] * 10
    assert period[-2:] == [('joint', 10 * PERIOD_NS), ('clock', 10 * PERIOD_NS)]
    joints = bench.outputs.of('joint')
    assert [stamp for stamp, _ in joints] == [0, 10 * PERIOD_NS, 20 * PERIOD_NS, 30 * PERIOD_NS]
    # commands held over each period, the age counted in simulated time (0 for an answer)
    applied = bench.outputs.of('applied')
    assert len({values for _, values in applied[:10]}) == 1
    assert all(values[2] == 0.0 for _, values in applied)


def test_lockstep_waits_for_the_handshake_and_advances_nothing_on_a_guess() -> None:
    matched = [False]
    step = lockstep_bench().engine.settings
    bench = Bench(step, {'seed': 7}, ready=lambda: matched[0])
    for _ in range(20):
        bench.engine.run_once()
    assert bench.outputs.events == []  # no participant matched: not even the t = 0 state
    matched[0] = True
    bench.engine.run_once()
    assert [kind for kind, _, _ in bench.outputs.events] == ['joint', 'clock']
    bench.speed.items.append(10.0)  # only one of the two lockstep topics answers
    for _ in range(1000):
        bench.engine.run_once()
    assert bench.engine.stamp_index == 0


def test_a_stalled_participant_is_reported_by_name_and_the_joint_state_republished() -> None:
    bench = lockstep_bench()
    speed = Participant(bench, bench.speed, lambda t, p: 10.0)
    exciter = Participant(bench, bench.exciter, lambda t, p: 0.0)
    exciter.silent_after = 20 * PERIOD_NS  # stops answering after two periods
    for _ in range(30_000):
        bench.engine.run_once()
        speed()
        exciter()
        if bench.engine.lockstep.timeouts >= 2:
            break
    assert bench.engine.stamp_index == 30  # the third period's answers never came
    assert bench.engine.lockstep.stalled == (EXCITER,)
    level, message = bench.engine.health()
    assert level == 'error' and EXCITER in message and SPEED not in message
    errors = [text for kind, text in bench.logger.lines if kind == 'error']
    assert len(errors) == 2 and all(
        EXCITER in text and 'lockstep.timeout' in text for text in errors
    )
    joints = [stamp for stamp, _ in bench.outputs.of('joint')]
    assert joints[-3:] == [30 * PERIOD_NS] * 3  # republished on each timeout, same stamp
    assert bench.speed.items == deque() and speed.answered == 30 * PERIOD_NS  # ignored repeats


def test_a_stalled_participant_stops_the_engine_with_exit_code_1_when_asked() -> None:
    bench = lockstep_bench(on_timeout='stop')
    for _ in range(30_000):
        bench.engine.run_once()
        if bench.engine.stopping:
            break
    assert bench.engine.exit_code == 1 and bench.stopped == 1
    assert bench.engine.error is not None and SPEED in bench.engine.error
    assert bench.engine.stamp_index == 0


def answer_until(
    bench: Bench, participants: list[Callable[[], None]], condition: Callable[[], bool]
) -> None:
    """Run the engine, the participants answering after each pass, until `condition()`."""

    def answered() -> bool:
        if condition():
            return True
        for participant in participants:
            participant()
        return False

    bench.run_until(answered)


def test_extra_messages_on_a_lockstep_topic_are_counted_and_the_latest_applied() -> None:
    bench = lockstep_bench(topics=[SPEED])
    speed = Participant(bench, bench.speed, lambda t, p: 0.0)
    answer_until(bench, [speed], lambda: bench.engine.lockstep.periods == 1)
    bench.speed.items.extend([1.0, 2.0])  # two messages for the joint state of t = P
    bench.run_until(lambda: bench.engine.lockstep.periods == 2)
    assert bench.engine.lockstep.extra_messages == 1
    assert bench.outputs.of('applied')[10][1][0] == 2.0


class EagerParticipant:
    """A participant written the obvious way: every joint state answered, a repeat too.

    Its first `lost` answers never arrive (published before its publisher matched).
    """

    def __init__(self, bench: Bench, queue: Queue, law: Callable[[int], float], lost: int):
        self.bench, self.queue, self.law, self.lost = bench, queue, law, lost
        self.seen = 0

    def __call__(self) -> None:
        joints = self.bench.outputs.of('joint')
        for stamp, _ in joints[self.seen :]:
            if self.lost:
                self.lost -= 1
            else:
                self.queue.items.append(self.law(stamp))
        self.seen = len(joints)


def run_eager(lost: tuple[int, int], periods: int = 20) -> Bench:
    bench = lockstep_bench()
    speed = EagerParticipant(bench, bench.speed, lambda t: 30.0 + 1e-7 * t, lost[0])
    exciter = EagerParticipant(bench, bench.exciter, lambda t: 1e-4, lost[1])
    answer_until(bench, [speed, exciter], lambda: bench.engine.lockstep.periods >= periods)
    return bench


def test_answers_lost_at_the_start_are_asked_again_and_the_run_is_the_same() -> None:
    # Each participant answers at once; the first answers of each are lost, a different number.
    runs = [run_eager((0, 0)), run_eager((1, 0)), run_eager((2, 3))]
    for bench in runs:
        engine = bench.engine
        assert engine.lockstep.timeouts == 0, 'no wait for lockstep.timeout'
        assert engine.lockstep.extra_messages == 0, 'answers to re-sent t = 0: not extra'
        recorded = [stamp for _, stamp in bench.outputs.recorded_joints]
        assert recorded == [k * 10 * PERIOD_NS for k in range(len(recorded))], 't = 0 once'
    assert runs[2].engine.lockstep.probes == 4  # t = 0 sent until both had answered once
    assert runs[2].outputs.unrecorded[:6] == [('joint', 0), ('clock', 0)] * 3
    for kind in ('imu', 'applied', 'rope'):
        assert runs[0].outputs.of(kind) == runs[1].outputs.of(kind) == runs[2].outputs.of(kind)


def test_the_run_ends_at_lockstep_duration_and_stops_stepping_for_good() -> None:
    bench = lockstep_bench(duration_s=0.095)  # not a whole number of periods
    finished: list[int] = []
    bench.engine.lockstep.on_finish = lambda: finished.append(bench.engine.stamp_index)
    speed = Participant(bench, bench.speed, lambda t, p: 20.0)
    exciter = Participant(bench, bench.exciter, lambda t, p: 0.0)
    answer_until(bench, [speed, exciter], lambda: bench.engine.finished)
    for _ in range(200):
        bench.engine.run_once()
        speed()
        exciter()
    assert finished == [95] and bench.engine.stamp_index == 95
    assert bench.imu_stamps()[-1] == 95 * PERIOD_NS
    assert bench.outputs.of('rope')[-1][0] == 95 * PERIOD_NS  # the end's rope state
    assert bench.outputs.of('joint')[-1][0] == 95 * PERIOD_NS
    assert bench.engine.health() == ('ok', 'finished: lockstep.duration reached at t = 0.095000 s')


def test_a_lockstep_duration_the_run_has_passed_is_refused() -> None:
    bench = lockstep_bench()
    speed = Participant(bench, bench.speed, lambda t, p: 20.0)
    exciter = Participant(bench, bench.exciter, lambda t, p: 0.0)
    answer_until(bench, [speed, exciter], lambda: bench.engine.lockstep.periods >= 5)
    values: dict[str, Any] = {
        'period_s': 0.01,
        'rate': 1000.0,
        'topics': [SPEED, EXCITER],
        'known_topics': [SPEED, EXCITER],
        'timeout_s': 0.5,
        'on_timeout': 'wait',
    }
    step = bench.engine.settings
    early = EngineSettings(
        **{**step.__dict__, 'lockstep': LockstepSettings.create(**values, duration_s=0.02)}
    )
    successful, reason = bench.call(lambda: bench.engine.actions.apply(early, None, ()))
    assert not successful and 'lockstep.duration (0.02 s) is before the rig time' in reason
    later = EngineSettings(
        **{**step.__dict__, 'lockstep': LockstepSettings.create(**values, duration_s=0.2)}
    )
    assert bench.call(lambda: bench.engine.actions.apply(later, None, ()))[0]
    answer_until(bench, [speed, exciter], lambda: bench.engine.finished)
    assert bench.engine.stamp_index == 200


def test_lockstep_refuses_a_period_that_is_not_a_whole_number_of_samples() -> None:
    with pytest.raises(ParameterError, match=r'lockstep\.period'):
        LockstepSettings.create(
            period_s=0.0105,
            rate=1000.0,
            topics=[SPEED],
            known_topics=[SPEED],
            timeout_s=1.0,
            on_timeout='wait',
        )
    with pytest.raises(ParameterError, match='not a command topic'):
        LockstepSettings.create(
            period_s=0.01,
            rate=1000.0,
            topics=['/elsewhere'],
            known_topics=[SPEED],
            timeout_s=1.0,
            on_timeout='wait',
        )


def test_a_limit_switch_in_lockstep_is_in_a_rope_state_with_the_stamp_it_latched_at() -> None:
    step = lockstep_bench(topics=[SPEED]).engine.settings
    bench = Bench(step, {**QUIET, 'initial_length': 0.82})
    speed = Participant(bench, bench.speed, lambda t, p: -100.0)  # up, into the switch
    answer_until(bench, [speed], lambda: bench.engine.fault is not None)
    code, stamp_s = bench.outputs.of('rope')[-1][1][-2:]
    assert code == FAULT_CODES['upper limit switch']
    rope_stamp = bench.outputs.of('rope')[-1][0]
    assert rope_stamp == bench.engine.stamp_index * PERIOD_NS  # published at once, off-grid too
    # the first sample whose drive state is the latched switch, within the block just done
    assert rope_stamp - 10 * PERIOD_NS < round(stamp_s * NS_PER_S) <= rope_stamp
    assert bench.call(bench.engine.actions.reset)[0]
    answer_until(bench, [speed], lambda: bench.outputs.of('rope')[-1][0] > rope_stamp)
    code, stamp_s = bench.outputs.of('rope')[-1][1][-2:]
    assert code == 0 and stamp_s == 0.0  # cleared by the reset


def test_a_divergence_is_in_a_finite_rope_state_stamped_at_the_last_good_sample() -> None:
    flat = {**QUIET, 'exciter.ideal': True, 'exciter.stroke_limit': 1.0}
    bench = Bench(settings(real_time_factor=0.0), flat)
    bench.speed.items.append(0.0)
    bench.run_until(lambda: bench.engine.stamp_index >= 100)
    bench.exciter.items.append(0.95)  # larger than the rope is long: the model diverges
    bench.run_until(lambda: bench.rig.fault is not None, limit=10_000)
    stamp, values = bench.outputs.of('rope')[-1]
    assert values[-2:] == (FAULT_CODES['diverged'], stamp / NS_PER_S)
    assert all(math.isfinite(v) for v in values)
