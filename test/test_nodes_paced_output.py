"""The output thread's pieces without a graph: the joint-state reader and the deadline rule."""

from __future__ import annotations

import random

from hoist_rig_sim.nodes._paced_output import joint_velocity, latest_due
from hoist_rig_sim.rig.pacing import SampleClock


def test_velocity_read_from_the_cdr_bytes_is_the_deserialized_one() -> None:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    rng = random.Random(7)
    for _ in range(300):
        message = JointState()
        message.header.stamp.sec = rng.randrange(2**31)
        message.header.stamp.nanosec = rng.randrange(10**9)
        message.header.frame_id = 'f' * rng.randrange(0, 9)
        message.name = ['n' * rng.randrange(0, 7) for _ in range(rng.randrange(0, 4))]
        message.position = [rng.uniform(-9, 9) for _ in range(rng.randrange(0, 4))]
        message.velocity = [rng.uniform(-99, 99) for _ in range(rng.randrange(0, 4))]
        message.effort = [rng.uniform(-9, 9) for _ in range(rng.randrange(0, 4))]
        expected = message.velocity[0] if len(message.velocity) else None
        assert joint_velocity(serialize_message(message)) == expected


def test_the_latest_due_output_is_taken_and_the_missed_ones_are_skipped() -> None:
    clock = SampleClock(rate=1000.0, real_time_factor=1.0)
    clock.anchor(index=0, monotonic_ns=5_000_000_000, stamp_ns=1_700_000_000_000_000_000)
    start = 5_000_000_000
    assert latest_due(clock, 0, start) == 0
    assert latest_due(clock, 0, start + 999_999) == 0
    assert latest_due(clock, 0, start + 1_000_000) == 1
    assert latest_due(clock, 3, start + 3_000_000) == 3
    assert latest_due(clock, 3, start + 30_500_000) == 30  # a 27.5 ms stall: 27 skipped
    assert clock.stamp_ns(30) == 1_700_000_000_030_000_000  # at its own stamp, not now


def test_deadlines_at_a_rate_that_is_no_whole_number_of_ns_do_not_drift() -> None:
    clock = SampleClock(rate=3.0, real_time_factor=1.0)
    clock.anchor(index=0, monotonic_ns=0, stamp_ns=0)
    assert clock.deadline_ns(3_000_000) == 1_000_000 * 1_000_000_000
    for now_ns in (333_333_333, 333_333_334, 10**12, 10**12 + 1):
        due = latest_due(clock, 1 if now_ns >= 333_333_333 else 0, now_ns)
        assert clock.deadline_ns(due) <= now_ns < clock.deadline_ns(due + 1)
