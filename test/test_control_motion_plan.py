"""Motion plans: steps laid out in time, plan files, and refusal of plans beyond the travel."""

from __future__ import annotations

from pathlib import Path

import pytest

from hoist_rig_sim.control import (
    MoveStep,
    PlanError,
    PlanSpec,
    RestStep,
    build_cycle_plan,
    build_plan,
    cycle_spec,
    load_plan_file,
    move_spec,
    plan_spec_from_mapping,
)
from hoist_rig_sim.errors import ParameterFileError
from hoist_rig_sim.model.parameters import TravelParameters
from hoist_rig_sim.model.profiles import SCurveProfile, TrapezoidalProfile

REPO = Path(__file__).resolve().parents[1]
PAPER_PLAN = REPO / 'config' / 'plans' / 'paper_cycle.yaml'
TRAVEL = TravelParameters()


def test_the_paper_cycle_is_wait_down_pause_up_with_the_trapezoid_of_table_1() -> None:
    plan = build_cycle_plan(TRAVEL, initial_wait=1.0, pause=2.0)
    assert [s.name for s in plan.segments] == ['wait', 'down', 'pause', 'up']
    run = TrapezoidalProfile(0.8, 4.8, 0.55, 0.4).duration
    assert plan.duration == pytest.approx(1.0 + run + 2.0 + run, abs=1e-12)
    assert plan.move_targets() == [
        (pytest.approx(1.0 + run), 4.8),
        (pytest.approx(3.0 + 2 * run), 0.8),
    ]


def test_the_paper_plan_file_is_the_built_in_paper_cycle() -> None:
    from_file = build_plan(load_plan_file(PAPER_PLAN), TRAVEL, TRAVEL.min_length)
    built_in = build_cycle_plan(TRAVEL)
    assert [(s.name, s.start_time, s.end_length) for s in from_file.segments] == [
        (s.name, s.start_time, s.end_length) for s in built_in.segments
    ]


def test_repeated_cycles_alternate_between_the_travel_limits() -> None:
    plan = build_plan(cycle_spec(cycles=3, pause=0.5), TRAVEL, TRAVEL.min_length)
    assert [target for _, target in plan.move_targets()] == [4.8, 0.8] * 3
    repeated = PlanSpec('twice', (MoveStep('bottom'), RestStep(1.0), MoveStep('top')), repeat=2)
    targets = build_plan(repeated, TRAVEL, 0.8).move_targets()
    assert [target for _, target in targets] == [4.8, 0.8, 4.8, 0.8]


def test_a_single_move_starts_where_the_car_stands() -> None:
    plan = build_plan(move_spec(2.0), TRAVEL, start_length=3.0)
    assert plan.start_length == 3.0
    assert plan.end_length == 2.0
    assert plan.segments[0].name == 'up'
    assert plan.duration == pytest.approx(TrapezoidalProfile(3.0, 2.0, 0.55, 0.4).duration)


def test_s_curve_moves_are_jerk_limited_by_travel_max_jerk() -> None:
    plan = build_plan(move_spec(4.8, kind='s_curve'), TRAVEL, 0.8)
    profile = plan.segments[0].profile
    assert isinstance(profile, SCurveProfile)
    assert profile.max_jerk == TRAVEL.max_jerk
    assert plan.duration == pytest.approx(SCurveProfile(0.8, 4.8, 0.55, 0.4, 2.0).duration)


@pytest.mark.parametrize(
    ('step', 'limit'),
    [
        (MoveStep(4.9), 'travel.max_length'),
        (MoveStep(0.7), 'travel.min_length'),
        (MoveStep(2.0, speed=0.6), 'travel.max_speed'),
        (MoveStep(2.0, acceleration=0.5), 'travel.max_acceleration'),
        (MoveStep(2.0, jerk=3.0, profile='s_curve'), 'travel.max_jerk'),
    ],
)
def test_a_plan_beyond_the_travel_limits_is_refused_naming_the_limit(
    step: MoveStep, limit: str
) -> None:
    spec = PlanSpec('bad', (RestStep(1.0), step))
    with pytest.raises(PlanError, match=limit.replace('.', r'\.')) as refused:
        build_plan(spec, TRAVEL, 0.8)
    assert refused.value.name == limit
    assert 'step 2' in str(refused.value)


def test_a_negative_rest_is_refused() -> None:
    with pytest.raises(PlanError, match='rest must be >= 0'):
        build_plan(PlanSpec('bad', (RestStep(-1.0),)), TRAVEL, 0.8)


def test_plan_files_with_their_own_limits_and_symbolic_targets(tmp_path: Path) -> None:
    path = tmp_path / 'slow.yaml'
    path.write_text(
        'name: slow\nrepeat: 2\nspeed: 0.2\nacceleration: 0.1\nsteps:\n'
        '  - move: bottom\n  - rest: 1.5\n  - move: {to: 2.0, speed: 0.1}\n  - move: top\n'
    )
    spec = load_plan_file(path)
    plan = build_plan(spec, TRAVEL, 0.8)
    assert spec.name == 'slow'
    assert [target for _, target in plan.move_targets()] == [4.8, 2.0, 0.8] * 2
    speeds = [getattr(s.profile, 'max_speed', None) for s in plan.segments if s.is_move]
    assert speeds == [0.2, 0.1, 0.2] * 2


@pytest.mark.parametrize(
    ('text', 'message'),
    [
        ('steps: []', 'steps must be a non-empty list'),
        ('steps:\n  - jump: 1.0', 'a step is rest or move'),
        ('steps:\n  - move: {to: 2.0, sped: 0.1}', "unknown key.*'sped'"),
        ('steps:\n  - move: 2.0\nrepeat: two', 'repeat must be an integer'),
        ('profile: cubic\nsteps:\n  - move: 2.0', 'profile must be one of'),
        ('steps:\n  - move: middle', 'target must be a length in m or one of top, bottom'),
    ],
)
def test_malformed_plan_files_are_refused_with_the_reason(
    tmp_path: Path, text: str, message: str
) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(PlanError, match=message):
        build_plan(load_plan_file(path), TRAVEL, 0.8)


def test_an_unreadable_plan_file_is_named() -> None:
    with pytest.raises(ParameterFileError, match=r'absent\.yaml'):
        load_plan_file('/nonexistent/absent.yaml')


def test_a_plan_mapping_is_what_the_file_holds() -> None:
    spec = plan_spec_from_mapping({'steps': [{'rest': 2.0}, {'move': 3.0}]}, source='inline')
    assert spec.steps == (RestStep(2.0), MoveStep(3.0))
    assert spec.name == 'inline'


def test_the_plan_files_are_installed_in_share() -> None:
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory('hoist_rig_sim')) / 'config' / 'plans'
    plans = sorted(p.name for p in PAPER_PLAN.parent.glob('*.yaml'))
    assert 'paper_cycle.yaml' in plans
    for name in plans:
        assert (share / name).read_text() == (PAPER_PLAN.parent / name).read_text()
