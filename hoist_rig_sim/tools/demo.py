"""`demo`: Launch-free demonstration: the whole rig in one process, one run, recorded."""

import sys

from hoist_rig_sim._pending import run_pending


def main() -> int:
    """Entry point of `ros2 run hoist_rig_sim demo`."""
    return run_pending(
        'demo',
        'Launch-free demonstration: the whole rig in one process, one run, recorded.',
    )


if __name__ == '__main__':
    sys.exit(main())
