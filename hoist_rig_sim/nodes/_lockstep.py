"""Lockstep participants (vfd_controller, signal_generator): the answering loop, the node part.

The protocol is msg_docs/rig_simulator.md ("What a participant must do"): subscribe to the
joint states before creating the output publisher (both reliable, keep last 100), answer each
joint state whose stamp is later than the last one answered with exactly one Float64 computed
from it, ignore a repeated stamp, publish nothing else on the output topic.

The answers are the simulator's critical path: every period waits for them. So the joint
states are not taken by the executor (a Python executor callback costs about half a
millisecond per message on a slow machine) but by a thread of this class that blocks on a wait
set holding only that subscription and a guard condition (to stop it), takes each message,
computes the answer and publishes it at once. The executor goes on serving services,
parameters and timers; the node guards its state with a lock shared by both threads.
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hoist_rig_sim import topics
from hoist_rig_sim.nodes._polled import PolledCallbackGroup
from hoist_rig_sim.rclpy_internals import new_wait_set

FEEDBACK_TOPIC = topics.relative(topics.JOINT_STATES)  # in the node's namespace
LOCKSTEP_DEPTH = 100  # reliable, keep last 100 (msg_docs/rig_simulator.md, QoS in lockstep)
_WAIT_TIMEOUT_NS = 100_000_000  # look at the context (shutdown) at least this often
# The first answer waits this long at most for the output publisher to match a reader.
MATCH_WAIT_S = 10.0
_MATCH_POLL_S = 0.001


def _never_called(*_args: object) -> None:
    """The callback of an entity no executor runs."""


def stamp_ns(message: JointState) -> int:
    """The message's header stamp in ns."""
    stamp = message.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class LockstepAnswerer:
    """One Float64 on `output_topic` for each new joint state, from `answer(message, stamp_ns)`.

    `answer` runs in the answering thread: it must take the node's lock for shared state.
    """

    def __init__(
        self, node: Node, output_topic: str, answer: Callable[[JointState, int], float]
    ) -> None:
        """Subscribe, then create the publisher (the protocol's order), then start the thread."""
        self._node = node
        self._answer = answer
        group = PolledCallbackGroup()
        qos = QoSProfile(depth=LOCKSTEP_DEPTH)
        self._subscription = node.create_subscription(
            JointState, FEEDBACK_TOPIC, _never_called, qos, callback_group=group
        )
        self.publisher = node.create_publisher(Float64, output_topic, qos)
        self._guard = node.create_guard_condition(_never_called, callback_group=group)
        self._stop = threading.Event()
        self.last_stamp_ns = -1
        self.answered = 0
        self.repeated = 0
        self.error: str | None = None
        self._thread = threading.Thread(
            target=self._run, name=f'{node.get_name()}_lockstep', daemon=True
        )
        self._thread.start()

    def _run(self) -> None:
        context = self._node.context
        subscription, guard = self._subscription.handle, self._guard.handle
        context_handle: Any = context.handle
        try:
            with subscription, guard, context_handle:
                wait_set = new_wait_set(1, 1, context_handle)
                while not self._stop.is_set() and context.ok():
                    wait_set.clear_entities()
                    wait_set.add_subscription(subscription)
                    wait_set.add_guard_condition(guard)
                    wait_set.wait(_WAIT_TIMEOUT_NS)
                    self._take_all(subscription)
        except (RuntimeError, ValueError) as error:  # rcl errors, a refused value: reported
            if not self._stop.is_set() and context.ok():
                self.error = f'lockstep answering stopped: {error!r}'
                self._node.get_logger().error(self.error)

    def _take_all(self, subscription: Any) -> None:
        while not self._stop.is_set():
            taken = subscription.take_message(JointState, False)
            if taken is None:
                return
            message = taken[0]
            stamp = stamp_ns(message)
            if stamp <= self.last_stamp_ns:
                self.repeated += 1  # a republished joint state after a timeout
                continue
            self.last_stamp_ns = stamp
            value = self._answer(message, stamp)
            self._wait_for_reader()
            self.publisher.publish(Float64(data=value))
            self.answered += 1

    def _wait_for_reader(self) -> None:
        """Before the first answer: until the output publisher has matched a reader.

        The simulator publishes the t = 0 joint state once its reader has matched this
        publisher, but DDS matches the two ends one at a time. An answer published before this
        end has matched is lost (volatile), and the simulator's republication of the same stamp
        after its timeout is not answered again (a repeat): both would wait for ever. Seen under
        load: a lockstep demo whose generator had answered t = 0 once and ignored 110 repeats.
        """
        if self.answered:
            return
        deadline = time.monotonic() + MATCH_WAIT_S
        while (
            self.publisher.get_subscription_count() == 0
            and time.monotonic() < deadline
            and not self._stop.is_set()
        ):
            time.sleep(_MATCH_POLL_S)

    def stop(self) -> None:
        """End the thread (before the node is destroyed); idempotent."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._guard.trigger()
        self._thread.join(timeout=5.0)


class LockstepParticipant(Node):
    """A node that may answer the simulator's lockstep: its answerer, stopped before it ends.

    `_lockstep` is None until `start_lockstep`; `stop` (the `_cli.spin_node` hook, while the
    context is still valid) and `destroy_node` end the answering thread.
    """

    _lockstep: LockstepAnswerer | None = None

    def start_lockstep(
        self, output_topic: str, answer: Callable[[JointState, int], float]
    ) -> None:
        """Start answering on `output_topic`: last in `__init__`, its thread answers at once."""
        self._lockstep = LockstepAnswerer(self, output_topic, answer)

    def stop(self) -> None:
        """End the lockstep answering thread, if any (the `_cli.spin_node` hook)."""
        if self._lockstep is not None:
            self._lockstep.stop()

    def destroy_node(self) -> None:
        """Stop the lockstep thread first, if `stop` has not."""
        self.stop()
        super().destroy_node()
