"""Exit codes and the one-line usage errors of every executable (nodes and tools alike).

ROS-free, below both `nodes/` and `tools/`: rosbags' CLI style, `ERROR: ...` on one line.
"""

from __future__ import annotations

import argparse
from typing import NoReturn

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (`ERROR: ...`) and exits 2."""

    def error(self, message: str) -> NoReturn:
        """Print `ERROR: <message> (see <prog> --help)` on stderr and exit 2."""
        self.exit(EXIT_USAGE, f'ERROR: {message} (see {self.prog} --help)\n')
