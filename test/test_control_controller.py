"""The controller's logic in a closed loop with the drive model (ROS-free, deterministic).

The loop is what the rig does: the controller is updated every period P (its setpoint held over
the period, as in lockstep), the drive model is stepped at the rig's 1 kHz sample rate, and the
controller sees the drive's length and speed at the end of each period.
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from hoist_rig_sim.control import (
    ControllerState,
    MoveStep,
    PlanError,
    PlanSpec,
    RestStep,
    SpeedCommander,
    VfdCore,
    build_plan,
    cycle_spec,
    move_spec,
)
from hoist_rig_sim.model.parameters import RigParameters
from hoist_rig_sim.plant import Drive, DriveParameters

RIG = RigParameters()
TRAVEL = RIG.travel
DRIVE = DriveParameters()
SAMPLE_S = 1e-3
TOLERANCE_M = 1e-3


@dataclass
class Loop:
    """The controller and the drive model, advanced period by period."""

    core: VfdCore
    drive: Drive
    period: float = 0.01
    k: int = 0

    @property
    def t(self) -> float:
        return self.k * self.period

    def run_for(self, seconds: float) -> list[tuple[float, float, float, str]]:
        """(t, length, speed, state) at the end of every period."""
        samples = round(self.period / SAMPLE_S)
        history = []
        for _ in range(round(seconds / self.period)):
            out = self.drive.output
            setpoint = self.core.update(self.t, out.length, out.speed)
            for _ in range(samples):
                out = self.drive.step(SAMPLE_S, setpoint=setpoint)
            self.k += 1
            history.append((self.t, out.length, out.speed, self.core.state.value))
        return history


def make_loop(start_length: float | None = None, period: float = 0.01) -> Loop:
    commander = SpeedCommander(
        sheave_radius=DRIVE.sheave_radius,
        gear_ratio=DRIVE.gear_ratio,
        lag_compensation=DRIVE.motor_time_constant,
    )
    core = VfdCore(commander, TRAVEL, tolerance=TOLERANCE_M)
    return Loop(core, Drive(DRIVE, RIG, initial_length=start_length), period)


def length_at(history: list[tuple[float, float, float, str]], t: float) -> float:
    return next((length for time, length, _, _ in history if time >= t - 1e-9), history[-1][1])


PLANS = {
    'paper cycle': (cycle_spec(), None),
    'paper cycle, s-curve': (cycle_spec(kind='s_curve'), None),
    'two cycles': (cycle_spec(cycles=2, pause=1.5), None),
    'move down': (move_spec(3.3), None),
    'move up, s-curve': (move_spec(1.1, kind='s_curve'), 4.0),
    'short move (triangle)': (move_spec(0.9), None),
    'file-like sequence': (
        PlanSpec(
            'sequence',
            (MoveStep(2.0), RestStep(2.0), MoveStep('bottom', speed=0.3), RestStep(2.0)),
            repeat=2,
        ),
        None,
    ),
}


@pytest.mark.parametrize('name', PLANS)
def test_every_plan_reaches_each_target_within_1_mm_at_rest(name: str) -> None:
    spec, start = PLANS[name]
    loop = make_loop(start)
    loop.core.load(spec)
    loop.core.request_start()
    plan = build_plan(spec, TRAVEL, start or TRAVEL.min_length)
    history = loop.run_for(plan.duration + 5.0)
    status = loop.core.status()
    assert status.state == 'done'
    assert status.targets_reached == len(plan.move_targets())
    assert status.targets_missed == 0
    # Each target is held within tolerance at rest before the next move begins.
    segments = plan.segments
    for i, segment in enumerate(segments):
        if not segment.is_move:
            continue
        later_moves = [s.start_time for s in segments[i + 1 :] if s.is_move]
        check_time = later_moves[0] if later_moves else plan.duration + 5.0
        assert abs(length_at(history, check_time) - segment.end_length) <= TOLERANCE_M, (
            f'segment {i} ({segment.name}) to {segment.end_length} m'
        )
    assert abs(history[-1][2]) < 1e-3, 'at rest at the end'


def test_the_loop_is_deterministic() -> None:
    runs = []
    for _ in range(2):
        loop = make_loop()
        loop.core.load(cycle_spec())
        loop.core.request_start()
        runs.append(loop.run_for(5.0))
    assert runs[0] == runs[1]


def test_a_plan_waits_for_the_drive_when_asked() -> None:
    core = make_loop().core
    core.load(move_spec(2.0))
    core.request_start()
    assert core.update(0.0, None) == 0.0
    assert core.state is ControllerState.WAITING_FOR_DRIVE
    core.update(0.01, 0.8, 0.0)
    assert core.state is ControllerState.RUNNING


def test_a_refused_plan_never_starts_and_keeps_the_loaded_one() -> None:
    core = make_loop().core
    core.load(move_spec(2.0))
    with pytest.raises(PlanError, match=r'travel\.max_length'):
        core.load(move_spec(5.0))
    assert core.spec is not None and core.spec.name == 'move'
    core.request_start()
    core.update(0.0, 0.8, 0.0)
    assert core.plan is not None and core.plan.end_length == 2.0


def test_ramped_stop_from_full_speed_brakes_at_the_plan_deceleration_and_holds() -> None:
    loop = make_loop()
    loop.core.load(move_spec(4.8))
    loop.core.request_start()
    loop.run_for(3.0)  # cruising at travel.max_speed since 1.375 s
    assert loop.drive.output.speed == pytest.approx(TRAVEL.max_speed, rel=1e-6)
    loop.core.stop()
    planned = loop.core.plan.sample(loop.t) if loop.core.plan else None  # the next update
    assert planned is not None
    expected_rest = planned.length + TRAVEL.max_speed**2 / (2 * TRAVEL.max_acceleration)
    history = loop.run_for(6.0)
    assert loop.core.state is ControllerState.STOPPED
    assert abs(history[-1][1] - expected_rest) <= TOLERANCE_M
    assert abs(history[-1][2]) < 1e-3


def test_emergency_stop_from_full_speed_stops_within_the_drive_quick_stop_distance() -> None:
    loop = make_loop()
    loop.core.load(move_spec(4.8))
    loop.core.request_start()
    loop.run_for(3.0)
    speed = loop.drive.output.speed
    assert speed == pytest.approx(TRAVEL.max_speed, rel=1e-6)
    start = loop.drive.output.length
    loop.core.emergency_stop()
    history = loop.run_for(3.0)
    assert all(setpoint == 0.0 for setpoint in [loop.core.status().setpoint])
    assert abs(history[-1][2]) < 1e-9, 'at rest'
    # The drive's ramp: deceleration a and jerk j at the rope, then the motor lag tau.
    per_rad = DRIVE.rope_per_motor_radian
    a, j, tau = DRIVE.deceleration_limit * per_rad, DRIVE.jerk_limit * per_rad, 0.02
    quick_stop = speed**2 / (2 * a) + speed * a / (2 * j) + speed * tau
    travelled = history[-1][1] - start
    assert 0.9 * speed**2 / (2 * a) < travelled <= quick_stop + 1e-6
    assert loop.core.state is ControllerState.EMERGENCY_STOP
    loop.core.request_start()  # a new start plays the plan from where the car stands
    loop.run_for(0.02)
    assert loop.core.plan is not None and loop.core.plan.start_length == pytest.approx(
        history[-1][1]
    )


def test_a_target_missed_at_the_plan_end_is_reported_as_off_target() -> None:
    loop = make_loop()
    # A controller that believes the sheave 1 % larger than it is, without feedback, stops
    # 1 % of the travel short: reported once the settle timeout has passed.
    loop.core.commander = SpeedCommander(1.01 * DRIVE.sheave_radius, DRIVE.gear_ratio, 0.02, 0.0)
    loop.core.settle_timeout = 1.0
    loop.core.load(move_spec(2.0))
    loop.core.request_start()
    plan = build_plan(move_spec(2.0), TRAVEL, 0.8)
    history = loop.run_for(plan.duration + 0.5)
    assert history[-1][3] == 'settling'
    loop.run_for(1.0)
    status = loop.core.status()
    assert status.state == 'off_target'
    assert (status.targets_reached, status.targets_missed) == (0, 1)
    assert status.last_target_error == pytest.approx(1.2 * (1 - 1 / 1.01), rel=0.1)
    assert any('missed its target 2.0000 m by +0.01' in e for e in loop.core.take_events())


def test_the_status_names_state_plan_segment_and_progress() -> None:
    loop = make_loop()
    loop.core.load(cycle_spec(initial_wait=1.0))
    loop.core.request_start()
    loop.run_for(2.0)
    status = loop.core.status()
    plan = loop.core.plan
    assert plan is not None
    assert (status.state, status.plan, status.segment, status.segment_index) == (
        'running',
        'paper_cycle',
        'down',
        1,
    )
    assert status.progress == pytest.approx(status.plan_time / plan.duration)
    assert status.position_error == pytest.approx(status.planned_length - status.measured_length)
