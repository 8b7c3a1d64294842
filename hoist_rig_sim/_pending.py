"""Executables of CONTRACT.md whose work is not built yet: they answer --help and refuse to run.

They exist so that `ros2 run hoist_rig_sim <name>` resolves from the start; running one for real
prints what is missing and exits 3, never fake output.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import sys

EXIT_NOT_BUILT = 3


def run_pending(name: str, purpose: str, argv: Sequence[str] | None = None) -> int:
    """Answer `--help` with the executable's purpose; otherwise say it is not built and fail."""
    parser = argparse.ArgumentParser(
        prog=name,
        description=f'{purpose}\n\nNOT BUILT YET: this executable of the hoist_rig_sim contract '
        'is reserved; running it exits with status 3.',
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.parse_known_args(list(sys.argv[1:] if argv is None else argv))
    print(f'ERROR: {name} is not built yet in hoist_rig_sim; see its --help', file=sys.stderr)
    return EXIT_NOT_BUILT
