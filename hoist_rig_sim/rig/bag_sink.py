"""The simulator's own recording: serialized messages into a bag, on a writer thread.

The stepping thread hands each message's bytes to `BagSink.put`, which only appends to a
bounded queue (no file I/O, no lock held across a write); a writer thread drains the queue into
a `hoist_rig_sim.recording.BagWriter`. Nothing passes through DDS, so the bag holds exactly what
was published. Where no deadline is kept (as fast as possible, lockstep: `wait_when_full`), a
full queue makes `put` wait for the writer, so nothing is lost; in real time a full queue means
the message is not queued: that is a loss, counted (`lost`) and reported by the caller, never
silent.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from pathlib import Path
import threading
import time

from hoist_rig_sim.model.schema import ParameterSchema
from hoist_rig_sim.recording import BagWriter, RecordingError

__all__ = ['BAG_PATH', 'BagSink']

#: Where the simulator records its own run (its `record.bag_path`); empty = not at all.
BAG_PATH = ParameterSchema(
    'record.bag_path',
    '',
    'the simulator writes its own outputs and applied inputs into this new bag (rosbag2, '
    'MCAP); empty = off',
)

DEFAULT_CAPACITY = 200_000  # messages: about 100 s of the rig's output at 1 kHz
DRAIN_INTERVAL_S = 0.005


class BagSink:
    """A bag written from a queue of serialized messages by a thread of its own."""

    def __init__(
        self,
        path: str | Path,
        topics: Mapping[str, str],
        *,
        capacity: int = DEFAULT_CAPACITY,
        wait_when_full: bool = False,
        custom_data: Mapping[str, object] | None = None,
        offered_qos: Mapping[str, object] | None = None,
    ) -> None:
        """Create the bag with `topics` (name -> message type) and start the writer thread.

        `custom_data` (the run's context: the simulator's parameters, seed) goes into the bag's
        metadata as BagWriter writes it; `offered_qos` (topic -> the QoS its publisher offers,
        as `BagWriter.add_topic` takes it) into each topic's `offered_qos_profiles`, so that
        `ros2 bag play` publishes as the simulator did.

        Raises:
            RecordingError: the bag exists already or cannot be created.
        """
        self.path = Path(path)
        self._writer = BagWriter(self.path, custom_data=custom_data)
        for topic, msgtype in topics.items():
            self._writer.add_topic(topic, msgtype, offered_qos=(offered_qos or {}).get(topic))
        self._capacity = capacity
        self.wait_when_full = wait_when_full
        self._queue: deque[tuple[str, int, bytes]] = deque()
        self.lost = 0
        self.written = 0
        self.error: str | None = None
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._drain, name='rig_bag_writer', daemon=True)
        self._thread.start()

    def put(self, topic: str, timestamp_ns: int, data: bytes) -> bool:
        """Queue one message (log time timestamp_ns); False (counted as lost) if full.

        With wait_when_full, a full queue waits until the writer has made room instead.
        """
        queue = self._queue
        while self.wait_when_full and len(queue) >= self._capacity and self.error is None:
            time.sleep(DRAIN_INTERVAL_S)
        if len(queue) >= self._capacity or self.error is not None:
            self.lost += 1
            return False
        queue.append((topic, timestamp_ns, data))
        return True

    @property
    def queued(self) -> int:
        """Messages waiting to be written."""
        return len(self._queue)

    def _drain(self) -> None:
        queue, writer = self._queue, self._writer
        try:
            while True:
                closing = self._closing.is_set()
                while queue:
                    topic, timestamp_ns, data = queue.popleft()
                    writer.write(topic, timestamp_ns, data)
                    self.written += 1
                if closing:
                    return
                self._closing.wait(DRAIN_INTERVAL_S)
        except Exception as error:  # the file system failed: the rest is lost, and said so
            self.error = f'{type(error).__name__}: {error}'
            self.lost += len(queue)
            queue.clear()

    def close(self) -> None:
        """Write what is queued, then complete the bag (summary, metadata). Idempotent.

        A failure to complete the bag (a full disk) is not raised: it is kept in `error` for
        the caller to report, as a failure of the writer thread is.
        """
        self._closing.set()
        self._thread.join()
        try:
            self._writer.close()
        except RecordingError as error:
            self.error = self.error or str(error)

    def __enter__(self) -> BagSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
