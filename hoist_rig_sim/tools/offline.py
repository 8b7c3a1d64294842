"""`offline`: Runs a scenario with no ROS graph and writes CSV."""

import sys

from hoist_rig_sim._pending import run_pending


def main() -> int:
    """Entry point of `ros2 run hoist_rig_sim offline`."""
    return run_pending(
        'offline',
        'Runs a scenario with no ROS graph and writes CSV.',
    )


if __name__ == '__main__':
    sys.exit(main())
