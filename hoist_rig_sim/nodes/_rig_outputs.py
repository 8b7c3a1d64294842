"""The simulator's outputs on ROS: serialized templates, published (and recorded) as bytes.

`RosOutputs` is the engine's `hoist_rig_sim.rig.interfaces.Outputs` for the `rig_simulator`
node: each sample's fields are written into a serialized template of its message and the bytes
published, and the same bytes go into the simulator's own bag (record.bag_path). `raw_take`
gives the engine its command takes from subscriptions that no executor runs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import struct
import time
from typing import Any

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from hoist_rig_sim import topics
from hoist_rig_sim.nodes._serialized import SerializedTemplate, zero_padding
from hoist_rig_sim.rclpy_internals import RCLError
from hoist_rig_sim.rig import RigSample, RigSimulation, RopeSnapshot
from hoist_rig_sim.rig.bag_sink import BagSink
from hoist_rig_sim.rig.pacing import NS_PER_S
from hoist_rig_sim.rig.rope_view import RopeView

# The rope-state array (topics.py): these entries, then q_1..q_n, q_dot_1..q_dot_n, f_1..f_n,
# then the fault (rig.engine FAULT_CODES) and the stamp (s) of the sample it latched at.
ROPE_STATE_HEAD = topics.ROPE_STATE_HEAD
ROPE_STATE_TAIL = ('fault', 'fault_stamp')

# A noise-free sensor has variance 0, which sensor_msgs/Imu reads as "covariance unknown":
# the published diagonal is never below this ((m/s^2)^2, a standard deviation of 1 um/s^2).
MIN_ACCELERATION_VARIANCE = 1e-12
# Published as serialized bytes with these fields written per sample (see _serialized.py).
IMU_FIELDS = (
    ('header.stamp.sec', 'i'),
    ('header.stamp.nanosec', 'I'),
    ('linear_acceleration.x', 'd'),
    ('linear_acceleration.y', 'd'),
    ('linear_acceleration.z', 'd'),
)
CLOCK_FIELDS = (('clock.sec', 'i'), ('clock.nanosec', 'I'))
JOINT_FIELDS = (
    ('header.stamp.sec', 'i'),
    ('header.stamp.nanosec', 'I'),
    ('position[0]', 'd'),
    ('velocity[0]', 'd'),
    ('effort[0]', 'd'),
)
WRITER_HISTORY_S = 5.0  # s of each published stream a reliable writer keeps for a slow reader
STATE_HISTORY_DEPTH = 500  # joint and rope state: 5 s at the default 100 Hz (10 s at 50 Hz)
WARNING_INTERVAL_NS = 2 * NS_PER_S  # publish failures are warned about at most this often
_CDR_DOUBLE = {b'\x00\x01': struct.Struct('<d'), b'\x00\x00': struct.Struct('>d')}


def imu_history_depth(rate: float) -> int:
    """Keep-last depth of the IMU writer: WRITER_HISTORY_S at `rate` (Hz), 500 .. 50 000."""
    return min(50_000, max(STATE_HISTORY_DEPTH, round(WRITER_HISTORY_S * rate)))


def published_qos(imu_rate: float) -> dict[str, QoSProfile]:
    """The QoS of each output (msg_docs), also written into the simulator's own bag.

    Reliable writers keep WRITER_HISTORY_S of each stream: a subscriber's acknowledgements may
    stall on a loaded machine, and a writer history shorter than the stall overwrites samples
    it never delivered (a recorder lost joint states with 10, and with 1 s under load average
    6). Memory: about 2 MB for the IMU at 1 kHz. rclpy's time source subscribes to /clock best
    effort, depth 1. The applied inputs are never published: the bag gives them the states'.
    """
    reliable = QoSProfile(depth=STATE_HISTORY_DEPTH)
    return {
        topics.IMU: QoSProfile(depth=imu_history_depth(imu_rate)),
        topics.JOINT_STATES: reliable,
        topics.ROPE_STATE: reliable,
        topics.APPLIED_INPUTS: reliable,
        topics.CLOCK: QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
    }


def rope_state_labels(modes: int) -> tuple[str, ...]:
    """Names of the entries of the rope-state array, in order, for n = modes."""
    index = range(1, modes + 1)
    return (
        *ROPE_STATE_HEAD,
        *(f'q_{i}' for i in index),
        *(f'q_dot_{i}' for i in index),
        *(f'f_{i}' for i in index),
        *ROPE_STATE_TAIL,
    )


def nobody() -> bool:
    return False


def template(message: Any, fields: tuple[tuple[str, str], ...]) -> SerializedTemplate | None:
    """A serialized template of `message`, or None where the encoding is not CDR LE."""
    try:
        return SerializedTemplate(message, fields)
    except ValueError:
        return None


def raw_take(subscription: Subscription) -> Any:
    """A take callable for CommandGate: the next Float64 as (value, message info), or None.

    A raw take (the CDR bytes, no Python message built) and one struct read of the double: a
    flood of commands costs a few microseconds each.
    """
    handle = subscription.handle

    def take() -> tuple[float, Mapping[str, Any]] | None:
        with handle:
            taken = handle.take_message(Float64, True)
        if taken is None:
            return None
        data, info = taken
        decoder = _CDR_DOUBLE.get(bytes(data[:2]))
        if decoder is None or len(data) < 12:  # not plain CDR: let rclpy decode it
            return deserialize_message(data, Float64).data, dict(info)
        return decoder.unpack_from(data, 4)[0], dict(info)

    return take


# What the simulator's own bag (record.bag_path) may hold, under the full names of the topics.
RECORDED_TOPICS = (
    topics.IMU, topics.JOINT_STATES, topics.ROPE_STATE, topics.CLOCK, topics.APPLIED_INPUTS,
)  # fmt: skip


def full_topic_name(node: Node, topic: str) -> str:
    """The full name of the rig's `topic` (a root name, topics.py) in `node`'s namespace."""
    return node.resolve_topic_name(topics.relative(topic))


class RosOutputs:
    """The engine's outputs: serialized messages published as bytes, and recorded if asked.

    Every message is rendered once as CDR bytes; the same bytes are published and (with a
    bag) queued for the writer thread. A middleware failure to publish loses that one message
    and never stops the rig: it is counted and warned about at most every 2 s.
    """

    def __init__(
        self,
        node: Node,
        rig: RigSimulation,
        *,
        frame_id: str,
        joint_name: str,
        sim_time: bool,
        lockstep: bool,
        bag: BagSink | None,
    ) -> None:
        """Create the publishers (QoS as documented) and the message templates."""
        self._node = node
        self._bag = bag
        self.publish_failures = 0
        self.rope_view: RopeView | None = None  # the latest rope snapshot, for the markers
        self.rope_view_wanted: Callable[[], bool] = nobody
        self._warning_ns = -WARNING_INTERVAL_NS
        qos = published_qos(rig.config.accelerometer.rate)
        # The rig's topics are relative names (topics.py): a namespace moves the whole rig.
        self._full_names = {topic: full_topic_name(node, topic) for topic in RECORDED_TOPICS}
        relative = topics.relative
        self._imu_publisher = node.create_publisher(Imu, relative(topics.IMU), qos[topics.IMU])
        self._joint_publisher = node.create_publisher(
            JointState, relative(topics.JOINT_STATES), qos[topics.JOINT_STATES]
        )
        self._rope_publisher = node.create_publisher(
            Float64MultiArray, relative(topics.ROPE_STATE), qos[topics.ROPE_STATE]
        )
        self._clock_publisher: Publisher | None = None
        if sim_time:
            self._clock_publisher = node.create_publisher(
                ClockMessage, topics.CLOCK, qos[topics.CLOCK]
            )
        self._imu_handle = self._imu_publisher.handle
        self._joint_handle = self._joint_publisher.handle
        self._rope_handle = self._rope_publisher.handle
        self._clock_handle = (
            None if self._clock_publisher is None else self._clock_publisher.handle
        )
        self.configure(rig, frame_id=frame_id, joint_name=joint_name)

    @property
    def joint_publisher(self) -> Publisher:
        """The joint-state publisher (the lockstep handshake counts its subscribers)."""
        return self._joint_publisher

    def configure(self, rig: RigSimulation, *, frame_id: str, joint_name: str) -> None:
        """Templates and reused messages for this rig (at start and after a rebuild)."""
        imu = Imu()
        imu.header.frame_id = frame_id
        imu.orientation_covariance[0] = -1.0
        imu.angular_velocity_covariance[0] = -1.0
        imu.linear_acceleration_covariance = [
            max(value, MIN_ACCELERATION_VARIANCE) if k % 4 == 0 else value
            for k, value in enumerate(rig.linear_acceleration_covariance)
        ]
        self._imu = imu
        self._imu_bytes = template(imu, IMU_FIELDS)
        self._clock_message = ClockMessage()
        self._clock_bytes = template(self._clock_message, CLOCK_FIELDS)
        self._joint = JointState(name=[joint_name], position=[0.0], velocity=[0.0], effort=[0.0])
        self._joint_bytes = template(self._joint, JOINT_FIELDS)
        self._rope = _Float64ArrayTemplate(rope_state_labels(rig.config.rig.model.modes))
        self._sensor_distance = rig.config.rig.sensor.distance_above_car
        self._applied = _Float64ArrayTemplate(topics.APPLIED_INPUTS_LAYOUT)

    def imu(self, stamp_ns: int, measured: Sequence[float]) -> None:
        """One accelerometer sample."""
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        if self._imu_bytes is not None:
            data = self._imu_bytes.render((sec, nanosec, *measured))
        else:
            imu = self._imu
            imu.header.stamp.sec, imu.header.stamp.nanosec = sec, nanosec
            acceleration = imu.linear_acceleration
            acceleration.x, acceleration.y, acceleration.z = measured
            data = serialize_message(imu)
        self._send(self._imu_handle, topics.IMU, stamp_ns, data)

    def joint_state(
        self,
        stamp_ns: int,
        position: float,
        velocity: float,
        effort: float,
        *,
        record: bool = True,
    ) -> None:
        """The sheave joint (`record` False: published only, a repeated stamp)."""
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        if self._joint_bytes is not None:
            data = self._joint_bytes.render((sec, nanosec, position, velocity, effort))
        else:
            joint = self._joint
            joint.header.stamp.sec, joint.header.stamp.nanosec = sec, nanosec
            joint.position = [position]
            joint.velocity = [velocity]
            joint.effort = [effort]
            data = serialize_message(joint)
        self._send(self._joint_handle, topics.JOINT_STATES, stamp_ns, data, record=record)

    def rope_state(
        self, stamp_ns: int, sample: RigSample, rope: RopeSnapshot, fault: tuple[int, float]
    ) -> None:
        """The rope-state array (layout in msg_docs), the fault (code, stamp s) last."""
        head = (
            stamp_ns / NS_PER_S,
            sample.time,
            sample.length,
            sample.speed,
            sample.acceleration,
            sample.jerk,
            sample.excitation,
            sample.excitation_velocity,
            sample.excitation_acceleration,
            sample.motor_setpoint,
            sample.exciter_command,
            rope.sensor_displacement,
            sample.transverse_acceleration,
            rope.top_tension_change,
            rope.energy,
        )
        tail = (*rope.q, *rope.q_dot, *rope.natural_frequencies, *fault)
        data = self._rope.render((*head, *tail))
        self._send(self._rope_handle, topics.ROPE_STATE, stamp_ns, data)
        self.rope_view = RopeView(
            stamp_ns,
            sample.length,
            sample.excitation,
            rope.q,
            self._sensor_distance,
            rope.sensor_displacement,
        )

    def rope_state_wanted(self) -> bool:
        """A rope-state reader or a markers viewer is matched, or the bag records the state.

        Else the snapshot is not computed at all.
        """
        return (
            self._bag is not None
            or self._rope_publisher.get_subscription_count() > 0
            or self.rope_view_wanted()
        )

    def clock(self, stamp_ns: int, *, record: bool = True) -> None:
        """/clock (only created on simulated time); `record` as for joint_state."""
        if self._clock_handle is None:
            return
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        if self._clock_bytes is not None:
            data = self._clock_bytes.render((sec, nanosec))
        else:
            self._clock_message.clock.sec, self._clock_message.clock.nanosec = sec, nanosec
            data = serialize_message(self._clock_message)
        self._send(self._clock_handle, topics.CLOCK, stamp_ns, data, record=record)

    def applied_inputs(
        self, stamp_ns: int, motor_setpoint: float, exciter_command: float, command_age: float
    ) -> None:
        """The inputs of the sample: into the bag only (no topic is published)."""
        if self._bag is not None:
            data = self._applied.render(
                (stamp_ns / NS_PER_S, motor_setpoint, exciter_command, command_age)
            )
            self._bag.put(self._full_names[topics.APPLIED_INPUTS], stamp_ns, data)

    def _send(
        self, handle: Any, topic: str, stamp_ns: int, data: bytes, *, record: bool = True
    ) -> None:
        """Record and publish serialized bytes (`Publisher.publish` without its type checks)."""
        if self._bag is not None and record:
            self._bag.put(self._full_names[topic], stamp_ns, data)
        try:
            with handle:
                handle.publish_raw(data)
        except RCLError as error:  # e.g. a reliable writer whose history a stalled reader holds
            self.publish_failures += 1
            now_ns = time.monotonic_ns()
            if now_ns - self._warning_ns >= WARNING_INTERVAL_NS:
                self._warning_ns = now_ns
                self._node.get_logger().warning(
                    f'publishing on {self._full_names[topic]} failed '
                    f'({self.publish_failures} failures so far): '
                    f'{error}'
                )


class _Float64ArrayTemplate:
    """A Float64MultiArray of fixed labels as CDR bytes: its doubles are the buffer's end.

    The applied inputs (topics.APPLIED_INPUTS_LAYOUT) and the rope state (rope_state_labels):
    one dimension labelled with the entries joined by commas, the data written in place.
    """

    def __init__(self, layout: Sequence[str]) -> None:
        """Serialize the message once with `layout` and check where its data lies."""
        message = Float64MultiArray(data=[0.0] * len(layout))
        message.layout.dim = [
            MultiArrayDimension(label=','.join(layout), size=len(layout), stride=len(layout))
        ]
        self._buffer = bytearray(zero_padding(serialize_message(message), message))
        self._offset = len(self._buffer) - 8 * len(layout)
        little = bytes(self._buffer[:2]) == b'\x00\x01'
        self._pack = struct.Struct(('<' if little else '>') + 'd' * len(layout)).pack_into
        self._pack(self._buffer, self._offset, *(range(1, len(layout) + 1)))
        check = deserialize_message(bytes(self._buffer), Float64MultiArray)
        if list(check.data) != [float(i) for i in range(1, len(layout) + 1)]:
            raise RuntimeError('the Float64MultiArray buffer does not end with its data')

    def render(self, values: Sequence[float]) -> bytes:
        """The message with `values` as its data (as many as the layout has entries)."""
        self._pack(self._buffer, self._offset, *values)
        return bytes(self._buffer)
