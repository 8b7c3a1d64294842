"""A node's output published by a thread of its own at absolute deadlines (wall clock).

An rclpy timer costs one executor callback per output (about 0.5 ms of CPU on a slow machine,
so a 1 kHz timer cannot keep up there). `PacedOutput` instead runs one thread that sleeps until
output k is due at

    deadline(k) = anchor (monotonic) + k / rate,    stamp(k) = anchor (system time) + k / rate

(`hoist_rig_sim.rig.pacing.SampleClock`: never accumulated, so a late output does not delay
the next ones), takes the pending joint states itself by raw takes from a subscription that no
executor runs (`PolledCallbackGroup`), computes the value at stamp(k) and publishes it as
serialized bytes. Outputs whose deadline passed while the thread could not run are skipped,
not caught up: after a stall the next output is the latest due one, at its own stamp, and the
stall shows as one long interval between outputs.
"""

from __future__ import annotations

from collections.abc import Callable
import struct
import threading
import time
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hoist_rig_sim.nodes._polled import PolledCallbackGroup
from hoist_rig_sim.nodes._serialized import SerializedTemplate
from hoist_rig_sim.realtime import name_os_thread, share_gil_promptly
from hoist_rig_sim.rig.engine import SystemClock
from hoist_rig_sim.rig.pacing import SampleClock

__all__ = ['PacedOutput', 'joint_velocity', 'latest_due']

OS_THREAD_NAME = 'output_thread'  # top -H, /proc/<pid>/task/*/comm
_CDR_LE = b'\x00\x01'
_U32 = struct.Struct('<I')
_F64 = struct.Struct('<d')


def _never_called(*_args: object) -> None:
    """The callback of a subscription that no executor runs."""


def joint_velocity(data: bytes) -> float | None:
    """velocity[0] of a serialized sensor_msgs/JointState, None if it has no velocity.

    Reads plain little-endian CDR (XCDR1) directly: header (stamp, frame_id), name[],
    position[], then velocity[]; alignment counts from the end of the 4-byte encapsulation.
    Any other encoding is deserialized by rclpy.
    """
    if bytes(data[:2]) != _CDR_LE:
        velocity = deserialize_message(bytes(data), JointState).velocity
        return float(velocity[0]) if len(velocity) else None
    position = 8  # stamp: sec, nanosec
    position = _after_string(data, position)  # header.frame_id
    names = _U32.unpack_from(data, 4 + _aligned(position, 4))[0]
    position = _aligned(position, 4) + 4
    for _ in range(names):
        position = _after_string(data, _aligned(position, 4))
    positions = _U32.unpack_from(data, 4 + _aligned(position, 4))[0]
    position = _aligned(position, 4) + 4
    if positions:
        position = _aligned(position, 8) + 8 * positions
    velocities = _U32.unpack_from(data, 4 + _aligned(position, 4))[0]
    if not velocities:
        return None
    position = _aligned(_aligned(position, 4) + 4, 8)
    return float(_F64.unpack_from(data, 4 + position)[0])


def _aligned(position: int, alignment: int) -> int:
    return (position + alignment - 1) // alignment * alignment


def _after_string(data: bytes, position: int) -> int:
    """Position after the CDR string at `position` (4-aligned): its length, then its bytes."""
    length = _U32.unpack_from(data, 4 + position)[0]
    return position + 4 + length


def latest_due(clock: SampleClock, index: int, now_ns: int) -> int:
    """The last output index at or after `index` whose deadline is not after now_ns.

    `index` itself is due (its deadline <= now_ns); the ones between it and the result were
    missed and are skipped.
    """
    late = int((now_ns - clock.deadline_ns(index)) // clock.wall_period_ns)
    due = index + max(late, 0)
    while due > index and clock.deadline_ns(due) > now_ns:
        due -= 1
    while clock.deadline_ns(due + 1) <= now_ns:
        due += 1
    return due


class PacedOutput:
    """Publish `value_at(stamp_ns, velocity)` as Float64 every 1 / rate, from its own thread.

    `value_at` runs in the output thread with the stamp (ns, system time) of the output and
    velocity[0] of the latest joint state taken since the last output (None if none came): it
    must take the node's lock for shared state. `on_output(monotonic_ns)` follows each publish.
    """

    def __init__(
        self,
        node: Node,
        *,
        rate: float,
        output_topic: str,
        feedback_topic: str,
        qos: QoSProfile,
        value_at: Callable[[int, float | None], float],
        on_output: Callable[[int], None],
    ) -> None:
        """Create the subscription and the publisher (not started: call `start`)."""
        self._node = node
        self._value_at = value_at
        self._on_output = on_output
        self._clock = SampleClock(rate=rate, real_time_factor=1.0)
        self._subscription = node.create_subscription(
            JointState, feedback_topic, _never_called, qos, callback_group=PolledCallbackGroup()
        )
        self.publisher = node.create_publisher(Float64, output_topic, qos)
        try:
            self._template: SerializedTemplate | None = SerializedTemplate(
                Float64(), (('data', 'd'),)
            )
        except ValueError:  # not little-endian CDR: published as messages
            self._template = None
        self._stop = threading.Event()
        self.skipped = 0  # due outputs never published (the thread could not run in time)
        self.error: str | None = None
        self._thread = threading.Thread(
            target=self._run, name=f'{node.get_name()}_output', daemon=True
        )

    def start(self) -> None:
        """Start the output thread; the first output is due at once."""
        self._thread.start()

    def _run(self) -> None:
        name_os_thread(OS_THREAD_NAME)
        share_gil_promptly()
        subscription, publisher = self._subscription.handle, self.publisher.handle
        clock, sleep = self._clock, SystemClock().sleep
        clock.anchor(index=0, monotonic_ns=time.monotonic_ns(), stamp_ns=time.time_ns())
        index = 0
        try:
            while not self._stop.is_set():
                now_ns = time.monotonic_ns()
                wait_ns = clock.deadline_ns(index) - now_ns
                if wait_ns > 0:
                    sleep(wait_ns, self._stop)  # the stepping engine's: stop cuts it short
                    continue
                due = latest_due(clock, index, now_ns)
                self.skipped += due - index
                index = due
                velocity = self._take_joint_states(subscription)
                value = self._value_at(clock.stamp_ns(index), velocity)
                self._publish(publisher, value)
                self._on_output(time.monotonic_ns())
                index += 1
        except Exception as error:  # rcl errors, a refused value: reported, not hidden
            if not self._stop.is_set() and self._node.context.ok():
                self.error = f'the output thread stopped: {error!r}'
                self._node.get_logger().error(self.error)

    def _publish(self, publisher: Any, value: float) -> None:
        if self._template is None:
            self.publisher.publish(Float64(data=value))
            return
        with publisher:
            publisher.publish_raw(self._template.render((value,)))

    @staticmethod
    def _take_joint_states(subscription: Any) -> float | None:
        """Take every pending joint state; velocity[0] of the latest with one, or None."""
        velocity = None
        with subscription:
            while (taken := subscription.take_message(JointState, True)) is not None:
                latest = joint_velocity(taken[0])
                if latest is not None:
                    velocity = latest
        return velocity

    def stop(self) -> None:
        """End the thread (before the node is destroyed); idempotent."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
