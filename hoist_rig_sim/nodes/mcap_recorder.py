"""`mcap_recorder`: records the rig's topics into a rosbag2 bag with MCAP storage.

Subscribes to each topic of `topics` as soon as a publisher of it appears (with the publishers'
reliability and durability, as rosbag2 adapts its request to the offers) and takes the messages
itself, serialised, in a loop on its own thread: no executor callback per message. Each message
is written with its receive time (the middleware's reception stamp, or the node clock with
`use_sim_time`, as rosbag2) into a BagWriter, whose own thread compresses and writes.

Loss is never silent and never false: it is what a publisher sent and the bag does not have,
counted per publisher from the publication sequence numbers (recording.loss.TopicLedger). A gap
in the IMU's header stamps (exactly 1/rate apart) whose numbers run on is a gap, counted with
its cause (the rig reported itself paused, a restarted rig, another publisher). Both are
reported in /diagnostics, warned about while recording, written into the bag's custom_data and
summarised at the exit.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
import importlib
from pathlib import Path
import sys
import threading
import time
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription

from hoist_rig_sim import topics
from hoist_rig_sim.errors import ParameterError
from hoist_rig_sim.files import check_output_folder
from hoist_rig_sim.nodes import _diagnostics as diag
from hoist_rig_sim.nodes._cli import parse_node_arguments, spin_node
from hoist_rig_sim.nodes._parameter_collector import ParameterCollector
from hoist_rig_sim.nodes._params import declare_parameters, parameters_help
from hoist_rig_sim.nodes._polled import PolledCallbackGroup
from hoist_rig_sim.nodes._recorder_parameters import (
    DESCRIPTION,
    PARAMETERS,
    requested_qos,
)
from hoist_rig_sim.rclpy_internals import RCLError
from hoist_rig_sim.realtime import schedule_calling_thread, share_gil_promptly
from hoist_rig_sim.recording import BagWriter, RecordingError
from hoist_rig_sim.recording.loss import StampGaps, TopicLedger, cdr_header_stamp_ns
from hoist_rig_sim.recording.loss_report import gap_text, loss_report, loss_text, stamp_figures
from hoist_rig_sim.recording.matched import MatchedPublishers

NODE_NAME = 'mcap_recorder'
IMU_TOPIC = topics.IMU
DIAGNOSTICS_TOPIC = topics.DIAGNOSTICS
PAUSED_MESSAGE = 'paused'  # how rig_simulator's diagnostics status says it is paused
DISCOVERY_PERIOD_S = 0.2
GID_SIZE = 16  # bytes of a publisher GID that rmw_fastrtps fills (message info and graph alike)
UNKNOWN_NAME = '_NODE_NAME_UNKNOWN_'  # rmw's name of a node not discovered yet
PAUSE_REPORTS_KEPT = 1000  # per node: the last 1000 s of 1 Hz diagnostics
TAKE_PERIOD_S = 0.005  # the take loop drains every subscription this often (no busy loop)


def default_bag_path() -> Path:
    """bags/rig_<local time> under the working directory."""
    return Path('bags') / datetime.now().strftime('rig_%Y%m%d-%H%M%S')


def message_class(msgtype: str) -> type:
    """The Python class of 'pkg/msg/Type'."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _ignored(message: object) -> None:
    """The callback of a polled subscription: never called."""


@dataclass
class RecordedTopic:
    """One recorded topic: its subscription and its ledger of what was sent, received, lost."""

    name: str
    msgtype: str
    subscription: Subscription
    message_class: type
    ledger: TopicLedger
    matched: MatchedPublishers  # Jazzy: publishers told apart by the matched count (no ids)
    received: int = 0
    warned_lost: int = 0
    warned_gaps: int = 0

    @property
    def lost(self) -> int:
        """Messages a publisher sent that the bag does not have."""
        return self.ledger.lost

    @property
    def stamps(self) -> StampGaps | None:
        """The stamp figures of a stamped topic (the IMU), else None."""
        return stamp_figures(self.ledger)


