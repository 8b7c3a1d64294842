"""A rosbag2 bag (MCAP storage) written from already serialised CDR messages.

rosbags writes the rosbag2 folder (metadata.yaml + one .mcap file) that `ros2 bag`, Foxglove
and PlotJuggler read; message definitions come from rosbags' type store of standard ROS 2
messages, so a bag is self-describing without this package.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from types import TracebackType

from rosbags.interfaces import Connection
from rosbags.rosbag2 import Writer, WriterError
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import Stores, get_typestore

from hoist_rig_sim.model.errors import HoistRigSimError

BAG_VERSION = 9  # rosbag2 metadata version of Jazzy and Kilted


class RecordingError(HoistRigSimError, RuntimeError):
    """A bag cannot be created or written; the message names the bag and the cause."""


class BagWriter:
    """Writes serialised messages into a new bag; refuses to overwrite one.

    Topics are added as they are discovered (`add_topic`). Use as a context manager, or call
    `close()`: the bag's summary and metadata are complete only then.
    """

    def __init__(self, path: str | Path) -> None:
        """Create the bag folder and its MCAP file.

        Args:
            path: folder of the new bag; must not exist yet.

        Raises:
            RecordingError: the path exists or the bag cannot be created.
        """
        self.path = Path(path)
        if self.path.exists():
            raise RecordingError(f'bag {self.path} exists already: choose another name')
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer.open()
        except (WriterError, OSError) as err:
            raise RecordingError(f'bag {self.path}: cannot create: {err}') from err
        self._connections: dict[str, Connection] = {}
        self.counts: Counter[str] = Counter()
        self._closed = False

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type of every topic added so far."""
        return {topic: c.msgtype for topic, c in self._connections.items()}

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Record `topic` of type `msgtype` ('sensor_msgs/msg/Imu') from now on.

        Raises:
            RecordingError: the type is not a standard ROS 2 message known to rosbags.
        """
        if msgtype not in self._typestore.types:
            raise RecordingError(f'bag {self.path}: unknown message type {msgtype} of {topic}')
        if topic not in self._connections:
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self._typestore
            )

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Append one CDR-serialised message of `topic` received at timestamp_ns (ns)."""
        if self._closed:
            raise RecordingError(f'bag {self.path} is closed')
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the bag (summary and metadata.yaml); a second call does nothing."""
        if not self._closed:
            self._closed = True
            self._writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
