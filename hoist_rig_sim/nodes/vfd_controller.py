"""`vfd_controller`: Frequency-converter controller node: motion plans to motor speed commands."""

import sys

from hoist_rig_sim._pending import run_pending


def main() -> int:
    """Entry point of `ros2 run hoist_rig_sim vfd_controller`."""
    return run_pending(
        'vfd_controller',
        'Frequency-converter controller node: motion plans to motor speed commands.',
    )


if __name__ == '__main__':
    sys.exit(main())
