"""`mcap_recorder`: records the rig's topics into a rosbag2 bag with MCAP storage.

Subscribes to each topic of `topics` as soon as a publisher of it appears (with the publisher's
reliability, so best-effort topics such as /clock are received too), takes the messages as
serialised CDR and writes them with their receive time on the node clock. The bag is finished
when the node stops (SIGINT); `ros2 bag info`, Foxglove and PlotJuggler read it.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
import importlib
from pathlib import Path
import sys

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from hoist_rig_sim import topics
from hoist_rig_sim.nodes import _diagnostics as diag
from hoist_rig_sim.nodes._cli import parse_node_arguments, spin_node
from hoist_rig_sim.nodes._params import ParameterSpec, declare_parameters, parameters_help
from hoist_rig_sim.recording import BagWriter, RecordingError

NODE_NAME = 'mcap_recorder'
RIG_TOPICS = list(topics.RIG_TOPICS)
DISCOVERY_PERIOD_S = 0.2
QUEUE_DEPTH = 10000  # 10 s of the 1 kHz IMU stream: rides out a busy executor

PARAMETERS = (
    ParameterSpec(
        'bag_path',
        '',
        'folder of the new bag; empty = bags/rig_YYYYmmdd-HHMMSS under the working directory',
        read_only=True,
    ),
    ParameterSpec('topics', RIG_TOPICS, 'topics to record (string array)', read_only=True),
)
DESCRIPTION = (
    'Records the rig topics into a new rosbag2 bag with MCAP storage; stop it with Ctrl-C\n'
    '(SIGINT) to finish the bag. It refuses to overwrite an existing bag.'
)


def default_bag_path() -> Path:
    """bags/rig_<local time> under the working directory."""
    return Path('bags') / datetime.now().strftime('rig_%Y%m%d-%H%M%S')


def message_class(msgtype: str) -> type:
    """The Python class of 'pkg/msg/Type'."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


class McapRecorder(Node):
    """Subscribes to the wanted topics as they appear and writes everything to one bag."""

    def __init__(self, **node_options: object) -> None:
        super().__init__(NODE_NAME, **node_options)  # type: ignore[arg-type]
        declare_parameters(self, PARAMETERS)
        path = self.get_parameter('bag_path').value or str(default_bag_path())
        self._wanted = list(self.get_parameter('topics').value)
        self._bag = BagWriter(path)
        self._recorded: dict[str, Subscription] = {}
        self._diagnostics = diag.create_diagnostics_publisher(self)
        self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.create_timer(diag.DIAGNOSTICS_PERIOD_S, self._on_diagnostics)
        self.get_logger().info(f'recording {len(self._wanted)} topics into {path}')

    def _discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher now."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._wanted and topic not in self._recorded:
                self._subscribe(topic, types[0])

    def _subscribe(self, topic: str, msgtype: str) -> None:
        publishers = self.get_publishers_info_by_topic(topic)
        hashes = {str(info.topic_type_hash) for info in publishers}
        hashes = {h for h in hashes if h.startswith('RIHS01_')}  # rosbag2 skips unset hashes
        try:
            self._bag.add_topic(
                topic,
                msgtype,
                offered_qos=[info.qos_profile for info in publishers],
                type_hash=hashes.pop() if len(hashes) == 1 else None,
            )
        except RecordingError as error:
            self.get_logger().error(str(error))
            self._wanted.remove(topic)
            return
        best_effort = any(
            info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for info in publishers
        )
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=QUEUE_DEPTH,
            reliability=ReliabilityPolicy.BEST_EFFORT
            if best_effort
            else ReliabilityPolicy.RELIABLE,
        )
        self._recorded[topic] = self.create_subscription(
            message_class(msgtype),
            topic,
            lambda data, t=topic: self._bag.write(t, self.get_clock().now().nanoseconds, data),
            qos,
            raw=True,
        )

    def _on_diagnostics(self) -> None:
        values: dict[str, object] = {'bag': self._bag.path}
        values.update({f'messages {topic}': self._bag.counts[topic] for topic in self._wanted})
        missing = [topic for topic in self._wanted if topic not in self._recorded]
        level, message = (
            (diag.WARN, f'no publisher yet: {missing}')
            if missing
            else (
                diag.OK,
                'recording',
            )
        )
        diag.publish_status(
            self, self._diagnostics, diag.diagnostic_status(self, level, message, values)
        )

    def destroy_node(self) -> None:
        """Finish the bag, then tear the node down."""
        self._bag.close()
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim mcap_recorder`."""
    _, ros_args = parse_node_arguments(
        argv, description=DESCRIPTION, epilog=parameters_help(PARAMETERS)
    )
    return spin_node(McapRecorder, ros_args)


if __name__ == '__main__':
    sys.exit(main())
