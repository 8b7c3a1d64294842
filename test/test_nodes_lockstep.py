"""The lockstep answerer's first answer is not lost when its publisher matches the reader late.

DDS matches the two ends of a topic one at a time: the simulator may see the participant's
publisher matched (and so publish the t = 0 joint state) before the participant's publisher has
matched the simulator's reader. An answer published then is lost, and the simulator's
republication of the same stamp is a repeat the participant does not answer: a lockstep demo
waited for ever so (the generator had answered t = 0 once and ignored 110 repeats). Here the
reader of the answers appears only after the t = 0 joint state has been taken and answered.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile
from ros_support import GraphProbe
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hoist_rig_sim import topics
from hoist_rig_sim.nodes._lockstep import LockstepAnswerer

ANSWER_TOPIC = '/lockstep_test/answer'


@pytest.fixture
def answerer(ros_env: dict[str, str]) -> Iterator[LockstepAnswerer]:
    """A node in a context of its own whose answerer answers t (s) + 1 to each joint state."""
    context = Context()
    rclpy.init(context=context)
    node = Node('participant', context=context)
    answerer = LockstepAnswerer(node, ANSWER_TOPIC, lambda _message, stamp: stamp * 1e-9 + 1.0)
    try:
        yield answerer
    finally:
        answerer.stop()
        node.destroy_node()
        context.try_shutdown()


def test_the_first_answer_waits_for_its_reader_and_a_repeat_is_not_answered(
    answerer: LockstepAnswerer,
) -> None:
    qos = QoSProfile(depth=100)
    with GraphProbe('fake_simulator') as probe:
        joints = probe.node.create_publisher(JointState, topics.JOINT_STATES, qos)
        assert probe.spin_until(lambda: joints.get_subscription_count() > 0, 20.0)
        joints.publish(JointState())  # stamp 0
        assert probe.spin_until(lambda: answerer.last_stamp_ns == 0, 10.0), 'taken'
        probe.spin_until(lambda: False, 0.3)
        assert answerer.answered == 0, 'no reader yet: not answered into the void'

        answers: list[float] = []
        probe.node.create_subscription(
            Float64, ANSWER_TOPIC, lambda m: answers.append(m.data), qos
        )
        assert probe.spin_until(lambda: answers, 10.0) == [1.0]
        joints.publish(JointState())  # the same stamp again: a timeout's republication
        probe.spin_until(lambda: False, 0.3)
        assert answers == [1.0] and answerer.answered == 1 and answerer.repeated == 1