class McapRecorder(Node):
    """Subscribes to the wanted topics as they appear and writes everything to one bag."""

    def __init__(self, **node_options: Any) -> None:
        # Before Node.__init__: rclpy destroys a node whose construction failed, at shutdown.
        self._recording = False
        super().__init__(NODE_NAME, **node_options)
        declare_parameters(self, PARAMETERS)
        value = self._value
        path = value('bag_path') or str(default_bag_path())
        check_output_folder(path, option='bag_path', new=True)  # one line, before any work
        self._wanted = [self._full_name(topic) for topic in value('topics')]
        self._imu_topic = self._full_name(topics.relative(IMU_TOPIC))
        self._imu_rate = float(value('imu.rate'))
        self._fail_on_loss = bool(value('fail_on_loss'))
        self._queue_depth = int(value('queue_depth'))
        self._thread_priority = int(value('thread_priority'))
        self.scheduling = 'normal'
        self._sim_time = bool(value('use_sim_time'))
        context: dict[str, object] = {
            f'parameters.{self.get_fully_qualified_name()}': {
                spec.name: value(spec.name) for spec in PARAMETERS
            },
            'recording.complete': False,
            'loss.sequence_numbers': 'not yet known',
        }
        if value('scenario'):
            context['scenario'] = value('scenario')
        self._bag = BagWriter(
            path,
            metadata_version=int(value('metadata_version')),  # type: ignore[arg-type]
            compression=value('compression'),
            split_size=int(value('split.max_size')),
            split_duration_s=float(value('split.max_duration')),
            custom_data=context,
        )
        self.exit_code = 0
        self._recorded: dict[str, RecordedTopic] = {}
        self._lock = threading.Lock()  # guards _recorded against the take loop
        self._sequence_kind = 'not yet known'
        self._failure: str | None = None
        self._stop = threading.Event()
        self._publisher_names: dict[bytes, str] = {}  # GID -> node (full name)
        self._single_names: dict[str, str] = {}  # topic -> the node of its single publisher
        self._offers_checked: set[bytes] = set()
        self._paused_reports: dict[str, list[int]] = {}  # status name -> receive times (ns)
        self._diagnostic_array = message_class(topics.MESSAGE_TYPES[DIAGNOSTICS_TOPIC])
        self._collector = ParameterCollector(self, self._store_parameters)
        self._diagnostics = diag.create_diagnostics_publisher(self)
        self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.create_timer(diag.DIAGNOSTICS_PERIOD_S, self._on_diagnostics)
        self._thread = threading.Thread(target=self._take_loop, name='take', daemon=True)
        self._thread.start()
        self._recording = True
        self.get_logger().info(f'recording {len(self._wanted)} topics into {path}')

    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _full_name(self, topic: str) -> str:
        """`topic` resolved in this node's namespace (and remapped), or ParameterError."""
        try:
            return self.resolve_topic_name(topic)
        except RCLError as error:
            raise ParameterError('topics', f'topics: {topic!r}: {error}') from None

    # -- discovery (executor thread) ------------------------------------------------------

    def _discover(self) -> None:
        """Subscribe to every wanted topic once it has a publisher; follow its publishers.

        As rosbag2: a topic is subscribed when its first publisher appears, with the QoS its
        publishers offer (a topic that only has subscribers yet waits). Every node publishing a
        recorded topic other than /diagnostics (e.g. a second recorder) is asked for its
        parameters; on the global /clock only the nodes of this recorder's namespace (the rig's),
        not those of rigs in other namespaces.
        """
        for topic, types in self.get_topic_names_and_types():
            if topic in self._wanted and topic not in self._recorded:
                publishers = self.get_publishers_info_by_topic(topic)
                if publishers:
                    self._subscribe(topic, types[0], publishers)
        own = self.get_fully_qualified_name()
        nodes: set[str] = set()  # of the run: each asked for its parameters once per pass
        for recorded in list(self._recorded.values()):
            publishers = self.get_publishers_info_by_topic(recorded.name)
            self._learn_publishers(recorded.name, publishers)
            self._warn_new_offers(recorded, publishers)
            if recorded.name == DIAGNOSTICS_TOPIC:
                continue  # every node publishes it: one that publishes nothing else is no part
            rig_only = recorded.name in topics.GLOBAL_TOPICS
            for info in publishers:
                name = _node_name(info)
                if rig_only and info.node_namespace != self.get_namespace():
                    continue
                if name != own and not info.node_name.startswith('_'):
                    nodes.add(name)
        for name in sorted(nodes):
            self._collector.visit(name)

    def _learn_publishers(self, topic: str, publishers: Sequence[Any]) -> None:
        """Remember which node each publisher GID belongs to (the ledger names publishers)."""
        named = [info for info in publishers if not info.node_name.startswith(UNKNOWN_NAME)]
        for info in named:
            self._publisher_names[bytes(info.endpoint_gid)[:GID_SIZE]] = _node_name(info)
        if len(publishers) == 1 and named:
            self._single_names[topic] = _node_name(named[0])

    def _publisher_ids(self, topic: str) -> list[bytes]:
        """The GIDs of the topic's publishers in the graph, its nodes learnt (take thread)."""
        publishers = self.get_publishers_info_by_topic(topic)
        self._learn_publishers(topic, publishers)
        return [bytes(info.endpoint_gid) for info in publishers]

    def _publisher_name(self, topic: str, key: bytes) -> str:
        """The node of a publisher key (b'': the topic's single publisher); asks the graph once."""
        if not key:
            return self._single_names.get(topic, 'unknown')
        if key[:GID_SIZE] not in self._publisher_names:
            self._learn_publishers(topic, self.get_publishers_info_by_topic(topic))
        return self._publisher_names.get(key[:GID_SIZE], 'unknown')

    def _warn_new_offers(self, recorded: RecordedTopic, publishers: Sequence[Any]) -> None:
        """A publisher whose offer the subscription does not match is said so, as rosbag2 does."""
        requested = recorded.subscription.qos_profile
        for info in publishers:
            gid = bytes(info.endpoint_gid)
            if gid in self._offers_checked:
                continue
            self._offers_checked.add(gid)
            offered = info.qos_profile
            if (
                requested.reliability == ReliabilityPolicy.RELIABLE
                and offered.reliability != ReliabilityPolicy.RELIABLE
            ) or (
                requested.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and offered.durability != DurabilityPolicy.TRANSIENT_LOCAL
            ):
                self.get_logger().warning(
                    f'{recorded.name}: {_node_name(info)} offers {offered.reliability.name} '
                    f'{offered.durability.name}, the recording subscribed '
                    f'{requested.reliability.name} {requested.durability.name} (to the first '
                    'publishers): its messages are not recorded'
                )

    def _paused_between(self, node: str, since_ns: int, until_ns: int) -> bool:
        """Whether `node`'s diagnostics said `paused` between two receive times (ns)."""
        for name in (node.lstrip('/'), node.rsplit('/', 1)[-1]):
            if any(since_ns <= t <= until_ns for t in self._paused_reports.get(name, ())):
                return True
        return False

    def _note_diagnostics(self, data: bytes, received_ns: int) -> None:
        """Remember when a node's diagnostics status said it was paused (the IMU's gaps)."""
        array: Any = deserialize_message(data, self._diagnostic_array)
        for status in array.status:
            if status.message.startswith(PAUSED_MESSAGE):
                reports = self._paused_reports.setdefault(status.name.lstrip('/'), [])
                reports.append(received_ns)
                del reports[:-PAUSE_REPORTS_KEPT]

    def _store_parameters(self, node: str, values: dict[str, object]) -> None:
        self._bag.update_custom_data({f'parameters.{node}': values})

    def _subscribe(self, topic: str, msgtype: str, publishers: Sequence[Any]) -> None:
        hashes = {str(info.topic_type_hash) for info in publishers}
        hashes = {h for h in hashes if h.startswith('RIHS01_')}  # rosbag2 skips unset hashes
        try:
            cls = message_class(msgtype)
            self._bag.add_topic(
                topic,
                msgtype,
                offered_qos=[info.qos_profile for info in publishers],
                type_hash=hashes.pop() if len(hashes) == 1 else None,
            )
        except (RecordingError, ImportError, AttributeError, ValueError) as error:
            self.get_logger().error(f'{topic} ({msgtype}) is not recorded: {error}')
            self._wanted.remove(topic)
            return
        subscription = self.create_subscription(
            cls,
            topic,
            _ignored,
            requested_qos(publishers, self._queue_depth),
            callback_group=PolledCallbackGroup(),
        )
        self._learn_publishers(topic, publishers)
        self._offers_checked.update(bytes(info.endpoint_gid) for info in publishers)
        ledger = TopicLedger(
            self._imu_rate if topic == self._imu_topic else None,
            name_of=lambda key: self._publisher_name(topic, key),
            paused_between=self._paused_between,
        )
        matched = MatchedPublishers(
            subscription.get_publisher_count, ledger, lambda: self._publisher_ids(topic)
        )
        recorded = RecordedTopic(topic, msgtype, subscription, cls, ledger, matched)
        with self._lock:
            self._recorded[topic] = recorded

    # -- the take loop (its own thread) ---------------------------------------------------

    def _set_scheduling(self) -> None:
        """SCHED_FIFO for this (the take) thread when thread_priority asks for it.

        The GIL's switch interval is shortened in any case (hoist_rig_sim.realtime): the take
        loop must not wait 5 ms for the executor thread.
        """
        share_gil_promptly()
        if self._thread_priority <= 0:
            return
        refused = schedule_calling_thread(self._thread_priority)
        if not refused:
            self.scheduling = f'SCHED_FIFO {self._thread_priority}'
            return
        self.scheduling = f'normal (SCHED_FIFO {self._thread_priority} refused: {refused})'
        self.get_logger().warning(f'take thread: {self.scheduling}')

    def _take_loop(self) -> None:
        self._set_scheduling()
        try:
            while not self._stop.is_set():
                start = time.monotonic()
                self.take_all()
                rest = TAKE_PERIOD_S - (time.monotonic() - start)
                if rest > 0:
                    self._stop.wait(rest)
        except RecordingError as error:  # the disk failed: report it, stop recording
            self._failure = str(error)
            self.get_logger().error(str(error))
        except Exception as error:
            self._failure = f'the take loop stopped: {error!r}'
            self.get_logger().error(self._failure)

    def take_all(self) -> int:
        """Take every message waiting on every subscription; returns how many.

        The hot path of the recorder: per message one take, one append to the open chunk and
        the ledger's bookkeeping, with everything looked up once per subscription. /diagnostics
        goes first, so that a pause it reports is known before the IMU samples after it.
        """
        with self._lock:
            recorded = sorted(self._recorded.values(), key=lambda t: t.name != DIAGNOSTICS_TOPIC)
        taken = 0
        write = self._bag.write
        now = self.get_clock().now if self._sim_time else None
        info: Mapping[str, Any] | None = None
        for topic in recorded:
            handle = topic.subscription.handle
            take = handle.take_message
            cls = topic.message_class
            name = topic.name
            ledger = topic.ledger
            observe = ledger.observe
            matched = topic.matched
            matched.follow(time.monotonic_ns())
            stamped = ledger.stamped
            diagnostics = self._note_diagnostics if name == DIAGNOSTICS_TOPIC else None
            count = 0
            with handle:
                while (message := take(cls, True)) is not None:
                    data, info = message
                    received = (
                        now().nanoseconds
                        if now is not None
                        else info['received_timestamp'] or time.time_ns()
                    )
                    write(name, received, data, publish_time_ns=info['source_timestamp'])
                    count += 1
                    gid = info.get('publisher_gid')  # Kilted's rclpy gives it, Jazzy's not
                    observe(
                        gid['data'] if gid is not None else matched.key(),
                        info['publication_sequence_number'] or 0,
                        received,
                        cdr_header_stamp_ns(data) if stamped else None,
                    )
                    if diagnostics is not None:
                        diagnostics(data, received)
            topic.received += count
            taken += count
        if info is not None:
            self._sequence_kind = _sequence_kind(info)
        return taken

    # -- reports (executor thread) --------------------------------------------------------

    def loss_report(self) -> dict[str, object]:
        """The loss figures, as written into the bag's custom_data (msg_docs/mcap_recorder.md)."""
        with self._lock:
            recorded = list(self._recorded.values())
        return loss_report(recorded, self._sequence_kind)

    def _on_diagnostics(self) -> None:
        with self._lock:
            recorded = list(self._recorded.values())
        values: dict[str, object] = {'bag': self._bag.path}
        for topic in recorded:
            values[f'messages {topic.name}'] = topic.received
            values[f'lost {topic.name}'] = topic.lost
            if topic.ledger.gaps:
                values[f'gaps {topic.name}'] = dict(topic.ledger.gaps)
            stamps = topic.stamps
            if stamps is not None:
                values['imu samples lost'] = topic.lost
                values['imu largest gap (s)'] = stamps.largest_gap_ns / 1e9
        values['sequence numbers'] = self._sequence_kind
        values['take thread scheduling'] = self.scheduling
        lost = {t.name: t.lost for t in recorded if t.lost}
        missing = [topic for topic in self._wanted if topic not in self._recorded]
        if self._failure is not None:
            level, message = diag.ERROR, f'not recording: {self._failure}'
        elif lost:
            level, message = diag.WARN, f'lost messages: {lost}'
        elif missing:
            level, message = diag.WARN, f'no publisher yet: {missing}'
        else:
            level, message = diag.OK, 'recording'
        diag.publish_status(
            self, self._diagnostics, diag.diagnostic_status(self, level, message, values)
        )
        for topic in recorded:
            if topic.lost > topic.warned_lost:
                self.get_logger().warning(loss_text(topic, topic.lost - topic.warned_lost))
                topic.warned_lost = topic.lost
            gaps = sum(topic.ledger.gaps.values())
            if gaps > topic.warned_gaps:
                topic.warned_gaps = gaps
                self.get_logger().info(gap_text(topic))

    def destroy_node(self) -> None:
        """Take what is still queued, finish the bag, print the summary, tear the node down."""
        if not self._recording:  # refused at start-up (the reason is printed): no bag to finish
            super().destroy_node()
            return
        self._stop.set()
        self._thread.join(timeout=10.0)
        if self._failure is None:
            try:
                while self.take_all():
                    pass
            except RecordingError as error:
                self._failure = str(error)
        report = self.loss_report()
        report['recording.complete'] = self._failure is None
        try:
            self._bag.update_custom_data(report)
            self._bag.close()
        except RecordingError as error:
            self._failure = self._failure or str(error)
        self._summarise(report)
        super().destroy_node()

    def _summarise(self, report: dict[str, object]) -> None:
        logger = _ExitLogger(self)
        with self._lock:
            recorded = list(self._recorded.values())
        for topic in recorded:
            if self._failure is None:
                logger.info(f'{topic.name}: {topic.received} messages recorded, {topic.lost} lost')
            else:  # what came after the failure was never taken: how much is not known
                logger.info(
                    f'{topic.name}: {topic.received} messages taken before the recording '
                    'failed, the later ones not recorded'
                )
            if topic.ledger.gaps:
                logger.info(gap_text(topic))
        total = int(report['loss.total'])  # type: ignore[call-overload]
        if self._failure is not None:
            logger.error(f'the bag is incomplete: {self._failure}')
            self.exit_code = 1
        elif total:
            for topic in recorded:
                if topic.lost:
                    logger.warning('LOST ' + loss_text(topic, topic.lost))
            logger.warning(
                f'{total} messages were lost; the bag {self._bag.path} holds the rest '
                '(custom_data loss.* says where)'
            )
            self.exit_code = 1 if self._fail_on_loss else 0
        else:
            logger.info(f'bag {self._bag.path} complete, nothing lost')


