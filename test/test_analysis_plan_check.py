"""A recording checked against its motion plan (analysis.plan_check), on made-up recordings."""

from __future__ import annotations

import numpy as np
import pytest

from hoist_rig_sim.analysis import Recording
from hoist_rig_sim.analysis.plan_check import (
    PlannedRun,
    check_end_lengths,
    check_imu,
    recorder_loss,
    verify,
)
from hoist_rig_sim.control.motion_plan import build_cycle_plan
from hoist_rig_sim.model.parameters import TravelParameters

START_NS = 1_700_000_000 * 10**9
RATE = 1000.0


def planned(rate: float = RATE) -> PlannedRun:
    travel = TravelParameters(min_length=0.8, max_length=1.0, max_speed=0.5, max_acceleration=1.0)
    plan = build_cycle_plan(travel, initial_wait=0.1, pause=0.1, cycles=1)
    return PlannedRun(plan=plan, imu_rate=rate, excitation_end=1.0, excitation_frequency=10.0)


def imu_stamps(run: PlannedRun, before: int = 5, after: int = 100) -> np.ndarray:
    expected = round(run.plan.duration * run.imu_rate)
    return START_NS + np.arange(-before, expected + after, dtype=np.int64) * 1_000_000


def rope_following(run: PlannedRun, start_s: float, drift_m: float = 0.0) -> dict:
    stamp = np.arange(0.0, run.plan.duration + 1.0, 0.02)
    length = np.array([run.plan.sample(t).length for t in stamp])
    length[stamp > run.plan.duration] += drift_m  # drifts away after the last move
    return {'stamp': stamp + start_s, 'l': length}


def test_every_sample_of_the_plan_span_counts_and_a_lost_one_is_a_gap() -> None:
    run = planned()
    duration = run.plan.duration
    expected = round(duration * RATE)
    stamps = imu_stamps(run)
    check = check_imu(stamps, START_NS, duration, RATE)
    assert (check.expected, check.recorded, check.gaps) == (expected, expected, 0)
    assert check.complete
    lost = np.delete(stamps, [10, 11, 500])
    check = check_imu(lost, START_NS, duration, RATE)
    assert (check.recorded, check.gaps, check.complete) == (expected - 3, 2, False)
    assert check.longest_gap_s == pytest.approx(3e-3)


def test_a_recording_that_ends_before_the_plan_misses_samples() -> None:
    start_ns = 10**9
    stamps = start_ns + np.arange(1, 1000, dtype=np.int64) * 1_000_000
    check = check_imu(stamps, start_ns, planned().plan.duration, RATE)
    assert check.gaps == 0 and check.recorded == 999 < check.expected


def test_end_lengths_are_taken_at_rest_just_before_the_next_move() -> None:
    run = planned()
    ends = check_end_lengths(rope_following(run, 100.0, drift_m=0.006), 100.0, run.plan)
    assert [end.move for end in ends] == ['down 1', 'up 1']
    assert ends[0].planned == pytest.approx(1.0) and ends[0].error == pytest.approx(0.0)
    assert ends[1].error == pytest.approx(0.006)


def test_a_complete_recording_within_tolerance_passes_and_says_so() -> None:
    run = planned()
    start_s = START_NS / 1e9
    recording = Recording(
        imu_stamp_ns=imu_stamps(run),
        imu=np.zeros((0, 3)),
        rope=rope_following(run, start_s),
        metadata={'custom_data': {'loss.total': '0', 'loss.topic./hoist/sensor/imu': '0'}},
    )
    lines, failures = verify(recording, START_NS, run)
    assert failures == []
    assert lines[0].startswith(f'IMU: {round(run.plan.duration * RATE)} of ')
    assert lines[1] == 'recorder: 0 messages lost'
    assert 'down 1 1.0000 m (+0.0 mm)' in lines[2]


def test_a_lost_message_a_missing_sample_and_a_move_off_target_each_fail() -> None:
    run = planned()
    start_s = START_NS / 1e9
    recording = Recording(
        imu_stamp_ns=np.delete(imu_stamps(run), 300),
        imu=np.zeros((0, 3)),
        rope=rope_following(run, start_s, drift_m=0.006),
        metadata={'custom_data': {'loss.total': '2', 'loss.topic./hoist/sensor/imu': '2'}},
    )
    assert recorder_loss(recording) == {'/hoist/sensor/imu': 2}
    _, failures = verify(recording, START_NS, run)
    assert len(failures) == 3
    assert failures[0] == "the recorder lost 2 messages: {'/hoist/sensor/imu': 2}"
    assert failures[1].startswith('the bag misses 1 of ')
    assert failures[2].startswith('up 1 ended at 0.8060 m, +6.0 mm')


def test_a_bag_without_rope_state_fails_naming_the_topic() -> None:
    run = planned()
    recording = Recording(imu_stamp_ns=imu_stamps(run), imu=np.zeros((0, 3)))
    _, failures = verify(recording, START_NS, run)
    assert failures == ['the bag holds no /hoist/rope/state: the end lengths are unknown']
