"""`mcap_recorder`: Records the rig topics into a rosbag2 bag with MCAP storage."""

import sys

from hoist_rig_sim._pending import run_pending


def main() -> int:
    """Entry point of `ros2 run hoist_rig_sim mcap_recorder`."""
    return run_pending(
        'mcap_recorder',
        'Records the rig topics into a rosbag2 bag with MCAP storage.',
    )


if __name__ == '__main__':
    sys.exit(main())