class _ExitLogger:
    """The node's logger while rclpy runs, else (after SIGINT: no /rosout) stderr directly.

    One call site per severity: rclpy refuses a call site whose severity changes.
    """

    def __init__(self, node: Node) -> None:
        self._node = node

    def _stderr(self, level: str, text: str) -> bool:
        if self._node.context.ok():
            return False
        print(f'[{level}] [{self._node.get_name()}]: {text}', file=sys.stderr)
        return True

    def info(self, text: str) -> None:
        if not self._stderr('INFO', text):
            self._node.get_logger().info(text)

    def warning(self, text: str) -> None:
        if not self._stderr('WARN', text):
            self._node.get_logger().warning(text)

    def error(self, text: str) -> None:
        if not self._stderr('ERROR', text):
            self._node.get_logger().error(text)


def _sequence_kind(info: Mapping[str, Any]) -> str:
    """How this middleware lets sequence numbers be followed (from one message's info)."""
    if not info.get('publication_sequence_number'):
        return 'unavailable (the middleware does not number samples)'
    if info.get('publisher_gid') is not None:
        return 'per publisher (publisher_gid)'
    return 'single-publisher topics only (no publisher_gid)'


def _node_name(info: Any) -> str:
    """The full name of the node of a graph endpoint."""
    return info.node_namespace.rstrip('/') + '/' + info.node_name


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run hoist_rig_sim mcap_recorder`."""
    _, ros_args = parse_node_arguments(
        argv, description=DESCRIPTION, epilog=parameters_help(PARAMETERS)
    )
    made: list[McapRecorder] = []

    def factory() -> McapRecorder:
        made.append(McapRecorder())
        return made[-1]

    code = spin_node(factory, ros_args)
    return code or (made[0].exit_code if made else 0)


if __name__ == '__main__':
    sys.exit(main())
