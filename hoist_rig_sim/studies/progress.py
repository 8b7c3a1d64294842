"""Progress of a long study: a bar on a terminal (tqdm), a line every few seconds otherwise."""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ['Progress']

LINE_INTERVAL_S = 5.0


class Progress:
    """Cases done of total, the rate (cases/s) and the time left.

    Args:
        stream: where to write (default stderr); a terminal gets a tqdm bar.
        bar: force the bar on (True) or off (False); None: a bar on a terminal.
        interval: seconds between lines when there is no bar.
        clock: monotonic clock (s), for tests.
    """

    def __init__(
        self,
        stream: TextIO | None = None,
        *,
        bar: bool | None = None,
        interval: float = LINE_INTERVAL_S,
        clock: Any = time.monotonic,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.bar = self.stream.isatty() if bar is None else bar
        self.interval = interval
        self.clock = clock
        self.total = 0
        self.done = 0
        self._initial = 0
        self._began = 0.0
        self._last_line = 0.0
        self._tqdm: Any = None

    def start(self, *, total: int, done: int) -> None:
        """Begin with `done` of `total` cases already written (a resumed study)."""
        self.total, self.done, self._initial = total, done, done
        self._began = self._last_line = self.clock()
        if self.bar:
            from tqdm import tqdm

            self._tqdm = tqdm(
                total=total, initial=done, unit='case', file=self.stream, dynamic_ncols=True
            )

    def advance(self, cases: int) -> None:
        """`cases` more are written."""
        self.done += cases
        if self._tqdm is not None:
            self._tqdm.update(cases)
            return
        now = self.clock()
        if now - self._last_line >= self.interval or self.done >= self.total:
            self._last_line = now
            self.stream.write(self.line(now) + '\n')
            self.stream.flush()

    def line(self, now: float) -> str:
        """'study: 120/1000 cases (12 %), 35.2 cases/s, ETA 25 s'."""
        elapsed = max(now - self._began, 1e-9)
        rate = (self.done - self._initial) / elapsed
        left = self.total - self.done
        eta = f'{left / rate:.0f} s' if rate > 0 else '?'
        share = 100.0 * self.done / self.total if self.total else 100.0
        return (
            f'study: {self.done}/{self.total} cases ({share:.0f} %), {rate:.3g} cases/s, ETA {eta}'
        )

    def close(self) -> None:
        """End the bar."""
        if self._tqdm is not None:
            self._tqdm.close()
            self._tqdm = None
