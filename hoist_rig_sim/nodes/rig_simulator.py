"""`rig_simulator`: The simulator node: rope model, drive, exciter and accelerometer."""

import sys

from hoist_rig_sim._pending import run_pending


def main() -> int:
    """Entry point of `ros2 run hoist_rig_sim rig_simulator`."""
    return run_pending(
        'rig_simulator',
        'The simulator node: rope model, drive, exciter and accelerometer.',
    )


if __name__ == '__main__':
    sys.exit(main())
