"""A tiny in-test stand-in for the simulator's side of lockstep (msg_docs/rig_simulator.md).

It publishes one joint state per period, stamped k P, and waits for exactly one answer on the
participant's topic before the next; it has no physics beyond an ideal sheave that follows the
speed setpoint, if asked to.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.qos import QoSProfile
from ros_support import GraphProbe
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

JOINT_TOPIC = '/hoist/drive/joint_states'


class FakeLockstepSimulator:
    """Joint states at stamps k P, each answered once on `answer_topic` before the next."""

    def __init__(
        self,
        probe: GraphProbe,
        answer_topic: str,
        *,
        period: float = 0.01,
        sheave: Callable[[float, list[float]], tuple[float, float]] | None = None,
    ) -> None:
        """Set up; `sheave(t, answers)` gives (position rad, velocity rad/s) at stamp t (s)."""
        self.probe = probe
        self.answer_topic = answer_topic
        self.period = period
        self.sheave = sheave or (lambda t, answers: (0.0, 0.0))
        qos = QoSProfile(depth=100)
        self.answers: list[float] = []
        probe.node.create_subscription(Float64, answer_topic, self._on_answer, qos)
        self.joints = probe.node.create_publisher(JointState, JOINT_TOPIC, qos)
        self.k = 0

    def _on_answer(self, message: Float64) -> None:
        self.answers.append(message.data)

    def publish(self, k: int) -> None:
        """The joint state of period boundary k."""
        stamp_ns = round(k * self.period * 1e9)
        position, velocity = self.sheave(stamp_ns * 1e-9, self.answers)
        message = JointState(name=['sheave_joint'], position=[position], velocity=[velocity])
        message.effort = [0.0]
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        self.joints.publish(message)

    def wait_for_participant(self) -> None:
        """Until the participant's subscription and publisher are matched."""
        assert self.probe.spin_until(lambda: self.joints.get_subscription_count() > 0, 20.0)
        assert self.probe.spin_until(
            lambda: self.probe.node.count_publishers(self.answer_topic) > 0, 20.0
        )

    def run(self, periods: int) -> list[float]:
        """Advance `periods` periods: one joint state, then exactly one answer, each."""
        self.wait_for_participant()
        for _ in range(periods):
            answered = len(self.answers)
            self.publish(self.k)
            assert self.probe.spin_until(lambda n=answered: len(self.answers) > n, 10.0), self.k
            self.k += 1
        return self.answers
